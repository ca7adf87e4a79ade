"""The one protocol every control law follows, and its parameter declarations.

A law reads an :class:`Observation` (sensed state only, never the truth) and returns a
:class:`ControlOutput`: the four capacity commands and, for torque-level laws, the desired
joint torque it wanted and what the translator could achieve. Parameters are declared once
(:class:`Param`); the command line, the scenario files and the UI sliders all read them.

Every law also takes the two options of :data:`COMMON_PARAMS`, run by :meth:`Law.step` around
the law's own :meth:`Law.control`:

- ``estimator`` (``filter`` = 0, ``kalman`` = 1, the default): what the law sees as its state. ``filter``
  is the sensors' differentiate-and-filter velocity; ``kalman`` a Kalman filter on the device
  model (``pter_lab.control.estimators``) that predicts with the physics step from the
  commands sent and the sensed force, and corrects with the quantised angles.
- ``lag_compensation`` (off = 0, the default, on = 1): the coil follows its command through a first-order
  lag, c⁺ = u + (c − u)·d with d = exp(−h/τ). On, the law sends the command that brings the
  capacity to the wanted value c* within the step, u = c* + (c* − c)·d/(1 − d), saturated to
  [0, c_max], with c the coil state it tracks from its own commands (exact when the run
  starts with the coils off).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, NamedTuple

from pter_lab.config import check_number, check_params, show
from pter_lab.errors import InputError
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
    whole: bool = False
    """A whole number (a count, a switch or a choice): a fraction is an error, not rounded, and a
    study's random sweep draws it from the integers of its range."""
    least_nonzero: float = 0.0
    """Least value other than 0 (0 is "none"): below it a value divides into overflow (an
    apparent mass of 1e-300 kg asks for an infinite torque)."""
    flag: str = ""
    """What ``minimum`` means when it is a flag below a scale from 0, not a point of it (the
    force law's speed −1: "the path file's speed"): values between it and 0 are refused."""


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

# The default estimator is kalman: on the 7 guided drags (benchmarks/bench_estimators.py) its
# velocity error is 37–45× below the filter's (σ 0.0025–0.0036 against 0.12–0.14 rad/s), slips
# of 0.01–0.1 rad/s get their sign right in > 99 % of the steps (filter: 53–77 %), the path
# error of impedance + cone is unchanged (0.95–1.00×; the s_curve drag is bimodal by seed for
# either one) and the person's work lower on 5 of the 7 drags (by 4–22 %, square unchanged), for
# one more physics step per step. Lag compensation is off by default: with the filter it raises
# the person's work by 1–60 % for −8 … +2 % of path error; with the Kalman estimate it buys
# 1–5 % of path error for up to 15 % more work, and puts the s_curve into its worse mode.
ESTIMATOR = Param("estimator", 1.0, "choice", "state estimator: 0 = filter (the sensors' differentiated and "
                  "filtered velocity), 1 = kalman (model-based: physics-step prediction, angle correction)",
                  0.0, 1.0, 1.0, whole=True)  # fmt: skip
LAG_COMPENSATION = Param("lag_compensation", 0.0, "switch", "1: invert the coil's first-order lag over one step "
                         "(saturated), so the capacity is there in the step it is wanted; 0: send it as is",
                         0.0, 1.0, 1.0, whole=True)  # fmt: skip
COMMON_PARAMS: tuple[Param, ...] = (ESTIMATOR, LAG_COMPENSATION)
"""Options every law takes (appended to each law's ``params`` unless it declares its own)."""
ESTIMATOR_NAMES: tuple[str, ...] = ("filter", "kalman")
"""``estimator`` values by name (the value is the index)."""
_SWITCH_NAMES = {"off": 0.0, "on": 1.0, "false": 0.0, "true": 1.0, "no": 0.0, "yes": 1.0}


def _choice(value: Any, source: str, field: str, names: dict[str, float]) -> float:
    """A 0/1 option given as its number, a name, or a YAML boolean."""
    if isinstance(value, bool):
        return 1.0 if value else 0.0
    if isinstance(value, str):
        if value.lower() in names:
            return names[value.lower()]
    elif isinstance(value, numbers.Real) and value in (0, 1):
        return float(value)
    expected = " or ".join(f"{k!r}" for k in names) + ", or 0 or 1"
    raise InputError(source, field, show(value), expected)


def check_param(q: Param, value: Any, source: str, field: str) -> float:
    """One value of ``q``: a number in its range (whole where it is), 0 or at least its
    :attr:`Param.least_nonzero`, and its :attr:`Param.flag` or 0 and above."""
    v = check_number(value, source, field, minimum=q.minimum, maximum=q.maximum, integer=q.whole)
    if 0.0 < abs(v) < q.least_nonzero:
        raise InputError(source, field, show(value), f"0 (none) or at least {q.least_nonzero:g} {q.unit}")
    if q.flag and q.minimum < v < 0.0:
        raise InputError(source, field, show(value), f"{q.minimum:g} ({q.flag}) or a value in [0, {q.maximum:g}] "
                         f"{q.unit}")  # fmt: skip
    return v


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
    params: ClassVar[tuple[Param, ...]] = COMMON_PARAMS
    uses_translator: ClassVar[bool] = False
    passive: ClassVar[bool] = True
    step_cost: ClassVar[float] = 1.0
    """CPU time of a step relative to the other laws' (a study starts its costliest chunks
    first, so the last one to finish is not the slowest)."""
    options: ClassVar[tuple[Param, ...]] = COMMON_PARAMS
    """Which options of :data:`COMMON_PARAMS` the law takes: laws whose commands ignore the
    sensed state take no ``estimator`` (``free``, ``lock``, ``manual``), and constant
    commands at 0 or c_max gain nothing from ``lag_compensation`` (``free``, ``lock``)."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        own = tuple(q for q in cls.params if q not in COMMON_PARAMS)
        names = {q.name for q in own}
        cls.params = own + tuple(q for q in cls.options if q.name not in names)

    def __init__(self, device: Device, path: Any, params: dict[str, float], translator: Any, dt: float) -> None:
        from pter_lab.control.estimators import make_estimator

        self.device = device
        self.path = path
        self.p = {q.name: float(params.get(q.name, q.default)) for q in self.params}
        self.translator = translator
        self.dt = dt
        self.c_max = tuple(a.max_torque for a in device.actuators)
        """Capacity limits of the four actuators (N·m)."""
        self.estimator = make_estimator(ESTIMATOR_NAMES[int(self.p.get("estimator", 0.0))], device, dt)
        """What turns the sensed observation into the one :meth:`control` sees (:meth:`step`)."""
        self.lag_compensation = self.p.get("lag_compensation", 0.0) >= 0.5
        self._decay = tuple(d for _, d, _ in device.coil_table(dt))
        self._restart()

    def _restart(self) -> None:
        self.estimator.reset()
        self.coil_model: tuple[float, float, float, float] = OFF
        """The coil state (N·m) the law's sent commands give through the lag, from coils off."""
        self._t_last = -math.inf

    def reset(self) -> None:
        """Forget any internal state (filters, path progress)."""
        self._restart()

    def control(self, obs: Observation) -> ControlOutput:
        """The law itself: capacity commands for the observation it is given."""
        raise NotImplementedError

    def step(self, obs: Observation) -> ControlOutput:
        """One control period on the sensed observation: the estimator, the law, the lag
        compensation (:data:`COMMON_PARAMS`). The session calls this; :meth:`control` is the
        law on an observation taken as is. A time at or before the previous step's (a session
        reset) restarts the estimator and the coil model."""
        if obs.t <= self._t_last:
            self._restart()
        self._t_last = obs.t
        seen = self.estimator.update(obs)
        out = self.control(seen)
        sent = self.compensate(out.capacities) if self.lag_compensation else out.capacities
        if sent is not out.capacities:
            out = out._replace(capacities=sent)
        self.coil_model = self._coil_after(sent)
        motor = out.motor_torque if not self.passive else (0.0, 0.0)  # a passive law drives no motor
        self.estimator.commanded(sent, obs.force, motor)
        return out

    def compensate(self, wanted: tuple[float, ...]) -> tuple[float, float, float, float]:
        """The commands that bring the coils from :attr:`coil_model` to ``wanted`` within one
        step, u = c* + (c* − c)·d/(1 − d), saturated to [0, c_max] (without lag: c* itself)."""
        out = []
        for want, c, d, cmax in zip(wanted, self.coil_model, self._decay, self.c_max):
            want = min(max(float(want), 0.0), cmax)
            u = want + (want - c) * d / (1.0 - d) if d > 0.0 else want
            out.append(min(max(u, 0.0), cmax))
        return (out[0], out[1], out[2], out[3])

    def _coil_after(self, sent: tuple[float, ...]) -> tuple[float, float, float, float]:
        out = []
        for u, c, d, cmax in zip(sent, self.coil_model, self._decay, self.c_max):
            u = min(max(float(u), 0.0), cmax) if u == u else 0.0  # as the device saturates it
            out.append(u + (c - u) * d)
        return (out[0], out[1], out[2], out[3])

    @classmethod
    def validate(cls, params: Any, source: str, field: str) -> dict[str, float]:
        """Check a ``params`` mapping against the declarations; unknown names are errors, and a
        :attr:`Param.whole` parameter must be a whole number. ``estimator`` also takes its name
        (``filter``, ``kalman``), ``lag_compensation`` on/off or a YAML boolean."""
        est = {n: float(i) for i, n in enumerate(ESTIMATOR_NAMES)}
        spec = {q.name: (lambda v, f, q=q: check_param(q, v, source, f)) for q in cls.params}
        if any(q is ESTIMATOR for q in cls.params):
            spec["estimator"] = lambda v, f: _choice(v, source, f, est)
        if any(q is LAG_COMPENSATION for q in cls.params):
            spec["lag_compensation"] = lambda v, f: _choice(v, source, f, _SWITCH_NAMES)
        return check_params(params, source, field, spec)
