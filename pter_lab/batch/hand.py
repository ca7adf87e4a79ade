"""The scripted hands of N members (:mod:`pter_lab.physics.hand` on arrays).

Each member's ``HandParams`` (spring, damper, saturation) are (N,) arrays. Members sharing a
``HandScript`` object (one drag, many seeds) form a group whose target is the scalar
``HandScript.target(t)`` itself, once per group and step (t is common to all members); with
more than ``MAX_GROUPS`` distinct scripts the keyframes are packed into padded arrays, keys
(N, K) with the tail padded by the member's last key, and interpolated with the scalar's
operations. Direct forces are (N, F) arrays (unused windows empty); the force is the scalar
``HandParams.force`` plus ``ScriptedForce.at`` summed in the script's order.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pter_lab.batch.pymath import hypot_array
from pter_lab.physics.hand import HandParams, HandScript


def saturate(fx: np.ndarray, fy: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pter_lab.physics.hand.saturate` elementwise ((N,) forces, N; (N,) limits)."""
    n = hypot_array(fx, fy)
    over = n > limit
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(over, fx * limit / n, fx), np.where(over, fy * limit / n, fy)


class BatchHand:
    """Hands of N members.

    Args:
        params: each member's hand coupling.
        scripts: each member's script (targets may be empty: no spring force).
    """

    # Up to this many distinct scripts, each script's target is evaluated once per step by
    # the scalar HandScript.target itself (t is common to all members); beyond, by the
    # padded key arrays below.
    MAX_GROUPS = 64

    def __init__(self, params: Sequence[HandParams], scripts: Sequence[HandScript]) -> None:
        n = len(params)
        by_id: dict[int, list[int]] = {}
        first: dict[int, HandScript] = {}
        for i, sc in enumerate(scripts):
            by_id.setdefault(id(sc), []).append(i)
            first.setdefault(id(sc), sc)
        self.groups: list[tuple[HandScript, np.ndarray | None]] | None = None
        if len(by_id) <= self.MAX_GROUPS:
            self.groups = [(first[k], None if len(m) == n else np.array(m)) for k, m in by_id.items()]
        self.stiffness = np.array([p.stiffness for p in params], dtype=float)
        self.damping = np.array([p.damping for p in params], dtype=float)
        self.max_force = np.array([p.max_force for p in params], dtype=float)
        nk = 1 if self.groups is not None else max([len(s.targets) for s in scripts] + [1])
        self.has_targets = np.array([bool(s.targets) for s in scripts])
        self.key_t = np.full((n, nk), np.inf)
        self.key_x = np.zeros((n, nk))
        self.key_y = np.zeros((n, nk))
        self.n_keys = np.array([1 if self.groups is not None else max(len(s.targets), 1) for s in scripts])
        for i, s in enumerate(scripts if self.groups is None else ()):
            for j, k in enumerate(s.targets):
                self.key_t[i, j] = k.t
                self.key_x[i, j], self.key_y[i, j] = k.at
            if s.targets:  # pad with the last key (never selected: t ≥ last key rests there)
                last = s.targets[-1]
                self.key_x[i, len(s.targets) :], self.key_y[i, len(s.targets) :] = last.at
        self.first_t = self.key_t[:, 0]
        self.last_t = self.key_t[np.arange(n), self.n_keys - 1]
        nf = max([len(s.forces) for s in scripts] + [0])
        self.n_forces = nf
        self.f_start = np.full((n, nf), np.inf)
        self.f_stop = np.full((n, nf), -np.inf)
        self.f_constant = np.zeros((n, nf), dtype=bool)
        self.f_cx = np.zeros((n, nf))
        self.f_cy = np.zeros((n, nf))
        self.f_px = np.zeros((n, nf))
        self.f_py = np.zeros((n, nf))
        self.f_mag = np.zeros((n, nf))
        for i, s in enumerate(scripts):
            for j, f in enumerate(s.forces):
                self.f_start[i, j], self.f_stop[i, j] = f.start, f.stop
                if f.constant is not None:
                    self.f_constant[i, j] = True
                    self.f_cx[i, j], self.f_cy[i, j] = f.constant
                else:
                    assert f.push_toward is not None
                    self.f_px[i, j], self.f_py[i, j] = f.push_toward
                    self.f_mag[i, j] = f.magnitude

    def target(self, t: float):
        """(tx, ty, tvx, tvy), each (N,): target point (m) and velocity (m/s) at time t.

        Before the first key the target rests at it, after the last at the last; members
        without targets give zeros (see ``has_targets``).
        """
        if self.groups is not None:
            return self._group_target(t)
        n = len(self.first_t)
        rows = np.arange(n)
        i = (self.key_t <= t).sum(axis=1) - 1  # bisect_right − 1
        i = np.clip(i, 0, np.maximum(self.n_keys - 2, 0))
        j = np.minimum(i + 1, self.n_keys - 1)
        at, bt = self.key_t[rows, i], self.key_t[rows, j]
        ax, ay = self.key_x[rows, i], self.key_y[rows, i]
        bx, by = self.key_x[rows, j], self.key_y[rows, j]
        with np.errstate(divide="ignore", invalid="ignore"):
            span = bt - at
            u = (t - at) / span
            vx = (bx - ax) / span
            vy = (by - ay) / span
            tx = ax + u * (bx - ax)
            ty = ay + u * (by - ay)
        before = t <= self.first_t
        after = t >= self.last_t
        rest = before | after
        rx = np.where(before, self.key_x[:, 0], self.key_x[rows, self.n_keys - 1])
        ry = np.where(before, self.key_y[:, 0], self.key_y[rows, self.n_keys - 1])
        tx = np.where(rest, rx, tx)
        ty = np.where(rest, ry, ty)
        vx = np.where(rest, 0.0, vx)
        vy = np.where(rest, 0.0, vy)
        off = ~self.has_targets
        if off.any():
            tx, ty, vx, vy = (np.where(off, 0.0, a) for a in (tx, ty, vx, vy))
        return tx, ty, vx, vy

    def _group_target(self, t: float):
        n = len(self.stiffness)
        if len(self.groups) == 1 and self.groups[0][1] is None:
            tgt = self.groups[0][0].target(t)
            if tgt is None:
                return (np.zeros(n),) * 4
            (tx, ty), (vx, vy) = tgt
            return np.full(n, tx), np.full(n, ty), np.full(n, vx), np.full(n, vy)
        out = [np.zeros(n) for _ in range(4)]
        for script, idx in self.groups:
            tgt = script.target(t)
            if tgt is not None:
                (tx, ty), (vx, vy) = tgt
                for arr, val in zip(out, (tx, ty, vx, vy)):
                    arr[idx] = val
        return tuple(out)

    def force(self, t: float, x, y, xd, yd):
        """(fx, fy), each (N,): the hand's force on the handle (N) at time t, handle at (x, y)
        moving at (xd, yd): the saturated coupling to the target plus the direct forces."""
        tx, ty, vx, vy = self.target(t)
        fx = self.stiffness * (tx - x) + self.damping * (vx - xd)
        fy = self.stiffness * (ty - y) + self.damping * (vy - yd)
        fx, fy = saturate(fx, fy, self.max_force)
        fx = np.where(self.has_targets, fx, 0.0)
        fy = np.where(self.has_targets, fy, 0.0)
        if not self.n_forces:
            return fx, fy
        sx = np.zeros(len(fx))  # the direct forces are summed first, then added (the scalar's order)
        sy = np.zeros(len(fx))
        for j in range(self.n_forces):
            on = (self.f_start[:, j] <= t) & (t < self.f_stop[:, j])
            if not on.any():
                continue
            dx, dy = self.f_px[:, j] - x, self.f_py[:, j] - y
            nrm = hypot_array(dx, dy)
            with np.errstate(divide="ignore", invalid="ignore"):
                push = nrm >= 1e-12
                gx = np.where(push, self.f_mag[:, j] * dx / nrm, 0.0)
                gy = np.where(push, self.f_mag[:, j] * dy / nrm, 0.0)
            gx = np.where(self.f_constant[:, j], self.f_cx[:, j], gx)
            gy = np.where(self.f_constant[:, j], self.f_cy[:, j], gy)
            sx = np.where(on, sx + gx, sx)
            sy = np.where(on, sy + gy, sy)
        return fx + sx, fy + sy
