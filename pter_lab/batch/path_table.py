"""Every member's path as rows of arrays, for compiled per-member path queries (numba).

The numpy batch paths (:mod:`pter_lab.batch.paths`) group the members by path and answer each
group with ~30 array operations; a batch of a study holds several paths, so at a study's few
hundred members a step's path queries (the tracker's, the path laws' frame) cost numpy's
per-call overhead many times over. With the compiled kernels (the ``fast`` extra), a
:class:`PathTable` instead answers every member in one loop, with the scalar shape's own
arithmetic — the closed forms, ``wrap``, ``arc_delta`` and the progress rule are the scalar
modules' own functions (:func:`pter_lab.paths.shapes.arc_nearest`, …) compiled — so each
member's answer is the scalar ``path.nearest``'s, bit for bit (``hypot`` is CPython's:
:mod:`pter_lab.batch.pymath`).

Shapes: line, circle, arc and polyline. A batch with a spline (or without numba) keeps the
numpy groups: :func:`table` returns None for it; its users also fall back to the groups
whenever :func:`pter_lab.batch.compiled_step.set_enabled` has turned the kernels off since.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from pter_lab.batch import compiled_step, pymath
from pter_lab.paths import Arc, Circle, Line, Polyline, base, shapes

# the scalar shapes' own functions, compiled: one piece of code for both engines
_line_nearest = compiled_step.kernel(shapes.line_nearest, hypot=pymath.hypot)
_circle_nearest = compiled_step.kernel(shapes.circle_nearest, hypot=pymath.hypot)
_arc_nearest = compiled_step.kernel(shapes.arc_nearest, hypot=pymath.hypot)
_wrap_s = compiled_step.kernel(base.wrap_s)
_arc_delta_s = compiled_step.kernel(base.arc_delta_s)
_progress_step = compiled_step.kernel(base.progress_step)

NONE, LINE, CIRCLE, ARC, POLYLINE = 0, 1, 2, 3, 4
# a path's row of PathTable.shape: kind, closed, length, then the shape's numbers
_KIND, _CLOSED, _LENGTH, _A, _B, _C, _D, _E, _F, _G = range(10)
_WIDTH = 10


class PathTable:
    """The members' paths for the compiled queries.

    Attributes:
        row: (N,) int32, each member's row of ``shape`` (0: the empty row, no path).
        shape: (paths + 1, 10) float: kind, closed (0/1), length (m), then per kind —
            line: x0, y0, x1, y1, tx, ty; circle: cx, cy, r; arc: cx, cy, r, a0 (rad), sweep
            (rad); polyline: its first segment and vertex rows in ``segs`` / ``verts`` and
            their counts.
        segs: (segments, 6) float: x0, y0, tx, ty, length, s0 of every polyline segment.
        verts: (vertices, 4) float: x, y and the unit tangent of every polyline vertex.
    """

    def __init__(self, paths: Sequence[Any]) -> None:
        rows: dict[int, int] = {}
        shape = [[0.0] * _WIDTH]
        segs: list[tuple[float, ...]] = []
        verts: list[tuple[float, ...]] = []
        self.row = np.zeros(len(paths), dtype=np.int32)
        for i, p in enumerate(paths):
            if p is None:
                continue
            if id(p) not in rows:
                rows[id(p)] = len(shape)
                shape.append(_shape_row(p, segs, verts))
            self.row[i] = rows[id(p)]
        self.shape = np.array(shape, dtype=float)
        self.segs = np.array(segs, dtype=float).reshape(-1, 6)
        self.verts = np.array(verts, dtype=float).reshape(-1, 4)

    def nbytes(self) -> int:
        return self.row.nbytes + self.shape.nbytes + self.segs.nbytes + self.verts.nbytes


def supported(p: Any) -> bool:
    return p is None or isinstance(p, (Line, Circle, Arc, Polyline))


def table(paths: Sequence[Any]) -> PathTable | None:
    """The members' :class:`PathTable`, or None when the compiled kernels are off or some
    member's path is a shape they do not answer (a spline)."""
    if not compiled_step.enabled() or not all(supported(p) for p in paths):
        return None
    return PathTable(paths)


def _shape_row(p: Any, segs: list, verts: list) -> list[float]:
    head = [0.0, 1.0 if p.closed else 0.0, float(p.length)]
    if isinstance(p, Line):
        (x0, y0), (x1, y1), (tx, ty) = p.start, p.end, p._t
        body = [x0, y0, x1, y1, tx, ty]
        head[_KIND] = LINE
    elif isinstance(p, Circle):
        body = [p.center[0], p.center[1], p.radius]
        head[_KIND] = CIRCLE
    elif isinstance(p, Arc):
        body = [p.center[0], p.center[1], p.radius, p._a0, p.sweep]
        head[_KIND] = ARC
    else:
        body = [len(segs), len(p._segs), len(verts), len(p.points)]
        segs.extend(tuple(map(float, s)) for s in p._segs)
        verts.extend((float(x), float(y), float(t[0]), float(t[1])) for (x, y), t in zip(p.points, p._vertex_tangent))
        head[_KIND] = POLYLINE
    row = head + [float(v) for v in body]
    return row + [0.0] * (_WIDTH - len(row))


@compiled_step.kernel
def nearest(shape, segs, verts, r, x, y):
    """The scalar ``nearest(x, y)`` of the path in row r of ``shape``: (px, py, distance, s,
    tx, ty, curvature, signed offset); the normal is (−ty, tx)."""
    kind = int(shape[r, _KIND])
    length = shape[r, _LENGTH]
    if kind == LINE:
        return _line_nearest(shape[r, _A], shape[r, _B], shape[r, _C], shape[r, _D], shape[r, _E], shape[r, _F],
                             length, x, y)  # fmt: skip
    if kind == CIRCLE:
        return _circle_nearest(shape[r, _A], shape[r, _B], shape[r, _C], length, x, y)
    if kind == ARC:
        return _arc_nearest(shape[r, _A], shape[r, _B], shape[r, _C], shape[r, _D], shape[r, _E], x, y)
    # polyline: the first nearest segment (the scalar's strict <)
    s_first, nseg, v_first, nv = int(shape[r, _A]), int(shape[r, _B]), int(shape[r, _C]), int(shape[r, _D])
    best, k, u = math.inf, s_first, 0.0
    for j in range(s_first, s_first + nseg):
        ux, uy = x - segs[j, 0], y - segs[j, 1]
        uj = ux * segs[j, 2] + uy * segs[j, 3]
        uj = 0.0 if uj < 0.0 else (segs[j, 4] if uj > segs[j, 4] else uj)
        ex, ey = ux - uj * segs[j, 2], uy - uj * segs[j, 3]
        d2 = ex * ex + ey * ey
        if d2 < best:
            best, k, u = d2, j, uj
    x0, y0, tx, ty, ln, s0 = segs[k, 0], segs[k, 1], segs[k, 2], segs[k, 3], segs[k, 4], segs[k, 5]
    if 0.0 < u < ln:  # interior of a segment: perpendicular distance
        v = (y - y0) * tx - (x - x0) * ty
        d = abs(v)
        return x0 + u * tx, y0 + u * ty, d, s0 + u, tx, ty, 0.0, math.copysign(d, v)
    vertex = v_first + ((k - s_first) if u <= 0.0 else (k - s_first + 1) % nv)
    px, py, vtx, vty = verts[vertex, 0], verts[vertex, 1], verts[vertex, 2], verts[vertex, 3]
    s = s0 if u <= 0.0 else s0 + ln
    if shape[r, _CLOSED] != 0.0 and s >= length:
        s = 0.0
    ex, ey = x - px, y - py
    d = pymath.hypot(ex, ey)
    return px, py, d, s, vtx, vty, 0.0, math.copysign(d, ey * vtx - ex * vty)


@compiled_step.kernel
def arc_delta(shape, r, s_from, s_to):
    """The scalar ``Path.arc_delta`` of row r's path (m): the shorter way round when closed."""
    return _arc_delta_s(s_from, s_to, shape[r, _LENGTH], shape[r, _CLOSED] != 0.0)


@compiled_step.kernel
def frame(shape, segs, verts, rows, x, y, hint, o_point, o_d, o_s, o_t, o_n, o_c, o_off, o_hint):
    """Every member's nearest point (the fields of ``BatchNearest`` into the ``o_*`` arrays,
    NaN for a member without a path) and its next hint ``o_hint`` (its new s, or ``hint``
    kept where it has no path)."""
    nan = math.nan
    for i in range(len(x)):
        r = rows[i]
        if r == 0:
            o_point[i, 0] = o_point[i, 1] = o_d[i] = o_s[i] = nan
            o_t[i, 0] = o_t[i, 1] = o_n[i, 0] = o_n[i, 1] = o_c[i] = o_off[i] = nan
            o_hint[i] = hint[i]
            continue
        px, py, d, s, tx, ty, c, off = nearest(shape, segs, verts, r, x[i], y[i])
        o_point[i, 0], o_point[i, 1], o_d[i], o_s[i] = px, py, d, s
        o_t[i, 0], o_t[i, 1], o_n[i, 0], o_n[i, 1] = tx, ty, -ty, tx
        o_c[i], o_off[i], o_hint[i] = c, off, s


@compiled_step.kernel
def track(shape, segs, verts, rows, x, y, hint, last, progress, count, err_sq, err_max, err):
    """The tracker's step (``BatchTracker.path``) for every member with a path: its nearest
    point to the handle (x, y), the progress step from the last one (the scalar
    ``progress_step``), and its error books; ``err`` NaN where a member has no path."""
    for i in range(len(x)):
        r = rows[i]
        if r == 0:
            err[i] = math.nan
            continue
        xi, yi = x[i], y[i]
        px, py, d, s, tx, ty, _, _ = nearest(shape, segs, verts, r, xi, yi)
        h = hint[i]
        step = 0.0
        if h == h:  # a nearest point before this one
            chord = pymath.hypot(px - last[i, 0], py - last[i, 1])
            step = _progress_step(arc_delta(shape, r, h, s), chord, (last[i, 2], last[i, 3]), xi - last[i, 4],
                                  yi - last[i, 5])  # fmt: skip
        progress[i] += step
        hint[i] = s
        last[i, 0], last[i, 1], last[i, 2], last[i, 3], last[i, 4], last[i, 5] = px, py, tx, ty, xi, yi
        err[i] = d
        count[i] += 1
        err_sq[i] += d * d
        top = err_max[i]
        err_max[i] = d if (d > top or d != d) else top  # np.maximum: NaN wins


@compiled_step.kernel
def wrap(shape, r, s):
    """The scalar ``Path.wrap`` of row r's path: into [0, length) when closed, else clamped."""
    return _wrap_s(s, shape[r, _LENGTH], shape[r, _CLOSED] != 0.0)


@compiled_step.kernel
def _locate(shape, segs, r, s):
    """The scalar polyline's ``_locate``: (segment row, arc length into it) of s."""
    s = wrap(shape, r, s)
    first, nseg = int(shape[r, _A]), int(shape[r, _B])
    lo, hi = 0, nseg  # bisect_right over the segments' s0
    while lo < hi:
        mid = (lo + hi) // 2
        if s < segs[first + mid, 5]:
            hi = mid
        else:
            lo = mid + 1
    k = max(0, min(nseg - 1, lo - 1))
    return first + k, s - segs[first + k, 5]


@compiled_step.kernel
def point_tangent(shape, segs, verts, r, s):
    """The scalar ``point_at(s)`` and ``tangent_at(s)`` of row r's path: (x, y, tx, ty)."""
    kind = int(shape[r, _KIND])
    if kind == LINE:
        w = wrap(shape, r, s)
        tx, ty = shape[r, _E], shape[r, _F]
        return shape[r, _A] + w * tx, shape[r, _B] + w * ty, tx, ty
    if kind == CIRCLE or kind == ARC:
        rad = shape[r, _C]
        a = wrap(shape, r, s) / rad
        if kind == ARC:
            a = shape[r, _D] + a
        ca, sa = math.cos(a), math.sin(a)
        return shape[r, _A] + rad * ca, shape[r, _B] + rad * sa, -sa, ca
    k, u = _locate(shape, segs, r, s)
    ln = segs[k, 4]
    um = u if u < ln else ln
    px, py = segs[k, 0] + um * segs[k, 2], segs[k, 1] + um * segs[k, 3]
    first, nseg, v_first, nv = int(shape[r, _A]), int(shape[r, _B]), int(shape[r, _C]), int(shape[r, _D])
    if u == 0.0:
        vertex = v_first + (k - first)
    elif shape[r, _CLOSED] == 0.0 and k == first + nseg - 1 and u >= ln:
        vertex = v_first + nv - 1
    else:
        return px, py, segs[k, 2], segs[k, 3]
    return px, py, verts[vertex, 2], verts[vertex, 3]


@compiled_step.kernel
def nearest_s_members(shape, segs, verts, rows, x, y, out):
    """Each member's scalar ``nearest(x, y).s`` into ``out`` (every member has a path)."""
    for i in range(len(x)):
        out[i] = nearest(shape, segs, verts, rows[i], x[i], y[i])[3]


@compiled_step.kernel
def arc_delta_members(shape, rows, a, b, out):
    """Each member's scalar ``arc_delta(a, b)`` into ``out``."""
    for i in range(len(a)):
        out[i] = arc_delta(shape, rows[i], a[i], b[i])


@compiled_step.kernel
def point_tangent_members(shape, segs, verts, rows, s, px, py, tx, ty):
    """Each member's scalar ``point_at(s)`` into (px, py) and ``tangent_at(s)`` into (tx, ty)."""
    for i in range(len(s)):
        px[i], py[i], tx[i], ty[i] = point_tangent(shape, segs, verts, rows[i], s[i])
