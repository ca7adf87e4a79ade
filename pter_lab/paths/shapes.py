"""Closed-form shapes: :class:`Line`, :class:`Arc`, :class:`Circle`, :class:`Polyline`.

Every ``nearest`` here is exact (closed form): the projection onto a segment, or onto a
circle through the centre, with clamping at the ends of open pieces. Lines, arcs and
circles use plain float arithmetic only; polylines loop over their segments in Python when
they are short and use precomputed numpy arrays when they are long.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from math import hypot
from typing import Any

import numpy as np

from pter_lab.paths.base import Nearest, Path, unit

TAU = 2.0 * math.pi
_VECTORISE_ABOVE = 24
"""Polylines with more segments than this use numpy for ``nearest``."""


def _xy(p: Sequence[float]) -> tuple[float, float]:
    return (float(p[0]), float(p[1]))


# The closed forms on plain floats, so that one piece of code serves the shapes below and the
# batch engine's compiled path table (pter_lab.batch.path_table compiles these functions).
# Each returns (px, py, distance, s, tx, ty, curvature, signed offset); the normal is (−ty, tx).
# ``hypot`` is a module name so that the compiled copies can take CPython's algorithm for it
# (pter_lab.batch.pymath.hypot; numba's math.hypot is the C library's).
def line_nearest(x0, y0, x1, y1, tx, ty, length, x, y):
    """Nearest point of the segment (x0, y0)–(x1, y1) of unit tangent (tx, ty) to (x, y)."""
    ux, uy = x - x0, y - y0
    u = ux * tx + uy * ty
    v = uy * tx - ux * ty  # (q − start)·normal
    if u <= 0.0:
        px, py, s = x0, y0, 0.0
        d = hypot(ux, uy)
    elif u >= length:
        px, py, s = x1, y1, length
        d = hypot(x - px, y - py)
    else:
        px, py, s = x0 + u * tx, y0 + u * ty, u
        d = abs(v)
    return px, py, d, s, tx, ty, 0.0, math.copysign(d, v)


def circle_nearest(cx, cy, r, length, x, y):
    """Nearest point of the circle about (cx, cy) of radius r (s from polar angle 0, CCW)."""
    dx, dy = x - cx, y - cy
    rho = hypot(dx, dy)
    a = math.atan2(dy, dx) % TAU
    s = r * a
    if s >= length:
        s = 0.0
    ca, sa = math.cos(a), math.sin(a)
    off = r - rho  # positive inside: the normal points at the centre
    return cx + r * ca, cy + r * sa, abs(off), s, -sa, ca, 1.0 / r, off


def arc_nearest(cx, cy, r, a0, sweep, x, y):
    """Nearest point of the arc about (cx, cy) of radius r from polar angle a0 over ``sweep``
    (rad, CCW), clamped at its ends."""
    dx, dy = x - cx, y - cy
    rel = (math.atan2(dy, dx) - a0) % TAU
    # Distance to the point at polar angle a grows with the angular gap |a − φ| (wrapped),
    # so outside the sweep the nearest point is the end closer in angle.
    clamped = rel > sweep
    if clamped:
        rel = sweep if rel - sweep < TAU - rel else 0.0
    a = a0 + rel
    ca, sa = math.cos(a), math.sin(a)
    px, py = cx + r * ca, cy + r * sa
    if clamped:
        d = hypot(x - px, y - py)
        off = -((x - px) * ca + (y - py) * sa)
    else:
        off = r - hypot(dx, dy)
        d = abs(off)
    return px, py, d, r * rel, -sa, ca, 1.0 / r, math.copysign(d, off)


def _nearest(px, py, d, s, tx, ty, c, off) -> Nearest:
    return Nearest((px, py), d, s, (tx, ty), (-ty, tx), c, off)


class Line(Path):
    """The straight segment from ``start`` to ``end`` (m); ``s = 0`` at ``start``."""

    kind = "line"

    def __init__(
        self, start: Sequence[float], end: Sequence[float], *, name: str = "line", speed: float | None = None
    ) -> None:
        super().__init__(name=name, speed=speed)
        self.start = _xy(start)
        self.end = _xy(end)
        dx, dy = self.end[0] - self.start[0], self.end[1] - self.start[1]
        self.length = math.hypot(dx, dy)
        if not self.length > 0.0:
            raise ValueError("a line needs start != end")
        self.closed = False
        self._t = (dx / self.length, dy / self.length)

    def nearest(self, x: float, y: float, hint_s: float | None = None) -> Nearest:
        (x0, y0), (x1, y1), (tx, ty) = self.start, self.end, self._t
        return _nearest(*line_nearest(x0, y0, x1, y1, tx, ty, self.length, x, y))

    def point_at(self, s: float) -> tuple[float, float]:
        s = self.wrap(s)
        return (self.start[0] + s * self._t[0], self.start[1] + s * self._t[1])

    def tangent_at(self, s: float) -> tuple[float, float]:
        return self._t

    def curvature_at(self, s: float) -> float:
        return 0.0

    def _shape_fields(self) -> dict[str, Any]:
        return {"start": list(self.start), "end": list(self.end)}


class Circle(Path):
    """The full circle about ``center`` (m) of ``radius`` (m), counter-clockwise.

    ``s = 0`` at the point ``center + radius·(1, 0)`` (polar angle 0 about the centre).
    """

    kind = "circle"

    def __init__(
        self, center: Sequence[float], radius: float, *, name: str = "circle", speed: float | None = None
    ) -> None:
        super().__init__(name=name, speed=speed)
        if not (math.isfinite(radius) and radius > 0.0):
            raise ValueError(f"a circle needs radius > 0, got {radius!r}")
        self.center = _xy(center)
        self.radius = float(radius)
        self.length = TAU * self.radius
        self.closed = True

    def nearest(self, x: float, y: float, hint_s: float | None = None) -> Nearest:
        return _nearest(*circle_nearest(self.center[0], self.center[1], self.radius, self.length, x, y))

    def point_at(self, s: float) -> tuple[float, float]:
        a = self.wrap(s) / self.radius
        return (self.center[0] + self.radius * math.cos(a), self.center[1] + self.radius * math.sin(a))

    def tangent_at(self, s: float) -> tuple[float, float]:
        a = self.wrap(s) / self.radius
        return (-math.sin(a), math.cos(a))

    def curvature_at(self, s: float) -> float:
        return 1.0 / self.radius

    def _shape_fields(self) -> dict[str, Any]:
        return {"center": list(self.center), "radius": self.radius}


class Arc(Path):
    """A circular arc about ``center`` (m) of ``radius`` (m), counter-clockwise from polar
    angle ``start_deg`` to ``end_deg`` (deg, about the centre).

    The sweep is ``(end_deg − start_deg) mod 360`` and must not be 0 (use :class:`Circle`).
    Its ends behave like a segment's: the nearest point clamps there.
    """

    kind = "arc"

    def __init__(
        self,
        center: Sequence[float],
        radius: float,
        start_deg: float,
        end_deg: float,
        *,
        name: str = "arc",
        speed: float | None = None,
    ) -> None:
        super().__init__(name=name, speed=speed)
        if not (math.isfinite(radius) and radius > 0.0):
            raise ValueError(f"an arc needs radius > 0, got {radius!r}")
        sweep_deg = (float(end_deg) - float(start_deg)) % 360.0
        if not sweep_deg > 0.0:
            raise ValueError("an arc needs end_deg != start_deg (mod 360)")
        self.center = _xy(center)
        self.radius = float(radius)
        self.start_deg = float(start_deg)
        self.end_deg = float(end_deg)
        self._a0 = math.radians(self.start_deg)
        self.sweep = math.radians(sweep_deg)
        """Angle swept counter-clockwise from start to end (rad), in (0, 2π)."""
        self.length = self.radius * self.sweep
        self.closed = False

    def nearest(self, x: float, y: float, hint_s: float | None = None) -> Nearest:
        return _nearest(*arc_nearest(self.center[0], self.center[1], self.radius, self._a0, self.sweep, x, y))

    def point_at(self, s: float) -> tuple[float, float]:
        a = self._a0 + self.wrap(s) / self.radius
        return (self.center[0] + self.radius * math.cos(a), self.center[1] + self.radius * math.sin(a))

    def tangent_at(self, s: float) -> tuple[float, float]:
        a = self._a0 + self.wrap(s) / self.radius
        return (-math.sin(a), math.cos(a))

    def curvature_at(self, s: float) -> float:
        return 1.0 / self.radius

    def _shape_fields(self) -> dict[str, Any]:
        return {
            "center": list(self.center),
            "radius": self.radius,
            "start_deg": self.start_deg,
            "end_deg": self.end_deg,
        }


class Polyline(Path):
    """Straight segments through ``points`` (m); ``closed`` joins the last point to the first.

    At a vertex the tangent is the bisector of the two segment directions (the mean of the
    unit tangents, normalised), so the normal there points into the corner's bisector;
    curvature is 0 everywhere (corners are not smoothed).
    """

    kind = "polyline"

    def __init__(
        self,
        points: Sequence[Sequence[float]],
        *,
        closed: bool = False,
        name: str = "polyline",
        speed: float | None = None,
    ) -> None:
        super().__init__(name=name, speed=speed)
        pts = [_xy(p) for p in points]
        if len(pts) < (3 if closed else 2):
            raise ValueError("a polyline needs at least 2 points (3 when closed)")
        self.points = tuple(pts)
        self.closed = bool(closed)
        ends = pts[1:] + ([pts[0]] if closed else [])
        segs = []
        s0 = 0.0
        for (x0, y0), (x1, y1) in zip(pts[: len(ends)], ends, strict=True):
            ln = math.hypot(x1 - x0, y1 - y0)
            if not ln > 0.0:
                raise ValueError("a polyline needs consecutive points to differ")
            segs.append((x0, y0, (x1 - x0) / ln, (y1 - y0) / ln, ln, s0))
            s0 += ln
        self._segs = segs
        self.length = s0
        self._seg_s = [seg[5] for seg in segs]
        self.vertex_s = tuple(self._seg_s) + (() if closed else (self.length,))
        """Arc length of every vertex, in order (m)."""
        n = len(segs)
        self._vertex_tangent = []
        for k in range(len(pts)):
            prev, nxt = (k - 1) % n, k
            if not closed and k == 0:
                t = segs[0][2:4]
            elif not closed and k == len(pts) - 1:
                t = segs[-1][2:4]
            else:
                bx, by = segs[prev][2] + segs[nxt][2], segs[prev][3] + segs[nxt][3]
                t = unit(bx, by) if math.hypot(bx, by) > 1e-12 else segs[nxt][2:4]
            self._vertex_tangent.append((float(t[0]), float(t[1])))
        if n > _VECTORISE_ABOVE:
            arr = np.array(segs)
            self._ax, self._ay, self._atx, self._aty, self._alen = (arr[:, i].copy() for i in range(5))

    # -- nearest ----------------------------------------------------------------------------
    def _best_segment(self, x: float, y: float) -> tuple[int, float]:
        if len(self._segs) > _VECTORISE_ABOVE:
            ux = x - self._ax
            uy = y - self._ay
            u = np.minimum(np.maximum(ux * self._atx + uy * self._aty, 0.0), self._alen)
            ex = ux - u * self._atx
            ey = uy - u * self._aty
            k = int(np.argmin(ex * ex + ey * ey))
            return k, float(u[k])
        best = math.inf
        bk, bu = 0, 0.0
        for k, (x0, y0, tx, ty, ln, _) in enumerate(self._segs):
            ux, uy = x - x0, y - y0
            u = ux * tx + uy * ty
            if u < 0.0:
                u = 0.0
            elif u > ln:
                u = ln
            ex, ey = ux - u * tx, uy - u * ty
            d2 = ex * ex + ey * ey
            if d2 < best:
                best, bk, bu = d2, k, u
        return bk, bu

    def nearest(self, x: float, y: float, hint_s: float | None = None) -> Nearest:
        k, u = self._best_segment(x, y)
        x0, y0, tx, ty, ln, s0 = self._segs[k]
        if 0.0 < u < ln:  # interior of a segment: perpendicular distance
            v = (y - y0) * tx - (x - x0) * ty
            d = abs(v)
            return Nearest((x0 + u * tx, y0 + u * ty), d, s0 + u, (tx, ty), (-ty, tx), 0.0, math.copysign(d, v))
        vertex = k if u <= 0.0 else (k + 1) % len(self.points)
        px, py = self.points[vertex]
        s = s0 if u <= 0.0 else s0 + ln
        if self.closed and s >= self.length:
            s = 0.0
        vtx, vty = self._vertex_tangent[vertex]
        ex, ey = x - px, y - py
        d = math.hypot(ex, ey)
        return Nearest((px, py), d, s, (vtx, vty), (-vty, vtx), 0.0, math.copysign(d, ey * vtx - ex * vty))

    # -- arc-length queries -----------------------------------------------------------------------
    def _locate(self, s: float) -> tuple[int, float]:
        s = self.wrap(s)
        k = max(0, min(len(self._segs) - 1, bisect_right(self._seg_s, s) - 1))
        return k, s - self._seg_s[k]

    def point_at(self, s: float) -> tuple[float, float]:
        k, u = self._locate(s)
        x0, y0, tx, ty, ln, _ = self._segs[k]
        u = min(u, ln)
        return (x0 + u * tx, y0 + u * ty)

    def tangent_at(self, s: float) -> tuple[float, float]:
        k, u = self._locate(s)
        if u == 0.0:
            return self._vertex_tangent[k]
        if not self.closed and k == len(self._segs) - 1 and u >= self._segs[k][4]:
            return self._vertex_tangent[-1]
        return (self._segs[k][2], self._segs[k][3])

    def curvature_at(self, s: float) -> float:
        return 0.0

    def sample(self, n: int) -> np.ndarray:
        """Like :meth:`Path.sample`, but the sample nearest each vertex is moved onto it, so the
        corners are drawn sharp (when ``n`` exceeds twice the number of vertices)."""
        if n < 2:
            raise ValueError(f"sample needs n >= 2, got {n}")
        s = np.linspace(0.0, self.length, int(n))
        if n > 2 * len(self.points):
            step = self.length / (n - 1)
            for sv in self.vertex_s:
                s[int(round(sv / step))] = sv
            s.sort()
        return np.array([self.point_at(v) for v in s], dtype=float)

    def _shape_fields(self) -> dict[str, Any]:
        return {"points": [list(p) for p in self.points], "closed": self.closed}
