"""Control laws and torque translators, found by the names the command line and the UI use."""

from __future__ import annotations

from typing import Any

from pter_lab.control.base import ControlOutput, Law, Observation, Param
from pter_lab.control.basic import Free, Lock, Manual
from pter_lab.control.damping import Damping
from pter_lab.control.direct import Direct
from pter_lab.control.force import ForceControl
from pter_lab.control.impedance import Active, Impedance
from pter_lab.control.predictive import Predictive
from pter_lab.control.velocity_field import VelocityField
from pter_lab.errors import InputError
from pter_lab.physics.device import Device

LAWS: dict[str, type[Law]] = {
    cls.name: cls
    for cls in (Free, Lock, Manual, ForceControl, Damping, Impedance, VelocityField, Active, Predictive, Direct)
}


def law_class(name: str, source: str = "Python call", field: str = "law") -> type[Law]:
    try:
        return LAWS[name]
    except KeyError:
        raise InputError(source, field, repr(name), "one of: " + ", ".join(LAWS)) from None


def make_law(
    name: str,
    device: Device,
    path: Any,
    params: Any = None,
    translator: str | None = None,
    dt: float = 0.001,
    *,
    source: str = "Python call",
    field: str = "controller",
) -> Law:
    """Build a law by name with validated params and (for torque laws) a translator."""
    cls = law_class(name, source, f"{field}.law")
    values = cls.validate(params, source, f"{field}.params")
    tr = None
    if cls.uses_translator:
        from pter_lab.control.translators import get_translator

        tr = get_translator(translator or "cone", source, f"{field}.translator")
    return cls(device, path, values, tr, dt)


__all__ = ["LAWS", "ControlOutput", "Law", "Observation", "Param", "law_class", "make_law"]
