"""Median time per call of each torque translator over 10,000 random problems.

Problems: slip signs ±1 (10 % zeros), capacities uniform in [0, 6] N·m, desired torques
uniform in [−10, 10]² N·m (about one in nine inside the achievable set). For comparison, the
nearest achievable torque by ``scipy.optimize.lsq_linear`` (BVLS) on the same problems.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_translators.py [n]
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from scipy.optimize import lsq_linear

from pter_lab.control.translators import TRANSLATORS
from pter_lab.physics.friction import A_COLS


def problems(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        d = tuple(float(x) for x in rng.choice([-1.0, 0.0, 1.0], 4, p=[0.45, 0.1, 0.45]))
        c = tuple(float(x) for x in rng.uniform(0.0, 6.0, 4))
        tau = tuple(float(x) for x in rng.uniform(-10.0, 10.0, 2))
        out.append((tau, d, c))
    return out


def median_us(fn, probs) -> float:
    times = []
    clock = time.perf_counter_ns
    for p in probs:
        t0 = clock()
        fn(*p)
        times.append(clock() - t0)
    return statistics.median(times) / 1000.0


def lsq(tau, d, c):
    act = [i for i in range(4) if d[i] != 0.0 and c[i] > 0.0]
    if not act:
        return (0.0, 0.0)
    R = np.array([[-d[i] * A_COLS[i][0] for i in act], [-d[i] * A_COLS[i][1] for i in act]])
    res = lsq_linear(R, np.array(tau), bounds=(np.zeros(len(act)), np.array([c[i] for i in act])), method="bvls")
    return R @ res.x


def main(n: int = 10_000) -> None:
    probs = problems(n)
    for name, tr in TRANSLATORS.items():
        median_us(tr.translate, probs[:500])  # warm up
        us = median_us(tr.translate, probs)
        reach = sum(tr.translate(*p).reachable for p in probs)
        print(f"{name:10s} {us:8.2f} µs/call (median)   reachable {reach}/{n}")
    us = median_us(lsq, probs)
    print(f"{'lsq_linear':10s} {us:8.2f} µs/call (median)   (nearest point only, for comparison)")


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("n", nargs="?", type=int, default=10_000, help="random problems (default 10,000)")
    main(ap.parse_args().n)
