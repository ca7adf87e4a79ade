"""Pure geometry and colour helpers for the scene (numpy only, no viser): testable alone.

Every function returns arrays in the layouts viser takes: line segments as ``(N, 2, 3)``
float32 (start and end point of each segment, z = 0 plane), colours as ``(N, 2, 3)`` uint8.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Z = 0.0
"""Height of the drawing plane (m)."""


def segments_from_polyline(points: np.ndarray, z: float = Z) -> np.ndarray:
    """Consecutive points (M, 2) → M−1 segments (M−1, 2, 3)."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
        raise ValueError(f"points must have shape (M >= 2, 2), got {p.shape}")
    seg = np.empty((len(p) - 1, 2, 3), dtype=np.float32)
    seg[:, 0, :2] = p[:-1]
    seg[:, 1, :2] = p[1:]
    seg[:, :, 2] = z
    return seg


def circle_points(center: Sequence[float], radius: float, n: int = 48) -> np.ndarray:
    """A closed polygon of ``n`` sides: (n+1, 2), the last point repeating the first."""
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    return np.stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)], axis=1)


def arc_points(radius: float, start: float, span: float, n: int = 24) -> np.ndarray:
    """An arc about the origin from angle ``start`` over ``span`` (rad, signed): (n+1, 2)."""
    a = start + np.linspace(0.0, span, n + 1)
    return np.stack([radius * np.cos(a), radius * np.sin(a)], axis=1)


def torque_arc(radius: float, at_angle: float, torque: float, scale: float, *, n: int = 24,
               head: float = 0.012, max_span: float = 0.75 * math.pi) -> np.ndarray:  # fmt: skip
    """An arc arrow about the base showing a joint torque: ``n`` arc segments + 2 head segments.

    The arc starts at the link's angle ``at_angle`` and turns counter-clockwise for a positive
    torque; its span is ``torque / scale`` of ``max_span`` (clipped). A zero torque gives
    degenerate segments (the shape stays (n+2, 2, 3)).
    """
    span = max(-1.0, min(1.0, torque / scale)) * max_span if scale > 0 else 0.0
    arc = arc_points(radius, at_angle, span, n)
    seg = np.empty((n + 2, 2, 3), dtype=np.float32)
    seg[:n] = segments_from_polyline(arc)
    tip = arc[-1]
    end = at_angle + span
    tangent = np.array([-math.sin(end), math.cos(end)]) * (1.0 if span >= 0 else -1.0)
    radial = np.array([math.cos(end), math.sin(end)])
    h = head * min(1.0, abs(span) / 0.3)
    back = tip - tangent * h
    for i, side in enumerate((1.0, -1.0)):
        seg[n + i, 0, :2] = tip
        seg[n + i, 1, :2] = back + radial * (0.5 * h * side)
    seg[n:, :, 2] = Z
    return seg


def linkage(l1: float, l2: float, theta1: float, theta2: float, link2_length: float) -> dict[str, np.ndarray]:
    """The parallelogram five-bar at (θ1, θ2), points (2,) in m.

    Base O; link 1 from O to the elbow E = l1·u(θ1); link 2 from O at θ2, short
    (``link2_length``), to P; the coupler from P parallel to link 1 to Q = P + l1·u(θ1), a
    point of the forearm; the forearm from E (parallel to link 2) through Q to the handle
    H = E + l2·u(θ2).
    """
    u1 = np.array([math.cos(theta1), math.sin(theta1)])
    u2 = np.array([math.cos(theta2), math.sin(theta2)])
    o = np.zeros(2)
    e = l1 * u1
    p = link2_length * u2
    q = p + l1 * u1
    h = e + l2 * u2
    return {"base": o, "elbow": e, "link2_end": p, "coupler_end": q, "handle": h}


def linkage_segments(points: dict[str, np.ndarray]) -> np.ndarray:
    """Four bars as segments (4, 2, 3): link 1, link 2, coupler, forearm."""
    o, e, p, q, h = (points[k] for k in ("base", "elbow", "link2_end", "coupler_end", "handle"))
    seg = np.zeros((4, 2, 3), dtype=np.float32)
    for i, (a, b) in enumerate(((o, e), (o, p), (p, q), (e, h))):
        seg[i, 0, :2] = a
        seg[i, 1, :2] = b
    return seg


def _clip(poly: list[tuple[float, float]], a: float, b: float, c: float) -> list[tuple[float, float]]:
    """Sutherland–Hodgman: keep the part of a convex polygon where a·x + b·y ≥ c."""
    out: list[tuple[float, float]] = []
    n = len(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        fp, fq = a * p[0] + b * p[1] - c, a * q[0] + b * q[1] - c
        if fp >= 0:
            out.append(p)
        if (fp >= 0) != (fq >= 0):
            t = fp / (fp - fq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return out


def joint_polygon(limits) -> list[tuple[float, float]]:
    """The joint-space workspace {θ1, θ2, θ2 − θ1 within limits}: a convex polygon (rad)."""
    (a0, a1), (b0, b1), (e0, e1) = limits.theta1, limits.theta2, limits.elbow
    poly = [(a0, b0), (a1, b0), (a1, b1), (a0, b1)]
    poly = _clip(poly, -1.0, 1.0, e0)  # θ2 − θ1 ≥ e0
    poly = _clip(poly, 1.0, -1.0, -e1)  # θ2 − θ1 ≤ e1
    return poly


def workspace_outline(device, step: float = math.radians(1.0)) -> list[np.ndarray]:
    """The outline of the handle's reachable region, as closed polylines (M, 2) in m.

    With joint limits that keep the links from aligning, forward kinematics maps the convex
    joint polygon one-to-one onto the workspace, so the outline is the image of the
    polygon's edges (sampled every ``step`` rad). Without limits: the two circles
    r = |l1 − l2| and r = l1 + l2.
    """
    lim = device.limits
    if lim is None:
        out = [circle_points((0.0, 0.0), device.l1 + device.l2, 180)]
        if abs(device.l1 - device.l2) > 1e-9:
            out.append(circle_points((0.0, 0.0), abs(device.l1 - device.l2), 90))
        return out
    poly = joint_polygon(lim)
    if len(poly) < 3:
        return []
    pts: list[tuple[float, float]] = []
    for i in range(len(poly)):
        (a0, b0), (a1, b1) = poly[i], poly[(i + 1) % len(poly)]
        n = max(2, math.ceil(math.hypot(a1 - a0, b1 - b0) / step))
        for t in np.linspace(0.0, 1.0, n, endpoint=False):
            pts.append(device.handle(a0 + t * (a1 - a0), b0 + t * (b1 - b0)))
    pts.append(pts[0])
    return [np.asarray(pts, dtype=np.float64)]


def lerp_colors(a: Sequence[int], b: Sequence[int], n: int, gamma: float = 1.0) -> np.ndarray:
    """``n`` colours from ``a`` (first) to ``b`` (last), (n, 3) uint8."""
    t = np.linspace(0.0, 1.0, n)[:, None] ** gamma
    return np.round(np.asarray(a, float) * (1 - t) + np.asarray(b, float) * t).astype(np.uint8)


def fading_colors(n_segments: int, new: Sequence[int], old: Sequence[int]) -> np.ndarray:
    """Per-vertex colours of a trace (n, 2, 3): oldest segment ``old``, newest ``new``."""
    c = lerp_colors(old, new, n_segments + 1, gamma=1.6)
    out = np.empty((n_segments, 2, 3), dtype=np.uint8)
    out[:, 0] = c[:-1]
    out[:, 1] = c[1:]
    return out


# activation colour ramp: off (grey) → yellow → orange → red at full capacity
_RAMP = np.array([[190, 190, 190], [250, 215, 60], [245, 130, 30], [215, 30, 30]], dtype=float)


def activation_color(fraction: float) -> tuple[int, int, int]:
    """Colour of an actuator at capacity / max = ``fraction`` (clipped to [0, 1])."""
    f = 0.0 if not fraction == fraction else min(1.0, max(0.0, fraction))
    x = f * (len(_RAMP) - 1)
    i = min(int(x), len(_RAMP) - 2)
    t = x - i
    c = _RAMP[i] * (1 - t) + _RAMP[i + 1] * t
    return (int(round(c[0])), int(round(c[1])), int(round(c[2])))


class Ring:
    """A fixed-size ring buffer of 2-D points, read oldest → newest."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._buf = np.zeros((size, 2), dtype=np.float64)
        self._i = 0
        self._n = 0

    def clear(self) -> None:
        self._i = 0
        self._n = 0

    def push(self, x: float, y: float) -> None:
        self._buf[self._i] = (x, y)
        self._i = (self._i + 1) % self.size
        self._n = min(self._n + 1, self.size)

    def __len__(self) -> int:
        return self._n

    def ordered(self) -> np.ndarray:
        """All ``size`` slots oldest → newest; missing old ones repeat the oldest point."""
        if self._n == 0:
            return np.zeros((self.size, 2))
        if self._n < self.size:
            out = np.empty((self.size, 2))
            out[: self.size - self._n] = self._buf[0]
            out[self.size - self._n :] = self._buf[: self._n]
            return out
        return np.roll(self._buf, -self._i, axis=0)


def ray_to_plane(origin: Sequence[float], direction: Sequence[float], z: float = Z) -> tuple[float, float] | None:
    """Where a camera ray meets the plane z = ``z`` (None when parallel or behind)."""
    oz, dz = float(origin[2]), float(direction[2])
    if abs(dz) < 1e-12:
        return None
    t = (z - oz) / dz
    if t < 0:
        return None
    return (float(origin[0]) + t * float(direction[0]), float(origin[1]) + t * float(direction[1]))
