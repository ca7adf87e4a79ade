"""How far two runs of a study agree, row by row: two ``results.csv`` files compared.

    .venv/bin/python tools/compare_results.py A/results.csv B/results.csv

Rows are matched by trial: (phase, condition, user, path file), a path file by the last parts of
its name, as few as tell each file's path files apart and the same number in both (``circle.yaml``;
``a/circle.yaml`` and ``b/circle.yaml`` when a study ran both), so that a study run in another
folder or on another machine matches (the ``path`` column, the path's own ``name:``, can be the
same for two path files). Per condition it prints how many rows are in both, how many
differ in any cell but ``row`` (a row's position in its file, which moves when a study gains or
loses a condition), and the largest relative difference of the headline metrics (RMS and max
path error, human work, progress) and of any numeric column. A relative difference is
|a − b| / max(|a|, |b|, 1e-9·S), S the column's largest magnitude in the first file: a value
that is itself round-off (a path error of 1e-16 m on a path the device holds exactly) is
measured against its column's scale, not against itself.
Use it to check that a rerun (another engine, another chunking, another machine) reproduced
a published study. Exit code 0 when every row is in both files, 1 when some are missing, 2 on
an unreadable file or one with two rows of one trial.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path, PurePath

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pter_lab.errors import InputError  # noqa: E402
from pter_lab.study.outputs import read_csv  # noqa: E402

KEY = ("phase", "condition", "user", "path_file")
"""The columns that say which trial a row is (``path_file`` by its last :func:`depth` parts)."""
POSITION = "row"
"""Not compared: where a trial is in its file, not what it gave (rows are matched by :data:`KEY`)."""
HEADLINE = ("path_error_m.rms", "path_error_m.max", "energy_J.human_work", "progress_m")


def read(file: Path) -> list[dict[str, str]]:
    """The rows of a results CSV that has the :data:`KEY` columns."""
    rows = read_csv(file)
    if rows and not set(KEY) <= set(rows[0]):
        missing = ", ".join(k for k in KEY if k not in rows[0])
        raise InputError(str(file), "header", f"no column {missing}", "a results.csv written by pter-lab study")
    return rows


def _tail(path_file: str, parts: int) -> str:
    return "/".join(PurePath(path_file).parts[-parts:])


def depth(rows: list[dict[str, str]]) -> int:
    """The fewest last parts of a path file's name that tell the rows' path files apart
    (``circle.yaml`` is 1; ``a/circle.yaml`` and ``b/circle.yaml`` need 2)."""
    files = {r["path_file"] for r in rows}
    most = max((len(PurePath(f).parts) for f in files), default=1)
    return next((n for n in range(1, most) if len({_tail(f, n) for f in files}) == len(files)), most)


def keyed(rows: list[dict[str, str]], file: Path, parts: int) -> dict[tuple, dict[str, str]]:
    """``rows`` by trial: :data:`KEY`, the path file by its last ``parts`` parts. Two rows of
    one trial are refused (the second would hide the first)."""
    out: dict[tuple, dict[str, str]] = {}
    first: dict[tuple, int] = {}
    for n, r in enumerate(rows, 1):
        key = tuple(_tail(r[k], parts) if k == "path_file" else r[k] for k in KEY)
        if key in first:
            phase, cond, user, path = key
            raise InputError(str(file), f"data row {n}", f"the trial of data row {first[key]} again (phase "
                             f"{phase!r}, condition {cond!r}, user {user!r}, path file {path!r})",
                             "one row per phase, condition, user and path file")  # fmt: skip
        first[key] = n
        out[key] = r
    return out


def pair(a: Path, b: Path) -> tuple[dict[tuple, dict[str, str]], dict[tuple, dict[str, str]]]:
    """Two results CSVs' rows by trial (:func:`keyed`), their path files by the same number of
    parts: as many as either file needs (a/circle.yaml in each)."""
    rows_a, rows_b = read(a), read(b)
    parts = max(depth(rows_a), depth(rows_b))
    return keyed(rows_a, a, parts), keyed(rows_b, b, parts)


FLOOR = 1e-9
"""Fraction of a column's largest magnitude below which values count as that small."""


def _num(x: str) -> float | None:
    try:
        return float(x)
    except ValueError:
        return None


def scales(rows: dict[tuple, dict[str, str]]) -> dict[str, float]:
    """The largest finite magnitude of each numeric column."""
    out: dict[str, float] = defaultdict(float)
    for r in rows.values():
        for k, v in r.items():
            f = _num(v)
            if f is not None and math.isfinite(f):
                out[k] = max(out[k], abs(f))
    return out


def _rel(x: str, y: str, scale: float = 0.0) -> float | None:
    """|x − y| / max(|x|, |y|, FLOOR·scale) of two cells (0 for equal ones), None if not both
    numbers."""
    if x == y:
        return 0.0
    a, b = _num(x), _num(y)
    if a is None or b is None:
        return None
    if math.isnan(a) and math.isnan(b):
        return 0.0
    den = max(abs(a), abs(b), FLOOR * scale)
    return abs(a - b) / den if den > 0.0 else 0.0


def compare(a: dict[tuple, dict[str, str]], b: dict[tuple, dict[str, str]]) -> dict[str, dict]:
    """Per condition: rows in both, rows differing, the worst relative difference per column."""
    out: dict[str, dict] = defaultdict(lambda: {"rows": 0, "differ": 0, "worst": defaultdict(float), "text": set()})
    scale = scales(a)
    for key in sorted(set(a) & set(b)):
        ra, rb = a[key], b[key]
        c = out[key[1]]
        c["rows"] += 1
        cols = [k for k in ra if k in rb and k != POSITION]
        if any(ra[k] != rb[k] for k in cols):
            c["differ"] += 1
        for k in cols:
            d = _rel(ra[k], rb[k], scale.get(k, 0.0))
            if d is None:
                c["text"].add(k)
            elif d > c["worst"][k]:
                c["worst"][k] = d
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    args = ap.parse_args(argv)
    try:
        a, b = pair(args.a, args.b)
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    only_a, only_b = len(set(a) - set(b)), len(set(b) - set(a))
    print(f"{len(a)} rows in {args.a}, {len(b)} in {args.b}; {len(set(a) & set(b))} in both, "
          f"{only_a} only in the first, {only_b} only in the second")  # fmt: skip
    heads = " ".join(f"{h:>20}" for h in HEADLINE)
    print(f"\n{'condition':<48} {'rows':>5} {'differ':>6} {heads} {'worst column':>36}")
    for cond, c in compare(a, b).items():
        w = c["worst"]
        cells = " ".join(f"{w.get(h, 0.0):>20.2e}" for h in HEADLINE)
        col, val = max(w.items(), key=lambda kv: kv[1], default=("-", 0.0))
        col = col if val > 0.0 else "-"
        text = f"  text differs: {', '.join(sorted(c['text']))}" if c["text"] else ""
        print(f"{cond:<48} {c['rows']:>5} {c['differ']:>6} {cells} {col:>26} {val:9.2e}{text}")
    return 1 if only_a or only_b else 0


if __name__ == "__main__":
    raise SystemExit(main())
