"""Regenerate the README's results table (run: make results).

Runs every bundled guided drag under the laws and translators below, writes the rows to
results/results.json and the table between the README's `results:start/end` markers. Wall
times are left out of both, so a rerun on unchanged code leaves the table unchanged.
"""

from __future__ import annotations

import json
from pathlib import Path

from pter_lab.compare import compare, format_table

REPO = Path(__file__).resolve().parent.parent

RUNS = [  # (law, translators)
    ("free", None),
    ("damping", None),
    ("force", ["cone"]),
    ("velocity_field", ["cone"]),
    ("impedance", ["cone", "geometric", "naive"]),
    ("direct", None),
    ("predictive", ["cone"]),
    ("active", None),
]


def main() -> None:
    files = sorted(str(p.relative_to(REPO)) for p in (REPO / "scenarios").glob("guided_*.yaml"))
    rows = []
    for law, trs in RUNS:
        rows += compare(files, [law], trs, progress=True)
    rows.sort(key=lambda m: (m["file"], [r[0] for r in RUNS].index(m["law"]), m["translator"] or ""))
    for m in rows:  # wall times change from run to run: kept out of the tracked files
        del m["wall_time_s"]
    out = REPO / "results"
    out.mkdir(exist_ok=True)
    (out / "results.json").write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    table = format_table(rows, wall=False)
    readme = REPO / "README.md"
    text = readme.read_text(encoding="utf-8")
    a, b = "<!-- results:start -->", "<!-- results:end -->"
    head, rest = text.split(a, 1)
    _, tail = rest.split(b, 1)
    readme.write_text(f"{head}{a}\n{table}\n{b}{tail}", encoding="utf-8")
    print(table)


if __name__ == "__main__":
    import argparse

    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
