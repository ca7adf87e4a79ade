"""CPU time of the study throughput case, in this process, on this checkout and on another.

The work is ``benchmarks/studies/throughput.yaml`` (200 users × 10 conditions × 1 path, 8 s
at 1 ms; ``--duration`` shortens the trials) run by ``run_study(..., engine="batch")`` in
process: the sum of every chunk's CPU time, without Dask's start or two workers' overlap, so
two checkouts' figures compare what their code costs. With ``--baseline DIR`` the same work
runs on the checkout in DIR too (``PYTHONPATH=DIR``, its own ``pter_lab``), the two
alternating ``--repeat`` times, so both see the same machine state (this machine's speed
drifts by 30 % and more within an hour).

``--by-law`` prints instead where the work goes: each law's main-phase trials (every condition
of the law in one batch, as the study's batch chunks hold them) run by the batch engine in this
process, their CPU seconds and share of the whole.

Run: .venv/bin/python benchmarks/bench_study_cpu.py [--duration 3] [--baseline DIR] [--repeat 2]
     .venv/bin/python benchmarks/bench_study_cpu.py --by-law [--duration 1]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = """
import sys, tempfile, time
from pathlib import Path
import pter_lab
from pter_lab.study.run import run_study
from pter_lab.study.spec import StudySpec
spec = StudySpec.from_yaml(Path(sys.argv[1])).with_overrides(duration=float(sys.argv[2]))
with tempfile.TemporaryDirectory() as out:
    c0 = time.process_time()
    run_study(spec, out, progress=False, engine="batch")
    print(time.process_time() - c0, Path(pter_lab.__file__).parent.parent)
"""


def cpu_seconds(checkout: Path, duration: float) -> float:
    """CPU s of the throughput study on ``checkout``'s pter_lab (a child process)."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    r = subprocess.run([sys.executable, "-c", CHILD, str(ROOT / "benchmarks" / "studies" / "throughput.yaml"),
                        str(duration)], cwd=checkout, env=env, capture_output=True, text=True, check=True)  # fmt: skip
    secs, where = r.stdout.split()
    if Path(where).resolve() != checkout.resolve():
        raise SystemExit(f"the child imported pter_lab from {where}, not {checkout}")
    return float(secs)


def by_law(duration: float) -> None:
    """CPU s of each law's trials of the throughput study on the batch engine (this process)."""
    import time

    from pter_lab.study.batch_engine import BatchEngine
    from pter_lab.study.runner import make_trials
    from pter_lab.study.spec import StudySpec

    spec = StudySpec.from_yaml(ROOT / "benchmarks" / "studies" / "throughput.yaml").with_overrides(duration=duration)
    laws: dict[str, list] = {}
    for c in spec.conditions:
        laws.setdefault(c.law, []).append(c)
    took = {}
    for law, conds in laws.items():
        BatchEngine().run_chunk(make_trials(spec, "main", conds, range(2)))  # imports, numba's compile or cache
        trials = make_trials(spec, "main", conds, range(spec.users))
        c0 = time.process_time()
        BatchEngine().run_chunk(trials)
        took[law] = (time.process_time() - c0, len(trials))
    total = sum(t for t, _ in took.values())
    steps = round(duration / spec.dt)
    for law, (t, n) in took.items():
        rate = n * steps / t
        print(f"  {law:15} {n:4} trials  {t:7.2f} CPU s  {t / total:6.1%}  {rate:9,.0f} session-steps per CPU s")
    print(f"  {'all':15} {sum(n for _, n in took.values()):4} trials  {total:7.2f} CPU s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=3.0, help="seconds per trial (the file's: 8)")
    ap.add_argument("--baseline", type=Path, help="another pter-lab checkout to time on the same work")
    ap.add_argument("--repeat", type=int, default=2, help="alternating runs of each checkout")
    ap.add_argument("--by-law", action="store_true", help="each law's share of the work (this checkout)")
    a = ap.parse_args()
    if not 0.01 <= a.duration <= 8.0:
        ap.error(f"--duration: found {a.duration:g}, expected seconds from 0.01 to 8")
    spec_steps = 200 * 10 * round(a.duration / 0.001)
    print(f"throughput study, {a.duration:g} s trials ({spec_steps / 1e6:.1f} M session-steps), in process, "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")  # fmt: skip
    if a.by_law:
        by_law(a.duration)
        return
    for k in range(a.repeat):
        order = [ROOT] if a.baseline is None else ([a.baseline, ROOT] if k % 2 == 0 else [ROOT, a.baseline])
        got = {str(c): cpu_seconds(c, a.duration) for c in order}
        line = ", ".join(f"{'this checkout' if c == str(ROOT) else c}: {v:.1f} CPU s" for c, v in got.items())
        if a.baseline is not None:
            line += f" (baseline ÷ this: {got[str(a.baseline)] / got[str(ROOT)]:.2f}×)"
        print(f"  run {k + 1}: {line}")


if __name__ == "__main__":
    main()
