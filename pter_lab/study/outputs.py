"""What a study writes: ``results.csv``, ``summary.json``, ``report.md`` and figures.

``results.csv`` has one row per user × condition × path (see :data:`ID_COLUMNS` for the
first columns), then ``param.<name>`` (the law parameters the condition sets), ``user.model``
and ``user.<name>`` (the simulated person's parameters), then every field of the metrics
JSON of ``pter-lab run`` flattened with dots (``path_error_m.rms``,
``energy_J.dissipated.brake1``, ``final.handle[0]``, …; ``torque_tracking.*`` empty for laws
without a desired torque), and ``progress_speed_m_s`` = ``progress_m / sim_time_s``. Wall
times are not in it (they belong to the machine; they are in ``summary.json``), so the file
does not depend on where or how the work ran. Floats are written with ``repr`` (exact).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pter_lab.errors import InputError
from pter_lab.study.spec import METRICS
from pter_lab.study.trials import ID_COLUMNS
from pter_lab.users import PARAM_NAMES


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


def read_csv(file: str | Path) -> list[dict[str, str]]:
    try:
        with open(file, newline="", encoding="utf-8") as fh:
            return list(csv.DictReader(fh))
    except FileNotFoundError:
        raise InputError(str(file), "", "no such file", "a results.csv written by pter-lab study") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        expected = "a results.csv written by pter-lab study"
        raise InputError(str(file), "", f"an unreadable file ({exc})", expected) from None


def _f(x: Any, spec: str) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return format(x, spec)


_FMT = {"rms_error_mm": ".2f", "max_error_mm": ".2f", "human_work_J": ".3f", "progress_speed_m_s": ".4f",
        "passivity_violations": ".1f"}  # fmt: skip


def _p(p: Any) -> str:
    if p is None:
        return "—"
    return "< 1e-4" if p < 1e-4 else f"{p:.4f}"


def report_markdown(summary: dict) -> str:
    s = summary
    conds = [c["name"] for c in s["conditions"]]
    base = s["baseline"]
    lines = [f"# Study: {s['name']}", ""]
    lines.append(f"{s['users_reported']} held-out simulated users ({s['n_train']} other, training users picked the "
                 f"sweep's parameters)" if s["n_train"] else f"{s['users_reported']} simulated users")  # fmt: skip
    lines[-1] += (f" × {len(conds)} conditions × {len(s['paths'])} paths ({', '.join(s['paths'])}), "
                  f"{s['duration']:g} s per trial at dt = {s['dt']:g} s, {s['sensors']} sensors. Each user's value is "
                  f"its mean over the paths; means and paired differences with 95 % bootstrap CIs (BCa, "
                  f"{s['n_resamples']} resamples, over users); p: two-sided Wilcoxon signed-rank against "
                  f"`{base}`, Holm-corrected across the {len(conds) - 1} other conditions, per metric.")  # fmt: skip
    lines += ["", "## Per condition: mean [95 % CI]", ""]
    head = "| condition | " + " | ".join(METRICS[m][2] for m in METRICS) + " |"
    lines += [head, "|" + "---|" * (len(METRICS) + 1)]
    for c in conds:
        cells = []
        for m in METRICS:
            e = s["metrics"][m]["overall"][c]
            lo, hi = e["ci95"]
            cells.append(f"{_f(e['mean'], _FMT[m])} [{_f(lo, _FMT[m])}, {_f(hi, _FMT[m])}]")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    lines += ["", f"## Paired difference against `{base}`: mean [95 % CI] (Holm p)", ""]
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
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    lines += _per_path_lines(s, conds)
    if s.get("sweep"):
        sw = s["sweep"]
        lines += ["", f"## Sweep: {sw['objective']} on {s['n_train']} training users (mean; lower is better)", ""]
        lines += ["| candidate | mean |", "|---|---|"]
        for name, v in sorted(sw["training_means"].items(), key=lambda kv: kv[1]):
            mark = " **(picked)**" if name == sw["best"] else ""
            lines.append(f"| {name}{mark} | {_f(v, '.4g')} |")
        lines.append("")
        lines.append(f"The picked candidate's figures above come from the {s['users_reported']} held-out users only.")
    lines += ["", f"Ran in {s['timing']['wall_s']:.1f} s {s['timing']['where']} ({s['timing']['trials_run']} trials "
              f"run, {s['timing']['chunks_reused']} chunks reused).", ""]  # fmt: skip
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
        lines += ["| condition | " + " | ".join(paths) + " |", "|" + "---|" * (len(paths) + 1)]
        for c in conds:
            cells = []
            for p in paths:
                e = s["metrics"][m]["per_path"][p][c]
                lo, hi = e["ci95"]
                cells.append(f"{_f(e['mean'], _FMT[m])} [{_f(lo, _FMT[m])}, {_f(hi, _FMT[m])}]")
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
    gaps = [passivity_gap(s, p) for p in paths]
    if any(g is not None for g in gaps):
        lines += ["", "## The passivity gap: best passive condition ÷ the `active` twin, RMS path error", ""]
        lines += ["| path | best passive condition | its RMS (mm) | ÷ active |", "|---|---|---|---|"]
        for p, g in zip(paths, gaps):
            if g is not None:
                lines.append(f"| {p} | {g[0]} | {g[1]:.2f} | {g[2]:.2f}× |")
    return lines


def write_figures(summary: dict, out: Path) -> list[str]:
    """``ci.png`` (means) and ``differences.png`` (paired differences); [] without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    conds = [c["name"] for c in summary["conditions"]]
    base = summary["baseline"]
    written = []
    for fname, diff in (("ci.png", False), ("differences.png", True)):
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
                ax.errorbar([mean], [y], xerr=[[mean - lo], [hi - mean]], fmt="o", color="C0", capsize=3)
            if diff:
                ax.axvline(0.0, color="0.5", lw=1)
            ax.set_yticks(ys)
            ax.set_yticklabels(names, fontsize=8)
            ax.set_xlabel(("Δ " if diff else "") + METRICS[m][2], fontsize=9)
            ax.grid(axis="x", alpha=0.3)
        fig.suptitle(f"{summary['name']}: " + (f"paired difference against {base}" if diff else "mean") +
                     f", 95 % bootstrap CI, {summary['users_reported']} users")  # fmt: skip
        fig.tight_layout()
        fig.savefig(out / fname, dpi=100)
        plt.close(fig)
        written.append(fname)
    return written


def write_json(data: Any, file: Path) -> None:
    file.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
