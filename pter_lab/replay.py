"""Recorded runs for replay: a trace CSV, or a scenario file (a recording, a study trial).

:func:`load_replay` reads

- a **trace** written by ``pter-lab run --trace OUT.csv`` (one row per step, the columns of
  :data:`~pter_lab.session.TRACE_COLUMNS`, and the hand's target point
  :data:`~pter_lab.session.HAND_COLUMNS` where the trace has them (NaN: no target); other
  columns are ignored). A trace does not say
  which device made it: the default device is assumed unless one is given. It holds the
  kinetic energy and the human work, not the other books: those are NaN (not drawn);
- a **scenario file** (``*.yaml``: a recording saved by the browser lab, a trial written by
  ``pter-lab study export``, any scenario): it is run headless once, every row kept, exactly
  as ``pter-lab run --trace`` would, so the replay is the run's own trace with its device,
  path and complete energy books. The last such run is kept: loading the same run again
  (the same file, scenario, path and device) returns it without running.

The result, :class:`Replay`, is columns of numbers over time with :meth:`Replay.index_at`
(the row shown at a given time: the last row at or before it).
"""

from __future__ import annotations

import csv
import json
import math
import threading
from array import array
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pter_lab.config import MAX_CSV_LINE, MAX_RECORDED_STEPS, open_regular, plain_float, text_lines
from pter_lab.errors import InputError
from pter_lab.physics.device import Device
from pter_lab.physics.dynamics import StepError
from pter_lab.session import HAND_COLUMNS, RECORD_EXTRA, TRACE_COLUMNS

MAX_TRACE_BYTES = 512 * 1024 * 1024
"""Largest trace file read (bytes): about MAX_RECORDED_STEPS rows."""
# what a trace's numbers can be (the rest: |v| ≤ _ANY): times of a run, handle coordinates
# of the path files, joint angles of many turns; the slider and the scene are built from them
_ANY = 1e9
_RANGES = {"t": (0.0, 3600.0), "x": (-10.0, 10.0), "y": (-10.0, 10.0), "theta1": (-100.0, 100.0),
           "theta2": (-100.0, 100.0), "hand_x": (-100.0, 100.0), "hand_y": (-100.0, 100.0),
           # a capacity and a distance are never negative
           **{c: (0.0, _ANY) for c in ("path_error", "cap_brake1", "cap_brake2", "cap_clutch_direct",
                                       "cap_clutch_inverting")}}  # fmt: skip
_MAY_BE_NAN = {"path_error", *HAND_COLUMNS}  # nan without a path; nan while the hand holds no target
_DT = (1e-6, 1.0)
"""Step of a replayed trace (s): its first two times."""
_EXPECTED_TRACE = "a trace written by `pter-lab run --trace`"


@dataclass(frozen=True)
class Replay:
    """A run, one row per step (arrays of length n; NaN where the source does not say)."""

    source: str
    kind: str
    """``"trace"`` or ``"scenario"``."""
    columns: dict[str, np.ndarray]
    """:data:`~pter_lab.session.TRACE_COLUMNS`, :data:`~pter_lab.session.RECORD_EXTRA` and
    :data:`~pter_lab.session.HAND_COLUMNS`."""
    device: Device
    path: Any = None
    dt: float = 0.001

    @property
    def t(self) -> np.ndarray:
        return self.columns["t"]

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def start(self) -> float:
        return float(self.t[0])

    def index_at(self, t: float) -> int:
        """The row shown at time ``t``: the last one at or before it (the first before the start)."""
        i = int(np.searchsorted(self.t, t + 1e-12, side="right")) - 1
        return min(max(i, 0), self.n - 1)

    def row(self, i: int) -> dict[str, float]:
        return {k: float(v[i]) for k, v in self.columns.items()}

    def power(self) -> np.ndarray:
        return np.stack([self.columns[f"power_{a}"] for a in _ACTS])

    def energy(self) -> np.ndarray:
        """Rows of :func:`pter_lab.ui.plots.energy_row` (groups, then detail), J."""
        c = self.columns
        diss = [c[f"diss_{a}"] for a in _ACTS]
        tr = [c["transfer_direct"], c["transfer_inverting"]]
        dissipated = diss[0] + diss[1] + diss[2] + diss[3] + c["stopping"] + c["joint_stops"]
        return np.stack([c["human_work"], c["motor_work"], c["kinetic"], dissipated, tr[0] + tr[1], *diss,
                         c["stopping"], c["joint_stops"], *tr])  # fmt: skip


_ACTS = ("brake1", "brake2", "clutch_direct", "clutch_inverting")


def load_replay(file: str | Path, device: Device | None = None) -> Replay:
    """A trace CSV (``.csv``) or a scenario file (``.yaml`` / ``.yml``) as a :class:`Replay`.

    Raises:
        InputError: a missing or unreadable file, an unknown ending, a trace without the trace
            columns, a cell that is not a finite number, time not increasing, too many rows.
    """
    p = Path(file)
    source = str(file)
    if not p.is_file():
        raise InputError("command line", "--replay", source, "an existing trace .csv or scenario .yaml file")
    ending = p.suffix.lower()
    if ending == ".csv":
        return _load_trace(p, source, device or Device.default())
    if ending in (".yaml", ".yml"):
        return _run_scenario(p)
    raise InputError("command line", "--replay", source,
                     "a trace written by `pter-lab run --trace` (.csv) or a scenario/recording (.yaml)")  # fmt: skip


def _load_trace(p: Path, source: str, device: Device) -> Replay:
    with open_regular(p, source, _EXPECTED_TRACE, MAX_TRACE_BYTES) as fh:
        reader = csv.reader(text_lines(fh, source, _EXPECTED_TRACE, MAX_TRACE_BYTES, MAX_CSV_LINE))
        try:
            header = next(reader)
        except StopIteration:
            raise InputError(source, "header", "an empty file", "a header row: " + ",".join(TRACE_COLUMNS)) from None
        except csv.Error as err:
            raise InputError(source, "header", f"unreadable text ({err})", "a UTF-8 CSV trace") from None
        header = [h.strip() for h in header]
        twice = next((h for i, h in enumerate(header) if h in header[:i]), None)
        if twice is not None:
            raise InputError(source, "header", f"the column {twice!r} twice", "each column once")
        missing = [c for c in TRACE_COLUMNS if c not in header]
        if missing:
            found = "no column " + ", ".join(missing[:5]) + ("…" if len(missing) > 5 else "")
            expected = "the columns of `pter-lab run --trace`: " + ",".join(TRACE_COLUMNS)
            raise InputError(source, "header", found, expected)
        names = TRACE_COLUMNS + (HAND_COLUMNS if all(c in header for c in HAND_COLUMNS) else ())
        idx = [header.index(c) for c in names]
        # one array of doubles a column, 8 bytes a number (a list of rows of floats held ~5x
        # that; one flat array then needed a transposed copy: twice the trace's numbers at once)
        columns = [array("d") for _ in names]
        n = 0
        t_first = t_last = math.nan
        line = 1
        try:
            for line, rec in enumerate(reader, start=2):
                if not rec:
                    continue
                if n >= MAX_RECORDED_STEPS:
                    raise InputError(source, f"line {line}", f"more than {MAX_RECORDED_STEPS} rows",
                                     f"at most {MAX_RECORDED_STEPS} rows")  # fmt: skip
                if len(rec) != len(header):
                    raise InputError(source, f"line {line}", f"{len(rec)} cells", f"{len(header)} cells (one a column)")
                vals = []
                for name, j in zip(names, idx, strict=True):
                    cell = rec[j]
                    try:
                        v = plain_float(cell)  # (Python's float reads 1_0 as 10; a trace never holds one)
                    except ValueError:
                        raise InputError(source, f"line {line}, column {name}", repr(cell[:40]), "a number") from None
                    if not math.isfinite(v) and not (math.isnan(v) and name in _MAY_BE_NAN):
                        raise InputError(source, f"line {line}, column {name}", cell[:40], "a finite number")
                    lo, hi = _RANGES.get(name, (-_ANY, _ANY))
                    if not (lo <= v <= hi or math.isnan(v)):
                        raise InputError(source, f"line {line}, column {name}", cell[:40],
                                         f"a number in [{lo:g}, {hi:g}]")  # fmt: skip
                    vals.append(v)
                if n and vals[0] <= t_last:
                    raise InputError(source, f"line {line}, column t", f"{vals[0]!r} after {t_last!r}",
                                     "times that increase row by row")  # fmt: skip
                if n == 1 and not _DT[0] <= vals[0] - t_first <= _DT[1]:
                    raise InputError(source, f"line {line}, column t", f"a step of {vals[0] - t_first!r} s",
                                     f"a step (the first two times) in [{_DT[0]:g}, {_DT[1]:g}] s")  # fmt: skip
                if not n:
                    t_first = vals[0]
                t_last = vals[0]
                for col, v in zip(columns, vals):
                    col.append(v)
                n += 1
        except csv.Error as err:
            raise InputError(source, f"line {line}", f"unreadable text ({err})", "a UTF-8 CSV trace") from None
    if not n:
        raise InputError(source, "", "a header and no rows", "at least one row")
    cols = {name: np.frombuffer(col, dtype=float) for name, col in zip(names, columns)}
    unknown = np.full(n, np.nan)  # what a trace does not hold: one array, read-only, for each
    unknown.flags.writeable = False
    for name in (*RECORD_EXTRA, *HAND_COLUMNS):
        cols.setdefault(name, unknown)
    t = cols["t"]
    dt = float(t[1] - t[0]) if n > 1 else 0.001
    return Replay(source, "trace", cols, device, None, dt)


_last_run: tuple[str, Replay] | None = None
"""The last scenario run for a replay, with its key (:func:`run_key`): *Replay selected
scenario* pressed again on the same run shows it at once instead of running it again (a
100,000-row run takes ~27 s here, ``benchmarks/bench_replay.py``). One is kept: a 100,000-row
replay holds 28 MB."""
_last_lock = threading.Lock()


def run_key(sc: Any) -> str:
    """What a scenario's run depends on, as text: the scenario's fields, the path's own points,
    the device's parameters (a path or device file changed on disk changes the key), the start
    pose itself (the fields hold it in degrees, where angles an ulp apart can be one number) and
    the file."""
    path = None if sc.path is None else sc.path.to_dict()
    return json.dumps([sc.to_dict(), path, repr(sc.device), repr(sc.start), sc.source], sort_keys=True, default=repr)


def _run_scenario(p: Path) -> Replay:
    from pter_lab.scenario import Scenario

    global _last_run
    sc = Scenario.from_yaml(p)
    sc.check_recordable("--replay")
    key = run_key(sc)
    with _last_lock:
        if _last_run is not None and _last_run[0] == key:
            return _last_run[1]
    rep = _replay_of_run(p, sc)
    with _last_lock:
        _last_run = (key, rep)
    return rep


def _replay_of_run(p: Path, sc: Any) -> Replay:
    from pter_lab.session import Session

    session = Session.from_scenario(sc, record=True)
    try:
        session.run(sc.steps)
    except StepError as exc:  # the run cannot be computed: nothing to replay (`run` exits 1 on it)
        raise InputError(str(p), "", f"a run that fails at t = {session.k * sc.dt:.6g} s (step {session.k + 1} of "
                         f"{sc.steps}: {exc})", "a scenario that runs (see pter-lab run)") from None  # fmt: skip
    if not session.rows:
        raise InputError(str(p), "duration", "a run of 0 steps", "a scenario of at least one step")
    data = session.rows.table().T  # the rows' own memory (read-only: kept for the next load of the same run)
    names = (*TRACE_COLUMNS, *RECORD_EXTRA, *HAND_COLUMNS)
    cols = {name: data[i] for i, name in enumerate(names)}
    return Replay(str(p), "scenario", cols, sc.device, sc.path, sc.dt)


__all__ = ["Replay", "load_replay"]
