"""The batched law protocol: one law object steering N sessions, member by member the scalar law.

A batched law is built from the scalar law class it mirrors (``scalar``): its name, doc,
parameter declarations (:class:`pter_lab.control.Param`), defaults and limits are that
class's own, never re-declared. Parameters are per member, arrays of shape (N,); hidden
state (the path hint) is a NamedTuple of (N, …) arrays that ``reset(mask)`` clears member by
member.

``control(t, theta, omega, force)`` takes the sensed observation of every member (the
scalar :class:`pter_lab.control.Observation` with a batch axis) and returns a
:class:`BatchControlOutput`, the fields of :class:`pter_lab.control.ControlOutput` with a
batch axis (``None`` where the scalar law gives ``None``, and ``motor_torque`` ``None`` for
the passive laws, whose scalar value is always (0, 0)).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, NamedTuple

import numpy as np

from pter_lab.batch.control.translators.mixed import translator_name_of
from pter_lab.batch.device import BatchDevice
from pter_lab.control.base import ESTIMATOR_NAMES, Law, Param, check_param
from pter_lab.control.translators import TRANSLATORS
from pter_lab.errors import InputError
from pter_lab.physics.device import Device

_KALMAN = float(ESTIMATOR_NAMES.index("kalman"))
"""The ``estimator`` value of ``kalman`` (the scalar ``Law`` takes ``ESTIMATOR_NAMES[int(value)]``)."""


class BatchControlOutput(NamedTuple):
    """What a batched law commands for one step (the fields of ``ControlOutput``)."""

    capacities: np.ndarray
    """Capacity commands (N·m), (N, 4), actuator order."""
    tau_desired: np.ndarray | None = None
    """Joint torque the law wanted (N·m), (N, 2); None for laws without one."""
    tau_achieved: np.ndarray | None = None
    """Joint torque the passive actuators can give on their rays (N·m), (N, 2)."""
    reachable: np.ndarray | None = None
    """Whether the desired torque lay in the achievable set, (N,) bool."""
    motor_torque: np.ndarray | None = None
    """Ideal motor torque (N·m), (N, 2): the active twin only; None means zero."""
    extra: Mapping[str, np.ndarray] = {}
    """Law-specific diagnostics, each (N,) float (e.g. ``fit_residual``, ``region_found``)."""


class DeviceArrays(NamedTuple):
    """The nominal device model the law was designed for, per member (each (N,) unless said)."""

    l1: np.ndarray
    """Length of link 1 (m)."""
    l2: np.ndarray
    """Length of the forearm (m)."""
    m11: np.ndarray
    """Inertia constant of θ1 (kg·m²)."""
    m22: np.ndarray
    """Inertia constant of θ2 (kg·m²)."""
    m12: np.ndarray
    """Coupling inertia (kg·m²)."""
    c_max: np.ndarray
    """(N, 4) capacity limit of each actuator (N·m): ``ActuatorSpec.max_torque``."""


def device_arrays(device: Any, n: int) -> DeviceArrays:
    """The model of every member from one ``Device`` (shared), a sequence of N ``Device``s, or
    a ``pter_lab.batch.device.BatchDevice`` (its ``devices``)."""
    if isinstance(device, Device):
        devs: Sequence[Device] = (device,) * n
    else:
        devs = tuple(getattr(device, "devices", device))
        if len(devs) != n:
            raise ValueError(f"{len(devs)} devices for a batch of {n}")
    return DeviceArrays(
        np.array([d.l1 for d in devs], dtype=float),
        np.array([d.l2 for d in devs], dtype=float),
        np.array([d.m11 for d in devs], dtype=float),
        np.array([d.m22 for d in devs], dtype=float),
        np.array([d.m12 for d in devs], dtype=float),
        np.array([[a.max_torque for a in d.actuators] for d in devs], dtype=float).reshape(n, 4),
    )


def param_arrays(
    cls: type[Law], params: Mapping[str, Any] | None, n: int, source: str, field: str
) -> dict[str, np.ndarray]:
    """Per-member parameter arrays (N,) from ``{name: value or N numbers}``, checked against
    the scalar class's declarations (a single value by the scalar ``validate`` itself, so names
    such as ``estimator: kalman`` work too); missing names take the declared default."""
    spec: dict[str, Param] = {q.name: q for q in cls.params}
    params = {} if params is None else params
    if not isinstance(params, Mapping):
        raise InputError(source, field, repr(params), "a mapping of parameter names to values")
    for key in params:
        if key not in spec:
            raise InputError(source, f"{field}.{key}", "an unknown parameter", "one of: " + (", ".join(spec) or "none"))
    out = {}
    for name, q in spec.items():
        value = params.get(name, q.default)
        if isinstance(value, (bool, str, int, float)):  # one value for all: the scalar law's own check
            value = cls.validate({name: value}, source, field)[name]
        arr = np.asarray(value, dtype=float) if not isinstance(value, (bool, str)) else None
        if arr is None or arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != n):
            raise InputError(source, f"{field}.{name}", repr(value), f"a number or {n} numbers (one per member)")
        arr = np.broadcast_to(arr, (n,)).copy()
        bad = ~(np.isfinite(arr) & (arr >= q.minimum) & (arr <= q.maximum))
        bad |= (q.whole & (arr != np.floor(arr))) | ((np.abs(arr) > 0.0) & (np.abs(arr) < q.least_nonzero))
        if q.flag:
            bad |= (arr > q.minimum) & (arr < 0.0)
        if bad.any():  # the first member that breaks it, named as the scalar law's check names it
            i = int(np.flatnonzero(bad)[0])
            check_param(q, float(arr[i]), source, f"{field}.{name}[{i}]")
        out[name] = arr
    return out


class BatchLaw:
    """Base of every batched law (module docstring).

    Args:
        device: the nominal device model: one ``Device``, N of them, or a ``BatchDevice``.
        path: the target path (a scalar ``pter_lab.paths.Path``), N of them (one per member,
            None for none), or None.
        params: ``{name: number or (N,) numbers}``; missing names take the scalar defaults.
        translator: a batched torque translator, for laws with ``uses_translator``.
        dt: control period (s).
        n: batch size N.
    """

    scalar: ClassVar[type[Law]]

    def __init__(
        self,
        device: Any,
        path: Any,
        params: Mapping[str, Any] | None,
        translator: Any,
        dt: float,
        n: int,
        *,
        source: str = "Python call",
        field: str = "controller.params",
    ) -> None:
        self.n = int(n)
        self.device = device_arrays(device, self.n)
        self.path = path
        self.p = param_arrays(self.scalar, params, self.n, source, field)
        self.translator = translator
        self.dt = dt
        self.c_max = self.device.c_max
        devs = (device,) * self.n if isinstance(device, Device) else tuple(getattr(device, "devices", device))
        self._devices = devs
        given = device if isinstance(device, BatchDevice) else None
        self.device_stack = BatchDevice.from_devices(devs, dt, reuse=given)
        """The members' device arrays for steps of dt, one stack for the law's estimator and the
        session that runs the law (``BatchSession`` takes it when its devices are these)."""
        self._decay = np.array([[d for _, d, _ in dev.coil_table(dt)] for dev in devs], dtype=float).reshape(self.n, 4)
        self._estimators: dict[int, Any] = {}
        self._kalman: Any = None  # the members' BatchKalman, built at the first kalman step
        self._t_last = np.full(self.n, -np.inf)
        self.coil_model = np.zeros((self.n, 4))
        """(N, 4) the coil state (N·m) the law's sent commands give through the lag, from coils off."""

    # the scalar class's declarations, never copied
    @property
    def name(self) -> str:
        return self.scalar.name

    @property
    def doc(self) -> str:
        return self.scalar.doc

    @property
    def params(self) -> tuple[Param, ...]:
        return self.scalar.params

    @property
    def uses_translator(self) -> bool:
        return self.scalar.uses_translator

    @property
    def passive(self) -> bool:
        return self.scalar.passive

    @property
    def translator_name(self) -> str | None:
        """The members' translator (None: none, or one a member: :meth:`translator_of`)."""
        return getattr(self.translator, "name", None)

    def translator_of(self, i: int) -> str | None:
        """Member i's translator name (None: the law uses none)."""
        return translator_name_of(self.translator, i)

    def _scalar_translator(self, i: int) -> Any:
        """Member i's scalar translator (None: the law uses none), for members run as scalar laws."""
        name = self.translator_of(i)
        return None if name is None else TRANSLATORS[name]

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the internal state of the members where ``mask`` (N,) is True (all: None)."""
        self._restart(np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool))

    def _restart(self, mask: np.ndarray) -> None:
        """The scalar ``Law._restart``: estimator and coil model back to the start."""
        self.coil_model[mask] = 0.0
        self._t_last[mask] = -np.inf
        if self._kalman is not None:
            self._kalman.reset(mask)
        for i in np.flatnonzero(mask).tolist():
            if i in self._estimators:
                self._estimators[i].reset()

    def _estimated(self, t, theta, omega, force):
        """The observation each member's estimator gives (the scalar ``estimator.update``):
        ``filter`` passes it through; ``kalman`` runs on arrays
        (:class:`pter_lab.batch.control.estimators.BatchKalman`); any other estimator runs as
        the scalar one, one per member, in a loop."""
        est = self.p.get("estimator")
        if est is None or not (est >= 0.5).any():
            return theta, omega, force
        from pter_lab.control.base import Observation
        from pter_lab.control.estimators import make_estimator

        kal = est == _KALMAN
        if kal.any():
            if self._kalman is None:
                from pter_lab.batch.control.estimators import BatchKalman

                self._kalman = BatchKalman(self._devices, self.dt, self.device_stack)
            theta, omega = self._kalman.update(kal, t, theta, omega)
        other = (est >= 0.5) & ~kal
        if other.any():
            theta, omega, force = theta.copy(), omega.copy(), force.copy()
        for i in np.flatnonzero(other).tolist():
            if i not in self._estimators:
                self._estimators[i] = make_estimator(ESTIMATOR_NAMES[int(est[i])], self._devices[i], self.dt)
            o = Observation(float(t[i]), tuple(theta[i].tolist()), tuple(omega[i].tolist()), tuple(force[i].tolist()))
            seen = self._estimators[i].update(o)
            theta[i], omega[i], force[i] = seen.theta, seen.omega, seen.force
        return theta, omega, force

    def step(self, t: Any, theta: np.ndarray, omega: np.ndarray, force: np.ndarray) -> BatchControlOutput:
        """One control period (the scalar ``Law.step``): the estimator, the law, the lag
        compensation of the members with ``lag_compensation`` on, and the coil model. A time at
        or before a member's previous one (a session reset) restarts its estimator and coil model."""
        ts = np.broadcast_to(np.asarray(t, dtype=float), (self.n,))
        again = ts <= self._t_last
        if again.any():
            self._restart(again)
        self._t_last = ts.copy()
        seen = self._estimated(ts, theta, omega, force)
        out = self.control(t, *seen)
        sent = out.capacities
        lc = self.compensated()
        if lc is not None and (lc >= 0.5).any():
            sent = np.where((lc >= 0.5)[:, None], self.compensate(sent), sent)
            out = out._replace(capacities=sent)
        # the coil after the step, as the device saturates the command (NaN: off)
        u = np.where(sent == sent, np.minimum(np.maximum(sent, 0.0), self.c_max), 0.0)
        self.coil_model = u + (self.coil_model - u) * self._decay
        motor = out.motor_torque if not self.passive and out.motor_torque is not None else None
        if self._kalman is not None:
            self._kalman.commanded(self.p["estimator"] == _KALMAN, sent, force, motor)
        for i, e in self._estimators.items():  # a passive law drives no motor
            if self.p["estimator"][i] >= 0.5:
                m = (0.0, 0.0) if motor is None else tuple(motor[i].tolist())
                e.commanded(tuple(sent[i].tolist()), tuple(force[i].tolist()), m)
        return out

    def compensated(self) -> np.ndarray | None:
        """(N,) the ``lag_compensation`` switch :meth:`step` applies to the law's output (None:
        the law takes no such option, or applies it itself)."""
        return self.p.get("lag_compensation")

    def compensate(self, wanted: np.ndarray) -> np.ndarray:
        """The scalar ``Law.compensate`` per member: the commands (N, 4) that bring the coils
        from :attr:`coil_model` to ``wanted`` within one step, saturated to [0, c_max]."""
        w = np.minimum(np.maximum(wanted, 0.0), self.c_max)
        d = self._decay
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(d > 0.0, w + (w - self.coil_model) * d / (1.0 - d), w)
        return np.minimum(np.maximum(u, 0.0), self.c_max)

    def control(self, t: Any, theta: np.ndarray, omega: np.ndarray, force: np.ndarray) -> BatchControlOutput:
        """Capacity commands for every member from the sensed time ``t`` (s, scalar or (N,)),
        angles ``theta`` (rad, (N, 2)), velocities ``omega`` (rad/s, (N, 2)) and tip force
        ``force`` (N, (N, 2))."""
        raise NotImplementedError
