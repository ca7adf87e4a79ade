"""N simulated path followers at once: the hand force of :class:`pter_lab.users.Follower`, batched.

:class:`BatchFollowers` holds N followers (each its own :class:`~pter_lab.users.FollowerParams`,
seed, path and start) and, per step, returns the N arm forces the scalar ``Follower.force``
returns member by member. What is arithmetic runs on (N,) arrays in the scalar's order of
operations (so the results are the scalar's to the bit): the delay lines as ring buffers of
shape (N, K) (K = longest delay in steps + 2), the minimum-jerk speed ramp, the reference
advance and clamp, the two-stage wander filter, the correction filter, the arm spring-damper,
the coloured motor noise and the saturations.

Not vectorised, and why:

* **Random draws.** Each member keeps its own three numpy ``Generator`` streams, spawned from
  its seed exactly as the scalar does. The wander and motor streams are read two numbers per
  step for every member, so they are drawn in blocks of 256 per member (one loop over the
  members every 128 steps) into (N, 256) arrays; the scalar draws blocks of 4,096, and a
  block draw equals the same count of single draws whatever the block size (tested). The intent stream is read only
  when an episode starts, by the scalar stream object itself for just those members.
* **Path queries** are batched per distinct path (the members that follow equal paths share
  one :func:`pter_lab.batch.paths.batch_path`): ``nearest_s``, ``point_at``, ``tangent_at``
  and ``arc_delta`` on (M,) arrays, bit for bit the scalar shape's (``atan2`` is Python's);
  a spline's ``point_at``/``tangent_at`` still ask the scalar spline member by member, and
  its projection is the scalar's to the bit too.
* **Magnitudes.** ``hypot`` is Python's ``math.hypot``, bit for bit: numpy's ``hypot``
  differs from it in the last bit for about 0.6 % of arguments, so :func:`pter_lab.batch.pymath.hypot_array` runs
  CPython's own algorithm on arrays (and ``math.hypot`` itself on zero, subnormal, huge and
  non-finite arguments).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from pter_lab.batch import compiled_step, path_table
from pter_lab.batch import users_compiled as uc
from pter_lab.batch.hand import saturate
from pter_lab.batch.paths import batch_path
from pter_lab.batch.pymath import hypot_array
from pter_lab.users.follower import FollowerParams, _Normals

# normals drawn per member and stream at a time (the stream does not depend on it): 256 keeps
# the buffers at 4 KB a member (4096 held 64 KB) for one Python call per member every 128 steps
_BLOCK = 256
_INTENT_BLOCK = 16  # intent draws are a few per trial (the scalar's 4096 held 131 KB a member)


class _Block:
    """Standard normals of N members' own streams, read two per member per step in lockstep."""

    def __init__(self, rngs: Sequence[np.random.Generator]) -> None:
        self.rngs = list(rngs)
        self.buf = np.empty((len(self.rngs), 0))
        self.i = 0

    def pair(self) -> tuple[np.ndarray, np.ndarray]:
        """The next two draws of every member, (N,) each."""
        out = []
        for _ in range(2):
            if self.i >= self.buf.shape[1]:
                self.buf = np.array([r.standard_normal(_BLOCK) for r in self.rngs]).reshape(len(self.rngs), _BLOCK)
                self.i = 0
            out.append(self.buf[:, self.i])
            self.i += 1
        return out[0], out[1]


class BatchFollowers:
    """N followers (see :mod:`pter_lab.users.follower` for the model).

    Args:
        params: N parameter sets.
        seeds: N seeds (each member's three streams, as the scalar ``Follower``).

    Call :meth:`reset` with the N paths, the step and the start handle positions before the
    first :meth:`force`.
    """

    def __init__(self, params: Sequence[FollowerParams], seeds: Sequence[int]) -> None:
        if len(params) != len(seeds):
            raise ValueError(f"{len(params)} parameter sets for {len(seeds)} seeds")
        self.n = len(params)
        self.params = tuple(params)
        self.seeds = tuple(int(s) for s in seeds)
        for name in FollowerParams.__dataclass_fields__:
            setattr(self, name, np.array([getattr(p, name) for p in self.params], dtype=float))
        self.eq: np.ndarray | None = None
        """(N, 2) equilibrium points of the arms in the last step (m), for display."""

    def reset(self, paths: Sequence[Any], dt: float, hx: np.ndarray, hy: np.ndarray) -> None:
        n = self.n
        if len(paths) != n or any(p is None for p in paths):
            raise ValueError("a follower needs a path to follow")
        self.paths = tuple(paths)
        # members on equal paths share one batched path (all of them: no indexing at all)
        groups: list[tuple[Any, list[int]]] = []
        for i, p in enumerate(paths):
            for q, idx in groups:
                if p is q or p == q:
                    idx.append(i)
                    break
            else:
                groups.append((p, [i]))
        self._groups = [(batch_path(q), slice(None) if len(idx) == n else np.array(idx)) for q, idx in groups]
        self._table = path_table.table(paths)  # compiled per-member queries (None: the groups)
        self.dt = dt
        self.closed = np.array([p.closed for p in paths], dtype=bool)
        self.length = np.array([p.length for p in paths], dtype=float)
        streams = [np.random.SeedSequence(s).spawn(3) for s in self.seeds]
        self._motor = _Block([np.random.default_rng(m) for m, _, _ in streams])
        self._wander = _Block([np.random.default_rng(w) for _, w, _ in streams])
        self._intent = [_Normals(i, _INTENT_BLOCK) for _, _, i in streams]
        self._d = np.array([int(round(p.delay / dt)) for p in self.params], dtype=np.int64)
        an = np.array([math.exp(-dt / p.noise_tau) for p in self.params])
        self._a_noise = an
        self._b_noise = np.array([math.sqrt(1.0 - a * a) for a in an.tolist()])
        aw = np.array([math.exp(-dt / p.wander_tau) for p in self.params])
        self._a_wander = aw
        self._b_wander = np.array([math.sqrt(1.0 - a * a) for a in aw.tolist()])
        self._s_wander = np.array([p.wander * (1.0 + a) / math.sqrt(1.0 + a * a) for p, a in zip(self.params, aw)])
        w0, w1 = self._wander.pair()
        self._w1 = (self._s_wander * w0, self._s_wander * w1)
        self._w2 = (np.zeros(n), np.zeros(n))
        self._eta = tuple(a.copy() for a in self._motor.pair())  # the compiled step updates it in place
        self._c = (np.zeros(n), np.zeros(n))
        hx = np.asarray(hx, dtype=float)
        hy = np.asarray(hy, dtype=float)
        s0 = self._nearest_s(hx, hy, np.full(n, np.nan))
        self._s_hint = s0.copy()
        self._s_seen = s0.copy()
        self._s_ref = s0.copy()
        ref0 = np.stack(self._point_tangent(s0)[:2], axis=1)
        self._start = np.stack((hx, hy), axis=1)
        self._ref0 = np.concatenate((s0[:, None], ref0), axis=1)  # (s, x, y) before the line fills
        k = int(self._d.max(initial=0)) + 2
        self._K = k
        self._seen_line = np.zeros((n, k, 2))
        self._ref_line = np.zeros((n, k, 3))
        self._k = 0
        self._next_intent = np.array([self._draw_gap(i) for i in range(n)])
        self._intent_end = np.full(n, -math.inf)
        self._intent_point = np.zeros((n, 2))
        self._rows = np.arange(n)
        self.eq = None

    def _nearest_s(self, x: np.ndarray, y: np.ndarray, hint: np.ndarray) -> np.ndarray:
        out = np.empty(self.n)
        if self._table is not None and compiled_step.enabled():
            tb = self._table
            path_table.nearest_s_members(tb.shape, tb.segs, tb.verts, tb.row, np.ascontiguousarray(x, dtype=float),
                                         np.ascontiguousarray(y, dtype=float), out)  # fmt: skip
            return out
        for bp, idx in self._groups:
            out[idx] = bp.nearest_s(x[idx], y[idx], hint[idx])
        return out

    def _arc_delta(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        out = np.empty(self.n)
        if self._table is not None and compiled_step.enabled():
            path_table.arc_delta_members(self._table.shape, self._table.row, np.ascontiguousarray(a, dtype=float),
                                         np.ascontiguousarray(b, dtype=float), out)  # fmt: skip
            return out
        for bp, idx in self._groups:
            out[idx] = bp.arc_delta(a[idx], b[idx])
        return out

    def _point_tangent(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, tx, ty) of every member's path at s: ``point_at`` and ``tangent_at``."""
        if self._table is not None and compiled_step.enabled():
            tb, n = self._table, self.n
            out = (np.empty(n), np.empty(n), np.empty(n), np.empty(n))
            path_table.point_tangent_members(tb.shape, tb.segs, tb.verts, tb.row, np.ascontiguousarray(s, dtype=float),
                                             *out)  # fmt: skip
            return out
        return (*self._point_at(s), *self._tangent_at(s))

    def _point_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        px, py = np.empty(self.n), np.empty(self.n)
        for bp, idx in self._groups:
            px[idx], py[idx] = bp.point_at(s[idx])
        return px, py

    def _tangent_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tx, ty = np.empty(self.n), np.empty(self.n)
        for bp, idx in self._groups:
            tx[idx], ty[idx] = bp.tangent_at(s[idx])
        return tx, ty

    def _draw_gap(self, i: int) -> float:
        rate = self.params[i].intent_rate
        if rate <= 0.0:
            return math.inf
        return -math.log(max(self._intent[i].uniform(), 1e-300)) / rate

    def _advance_seen(self, sx: np.ndarray, sy: np.ndarray) -> None:
        """Step 1's path query: the seen handle's arc length, unwrapped from the last one."""
        s_near = self._nearest_s(sx, sy, self._s_hint)
        delta = self._arc_delta(self._s_hint, s_near)
        self._s_seen = self._s_seen + delta
        self._s_hint = s_near

    def _start_intents(self, t: float, rx, ry, tx, ty) -> None:
        """Step 7: the intent episodes that start now (a few members, one by one): a point
        off the path on a random side of the reference (rx, ry), normal to its tangent."""
        for i in np.flatnonzero(t >= self._next_intent).tolist():
            p = self.params[i]
            nx, ny = -float(ty[i]), float(tx[i])
            side = 1.0 if self._intent[i].next() >= 0.0 else -1.0
            off = p.intent_offset
            self._intent_point[i] = (float(rx[i]) + side * off * nx, float(ry[i]) + side * off * ny)
            self._intent_end[i] = t + p.intent_duration
            self._next_intent[i] = t + p.intent_duration + self._draw_gap(i)

    def _force_compiled(self, t: float, x, y, xd, yd):
        """:meth:`force` by the kernels of :mod:`pter_lab.batch.users_compiled` (the same numbers)."""
        n, k, dt = self.n, self._k, self.dt
        x, y, xd, yd = (np.ascontiguousarray(a, dtype=float) for a in (x, y, xd, yd))
        sx, sy = np.empty(n), np.empty(n)
        uc.seen(self._seen_line, k, self._d, self._start, x, y, sx, sy)
        self._advance_seen(sx, sy)
        s_ref, rate, ref_then = np.empty(n), np.empty(n), np.empty((n, 2))
        uc.reference(k, self._d, self._ref_line, self._ref0, float(t), dt, self.onset, self.speed, self.lead,
                     self._s_seen, self._s_ref, self.closed, self.length, s_ref, rate, ref_then)  # fmt: skip
        self._s_ref = s_ref
        rx, ry, tx, ty = self._point_tangent(s_ref)
        n0, n1 = self._wander.pair()
        eq, fx, fy = np.empty((n, 2)), np.empty(n), np.empty(n)
        uc.arm(k, self._ref_line, s_ref, rx, ry, tx, ty, rate, ref_then, sx, sy, x, y, xd, yd, dt,
               self._a_wander, self._b_wander, self._s_wander, *self._w1, *self._w2, n0, n1,
               self.correction_tau, self.gain, *self._c, self.stiffness, self.damping, self.max_force,
               eq, fx, fy)  # fmt: skip
        self.eq = eq
        self._start_intents(t, rx, ry, tx, ty)
        m0, m1 = self._motor.pair()
        uc.finish(float(t), self._intent_end, self.intent_force, self._intent_point, x, y, self._a_noise,
                  self._b_noise, *self._eta, m0, m1, self.noise, self.max_force, fx, fy)  # fmt: skip
        self._k = k + 1
        return fx, fy

    def force(self, t: float, x: np.ndarray, y: np.ndarray, xd: np.ndarray, yd: np.ndarray):
        """(fx, fy), each (N,): the arms' forces on the handles (N) during the step starting at t."""
        if compiled_step.enabled():
            return self._force_compiled(t, x, y, xd, yd)
        k, dt, rows = self._k, self.dt, self._rows
        K, d = self._K, self._d
        # 1. the seen handle: x_{k-d}, or the start pose while the line fills
        self._seen_line[:, k % K, 0] = x
        self._seen_line[:, k % K, 1] = y
        seen = np.where((k >= d)[:, None], self._seen_line[rows, (k - d) % K], self._start)
        sx, sy = seen[:, 0], seen[:, 1]
        self._advance_seen(sx, sy)
        # 2.-3. speed and reference (the reference as it was d + 1 steps ago, read before writing)
        then = np.where((k >= d + 1)[:, None], self._ref_line[rows, (k - d - 1) % K], self._ref0)
        s_ref_then, ref_then = then[:, 0], then[:, 1:]
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = t / self.onset
        poly = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))  # min_jerk_ramp
        ramp = np.where(tau <= 0.0, 0.0, np.where(tau >= 1.0, 1.0, poly))
        v = np.where(self.onset > 0.0, self.speed * ramp, self.speed)
        gap = s_ref_then - self._s_seen
        rate = v * np.minimum(1.0, np.maximum(0.0, 1.0 - gap / self.lead))
        s_ref = self._s_ref + rate * dt
        opn = ~self.closed
        if opn.any():
            clamped = np.minimum(np.maximum(s_ref, 0.0), self.length)
            s_ref = np.where(opn, clamped, s_ref)
            rate = np.where(opn & ((s_ref == self.length) | (s_ref == 0.0)), 0.0, rate)
        self._s_ref = s_ref
        rx, ry, tx, ty = self._point_tangent(s_ref)
        self._ref_line[:, k % K, 0] = s_ref
        self._ref_line[:, k % K, 1] = rx
        self._ref_line[:, k % K, 2] = ry
        # 4. wander: OU, then one low-pass with the same time constant
        a, b, sw = self._a_wander, self._b_wander, self._s_wander
        n0, n1 = self._wander.pair()
        w1 = (a * self._w1[0] + b * sw * n0, a * self._w1[1] + b * sw * n1)
        self._w1 = w1
        w2 = (a * self._w2[0] + (1.0 - a) * w1[0], a * self._w2[1] + (1.0 - a) * w1[1])
        self._w2 = w2
        # 5. correction of the seen error
        ex, ey = ref_then[:, 0] - sx, ref_then[:, 1] - sy
        kc = dt / self.correction_tau
        cdx = (self.gain * ex - self._c[0]) * kc
        cdy = (self.gain * ey - self._c[1]) * kc
        c = (self._c[0] + cdx, self._c[1] + cdy)
        self._c = c
        # 6. arm
        eqx, eqy = rx + w2[0] + c[0], ry + w2[1] + c[1]
        vqx, vqy = rate * tx + cdx / dt, rate * ty + cdy / dt
        self.eq = np.stack((eqx, eqy), axis=1)
        fx = self.stiffness * (eqx - x) + self.damping * (vqx - xd)
        fy = self.stiffness * (eqy - y) + self.damping * (vqy - yd)
        fx, fy = saturate(fx, fy, self.max_force)
        self._start_intents(t, rx, ry, tx, ty)
        on = (t < self._intent_end) & (self.intent_force > 0.0)
        if on.any():
            dx, dy = self._intent_point[:, 0] - x, self._intent_point[:, 1] - y
            nrm = hypot_array(dx, dy)
            push = on & (nrm > 1e-12)
            with np.errstate(divide="ignore", invalid="ignore"):
                fx = np.where(push, fx + self.intent_force * dx / nrm, fx)
                fy = np.where(push, fy + self.intent_force * dy / nrm, fy)
        # 8. signal-dependent, coloured motor noise
        an, bn = self._a_noise, self._b_noise
        m0, m1 = self._motor.pair()
        eta = (an * self._eta[0] + bn * m0, an * self._eta[1] + bn * m1)
        self._eta = eta
        sd = self.noise * hypot_array(fx, fy)
        self._k = k + 1
        return saturate(fx + sd * eta[0], fy + sd * eta[1], self.max_force)

    def nbytes(self) -> int:
        return self._seen_line.nbytes + self._ref_line.nbytes + self._motor.buf.nbytes + self._wander.buf.nbytes


__all__ = ["BatchFollowers"]
