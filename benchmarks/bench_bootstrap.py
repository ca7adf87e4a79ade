"""The study intervals' resampling noise and cost (not a test): how far a BCa interval's ends
move with the generator's seed, in standard errors of the mean, and the CPU time of one interval.

    .venv/bin/python benchmarks/bench_bootstrap.py                       # 200 gamma-distributed values
    .venv/bin/python benchmarks/bench_bootstrap.py --results out/passive_laws/results.csv --condition free

For each number of resamples: the SD over ``--seeds`` seeds of the low and high ends of the
95 % BCa interval of the mean (``scipy.stats.bootstrap``, as :func:`pter_lab.study.stats.mean_ci`
computes it), divided by the standard error s/√n, and the mean CPU time of one interval. With
``--results``: the values are the held-out users' RMS path error (mm, each user's mean over the
paths) under ``--condition``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pter_lab.study import stats as study_stats  # noqa: E402
from pter_lab.study.outputs import read_csv  # noqa: E402


def values(results: Path | None, condition: str) -> np.ndarray:
    if results is None:
        return np.random.default_rng(1).gamma(3.0, 4.0, 200)
    rows = [dict(r, **{"path_error_m.rms": float(r["path_error_m.rms"])}) for r in read_csv(results)
            if r["phase"] == "main"]  # fmt: skip
    per = study_stats.per_user(rows, "path_error_m.rms", 1e3).get(condition)
    if not per:
        raise SystemExit(f"{results}: no condition {condition!r}")
    return np.array([per[u] for u in sorted(per)])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", type=Path)
    ap.add_argument("--condition", default="free")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--resamples", type=int, nargs="+", default=[2000, study_stats.N_RESAMPLES])
    a = ap.parse_args()
    x = values(a.results, a.condition)
    se = float(np.std(x, ddof=1) / np.sqrt(len(x)))
    print(f"{len(x)} values, mean {x.mean():.4g}, standard error {se:.4g}; {a.seeds} seeds per row")
    for n in a.resamples:
        ends, cpu = [], 0.0
        for seed in range(a.seeds):
            t = time.process_time()
            r = stats.bootstrap((x,), np.mean, n_resamples=n, method="BCa", rng=np.random.default_rng(seed))
            cpu += time.process_time() - t
            ends.append((r.confidence_interval.low, r.confidence_interval.high))
        sd = np.std(np.array(ends), axis=0, ddof=1) / se
        print(f"  {n:>6,} resamples: SD of the ends over seeds {sd[0]:.3f} / {sd[1]:.3f} standard errors "
              f"(low / high), {1e3 * cpu / a.seeds:.1f} ms CPU an interval")  # fmt: skip


if __name__ == "__main__":
    main()
