"""The study file: who, on which paths, under which conditions (validated like every format).

::

    version: 1
    name: passive laws vs the active twin
    device: default                     # or a device file
    paths: [../paths/base_arc.yaml, ../paths/offset_circle.yaml]
    users: 200                          # simulated people (the same ones meet every condition)
    seed: 0                             # population seed: user i's seed derives from it
    population: {model: follower, params: {speed: [0.06, 0.14], delay: 0.2}}
    duration: 8.0                       # s per trial
    dt: 0.001                           # s
    sensors: realistic                  # or ideal
    noise: mt19937                      # sensor-noise generator: mt19937 (default) or philox
    chunk: 8                            # users per chunk (a unit of work, of resuming)
    conditions:                         # each entry expands: translator and param lists multiply
      - {law: free}
      - {law: impedance, translator: [cone, geometric, naive], params: {stiffness: [1000, 2000]}}
      - {name: twin, law: active}
    baseline: free                      # a condition name
    sweep:                              # optional: pick a law's parameters on training users
      law: impedance
      translator: cone
      grid: {stiffness: [500, 1500, 3000], damping: [10, 30]}      # or
      # random: {samples: 12, seed: 1, ranges: {stiffness: [200, 3000]}}
      train_fraction: 0.2               # users 0 .. n_train-1 pick; the others report
      objective: rms_error_mm           # a metric, minimised (mean over training users)

A condition's name is ``law[+translator]`` followed by ``name=value`` for each parameter given
in its entry, unless the entry has a ``name:`` (allowed when it expands to one condition).

Limits (each broken one is an :class:`~pter_lab.errors.InputError`): a trial is a scenario, so
``duration`` and ``dt`` have the scenario ranges and at most :data:`~pter_lab.config.MAX_STEPS`
steps; at most :data:`MAX_USERS` users, :data:`MAX_PATHS` paths, :data:`MAX_CONDITIONS`
conditions, :data:`MAX_CANDIDATES` sweep candidates (both counted before they are expanded) and
:data:`MAX_TRIALS` trials in all (training and reported).
"""

from __future__ import annotations

import itertools
import math
import os
import re
import unicodedata
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from pter_lab.config import (
    MAX_NAME_CHARS,
    MAX_SEED,
    MAX_STEPS,
    NOT_IN_NAMES,
    Fields,
    check_file,
    check_number,
    check_string,
    load_yaml,
    resolve,
)
from pter_lab.errors import InputError
from pter_lab.physics.hand import check_coupling_step
from pter_lab.physics.noise import DEFAULT_NOISE, NOISE_GENERATORS
from pter_lab.users import Population, check_correction_step

METRICS: dict[str, tuple[str, float, str]] = {
    # key: (results CSV column, scale to the unit, label with unit); statistics are over users
    "rms_error_mm": ("path_error_m.rms", 1e3, "RMS path error (mm)"),
    "max_error_mm": ("path_error_m.max", 1e3, "max path error (mm)"),
    "human_work_J": ("energy_J.human_work", 1.0, "human work (J)"),
    "progress_speed_m_s": ("progress_speed_m_s", 1.0, "progress speed (m/s)"),
    "passivity_violations": ("passivity.violations", 1.0, "passivity violations (steps)"),
}
OBJECTIVES: tuple[str, ...] = ("rms_error_mm", "max_error_mm", "human_work_J")
"""Metrics a sweep may minimise."""

MAX_USERS = 100_000
"""Most simulated users in a study."""
MAX_PATHS = 1_000
"""Most path files in a study."""
MAX_CONDITIONS = 1_000
"""Most conditions in a study (after the entries' translator and parameter lists multiply)."""
MAX_CANDIDATES = 10_000
"""Most candidates of a sweep (the product of its grid's value lists, or its random samples)."""
MAX_TRIALS = 1_000_000
"""Most trials in a study: reported (users × (conditions + a sweep's pick) × paths) and training
(training users × candidates × paths). Each is a results row held in memory (a few KB)."""


@dataclass(frozen=True)
class Condition:
    """One arm of the study: a law, its translator and parameter values."""

    name: str
    law: str
    translator: str | None
    params: tuple[tuple[str, float], ...] = ()

    def params_dict(self) -> dict[str, float]:
        return dict(self.params)


@dataclass(frozen=True)
class Sweep:
    law: str
    translator: str | None
    candidates: tuple[Condition, ...]
    train_fraction: float
    objective: str


@dataclass(frozen=True)
class StudySpec:
    """A validated study file."""

    name: str
    source: str
    device_spec: str
    """"default", "decoupled" or an absolute device file."""
    paths: tuple[str, ...]
    """Absolute path files."""
    users: int
    seed: int
    population: Population
    duration: float
    dt: float
    sensors_ideal: bool
    chunk: int
    conditions: tuple[Condition, ...]
    baseline: str
    sweep: Sweep | None = None
    device_data: tuple | None = None
    """The device file's mapping, frozen (None for a bundled device): the trials carry it."""
    noise: str = DEFAULT_NOISE
    """The sensor-noise generator of every trial (:data:`pter_lab.physics.noise.NOISE_GENERATORS`)."""
    path_data: tuple = ()
    """Each path file's mapping as read at load, frozen (the trials carry it; the file is read once)."""

    @property
    def n_train(self) -> int:
        """Users 0 .. n_train-1 pick the sweep's parameters (0 without a sweep)."""
        if self.sweep is None:
            return 0
        return max(1, min(self.users - 1, int(math.floor(self.sweep.train_fraction * self.users + 0.5))))

    @property
    def n_trials(self) -> int:
        """Every trial of the study: reported and training."""
        n_main = len(self.conditions) + (1 if self.sweep else 0)
        n_train = len(self.sweep.candidates) if self.sweep else 0
        return ((self.users - self.n_train) * n_main + self.n_train * n_train) * len(self.paths)

    def with_overrides(self, *, users: int | None = None, duration: float | None = None) -> StudySpec:
        s = self
        if users is not None:
            if users < (2 if self.sweep else 1):
                raise InputError("command line", "--users", users, "at least 2 with a sweep (train + held out)"
                                 if self.sweep else "at least 1")  # fmt: skip
            if users > MAX_USERS:
                raise InputError("command line", "--users", users, f"at most {MAX_USERS} users")
            s = replace(s, users=users)
            s._check_trials("command line", "--users")
        if duration is not None:
            duration = check_number(duration, "command line", "--duration", within="duration")
            if not (duration >= s.dt):
                raise InputError("command line", "--duration", duration, f"a duration >= dt ({s.dt:g} s)")
            _check_steps(duration, s.dt, "command line", "--duration")
            s = replace(s, duration=duration)
        return s

    def _check_trials(self, source: str, field: str) -> None:
        n = self.n_trials
        if n > MAX_TRIALS:
            main = f"{self.users - self.n_train} users × {len(self.conditions) + (1 if self.sweep else 0)} conditions"
            if self.sweep:
                main = f"({main} + {self.n_train} training users × {len(self.sweep.candidates)} candidates)"
            raise InputError(source, field, f"{self.users} users, so {n} trials ({main} × {len(self.paths)} paths)",
                             f"at most {MAX_TRIALS} trials in a study")  # fmt: skip

    @classmethod
    def from_yaml(cls, file: str | Path) -> StudySpec:
        data, source = load_yaml(file)
        return cls.from_fields(Fields(data, source))

    @classmethod
    def from_fields(cls, f: Fields) -> StudySpec:
        from pter_lab.paths import load_path
        from pter_lab.paths.check import workspace_lines
        from pter_lab.physics.device import BUILT_IN_DEVICES, Device
        from pter_lab.study.trials import freeze

        f.only("version", "name", "device", "paths", "users", "seed", "population", "duration", "dt", "sensors",
               "noise", "chunk", "conditions", "baseline", "sweep")  # fmt: skip
        f.version()
        name = f.name("name", _default_name(f.source), blank="a name with visible text (or no `name:`: the file's)")
        device_spec = f.string("device", "default")
        device_data = None
        if device_spec in BUILT_IN_DEVICES:
            device = Device.load(device_spec)
        else:
            dfile = f.file("device")  # a missing file is named as this file's `device:`
            data, dsource = load_yaml(dfile)
            device = Device.from_fields(Fields(data, dsource))
            device_spec = _results_name(dfile, f.source, "device", device_spec)
            device_data = freeze(data)  # the trials carry the contents (and chunk ids hash them)
        raw_paths = f.raw("paths")
        if not isinstance(raw_paths, list) or not raw_paths or not all(isinstance(p, str) for p in raw_paths):
            raise f.error("paths", raw_paths, "a non-empty list of path files")
        if len(raw_paths) > MAX_PATHS:
            raise InputError(f.source, "paths", f"a list of {len(raw_paths)} path files",
                             f"at most {MAX_PATHS} path files")  # fmt: skip
        paths = []
        path_data: list[tuple] = []
        seen: dict[tuple[int, int], int] = {}
        for i, p in enumerate(raw_paths):
            check_string(p, f.source, f"paths[{i}]")
            pf = check_file(resolve(p, f.source), f.source, f"paths[{i}]", shown=p)
            pfile = _results_name(pf, f.source, f"paths[{i}]", p)
            st = os.stat(pf)
            key = (st.st_dev, st.st_ino)  # the same file however it is spelled (.., a link)
            if key in seen:
                raise InputError(f.source, f"paths[{i}]", f"{p!r}, the file of paths[{seen[key]}] "
                                 f"({raw_paths[seen[key]]!r})", "each path file once")  # fmt: skip
            seen[key] = i
            path = load_path(pfile)  # read once: the checks below and every trial's path_data
            lines = workspace_lines(path, device, str(Path(pfile)))
            if lines:
                raise InputError(f.source, f"paths[{i}]", repr(p), "a path file inside the device workspace: "
                                 + "; ".join(lines))  # fmt: skip
            x0, y0 = path.point_at(0.0)  # every trial starts there, as a scenario's start
            if device.is_singular(*device.inverse_kinematics(x0, y0)):
                raise InputError(f.source, f"paths[{i}]", repr(p), f"a path whose start ({x0:g}, {y0:g}) m is no "
                                 f"singular pose ({Device.SINGULAR})")  # fmt: skip
            paths.append(pfile)
            path_data.append(freeze(path.to_dict()))
        users = f.integer("users", minimum=1, maximum=MAX_USERS)
        seed = f.integer("seed", 0, minimum=0, maximum=MAX_SEED)
        population = Population.from_fields(f.sub("population", {}), seed)
        duration = f.number("duration", within="duration")
        dt = f.number("dt", 0.001, within="dt")
        if dt > duration:
            raise f.error("dt", dt, f"a step no longer than the duration ({duration:g} s)")
        _check_steps(duration, dt, f.source, "dt")
        check_correction_step(population.ranges["correction_tau"][0], dt, f.source,
                              "population.params.correction_tau")  # fmt: skip
        check_coupling_step(population.ranges["stiffness"], population.ranges["damping"], device.least_handle_mass(),
                            dt, f.source, "population.params")  # fmt: skip
        sensors = f.string("sensors", "realistic", choices=("realistic", "ideal"))
        noise = f.string("noise", DEFAULT_NOISE, choices=NOISE_GENERATORS)
        chunk = f.integer("chunk", 8, minimum=1)
        conditions: list[Condition] = []
        for item in f.items("conditions"):
            conditions += _expand(item, MAX_CONDITIONS - len(conditions))
        if not conditions:
            raise f.error("conditions", [], "at least one condition")
        sweep = _sweep(f.sub("sweep"), {c.name for c in conditions}) if f.has("sweep") else None
        names = [c.name for c in conditions]
        dup = _first_repeat(names)
        if dup is not None:
            raise f.error("conditions", dup, "condition names that are unique (a condition given twice? an "
                          "entry of one condition can take a `name:`)")  # fmt: skip
        baseline = f.string("baseline", names[0], choices=names)
        f.done()
        if sweep is not None and users < 2:
            raise f.error("users", users, "at least 2 with a sweep (training and held-out users)")
        spec = cls(name, f.source, device_spec, tuple(paths), users, seed, population, duration, dt,
                   sensors == "ideal", chunk, tuple(conditions), baseline, sweep, device_data, noise,
                   tuple(path_data))  # fmt: skip
        spec._check_trials(f.source, "users")
        return spec


def _check_steps(duration: float, dt: float, source: str, field: str) -> None:
    """A trial is a scenario run: at most MAX_STEPS steps."""
    steps = round(duration / dt)
    if steps > MAX_STEPS:
        raise InputError(source, field, f"dt = {dt:g} s for a duration of {duration:g} s ({steps} steps)",
                         f"at most {MAX_STEPS} steps per trial (round(duration / dt))")  # fmt: skip


def _count(lengths: list[int]) -> int:
    """The product of ``lengths`` (without building it)."""
    return math.prod(lengths) if lengths else 1


def _law_and_translators(f: Fields) -> tuple[str, list[str | None], Any]:
    from pter_lab.control import law_class
    from pter_lab.control.translators import TRANSLATORS

    law = f.string("law")
    cls = law_class(law, f.source, f.where("law"))
    trs: list[str | None] = [None]
    if f.has("translator"):
        raw = f.raw("translator")
        if isinstance(raw, list) and not raw:
            raise f.error("translator", raw, "a translator name or a non-empty list of them")
        trs = list(raw) if isinstance(raw, list) else [raw]
        for i, t in enumerate(trs):
            if not isinstance(t, str) or t not in TRANSLATORS:
                raise InputError(f.source, f.where("translator") + (f"[{i}]" if isinstance(raw, list) else ""),
                                 repr(t), "one of: " + ", ".join(TRANSLATORS))  # fmt: skip
        if not cls.uses_translator:
            raise f.error("translator", raw, f"no translator: law {law!r} commands capacities itself")
    elif cls.uses_translator:
        trs = ["cone"]
    return law, trs, cls


def _check_param(cls: Any, name: str, value: Any, source: str, field: str) -> float:
    """One value of a law parameter, checked as a scenario's ``params`` are (the law's own
    ``validate``: ranges, whole numbers, ``estimator: kalman``), named by the study's field."""
    decl = {p.name: p for p in cls.params}
    if name not in decl:  # named by its key, not by one of its values ([0] of a list, a range's ends)
        raise InputError(source, re.sub(r"\[[0-9]+\]$", "", field), "an unknown parameter",
                         f"one of: {', '.join(decl) or 'none'} (law {cls.name})")  # fmt: skip
    try:  # (+ 0.0: −0 is 0, so a grid of [0, -0] gives one value twice, refused, not two candidates)
        return float(cls.validate({name: value}, source, "params")[name]) + 0.0
    except InputError as exc:
        raise InputError(source, field, exc.found, exc.expected) from None


def _declared(cls: Any, name: str) -> Any:
    """The :class:`~pter_lab.control.base.Param` ``name`` of law ``cls`` (one :func:`_check_param` took)."""
    return next(p for p in cls.params if p.name == name)


def _default_name(source: str) -> str:
    """The study's name when it gives none: its file's stem, made a valid name."""
    stem = "".join(c for c in Path(source).stem if unicodedata.category(c) not in (*NOT_IN_NAMES, "Cs"))
    return stem[:MAX_NAME_CHARS] or "study"


def _results_name(file: Path, source: str, field: str, written: str) -> str:
    """``file`` as results.csv names it: UTF-8 text (a folder name of other bytes could not be
    written into the results, after every trial had run)."""
    name = str(file)
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        raise InputError(source, field, f"{written!r} ({ascii(name)})", "a file whose full name is UTF-8 text "
                         "(results.csv names it; rename the folder)") from None  # fmt: skip
    return name


def _fmt_value(v: float) -> str:
    return f"{v:g}"


def _expand(f: Fields, most: int = MAX_CONDITIONS) -> list[Condition]:
    """The conditions of one entry; at most ``most`` (counted before they are built)."""
    f.only("name", "law", "translator", "params")
    law, trs, cls = _law_and_translators(f)
    params = f.raw("params", {}) or {}
    if not isinstance(params, dict):
        raise f.error("params", params, "a mapping of parameter names to a value or a list of values")
    lengths = [len(trs)] + [len(v) if isinstance(v, list) else 1 for v in params.values()]
    n = _count(lengths)
    if n > most:
        taken = MAX_CONDITIONS - most
        before = f", after {taken} in the entries before" if taken else ""
        raise InputError(f.source, f.where("params" if params else "translator"),
                         f"an entry of {n} conditions (" + " × ".join(map(str, lengths)) + ")" + before,
                         f"at most {MAX_CONDITIONS} conditions in a study")  # fmt: skip
    axes: list[tuple[str, list[float]]] = []
    for key, value in params.items():
        where = f"{f.where('params')}.{key}"
        values = value if isinstance(value, list) else [value]
        if not values:
            raise InputError(f.source, where, "[]", "a value or a non-empty list of values")
        axes.append((str(key), [_check_param(cls, key, v, f.source, f"{where}" + (f"[{i}]" if isinstance(value,
                    list) else "")) for i, v in enumerate(values)]))  # fmt: skip
    combos = list(itertools.product(*[vals for _, vals in axes])) if axes else [()]
    out = []
    for tr in trs:
        for combo in combos:
            ps = tuple(zip([k for k, _ in axes], combo))
            name = law + (f"+{tr}" if tr else "") + "".join(f" {k}={_fmt_value(v)}" for k, v in ps)
            out.append(Condition(name, law, tr, ps))
    _check_distinct([c.name for c in out], f.source, f.where("params" if params else "translator"))
    if f.has("name"):
        given = f.name("name", blank="a condition name with visible text", in_results=True)
        if len(out) != 1:
            raise f.error("name", given, f"no `name:` on an entry that expands to {len(out)} conditions")
        out = [replace(out[0], name=given)]
    f.done()
    return out


def _sweep(f: Fields, taken: set[str]) -> Sweep:
    f.only("law", "translator", "grid", "random", "train_fraction", "objective")
    law, trs, cls = _law_and_translators(f)
    if len(trs) != 1:
        raise f.error("translator", trs, "one translator")
    tr = trs[0]
    if f.has("grid") == f.has("random"):
        raise InputError(f.source, f.prefix, sorted(f.data), "exactly one of `grid:` or `random:`")
    combos: list[tuple[tuple[str, float], ...]] = []
    if f.has("grid"):
        g = f.raw("grid")
        if not isinstance(g, dict) or not g:
            raise f.error("grid", g, "a mapping of parameter names to lists of values")
        lengths = [len(v) if isinstance(v, list) else 1 for v in g.values()]
        if _count(lengths) > MAX_CANDIDATES:
            raise InputError(f.source, f.where("grid"), f"a grid of {_count(lengths)} candidates ("
                             + " × ".join(map(str, lengths)) + ")",
                             f"at most {MAX_CANDIDATES} sweep candidates")  # fmt: skip
        axes = []
        for key, values in g.items():
            where = f"{f.where('grid')}.{key}"
            if not isinstance(values, list) or not values:
                raise InputError(f.source, where, repr(values), "a non-empty list of values")
            checked = [_check_param(cls, key, v, f.source, f"{where}[{i}]") for i, v in enumerate(values)]
            axes.append((str(key), checked))
        for combo in itertools.product(*[v for _, v in axes]):
            combos.append(tuple(zip([k for k, _ in axes], combo)))
    else:
        r = f.sub("random")
        r.only("samples", "seed", "ranges")
        n = r.integer("samples", minimum=1, maximum=MAX_CANDIDATES)
        seed = r.integer("seed", 0, minimum=0, maximum=MAX_SEED)
        rg = r.raw("ranges")
        if not isinstance(rg, dict) or not rg:
            raise r.error("ranges", rg, "a mapping of parameter names to [low, high]")
        bounds = []
        for key, lohi in rg.items():
            where = f"{r.where('ranges')}.{key}"
            if not isinstance(lohi, list) or len(lohi) != 2:
                raise InputError(f.source, where, repr(lohi), "[low, high]")
            lo = _check_param(cls, key, lohi[0], f.source, where + "[0]")
            hi = _check_param(cls, key, lohi[1], f.source, where + "[1]")
            if hi <= lo:
                raise InputError(f.source, where, repr(lohi), "[low, high] with low < high")
            decl = _declared(cls, key)
            least = decl.least_nonzero
            if 0.0 < least and lo < least and hi > 0.0:  # draws in (0, least) are values the law refuses
                raise InputError(f.source, where, repr(lohi), f"a range that draws no value in (0, {least:g}), which "
                                 f"the law refuses (0 is none): low >= {least:g}")  # fmt: skip
            if decl.flag and lo < 0.0:  # a flag is not a point of the scale: draws between it and 0 are refused
                raise InputError(f.source, where, repr(lohi), f"a range within [0, {decl.maximum:g}] ({decl.minimum:g} "
                                 f"is a flag, {decl.flag}: put it on a `grid:`)")  # fmt: skip
            bounds.append((str(key), lo, hi, decl.whole))
        r.done()
        u = np.random.default_rng(seed).random((n, len(bounds)))
        for row in u:  # a whole-number parameter: uniform over the integers lo … hi (the same u)
            combos.append(tuple((k, float(min(lo + math.floor(ui * (hi - lo + 1.0)), hi)) if whole
                                 else float(lo + (hi - lo) * ui)) for (k, lo, hi, whole), ui in zip(bounds, row)))
    train = f.number("train_fraction", 0.2, minimum=0.0, maximum=1.0)
    if not 0.0 < train < 1.0:
        raise f.error("train_fraction", train, "a fraction strictly between 0 and 1")
    objective = f.string("objective", "rms_error_mm", choices=OBJECTIVES)
    f.done()
    cands = []
    for ps in combos:
        name = "sweep " + law + (f"+{tr}" if tr else "") + "".join(f" {k}={_fmt_value(v)}" for k, v in ps)
        cands.append(Condition(name, law, tr, ps))
    _check_distinct([c.name for c in cands], f.source, f.where("grid" if f.has("grid") else "random"),
                    None if f.has("grid") else "random samples whose names differ (names show values to 6 "
                    "significant digits, so many samples of a narrow range can share one; whole-number parameters "
                    "repeat: sweep those on a `grid:`, or draw fewer samples)")  # fmt: skip
    clash = sorted({c.name for c in cands} & taken)
    if clash:
        raise InputError(f.source, f.prefix, f"a candidate named {clash[0]!r}, the name of a condition",
                         "sweep candidates named apart from the conditions (rename the condition)")  # fmt: skip
    return Sweep(law, tr, tuple(cands), train, objective)


def _first_repeat(names: list[str]) -> str | None:
    """The first name (in file order) given a second time, or None."""
    seen: set[str] = set()
    for n in names:
        if n in seen:
            return n
        seen.add(n)
    return None


def _check_distinct(names: list[str], source: str, field: str, expected: str | None = None) -> None:
    """The conditions (or sweep candidates) of one entry must have names apart: their names
    show each value to 6 significant digits, and the report and statistics go by name."""
    dup = _first_repeat(names)
    if dup is not None:
        raise InputError(source, field, f"two conditions named {dup!r}", expected or "values that differ within "
                         "their first 6 significant digits (the names show 6), each given once")  # fmt: skip
