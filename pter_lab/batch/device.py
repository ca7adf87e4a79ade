"""N devices as arrays: each batch member its own :class:`pter_lab.physics.device.Device`.

Nothing is declared here: every number is read from the scalar ``Device`` of each member
(inertia constants, link lengths, the coil table ``Device.coil_table(dt)``, the joint-stop
rows ``Device.stop_rows``), so the batch can never disagree with the scalar model about
what a device is. The kinematics are the scalar formulas written on arrays.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields

import numpy as np

from pter_lab.batch import pymath
from pter_lab.physics.device import Device


class Picked(Sequence):
    """Members ``idx`` of a tuple of devices, without building the tuple: a step's
    predictions take ~10 rows per member every step, and their scalar devices are read only
    for the rare rows the scalar core steps."""

    def __init__(self, devices: Sequence[Device], idx: np.ndarray) -> None:
        self._devices, self._idx = devices, idx

    def __len__(self) -> int:
        return len(self._idx)

    def __getitem__(self, i):  # an int (what the engine asks), or a slice
        if isinstance(i, slice):
            return tuple(self._devices[int(j)] for j in self._idx[i])
        return self._devices[int(self._idx[i])]

    def __iter__(self) -> Iterator[Device]:
        return (self._devices[int(j)] for j in self._idx)


def handle_motion(l1, l2, theta1, theta2, omega1=None, omega2=None):
    """Handle position x, y (m) and, given joint velocities ω1, ω2 (rad/s), its velocity
    J(θ)·ω (m/s) of link lengths l1, l2 (m) and angles θ1, θ2 (rad), each (N,): the scalar
    ``Device.handle`` and ``jacobian`` with their operations in their order; the velocity is
    ``(None, None)`` without ω. One piece of code for the session, the device and ``predictive``."""
    s1, c1, s2, c2 = pymath.sin(theta1), pymath.cos(theta1), pymath.sin(theta2), pymath.cos(theta2)
    x, y = l1 * c1 + l2 * c2, l1 * s1 + l2 * s2
    if omega1 is None:
        return x, y, None, None
    return x, y, -l1 * s1 * omega1 + -l2 * s2 * omega2, l1 * c1 * omega1 + l2 * c2 * omega2


@dataclass(frozen=True)
class BatchDevice:
    """The devices of N batch members (arrays of shape (N,) unless said otherwise)."""

    devices: Sequence[Device]
    """The scalar devices, one per member (for the rare cases solved member by member)."""
    dt: float
    """Step the coil table was computed for (s)."""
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
    """(N, 4) capacity saturation of each actuator (N·m)."""
    decay: np.ndarray
    """(N, 4) coil decay exp(−dt/τ) per step (0 without lag)."""
    residual: np.ndarray
    """(N, 4) residual drag capacity (N·m)."""
    stop_rows: np.ndarray
    """(N, 6, 3) joint-stop rows (n1, n2, c) of n·θ ≥ c; rows of members without limits are unused."""
    has_stops: np.ndarray
    """(N,) bool: the member's device has joint limits."""

    @classmethod
    def from_devices(cls, devices: Sequence[Device], dt: float, reuse: BatchDevice | None = None) -> BatchDevice:
        """Stack the scalar devices of N members for steps of ``dt`` seconds; ``reuse`` itself
        when it is already that stack (:meth:`stacks`: a stack is never written, so a law, its
        estimator and its session hold one)."""
        if reuse is not None and reuse.stacks(devices, dt):
            return reuse
        devs = tuple(devices)
        n = len(devs)
        tables = np.array([d.coil_table(dt) for d in devs], dtype=float).reshape(n, 4, 3)
        rows = np.zeros((n, 6, 3))
        has = np.zeros(n, dtype=bool)
        for i, d in enumerate(devs):
            if d.stop_rows:
                rows[i] = d.stop_rows
                has[i] = True
        return cls(
            devices=devs,
            dt=dt,
            l1=np.array([d.l1 for d in devs], dtype=float),
            l2=np.array([d.l2 for d in devs], dtype=float),
            m11=np.array([d.m11 for d in devs], dtype=float),
            m22=np.array([d.m22 for d in devs], dtype=float),
            m12=np.array([d.m12 for d in devs], dtype=float),
            c_max=np.ascontiguousarray(tables[:, :, 0]),
            decay=np.ascontiguousarray(tables[:, :, 1]),
            residual=np.ascontiguousarray(tables[:, :, 2]),
            stop_rows=rows,
            has_stops=has,
        )

    @property
    def n(self) -> int:
        return len(self.devices)

    def take(self, idx: np.ndarray) -> BatchDevice:
        """The members ``idx`` (int array, repeats allowed) as a batch of their own."""
        vals = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "devices":
                v = Picked(v, np.asarray(idx, dtype=np.int64).copy())
            elif isinstance(v, np.ndarray):
                v = v[idx]
            vals[f.name] = v
        return BatchDevice(**vals)

    def stacks(self, devices: Sequence[Device], dt: float) -> bool:
        """Whether this is the stack of these very device objects (member by member) for steps
        of ``dt``: then it can stand for ``from_devices(devices, dt)``, whose arrays it holds."""
        return self.dt == dt and len(self.devices) == len(devices) and all(
            a is b for a, b in zip(self.devices, devices)
        )

    def handle(self, theta1: np.ndarray, theta2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Handle positions x, y (N,) (m) of joint angles θ1, θ2 (N,) (rad)."""
        return handle_motion(self.l1, self.l2, theta1, theta2)[:2]

    def kinetic_energy(self, theta1, theta2, omega1, omega2) -> np.ndarray:
        """½ θ̇ᵀ M(θ) θ̇ (N,) (J), the scalar ``Device.kinetic_energy`` on arrays."""
        c = self.m12 * pymath.cos(theta1 - theta2)
        return 0.5 * (self.m11 * omega1 * omega1 + 2.0 * c * omega1 * omega2 + self.m22 * omega2 * omega2)

    def nbytes(self) -> int:
        """Bytes held by the arrays (the scalar devices are shared objects, not counted)."""
        return sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray))
