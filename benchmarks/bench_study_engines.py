"""CPU time of study work on the scalar and the batch engine, and how far their rows differ.

The work is the trials ``pter-lab study`` builds for ``studies/passive_laws.yaml`` with
``--users N`` (main phase) for one condition, cut into chunks as the runner does
(``pter_lab.study.runner.chunks``):

* ``scalar``: one scalar ``Session`` per trial (chunks of ``--chunk`` users on one path);
* ``batch, one path``: the batch engine on the scalar chunking (one ``BatchSession`` of
  ``--chunk`` members per path), the way the study ran on the batch engine before its chunks
  held every path;
* ``batch``: the batch engine on its own chunking (one condition on every path for at least
  ``BATCH_MIN_USERS`` users per chunk: one ``BatchSession`` of users × paths members).

Prints CPU seconds (``time.process_time``: the machine is shared, so wall time would mean
little), session-steps per CPU second, the speed-up against the scalar engine, and the largest
difference between the batch rows and the scalar rows: relative (1e-12 floor), except the
energy balance's round-off books (``BOOKS``), compared in joules.

``--baseline DIR`` also times the batch engine of another checkout of pter-lab (e.g.
``git worktree add /tmp/before <commit>``) on the same work, alternating with this one, and
prints the before/after CPU ratio (both on the same machine state).
``--profile`` prints where a batch step's time goes, by stage, at ``--profile-n`` members.

Run: .venv/bin/python benchmarks/bench_study_engines.py [--users 10 200] [--duration 0.5]
     [--chunk 10] [--no-scalar] [--baseline DIR] [--profile [--profile-n 150 600 10000]]
     PYTHONPATH=DIR .venv/bin/python benchmarks/bench_study_engines.py --users --profile
         (the per-stage profile of another checkout's batch engine)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STUDY = ROOT / "studies" / "passive_laws.yaml"
LAWS = (("damping", None), ("impedance", "cone"))


def trials_for(users: int, duration: float, law: str, translator: str | None, path_index: int | None = None) -> list:
    """The main-phase trials of one condition (every path, or one)."""
    from pter_lab.study.runner import make_trials
    from pter_lab.study.spec import StudySpec

    spec = StudySpec.from_yaml(STUDY).with_overrides(users=users, duration=duration)
    cond = [c for c in spec.conditions if (c.law, c.translator) == (law, translator)]
    out = make_trials(spec, "main", cond, range(users))
    return [t for t in out if path_index is None or t.path_index == path_index]


def chunk(users: int, duration: float, law: str, translator: str | None) -> list:
    """``users`` trials of one condition on the offset circle (path 1), users from 0."""
    from pter_lab.study.runner import make_trials
    from pter_lab.study.spec import StudySpec

    spec = StudySpec.from_yaml(STUDY).with_overrides(users=users, duration=duration)
    cond = [c for c in spec.conditions if (c.law, c.translator) == (law, translator)]
    return [t for t in make_trials(spec, "main", cond, range(users)) if t.path_index == 1]


# the energy balance's round-off books (what the balance fails to close by, ~1e-16 J per step):
# their leading digits are round-off, so they are compared in joules, not relatively
BOOKS = ("energy_J.residual", "energy_J.created_total", "energy_J.created_max_step")


def differences(a: list[dict], b: list[dict]) -> tuple[float, float]:
    """(largest relative difference of the other floats, largest difference of the books in J)."""
    rel = books = 0.0
    for ra, rb in zip(a, b):
        for k, x in ra.items():
            y = rb[k]
            if not (isinstance(x, float) and isinstance(y, float) and math.isfinite(x)) or x == y:
                continue
            if k in BOOKS:
                books = max(books, abs(x - y))
            else:
                rel = max(rel, abs(x - y) / max(abs(x), abs(y), 1e-12))
    return rel, books


def run_work(trials: list, engine: str, chunking: str, size: int) -> tuple[list[dict], float]:
    """Rows (in trial order) and CPU seconds of ``trials`` cut as ``chunking`` ("scalar" or "batch")."""
    from pter_lab.study.runner import chunks
    from pter_lab.study.trials import run_chunk

    work = chunks(trials, size, chunking) if chunking != "scalar" else chunks(trials, size)
    where = {id(t): i for i, t in enumerate(trials)}
    rows: list = [None] * len(trials)
    t0 = time.process_time()
    for c in work:
        for t, r in zip(c, run_chunk(c, engine)):
            rows[where[id(t)]] = r
    return rows, time.process_time() - t0


def _child(args: argparse.Namespace) -> None:
    """In a --baseline subprocess: CPU seconds of the batch engine on one measurement (JSON)."""
    law, tr = args.child_law, args.child_translator or None
    trials = trials_for(args.child_users, args.duration, law, tr)
    from pter_lab.study import runner

    chunking = "batch" if hasattr(runner, "BATCH_MIN_USERS") and args.child_chunking == "batch" else "scalar"
    _, cpu = run_work(trials, "batch", chunking, args.chunk)
    print(json.dumps({"cpu": cpu, "chunking": chunking}))


def child_cpu(tree: Path, users: int, duration: float, law: str, tr: str | None, chunking: str, size: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child-law", law, "--child-translator", tr or "",
           "--child-users", str(users), "--child-chunking", chunking, "--duration", str(duration),
           "--chunk", str(size)]  # fmt: skip
    out = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(f"--baseline run in {tree} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def study_session(n: int, law: str, tr: str | None, noise: str = "mt19937"):
    """One BatchSession of ``n`` members of the bundled study (simulated users, the condition on
    every path), as the study's batch engine builds them; ``noise``: the sensors' generator."""
    from dataclasses import replace

    from pter_lab.batch.session import BatchSession

    trials = trials_for(math.ceil(n / 3), 1.0, law, tr)[:n]
    return BatchSession.from_scenarios([replace(t.scenario(), noise=noise) for t in trials])


def profile_study(n: int, law: str, tr: str | None, steps: int) -> dict[str, float]:
    """Seconds per step by stage of one BatchSession of ``n`` study members (every path)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_batch import profile_session

    return profile_session(study_session(n, law, tr), steps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--users", type=int, nargs="*", default=[10, 200],
                    help="users per condition (main phase); none: only the --profile")  # fmt: skip
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--chunk", type=int, default=10, help="the study's chunk (users); the bundled study's is 10")
    ap.add_argument("--no-scalar", action="store_true", help="skip the scalar engine (and the row comparison)")
    ap.add_argument("--baseline", type=Path, help="another pter-lab checkout to time the batch engine of")
    ap.add_argument("--profile", action="store_true", help="per-stage profile of a batch step")
    ap.add_argument("--profile-n", type=int, nargs="+", default=[200, 10_000])
    ap.add_argument("--child-law", help=argparse.SUPPRESS)
    ap.add_argument("--child-translator", help=argparse.SUPPRESS)
    ap.add_argument("--child-users", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--child-chunking", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child_law:
        _child(args)
        return
    from pter_lab.study import runner

    min_users = getattr(runner, "BATCH_MIN_USERS", "?")  # a --profile of an older checkout has none
    print(f"load average {os.getloadavg()[0]:.1f} at start ({os.cpu_count()} cores); CPU seconds, one process")
    for n in args.users:
        for law, tr in LAWS:
            name = law + (f"+{tr}" if tr else "")
            trials = trials_for(n, args.duration, law, tr)
            steps = len(trials) * round(args.duration / trials[0].dt)
            print(f"\n{name}, {n} users x 3 paths x {args.duration} s = {steps:,} session-steps "
                  f"(chunk {args.chunk}; batch chunks of max(chunk, {min_users}) users x 3 paths)")  # fmt: skip
            res = {}
            if not args.no_scalar:
                res["scalar"] = run_work(trials, "scalar", "scalar", args.chunk)
            res["batch, one path"] = run_work(trials, "batch", "scalar", args.chunk)
            res["batch"] = run_work(trials, "batch", "batch", args.chunk)
            for label, (rows, cpu) in res.items():
                line = f"  {label:16s} {cpu:8.1f} CPU s  {steps / cpu:10,.0f} session-steps/CPU s"
                if "scalar" in res and label != "scalar":
                    rel, books = differences(res["scalar"][0], rows)
                    line += f"  {res['scalar'][1] / cpu:5.2f}x scalar; rows vs scalar: {rel:.1e} rel, "
                    line += f"books {books:.1e} J"
                print(line, flush=True)
            if args.baseline:
                for chunking in ("scalar", "batch"):
                    before = child_cpu(args.baseline, n, args.duration, law, tr, chunking, args.chunk)
                    after = child_cpu(ROOT, n, args.duration, law, tr, chunking, args.chunk)
                    print(f"  batch engine, {chunking} chunking: before ({args.baseline}, its "
                          f"{before['chunking']} chunking) {before['cpu']:.1f} CPU s, after {after['cpu']:.1f} CPU s: "
                          f"{before['cpu'] / after['cpu']:.2f}x", flush=True)  # fmt: skip
    if args.profile:
        for n in args.profile_n:
            for law, tr in LAWS:
                prof = profile_study(n, law, tr, 50 if n >= 5000 else 100)
                tot = sum(prof.values())
                parts = ", ".join(f"{k} {1e3 * v:.2f}" for k, v in prof.items() if v > 0.0)
                name = law + (f"+{tr}" if tr else "")
                print(f"profile {name}, {n:,} study members: {1e3 * tot:.2f} ms/step = {parts} (ms, CPU)")
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
