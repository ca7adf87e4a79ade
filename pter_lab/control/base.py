"""The one protocol every control law follows, and its parameter declarations.

A law reads an :class:`Observation` (sensed state only, never the truth) and returns a
:class:`ControlOutput`: the four capacity commands and, for torque-level laws, the desired
joint torque it wanted and what the translator could achieve. Parameters are declared once
(:class:`Param`); the command line, the scenario files and the UI sliders all read them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, NamedTuple

from pter_lab.config import check_number, check_params
from pter_lab.physics.device import Device


@dataclass(frozen=True)
class Param:
    """One tunable parameter of a law."""

    name: str
    default: float
    unit: str
    doc: str
    minimum: float = 0.0
    maximum: float = 1e4
    step: float = 1.0
    """Slider step in the UI."""


class Observation(NamedTuple):
    """What a law sees at the start of a step."""

    t: float
    """Time (s)."""
    theta: tuple[float, float]
    """Sensed joint angles (rad)."""
    omega: tuple[float, float]
    """Sensed joint velocities (rad/s)."""
    force: tuple[float, float]
    """Sensed tip force of the hand on the handle (N), world frame."""


class ControlOutput(NamedTuple):
    """What a law commands for one step."""

    capacities: tuple[float, float, float, float]
    """Capacity commands (N·m), actuator order."""
    tau_desired: tuple[float, float] | None = None
    """Joint torque the law wanted (N·m); None for laws without one."""
    tau_achieved: tuple[float, float] | None = None
    """Joint torque the passive actuators can give on their rays (N·m)."""
    reachable: bool | None = None
    """Whether the desired torque lay in the achievable set."""
    motor_torque: tuple[float, float] = (0.0, 0.0)
    """Ideal motor torque (N·m): non-zero only for the active twin."""
    extra: Mapping[str, float] = MappingProxyType({})
    """Law-specific diagnostics (e.g. the damping fit residual); read-only."""


OFF: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


class Law:
    """Base of every control law.

    Subclasses set ``name``, ``doc``, ``params`` and ``uses_translator``, and implement
    :meth:`control`. Construct through :func:`pter_lab.control.make_law`.

    Args:
        device: the device model the law was designed for (nominal parameters).
        path: the target path (a ``pter_lab.paths.Path``) or None.
        params: validated parameter values (missing ones take their defaults).
        translator: a torque translator, for laws with ``uses_translator``.
        dt: control period (s).
    """

    name: ClassVar[str] = ""
    doc: ClassVar[str] = ""
    params: ClassVar[tuple[Param, ...]] = ()
    uses_translator: ClassVar[bool] = False
    passive: ClassVar[bool] = True

    def __init__(self, device: Device, path: Any, params: dict[str, float], translator: Any, dt: float) -> None:
        self.device = device
        self.path = path
        self.p = {q.name: float(params.get(q.name, q.default)) for q in self.params}
        self.translator = translator
        self.dt = dt
        self.c_max = tuple(a.max_torque for a in device.actuators)
        """Capacity limits of the four actuators (N·m)."""

    def reset(self) -> None:
        """Forget any internal state (filters, path progress)."""

    def control(self, obs: Observation) -> ControlOutput:
        raise NotImplementedError

    @classmethod
    def validate(cls, params: Any, source: str, field: str) -> dict[str, float]:
        """Check a ``params`` mapping against the declarations; unknown names are errors."""
        spec = {
            q.name: (lambda v, f, q=q: check_number(v, source, f, minimum=q.minimum, maximum=q.maximum))
            for q in cls.params
        }
        return check_params(params, source, field, spec)
