"""Speed of the simulation loop and of the friction solver (a benchmark, not a test).

Prints: session steps per second for `manual` (realistic sensors, no trace) and for every
law with the `cone` translator, on the same guided drags (a line: cheap path projection; the
figure-eight spline: the dearest one); and the friction solver's median
time next to scipy.optimize.lsq_linear's on the same random problems.
Run: python benchmarks/bench_physics.py [--steps N] [--problems N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import lsq_linear

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pter_lab.control import LAWS  # noqa: E402
from pter_lab.physics.friction import A_COLS, solve  # noqa: E402
from pter_lab.scenario import Scenario  # noqa: E402
from pter_lab.session import Session  # noqa: E402


def session_rate(law: str, translator: str | None, steps: int, scenario: str) -> float:
    sc = Scenario.from_yaml(REPO / "scenarios" / f"guided_{scenario}.yaml")
    params = {"brake1": 0.3, "brake2": 0.2, "clutch_direct": 0.5, "clutch_inverting": 0.1} if law == "manual" else None
    best = 0.0
    for _ in range(3):  # best of three: the machine is shared
        s = Session.from_scenario(sc, law=law, translator=translator)
        if params:
            s.law.p.update(params)
        t0 = time.perf_counter()
        s.run(steps)
        best = max(best, steps / (time.perf_counter() - t0))
    return best


def friction_times(n: int) -> tuple[float, float]:
    """Median µs per solve, ours and lsq_linear's, each timed in its own loop over the same problems."""
    rng = np.random.default_rng(0)
    A = np.array(A_COLS).T
    problems = []
    for _ in range(n):
        m11, m22 = rng.uniform(0.03, 0.08, 2)
        m12 = rng.uniform(-0.3, 0.3) * np.sqrt(m11 * m22)
        vs = rng.normal(0, 1, 2)
        w = rng.uniform(0, 0.006, 4)
        # Python floats, as the session passes them (numpy scalars make pure-Python math slower)
        problems.append((float(m11), float(m12), float(m22), float(vs[0]), float(vs[1]), tuple(map(float, w))))
    ours, ref = [], []
    for p in problems:
        t0 = time.perf_counter()
        solve(*p)
        ours.append(time.perf_counter() - t0)
    for m11, m12, m22, v1, v2, w in problems:
        t0 = time.perf_counter()
        L = np.linalg.cholesky(np.array([[m11, m12], [m12, m22]]))
        lsq_linear(np.linalg.solve(L, A), -L.T @ np.array([v1, v2]), bounds=(-np.array(w), np.array(w)), method="bvls")
        ref.append(time.perf_counter() - t0)
    return statistics.median(ours) * 1e6, statistics.median(ref) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--problems", type=int, default=5000)
    ap.add_argument("--scenarios", default="straight_line,figure_eight", help="guided drags to time (comma-separated)")
    args = ap.parse_args()
    for scenario in args.scenarios.split(","):
        print(f"guided_{scenario}, session steps/s (realistic sensors, no trace, best of 3, {args.steps} steps):")
        base = session_rate("manual", None, args.steps, scenario)
        print(f"  {'manual':<20} {base:9.0f} steps/s   {1e6 / base:6.1f} µs/step   1.00× manual's cost")
        for name, cls in LAWS.items():
            if name == "manual":
                continue
            tr = "cone" if cls.uses_translator else None
            r = session_rate(name, tr, args.steps, scenario)
            label = f"{name}+cone" if tr else name
            print(f"  {label:<20} {r:9.0f} steps/s   {1e6 / r:6.1f} µs/step   {base / r:4.2f}× manual's cost")
    ours, ref = friction_times(args.problems)
    print(f"friction step, median over {args.problems} random problems (no stops)")
    print(f"  exact solver     {ours:7.1f} µs")
    print(f"  lsq_linear bvls  {ref:7.1f} µs   ({ref / ours:.1f}× slower)")


if __name__ == "__main__":
    main()
