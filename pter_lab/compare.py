"""``pter-lab compare``: the same scripted drags under several laws and translators, one table."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

from pter_lab.config import Fields
from pter_lab.errors import InputError
from pter_lab.report import Progress, advance
from pter_lab.scenario import Scenario
from pter_lab.session import Session
from pter_lab.study.outputs import md_text

ProgressFactory = Callable[[str, int], Callable[[int], None]]
"""``make(label, total_steps)`` → a ``progress(done)`` callback (e.g. :class:`pter_lab.report.Progress`)."""


def compare(
    scenarios: list[str],
    laws: list[str] | None = None,
    translators: list[str] | None = None,
    *,
    progress: ProgressFactory | bool | None = None,
    parsed: dict[str, tuple] | None = None,
) -> list[dict]:
    """Run every scenario under every law (and, for laws with a translator, every translator).

    Without ``laws`` each scenario runs under its own law only; without ``translators`` a law
    that takes one uses the scenario's (else ``cone``).

    ``progress`` makes a progress callback per run (``True``: :class:`~pter_lab.report.Progress`
    on stderr). ``parsed``: ``{file: (data, source)}`` of files already read
    (:func:`pter_lab.config.load_yaml`), checked and run as read.

    Returns one row per run: the metrics JSON of the run plus ``file``.

    Raises:
        InputError: a bad scenario file, or ``translators`` given while no law of the
            comparison takes a translator.
    """
    from pter_lab.control import LAWS, law_class

    parsed = parsed or {}
    loaded = [(f, Scenario.from_fields(Fields(*parsed[str(f)])) if str(f) in parsed else Scenario.from_yaml(f))
              for f in scenarios]  # fmt: skip
    plan = []
    for file, sc in loaded:
        for law in laws or [sc.controller.law]:
            uses = law_class(law, "command line", "--laws").uses_translator
            trs = (translators or [sc.controller.translator or "cone"]) if uses else [None]
            plan.extend((file, sc, law, tr) for tr in trs)
    if translators and not any(LAWS[law].uses_translator for _, _, law, _ in plan):
        names = sorted({law for _, _, law, _ in plan})
        raise InputError("command line", "--translators", ",".join(translators),
                         f"no --translators: {'laws' if len(names) > 1 else 'law'} {', '.join(names)} take"
                         f"{'' if len(names) > 1 else 's'} none")  # fmt: skip
    if progress is True:
        progress = Progress
    rows = []
    for file, sc, law, tr in plan:
        session = Session.from_scenario(sc, law=law, translator=tr)
        cb = progress(f"{Path(file).name}: {law}{' + ' + tr if tr else ''}", sc.steps) if progress else None
        t0 = time.perf_counter()
        try:
            advance(session, sc.steps, cb)
        finally:
            close = getattr(cb, "close", None)
            if close is not None:
                close()
        m = session.metrics(scenario=sc.name, wall_time=time.perf_counter() - t0)
        m["file"] = str(file)
        rows.append(m)
    return rows


COLUMNS = (
    ("scenario", 28), ("law", 14), ("transl.", 9), ("rms mm", 7), ("max mm", 7), ("progress m", 10),
    ("human J", 8), ("dissip. J", 9), ("motor J", 8), ("τ rms N·m", 9), ("τ exact %", 9), ("viol.", 5), ("wall s", 6),
)  # fmt: skip


def _fmt(x, spec: str) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return format(x, spec)


def format_table(rows: list[dict], *, wall: bool = True) -> str:
    """A plain-text (Markdown-compatible) table; ``wall=False`` leaves out the wall time (the
    one column that changes from run to run, kept out of tracked files)."""
    cols = COLUMNS if wall else COLUMNS[:-1]
    head = "| " + " | ".join(name.ljust(w) for name, w in cols) + " |"
    sep = "|" + "|".join("-" * (w + 2) for _, w in cols) + "|"
    lines = [head, sep]
    for m in rows:
        e = m["energy_J"]
        pe = m["path_error_m"]
        tt = m["torque_tracking"]
        vals = (
            md_text(Path(m["file"]).stem if "file" in m else m["scenario"]),  # a file name's `|`, `<`, ESC: literal
            m["law"],
            m["translator"] or "—",
            _fmt(pe["rms"] * 1e3 if pe["rms"] is not None else None, ".2f"),
            _fmt(pe["max"] * 1e3 if pe["max"] is not None else None, ".1f"),
            _fmt(m["progress_m"], ".3f"),
            _fmt(e["human_work"], ".3f"),
            _fmt(sum(e["dissipated"].values()) + e["stopping"] + e["joint_stops"], ".3f"),  # as the README says
            _fmt(e["motor_work"], ".3f"),
            _fmt(tt["rms_error_Nm"] if tt else None, ".3f"),
            _fmt(100 * tt["exact_fraction"] if tt else None, ".1f"),
            str(m["passivity"]["violations"]),
            _fmt(m.get("wall_time_s"), ".1f"),
        )
        lines.append("| " + " | ".join(str(v).ljust(w) for v, (_, w) in zip(vals, cols)) + " |")
    return "\n".join(lines)
