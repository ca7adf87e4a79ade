"""What holds the best passive law back against the active twin, in a study's results.csv.

    .venv/bin/python tools/passivity_gap.py out/passive_laws_full/results.csv [--passive predictive+cone]

Per path, over the held-out users: the mean RMS path error of the best passive condition (or
the one named) and of the ``active`` twin, their ratio, and the same ratio for users split at
the median of each simulated-person parameter that can hold a passive device back (off-path
intent, wander, speed, visual delay), with Spearman's rank correlation (scipy.stats) between
the parameter and the user's own ratio. A passive device can resist or redirect motion but
never push the handle back onto the path: where the ratio grows with ``intent_rate`` the
person's pushes away from the path are what it cannot undo.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np
from scipy import stats

PARAMS = ("intent_rate", "intent_force", "wander", "speed", "delay")


def load(file: Path) -> list[dict[str, str]]:
    with open(file, newline="", encoding="utf-8") as fh:
        return [r for r in csv.DictReader(fh) if r["phase"] == "main"]


def rms_by(rows, cond: str, path: str) -> dict[int, float]:
    return {int(r["user"]): 1e3 * float(r["path_error_m.rms"]) for r in rows
            if r["condition"] == cond and r["path_file"] == path}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--passive", help="the passive condition to compare (default: the best on each path)")
    a = ap.parse_args(argv)
    rows = load(a.results)
    laws = {r["condition"]: r["law"] for r in rows}
    twin = next((c for c, law in laws.items() if law == "active"), None)
    if twin is None:
        print(f"{a.results}: no condition with law 'active'", file=sys.stderr)
        return 2
    users = {int(r["user"]): r for r in rows}
    for path in sorted({r["path_file"] for r in rows}, key=lambda p: Path(p).stem):
        act = rms_by(rows, twin, path)
        means = {c: np.mean(list(rms_by(rows, c, path).values())) for c, law in laws.items() if law != "active"}
        best = a.passive or min(means, key=means.get)
        pas = rms_by(rows, best, path)
        ids = sorted(set(pas) & set(act))
        ratio = np.array([pas[u] / act[u] for u in ids])
        p_mean, a_mean = np.mean([pas[u] for u in ids]), np.mean([act[u] for u in ids])
        print(f"\n{Path(path).stem}: {best} {p_mean:.2f} mm, {twin} {a_mean:.2f} mm, ratio of means "
              f"{p_mean / a_mean:.2f}x ({len(ids)} users)")  # fmt: skip
        print(f"  {'parameter':<14} {'users below median':>26} {'users above median':>26}   Spearman rho (p)")
        for name in PARAMS:
            x = np.array([float(users[u][f"user.{name}"]) for u in ids])
            lo = x <= np.median(x)
            cells = []
            for sel in (lo, ~lo):
                pm = np.mean([pas[u] for u, s in zip(ids, sel) if s])
                am = np.mean([act[u] for u, s in zip(ids, sel) if s])
                cells.append(f"{pm:6.2f} / {am:5.2f} = {pm / am:4.2f}x")
            rho = stats.spearmanr(x, ratio)
            print(f"  {name:<14} {cells[0]:>26} {cells[1]:>26}   {rho.statistic:+.2f} ({rho.pvalue:.1e})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
