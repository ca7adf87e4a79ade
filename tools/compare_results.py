"""How far two runs of a study agree, row by row: two ``results.csv`` files compared.

    .venv/bin/python tools/compare_results.py A/results.csv B/results.csv

Rows are matched by trial: (phase, condition, user, path file), a path file by the last parts of
its name, as few as tell each file's path files apart and the same number in both (``circle.yaml``;
``a/circle.yaml`` and ``b/circle.yaml`` when a study ran both), so that a study run in another
folder or on another machine matches (the ``path`` column, the path's own ``name:``, can be the
same for two path files). Per phase (``main``, the reported users; ``train``, a sweep's training
users) and condition, each phase's rows apart, it prints how many rows are in both, how many
differ in any cell but ``row`` (a row's position in its file, which moves when a study gains or
loses a condition), and the largest relative difference of the headline metrics (RMS and max
path error, human work, progress) and of any numeric column. A relative difference is
|a − b| / max(|a|, |b|, 1e-9·S), S the column's largest magnitude in the first file: a value
that is itself round-off (a path error of 1e-16 m on a path the device holds exactly) is
measured against its column's scale, not against itself. Two NaNs are equal; a NaN or an
infinity against another value differs by ``nan`` (no relative difference measures it), the
worst of all, and the row names the column and the two values (``progress_m 0.0123 vs nan``). A headline
column with no number to compare (not in both files, or text) shows ``-``. Columns in only one
file are named, per file, and not compared.
Use it to check that a rerun (another engine, another chunking, another machine) reproduced
a published study. Exit code 0 when every row and every column is in both files (cells may
still differ: the table says by how much), 1 when a row or a column is in only one of them, 2
on an unreadable file or one with two rows of one trial (named by their lines in the file,
the header line 1).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections import defaultdict
from pathlib import Path, PurePath

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pter_lab.config import MAX_CSV_LINE, open_regular, text_lines  # noqa: E402
from pter_lab.errors import InputError, printable  # noqa: E402
from pter_lab.study.outputs import MAX_RESULTS_BYTES, read_csv  # noqa: E402

KEY = ("phase", "condition", "user", "path_file")
"""The columns that say which trial a row is (``path_file`` by its last :func:`depth` parts)."""
POSITION = "row"
"""Not compared: where a trial is in its file, not what it gave (rows are matched by :data:`KEY`)."""
HEADLINE = ("path_error_m.rms", "path_error_m.max", "energy_J.human_work", "progress_m")
EXPECTED = "a results.csv written by pter-lab study"


def read(file: Path) -> list[dict[str, str]]:
    """The rows of a results CSV that has the :data:`KEY` columns."""
    rows = read_csv(file)
    if rows and not set(KEY) <= set(rows[0]):
        missing = ", ".join(k for k in KEY if k not in rows[0])
        raise InputError(str(file), "header", f"no column {missing}", EXPECTED)
    return rows


def layout(file: Path) -> tuple[list[str], list[int]]:
    """The header of a results CSV (read by :func:`read`) and the line each of its rows starts
    on, counted as a user opening the file counts them: the header is line 1, a blank line is
    one (:func:`read` skips it), a cell holding a line break spans two."""
    source = str(file)
    with open_regular(file, source, EXPECTED, MAX_RESULTS_BYTES) as fh:
        reader = csv.reader(text_lines(fh, source, EXPECTED, MAX_RESULTS_BYTES, MAX_CSV_LINE))
        try:
            header = next(reader, [])
            starts: list[int] = []
            end = reader.line_num
            for cells in reader:
                if cells:
                    starts.append(end + 1)
                end = reader.line_num
        except csv.Error as exc:
            raise InputError(source, f"line {reader.line_num}", f"a malformed CSV row ({exc})", EXPECTED) from None
    return header, starts


def _tail(path_file: str, parts: int) -> str:
    return "/".join(PurePath(path_file).parts[-parts:])


def depth(rows: list[dict[str, str]]) -> int:
    """The fewest last parts of a path file's name that tell the rows' path files apart
    (``circle.yaml`` is 1; ``a/circle.yaml`` and ``b/circle.yaml`` need 2)."""
    files = {r["path_file"] for r in rows}
    most = max((len(PurePath(f).parts) for f in files), default=1)
    return next((n for n in range(1, most) if len({_tail(f, n) for f in files}) == len(files)), most)


def keyed(rows: list[dict[str, str]], file: Path, parts: int) -> dict[tuple, dict[str, str]]:
    """``rows`` (:func:`read` of ``file``) by trial: :data:`KEY`, the path file by its last
    ``parts`` parts. Two rows of one trial are refused (the second would hide the first), named
    by their lines in ``file``."""
    out: dict[tuple, dict[str, str]] = {}
    first: dict[tuple, int] = {}
    for n, r in enumerate(rows):
        key = tuple(_tail(r[k], parts) if k == "path_file" else r[k] for k in KEY)
        if key in first:
            starts = layout(file)[1]
            line, before = (f"line {starts[i]}" if i < len(starts) else f"data row {i + 1}" for i in (n, first[key]))
            phase, cond, user, path = key
            raise InputError(str(file), line, f"the trial of {before} again (phase {phase!r}, condition "
                             f"{cond!r}, user {user!r}, path file {path!r})",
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


def columns(rows: dict[tuple, dict[str, str]], file: Path) -> list[str]:
    """The columns of ``file``, whose rows by trial are ``rows`` (its header when it has no row)."""
    return list(next(iter(rows.values()))) if rows else layout(file)[0]


def one_sided(a: list[str], b: list[str]) -> tuple[list[str], list[str]]:
    """The columns only in ``a`` and those only in ``b``, each in its file's order."""
    return [k for k in a if k not in b], [k for k in b if k not in a]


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
    """|x − y| / max(|x|, |y|, FLOOR·scale) of two cells (0 for equal ones, two NaNs among
    them), None if not both numbers, NaN where no relative difference measures them (a NaN
    or an infinity against another value)."""
    if x == y:
        return 0.0
    a, b = _num(x), _num(y)
    if a is None or b is None:
        return None
    if math.isnan(a) and math.isnan(b):
        return 0.0
    if a == b:
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.nan
    den = max(abs(a), abs(b), FLOOR * scale)
    return abs(a - b) / den if den > 0.0 else 0.0


def _rank(d: float) -> tuple[bool, float]:
    """The order of differences: NaN (not measured) above every number."""
    return (True, 0.0) if math.isnan(d) else (False, d)


def compare(a: dict[tuple, dict[str, str]], b: dict[tuple, dict[str, str]]) -> dict[tuple[str, str], dict]:
    """Per (phase, condition): rows in both, rows differing, the worst relative difference of
    each column in both files (NaN, the worst, where a NaN or infinity met another value; the
    first such pair of cells in ``nan``), the text columns that differ."""
    out: dict[tuple[str, str], dict] = defaultdict(lambda: {"rows": 0, "differ": 0, "worst": {}, "nan": {},
                                                            "text": set()})  # fmt: skip
    scale = scales(a)
    for key in sorted(set(a) & set(b)):
        ra, rb = a[key], b[key]
        c = out[key[:2]]
        c["rows"] += 1
        differs = False  # a cell that is not the same text, nor the same number however written (1.0, 1)
        for k in (k for k in ra if k in rb and k != POSITION):
            d = _rel(ra[k], rb[k], scale.get(k, 0.0))
            differs = differs or d != 0.0  # (None: two texts; nan: a NaN or infinity against another value)
            if d is None:
                c["text"].add(k)
                continue
            if math.isnan(d):
                c["nan"].setdefault(k, (ra[k], rb[k]))
            if k not in c["worst"] or _rank(d) > _rank(c["worst"][k]):
                c["worst"][k] = d
        c["differ"] += differs
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    args = ap.parse_args(argv)
    try:
        a, b = pair(args.a, args.b)
        cols_a, cols_b = one_sided(columns(a, args.a), columns(b, args.b))
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    only_a, only_b = len(set(a) - set(b)), len(set(b) - set(a))
    print(f"{len(a)} rows in {args.a}, {len(b)} in {args.b}; {len(set(a) & set(b))} in both, "
          f"{only_a} only in the first, {only_b} only in the second")  # fmt: skip
    for file, cols in ((args.a, cols_a), (args.b, cols_b)):
        if cols:
            names = printable(", ".join(cols))
            print(f"{len(cols)} column{'s' * (len(cols) > 1)} only in {file} (not compared): {names}")
    out = compare(a, b)
    wide = max([len("phase")] + [len(p) for p, _ in out])
    heads = " ".join(f"{h:>20}" for h in HEADLINE)
    print(f"\n{'phase':<{wide}} {'condition':<48} {'rows':>5} {'differ':>6} {heads} {'worst column':>36}")
    for (phase, cond), c in out.items():
        w = c["worst"]
        cells = " ".join(f"{w[h]:>20.2e}" if h in w else f"{'-':>20}" for h in HEADLINE)
        col, val = max(w.items(), key=lambda kv: _rank(kv[1]), default=("-", 0.0))
        col = col if val != 0.0 else "-"
        nan = printable("; ".join(f"{k} {x} vs {y}" for k, (x, y) in c["nan"].items()))
        nan = f"  not measured (NaN or infinity): {nan}" if nan else ""
        text = f"  text differs: {', '.join(sorted(c['text']))}" if c["text"] else ""
        print(f"{phase:<{wide}} {cond:<48} {c['rows']:>5} {c['differ']:>6} {cells} {col:>26} {val:9.2e}{nan}{text}")
    return 1 if only_a or only_b or cols_a or cols_b else 0


if __name__ == "__main__":
    raise SystemExit(main())
