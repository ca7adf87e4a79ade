"""The scenario file: a scripted drag, validated into a typed object.

```yaml
version: 1
name: push along the base arc
device: default                # default | decoupled | a device file (relative to this file)
path: ../paths/base_arc.yaml   # optional
controller: {law: impedance, translator: cone, params: {stiffness: 1500, damping: 30}}
duration: 4.0                  # s; the run has round(duration / dt) steps
dt: 0.001                      # s, control and physics step; step k starts at t = k·dt
sensors: realistic             # or ideal
seed: 0
noise: mt19937                 # the sensor-noise generator: mt19937 (the default) or philox
start: {handle: [0.0, 0.40]}   # or {joints_deg: [a, b], joint_velocity_deg_s: [w1, w2]}
hand:
  stiffness: 400               # N/m
  damping: 6                   # N·s/m
  max_force: 40                # N
  targets:                     # the virtual hand's target, linearly interpolated
    - {t: 0.0, at: [0.0, 0.40]}
    - {t: 2.0, at: [0.25, 0.33]}
  forces:                      # direct forces on the handle, summed; windows are [from, to)
    - {from: 0.0, to: 4.0, push_toward: [0.3, 0.5], magnitude: 10.0}
    - {from: 1.0, to: 1.5, constant: [5.0, 0.0]}
user: {model: follower}        # optional: a simulated user instead of targets/forces
```

Scripted targets and forces are evaluated at the start of each step. Every number is
checked against its physical range (:data:`pter_lab.config.BOUNDS`) and the counts against
:data:`~pter_lab.config.MAX_STEPS`, :data:`~pter_lab.config.MAX_TARGETS` and
:data:`~pter_lab.config.MAX_FORCES`; every error is an :class:`~pter_lab.errors.InputError`
naming this file and the field.
"""

from __future__ import annotations

import contextlib
import math
import weakref
from collections.abc import Iterator
from contextvars import ContextVar
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from pter_lab.config import BOUNDS, MAX_FORCES, MAX_RECORDED_STEPS, MAX_STEPS, MAX_TARGETS, Fields, load_yaml, show
from pter_lab.errors import InputError
from pter_lab.physics.device import BUILT_IN_DEVICES, Device
from pter_lab.physics.hand import HandParams, HandScript, ScriptedForce, TargetKey, check_arm_step
from pter_lab.physics.noise import DEFAULT_NOISE, NOISE_GENERATORS
from pter_lab.users import UserSpec, check_correction_step


@dataclass(frozen=True)
class Controller:
    law: str = "free"
    translator: str | None = None
    params: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Start:
    """Initial pose: joint angles (rad) and velocities (rad/s)."""

    theta: tuple[float, float]
    omega: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class Scenario:
    """A scripted drag: device, path, controller, timing, sensors, start and hand."""

    name: str
    device: Device
    path: Any
    """A ``pter_lab.paths.Path`` or None."""
    controller: Controller
    duration: float
    dt: float
    sensors_ideal: bool
    seed: int
    start: Start
    hand: HandParams
    script: HandScript
    source: str = "built-in"
    device_spec: str = "default"
    """How the file named the device ("default" or a path as written)."""
    path_spec: str | None = None
    """How the file named the path (as written)."""
    user: UserSpec | None = None
    """A simulated user (``user:``) that moves the handle instead of the hand script."""
    noise: str = DEFAULT_NOISE
    """The sensor-noise generator (:data:`pter_lab.physics.noise.NOISE_GENERATORS`)."""

    @property
    def steps(self) -> int:
        """round(duration / dt): step k starts at t = k·dt."""
        return int(round(self.duration / self.dt))

    def check_recordable(self, what: str = "--trace/--plot") -> None:
        """Raise an :class:`InputError` when a run that keeps every row would hold more than
        :data:`~pter_lab.config.MAX_RECORDED_STEPS` rows (about 1 KB each)."""
        if self.steps > MAX_RECORDED_STEPS:
            raise InputError(self.source, "duration", f"{self.steps} steps with {what}",
                             f"at most {MAX_RECORDED_STEPS} steps in a run that keeps every row")  # fmt: skip

    @classmethod
    def from_yaml(cls, path: str | Path) -> Scenario:
        data, source = load_yaml(path)
        return cls.from_fields(Fields(data, source))

    @classmethod
    def from_fields(cls, f: Fields) -> Scenario:
        from pter_lab.paths import load_path
        from pter_lab.paths.check import workspace_lines

        f.only("version", "name", "device", "path", "controller", "duration", "dt", "sensors", "seed", "noise", "start",
               "hand", "user")  # fmt: skip
        f.version()
        name = f.name("name", Path(f.source).stem[:100], blank=_NAME_EXPECTED)
        device_spec = f.string("device", "default")
        if device_spec not in BUILT_IN_DEVICES:
            f.file("device")  # a missing file is named as this file's `device:` field
        device = Device.load(device_spec, relative_to=f.source)
        path = None
        path_spec = None
        if f.has("path"):
            path_spec = f.string("path")
            pfile = f.file("path")
            path = load_path(pfile)
            lines = workspace_lines(path, device, str(pfile))  # (the path as read once)
            if lines:
                raise f.error("path", path_spec, "a path inside the device workspace: " + "; ".join(lines))
        controller, duration, dt, sensors_ideal, seed, noise = _settings(f)
        start = _start(f, device)
        hand, script, user = _person(f, device, path, dt)
        f.done()
        _remember(script)
        with checked_inputs():  # every value was just checked as its field
            return cls(name, device, path, controller, duration, dt, sensors_ideal, seed, start, hand, script,
                       f.source, device_spec, path_spec, user, noise)  # fmt: skip

    def __post_init__(self) -> None:
        """A scenario built in Python (``Scenario(...)``, ``dataclasses.replace(sc, seed=-1)``,
        :meth:`with_controller`) meets a scenario file's rules: each value is checked as its
        field in a file is (on the mapping :meth:`to_dict` would write; the start pose in
        radians), and the first that breaks one is an :class:`~pter_lab.errors.InputError` from
        ``Scenario built in Python (from <source>)``. The device and path objects are taken as
        they are (their files were checked where they were read); the path's workspace is not
        checked again, nor a hand script already checked (scripts are frozen)."""
        if _TRUSTED.get():
            return
        src = f"Scenario built in Python (from {self.source})"
        _check_types(src, device=self.device, controller=self.controller, start=self.start, hand=self.hand,
                     script=self.script)  # fmt: skip
        if not isinstance(self.sensors_ideal, bool):
            raise InputError(src, "sensors_ideal", show(self.sensors_ideal), "True or False")
        if self.user is not None and not isinstance(self.user, UserSpec):
            raise InputError(src, "user", f"a {type(self.user).__name__}", "None or a pter_lab.users.UserSpec")
        c = self.controller
        data: dict[str, Any] = {
            "name": self.name, "controller": {"law": c.law, **({"translator": c.translator} if c.translator else {}),
                                              "params": c.params},
            "duration": self.duration, "dt": self.dt, "sensors": "ideal" if self.sensors_ideal else "realistic",
            "seed": self.seed, "noise": self.noise,
        }  # fmt: skip
        known = _known(self.script)
        try:
            if self.user is None:
                data["hand"] = hand_dict(self.hand, HandScript() if known else self.script)
            else:
                data["user"] = self.user.to_dict()
        except (TypeError, ValueError, AttributeError) as exc:  # e.g. a target that is not two numbers
            raise InputError(src, "hand" if self.user is None else "user", f"values that do not form a scenario's "
                             f"`hand:` or `user:` ({exc})", "the types of HandParams, HandScript and "
                             "UserSpec") from None  # fmt: skip
        f = Fields(data, src)
        f.name("name", blank=_NAME_EXPECTED)
        dt = _settings(f)[2]
        _check_start(self.start, self.device, src)
        _person(f, self.device, self.path, dt, script=self.script if known else None)
        f.done()
        _remember(self.script)

    def with_controller(self, law: str | None = None, translator: str | None = None) -> Scenario:
        """The same scenario under another law and/or translator. When the law changes, the
        params the new law also declares are kept (``impedance`` → ``active`` keeps its gains),
        the others dropped."""
        from pter_lab.control import law_class

        if law is None and translator is None:
            return self
        c = self.controller
        if law is not None and law != c.law:
            cls = law_class(law)
            names = {p.name for p in cls.params}
            c = Controller(law, c.translator if cls.uses_translator else None,
                           {k: v for k, v in c.params.items() if k in names})  # fmt: skip
        if translator is not None:
            c = Controller(c.law, translator, c.params)
        return replace(self, controller=c)

    def to_dict(self) -> dict:
        """A mapping that :meth:`from_fields` reads back (paths relative to the file's folder)."""
        out: dict[str, Any] = {"version": 1, "name": self.name, "device": self.device_spec}
        if self.path_spec is not None:
            out["path"] = self.path_spec
        ctl: dict[str, Any] = {"law": self.controller.law}
        if self.controller.translator:
            ctl["translator"] = self.controller.translator
        if self.controller.params:
            ctl["params"] = dict(self.controller.params)
        out["controller"] = ctl
        out["duration"] = self.duration
        out["dt"] = self.dt
        out["sensors"] = "ideal" if self.sensors_ideal else "realistic"
        out["seed"] = self.seed
        if self.noise != DEFAULT_NOISE:  # a file without the field is the default's
            out["noise"] = self.noise
        out["start"] = {
            "joints_deg": [math.degrees(a) for a in self.start.theta],
            "joint_velocity_deg_s": [math.degrees(w) for w in self.start.omega],
        }
        if self.user is None:  # a simulated user's arm is its own (user.params)
            out["hand"] = hand_dict(self.hand, self.script)
        else:
            out["user"] = self.user.to_dict()
        return out

    def save(self, file: str | Path) -> None:
        Path(file).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False), encoding="utf-8")


def hand_dict(hand: HandParams, script: HandScript) -> dict[str, Any]:
    """A scenario file's ``hand:`` mapping of ``hand`` and ``script``."""
    out: dict[str, Any] = {"stiffness": hand.stiffness, "damping": hand.damping, "max_force": hand.max_force}
    if script.targets:
        out["targets"] = [{"t": k.t, "at": list(k.at)} for k in script.targets]
    if script.forces:
        forces = []
        for sf in script.forces:
            item: dict[str, Any] = {"from": sf.start, "to": sf.stop}
            if sf.constant is not None:
                item["constant"] = list(sf.constant)
            else:
                item["push_toward"] = list(sf.push_toward or (0.0, 0.0))
                item["magnitude"] = sf.magnitude
            forces.append(item)
        out["forces"] = forces
    return out


def check_session_inputs(source: str, device: Any, dt: Any, seed: Any, noise: Any, sensors_ideal: Any, start: Any,
                         hand: Any, script: Any) -> None:  # fmt: skip
    """What :class:`~pter_lab.session.Session` (and each member of a batch) takes directly, by
    a scenario file's rules: ``dt``, ``seed``, ``noise``, the sensors flag, the start pose
    (rad, rad/s), the hand's coupling and script, and the hand's step limit on ``device``.
    Raises an :class:`~pter_lab.errors.InputError` from ``source`` naming the argument."""
    if _TRUSTED.get():
        return
    _check_types(source, device=device, start=start, hand=hand, script=script)
    if not isinstance(sensors_ideal, bool):
        raise InputError(source, "sensors_ideal", show(sensors_ideal), "True or False")
    known = _known(script)
    try:
        data = {"dt": dt, "seed": seed, "noise": noise, "hand": hand_dict(hand, HandScript() if known else script)}
    except (TypeError, ValueError, AttributeError) as exc:
        raise InputError(source, "hand", f"a hand or script that does not form a scenario's `hand:` ({exc})",
                         "the types of HandParams and HandScript") from None  # fmt: skip
    f = Fields(data, source)
    dt = f.number("dt", within="dt")
    f.integer("seed", within="seed")
    f.string("noise", choices=NOISE_GENERATORS)
    _check_start(start, device, source)
    hand, _ = _hand(f)
    if script.targets:
        check_arm_step(hand, device.least_handle_mass(), dt, source, "hand")
    f.done()
    _remember(script)


def _check_types(source: str, **values: Any) -> None:
    kinds = {"device": Device, "controller": Controller, "start": Start, "hand": HandParams, "script": HandScript}
    for key, value in values.items():
        kind = kinds[key]
        if not isinstance(value, kind):
            raise InputError(source, key, f"a {type(value).__name__}", f"a {kind.__module__}.{kind.__name__}")


_NAME_EXPECTED = "a name with visible text (or no `name:`: the file's)"

_TRUSTED: ContextVar[bool] = ContextVar("scenario_inputs_checked", default=False)
"""True while a scenario (or session) is built of values that were just checked."""


@contextlib.contextmanager
def checked_inputs() -> Iterator[None]:
    """Inside, :class:`Scenario` and :func:`check_session_inputs` take their values as checked
    (what :meth:`Scenario.from_fields` has just read, a checked scenario's own values)."""
    token = _TRUSTED.set(True)
    try:
        yield
    finally:
        _TRUSTED.reset(token)


_CHECKED_SCRIPTS: weakref.WeakValueDictionary[int, HandScript] = weakref.WeakValueDictionary()
"""Hand scripts already checked, by id (frozen: a script checked once stays valid; a
thousand ``replace(sc, seed=i)`` check its hundreds of targets once)."""


def _known(script: HandScript) -> bool:
    return _CHECKED_SCRIPTS.get(id(script)) is script


def _remember(script: HandScript) -> None:
    _CHECKED_SCRIPTS[id(script)] = script


def _settings(f: Fields) -> tuple[Controller, float, float, bool, int, str]:
    """``controller``, ``duration``, ``dt``, ``sensors``, ``seed``, ``noise``: checked and read."""
    from pter_lab.control import law_class

    c = f.sub("controller", {"law": "free"})
    c.only("law", "translator", "params")
    law = c.string("law")
    cls_law = law_class(law, f.source, c.where("law"))
    translator = c.string("translator", None) if c.has("translator") else None
    if translator is not None:
        from pter_lab.control.translators import TRANSLATORS

        if translator not in TRANSLATORS:
            raise c.error("translator", translator, "one of: " + ", ".join(TRANSLATORS))
        if not cls_law.uses_translator:
            raise c.error("translator", translator, f"no translator: law {law!r} takes none")
    params = cls_law.validate(c.raw("params", {}), f.source, c.where("params"))
    c.done()
    duration = f.number("duration", within="duration")
    dt = f.number("dt", 0.001, within="dt")
    if dt > duration:
        raise f.error("dt", dt, f"a step no longer than the duration ({duration:g} s)")
    steps = round(duration / dt)
    if steps > MAX_STEPS:
        raise InputError(f.source, "dt", f"{dt:g} s for a duration of {duration:g} s ({steps} steps)",
                         f"at most {MAX_STEPS} steps per run (round(duration / dt))")  # fmt: skip
    sensors = f.string("sensors", "realistic", choices=("realistic", "ideal"))
    seed = f.integer("seed", 0, within="seed")
    noise = f.string("noise", DEFAULT_NOISE, choices=NOISE_GENERATORS)
    return Controller(law, translator, params), duration, dt, sensors == "ideal", seed, noise


def _person(f: Fields, device: Device, path: Any, dt: float,
            script: HandScript | None = None) -> tuple[HandParams, HandScript, UserSpec | None]:  # fmt: skip
    """``hand`` and ``user``: checked and read, with the arm's step limit on this device
    (``script``: a script already checked, in place of ``hand``'s targets and forces)."""
    hand, read = _hand(f)
    script = read if script is None else script
    user = _user(f, path, script, dt)
    arm, where = (hand, "hand") if user is None else (user.params, "user.params")
    if user is not None or script.targets:  # a hand with no targets holds nothing: its spring never acts
        check_arm_step(arm, device.least_handle_mass(), dt, f.source, where)
    return hand, script, user


def _check_start(start: Start, device: Device, source: str) -> None:
    """A built scenario's start pose (rad, rad/s) by the rules of a file's `start:`."""
    shown = [show(v) for v in (*start.theta, *start.omega)]
    try:
        theta = tuple(float(a) for a in start.theta)
        omega = tuple(float(w) for w in start.omega)
        ok = len(theta) == 2 == len(omega) and all(math.isfinite(v) for v in (*theta, *omega))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(source, "start", f"theta={shown[:2]}, omega={shown[2:]}",
                         "two finite joint angles (rad) and two finite joint velocities (rad/s)")  # fmt: skip
    if device.limits is not None and (problem := device.limits.problem(*theta)) is not None:
        raise InputError(source, "start.theta", show(theta), f"a pose within the joint limits ({problem})")
    if device.is_singular(*theta):
        raise InputError(source, "start.theta", show(theta),
                         f"a pose whose elbow angle θ2 − θ1 is not 0° or 180° ({Device.SINGULAR})")  # fmt: skip
    bound = BOUNDS["angular_velocity"][0]  # (deg/s) a file's value w reads as radians(w): compared as that
    if not all(math.radians(bound.low) <= w <= math.radians(bound.high) for w in omega):
        raise InputError(source, "start.omega", show(omega), f"joint velocities in {bound.describe()} (as rad/s)")


def _start(f: Fields, device: Device) -> Start:
    if not f.has("start"):
        raise InputError(f.source, f.where("start"), "nothing (missing key)", "a start pose: `start: {handle: "
                         "[x, y]}` (m) or `start: {joints_deg: [θ1, θ2]}`, optionally with `joint_velocity_deg_s: "
                         "[ω1, ω2]`")  # fmt: skip
    s = f.sub("start")
    s.only("handle", "joints_deg", "joint_velocity_deg_s")
    if s.has("handle") == s.has("joints_deg"):
        raise InputError(f.source, s.prefix, sorted(s.data), "exactly one of `handle: [x, y]` or `joints_deg: [a, b]`")
    if s.has("handle"):
        x, y = s.vector("handle", within="coordinate")
        theta = device.inverse_kinematics(x, y, source=f.source, field=s.where("handle"))
    else:
        a, b = s.vector("joints_deg", within="angle")
        theta = (math.radians(a), math.radians(b))
        if device.limits is not None:
            problem = device.limits.problem(*theta)
            if problem is not None:
                raise s.error("joints_deg", [a, b], f"a pose within the joint limits ({problem})")

    if device.is_singular(*theta):  # the laws would divide by J
        key = "handle" if s.has("handle") else "joints_deg"
        raise s.error(key, s.data[key], f"a pose whose elbow angle θ2 − θ1 is not 0° or 180° ({Device.SINGULAR})")
    w = s.vector("joint_velocity_deg_s", default=[0.0, 0.0], within="angular_velocity")
    s.done()
    return Start(theta, (math.radians(w[0]), math.radians(w[1])))


def _user(f: Fields, path: Any, script: HandScript, dt: float) -> UserSpec | None:
    """``user: {model: follower, seed: 3, params: {...}}``: a simulated person instead of a script."""
    if not f.has("user"):
        return None
    spec = UserSpec.from_fields(f.sub("user"))
    check_correction_step(spec.params.correction_tau, dt, f.source, "user.params.correction_tau")
    if path is None:
        raise f.error("user", f.data["user"], "a `path:` for the follower to follow")
    if script.targets or script.forces:
        raise f.error("user", f.data["user"], "either `user:` or `hand.targets`/`hand.forces`, not both")
    hand = f.data.get("hand")
    arm = [k for k in ("stiffness", "damping", "max_force") if isinstance(hand, dict) and k in hand]
    if arm:  # the follower's arm is its own: a `hand:` value would be read and then do nothing
        raise InputError(f.source, f"hand.{arm[0]}", show(hand[arm[0]]), f"no `hand.{arm[0]}` with `user:` (a "
                         f"simulated user's arm is `user.params.{arm[0]}`)")  # fmt: skip
    return spec


def _hand(f: Fields) -> tuple[HandParams, HandScript]:
    h = f.sub("hand", {})
    h.only("stiffness", "damping", "max_force", "targets", "forces")
    params = HandParams(
        stiffness=h.number("stiffness", 400.0, within="stiffness"),
        damping=h.number("damping", 6.0, within="damping"),
        max_force=h.number("max_force", 40.0, within="force"),
    )
    targets = []
    for item in h.items("targets", [], most=MAX_TARGETS):
        item.only("t", "at")
        t = item.number("t", within="time")
        at = item.vector("at", within="coordinate")
        item.done()
        if targets and t <= targets[-1].t:
            raise item.error("t", t, f"a time later than the previous key ({targets[-1].t:g} s)")
        targets.append(TargetKey(t, at))
    forces = []
    for item in h.items("forces", [], most=MAX_FORCES):
        item.only("from", "to", "constant", "push_toward", "magnitude")
        start = item.number("from", within="time")
        stop = item.number("to", within="time")
        if stop <= start:
            raise item.error("to", stop, f"a time after `from` ({start:g} s)")
        if item.has("constant") == item.has("push_toward"):
            raise InputError(f.source, item.prefix, sorted(item.data), "exactly one of `constant` or `push_toward`")
        if item.has("constant"):
            forces.append(ScriptedForce(start, stop, constant=item.vector("constant", within="force_component")))
        else:
            point = item.vector("push_toward", within="coordinate")
            forces.append(
                ScriptedForce(start, stop, push_toward=point, magnitude=item.number("magnitude", within="force"))
            )
        item.done()
    h.done()
    return params, HandScript(tuple(targets), tuple(forces))
