"""What a study writes: ``results.csv``, ``summary.json``, ``report.md`` and figures.

``results.csv`` has one row per user × condition × path (see :data:`ID_COLUMNS` for the
first columns), then ``param.<name>`` (the law parameters the condition sets), ``user.model``
and ``user.<name>`` (the simulated person's parameters), then every field of the metrics
JSON of ``pter-lab run`` flattened with dots (``path_error_m.rms``,
``energy_J.dissipated.brake1``, ``final.handle[0]``, …; ``torque_tracking.*`` empty for laws
without a desired torque), and ``progress_speed_m_s`` = ``progress_m / sim_time_s``. Wall
times are not in it (they belong to the machine; they are in ``summary.json``), so the file
does not depend on where or how the work ran. Floats are written with ``repr`` (exact).

Every text a user supplied (the study's name, condition names, path names, the scheduler
address) goes into ``report.md`` through :func:`md_text`, so it reads literally: no HTML
element, no broken table, no code span closed early. ``summary.json`` keys its per-path
statistics by :func:`path_keys` (the path file's stem; ``folder/stem`` where stems repeat).
"""

from __future__ import annotations

import csv
import html
import json
import math
import re
import unicodedata
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from pter_lab import plotting
from pter_lab.config import MAX_CSV_LINE, open_regular, text_lines
from pter_lab.errors import HIDDEN_CATEGORIES, InputError
from pter_lab.physics.noise import DEFAULT_NOISE
from pter_lab.study.spec import METRICS
from pter_lab.study.trials import ID_COLUMNS
from pter_lab.users import PARAM_NAMES


def _noise_note(s: dict) -> str:
    """The sensor-noise generator, where it is not the default (reports of default studies read
    as before the choice existed)."""
    if s["sensors"] == "ideal" or s.get("noise", DEFAULT_NOISE) == DEFAULT_NOISE:
        return ""
    return f" ({md_text(s['noise'])} noise)"


def columns(rows: Sequence[dict]) -> list[str]:
    params = sorted({k for r in rows for k in r if k.startswith("param.")})
    users = ["user.model"] + [f"user.{n}" for n in PARAM_NAMES]
    fixed = set(ID_COLUMNS) | set(params) | set(users)
    metrics: list[str] = []
    seen: set[str] = set()
    for r in rows:
        for k in r:
            if k not in fixed and k not in seen:
                seen.add(k)
                metrics.append(k)
    return list(ID_COLUMNS) + params + users + metrics


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_csv(rows: Sequence[dict], file: Path) -> None:
    cols = columns(rows)
    with open(file, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(cols)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in cols])


MAX_RESULTS_BYTES = 256_000_000
"""Largest results CSV read (bytes). A results.csv holds about 1.3 KB per trial (the bundled
study writes about 13 MB), so the YAML limit of :data:`pter_lab.config.MAX_FILE_BYTES` would
refuse real ones; rows are streamed, never all held at once by :func:`iter_csv`."""

_EXPECTED_CSV = "a results.csv written by pter-lab study"


def iter_csv(file: str | Path, required: Sequence[str] = ()) -> Iterator[dict[str, str]]:
    """The rows of a results CSV, one at a time.

    The file must be a regular file (checked with ``os.stat`` before it is opened, which is
    non-blocking: a FIFO or ``/dev/zero`` is refused, never read) of at most
    :data:`MAX_RESULTS_BYTES`, UTF-8 (a BOM is allowed), with a header naming each column
    once and every column of ``required``, and every row as many cells as the header.

    Raises:
        InputError: naming the file and, for a bad row, its line.
    """
    source = str(file)
    with open_regular(file, source, _EXPECTED_CSV, MAX_RESULTS_BYTES) as fh:
        reader = csv.reader(text_lines(fh, source, _EXPECTED_CSV, MAX_RESULTS_BYTES, MAX_CSV_LINE))
        try:
            header = next(reader, None)
            if header is None or not any(header):
                raise InputError(source, "" if header is None else "line 1", "an empty file" if header is None
                                 else "an empty header line",
                                 f"{_EXPECTED_CSV} (a header line, then one row per trial)")  # fmt: skip
            seen: set[str] = set()
            for name in header:
                if name in seen:
                    raise InputError(source, "line 1", f"the column {name!r} twice", "each column once")
                seen.add(name)
            for name in required:
                if name not in seen:
                    raise InputError(source, "line 1", f"no column {name!r}", f"{_EXPECTED_CSV} (with a "
                                     f"{name!r} column)")  # fmt: skip
            for cells in reader:
                if not cells:
                    continue
                if len(cells) != len(header):
                    raise InputError(source, f"line {reader.line_num}", f"a row of {len(cells)} cells",
                                     f"{len(header)} cells, one per column of the header")  # fmt: skip
                yield dict(zip(header, cells))
        except csv.Error as exc:
            raise InputError(source, f"line {reader.line_num}", f"a malformed CSV row ({exc})", _EXPECTED_CSV) from None


def read_csv(file: str | Path) -> list[dict[str, str]]:
    """Every row of a results CSV (see :func:`iter_csv`)."""
    return list(iter_csv(file))


def read_summary(folder: str | Path) -> dict:
    """The ``summary.json`` of a study's output folder, or ``{}`` when there is none that reads
    as a JSON mapping (for what a later command checks against it: nothing is trusted). Only a
    regular file is read (a FIFO there hung `study export` and a study's default ``--out`` check)."""
    file = Path(folder) / "summary.json"
    try:
        with open_regular(file, str(file), "a study's summary.json", MAX_RESULTS_BYTES) as fh:
            data = json.loads(fh.read().decode("utf-8"))
    except (InputError, OSError, ValueError, RecursionError):
        return {}
    return data if isinstance(data, dict) else {}


# -- text from users in the Markdown report -----------------------------------------------------------
_MD_SPECIAL = re.compile(r"[\\`|*\[\]~]|(?<![^\W_])_|_(?![^\W_])|(?<=www)\.|(?:(?<=http)|(?<=https)|(?<=ftp)):(?=//)",
                         re.IGNORECASE)  # fmt: skip
"""What would open or close markup: ``\\``, backtick, ``|``, ``*``, ``[``, ``]``, ``~``
(strikethrough); ``_`` where it is not within a word (``base_arc`` stays, `` _x_ `` would be
emphasis); the ``.`` of ``www.`` and the ``:`` of ``http://``, ``https://`` and ``ftp://``
(GitHub's autolinks; ``tcp://`` is none). An e-mail address (``a@b.c``, ``mailto:``,
``xmpp:``) is still a link under GitHub's renderer, which no escape or entity stops (cmark-gfm
links what it decodes); its text is its target, so the link hides nothing."""
_BLANKS = dict.fromkeys(map(ord, "\t\n\r\x0b\x0c\x1c\x1d\x1e\x1f\x85\u2028\u2029"), " ")


def md_text(text: object) -> str:
    """A user-supplied text for ``report.md``, to read literally wherever it is put (a heading,
    a paragraph, a table cell): line breaks and tabs become spaces, other control characters,
    lone surrogates and format characters (U+202E, U+200B) U+FFFD, ``&``, ``<`` and ``>`` HTML
    entities (no element is made), and
    what :data:`_MD_SPECIAL` matches is backslash-escaped (no code span, table cell, emphasis,
    strikethrough, link or web-address autolink is opened or closed; an e-mail address stays a
    link to itself under GitHub's renderer). Plain names (``base_arc``,
    ``impedance+cone stiffness=1000``) come back unchanged.

    (``pter_lab.ui.guard.md`` escapes for viser's page: it also escapes ``_``, ``-``, ``.`` or
    ``+``, which would change every report of the bundled study, and cuts at 200 characters.)
    """
    s = (text if isinstance(text, str) else str(text)).translate(_BLANKS)
    if any(unicodedata.category(c) in HIDDEN_CATEGORIES for c in s):  # (U+202E reversed a table row)
        s = "".join("\ufffd" if unicodedata.category(c) in HIDDEN_CATEGORIES else c for c in s)
    return _MD_SPECIAL.sub(lambda m: "\\" + m.group(0), html.escape(s, quote=False))


def _code(text: object) -> str:
    """``text`` as a code span when it is plain (:func:`md_text` leaves it unchanged); else escaped
    text (a code span shows entities and backslashes literally and ends at a backtick)."""
    s = md_text(text)
    return f"`{s}`" if s == text else s


# -- per-path keys ------------------------------------------------------------------------------------
def path_keys(path_files: Sequence[str]) -> list[str]:
    """One unique key per path file: its stem (``base_arc``), as before, when no other path file
    has the same stem; ``parent/stem`` for stems that repeat; ``stem (i)`` (i its index, from 0, in
    the study's ``paths``) if even those repeat."""
    stems = [Path(p).stem for p in path_files]
    keys = [s if stems.count(s) == 1 else f"{Path(p).parent.name}/{s}" for p, s in zip(path_files, stems)]
    keys = [k if keys.count(k) == 1 else f"{s} ({i})" for i, (k, s) in enumerate(zip(keys, stems))]
    taken = set()
    for i, k in enumerate(keys):  # a stem that is literally another's disambiguated key
        while k in taken:
            k = f"{k} ({i})"
        taken.add(k)
        keys[i] = k
    return keys


def per_path_metrics(rows: Sequence[dict], path_files: Sequence[str], conditions: Sequence[str],
                     baseline: str) -> dict[str, dict[str, dict]]:  # fmt: skip
    """metric → {path key (:func:`path_keys`) → :func:`~pter_lab.study.stats.compare` over the
    ``main`` rows of that path file}."""
    from pter_lab.study import stats

    main = [r for r in rows if r["phase"] == "main"]
    keys = path_keys(path_files)
    return {
        m: {k: stats.compare(stats.per_user([r for r in main if r["path_file"] == p], col, scale), conditions,
                             baseline) for k, p in zip(keys, path_files)}
        for m, (col, scale, _) in METRICS.items()
    }  # fmt: skip


SHOWN_AS_ZERO = 1e-9
"""Below this (in a column's unit: mm, J, m/s, steps) a value is round-off and reads 0."""


def _f(x: Any, spec: str) -> str:
    """``x`` in the fixed decimals ``spec`` of its column; a value those show as 0 but that is
    not round-off (|x| ≥ :data:`SHOWN_AS_ZERO`; a small but real difference, e.g. −1.1e-4 J
    read "-0.000") in 2 significant digits; −0 reads 0."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    x = x + 0.0 if abs(x) >= SHOWN_AS_ZERO else 0.0
    text = format(x, spec)
    if x != 0.0 and float(text) == 0.0:
        return format(x, ("+" if spec.startswith("+") else "") + ".2g")
    return text


_FMT = {"rms_error_mm": ".2f", "max_error_mm": ".2f", "human_work_J": ".3f", "progress_speed_m_s": ".4f",
        "passivity_violations": ".1f"}  # fmt: skip


def _p(p: Any) -> str:
    if p is None:
        return "—"
    return "< 1e-4" if p < 1e-4 else f"{p:.4f}"


def counted(n: int, noun: str) -> str:
    """``n`` and ``noun``, plural unless ``n`` is 1 (``counted(1, "user")`` → ``1 user``)."""
    return f"{n} {noun}{'s' * (n != 1)}"


FEW_USERS = 10
"""Below this many reported users a report says what its tests and intervals can resolve."""


def _few_users_lines(n: int, k: int) -> list[str]:
    """The caution of a report over ``n`` users whose Holm families count at least ``k``
    conditions, when ``n`` < :data:`FEW_USERS` or its tests cannot reach 0.05 (none otherwise):
    the smallest p its tests can give, and how rough its intervals are."""
    smallest = 2.0 / 2.0**n
    holm = min(1.0, max(k, 1) * smallest)
    if n >= FEW_USERS and holm <= 0.05:
        return []
    verdict = "no difference can be significant at 0.05" if holm > 0.05 else "only the clearest can be significant"
    lines = ["", f"**Few users (n = {n}).** The exact two-sided Wilcoxon signed-rank test cannot give a p below "
             f"2/2^{n} = {smallest:.3g}, nor Holm's correction across {counted(max(k, 1), 'condition')} below "
             f"{holm:.3g}: {verdict}."]  # fmt: skip
    if n < FEW_USERS:
        if n < 2:  # the tables show no interval (—), so none is called rough
            lines[-1] += " A bootstrap interval needs 2 users or more: over 1 user the tables show none (—)."
        else:
            lines[-1] += (f" A BCa interval over {counted(n, 'value')} is rough: its ends can move by per cents "
                          "with differences in the rows as small as round-off (such as the batch engine's on numpy, "
                          "without numba, against the scalar's: ~1e-13; compiled it gives the scalar's bits).")
        lines[-1] += f" For tests and intervals to read, run {FEW_USERS} users or more."
    else:
        lines[-1] += " For tests that can reach 0.05, run more users or compare fewer conditions."
    return lines


def _fewer_users_lines(s: dict, conds: list[str]) -> list[str]:
    """Conditions whose figures (or pairs with the baseline) rest on fewer users than the
    study reports: a user with no finite value on a path is left out of that condition."""
    short = []
    least = s["users_reported"]
    for c in conds:
        n = min(min(e["overall"][c]["n_users"], e["overall"][c].get("n_pairs", e["overall"][c]["n_users"]))
                for e in s["metrics"].values())  # fmt: skip
        if n < s["users_reported"]:
            short.append(f"{md_text(c)} (n = {n})")
            least = min(least, n)
    if not short:
        return []
    text = (f"**Fewer users in some conditions.** A user with no finite value on one of the paths is left out "
            f"of that condition's figures and pairs; the smallest n of any metric: {', '.join(short)}.")  # fmt: skip
    if least < 2:  # its tables show — for those intervals
        text += " A bootstrap interval needs 2 users or more: where n is 1 or 0 the tables show none (—)."
    return ["", text]


def _families(s: dict, base: str) -> dict[str, int]:
    """metric → how many conditions its Holm correction counted (those with a test; the same for
    every condition of a metric), for the metrics with any test (one with none shows — throughout)."""
    fams = {m: next((e["overall"][c]["holm_family"] for c in e["overall"] if c != base), 0)
            for m, e in s["metrics"].items()}  # fmt: skip
    return {m: f for m, f in fams.items() if f}


def _families_text(fams: dict[str, int], others: int) -> str:
    """:func:`_families` in words."""
    if all(f == others for f in fams.values()):
        return "the 1 other condition" if others == 1 else f"all {others} other conditions"
    parts = [f"{METRICS[m][2]}: {f}" for m, f in fams.items() if f != others]
    return (f"{others} other conditions; fewer where a condition's differences are all zero (no test, —): "
            + "; ".join(parts))


def report_markdown(summary: dict) -> str:
    s = summary
    conds = [c["name"] for c in s["conditions"]]
    base = s["baseline"]
    fams = _families(s, base)
    lines = [f"# Study: {md_text(s['name'])}", ""]
    users = counted(s["users_reported"], "held-out simulated user")
    lines.append(f"{users} ({counted(s['n_train'], 'other, training user')} picked the sweep's "
                 f"parameters)" if s["n_train"] else users.replace("held-out ", ""))  # fmt: skip
    n_paths = len(s["paths"])
    lines[-1] += (f" × {counted(len(conds), 'condition')} × {counted(n_paths, 'path')} "
                  f"({', '.join(map(md_text, s['paths']))}), "
                  f"{s['duration']:g} s per trial at dt = {s['dt']:g} s, {md_text(s['sensors'])} sensors"
                  f"{_noise_note(s)}. Each user's value is its mean over the paths; means and paired "
                  f"differences with 95 % bootstrap CIs (BCa, "
                  f"{s['n_resamples']} resamples, over users); p: two-sided Wilcoxon signed-rank against "
                  f"{_code(base)}, Holm-corrected per metric across the other conditions that have a test "
                  f"({_families_text(fams, len(conds) - 1)}; not across the metrics).")  # fmt: skip
    lines += _few_users_lines(s["users_reported"], min(fams.values(), default=0))  # the fewest any metric counted
    lines += _fewer_users_lines(s, conds)
    lines += ["", "## Per condition: mean [95 % CI]", ""]
    head = "| condition | " + " | ".join(METRICS[m][2] for m in METRICS) + " |"
    lines += [head, "|" + "---|" * (len(METRICS) + 1)]
    for c in conds:
        cells = []
        for m in METRICS:
            e = s["metrics"][m]["overall"][c]
            lo, hi = e["ci95"]
            cells.append(f"{_f(e['mean'], _FMT[m])} [{_f(lo, _FMT[m])}, {_f(hi, _FMT[m])}]")
        lines.append(f"| {md_text(c)} | " + " | ".join(cells) + " |")
    lines += ["", f"## Paired difference against {_code(base)}: mean [95 % CI] (Holm p)", ""]
    lines += [head, "|" + "---|" * (len(METRICS) + 1)]
    for c in conds:
        if c == base:
            continue
        cells = []
        for m in METRICS:
            e = s["metrics"][m]["overall"][c]
            lo, hi = e["diff_ci95"]
            fm = _FMT[m]
            cells.append(f"{_f(e['diff_mean'], '+' + fm)} [{_f(lo, '+' + fm)}, {_f(hi, '+' + fm)}] ({_p(e['p_holm'])})")
        lines.append(f"| {md_text(c)} | " + " | ".join(cells) + " |")
    lines += _per_path_lines(s, conds)
    if s.get("sweep"):
        sw = s["sweep"]
        objective = md_text(sw["objective"])
        lines += ["", f"## Sweep: {objective} on {counted(s['n_train'], 'training user')} (mean; lower is better)", ""]
        lines += ["| candidate | mean |", "|---|---|"]
        for name, v in sorted(sw["training_means"].items(), key=lambda kv: kv[1]):
            mark = " **(picked)**" if name == sw["best"] else ""
            lines.append(f"| {md_text(name)}{mark} | {_f(v, '.4g')} |")
        lines.append("")
        lines.append(f"The picked candidate's figures above come from the {s['users_reported']} held-out users only.")
        if s["n_train"] < FEW_USERS:
            lines += ["", f"**A pick on few users (n = {s['n_train']}).** The candidates' means above are over "
                      f"{counted(s['n_train'], 'training user')}: which candidate is lowest can be "
                      "chance (the held-out figures stay honest either way). For a pick that rests on more, raise "
                      f"the sweep's `train_fraction` or the study's `users` ({FEW_USERS} training users or "
                      "more)."]  # fmt: skip
    where = md_text(s["timing"]["where"])
    trials, reused = s["timing"]["trials_run"], s["timing"]["chunks_reused"]
    lines += ["", f"Ran in {s['timing']['wall_s']:.1f} s {where} ({counted(trials, 'trial')} run, "
              f"{counted(reused, 'chunk')} reused).", ""]  # fmt: skip
    return "\n".join(lines)


PER_PATH_METRICS = ("rms_error_mm", "human_work_J")
"""The metrics the report also breaks down by path."""


def passivity_gap(summary: dict, path: str, metric: str = "rms_error_mm") -> tuple[str, float, float] | None:
    """(best passive condition, its mean, its mean ÷ the ``active`` twin's) on one path, or None.

    "Passive" is every condition whose law is not ``active``; the best is the lowest mean of
    ``metric`` over the held-out users on ``path`` (a path's stem).
    """
    laws = {c["name"]: c["law"] for c in summary["conditions"]}
    per = summary["metrics"][metric]["per_path"].get(path)
    twins = [c for c, law in laws.items() if law == "active" and c in (per or {})]
    if not per or not twins:
        return None
    passive = {c: e["mean"] for c, e in per.items() if laws.get(c) != "active" and e["mean"] is not None}
    if not passive:
        return None
    best = min(passive, key=lambda c: passive[c])
    twin = per[twins[0]]["mean"]
    return best, passive[best], (passive[best] / twin if twin else math.inf)


def _per_path_lines(s: dict, conds: list[str]) -> list[str]:
    paths = s["paths"]
    lines: list[str] = []
    for m in PER_PATH_METRICS:
        lines += ["", f"## Per path: {METRICS[m][2]}, mean [95 % CI]", ""]
        lines += ["| condition | " + " | ".join(map(md_text, paths)) + " |", "|" + "---|" * (len(paths) + 1)]
        for c in conds:
            cells = []
            for p in paths:
                e = s["metrics"][m]["per_path"][p][c]
                lo, hi = e["ci95"]
                cells.append(f"{_f(e['mean'], _FMT[m])} [{_f(lo, _FMT[m])}, {_f(hi, _FMT[m])}]")
            lines.append(f"| {md_text(c)} | " + " | ".join(cells) + " |")
    gaps = [passivity_gap(s, p) for p in paths]
    if any(g is not None for g in gaps):
        lines += ["", "## The passivity gap: best passive condition ÷ the `active` twin, RMS path error", "",
                  "The best passive condition of each path is picked on the users it is reported on (not held "
                  "out), so its figure is the least of several means and leans low; its interval is in the "
                  "per-path table above.", ""]
        lines += ["| path | best passive condition | its RMS (mm) | ÷ active |", "|---|---|---|---|"]
        for p, g in zip(paths, gaps):
            if g is not None:
                lines.append(f"| {md_text(p)} | {md_text(g[0])} | {g[1]:.2f} | {g[2]:.2f}× |")
    return lines


FIGURES: tuple[str, ...] = ("ci.png", "differences.png")
"""The study's figures (written with the ``plot`` extra, matplotlib)."""


def write_figures(summary: dict, files: Mapping[str, Path]) -> list[str]:
    """:data:`FIGURES`: ``ci.png`` (means) and ``differences.png`` (paired differences), each to
    ``files[name]`` (PNG whatever its suffix); returns their names ([] without matplotlib)."""
    try:  # (a Ctrl-C within its import is held to its end: an ImportError here is no matplotlib)
        plt = plotting.pyplot()
    except ImportError:
        return []
    written = []
    for fname, diff in zip(FIGURES, (False, True)):
        fig = _figure(plt, summary, diff)
        fig.savefig(files[fname], dpi=100, format="png")
        plt.close(fig)
        written.append(fname)
    return written


def _figure(plt: Any, summary: dict, diff: bool) -> Any:
    """The figure of ``ci.png`` (means) or, with ``diff``, of ``differences.png``."""
    from matplotlib.ticker import MaxNLocator

    conds = [c["name"] for c in summary["conditions"]]
    base = summary["baseline"]
    names = [c for c in conds if not (diff and c == base)]
    fig, axes = plt.subplots(1, len(METRICS), figsize=(4.2 * len(METRICS), 0.45 * len(names) + 1.6), sharey=True)
    for ax, m in zip(axes, METRICS):
        ys = list(range(len(names)))[::-1]
        for y, c in zip(ys, names):
            e = summary["metrics"][m]["overall"][c]
            mean = e["diff_mean"] if diff else e["mean"]
            lo, hi = e["diff_ci95"] if diff else e["ci95"]
            if mean is None:
                continue
            xerr = None if lo is None else [[mean - lo], [hi - mean]]  # one user: no interval
            ax.errorbar([mean], [y], xerr=xerr, fmt="o", color="C0", capsize=3)
        if diff:
            ax.axvline(0.0, color="0.5", lw=1)
        # matplotlib's default ~9 ticks of up to 7 characters (-0.0125, 0.0001) ran together on a
        # panel this narrow: at most 6 ticks at steps of 1, 2 or 5, and below 1e-3 a ×10ⁿ factor
        ax.xaxis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 5, 10]))
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
        ax.set_yticks(ys)
        ax.set_yticklabels(names, fontsize=8)
        ax.set_xlabel(("Δ " if diff else "") + METRICS[m][2], fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle(f"{summary['name']}: " + (f"paired difference against {base}" if diff else "mean") +
                 f", 95 % bootstrap CI, {summary['users_reported']} users")  # fmt: skip
    fig.tight_layout()
    return fig


def write_json(data: Any, file: Path) -> None:
    file.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
