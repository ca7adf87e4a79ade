"""Speed of the batch engine (not a test): session-steps/s against the scalar Session.

Prints, in one run: session-steps/s of ``BatchSession`` for N = 1 … 100,000 members under
``manual``, ``damping`` and ``impedance`` + ``cone`` with realistic sensors (one process, and
two processes with half the batch each, the machine's two cores); the scalar ``Session`` on
the same work; the bytes per member a batch holds (tracemalloc); where the time goes, by stage; the
vectorised ``predictive`` law against N scalar ``predictive`` laws in a loop (CPU time); and
the study throughput: ``benchmarks/studies/throughput.yaml`` (200 users × 10 conditions × 8 s
at 1 ms = 16 M session-steps; ``--quick``: 0.5 s) run by ``pter-lab study --engine batch
--workers 2`` (wall time, a ``LocalCluster`` of 2 worker processes).

The physics step runs on the compiled kernel when numba is installed (the ``fast`` extra);
``--engine numpy`` (the default under ``PTER_LAB_COMPILED=0``) measures the numpy step instead
(``PTER_LAB_COMPILED=0``, also in the study's worker processes).

    .venv/bin/python benchmarks/bench_batch.py            # everything (~20 min on 2 cores)
    .venv/bin/python benchmarks/bench_batch.py --quick    # N up to 10,000, fewer steps
    .venv/bin/python benchmarks/bench_batch.py --equivalence   # the 7 guided drags, full length
    .venv/bin/python benchmarks/bench_batch.py --only rates|predictive|study|memory|profile|kernel|mixed   # one section
    .venv/bin/python benchmarks/bench_batch.py --engine numpy --only rates --sizes 10000   # one row, numpy step
    .venv/bin/python benchmarks/bench_batch.py --noise philox --only rates --sizes 10000   # Philox sensor noise

``--equivalence`` is not about speed: it runs the seven bundled guided drags whole (their own
law, realistic sensors) as one batch beside the scalar sessions and prints the first step at
which any member's angles differ by more than 1e-9 rad and the largest relative difference
of the headline metrics (the test suite checks the first 0.5 s; this is the full length).

Members are the bundled guided square drag with a seed each (their own noise streams, from the
generator ``--noise`` names: ``mt19937`` by default, the memory section measures both; the study
and ``mixed`` sections give it to the throughput study's trials too); every
rate and profile is measured from step 300 on, when the handle moves (it rests for the drag's
first ~0.25 s, where the cheap cases dominate).
Wall-clock figures depend on the machine's load; the script says how loaded it was.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from pter_lab.batch import compiled_step
from pter_lab.batch import dynamics as bdyn
from pter_lab.batch import friction as bfriction
from pter_lab.batch.session import BatchSession
from pter_lab.physics.noise import DEFAULT_NOISE, NOISE_GENERATORS
from pter_lab.scenario import Scenario
from pter_lab.session import Session

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "guided_square.yaml"
CASES = (("manual", None), ("damping", None), ("impedance", "cone"))
MOVING_FROM = 300
"""Steps run before any measurement: the guided square's handle rests for its first ~0.25 s
(all four actuators stuck, the cheap cases of the translators and the friction step), and
moves by step 300, as in most of a study's trial."""
MANUAL = {"brake1": 0.3, "brake2": 0.0, "clutch_direct": 0.8, "clutch_inverting": 0.2}
NOISE = DEFAULT_NOISE
"""The members' sensor-noise generator (``--noise``)."""


def members(n: int, noise: str | None = None) -> list[Scenario]:
    sc = replace(Scenario.from_yaml(SCENARIO), sensors_ideal=False, noise=noise or NOISE)
    return [replace(sc, seed=i) for i in range(n)]


def build(n: int, law: str, translator: str | None, noise: str | None = None) -> BatchSession:
    params = MANUAL if law == "manual" else None
    return BatchSession.from_scenarios(members(n, noise), law=law, translator=translator, params=params)


def batch_rate(n: int, law: str, translator: str | None, steps: int) -> float:
    b = build(n, law, translator)
    b.run(MOVING_FROM)  # past the drag's start, where the handle rests (and the first twist, caches)
    t0 = time.perf_counter()
    b.run(steps)
    return n * steps / (time.perf_counter() - t0)


def _worker(args) -> float:
    n, law, translator, steps, barrier = args
    b = build(n, law, translator)
    b.run(MOVING_FROM)
    barrier.wait()
    t0 = time.perf_counter()
    b.run(steps)
    return time.perf_counter() - t0


def two_process_rate(n: int, law: str, translator: str | None, steps: int) -> float:
    """Two processes, each with half the batch, started together; rate over the slower one."""
    ctx = mp.get_context("fork")
    with ctx.Manager() as mgr:
        barrier = mgr.Barrier(2)
        with ctx.Pool(2) as pool:
            times = pool.map(_worker, [(n // 2, law, translator, steps, barrier)] * 2)
    return n * steps / max(times)


def scalar_rate(law: str, translator: str | None, steps: int) -> float:
    sc = members(1)[0].with_controller(law, translator)
    if law == "manual":
        sc = replace(sc, controller=replace(sc.controller, params=MANUAL))
    s = Session.from_scenario(sc)
    s.run(MOVING_FROM)
    t0 = time.perf_counter()
    s.run(steps)
    return steps / (time.perf_counter() - t0)


def profile(n: int, law: str, translator: str | None, steps: int) -> dict[str, float]:
    """CPU seconds per step of each stage for N guided-square members, from step MOVING_FROM
    (see profile_session)."""
    b = build(n, law, translator)
    b.run(MOVING_FROM)
    return profile_session(b, steps)


def profile_session(b: BatchSession, steps: int) -> dict[str, float]:
    """CPU seconds per step of each stage of ``b``, measured by timing the stage functions in
    place (``time.process_time``, each stage exclusive of the stages it calls): the simulated
    users (or the scripted hands), sensors, law (its estimator and lag compensation), translator,
    friction (every exact friction solve), integrator (the rest of the physics step; a law's
    model prediction, e.g. the Kalman estimator's, steps the physics too and counts here and
    under friction), ledger, tracker, and the loop around them."""
    import pter_lab.batch.session as bsession

    b.run(10)
    acc = {k: 0.0 for k in ("users", "sensors", "law", "translator", "friction", "integrator", "ledger", "tracker")}
    clock = time.process_time
    stack: list[float] = []  # time spent in timed callees of each open timed call

    def timed(fn, key):
        def wrapper(*a, **kw):
            t0 = clock()
            stack.append(0.0)
            try:
                return fn(*a, **kw)
            finally:
                el = clock() - t0
                acc[key] += el - stack.pop()
                if stack:
                    stack[-1] += el

        return wrapper

    saved = (bdyn.step, bfriction.velocity, bfriction.impulses, b._law_step)
    if b.users is not None:
        b.users.force = timed(b.users.force, "users")
    else:
        b.hand.force = timed(b.hand.force, "users")
    b.sensors.read = timed(b.sensors.read, "sensors")
    b._law_step = timed(b._law_step, "law")
    tr = getattr(b.law, "translator", None)
    if tr is not None:
        tr.translate = timed(tr.translate, "translator")
    b.ledger.add = timed(b.ledger.add, "ledger")
    b.tracker.path = timed(b.tracker.path, "tracker")
    bdyn.step = timed(bdyn.step, "integrator")
    bfriction.velocity = timed(bfriction.velocity, "friction")
    bfriction.impulses = timed(bfriction.impulses, "friction")
    bsession.dynamics.step = bdyn.step
    t0 = clock()
    try:
        b.run(steps)
    finally:
        bdyn.step, bfriction.velocity, bfriction.impulses, b._law_step = saved
        bsession.dynamics.step = bdyn.step
    total = clock() - t0
    acc["loop"] = total - sum(acc.values())
    out = {k: v / steps for k, v in acc.items()}
    if compiled_step.enabled():  # the kernel solves friction inside the step: timed apart
        out["friction"] = kernel_friction_time(b)
        out["integrator"] -= out["friction"]
    return out


@compiled_step.kernel
def _solve_velocities(m11, m12, m22, vs1, vs2, w):
    acc = 0.0
    for i in range(len(vs1)):
        v1, v2, ok = compiled_step.velocity(m11[i], m12[i], m22[i], vs1[i], vs2[i], w[i])
        acc += v1 + v2
    return acc


@compiled_step.kernel
def _solve_impulses(m11, m12, m22, vs1, vs2, w, v1, v2):
    lam = np.empty(4)
    stuck = np.empty(4, dtype=np.bool_)
    scratch = (np.empty((6, 4)), np.empty((4, 4), dtype=np.bool_))
    acc = 0.0
    for i in range(len(vs1)):
        compiled_step.impulses(m11[i], m12[i], m22[i], vs1[i], vs2[i], w[i], v1[i], v2[i], lam, stuck, scratch)
        acc += lam[0]
    return acc


def kernel_friction_time(b: BatchSession, steps: int = 10) -> float:
    """CPU seconds per step that the compiled kernel spends in its friction solves, measured
    apart: ``steps`` more steps of ``b`` on the numpy step record every friction problem it
    poses (the same passes and faces as the kernel's: v* and the capacities of each pass, the
    final velocity and its impulses), then the kernel's own ``velocity`` and ``impulses``
    solve them all again in a compiled loop (best of 5)."""
    vel: list[tuple] = []
    imp: list[tuple] = []
    saved = (bfriction.velocity, bfriction.impulses)

    def record(store, fn):
        def wrapper(*a):
            store.append(tuple(np.array(x, dtype=float) for x in a))
            return fn(*a)

        return wrapper

    bfriction.velocity, bfriction.impulses = record(vel, saved[0]), record(imp, saved[1])
    was = compiled_step.set_enabled(False)
    try:
        b.run(steps)
    finally:
        bfriction.velocity, bfriction.impulses = saved
        compiled_step.set_enabled(was)
    cat = [np.concatenate(col) for col in zip(*vel)]
    cat_i = [np.concatenate(col) for col in zip(*imp)]
    _solve_velocities(*(c[:1] for c in cat))  # compiled before timing
    _solve_impulses(*(c[:1] for c in cat_i))
    best = np.inf
    for _ in range(5):
        t0 = time.process_time()
        _solve_velocities(*cat)
        _solve_impulses(*cat_i)
        best = min(best, time.process_time() - t0)
    return best / steps


def held_memory(make, sizes: tuple[int, int] = (1_000, 10_000)) -> tuple[float, float]:
    """Bytes per member that a batch holds between steps, and at its peak within a step: every
    allocation ``tracemalloc`` sees (numpy's included) of building ``make(n)`` and running it
    MOVING_FROM + 20 steps — device, state, sensors and their noise generators, law, estimator,
    translator, hands or simulated users, ledger, tracker — as the slope between two batch
    sizes (what does not grow with N, e.g. compiled code, cancels)."""
    import gc
    import tracemalloc

    make(10).run(5)  # caches and compiled kernels, before measuring
    held, peak = [], []
    for n in sizes:
        gc.collect()
        tracemalloc.start()
        b = make(n)
        b.run(MOVING_FROM)
        tracemalloc.reset_peak()
        b.run(20)
        cur, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        held.append(cur)
        peak.append(top)
        del b
    dn = sizes[1] - sizes[0]
    return (held[1] - held[0]) / dn, (peak[1] - peak[0]) / dn


def noise_cost(kind: str, n: int) -> float:
    """CPU seconds per member of one reading of ``kind``'s batch noise (four Gaussians)."""
    from pter_lab.batch.noise import batch_noise

    noise = batch_noise([kind] * n, range(n))
    noise.next4()  # compiled kernels, before timing
    best = math.inf
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(156):  # two MT19937 twists
            noise.next4()
        best = min(best, (time.process_time() - t0) / 156)
    return best / n


def memory() -> None:
    """Bytes per member: everything a batch holds (tracemalloc), with each sensor-noise generator
    (and the part the generator's state takes), with ideal sensors, and the physics state arrays
    alone (``BatchSession.nbytes``)."""
    n = 10_000
    for noise in NOISE_GENERATORS:
        b = build(n, "impedance", "cone", noise)
        state = b.sensors.noise.nbytes() / n
        arrays = b.nbytes() / n
        del b
        held, peak = held_memory(lambda k: build(k, "impedance", "cone", noise))  # noqa: B023 (called at once)
        print(f"\nmemory per member, impedance+cone, noise: {noise} (tracemalloc, N = 1,000 → 10,000): {held:,.0f} "
              f"bytes held between steps, {peak:,.0f} at the peak of a step; of which the generator's state "
              f"{state:,.0f} (the physics state arrays alone, BatchSession.nbytes: {arrays:,.0f})")  # fmt: skip
    ideal, _ = held_memory(lambda k: BatchSession.from_scenarios(
        [replace(s, sensors_ideal=True) for s in members(k)], law="impedance", translator="cone"))  # fmt: skip
    print(f"  with ideal sensors {ideal:,.0f} held")
    costs = ", ".join(f"{g} {1e9 * noise_cost(g, n):.0f}" for g in NOISE_GENERATORS)
    print(f"  sensor noise, four Gaussians a member (CPU, best of 5 × 156 readings, N = {n:,}): {costs} ns a member")
    from bench_study_engines import study_session

    for noise in NOISE_GENERATORS:
        held, peak = held_memory(lambda k: study_session(k, "impedance", "cone", noise), sizes=(600, 6_000))  # noqa: B023
        print(f"  bundled-study members, noise: {noise} (simulated users: delay lines, noise streams; N = 600 → "
              f"6,000): {held:,.0f} bytes held, {peak:,.0f} at the peak")  # fmt: skip


def profiles(quick: bool) -> None:
    """The profile by stage of each case at N = 10,000, from step MOVING_FROM."""
    n = 10_000
    for law, tr in CASES:
        prof = profile(n, law, tr, 50 if quick else 100)
        tot = sum(prof.values())
        label = law + (f"+{tr}" if tr else "")
        parts = ", ".join(f"{k} {1e3 * v:.2f}" for k, v in prof.items() if v > 0.0)
        print(f"profile {label}, N = {n:,}, steps {MOVING_FROM}+: {1e3 * tot:.1f} ms/step = {parts} (ms, CPU)")


def captured_kernel_calls(session) -> list[list]:
    """The arguments (copied) of every ``step_members`` call of the next step of ``session``
    (a :class:`BatchSession`), which it takes."""
    calls: list[list] = []
    real = compiled_step.step_members

    def capture(*a):
        calls.append([x.copy() if isinstance(x, np.ndarray) else x for x in a])
        return real(*a)

    compiled_step.step_members = capture
    try:
        session.step()
    finally:
        compiled_step.step_members = real
    return calls


def kernel_times(n: int = 10_000, repeats: int = 7) -> list[float]:
    """The compiled physics kernel alone: the arguments of every ``step_members`` call of one
    session step of N guided-square ``impedance``+``cone`` members at step MOVING_FROM (the
    device's step and the Kalman estimator's prediction, each one physics step of the N
    members), replayed; each call's best of ``repeats`` (s)."""
    b = build(n, "impedance", "cone")
    b.run(MOVING_FROM)
    calls = captured_kernel_calls(b)
    real = compiled_step.step_members
    best = []
    for a in calls:
        real(*a)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            real(*a)
            times.append(time.perf_counter() - t0)
        best.append(min(times))
    return best


def kernel_call(n: int = 10_000, repeats: int = 7) -> None:
    """Prints :func:`kernel_times`."""
    if not compiled_step.enabled():
        print("kernel: numba is not installed (or --engine numpy)")
        return
    best = kernel_times(n, repeats)
    per = ", ".join(f"{1e3 * t:.2f}" for t in best)
    print(f"kernel, impedance+cone, N = {n:,}, step {MOVING_FROM}: {len(best)} calls a session step, {per} ms "
          f"each (best of {repeats}): {1e9 * sum(best) / n:.0f} ns per member and session step")


def predictive_rates(sizes: tuple[int, ...]) -> None:
    """CPU time of ``predictive`` + ``cone`` (defaults: 10 candidates, H = 10, planning every
    step) vectorised against the loop of N scalar laws, on the same members, after 200 steps."""
    from pter_lab.batch import control as bcontrol
    from pter_lab.batch.control.loop import BatchScalarLoop
    from pter_lab.control import LAWS

    loop = type("BatchLoopPredictive", (BatchScalarLoop,), {"scalar": LAWS["predictive"]})
    print("\npredictive+cone, realistic sensors, CPU time — vectorised against N scalar laws in a loop")
    print(f"{'N':>8} {'vectorised':>14} {'loop':>14}   session-steps per CPU s")
    for n in sizes:
        rates = []
        for cls in (bcontrol.VECTORISED["predictive"], loop):
            bcontrol.BATCH_LAWS["predictive"] = cls
            try:
                b = build(n, "predictive", "cone")
                b.run(200)
                steps = 100 if cls is not loop else max(10, min(100, 3_000 // n))
                t0 = time.process_time()
                b.run(steps)
                rates.append(n * steps / (time.process_time() - t0))
            finally:
                bcontrol.BATCH_LAWS["predictive"] = bcontrol.VECTORISED["predictive"]
        print(f"{n:>8,} {rates[0]:>14,.0f} {rates[1]:>14,.0f}   ({rates[0] / rates[1]:.1f}×)")


def study_throughput(quick: bool) -> None:
    """Wall time of ``benchmarks/studies/throughput.yaml`` on the batch engine, 2 workers (its
    trials with ``--noise``'s generator)."""
    import tempfile

    from pter_lab.study.run import run_study
    from pter_lab.study.spec import StudySpec

    spec = replace(StudySpec.from_yaml(ROOT / "benchmarks" / "studies" / "throughput.yaml"), noise=NOISE)
    if quick:
        spec = spec.with_overrides(duration=0.5)
    steps = spec.users * len(spec.conditions) * len(spec.paths) * round(spec.duration / spec.dt)
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        run_study(spec, out, workers=2, progress=False, engine="batch")
        wall = time.perf_counter() - t0
    print(f"\nstudy throughput ({spec.users} users × {len(spec.conditions)} conditions × {len(spec.paths)} path × "
          f"{spec.duration:g} s at {spec.dt * 1e3:g} ms = {steps / 1e6:.1f} M session-steps, --engine batch "
          f"--workers 2): {wall:,.1f} s wall, {steps / wall:,.0f} session-steps/s")  # fmt: skip


def mixed_translators(repeats: int = 4) -> None:
    """CPU time of a steady-state step of the throughput study's three ``impedance`` conditions
    (200 users, one path, one translator each): three batches of 200 against one of 600 whose
    members translate with their own translator (the study's chunk since 2026-12-24)."""
    from pter_lab.study.runner import make_trials
    from pter_lab.study.spec import StudySpec

    spec = replace(StudySpec.from_yaml(ROOT / "benchmarks" / "studies" / "throughput.yaml"), noise=NOISE)
    conds = [c for c in spec.conditions if c.law == "impedance"]
    users = range(spec.n_train, spec.users)
    batches = {"apart": [BatchSession.from_scenarios([t.scenario() for t in make_trials(spec, "main", [c], users)])
                         for c in conds],
               "mixed": [BatchSession.from_scenarios([t.scenario() for t in make_trials(spec, "main", conds, users)])]}
    for group in batches.values():
        for b in group:
            b.run(MOVING_FROM)
    best = {k: np.inf for k in batches}
    for _ in range(repeats):  # alternated, best of each: the machine's drift hits both alike
        for key, group in batches.items():
            t0 = time.process_time()
            for b in group:
                b.run(100)
            best[key] = min(best[key], (time.process_time() - t0) / 100 * 1e3)
    print(f"\nimpedance × (cone, geometric, naive), 200 users each, steps {MOVING_FROM}+ (CPU, best of {repeats}): "
          f"three batches of 200 {best['apart']:.2f} ms a step, one batch of 600 {best['mixed']:.2f} ms "
          f"({best['mixed'] / best['apart']:.2f}×)")  # fmt: skip


def equivalence() -> None:
    from pter_lab.control import make_law

    scs = [Scenario.from_yaml(p) for p in sorted((ROOT / "scenarios").glob("guided_*.yaml"))]
    batch = BatchSession.from_scenarios(scs)
    refs = []
    for sc in scs:
        c = sc.controller
        lw = make_law(c.law, sc.device, sc.path, c.params, c.translator, sc.dt, source=sc.source)
        refs.append(Session(sc.device, sc.path, lw, dt=sc.dt, hand=sc.hand, script=sc.script,
                            sensors_ideal=sc.sensors_ideal, seed=sc.seed, noise=sc.noise, start=sc.start,
                            name=sc.name))  # fmt: skip
    ends = [sc.steps for sc in scs]
    first: list = [None] * len(scs)
    worst = (0.0, "")
    keys = ("rms", "max")
    for k in range(max(ends)):
        batch.step()
        for i, ref in enumerate(refs):
            if k >= ends[i]:
                continue
            ref.step()
            d = max(abs(ref.state.theta[0] - batch.theta1[i]), abs(ref.state.theta[1] - batch.theta2[i]))
            if d > 1e-9 and first[i] is None:
                first[i] = k + 1
            if k + 1 == ends[i]:
                g, w = batch.metrics(i, scenario="x"), ref.metrics(scenario="x", wall_time=0.0)
                pairs = [(g["path_error_m"][q], w["path_error_m"][q], f"path error {q}") for q in keys]
                pairs += [(g["energy_J"]["human_work"], w["energy_J"]["human_work"], "human work"),
                          (g["progress_m"], w["progress_m"], "progress")]  # fmt: skip
                for a, b, what in pairs:
                    rel = abs(a - b) / abs(b) if b else abs(a)
                    if rel > worst[0]:
                        worst = (rel, f"{scs[i].name}: {what}")
    for sc, f, e in zip(scs, first, ends):
        print(f"{sc.name} ({sc.controller.law}+{sc.controller.translator}, {e} steps): "
              f"{'never' if f is None else f'first at step {f}'} more than 1e-9 rad from the scalar")  # fmt: skip
    print(f"largest relative metric difference: {worst[0]:.2g} ({worst[1] or '-'})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="N up to 10,000 and fewer steps")
    ap.add_argument("--equivalence", action="store_true", help="the 7 guided drags against the scalar, full length")
    ap.add_argument("--only", choices=("rates", "predictive", "study", "memory", "profile", "kernel", "mixed"),
                    help="run one section")
    ap.add_argument("--sizes", type=int, nargs="+", help="the N of the rate tables (default 1 … 100,000)")
    ap.add_argument("--noise", choices=NOISE_GENERATORS, default=DEFAULT_NOISE,
                    help="the members' sensor-noise generator (the memory section measures both)")
    default = "compiled" if compiled_step.enabled() else "numpy"  # (PTER_LAB_COMPILED=0 in the environment: numpy)
    ap.add_argument("--engine", choices=("compiled", "numpy"), default=default,
                    help="the batched physics step: the numba kernel (default when numba is installed and "
                         "PTER_LAB_COMPILED is not 0) or numpy")
    args = ap.parse_args()
    global NOISE
    NOISE = args.noise
    compiled_step.set_enabled(args.engine == "compiled")
    os.environ["PTER_LAB_COMPILED"] = "1" if args.engine == "compiled" else "0"  # the study's workers
    print(f"batched physics step: {args.engine}"
          + (f" (numba {compiled_step.numba.__version__})" if args.engine == "compiled" else "")
          + f"; sensor noise: {NOISE}")
    if args.equivalence:
        equivalence()
        return
    if args.only == "predictive":
        predictive_rates((10, 100, 600) if args.quick else (10, 100, 600, 2_000))
        return
    if args.only == "study":
        study_throughput(args.quick)
        return
    if args.only == "memory":
        memory()
        return
    if args.only == "profile":
        profiles(args.quick)
        return
    if args.only == "kernel":
        kernel_call()
        return
    if args.only == "mixed":
        mixed_translators()
        return
    sizes = (1, 100, 1_000, 10_000) if args.quick else (1, 100, 1_000, 10_000, 100_000)
    if args.sizes:
        if min(args.sizes) < 1 or max(args.sizes) > 1_000_000:
            ap.error(f"--sizes: {args.sizes} found, expected members from 1 to 1,000,000")
        sizes = tuple(args.sizes)
    work = 2_000_000 if args.quick else 6_000_000  # session-steps per measurement (at least 20 steps)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start "
          f"(shared with other work: figures are lower bounds)")  # fmt: skip
    for law, tr in CASES:
        label = law + (f"+{tr}" if tr else "")
        sr = scalar_rate(law, tr, 1000)
        print(f"\n{label}, realistic sensors — scalar Session: {sr:,.0f} steps/s")
        print(f"{'N':>8} {'1 process':>14} {'2 processes':>14}   session-steps/s")
        for n in sizes:
            steps = max(20, min(500, work // n))
            r1 = batch_rate(n, law, tr, steps)
            r2 = two_process_rate(n, law, tr, steps) if n >= 1000 else float("nan")
            print(f"{n:>8,} {r1:>14,.0f} {r2:>14,.0f}   (steps {MOVING_FROM}–{MOVING_FROM + steps})")
    if args.only == "rates":
        return
    memory()
    profiles(args.quick)
    kernel_call()
    predictive_rates((10, 100, 600) if args.quick else (10, 100, 600, 2_000))
    mixed_translators()
    study_throughput(args.quick)
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
