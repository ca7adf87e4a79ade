"""Trials (one user × one condition × one path) and the engine that runs a chunk of them.

A trial carries everything needed to run it anywhere (the path geometry travels with it, and on
a device file the file's mapping: :class:`DeviceFileTrial`; a worker needs pter-lab only). An engine
runs a *chunk* — a list of trials — and returns one row (a flat dict) per trial, in order::

    rows = ScalarEngine().run_chunk(trials)

:class:`ScalarEngine` runs each trial on the scalar :class:`pter_lab.session.Session`, the
same loop as ``pter-lab run``. A batch engine takes the same chunk and returns the same rows.
Rows never depend on the chunk, the process or the machine: every seed belongs to a user.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from pter_lab.physics.noise import DEFAULT_NOISE
from pter_lab.users import FollowerParams, UserSpec

# Columns of the results CSV that say which trial a row is (then law params, user params, metrics).
ID_COLUMNS: tuple[str, ...] = (
    "row", "phase", "user", "user_seed", "path", "path_file", "path_digest", "condition", "law", "translator",
    "device", "device_digest", "duration", "dt", "sensors", "sensor_seed", "noise",
)  # fmt: skip


PHASES: tuple[str, ...] = ("main", "train")
"""A trial's phase: reported, or a sweep's training users'."""


@dataclass(frozen=True)
class Trial:
    """One user on one path under one condition."""

    phase: str
    """"main" (reported) or "train" (a sweep's training users)."""
    user: int
    """User index in the population."""
    user_seed: int
    user_params: FollowerParams
    path_index: int
    path_file: str
    """Absolute path file (for the record and for export)."""
    path_data: tuple[tuple[str, Any], ...]
    """The path file's mapping, so workers need not read it."""
    condition: str
    law: str
    translator: str | None
    params: tuple[tuple[str, float], ...]
    device_spec: str
    duration: float
    dt: float
    sensors_ideal: bool
    noise: str = field(default=DEFAULT_NOISE, kw_only=True)
    """The sensor-noise generator (:data:`pter_lab.physics.noise.NOISE_GENERATORS`)."""

    @property
    def sensor_seed(self) -> int:
        """The sensor-noise seed: the user's, per path (the same for every condition)."""
        return int(np.random.SeedSequence([self.user_seed, 7, self.path_index]).generate_state(1)[0])

    @property
    def key(self) -> tuple:
        return (self.phase, self.user, self.path_index, self.condition)

    def scenario_dict(self, path_spec: str | None = None) -> dict[str, Any]:
        """The trial as a scenario file's mapping (``pter-lab run`` replays it exactly)."""
        path = _path(self.path_data)
        start = path.point_at(0.0)
        ctl: dict[str, Any] = {"law": self.law}
        if self.translator:
            ctl["translator"] = self.translator
        if self.params:
            ctl["params"] = dict(self.params)
        return {
            "version": 1,
            "name": f"study trial: user {self.user}, {self.condition}, {path.name}",
            "device": self.device_spec,
            "path": path_spec or self.path_file,
            "controller": ctl,
            "duration": self.duration,
            "dt": self.dt,
            "sensors": "ideal" if self.sensors_ideal else "realistic",
            "seed": self.sensor_seed,
            **({} if self.noise == DEFAULT_NOISE else {"noise": self.noise}),  # a file without it is the default's
            "start": {"handle": [float(start[0]), float(start[1])]},
            "user": UserSpec("follower", self.user_seed, self.user_params).to_dict(),
        }

    def scenario(self) -> Any:
        """The :class:`~pter_lab.scenario.Scenario` of this trial, built without reading files
        (what :meth:`scenario_dict` written to a file reads back as)."""
        from pter_lab.physics.hand import HandParams, HandScript
        from pter_lab.scenario import Controller, Scenario, Start

        device = self.device()
        path = _path(self.path_data)
        x, y = path.point_at(0.0)
        start = Start(device.inverse_kinematics(x, y))
        return Scenario(
            name=f"user {self.user}, {self.condition}, {path.name}", device=device, path=path,
            controller=Controller(self.law, self.translator, dict(self.params)), duration=self.duration, dt=self.dt,
            sensors_ideal=self.sensors_ideal, seed=self.sensor_seed, start=start, hand=HandParams(),
            script=HandScript(), source="study", device_spec=self.device_spec, path_spec=self.path_file,
            user=UserSpec("follower", self.user_seed, self.user_params), noise=self.noise,
        )  # fmt: skip

    def device(self) -> Any:
        """The :class:`~pter_lab.physics.device.Device` of this trial (a bundled one)."""
        return _device(self.device_spec)


@dataclass(frozen=True)
class DeviceFileTrial(Trial):
    """A trial on a device file: the file's mapping travels with the trial (a worker does not
    read the file, and a trial never runs on a file changed since the study was read) and is
    one of its fields, so a chunk's id (a hash of its trials' fields) changes with the device's
    contents. Trials on a bundled device are plain :class:`Trial` (their chunk ids stay those
    of the studies run before)."""

    device_data: tuple[tuple[str, Any], ...]
    """The device file's mapping, frozen (:func:`freeze`)."""

    def device(self) -> Any:
        return _device_of(self.device_spec, self.device_data)


@lru_cache(maxsize=8)
def _device(spec: str) -> Any:
    from pter_lab.physics.device import Device

    return Device.load(spec)


@lru_cache(maxsize=8)
def _device_of(source: str, data: tuple[tuple[str, Any], ...]) -> Any:
    from pter_lab.config import Fields
    from pter_lab.physics.device import Device

    return Device.from_fields(Fields(_thaw(data), source))


@lru_cache(maxsize=64)
def _path(data: tuple[tuple[str, Any], ...]) -> Any:
    from pter_lab.paths import path_from_dict

    return path_from_dict(_thaw(data), "study path")


def freeze(obj: Any) -> Any:
    """A YAML-like mapping as nested tuples (hashable), for :attr:`Trial.path_data`."""
    if isinstance(obj, dict):
        return tuple((k, freeze(v)) for k, v in obj.items())
    if isinstance(obj, list):
        return ("__list__", tuple(freeze(v) for v in obj))
    return obj


@lru_cache(maxsize=64)
def digest(data: tuple[tuple[str, Any], ...]) -> str:
    """A short SHA-256 (16 hex digits) of a frozen mapping (:func:`freeze`): of the path geometry
    and the device file a trial ran on, so that an export can tell that a file has changed since."""
    text = json.dumps(_thaw(data), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _thaw(obj: Any) -> Any:
    if isinstance(obj, tuple) and len(obj) == 2 and obj[0] == "__list__":
        return [_thaw(v) for v in obj[1]]
    if isinstance(obj, tuple):
        return {k: _thaw(v) for k, v in obj}
    return obj


def flatten(m: dict, prefix: str = "") -> dict[str, Any]:
    """Nested metrics as ``a.b.c`` keys; lists become ``a[0]``, ``a[1]``."""
    out: dict[str, Any] = {}
    for k, v in m.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif isinstance(v, list):
            for i, x in enumerate(v):
                out[f"{key}[{i}]"] = x
        else:
            out[key] = v
    return out


# Metrics that are None for some laws: their flat keys, so every row has the same columns.
_OPTIONAL = {
    "torque_tracking": (
        "rms_error_Nm", "exact_fraction", "fit_residual_rms", "fit_residual_max", "region_found_fraction",
    ),
}  # fmt: skip
# Not part of a row: it depends on the machine, and rows must not.
_DROP = ("scenario", "wall_time_s", "law", "translator")


def metrics_row(m: dict) -> dict[str, Any]:
    """The metrics JSON of a run as the metric columns of a results row."""
    m = {k: v for k, v in m.items() if k not in _DROP}
    for key, subkeys in _OPTIONAL.items():
        if m.get(key) is None:
            m[key] = dict.fromkeys(subkeys)
    flat = flatten(m)
    flat["progress_speed_m_s"] = (
        flat["progress_m"] / flat["sim_time_s"] if flat.get("progress_m") is not None and flat["sim_time_s"] else None
    )
    return flat


def trial_row(t: Trial, metrics: dict) -> dict[str, Any]:
    """One results row: identity, law params (``param.*``), user params (``user.*``), metrics."""
    row = identity_row(t)
    row.update(metrics_row(metrics))
    return row


def identity_row(t: Trial) -> dict[str, Any]:
    """The columns of a results row that come from the trial itself (all but the metrics)."""
    row: dict[str, Any] = {
        "phase": t.phase, "user": t.user, "user_seed": t.user_seed, "path": _path(t.path_data).name,
        "path_file": t.path_file, "path_digest": digest(t.path_data), "condition": t.condition, "law": t.law,
        "translator": t.translator or "", "device": t.device_spec,
        "device_digest": digest(t.device_data) if isinstance(t, DeviceFileTrial) else "", "duration": t.duration,
        "dt": t.dt,
        "sensors": "ideal" if t.sensors_ideal else "realistic", "sensor_seed": t.sensor_seed,
        "noise": t.noise,
    }  # fmt: skip
    for k, v in t.params:
        row[f"param.{k}"] = v
    row["user.model"] = "follower"
    for k, v in t.user_params.as_dict().items():
        row[f"user.{k}"] = v
    return row


_TEMPLATES: dict[tuple, dict[str, Any]] = {}


def _metrics_template(t: Trial) -> dict[str, Any]:
    """The metric columns of a session of ``t``'s law that has not stepped: the keys of every
    row of that law, and a value of each column's type (None where a row may have None: the
    torque tracking of laws without a desired torque, the progress speed)."""
    key = (t.law, t.translator, t.device_spec, getattr(t, "device_data", None))
    if key not in _TEMPLATES:
        from pter_lab.session import Session

        sc = t.scenario()
        _TEMPLATES[key] = metrics_row(Session.from_scenario(sc).metrics(scenario=sc.name, wall_time=0.0))
    return _TEMPLATES[key]


def row_problem(t: Trial, row: Any) -> str | None:
    """Why ``row`` (read back from a chunk file) cannot be ``t``'s results row, or None.

    A row must have exactly the keys of a fresh row of ``t``; its identity columns
    (:func:`identity_row`) equal to ``t``'s, of the same types; each metric of the type of a
    fresh row's (an integer, a float, or None where fresh rows may be None), finite and within
    its range (:data:`_METRIC_RANGES`, else ±1e12); its steps and simulated time the trial's.
    """
    if not isinstance(row, dict):
        return f"a row that is {_short(row)}, not a mapping"
    ident = identity_row(t)
    template = _metrics_template(t)
    if row.keys() != ident.keys() | template.keys():
        missing = [k for k in (*ident, *template) if k not in row]
        extra = [k for k in row if k not in ident and k not in template]
        return f"missing the key {missing[0]!r}" if missing else f"an unknown key {_short(extra[0])}"
    for k, want in ident.items():
        got = row[k]
        if type(got) is not type(want) or got != want:
            return f"{k} = {_short(got)} where the trial has {want!r}"
    for k, like in template.items():
        got = row[k]
        if like is None:
            ok = got is None or (type(got) is float and math.isfinite(got))
        elif isinstance(like, (int, float)):
            ok = type(got) is type(like) and (math.isfinite(got) or not math.isfinite(like))
        else:
            ok = type(got) is type(like)
        if not ok:
            kind = "a finite number or nothing" if like is None else f"a finite {type(like).__name__}"
            return f"{k} = {_short(got)}, not {kind}"
        lo, hi = _METRIC_RANGES.get(k, _ANY_METRIC)
        if got is not None and not isinstance(got, bool) and isinstance(got, (int, float)) and not lo <= got <= hi:
            return f"{k} = {_short(got)}, outside [{lo:g}, {hi:g}]"
    steps = round(t.duration / t.dt)
    if row["steps"] != steps or row["sim_time_s"] != steps * t.dt:
        return f"steps = {_short(row['steps'])}, sim_time_s = {_short(row['sim_time_s'])} where the trial runs {steps}"
    return None


_ANY_METRIC = (-1e12, 1e12)
"""Where every number of a results row lies (a P-TER trial's energies, errors and powers are
many orders of magnitude inside): a tampered 1e308 would overflow the study's sums."""
_METRIC_RANGES = {
    "path_error_m.rms": (0.0, 1e12), "path_error_m.max": (0.0, 1e12), "passivity.violations": (0, 10**12),
    "torque_tracking.rms_error_Nm": (0.0, 1e12), "torque_tracking.fit_residual_rms": (0.0, 1e12),
    "torque_tracking.fit_residual_max": (0.0, 1e12), "torque_tracking.exact_fraction": (0.0, 1.0),
    "torque_tracking.region_found_fraction": (0.0, 1.0),
}  # fmt: skip
"""Tighter ranges of the metrics that cannot be negative (or are fractions)."""


def _short(v: Any) -> str:
    from pter_lab.config import show

    return show(v, 60)


def run_trial(t: Trial) -> dict[str, Any]:
    """Run one trial on the scalar session; its results row."""
    from pter_lab.physics.dynamics import StepError
    from pter_lab.session import Session

    sc = t.scenario()
    s = Session.from_scenario(sc)
    try:
        s.run(sc.steps)
    except StepError as exc:  # which trial, and when: the study names it
        raise StepError(f"{describe(t)}, at t = {s.k * sc.dt:.6g} s: {exc}") from None
    return trial_row(t, s.metrics(scenario=sc.name, wall_time=0.0))


def describe(t: Trial) -> str:
    """A trial as messages name it: phase, user, condition, path."""
    return f"the {t.phase} trial of user {t.user} under {t.condition} on {_path(t.path_data).name}"


class ScalarEngine:
    """Runs a chunk trial by trial on the scalar session (the reference engine)."""

    name = "scalar"

    def run_chunk(self, trials: Sequence[Trial], progress: Callable[[int], None] | None = None) -> list[dict]:
        """One row per trial, in order; ``progress(1)`` after each trial."""
        rows = []
        for t in trials:
            rows.append(run_trial(t))
            if progress is not None:
                progress(1)
        return rows


def _batch_engine() -> Any:
    from pter_lab.study.batch_engine import BatchEngine

    return BatchEngine()


# "batch": a chunk as one BatchSession (pter_lab.study.batch_engine); its rows are the scalar's
# to the bit with the compiled kernels and to round-off (1e-9 relative) without them, so
# "scalar" stays the reference.
ENGINES: dict[str, Callable[[], Any]] = {"scalar": ScalarEngine, "batch": _batch_engine}


def run_chunk(trials: Sequence[Trial], engine: str = "scalar") -> list[dict]:
    """A module-level entry point (what Dask workers call)."""
    return ENGINES[engine]().run_chunk(trials)


def is_missing(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))
