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
import dataclasses
import math
import threading
import weakref
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml

from pter_lab.config import (
    BOUNDS,
    MAX_FORCES,
    MAX_RECORDED_STEPS,
    MAX_SEED,
    MAX_STEPS,
    MAX_TARGETS,
    Bound,
    Fields,
    check_integer,
    check_vector,
    load_yaml,
    show,
)
from pter_lab.errors import InputError
from pter_lab.physics.device import BUILT_IN_DEVICES, Device
from pter_lab.physics.hand import HandParams, HandScript, ScriptedForce, TargetKey, check_arm_step
from pter_lab.physics.noise import DEFAULT_NOISE, NOISE_GENERATORS
from pter_lab.users import FollowerParams, UserSpec, check_correction_step
from pter_lab.users.population import check_follower_params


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
        :data:`~pter_lab.config.MAX_RECORDED_STEPS` rows (about 300 B each)."""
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
        radians), the first that breaks one is an :class:`~pter_lab.errors.InputError` from
        ``Scenario built in Python (from <source>)``, and the scenario keeps the values as read
        (plain floats and ints, tuples: a numpy seed is an int, a list inside a script is not
        the script's). The device and path objects are taken as they are (their files were
        checked where they were read); the path's workspace is not checked again."""
        if _trusted():
            return
        for key, value in _check_built(self).items():
            if _as_read(value, getattr(self, key)) is value:
                object.__setattr__(self, key, value)

    def with_controller(self, law: str | None = None, translator: str | None = None) -> Scenario:
        """The same scenario under another law and/or translator. When the law changes, the
        params the new law also declares are kept (``impedance`` → ``active`` keeps its gains),
        the others dropped; a law that takes no translator has none (a translator given with
        it, or the scenario's, is dropped: the command line refuses ``--translator`` there
        itself)."""
        from pter_lab.control import law_class

        c = self.controller
        if law is not None and law != c.law:
            names = {p.name for p in law_class(law, f"Scenario built in Python (from {self.source})", "law").params}
            c = Controller(law, c.translator, {k: v for k, v in c.params.items() if k in names})
        if translator is not None:
            c = Controller(c.law, translator, c.params)
        if c.translator is not None and not law_class(c.law).uses_translator:
            c = Controller(c.law, None, c.params)
        return self if c == self.controller else replace(self, controller=c)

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
            if sf.push_toward is not None:  # (neither, or both: refused as a file's would be)
                item["push_toward"] = list(sf.push_toward)
                item["magnitude"] = sf.magnitude
            forces.append(item)
        out["forces"] = forces
    return out


def _check_built(sc: Scenario) -> dict[str, Any]:
    """The checked values of a scenario built in Python, as :meth:`Scenario.from_fields` would
    have read them from its file (see :meth:`Scenario.__post_init__`)."""
    from pter_lab.paths.base import Path as GeometricPath

    src = f"Scenario built in Python (from {show(sc.source, 200) if not isinstance(sc.source, str) else sc.source})"
    _check_types(src, device=sc.device, controller=sc.controller, start=sc.start, hand=sc.hand, script=sc.script)
    for key, value, kinds, expected in (
        ("user", sc.user, (type(None), UserSpec), "None or a pter_lab.users.UserSpec"),
        ("path", sc.path, (type(None), GeometricPath), "None or a pter_lab.paths path (load_path, path_from_dict)"),
        ("source", sc.source, (str,), "a str (where the scenario came from)"),
        ("device_spec", sc.device_spec, (str,), "a str (how its file names the device)"),
        ("path_spec", sc.path_spec, (type(None), str), "None or a str (how its file names the path)"),
    ):
        if not isinstance(value, kinds):
            raise InputError(src, key, f"a {type(value).__name__}", expected)
    c = sc.controller
    data: dict[str, Any] = {
        "name": sc.name, "controller": {"law": c.law, **({"translator": c.translator} if c.translator else {}),
                                        "params": c.params},
        "duration": sc.duration, "dt": sc.dt, "sensors": _sensors_flag(sc.sensors_ideal, src), "seed": sc.seed,
        "noise": sc.noise,
    }  # fmt: skip
    try:
        hand, checked = _given_hand(sc.hand, sc.script)
        if sc.user is None:
            data["hand"] = hand
        else:  # a simulated user's arm is its own: the scenario's hand numbers are checked alone
            data["user"] = sc.user.to_dict()
            if sc.script.targets or sc.script.forces:
                data["hand"] = {k: v for k, v in hand.items() if k in ("targets", "forces")}
    except (TypeError, ValueError, AttributeError) as exc:  # e.g. a target that is not two numbers
        raise InputError(src, "hand" if sc.user is None else "user", f"values that do not form a scenario's "
                         f"`hand:` or `user:` ({exc})", "the types of HandParams, HandScript and "
                         "UserSpec") from None  # fmt: skip
    f = Fields(data, src)
    name = f.name("name", blank=_NAME_EXPECTED)
    controller, duration, dt, sensors_ideal, seed, noise = _settings(f)
    start = _check_start(sc.start, sc.device, src)
    hand, script, user = _person(f, sc.device, sc.path, dt, script=checked)
    f.done()
    if user is not None:
        hand = _hand(Fields({"hand": hand_dict(sc.hand, HandScript())}, src))[0]
    _remember(script)
    return {"name": name, "controller": controller, "duration": duration, "dt": dt, "sensors_ideal": sensors_ideal,
            "seed": seed, "noise": noise, "start": start, "hand": hand, "script": script, "user": user}  # fmt: skip


def _as_read(read: Any, given: Any) -> Any:
    """``given`` when it is already the value as read (same type, same repr: floats as floats,
    tuples as tuples), else ``read``: a thousand ``replace(sc, seed=i)`` keep sharing their
    start, hand and controller objects (~290 B a batch member, which each holding its own
    copy took past the 2 KB aim)."""
    return given if type(read) is type(given) and repr(read) == repr(given) else read


def _sensors_flag(value: Any, source: str) -> str:
    """A ``sensors_ideal`` flag (Python's or numpy's bool) as a file's ``sensors:``."""
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(source, "sensors_ideal", show(value), "True or False")
    return "ideal" if value else "realistic"


class SessionInputs(NamedTuple):
    """What :func:`check_session_inputs` read."""

    name: str
    dt: float
    seed: int
    noise: str
    sensors_ideal: bool
    start: Start
    hand: HandParams
    script: HandScript


def check_session_inputs(source: str, device: Any, *, name: Any, dt: Any, seed: Any, noise: Any, sensors_ideal: Any,
                         start: Any, hand: Any, script: Any, follower: Any = None) -> SessionInputs:  # fmt: skip
    """What :class:`~pter_lab.session.Session` (and each member of a batch) takes directly, by
    a scenario file's rules: the name, ``dt``, ``seed``, ``noise``, the sensors flag, the start
    pose (rad, rad/s), the hand's coupling and script, the hand's step limit on ``device``,
    and a simulated follower's ``(params, seed)`` if it has one (:func:`check_follower`).
    Returns them as read (plain numbers and strings, tuples; None for ``start``, ``hand``,
    ``script``: the handle at (0, 0.40) m at rest, :class:`HandParams`, no script); raises an
    :class:`~pter_lab.errors.InputError` from ``source`` naming the argument. Inside
    :func:`checked_inputs`, returns them as given (the defaults put in)."""
    if start is None and isinstance(device, Device):
        start = Start(device.inverse_kinematics(0.0, 0.40))
    hand, script = hand or HandParams(), script or HandScript()
    if _trusted():
        return SessionInputs(name, dt, seed, noise, sensors_ideal, start, hand, script)
    _check_types(source, device=device, start=start, hand=hand, script=script)
    given_start, given_hand = start, hand
    ideal = _sensors_flag(sensors_ideal, source) == "ideal"
    try:
        given, checked = _given_hand(hand, script)
    except (TypeError, ValueError, AttributeError) as exc:
        raise InputError(source, "hand", f"a hand or script that does not form a scenario's `hand:` ({exc})",
                         "the types of HandParams and HandScript") from None  # fmt: skip
    f = Fields({"name": name, "dt": dt, "seed": seed, "noise": noise, "hand": given}, source)
    name = f.name("name", blank="a name with visible text")
    dt = f.number("dt", within="dt")
    seed = f.integer("seed", within="seed")
    noise = f.string("noise", choices=NOISE_GENERATORS)
    start = _check_start(start, device, source)
    hand, script, _ = _person(f, device, None, dt, script=checked)  # (no `user:`: the hand's arm)
    f.done()
    if follower is not None:
        check_follower(*follower, device, dt, source)
    _remember(script)
    return SessionInputs(name, dt, seed, noise, ideal, _as_read(start, given_start), _as_read(hand, given_hand), script)


def check_follower(params: Any, seed: Any, device: Device, dt: float, source: str, field: str = "user") -> None:
    """A simulated follower given in Python (``Follower(params, seed)``, a batch's
    ``BatchFollowers``) by a scenario's ``user:`` rules: its parameters within their ranges,
    its seed, its correction time constant against ``dt``, its arm's step limit on ``device``."""
    if not isinstance(params, FollowerParams):
        raise InputError(source, f"{field}.params", f"a {type(params).__name__}", "a pter_lab.users.FollowerParams")
    check_follower_params(dataclasses.asdict(params), source, f"{field}.params")
    check_integer(seed, source, f"{field}.seed", minimum=0, maximum=MAX_SEED)
    _follower_steps(params, device, dt, source, field)


def _follower_steps(params: FollowerParams, device: Device, dt: float, source: str, field: str = "user") -> None:
    """A follower's parameters against the step ``dt``: its correction's time constant, its arm's
    step limit on ``device`` (a scenario's ``user:`` and one given in Python alike)."""
    check_correction_step(params.correction_tau, dt, source, f"{field}.params.correction_tau")
    check_arm_step(params, device.least_handle_mass(), dt, source, f"{field}.params")


def _given_hand(hand: HandParams, script: HandScript) -> tuple[dict[str, Any], HandScript | None]:
    """A hand and script given in Python as a scenario's ``hand:`` mapping, for :func:`_person` to
    check as a file's; and the script itself when it is one already checked (:func:`_known`: its
    targets and forces are then not in the mapping, and :func:`_person` takes it as it is).

    Raises:
        TypeError, ValueError, AttributeError: values that do not form the mapping (e.g. a target
            that is not two numbers), for the caller to report as its argument's.
    """
    checked = script if _known(script) else None
    return hand_dict(hand, HandScript() if checked is not None else script), checked


def _check_types(source: str, **values: Any) -> None:
    kinds = {"device": Device, "controller": Controller, "start": Start, "hand": HandParams, "script": HandScript}
    for key, value in values.items():
        kind = kinds[key]
        if not isinstance(value, kind):
            raise InputError(source, key, f"a {type(value).__name__}", f"a {kind.__module__}.{kind.__name__}")


_NAME_EXPECTED = "a name with visible text (or no `name:`: the file's)"

_TRUST = threading.local()
"""``on``: a scenario (or session) is being built, in this thread, of values just checked. A
thread's, not a context variable: a task or thread started inside inherits no trust."""


def _trusted() -> bool:
    return getattr(_TRUST, "on", False)


@contextlib.contextmanager
def checked_inputs() -> Iterator[None]:
    """Inside, :class:`Scenario` and :func:`check_session_inputs` take their values as checked
    (what :meth:`Scenario.from_fields` has just read, a checked scenario's own values), in the
    calling thread only."""
    was, _TRUST.on = _trusted(), True
    try:
        yield
    finally:
        _TRUST.on = was


_CHECKED_SCRIPTS: weakref.WeakValueDictionary[int, HandScript] = weakref.WeakValueDictionary()
"""Hand scripts checked and built as read (tuples of floats all through, frozen: one stays
valid), by id: a thousand ``replace(sc, seed=i)`` check its hundreds of targets once. A
script given in Python is not one of them (it may hold lists that change later): its copy as
read is what a scenario or session keeps."""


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
    """``hand`` and ``user``: checked and read, then against the step ``dt`` on this device (the
    hand's arm, or the follower's: :func:`_follower_steps`, after the file's `user:` is read whole;
    ``script``: a script already checked, in place of ``hand``'s targets and forces)."""
    hand, read = _hand(f)
    script = read if script is None else script
    user = _user(f, path, script)
    if user is not None:
        _follower_steps(user.params, device, dt, f.source)
    elif script.targets:  # a hand with no targets holds nothing: its spring never acts
        check_arm_step(hand, device.least_handle_mass(), dt, f.source, "hand")
    return hand, script, user


def _check_start(start: Start, device: Device, source: str) -> Start:
    """A built scenario's start pose (rad, rad/s) by the rules of a file's `start:`; returns it
    as read (tuples of floats)."""
    shown = f"theta={show(start.theta, 80)}, omega={show(start.omega, 80)}"
    pairs = isinstance(start.theta, (tuple, list, np.ndarray)) and isinstance(start.omega, (tuple, list, np.ndarray))
    if not pairs or len(start.theta) != 2 or len(start.omega) != 2:
        raise InputError(source, "start", shown, "two joint angles (rad) and two joint velocities (rad/s)")
    # a file's values (deg, deg/s) read as radians(x): each range is compared as that
    angle, rate = BOUNDS["angle"][0], BOUNDS["angular_velocity"][0]
    in_rad = [Bound(math.radians(b.low), math.radians(b.high), f"{unit} (a file's {b.describe()})")
              for b, unit in ((angle, "rad"), (rate, "rad/s"))]  # fmt: skip
    theta = check_vector(list(start.theta), source, "start.theta", within=in_rad[0])
    omega = check_vector(list(start.omega), source, "start.omega", within=in_rad[1])
    if device.limits is not None and (problem := device.limits.problem(*theta)) is not None:
        raise InputError(source, "start.theta", show(theta), f"a pose within the joint limits ({problem})")
    if device.is_singular(*theta):
        raise InputError(source, "start.theta", show(theta),
                         f"a pose whose elbow angle θ2 − θ1 is not 0° or 180° ({Device.SINGULAR})")  # fmt: skip
    return Start(theta, omega)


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


def _user(f: Fields, path: Any, script: HandScript) -> UserSpec | None:
    """``user: {model: follower, seed: 3, params: {...}}``: a simulated person instead of a script
    (its parameters against the step: :func:`_follower_steps`)."""
    if not f.has("user"):
        return None
    spec = UserSpec.from_fields(f.sub("user"))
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
