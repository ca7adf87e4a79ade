"""Cost per step of the predictive and direct laws, and what a passive device can give at all.

Part 1, cost (CPU time, not wall time: the machine is shared): the median CPU time of one
``law.step`` (estimator, law, lag compensation) over a guided drag with realistic sensors,
and the mean CPU time of a whole session step (hand, sensors, law, physics, books). The
browser lab runs the session at 1 kHz: a step must cost well under 1 ms. On a loaded machine
CPU times of the same configuration differ by up to ~30 % from run to run.

Part 2, the achievable set: the active twin (impedance torque on ideal motors) is run on
every guided drag with ideal sensors on the same device without coil lag; at each step the
torque it wanted is checked against the joint torques the four passive actuators could give
there at full capacity ({A·t : t_i between 0 and −c_max·sign(s_i) for a slipping actuator,
[−c_max, c_max] for a stuck one}, ``pter_lab.physics.capability``). The fraction of steps
outside that set is what no passive law could reproduce even with perfect sensing and no lag;
the steps on which the twin's torque does positive work on the joints (τ·θ̇ > 0.01 W) are a
subset no passive device can give at any capacity. A passive law need not reproduce the
twin's torque to follow the path (the predictive law beats the twin on five drags), so these
fractions bound torque imitation, not path following.

Part 3, the ablation: each ingredient (estimator, lag compensation, the predictive choice, its
horizon and candidate set) on and off, on the first seconds of three drags.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_predictive.py [--steps N] [--set-steps N]
        [--ablation-steps N] [--mode-steps N] [--drags a,b] [--only cost|modes|set|ablation|held]

Part 1b, modes (``--only modes``): every real-time mode of the predictive law (``plan_every``,
``candidates``) on whole guided drags: mean, p99, p99.9 and max CPU time of each session step,
the law's fixed-point passes per step (each an exact friction solve: the load-independent
measure of its work), the most predictions one step made, and the RMS path error per drag
against the default's (~10 min for all 7 drags).

Part 4, held: on the two drags that miss 1.2× of the twin, how long the predictive law holds
the handle off the path at the start, and the error after that against the twin's.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time
from pathlib import Path

from pter_lab.control import make_law
from pter_lab.physics import capability
from pter_lab.physics.device import ActuatorSpec
from pter_lab.physics.friction import A_COLS
from pter_lab.scenario import Scenario
from pter_lab.session import Session

REPO = Path(__file__).resolve().parent.parent
DRAGS = sorted((REPO / "scenarios").glob("guided_*.yaml"))

CONFIGS = [  # (label, law, params): every option spelled out (the estimator default is kalman)
    ("impedance + cone, kalman", "impedance", {"estimator": 1}),
    ("impedance + cone, filter", "impedance", {"estimator": 0}),
    ("direct (brakes), kalman", "direct", {"estimator": 1}),
    ("predictive H=1, cone only, kalman", "predictive", {"horizon_steps": 1, "candidates": 0, "estimator": 1}),
    ("predictive H=1, cone family (5), kalman", "predictive", {"horizon_steps": 1, "candidates": 1, "estimator": 1}),
    ("predictive H=1, full set (10), kalman", "predictive", {"horizon_steps": 1, "candidates": 2, "estimator": 1}),
    ("predictive H=10, cone family (5), kalman", "predictive", {"horizon_steps": 10, "candidates": 1, "estimator": 1}),
    ("predictive H=10, full set, kalman (default)", "predictive", {"horizon_steps": 10, "estimator": 1}),
    ("predictive H=10, full set, filter", "predictive", {"horizon_steps": 10, "candidates": 2, "estimator": 0}),
    ("predictive H=10, full set, twin reference", "predictive", {"horizon_steps": 10, "reference": 1, "estimator": 1}),
    ("predictive H=10 chained, full set, kalman", "predictive", {"horizon_steps": 10, "chained": 1, "estimator": 1}),
    ("predictive default, plan_every 2", "predictive", {"plan_every": 2}),
    ("predictive default, plan_every 4", "predictive", {"plan_every": 4}),
]


def session(file: Path, law: str, params: dict, *, ideal: bool = False, no_lag: bool = False) -> Session:
    sc = Scenario.from_yaml(file)
    dev = sc.device
    if no_lag:
        dev = dataclasses.replace(dev, actuators=tuple(ActuatorSpec(a.max_torque, 0.0, 0.0) for a in dev.actuators))
    lw = make_law(law, dev, sc.path, params, "cone", sc.dt)
    return Session(dev, sc.path, lw, dt=sc.dt, hand=sc.hand, script=sc.script, sensors_ideal=ideal or sc.sensors_ideal,
                   seed=sc.seed, noise=sc.noise, start=sc.start)  # fmt: skip


def cost(steps: int) -> None:
    file = REPO / "scenarios" / "guided_square.yaml"
    print(f"CPU time per step on {file.name}, first {steps} steps, realistic sensors")
    print(f"| {'configuration':44} | law.step median µs | law.step p99 µs | law.step max µs | session step mean µs "
          "| 1 kHz budget used |")  # fmt: skip
    print(f"|{'-' * 46}|--------------------|-----------------|-----------------|----------------------|"
          "-------------------|")  # fmt: skip
    for label, law, params in CONFIGS:
        s = session(file, law, params)
        inner = s.law.step
        times: list[int] = []

        def timed(obs, inner=inner, times=times):
            t0 = time.thread_time_ns()
            out = inner(obs)
            times.append(time.thread_time_ns() - t0)
            return out

        s.law.step = timed  # type: ignore[method-assign]
        n = steps if "chained" not in label else max(steps // 10, 50)  # 10× the cost: fewer steps
        t0 = time.process_time()
        s.run(n)
        per = (time.process_time() - t0) / n
        med = statistics.median(times) / 1e3
        p99, top = percentile(times, 0.99) / 1e3, max(times) / 1e3
        print(f"| {label:44} | {med:18.0f} | {p99:15.0f} | {top:15.0f} | {per * 1e6:20.0f} "
              f"| {per / 1e-3 * 100:16.0f}% |", flush=True)  # fmt: skip


MODES = [  # (label, params) of the predictive law: the real-time options against the default
    ("default (10 candidates, plan every step)", {}),
    ("plan_every 2", {"plan_every": 2}),
    ("plan_every 3", {"plan_every": 3}),
    ("plan_every 4", {"plan_every": 4}),
    ("candidates 1 (cone family, 5)", {"candidates": 1}),
    ("candidates 1, plan_every 2", {"candidates": 1, "plan_every": 2}),
    ("candidates 0 (impedance + cone)", {"candidates": 0}),
]


def percentile(xs: list[float], q: float) -> float:
    """The q-quantile of xs, nearest rank."""
    ys = sorted(xs)
    return ys[min(len(ys) - 1, max(0, math.ceil(q * len(ys)) - 1))]


def modes(drags: list[Path], steps: int | None) -> None:
    """Every mode of MODES on whole guided drags: CPU time of each whole session step (mean,
    p99, max, over all the drags' steps), the most physics-step predictions one step made,
    and the RMS path error per drag next to the default's."""
    print(f"\nPredictive modes on {len(drags)} guided drags, realistic sensors, CPU time of each session step")
    print("(hand, sensors, estimator, law, physics, books); the 1 kHz budget is 1000 µs")
    results = []
    for label, params in MODES:
        times: list[float] = []
        passes: list[int] = []
        rms, viol, human, most = {}, 0, {}, 0
        starts: list[int] = []
        for file in drags:
            starts.append(len(times))
            s = session(file, "predictive", params)
            n = steps or Scenario.from_yaml(file).steps
            for _ in range(n):
                t0 = time.thread_time_ns()
                f = s.step()
                times.append((time.thread_time_ns() - t0) / 1e3)
                most = max(most, int(f.out.extra.get("predictions", 0.0)))
                passes.append(int(f.out.extra.get("prediction_passes", 0.0)))
            rms[file.stem] = math.sqrt(s.tracker.err_sq / s.tracker.n) * 1e3
            human[file.stem] = s.ledger.human_work
            viol += s.ledger.violations
        results.append((label, params, times, passes, rms, human, viol, most))
        worst = max(range(len(times)), key=times.__getitem__)
        at = next(f"{f.stem}:{worst - k0}" for f, k0 in reversed(list(zip(drags, starts))) if worst >= k0)
        print(f"  {label}: mean {statistics.fmean(times):.0f} µs, p99 {percentile(times, 0.99):.0f} µs, "
              f"max {max(times):.0f} µs (step {at}, {passes[worst]} passes)", flush=True)  # fmt: skip
    print("\nCPU µs per session step (depends on the load), and the law's fixed-point passes per step (each an")
    print("exact friction solve: the load-independent measure of its work; ~15-20 µs of CPU a pass here, all included)")
    print("| mode | predictions/step max | mean µs | p99 µs | p99.9 µs | max µs | passes mean | p99 | max | viol. |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, _, times, passes, _, _, viol, most in results:
        print(f"| {label} | {most} | {statistics.fmean(times):.0f} | {percentile(times, 0.99):.0f} | "
              f"{percentile(times, 0.999):.0f} | {max(times):.0f} | {statistics.fmean(passes):.1f} | "
              f"{percentile(passes, 0.99)} | {max(passes)} | {viol} |")  # fmt: skip
    base = results[0][4]
    print("\nRMS path error per drag, mm (× the default's); human work J")
    print("| mode | " + " | ".join(f.stem.removeprefix("guided_") for f in drags) + " |")
    print("|---|" + "---|" * len(drags))
    for label, _, _, _, rms, human, _, _ in results:
        cells = [f"{rms[f.stem]:.3f} ({rms[f.stem] / base[f.stem]:.2f}×) / {human[f.stem]:.2f}" for f in drags]
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)


def achievable(steps: int | None) -> None:
    print("\nActive twin, ideal sensors, no coil lag: steps whose wanted torque no passive actuator set gives")
    print("| drag | steps | outside the set | outside by > 0.1 N·m | twin power τ·θ̇ > 0.01 W |")
    print("|------|-------|-----------------|----------------------|-------------------------|")
    for file in DRAGS:
        s = session(file, "active", {}, ideal=True, no_lag=True)
        cmax = [a.max_torque for a in s.device.actuators]
        n = steps or Scenario.from_yaml(file).steps
        out = far = pos = 0
        for _ in range(n):
            w1, w2 = s.state.omega
            slip = [a1 * w1 + a2 * w2 for a1, a2 in A_COLS]
            f = s.step()
            tau = f.out.tau_desired
            if tau[0] * w1 + tau[1] * w2 > 0.01:  # work no passive set of actuators can do
                pos += 1
            lo, hi = capability.intervals_available(cmax, slip)
            poly = capability.torque_set(lo, hi)
            if not capability.contains(poly, tau, 1e-9):
                out += 1
                if capability.distance_to(poly, tau) > 0.1:
                    far += 1
        print(f"| {file.stem} | {n} | {100 * out / n:.1f} % | {100 * far / n:.1f} % | {100 * pos / n:.1f} % |",
              flush=True)  # fmt: skip


ABLATION_DRAGS = ("offset_circle", "square", "s_curve")
ABLATION = [  # (label, law, params)
    ("impedance + cone, filter", "impedance", {"estimator": 0}),
    ("impedance + cone, kalman", "impedance", {"estimator": 1}),
    ("impedance + cone, kalman + lag comp.", "impedance", {"estimator": 1, "lag_compensation": 1}),
    ("predictive H=1, full set, kalman", "predictive", {"horizon_steps": 1, "estimator": 1}),
    ("predictive H=10, cone family, kalman", "predictive", {"candidates": 1, "estimator": 1}),
    ("predictive H=10, full set, filter", "predictive", {"estimator": 0}),
    ("predictive H=10, full set, kalman", "predictive", {"estimator": 1}),
    ("predictive H=10, full set, kalman + lag comp.", "predictive", {"estimator": 1, "lag_compensation": 1}),
]


def ablation(steps: int) -> None:
    print(f"\nAblation: first {steps} steps of {', '.join(ABLATION_DRAGS)}, realistic sensors")
    print("| configuration | " + " | ".join(f"{d} rms mm / human J" for d in ABLATION_DRAGS) + " | viol. |")
    print("|---|" + "---|" * len(ABLATION_DRAGS) + "---|")
    for label, law, params in ABLATION:
        cells, viol = [], 0
        for d in ABLATION_DRAGS:
            s = session(REPO / "scenarios" / f"guided_{d}.yaml", law, params)
            s.run(min(steps, Scenario.from_yaml(REPO / "scenarios" / f"guided_{d}.yaml").steps))
            cells.append(f"{math.sqrt(s.tracker.err_sq / s.tracker.n) * 1e3:.2f} / {s.ledger.human_work:.2f}")
            viol += s.ledger.violations
        print(f"| {label} | " + " | ".join(cells) + f" | {viol} |", flush=True)


def held(names: tuple[str, ...] = ("figure_eight", "square")) -> None:
    """The drags that miss 1.2×: how long the handle is held off the path at the start, the
    error after it against the twin's over the same span, and the worst 1 s windows."""
    print("\nTime held off the path (predictive) and the error after it, against the active twin")
    for name in names:
        file = REPO / "scenarios" / f"guided_{name}.yaml"
        sc = Scenario.from_yaml(file)
        errs = {}
        for law in ("predictive", "active"):
            s = session(file, law, {})
            errs[law] = [s.step().path_error for _ in range(sc.steps)]
        p, a = errs["predictive"], errs["active"]
        k0 = next((i for i, e in enumerate(p) if e < 0.002), len(p))

        def rms(xs):
            return math.sqrt(sum(e * e for e in xs) / len(xs)) * 1e3 if xs else math.nan

        print(f"{name}: first within 2 mm of the path at t = {k0 * sc.dt:.3f} s; rms before {rms(p[:k0]):.2f} mm, "
              f"after {rms(p[k0:]):.2f} mm (twin over the same span {rms(a[k0:]):.2f} mm); "
              f"whole run {rms(p):.2f} / {rms(a):.2f} mm")  # fmt: skip
        w = int(round(1.0 / sc.dt))
        win = sorted(((rms(p[i : i + w]), rms(a[i : i + w]), i * sc.dt) for i in range(0, len(p) - w + 1, w // 2)),
                     reverse=True)  # fmt: skip
        print("  worst 1 s windows (predictive mm, twin mm, from t s):",
              ", ".join(f"({x:.2f}, {y:.2f}, {t:.1f})" for x, y, t in win[:4]), flush=True)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--steps", type=int, default=2000, help="steps per cost run (default 2000)")
    ap.add_argument("--set-steps", type=int, default=None, help="steps per drag for the set figure (default all)")
    ap.add_argument("--ablation-steps", type=int, default=3000, help="steps per drag of the ablation (default 3000)")
    ap.add_argument("--mode-steps", type=int, default=None, help="steps per drag of the modes (default all)")
    ap.add_argument("--drags", default=None, help="comma-separated drag names for the modes (default all 7)")
    ap.add_argument("--only", choices=["cost", "modes", "set", "ablation", "held"], default=None)
    a = ap.parse_args()
    if a.only in (None, "cost"):
        cost(a.steps)
    if a.only in (None, "modes"):
        names = a.drags.split(",") if a.drags else None
        drags = [f for f in DRAGS if names is None or f.stem.removeprefix("guided_") in names]
        modes(drags, a.mode_steps)
    if a.only in (None, "set"):
        achievable(a.set_steps)
    if a.only in (None, "ablation"):
        ablation(a.ablation_steps)
    if a.only in (None, "held"):
        held()


if __name__ == "__main__":
    main()
