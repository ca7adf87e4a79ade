"""The interpolating cubic spline path (:class:`Spline`).

The curve is ``scipy.interpolate.CubicSpline`` through the points on a chord-length
parameter ``t`` (periodic end conditions when closed, natural ones when open), evaluated
here from its piecewise-polynomial coefficients with plain float arithmetic. Arc length is
integrated with Gauss–Legendre quadrature over a fine *table* of sub-intervals (each inside
one polynomial piece, about 0.5–4 mm of arc), and ``point_at(s)`` inverts it by Newton's
method.

``nearest`` is the exact projection onto the curve, to about 1e-12 in the parameter:

1. *Local*: start in the table interval of ``hint_s`` (or of the nearest table point) and
   walk from interval to interval while the squared distance keeps decreasing, then solve
   ``c'(t)·(c(t) − q) = 0`` by bracketed (safeguarded) Newton.
2. *Certificate*: the table is grouped into blocks, each with a bounding circle and bounds
   on its curvature vector. Blocks whose circle is farther than the local answer cannot hold
   a nearer point; the remaining blocks must form one run around the answer on which the
   squared distance is provably convex (``1 + κ n·(c − q) > 0``), so the local minimum is
   the minimum of that run too.
3. *Fallback*, when the certificate fails (near a self-crossing, near a centre of
   curvature): every table interval whose chord, widened by the curve's deviation from it,
   could hold a nearer point is refined, nearest bound first.

The bounds (chord deviation, curvature spread) are measured on 16 samples per table
interval and widened by a safety factor; intervals are small, so this is conservative.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from pter_lab.paths.base import Nearest, Path

_GL_X, _GL_W = (v.tolist() for v in np.polynomial.legendre.leggauss(6))
_SUB = 16
"""Samples per table interval used to bound the curve's deviation and curvature."""
_SAFETY = 1.5
_BLOCK = 8
"""Table intervals per certificate block."""
MIN_SPACING = 1e-6
"""Consecutive spline points must be at least this far apart (m)."""
CROWD_CELL = 5e-3
"""Side of the squares the crowding check counts table points in (m)."""
MAX_CROWD = 64
"""Most table points of a curve in one :data:`CROWD_CELL` square. The exact nearest-point
search refines every table interval that could hold the nearest point: a curve that retraces
itself or winds tighter than a few mm puts hundreds of them within reach of every query (a
9,999-point spline cycling round a 1.1 µm square took 150–240 ms a step, 17,497 points in one
square). The bundled splines have at most 4, a closed spline of radius 2 cm 11, a spiral of
1 mm pitch 15."""
MAX_CURVE_LENGTH = 100.0
"""Longest curve (m): its table has ~250 intervals a metre (~0.5 MB); path files are held to
50 m along their points (``pter_lab.config.MAX_PATH_LENGTH``), and a spline can swing wider."""


class Spline(Path):
    """An interpolating cubic spline through ``points`` (m), parametrised by arc length.

    Args:
        points: the points the curve passes through, in order (at least 2; 3 when closed).
        closed: join the last point smoothly back to the first (periodic spline).
        name: path name.
        speed: nominal speed along the path (m/s), or None.
    """

    kind = "spline"

    def __init__(
        self,
        points: Sequence[Sequence[float]],
        *,
        closed: bool = False,
        name: str = "spline",
        speed: float | None = None,
    ) -> None:
        super().__init__(name=name, speed=speed)
        pts = [(float(p[0]), float(p[1])) for p in points]
        if len(pts) < (3 if closed else 2):
            raise ValueError("a spline needs at least 2 points (3 when closed)")
        self.points = tuple(pts)
        self.closed = bool(closed)
        q = np.array(pts + ([pts[0]] if closed else []), dtype=float)
        chord = np.hypot(*np.diff(q, axis=0).T)
        if not np.all(chord >= MIN_SPACING):
            raise ValueError(f"consecutive spline points must be at least {MIN_SPACING} m apart")
        knots = np.concatenate([[0.0], np.cumsum(chord)])
        if closed:
            q[-1] = q[0]
        cs = CubicSpline(knots, q, bc_type="periodic" if closed else "natural")
        c = cs.c  # (4, pieces, 2), highest power first, local variable t − knot
        self._coef = [tuple(float(v) for v in (*c[:, i, 0], *c[:, i, 1])) for i in range(c.shape[1])]
        self._build_table(knots)

    # -- construction ------------------------------------------------------------------------
    def _build_table(self, knots: np.ndarray) -> None:
        coef = np.array(self._coef)  # (pieces, 8)
        widths = np.diff(knots)
        # arc length of every polynomial piece, to choose the table resolution
        piece_len = np.array([self._gl_len_np(coef[i], 0.0, widths[i], 8) for i in range(len(widths))])
        total = float(piece_len.sum())
        if not total <= MAX_CURVE_LENGTH:  # before the table, whose size grows with it
            raise ValueError(f"a curve at most {MAX_CURVE_LENGTH:g} m long (this one: {total:.4g} m)")
        step = min(4e-3, max(5e-4, total / 256.0))
        counts = np.maximum(2, np.ceil(piece_len / step)).astype(int)
        tab_k = np.repeat(np.arange(len(widths)), counts)
        frac = np.concatenate([np.arange(n) / n for n in counts])
        frac_b = np.concatenate([np.arange(1, n + 1) / n for n in counts])
        ta = frac * widths[tab_k]
        tb = frac_b * widths[tab_k]
        tb[np.cumsum(counts) - 1] = widths  # exact piece ends
        n_int = len(tab_k)
        # arc length of each table interval: 6-point Gauss–Legendre (the same rule as _s_of)
        half = 0.5 * (tb - ta)
        mid = 0.5 * (tb + ta)
        nodes = mid[:, None] + half[:, None] * np.array(_GL_X)[None, :]
        sp = self._speed_np(coef[tab_k][:, None, :], nodes)
        seg_len = (sp * np.array(_GL_W)[None, :]).sum(axis=1) * half
        tab_s = np.concatenate([[0.0], np.cumsum(seg_len)])
        self.length = float(tab_s[-1])
        # dense samples per interval: positions, curvature vectors
        u = np.linspace(0.0, 1.0, _SUB + 1)
        tt = ta[:, None] + (tb - ta)[:, None] * u[None, :]
        cf = coef[tab_k][:, None, :]
        px, py, dx, dy, ddx, ddy = self._eval_np(cf, tt)
        spd = np.maximum(np.hypot(dx, dy), 1e-100)  # a cusp (zero speed) only voids the certificate there
        kappa = (dx * ddy - dy * ddx) / spd**3
        kvx, kvy = kappa * (-dy / spd), kappa * (dx / spd)  # κ·n
        p0 = np.stack([px[:, 0], py[:, 0]], axis=1)
        p1 = np.stack([px[:, -1], py[:, -1]], axis=1)
        if self.closed:
            p1[-1] = p0[0]
        ch = p1 - p0
        ch_len = np.hypot(ch[:, 0], ch[:, 1])
        ch_t = np.where(ch_len[:, None] > 0.0, ch / np.maximum(ch_len, 1e-300)[:, None], [1.0, 0.0])
        rx, ry = px - p0[:, :1], py - p0[:, 1:]
        along = np.clip(rx * ch_t[:, :1] + ry * ch_t[:, 1:], 0.0, ch_len[:, None])
        dev = np.hypot(rx - along * ch_t[:, :1], ry - along * ch_t[:, 1:]).max(axis=1)
        self._eps = dev * _SAFETY + 1e-12
        self._p0x, self._p0y = p0[:, 0].copy(), p0[:, 1].copy()
        self._chtx, self._chty = ch_t[:, 0].copy(), ch_t[:, 1].copy()
        self._chlen = ch_len
        pts = np.vstack([p0, p1[-1:]])
        _, crowd = np.unique(np.floor(pts / CROWD_CELL), axis=0, return_counts=True)
        if crowd.max() > MAX_CROWD:
            raise ValueError(f"a curve with at most {MAX_CROWD} of its table points in any {CROWD_CELL * 1e3:g} mm "
                             f"square (this one: {int(crowd.max())}): one that retraces itself many times or winds "
                             "tighter than a few mm makes every nearest-point query slow")  # fmt: skip
        self._tab_x, self._tab_y = pts[:, 0].copy(), pts[:, 1].copy()
        self._tab_k = tab_k.tolist()
        self._tab_ta = ta.tolist()
        self._tab_tb = tb.tolist()
        self._tab_s = tab_s.tolist()
        self._n = n_int
        # certificate blocks
        blocks = [(b, min(b + _BLOCK, n_int)) for b in range(0, n_int, _BLOCK)]
        cx, cy, rad, kmax, vx, vy, vdev = ([] for _ in range(7))
        for lo, hi in blocks:
            bx, by = px[lo:hi].ravel(), py[lo:hi].ravel()
            mx, my = 0.5 * (bx.max() + bx.min()), 0.5 * (by.max() + by.min())
            cx.append(mx)
            cy.append(my)
            rad.append(float(np.hypot(bx - mx, by - my).max()) * (1.0 + 1e-9) + float(self._eps[lo:hi].max()))
            kx, ky = kvx[lo:hi].ravel(), kvy[lo:hi].ravel()
            kmax.append(float(np.abs(kappa[lo:hi]).max()) * _SAFETY + 1e-9)
            ax, ay = float(kx.mean()), float(ky.mean())
            vx.append(ax)
            vy.append(ay)
            vdev.append(float(np.hypot(kx - ax, ky - ay).max()) * _SAFETY + 1e-9)
        self._blocks = blocks
        self._bcx, self._bcy, self._brad = np.array(cx), np.array(cy), np.array(rad)
        self._bkr = np.array(kmax) * self._brad  # K_b·R_b
        self._bvx, self._bvy, self._bvdev = np.array(vx), np.array(vy), np.array(vdev)

    @staticmethod
    def _eval_np(cf: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
        a3, a2, a1, a0, b3, b2, b1, b0 = (cf[..., i] for i in range(8))
        x = ((a3 * t + a2) * t + a1) * t + a0
        y = ((b3 * t + b2) * t + b1) * t + b0
        dx = (3 * a3 * t + 2 * a2) * t + a1
        dy = (3 * b3 * t + 2 * b2) * t + b1
        return x, y, dx, dy, 6 * a3 * t + 2 * a2, 6 * b3 * t + 2 * b2

    @classmethod
    def _speed_np(cls, cf: np.ndarray, t: np.ndarray) -> np.ndarray:
        _, _, dx, dy, _, _ = cls._eval_np(cf, t)
        return np.hypot(dx, dy)

    @classmethod
    def _gl_len_np(cls, cf: np.ndarray, a: float, b: float, pieces: int) -> float:
        edges = np.linspace(a, b, pieces + 1)
        half = 0.5 * np.diff(edges)
        nodes = (0.5 * (edges[1:] + edges[:-1]))[:, None] + half[:, None] * np.array(_GL_X)[None, :]
        return float(((cls._speed_np(cf, nodes) * np.array(_GL_W)).sum(axis=1) * half).sum())

    # -- scalar evaluation ------------------------------------------------------------------------
    def _s_of(self, j: int, t: float) -> float:
        """Arc length at local parameter ``t`` of table interval ``j``."""
        a3, a2, a1, _, b3, b2, b1, _ = self._coef[self._tab_k[j]]
        ta = self._tab_ta[j]
        half = 0.5 * (t - ta)
        mid = ta + half
        acc = 0.0
        for xg, wg in zip(_GL_X, _GL_W, strict=True):
            u = mid + half * xg
            acc += wg * math.hypot((3 * a3 * u + 2 * a2) * u + a1, (3 * b3 * u + 2 * b2) * u + b1)
        return self._tab_s[j] + acc * half

    def _locate(self, s: float) -> tuple[int, float]:
        """(table interval, local parameter) of arc length ``s`` (wrapped or clamped)."""
        s = self.wrap(s)
        tab_s = self._tab_s
        j = min(self._n - 1, max(0, bisect_right(tab_s, s) - 1))
        ta, tb = self._tab_ta[j], self._tab_tb[j]
        s0, s1 = tab_s[j], tab_s[j + 1]
        t = ta + (tb - ta) * (s - s0) / (s1 - s0)
        a3, a2, a1, _, b3, b2, b1, _ = self._coef[self._tab_k[j]]
        for _ in range(8):
            err = self._s_of(j, t) - s
            if abs(err) < 1e-14:
                break
            sp = math.hypot((3 * a3 * t + 2 * a2) * t + a1, (3 * b3 * t + 2 * b2) * t + b1)
            if sp == 0.0:
                break
            t = min(tb, max(ta, t - err / sp))
        return j, t

    def _derivs(self, j: int, t: float) -> tuple[float, float, float, float, float, float]:
        a3, a2, a1, a0, b3, b2, b1, b0 = self._coef[self._tab_k[j]]
        return (
            ((a3 * t + a2) * t + a1) * t + a0,
            ((b3 * t + b2) * t + b1) * t + b0,
            (3 * a3 * t + 2 * a2) * t + a1,
            (3 * b3 * t + 2 * b2) * t + b1,
            6 * a3 * t + 2 * a2,
            6 * b3 * t + 2 * b2,
        )

    @staticmethod
    def _frame(dx: float, dy: float, ddx: float, ddy: float) -> tuple[float, float, float]:
        """(unit tangent x, y, signed curvature) from c', c''; at a cusp (c' = 0) the
        tangent is the direction the curve leaves in (c''), and the curvature is reported as 0."""
        sp = math.hypot(dx, dy)
        if sp > 1e-12 * (1.0 + math.hypot(ddx, ddy)):
            return dx / sp, dy / sp, (dx * ddy - dy * ddx) / (sp * sp * sp)
        acc = math.hypot(ddx, ddy)
        return (ddx / acc, ddy / acc, 0.0) if acc > 0.0 else (1.0, 0.0, 0.0)

    def point_at(self, s: float) -> tuple[float, float]:
        x, y, *_ = self._derivs(*self._locate(s))
        return (x, y)

    def tangent_at(self, s: float) -> tuple[float, float]:
        tx, ty, _ = self._frame(*self._derivs(*self._locate(s))[2:])
        return (tx, ty)

    def curvature_at(self, s: float) -> float:
        return self._frame(*self._derivs(*self._locate(s))[2:])[2]

    # -- nearest ------------------------------------------------------------------------------------
    def _refine(self, j: int, qx: float, qy: float) -> tuple[float, float, int]:
        """Minimise |c(t) − q|² over table interval ``j``.

        Returns ``(f, t, status)``: the squared distance, the local parameter, and −1 / +1
        when the minimum is at the left / right end with the distance still falling beyond
        it (a neighbour may do better), else 0.
        """
        a3, a2, a1, a0, b3, b2, b1, b0 = self._coef[self._tab_k[j]]
        lo, hi = self._tab_ta[j], self._tab_tb[j]
        ex = ((a3 * lo + a2) * lo + a1) * lo + a0 - qx
        ey = ((b3 * lo + b2) * lo + b1) * lo + b0 - qy
        ga = ((3 * a3 * lo + 2 * a2) * lo + a1) * ex + ((3 * b3 * lo + 2 * b2) * lo + b1) * ey
        fa = ex * ex + ey * ey
        ex = ((a3 * hi + a2) * hi + a1) * hi + a0 - qx
        ey = ((b3 * hi + b2) * hi + b1) * hi + b0 - qy
        gb = ((3 * a3 * hi + 2 * a2) * hi + a1) * ex + ((3 * b3 * hi + 2 * b2) * hi + b1) * ey
        fb = ex * ex + ey * ey
        if not (ga < 0.0 < gb):
            if ga >= 0.0 and (gb >= 0.0 or fa <= fb):
                return fa, lo, (-1 if ga > 0.0 else 0)
            return fb, hi, (1 if gb < 0.0 else 0)
        t = lo - ga * (hi - lo) / (gb - ga)  # regula falsi start
        for _ in range(60):
            dx = (3 * a3 * t + 2 * a2) * t + a1
            dy = (3 * b3 * t + 2 * b2) * t + b1
            ex = ((a3 * t + a2) * t + a1) * t + a0 - qx
            ey = ((b3 * t + b2) * t + b1) * t + b0 - qy
            g = dx * ex + dy * ey
            if g < 0.0:
                lo = t
            elif g > 0.0:
                hi = t
            else:
                break
            gp = dx * dx + dy * dy + (6 * a3 * t + 2 * a2) * ex + (6 * b3 * t + 2 * b2) * ey
            tn = t - g / gp if gp > 0.0 else 0.5 * (lo + hi)
            if not lo < tn < hi:
                tn = 0.5 * (lo + hi)
            done = abs(tn - t) <= 1e-13 or hi - lo <= 1e-15
            t = tn
            if done:
                break
        ex = ((a3 * t + a2) * t + a1) * t + a0 - qx
        ey = ((b3 * t + b2) * t + b1) * t + b0 - qy
        return ex * ex + ey * ey, t, 0

    def _walk(self, j: int, qx: float, qy: float) -> tuple[float, int, float]:
        """Local descent from table interval ``j``: (f, interval, t) of a local minimum."""
        n = self._n
        direction = 0
        for _ in range(n + 1):
            f, t, status = self._refine(j, qx, qy)
            if status == 0 or status == -direction:
                return f, j, t
            nj = j + status
            if not 0 <= nj < n:
                if not self.closed:
                    return f, j, t
                nj %= n
            direction, j = status, nj
        return f, j, t

    def _certified(self, qx: float, qy: float, f: float, j: int) -> bool:
        """True when the local minimum (squared distance ``f`` in interval ``j``) is global."""
        d = math.sqrt(f)
        wx = self._bcx - qx
        wy = self._bcy - qy
        dist = np.hypot(wx, wy)
        far = (dist - self._brad >= d).tolist()
        nb = len(far)
        b0 = j // _BLOCK
        far[b0] = False
        # the run of near blocks around b0 (cyclic when closed)
        run = [b0]
        for step in (1, -1):
            b = b0
            while True:
                b += step
                if self.closed:
                    b %= nb
                elif not 0 <= b < nb:
                    break
                if b == b0 or far[b] or b in run:
                    break
                run.append(b)
        if len(run) >= nb and self.closed:
            return False
        if far.count(False) != len(run):
            return False
        # convexity of |c − q|² on the run: 1 + κ n·(c − q) > 0 on every block of it
        conv = 1.0 + (self._bvx * wx + self._bvy * wy) - self._bvdev * dist - self._bkr
        return all(conv[b] > 0.0 for b in run)

    def _global(self, qx: float, qy: float, f: float, j: int, t: float) -> tuple[float, int, float]:
        """Refine every table interval whose chord bound could beat the current best."""
        ux = qx - self._p0x
        uy = qy - self._p0y
        u = np.minimum(np.maximum(ux * self._chtx + uy * self._chty, 0.0), self._chlen)
        lb = np.hypot(ux - u * self._chtx, uy - u * self._chty) - self._eps
        best_d = math.sqrt(f)
        cand = np.flatnonzero(lb < best_d)
        for k in cand[np.argsort(lb[cand])].tolist():
            if lb[k] >= best_d:
                break
            fk, tk, _ = self._refine(k, qx, qy)
            if fk < f:
                f, j, t = fk, k, tk
                best_d = math.sqrt(f)
        return f, j, t

    def nearest(self, x: float, y: float, hint_s: float | None = None) -> Nearest:
        if hint_s is not None:
            j = min(self._n - 1, max(0, bisect_right(self._tab_s, self.wrap(hint_s)) - 1))
        else:
            dx = self._tab_x - x
            dy = self._tab_y - y
            j = min(self._n - 1, int(np.argmin(dx * dx + dy * dy)))
        f, j, t = self._walk(j, x, y)
        if not self._certified(x, y, f, j):
            f, j, t = self._global(x, y, f, j, t)
        px, py, dx, dy, ddx, ddy = self._derivs(j, t)
        tx, ty, kappa = self._frame(dx, dy, ddx, ddy)
        ex, ey = x - px, y - py
        dist = math.hypot(ex, ey)
        s = self._s_of(j, t)
        if self.closed and s >= self.length:
            s = 0.0
        elif s > self.length:
            s = self.length
        return Nearest((px, py), dist, s, (tx, ty), (-ty, tx), kappa, math.copysign(dist, ey * tx - ex * ty))

    def _shape_fields(self) -> dict[str, Any]:
        return {"points": [list(p) for p in self.points], "closed": self.closed}
