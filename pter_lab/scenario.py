"""The scenario file: a scripted drag (DESIGN.md §7), validated into a typed object."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from pter_lab.config import Fields, load_yaml, resolve
from pter_lab.errors import InputError
from pter_lab.physics.device import Device
from pter_lab.physics.hand import HandParams, HandScript, ScriptedForce, TargetKey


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

    @property
    def steps(self) -> int:
        """round(duration / dt): step k starts at t = k·dt."""
        return int(round(self.duration / self.dt))

    @classmethod
    def from_yaml(cls, path: str | Path) -> Scenario:
        data, source = load_yaml(path)
        return cls.from_fields(Fields(data, source))

    @classmethod
    def from_fields(cls, f: Fields) -> Scenario:
        from pter_lab.control import law_class
        from pter_lab.paths import check_path_files, load_path

        f.only("version", "name", "device", "path", "controller", "duration", "dt", "sensors", "seed", "start", "hand")
        f.version()
        name = f.string("name", Path(f.source).stem)
        device_spec = f.string("device", "default")
        device = Device.load(device_spec, relative_to=f.source)
        path = None
        path_spec = None
        if f.has("path"):
            path_spec = f.string("path")
            pfile = resolve(path_spec, f.source)
            path = load_path(pfile)
            code, lines = check_path_files([pfile], device)
            if code != 0:
                raise f.error("path", path_spec, "a path inside the device workspace: " + "; ".join(lines))
        c = f.sub("controller", {"law": "free"})
        c.only("law", "translator", "params")
        law = c.string("law")
        cls_law = law_class(law, f.source, c.where("law"))
        translator = c.string("translator", None) if c.has("translator") else None
        if translator is not None:
            from pter_lab.control.translators import TRANSLATORS

            if translator not in TRANSLATORS:
                raise c.error("translator", translator, "one of: " + ", ".join(TRANSLATORS))
        params = cls_law.validate(c.raw("params", {}), f.source, c.where("params"))
        c.done()
        duration = f.number("duration", positive=True)
        dt = f.number("dt", 0.001, positive=True)
        if dt > duration:
            raise f.error("dt", dt, f"a step no longer than the duration ({duration:g} s)")
        sensors = f.string("sensors", "realistic", choices=("realistic", "ideal"))
        seed = int(f.number("seed", 0, minimum=0, integer=True))
        start = _start(f, device)
        hand, script = _hand(f, duration)
        f.done()
        return cls(name, device, path, Controller(law, translator, params), duration, dt, sensors == "ideal",
                   seed, start, hand, script, f.source, device_spec, path_spec)  # fmt: skip

    def with_controller(self, law: str | None = None, translator: str | None = None) -> Scenario:
        """The same scenario under another law and/or translator. When the law changes, the
        params the new law also declares are kept (``impedance`` → ``active`` keeps its gains),
        the others dropped."""
        from pter_lab.control import law_class

        c = self.controller
        if law is not None and law != c.law:
            names = {p.name for p in law_class(law).params}
            c = Controller(law, c.translator, {k: v for k, v in c.params.items() if k in names})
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
        out["start"] = {
            "joints_deg": [math.degrees(a) for a in self.start.theta],
            "joint_velocity_deg_s": [math.degrees(w) for w in self.start.omega],
        }
        hand: dict[str, Any] = {
            "stiffness": self.hand.stiffness,
            "damping": self.hand.damping,
            "max_force": self.hand.max_force,
        }
        if self.script.targets:
            hand["targets"] = [{"t": k.t, "at": list(k.at)} for k in self.script.targets]
        if self.script.forces:
            forces = []
            for sf in self.script.forces:
                item: dict[str, Any] = {"from": sf.start, "to": sf.stop}
                if sf.constant is not None:
                    item["constant"] = list(sf.constant)
                else:
                    item["push_toward"] = list(sf.push_toward or (0.0, 0.0))
                    item["magnitude"] = sf.magnitude
                forces.append(item)
            hand["forces"] = forces
        out["hand"] = hand
        return out

    def save(self, file: str | Path) -> None:
        Path(file).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False), encoding="utf-8")


def _start(f: Fields, device: Device) -> Start:
    s = f.sub("start")
    s.only("handle", "joints_deg", "joint_velocity_deg_s")
    if s.has("handle") == s.has("joints_deg"):
        raise InputError(f.source, s.prefix, sorted(s.data), "exactly one of `handle: [x, y]` or `joints_deg: [a, b]`")
    if s.has("handle"):
        x, y = s.vector("handle")
        theta = device.inverse_kinematics(x, y, source=f.source, field=s.where("handle"))
    else:
        a, b = s.vector("joints_deg")
        theta = (math.radians(a), math.radians(b))
        if device.limits is not None:
            problem = device.limits.problem(*theta)
            if problem is not None:
                raise s.error("joints_deg", [a, b], f"a pose within the joint limits ({problem})")
    w = s.vector("joint_velocity_deg_s", default=[0.0, 0.0])
    s.done()
    return Start(theta, (math.radians(w[0]), math.radians(w[1])))


def _hand(f: Fields, duration: float) -> tuple[HandParams, HandScript]:
    h = f.sub("hand", {})
    h.only("stiffness", "damping", "max_force", "targets", "forces")
    params = HandParams(
        stiffness=h.number("stiffness", 400.0, minimum=0.0),
        damping=h.number("damping", 6.0, minimum=0.0),
        max_force=h.number("max_force", 40.0, minimum=0.0),
    )
    targets = []
    for item in h.items("targets", []):
        t = item.number("t", minimum=0.0)
        at = item.vector("at")
        item.done()
        if targets and t <= targets[-1].t:
            raise item.error("t", t, f"a time later than the previous key ({targets[-1].t:g} s)")
        targets.append(TargetKey(t, at))
    forces = []
    for item in h.items("forces", []):
        start = item.number("from", minimum=0.0)
        stop = item.number("to")
        if stop <= start:
            raise item.error("to", stop, f"a time after `from` ({start:g} s)")
        if item.has("constant") == item.has("push_toward"):
            raise InputError(f.source, item.prefix, sorted(item.data), "exactly one of `constant` or `push_toward`")
        if item.has("constant"):
            forces.append(ScriptedForce(start, stop, constant=item.vector("constant")))
        else:
            point = item.vector("push_toward")
            forces.append(
                ScriptedForce(start, stop, push_toward=point, magnitude=item.number("magnitude", minimum=0.0))
            )
        item.done()
    h.done()
    return params, HandScript(tuple(targets), tuple(forces))
