"""Paired comparison of two conditions of a study's results.csv, with the study's own statistics.

    .venv/bin/python tools/paired.py out/passive_laws/results.csv impedance+cone impedance+geometric
    .venv/bin/python tools/paired.py RESULTS A B --metric human_work_J --path square

Over the held-out users (rows of phase ``main``) who have both conditions, each user's value
being its mean over the paths (or the one ``--path`` named by its stem): the two means, the
mean difference A − B with its 95 % BCa bootstrap CI, and the two-sided Wilcoxon signed-rank p
of the paired differences (uncorrected: one comparison, not the report's Holm family). The
report compares every condition with its baseline only; this answers "do these two differ?"
where overlapping per-condition intervals cannot (they ignore the pairing).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from pter_lab.study import stats
from pter_lab.study.outputs import read_csv
from pter_lab.study.spec import METRICS


def load(file: Path) -> list[dict]:
    """The ``main`` rows (read as ``study export`` reads the file), numbers as floats (an empty
    cell: None)."""
    rows = [r for r in read_csv(file) if r["phase"] == "main"]
    cols = {col for col, _, _ in METRICS.values()}
    for r in rows:
        for c in cols:
            r[c] = float(r[c]) if r.get(c) not in (None, "") else None
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("a", help="condition A (as in results.csv's condition column)")
    ap.add_argument("b", help="condition B")
    ap.add_argument("--metric", default="rms_error_mm", choices=tuple(METRICS))
    ap.add_argument("--path", help="one path, by its file's stem (default: each user's mean over the paths)")
    a = ap.parse_args(argv)
    try:
        rows = load(a.results)
    except (OSError, KeyError, ValueError) as err:
        print(f"{a.results}: not a study's results.csv ({err})", file=sys.stderr)
        return 2
    if a.path is not None:
        rows = [r for r in rows if Path(r["path_file"]).stem == a.path]
    found = sorted({r["condition"] for r in rows})
    for name in (a.a, a.b):
        if name not in found:
            print(f"{a.results}: no condition {name!r} (found: {', '.join(found) or 'none'})", file=sys.stderr)
            return 2
    if a.a == a.b:
        print(f"{a.results}: condition {a.a!r} given twice (expected two conditions to compare)", file=sys.stderr)
        return 2
    col, scale, label = METRICS[a.metric]
    values = stats.per_user(rows, col, scale)
    common = set(values.get(a.a, {})) & set(values.get(a.b, {}))  # both means over the same users, as the difference
    both = stats.compare({c: {u: values[c][u] for u in common} for c in (a.a, a.b) if c in values}, [a.b, a.a], a.b)
    out, base = both[a.a], both[a.b]

    def f(x: float | None) -> str:
        return "—" if x is None or not math.isfinite(x) else f"{x:.4g}"

    lo, hi = out["diff_ci95"]
    p = out["p_wilcoxon"]
    print(f"{label}, {a.path or 'mean over the paths'}, {out['n_pairs']} users with both")
    print(f"  {a.a}: {f(out['mean'])}   {a.b}: {f(base['mean'])}")
    print(f"  {a.a} − {a.b}: {f(out['diff_mean'])} [{f(lo)}, {f(hi)}] (95 % BCa CI), "
          f"Wilcoxon p = {'—' if p is None else f'{p:.2g}'} (uncorrected)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
