"""Path projection for N query points at once: the scalar shapes' ``nearest``, vectorised.

:func:`batch_path` wraps a scalar :class:`pter_lab.paths.Path` (it reads the shape's own
precomputed data and never re-declares a number) in an object whose ``nearest(x, y, hint_s)``
takes arrays of shape (N,) and returns a :class:`BatchNearest`, the fields of the scalar
:class:`pter_lab.paths.Nearest` with a leading batch axis. Each member gets the answer the
scalar ``path.nearest(x[i], y[i], hint_s[i])`` gives, computed by the same arithmetic in the
same order and with the same functions (CPython's ``hypot`` and ``atan2``,
:mod:`pter_lab.batch.pymath`), so they agree to the bit (the tests hold them to ==):

* line, circle, arc: the closed forms, elementwise;
* polyline: every segment at once ((N, segments) arrays), the first nearest segment wins as
  in the scalar loop; with numba (the ``fast`` extra, see :mod:`pter_lab.batch.compiled_step`)
  a compiled loop over members does the same arithmetic without the (N, segments) arrays, to
  the bit;
* spline: the scalar algorithm step by step for all members together: warm start in the
  table interval of the hint (or of the nearest table point), the walk between intervals,
  the bracketed Newton solve of c'(t)·(c(t) − q) = 0, the global certificate, and, for the
  members whose certificate fails (near a self-crossing or a centre of curvature), the
  fallback search over every table interval whose chord bound could hold a nearer point,
  nearest bound first (the candidates in the scalar's order; bounds that tie exactly are
  taken in index order, the scalar's in its sort's order, which can only matter if two
  intervals also give the same distance).

A hint of NaN means "no hint" (the scalar ``hint_s=None``).

For the simulated users, which must see the scalar's numbers to the bit, every shape also
answers ``nearest_s`` (the arc length of the nearest point only), ``point_at`` and
``tangent_at`` for (N,) arrays bit for bit as the scalar shape does: the closed forms
elementwise, with ``atan2`` taken from Python's ``math`` (numpy's differs from it in the last
bit for a few per cent of arguments; its ``sin``, ``cos``, ``mod`` and ``sqrt`` agree); the
spline's ``point_at``/``tangent_at`` ask the scalar spline member by member (its arc-length
inversion is a per-member Newton loop), and its ``nearest_s`` is the batched projection.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from pter_lab.batch import compiled_step, pymath
from pter_lab.batch.pymath import hypot_array
from pter_lab.paths import Arc, Circle, Line, Path, Polyline, Spline
from pter_lab.paths.shapes import TAU
from pter_lab.paths.spline import _BLOCK, _GL_W, _GL_X


class BatchNearest(NamedTuple):
    """The nearest path points of N queries (the fields of :class:`pter_lab.paths.Nearest`)."""

    point: np.ndarray
    """Nearest point on the path (m), (N, 2)."""
    distance: np.ndarray
    """Exact distance from the query to the path (m), (N,)."""
    s: np.ndarray
    """Arc length of ``point`` from the path's start (m), (N,)."""
    tangent: np.ndarray
    """Unit tangent at ``point``, direction of increasing ``s``, (N, 2)."""
    normal: np.ndarray
    """Unit normal (tangent rotated by +90°), (N, 2)."""
    curvature: np.ndarray
    """Signed curvature at ``point`` (1/m), (N,)."""
    signed_offset: np.ndarray
    """``distance`` with the sign of the side, positive on the ``normal`` side (m), (N,)."""


def _pair(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.stack((x, y), axis=-1)


class BatchPath:
    """A scalar path answered for N points at a time (subclasses per shape).

    Attributes:
        path: the scalar path (the reference; its data are read, not copied by hand).
        length: total arc length (m).
        closed: True for a loop.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.length = float(path.length)
        self.closed = bool(path.closed)

    def nearest(self, x: np.ndarray, y: np.ndarray, hint_s: np.ndarray | None = None) -> BatchNearest:
        """Nearest points to the queries ``(x, y)`` (m, (N,) each); ``hint_s`` (m, (N,), NaN = none)
        warm-starts the spline and is ignored by the closed forms."""
        raise NotImplementedError

    def nearest_s(self, x: np.ndarray, y: np.ndarray, hint_s: np.ndarray | None = None) -> np.ndarray:
        """Arc length of the nearest point (m), (N,): the scalar ``nearest(...).s`` to the bit."""
        return self.nearest(x, y, hint_s).s

    def point_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The scalar ``point_at`` per member: (x, y), (N,) each (m)."""
        pts = np.array([self.path.point_at(v) for v in np.asarray(s, dtype=float).tolist()], dtype=float)
        pts = pts.reshape(-1, 2)
        return pts[:, 0].copy(), pts[:, 1].copy()

    def tangent_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The scalar ``tangent_at`` per member: (tx, ty), (N,) each."""
        tan = np.array([self.path.tangent_at(v) for v in np.asarray(s, dtype=float).tolist()], dtype=float)
        tan = tan.reshape(-1, 2)
        return tan[:, 0].copy(), tan[:, 1].copy()

    def distance(self, x: np.ndarray, y: np.ndarray, hint_s: np.ndarray | None = None) -> np.ndarray:
        """Exact distance from each query to the path (m), (N,)."""
        return self.nearest(x, y, hint_s).distance

    def wrap(self, s: np.ndarray) -> np.ndarray:
        """``s`` wrapped into [0, length) (closed) or clamped to [0, length] (open), (N,)."""
        s = np.asarray(s, dtype=float)
        length = self.length
        if self.closed:
            s = np.mod(s, length)
            return np.where(s >= length, 0.0, s)
        return np.where(s < 0.0, 0.0, np.where(s > length, length, s))

    def arc_delta(self, s_from: np.ndarray, s_to: np.ndarray) -> np.ndarray:
        """Signed arc-length change from ``s_from`` to ``s_to`` (m), (N,); the shorter way round
        on a closed path, in (−length/2, length/2] (as :meth:`pter_lab.paths.Path.arc_delta`)."""
        d = np.asarray(s_to, dtype=float) - np.asarray(s_from, dtype=float)
        if not self.closed:
            return d
        half = 0.5 * self.length
        d = np.mod(d + half, self.length) - half
        return np.where(d <= -half, half, d)


class BatchLine(BatchPath):
    def __init__(self, path: Line) -> None:
        super().__init__(path)
        self._x0, self._y0 = path.start
        self._x1, self._y1 = path.end
        self._tx, self._ty = path._t

    def nearest(self, x, y, hint_s=None):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        x0, y0, tx, ty, length = self._x0, self._y0, self._tx, self._ty, self.length
        ux, uy = x - x0, y - y0
        u = ux * tx + uy * ty
        v = uy * tx - ux * ty
        before = u <= 0.0
        after = ~before & (u >= length)
        px = np.where(before, x0, np.where(after, self._x1, x0 + u * tx))
        py = np.where(before, y0, np.where(after, self._y1, y0 + u * ty))
        s = np.where(before, 0.0, np.where(after, length, u))
        d = np.where(before, hypot_array(ux, uy), np.where(after, hypot_array(x - self._x1, y - self._y1), np.abs(v)))
        n = x.shape[0]
        tang = np.broadcast_to(np.array([tx, ty]), (n, 2))
        norm = np.broadcast_to(np.array([-ty, tx]), (n, 2))
        return BatchNearest(_pair(px, py), d, s, tang, norm, np.zeros(n), np.copysign(d, v))

    def point_at(self, s):
        s = self.wrap(s)
        return self._x0 + s * self._tx, self._y0 + s * self._ty

    def tangent_at(self, s):
        n = np.asarray(s).shape[0]
        return np.full(n, self._tx), np.full(n, self._ty)


class BatchCircle(BatchPath):
    def __init__(self, path: Circle) -> None:
        super().__init__(path)
        self._cx, self._cy = path.center
        self._r = path.radius

    def nearest(self, x, y, hint_s=None):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        cx, cy, r = self._cx, self._cy, self._r
        dx, dy = x - cx, y - cy
        rho = hypot_array(dx, dy)
        a = np.mod(pymath.atan2(dy, dx), TAU)
        s = r * a
        s = np.where(s >= self.length, 0.0, s)
        ca, sa = pymath.cos(a), pymath.sin(a)
        off = r - rho
        return BatchNearest(
            _pair(cx + r * ca, cy + r * sa),
            np.abs(off),
            s,
            _pair(-sa, ca),
            _pair(-ca, -sa),
            np.full(x.shape[0], 1.0 / r),
            off,
        )

    def nearest_s(self, x, y, hint_s=None):
        dx = np.asarray(x, dtype=float) - self._cx
        dy = np.asarray(y, dtype=float) - self._cy
        s = self._r * np.mod(pymath.atan2(dy, dx), TAU)
        return np.where(s >= self.length, 0.0, s)

    def point_at(self, s):
        a = self.wrap(s) / self._r
        return self._cx + self._r * pymath.cos(a), self._cy + self._r * pymath.sin(a)

    def tangent_at(self, s):
        a = self.wrap(s) / self._r
        return -pymath.sin(a), pymath.cos(a)


class BatchArc(BatchPath):
    def __init__(self, path: Arc) -> None:
        super().__init__(path)
        self._cx, self._cy = path.center
        self._r = path.radius
        self._a0 = path._a0
        self._sweep = path.sweep

    def nearest(self, x, y, hint_s=None):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        cx, cy, r, sweep = self._cx, self._cy, self._r, self._sweep
        dx, dy = x - cx, y - cy
        rel = np.mod(pymath.atan2(dy, dx) - self._a0, TAU)
        clamped = rel > sweep
        rel = np.where(clamped, np.where(rel - sweep < TAU - rel, sweep, 0.0), rel)
        a = self._a0 + rel
        ca, sa = pymath.cos(a), pymath.sin(a)
        px, py = cx + r * ca, cy + r * sa
        off_end = -((x - px) * ca + (y - py) * sa)
        off_in = r - hypot_array(dx, dy)
        d = np.where(clamped, hypot_array(x - px, y - py), np.abs(off_in))
        off = np.where(clamped, off_end, off_in)
        curv = np.full(x.shape[0], 1.0 / r)
        return BatchNearest(_pair(px, py), d, r * rel, _pair(-sa, ca), _pair(-ca, -sa), curv, np.copysign(d, off))

    def nearest_s(self, x, y, hint_s=None):
        dx = np.asarray(x, dtype=float) - self._cx
        dy = np.asarray(y, dtype=float) - self._cy
        rel = np.mod(pymath.atan2(dy, dx) - self._a0, TAU)
        sweep = self._sweep
        rel = np.where(rel > sweep, np.where(rel - sweep < TAU - rel, sweep, 0.0), rel)
        return self._r * rel

    def point_at(self, s):
        a = self._a0 + self.wrap(s) / self._r
        return self._cx + self._r * pymath.cos(a), self._cy + self._r * pymath.sin(a)

    def tangent_at(self, s):
        a = self._a0 + self.wrap(s) / self._r
        return -pymath.sin(a), pymath.cos(a)


class BatchPolyline(BatchPath):
    def __init__(self, path: Polyline) -> None:
        super().__init__(path)
        segs = np.array(path._segs)  # (segments, 6): x0, y0, tx, ty, length, s0
        self._ax, self._ay, self._atx, self._aty, self._alen, self._as0 = (segs[:, i].copy() for i in range(6))
        self._nseg = len(segs)
        pts = np.array(path.points)
        self._vx, self._vy = pts[:, 0].copy(), pts[:, 1].copy()
        vt = np.array(path._vertex_tangent)
        self._vtx, self._vty = vt[:, 0].copy(), vt[:, 1].copy()

    def nearest(self, x, y, hint_s=None):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if compiled_step.enabled():
            return self._nearest_compiled(x, y)
        ux = x[:, None] - self._ax
        uy = y[:, None] - self._ay
        u = ux * self._atx + uy * self._aty
        u = np.where(u < 0.0, 0.0, np.where(u > self._alen, self._alen, u))
        ex = ux - u * self._atx
        ey = uy - u * self._aty
        k = np.argmin(ex * ex + ey * ey, axis=1)
        u = np.take_along_axis(u, k[:, None], axis=1)[:, 0]
        x0, y0, tx, ty, ln, s0 = (a[k] for a in (self._ax, self._ay, self._atx, self._aty, self._alen, self._as0))
        inner = (u > 0.0) & (u < ln)
        # interior of a segment: perpendicular distance
        v = (y - y0) * tx - (x - x0) * ty
        d_in = np.abs(v)
        # a vertex
        vertex = np.where(u <= 0.0, k, (k + 1) % len(self._vx))
        px, py = self._vx[vertex], self._vy[vertex]
        s_v = np.where(u <= 0.0, s0, s0 + ln)
        if self.closed:
            s_v = np.where(s_v >= self.length, 0.0, s_v)
        vtx, vty = self._vtx[vertex], self._vty[vertex]
        exv, eyv = x - px, y - py
        d_v = hypot_array(exv, eyv)
        d = np.where(inner, d_in, d_v)
        ttx = np.where(inner, tx, vtx)
        tty = np.where(inner, ty, vty)
        off = np.where(inner, np.copysign(d_in, v), np.copysign(d_v, eyv * vtx - exv * vty))
        return BatchNearest(
            _pair(np.where(inner, x0 + u * tx, px), np.where(inner, y0 + u * ty, py)),
            d,
            np.where(inner, s0 + u, s_v),
            _pair(ttx, tty),
            _pair(-tty, ttx),
            np.zeros(x.shape[0]),
            off,
        )

    def _nearest_compiled(self, x: np.ndarray, y: np.ndarray) -> BatchNearest:
        n = x.shape[0]
        point, tangent, normal = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
        d, s, off = np.empty(n), np.empty(n), np.empty(n)
        _polyline_nearest(
            np.ascontiguousarray(x), np.ascontiguousarray(y), self._ax, self._ay, self._atx, self._aty, self._alen,
            self._as0, self._vx, self._vy, self._vtx, self._vty, self.closed, self.length,
            point, d, s, tangent, normal, off,
        )  # fmt: skip
        return BatchNearest(point, d, s, tangent, normal, np.zeros(n), off)

    def _locate(self, s):
        s = self.wrap(s)
        k = np.minimum(self._nseg - 1, np.maximum(0, np.searchsorted(self._as0, s, side="right") - 1))
        return k, s - self._as0[k]

    def point_at(self, s):
        k, u = self._locate(s)
        u = np.minimum(u, self._alen[k])
        return self._ax[k] + u * self._atx[k], self._ay[k] + u * self._aty[k]

    def tangent_at(self, s):
        k, u = self._locate(s)
        at_vertex = u == 0.0
        if not self.closed:
            at_vertex_end = (k == self._nseg - 1) & (u >= self._alen[k])
            vk = np.where(at_vertex, k, len(self._vx) - 1)
            at_vertex = at_vertex | at_vertex_end
        else:
            vk = k
        return np.where(at_vertex, self._vtx[vk], self._atx[k]), np.where(at_vertex, self._vty[vk], self._aty[k])


@compiled_step.kernel
def _polyline_nearest(x, y, ax, ay, atx, aty, alen, as0, vx, vy, vtx, vty, closed, length,
                      o_point, o_d, o_s, o_t, o_n, o_off):  # fmt: skip
    """:meth:`BatchPolyline.nearest` member by member (the same operations in the same order,
    the first nearest segment winning as ``argmin`` does), into the ``o_*`` arrays."""
    nv = len(vx)
    for i in range(len(x)):
        xi, yi = x[i], y[i]
        best, k, u = np.inf, 0, 0.0
        for j in range(len(ax)):
            ux, uy = xi - ax[j], yi - ay[j]
            uj = ux * atx[j] + uy * aty[j]
            uj = 0.0 if uj < 0.0 else (alen[j] if uj > alen[j] else uj)
            ex, ey = ux - uj * atx[j], uy - uj * aty[j]
            d2 = ex * ex + ey * ey
            if j == 0 or d2 < best:  # argmin: the first minimum
                best, k, u = d2, j, uj
        x0, y0, tx, ty, ln, s0 = ax[k], ay[k], atx[k], aty[k], alen[k], as0[k]
        v = (yi - y0) * tx - (xi - x0) * ty
        if u > 0.0 and u < ln:  # interior of a segment: perpendicular distance
            o_point[i, 0], o_point[i, 1] = x0 + u * tx, y0 + u * ty
            o_d[i], o_s[i], ttx, tty = abs(v), s0 + u, tx, ty
            o_off[i] = math.copysign(abs(v), v)
        else:  # a vertex
            vertex = k if u <= 0.0 else (k + 1) % nv
            px, py = vx[vertex], vy[vertex]
            s_v = s0 if u <= 0.0 else s0 + ln
            if closed and s_v >= length:
                s_v = 0.0
            ttx, tty = vtx[vertex], vty[vertex]
            exv, eyv = xi - px, yi - py
            d_v = pymath.hypot(exv, eyv)
            o_point[i, 0], o_point[i, 1] = px, py
            o_d[i], o_s[i] = d_v, s_v
            o_off[i] = math.copysign(d_v, eyv * ttx - exv * tty)
        o_t[i, 0], o_t[i, 1] = ttx, tty
        o_n[i, 0], o_n[i, 1] = -tty, ttx


class BatchSpline(BatchPath):
    """The spline's certified projection for N queries (module docstring)."""

    _CHUNK = 4096
    """Members per chunk of the (members, table points) search without a hint."""

    def __init__(self, path: Spline) -> None:
        super().__init__(path)
        sp = path
        self._coef = np.array(sp._coef)[np.array(sp._tab_k)]  # (intervals, 8): each table interval's cubic
        self._ta = np.array(sp._tab_ta)
        self._tb = np.array(sp._tab_tb)
        self._tab_s = np.array(sp._tab_s)
        self._tab_x, self._tab_y = sp._tab_x, sp._tab_y
        self._n = sp._n
        self._bcx, self._bcy, self._brad = sp._bcx, sp._bcy, sp._brad
        self._bkr, self._bvx, self._bvy, self._bvdev = sp._bkr, sp._bvx, sp._bvy, sp._bvdev
        self._nb = len(sp._blocks)

    # -- pieces of the scalar algorithm, for arrays of members ---------------------------------
    def _cf(self, j: np.ndarray) -> tuple[np.ndarray, ...]:
        c = self._coef[j]
        return tuple(c[:, i] for i in range(8))

    def _refine(self, j: np.ndarray, qx: np.ndarray, qy: np.ndarray):
        """:meth:`Spline._refine` for each member: (f, t, status), each (M,)."""
        a3, a2, a1, a0, b3, b2, b1, b0 = self._cf(j)
        lo, hi = self._ta[j], self._tb[j]
        ex = ((a3 * lo + a2) * lo + a1) * lo + a0 - qx
        ey = ((b3 * lo + b2) * lo + b1) * lo + b0 - qy
        ga = ((3 * a3 * lo + 2 * a2) * lo + a1) * ex + ((3 * b3 * lo + 2 * b2) * lo + b1) * ey
        fa = ex * ex + ey * ey
        ex = ((a3 * hi + a2) * hi + a1) * hi + a0 - qx
        ey = ((b3 * hi + b2) * hi + b1) * hi + b0 - qy
        gb = ((3 * a3 * hi + 2 * a2) * hi + a1) * ex + ((3 * b3 * hi + 2 * b2) * hi + b1) * ey
        fb = ex * ex + ey * ey
        bracket = (ga < 0.0) & (gb > 0.0)
        left = ~bracket & (ga >= 0.0) & ((gb >= 0.0) | (fa <= fb))
        f = np.where(left, fa, fb)
        t = np.where(left, lo, hi)
        status = np.where(left, np.where(ga > 0.0, -1, 0), np.where(gb < 0.0, 1, 0))
        status = np.where(bracket, 0, status)
        idx = np.flatnonzero(bracket)
        if idx.size:
            f[idx], t[idx] = self._newton(
                [c[idx] for c in (a3, a2, a1, a0, b3, b2, b1, b0)],
                lo[idx],
                hi[idx],
                ga[idx],
                gb[idx],
                qx[idx],
                qy[idx],
            )
        return f, t, status

    @staticmethod
    def _newton(cf, lo, hi, ga, gb, qx, qy):
        """The bracketed Newton iteration of :meth:`Spline._refine` (members still running
        are iterated together; each stops exactly where the scalar loop would)."""
        a3, a2, a1, a0, b3, b2, b1, b0 = cf
        t = lo - ga * (hi - lo) / (gb - ga)
        run = np.arange(t.shape[0])
        for _ in range(60):
            if not run.size:
                break
            A3, A2, A1, A0, B3, B2, B1, B0 = (c[run] for c in cf)
            tr, lr, hr = t[run], lo[run], hi[run]
            dx = (3 * A3 * tr + 2 * A2) * tr + A1
            dy = (3 * B3 * tr + 2 * B2) * tr + B1
            ex = ((A3 * tr + A2) * tr + A1) * tr + A0 - qx[run]
            ey = ((B3 * tr + B2) * tr + B1) * tr + B0 - qy[run]
            g = dx * ex + dy * ey
            lr = np.where(g < 0.0, tr, lr)
            hr = np.where(g > 0.0, tr, hr)
            zero = g == 0.0
            gp = dx * dx + dy * dy + (6 * A3 * tr + 2 * A2) * ex + (6 * B3 * tr + 2 * B2) * ey
            with np.errstate(divide="ignore", invalid="ignore"):
                tn = np.where(gp > 0.0, tr - g / gp, 0.5 * (lr + hr))
            tn = np.where((lr < tn) & (tn < hr), tn, 0.5 * (lr + hr))
            done = (np.abs(tn - tr) <= 1e-13) | (hr - lr <= 1e-15)
            lo[run], hi[run] = lr, hr
            t[run] = np.where(zero, tr, tn)
            run = run[~(zero | done)]
        ex = ((a3 * t + a2) * t + a1) * t + a0 - qx
        ey = ((b3 * t + b2) * t + b1) * t + b0 - qy
        return ex * ex + ey * ey, t

    def _walk(self, j: np.ndarray, qx: np.ndarray, qy: np.ndarray):
        """:meth:`Spline._walk` for each member: (f, j, t) of a local minimum."""
        n = self._n
        m = j.shape[0]
        f = np.empty(m)
        t = np.empty(m)
        j = j.copy()
        direction = np.zeros(m, dtype=np.int64)
        run = np.arange(m)
        for _ in range(n + 1):
            if not run.size:
                break
            jr = j[run]
            fr, tr, st = self._refine(jr, qx[run], qy[run])
            f[run], t[run] = fr, tr
            stop = (st == 0) | (st == -direction[run])
            nj = jr + st
            out = (nj < 0) | (nj >= n)
            if not self.closed:
                stop |= out
            else:
                nj = np.mod(nj, n)
            go = ~stop
            j[run[go]] = nj[go]
            direction[run[go]] = st[go]
            run = run[go]
        return f, j, t

    def _certified(self, qx, qy, f, j) -> np.ndarray:
        """:meth:`Spline._certified` for each member, (M,) bool.

        The same test with the same numbers (numpy's ``hypot``, as the scalar's), so a member is
        certified exactly when the scalar answer is."""
        d = np.sqrt(f)
        wx = self._bcx[None, :] - qx[:, None]
        wy = self._bcy[None, :] - qy[:, None]
        dist = np.hypot(wx, wy)
        far = dist - self._brad[None, :] >= d[:, None]
        nb = self._nb
        b0 = j // _BLOCK
        rows = np.arange(qx.shape[0])
        far[rows, b0] = False
        idx = np.arange(nb)[None, :]
        if self.closed:
            rel = np.mod(idx - b0[:, None], nb)
            fwd = np.where(far, rel, nb).min(axis=1)  # first far block ahead (nb: none)
            bwd = np.where(far, rel, 0).max(axis=1)  # first far block behind, as rel (0: none)
            in_run = (rel < fwd[:, None]) | (rel > bwd[:, None])
            ok = fwd < nb  # a run covering every block is not certified
        else:
            lo = np.where(far & (idx < b0[:, None]), idx, -1).max(axis=1) + 1
            hi = np.where(far & (idx > b0[:, None]), idx, nb).min(axis=1) - 1
            in_run = (idx >= lo[:, None]) & (idx <= hi[:, None])
            ok = np.ones(qx.shape[0], dtype=bool)
        # every block that is not far lies in the run, and |c − q|² is convex on it
        conv = 1.0 + (self._bvx[None, :] * wx + self._bvy[None, :] * wy) - self._bvdev[None, :] * dist - self._bkr
        ok &= ~(~far & ~(in_run & (conv > 0.0))).any(axis=1)
        return ok

    def _global(self, qx, qy, f, j, t):
        """:meth:`Spline._global` for each member: every table interval whose chord bound could
        beat the current best is refined, nearest bound first, until the bound exceeds it."""
        sp = self.path
        ux = qx[:, None] - sp._p0x
        uy = qy[:, None] - sp._p0y
        u = np.minimum(np.maximum(ux * sp._chtx + uy * sp._chty, 0.0), sp._chlen)
        lb = np.hypot(ux - u * sp._chtx, uy - u * sp._chty) - sp._eps
        best_d = np.sqrt(f)
        lb = np.where(lb < best_d[:, None], lb, np.inf)
        order = np.argsort(lb, axis=1, kind="stable")
        lb = np.take_along_axis(lb, order, axis=1)
        f, j, t = f.copy(), j.copy(), t.copy()
        run = np.arange(qx.shape[0])
        for r in range(lb.shape[1]):
            run = run[lb[run, r] < best_d[run]]
            if not run.size:
                break
            k = order[run, r]
            fk, tk, _ = self._refine(k, qx[run], qy[run])
            better = fk < f[run]
            w = run[better]
            f[w], j[w], t[w] = fk[better], k[better], tk[better]
            best_d[w] = np.sqrt(f[w])
        return f, j, t

    def _start(self, x: np.ndarray, y: np.ndarray, hint_s: np.ndarray | None) -> np.ndarray:
        """Table interval to start the walk in: that of the hint, else of the nearest table point."""
        m = x.shape[0]
        j = np.empty(m, dtype=np.int64)
        has = np.zeros(m, dtype=bool) if hint_s is None else ~np.isnan(hint_s)
        if has.any():
            k = np.searchsorted(self._tab_s, self.wrap(hint_s[has]), side="right") - 1
            j[has] = np.minimum(self._n - 1, np.maximum(0, k))
        cold = np.flatnonzero(~has)
        for c0 in range(0, cold.size, self._CHUNK):
            sel = cold[c0 : c0 + self._CHUNK]
            dx = self._tab_x[None, :] - x[sel, None]
            dy = self._tab_y[None, :] - y[sel, None]
            j[sel] = np.minimum(self._n - 1, np.argmin(dx * dx + dy * dy, axis=1))
        return j

    def nearest(self, x, y, hint_s=None):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if hint_s is not None:
            hint_s = np.asarray(hint_s, dtype=float)
        f, j, t = self._walk(self._start(x, y, hint_s), x, y)
        bad = np.flatnonzero(~self._certified(x, y, f, j))
        for c0 in range(0, bad.size, self._CHUNK):
            sel = bad[c0 : c0 + self._CHUNK]
            f[sel], j[sel], t[sel] = self._global(x[sel], y[sel], f[sel], j[sel], t[sel])
        a3, a2, a1, a0, b3, b2, b1, b0 = self._cf(j)
        px = ((a3 * t + a2) * t + a1) * t + a0
        py = ((b3 * t + b2) * t + b1) * t + b0
        dx = (3 * a3 * t + 2 * a2) * t + a1
        dy = (3 * b3 * t + 2 * b2) * t + b1
        ddx = 6 * a3 * t + 2 * a2
        ddy = 6 * b3 * t + 2 * b2
        # the frame (Spline._frame): tangent and curvature, or at a cusp the direction of c''
        sp = hypot_array(dx, dy)
        acc = hypot_array(ddx, ddy)
        regular = sp > 1e-12 * (1.0 + acc)
        with np.errstate(divide="ignore", invalid="ignore"):
            cusp_ok = acc > 0.0
            tx = np.where(regular, dx / sp, np.where(cusp_ok, ddx / acc, 1.0))
            ty = np.where(regular, dy / sp, np.where(cusp_ok, ddy / acc, 0.0))
            kappa = np.where(regular, (dx * ddy - dy * ddx) / (sp * sp * sp), 0.0)
        ex, ey = x - px, y - py
        dist = hypot_array(ex, ey)
        # arc length (Spline._s_of): 6-point Gauss–Legendre from the interval start
        ta = self._ta[j]
        half = 0.5 * (t - ta)
        mid = ta + half
        acc_s = np.zeros_like(t)
        for xg, wg in zip(_GL_X, _GL_W, strict=True):
            u = mid + half * xg
            acc_s = acc_s + wg * hypot_array((3 * a3 * u + 2 * a2) * u + a1, (3 * b3 * u + 2 * b2) * u + b1)
        s = self._tab_s[j] + acc_s * half
        if self.closed:
            s = np.where(s >= self.length, 0.0, s)
        else:
            s = np.where(s > self.length, self.length, s)
        return BatchNearest(
            _pair(px, py), dist, s, _pair(tx, ty), _pair(-ty, tx), kappa, np.copysign(dist, ey * tx - ex * ty)
        )


_SHAPES: dict[type, type[BatchPath]] = {
    Line: BatchLine,
    Circle: BatchCircle,
    Arc: BatchArc,
    Polyline: BatchPolyline,
    Spline: BatchSpline,
}


def batch_path(path: Path) -> BatchPath:
    """The vectorised twin of a scalar path (its shape's closed form, or the spline's projection)."""
    try:
        cls = _SHAPES[type(path)]
    except KeyError:
        raise TypeError(f"no batch projection for path shape {type(path).__name__}") from None
    return cls(path)


__all__ = ["BatchNearest", "BatchPath", "batch_path"]
