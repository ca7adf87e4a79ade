"""Pieces the batched model-based laws share, the formulas of ``pter_lab.control.common`` on
arrays: sensed kinematics, 2×2 solves, slip directions, the path frame and the hand-off of a
desired torque to a batched translator. Component arrays are (N,) unless said otherwise."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from pter_lab.batch import compiled_step, path_table, pymath
from pter_lab.batch.compiled_step import kernel
from pter_lab.batch.control.base import BatchControlOutput, BatchLaw, DeviceArrays
from pter_lab.batch.paths import BatchNearest, BatchPath, batch_path
from pter_lab.control.common import SLIP_DEADBAND, kinematics_of
from pter_lab.physics.friction import A_COLS

Pair = tuple[np.ndarray, np.ndarray]
_A1 = np.array([a[0] for a in A_COLS])
_A2 = np.array([a[1] for a in A_COLS])


class Kinematics(NamedTuple):
    """Sensed kinematics of every member (``pter_lab.control.common.Kinematics`` on arrays)."""

    x: Pair
    """Handle position (m)."""
    xdot: Pair
    """Handle velocity J·ω (m/s)."""
    jac: tuple[Pair, Pair]
    """J(θ) (m/rad), rows."""
    jdot_omega: Pair
    """J̇·ω (m/s²)."""
    mass: tuple[np.ndarray, np.ndarray, np.ndarray]
    """M(θ) entries (m11, m12·cos, m22) (kg·m²)."""
    centrifugal: Pair
    """V(θ, ω) (N·m)."""
    hand_torque: Pair
    """Jᵀ F of the sensed tip force (N·m)."""


def kinematics(dev: DeviceArrays, theta: np.ndarray, omega: np.ndarray, force: np.ndarray) -> Kinematics:
    """The scalar ``kinematics`` for (N, 2) sensed angles, velocities and forces (the same
    arithmetic: :func:`pter_lab.control.common.kinematics_of` on arrays)."""
    return Kinematics(*kinematics_of(dev.l1, dev.l2, dev.m11, dev.m12, dev.m22,
                                     theta[:, 0], theta[:, 1], omega[:, 0], omega[:, 1],
                                     force[:, 0], force[:, 1], pymath.sin, pymath.cos))  # fmt: skip


def solve2(a: tuple[Pair, Pair], b: Pair) -> Pair:
    """The scalar ``solve2`` (a·x = b, Tikhonov term when near-singular) for every member."""
    (p, q), (r, s) = a
    b0, b1 = b
    det = p * s - q * r
    scale = p * p + q * q + r * r + s * s
    sing = np.abs(det) < 1e-9 * scale
    with np.errstate(divide="ignore", invalid="ignore"):
        x0 = (s * b0 - q * b1) / det
        x1 = (-r * b0 + p * b1) / det
    if sing.any():
        eps = 1e-9 * scale
        u1, u2 = p * b0 + r * b1, q * b0 + s * b1
        m11, m12, m22 = p * p + r * r + eps, p * q + r * s, q * q + s * s + eps
        d = m11 * m22 - m12 * m12
        with np.errstate(divide="ignore", invalid="ignore"):
            x0 = np.where(sing, (m22 * u1 - m12 * u2) / d, x0)
            x1 = np.where(sing, (-m12 * u1 + m11 * u2) / d, x1)
    return x0, x1


def jt(jac: tuple[Pair, Pair], f: Pair) -> Pair:
    """Jᵀ f: handle forces (N) as joint torques (N·m)."""
    (j11, j12), (j21, j22) = jac
    return (j11 * f[0] + j21 * f[1], j12 * f[0] + j22 * f[1])


@kernel
def _slip_directions_members(w1, w2, m11, mc, m22, h1, h2, v1, v2, deadband, out):
    """The numpy ``slip_directions`` below as a loop over members (the same operations)."""
    for i in range(len(w1)):
        det = m11[i] * m22[i] - mc[i] * mc[i]
        t1, t2 = h1[i] - v1[i], h2[i] - v2[i]
        acc1 = (m22[i] * t1 - mc[i] * t2) / det
        acc2 = (-mc[i] * t1 + m11[i] * t2) / det
        for j in range(4):
            s = w1[i] * _A1[j] + w2[i] * _A2[j]
            if abs(s) > deadband[i]:
                out[i, j] = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)  # numpy's sign; s is not NaN here
            else:
                imp = acc1 * _A1[j] + acc2 * _A2[j]
                out[i, j] = (1.0 if imp > 1e-9 else 0.0) - (1.0 if imp < -1e-9 else 0.0)


def _per_member(a: Any, n: int) -> np.ndarray:
    """``a`` as a contiguous (n,) float array for a compiled loop: a per-member array as it is
    (most are; numpy's broadcast-and-check costs ~8 µs an argument), a scalar broadcast."""
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (n,) and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float), (n,)))


def slip_directions(omega: np.ndarray, kin: Kinematics, deadband: Any) -> np.ndarray:
    """The scalar ``slip_directions`` for every member, (N, 4) of +1, −1, 0."""
    w1, w2 = omega[:, 0], omega[:, 1]
    m11, mc, m22 = kin.mass
    if compiled_step.enabled():
        n = omega.shape[0]
        out = np.empty((n, 4))
        arrays = (w1, w2, m11, mc, m22, *kin.hand_torque, *kin.centrifugal, deadband)
        _slip_directions_members(*(_per_member(a, n) for a in arrays), out)
        return out
    det = m11 * m22 - mc * mc
    t1 = kin.hand_torque[0] - kin.centrifugal[0]
    t2 = kin.hand_torque[1] - kin.centrifugal[1]
    acc1 = (m22 * t1 - mc * t2) / det
    acc2 = (-mc * t1 + m11 * t2) / det
    s = w1[:, None] * _A1 + w2[:, None] * _A2  # (N, 4) sensed slips
    imp = acc1[:, None] * _A1 + acc2[:, None] * _A2  # impending slip accelerations
    moving = np.abs(s) > np.asarray(deadband, dtype=float).reshape(-1, 1)
    return np.where(moving, np.sign(s), (imp > 1e-9) - (imp < -1e-9).astype(float))


def translate(law: BatchLaw, omega: np.ndarray, kin: Kinematics, tau: Pair, **extra: np.ndarray) -> BatchControlOutput:
    """Hand the desired actuator torques to the law's batched translator."""
    dirs = slip_directions(omega, kin, law.p.get("slip_deadband", SLIP_DEADBAND.default))
    tau_d = np.stack(tau, axis=1)
    tr = law.translator.translate(tau_d, dirs, law.c_max)
    if tr.region_found is not None:
        extra["region_found"] = tr.region_found.astype(float)
    return BatchControlOutput(tr.capacities, tau_d, tr.tau_achieved, tr.reachable, extra=extra)


class PathHint(NamedTuple):
    """Hidden state of the path frame."""

    s: np.ndarray
    """(N,) arc length of each member's previous nearest point (m); NaN: none yet."""


class PathFrame:
    """The nearest-point frame of every member's path, warm-started from its previous step.

    ``path`` is one scalar path for all members, a sequence of N (each a path or None), or
    None. Members sharing a path object are projected together.
    """

    def __init__(self, path: Any, n: int) -> None:
        self.n = n
        self.groups: list[tuple[BatchPath, np.ndarray | None]] = []
        if path is None:
            self.has = np.zeros(n, dtype=bool)
        elif isinstance(path, Sequence) and not isinstance(path, str):
            if len(path) != n:
                raise ValueError(f"{len(path)} paths for a batch of {n}")
            by_id: dict[int, tuple[Any, list[int]]] = {}
            for i, p in enumerate(path):
                if p is not None:
                    by_id.setdefault(id(p), (p, []))[1].append(i)
            self.has = np.zeros(n, dtype=bool)
            for p, idx in by_id.values():
                ix = np.array(idx)
                self.has[ix] = True
                self.groups.append((batch_path(p), None if ix.size == n else ix))
        else:
            self.has = np.ones(n, dtype=bool)
            self.groups.append((batch_path(path), None))
        self.any = bool(self.has.any())
        self.state = PathHint(np.full(n, np.nan))
        members = path if isinstance(path, Sequence) and not isinstance(path, str) else [path] * n
        self.table = path_table.table(members) if self.any else None
        """Compiled per-member path queries (None: the numpy groups above)."""

    def reset(self, mask: np.ndarray | None = None) -> None:
        s = self.state.s.copy()
        if mask is None:
            s[:] = np.nan
        else:
            s[np.asarray(mask, dtype=bool)] = np.nan
        self.state = PathHint(s)

    def at(self, x: Pair) -> BatchNearest:
        """Nearest points of every member (NaN fields for members without a path)."""
        hint = self.state.s
        if self.table is not None and compiled_step.enabled():
            tb, n = self.table, self.n
            near = BatchNearest(np.empty((n, 2)), np.empty(n), np.empty(n), np.empty((n, 2)), np.empty((n, 2)),
                                np.empty(n), np.empty(n))  # fmt: skip
            s = np.empty(n)
            path_table.frame(tb.shape, tb.segs, tb.verts, tb.row, np.ascontiguousarray(x[0], dtype=float),
                             np.ascontiguousarray(x[1], dtype=float), hint, *near, s)  # fmt: skip
            self.state = PathHint(s)
            return near
        if len(self.groups) == 1 and self.groups[0][1] is None:
            near = self.groups[0][0].nearest(x[0], x[1], hint)
        else:
            n = self.n
            nan = np.full(n, np.nan)
            near = BatchNearest(*(np.full((n, 2), np.nan) if k in (0, 3, 4) else nan.copy() for k in range(7)))
            for bp, ix in self.groups:
                sub = bp.nearest(x[0][ix], x[1][ix], hint[ix])
                for field, value in zip(near, sub, strict=True):
                    field[ix] = value
        s = hint.copy() if not self.has.all() else near.s.copy()
        s[self.has] = near.s[self.has]
        self.state = PathHint(s)
        return near


class BatchPathLaw(BatchLaw):
    """A batched law that works in the frame of each member's nearest path point."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.frame = PathFrame(self.path, self.n)

    def reset(self, mask: np.ndarray | None = None) -> None:
        super().reset(mask)
        self.frame.reset(mask)

    def path_frame(self, kin: Kinematics) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(tx, ty, nx, ny, signed offset) of every member; members without a path get the
        scalar laws' default frame (1, 0, 0, 1, 0)."""
        if not self.frame.any:
            n = self.n
            return np.ones(n), np.zeros(n), np.zeros(n), np.ones(n), np.zeros(n)
        near = self.frame.at(kin.x)
        tx, ty = near.tangent[:, 0], near.tangent[:, 1]
        nx, ny = near.normal[:, 0], near.normal[:, 1]
        e = near.signed_offset
        h = self.frame.has
        if not h.all():
            tx, ty, nx, ny, e = (np.where(h, v, d) for v, d in ((tx, 1.0), (ty, 0.0), (nx, 0.0), (ny, 1.0), (e, 0.0)))
        return tx, ty, nx, ny, e
