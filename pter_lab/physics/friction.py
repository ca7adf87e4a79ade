"""The exact maximal-dissipation friction step (DESIGN.md §3), with joint stops.

Per step, with M the (2, 2) inertia used for the step, ``v*`` the velocity the external
impulses alone would give, and w_i = h·c_i the impulse capacities (N·m·s) of the four
actuators, the step velocity v⁺ is

    v⁺ = argmin_v  ½ (v − v*)ᵀ M (v − v*) + Σ_i w_i |a_iᵀ v|     s.t.  n_jᵀ v ≥ b_j

(the primal form; its dual is the design's "M-nearest point of the zonogon" problem, with the
joint-stop impulses μ_j ≥ 0 as extra one-sided variables). The primal is a strictly convex
problem in two variables whose non-smooth lines a_iᵀv = 0 all pass through the origin, so it
is solved *exactly* by enumeration: the minimiser lies in the relative interior of one face
of the arrangement (a sector, a ray, the origin, or a piece of a stop line), it is the
stationary point of that face's smooth quadratic, and among the feasible stationary points
the one of least objective is it. Then the impulses λ (and μ) are recovered from
M(v⁺ − v*) = Aλ + Nμ: slipping actuators give λ_i = −w_i·sign(s_i); the stuck ones and the
active stops share the rest by the least-norm split.

Everything is plain Python floats: at this size numpy's per-call cost dominates.
"""

from __future__ import annotations

import math
from typing import NamedTuple

# Slip directions a_i (brake1, brake2, clutch_direct, clutch_inverting): DESIGN.md §3.
A_COLS: tuple[tuple[float, float], ...] = ((1.0, 0.0), (0.0, 1.0), (1.0, -1.0), (1.0, 1.0))
# Directions of the eight rays of the lines a_iᵀv = 0, counter-clockwise, unnormalised so
# that a point t·d lies *exactly* on its line in floating point.
_RAYS: tuple[tuple[float, float], ...] = (
    (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (-1.0, 1.0), (-1.0, 0.0), (-1.0, -1.0), (0.0, -1.0), (1.0, -1.0),
)  # fmt: skip


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _signs(d1: float, d2: float) -> tuple[float, float, float, float]:
    return (_sign(d1), _sign(d2), _sign(d1 - d2), _sign(d1 + d2))


# Sign patterns of the eight open sectors (between ray k and ray k+1) and of the rays.
_SECTOR_SIGNS = tuple(
    _signs(_RAYS[k][0] + _RAYS[(k + 1) % 8][0], _RAYS[k][1] + _RAYS[(k + 1) % 8][1]) for k in range(8)
)
_RAY_SIGNS = tuple(_signs(*d) for d in _RAYS)
# the actuator whose slip line a_iᵀv = 0 contains each ray
_RAY_LINE = tuple(next(i for i, (a1, a2) in enumerate(A_COLS) if a1 * d[0] + a2 * d[1] == 0.0) for d in _RAYS)
# normals of the four generators a_i (facet normals of the zonogon Σ w_i [−1, 1] a_i)
_NORMALS = tuple((-a2, a1) for a1, a2 in A_COLS)
# sector k spans polar angles [k·45°, (k+1)·45°); faces are tried outward from v*'s sector,
# each sector together with the ray at its start and, next, the ray at its end
_EIGHTHS = 4.0 / math.pi
_ORDER = tuple(
    (h, (h + 1) % 8, (h - 1) % 8, (h + 2) % 8, (h - 2) % 8, (h + 3) % 8, (h - 3) % 8, (h + 4) % 8) for h in range(8)
)


class Stop(NamedTuple):
    """A one-sided velocity constraint n·v ≥ b of a joint stop (n a unit-free normal, b in rad/s)."""

    n1: float
    n2: float
    b: float


class FrictionResult(NamedTuple):
    """Solution of one friction step.

    Attributes:
        v: step velocity v⁺ (rad/s), shape (2,).
        impulse: actuator impulses λ_i = h·t_i (N·m·s), shape (4,).
        stop_impulse: impulses μ_j ≥ 0 of the stops passed in, same order (N·m·s).
        stuck: per actuator, True when its slip a_iᵀv⁺ is zero (to solver precision).
    """

    v: tuple[float, float]
    impulse: tuple[float, float, float, float]
    stop_impulse: tuple[float, ...]
    stuck: tuple[bool, bool, bool, bool]


def _objective(m11, m12, m22, vs1, vs2, w, v1, v2) -> float:
    d1, d2 = v1 - vs1, v2 - vs2
    q = 0.5 * (m11 * d1 * d1 + 2.0 * m12 * d1 * d2 + m22 * d2 * d2)
    return q + w[0] * abs(v1) + w[1] * abs(v2) + w[2] * abs(v1 - v2) + w[3] * abs(v1 + v2)


def _fast_optimum(m11, m12, m22, vs1, vs2, w):
    """The optimum without stops, recognised by its optimality conditions, or None.

    A sector candidate strictly inside its sector, a ray candidate whose kink subgradient is
    within its capacity, or the origin when M v* lies in the zonogon Σ w_i [−1, 1] a_i: each
    is the global optimum by convexity. Faces are tried outward from the sector of v*, where
    the optimum usually is. None (rare, near ties) leaves it to the full enumeration.
    """
    det = m11 * m22 - m12 * m12
    i11, i12, i22 = m22 / det, -m12 / det, m11 / det
    w0, w1, w2, w3 = w
    mv1 = m11 * vs1 + m12 * vs2
    mv2 = m12 * vs1 + m22 * vs2
    home = int(math.atan2(vs2, vs1) * _EIGHTHS) % 8
    for k in _ORDER[home]:
        s0, s1, s2, s3 = _SECTOR_SIGNS[k]
        g1 = w0 * s0 + w2 * s2 + w3 * s3
        g2 = w1 * s1 - w2 * s2 + w3 * s3
        v1 = vs1 - (i11 * g1 + i12 * g2)
        v2 = vs2 - (i12 * g1 + i22 * g2)
        if s0 * v1 > 0.0 and s1 * v2 > 0.0 and s2 * (v1 - v2) > 0.0 and s3 * (v1 + v2) > 0.0:
            return (v1, v2)
        # the ray at the sector's start (ray k): its candidate, if the kink absorbs the rest
        d1, d2 = _RAYS[k]
        s0, s1, s2, s3 = _RAY_SIGNS[k]
        lin = w0 * s0 * d1 + w1 * s1 * d2 + w2 * s2 * (d1 - d2) + w3 * s3 * (d1 + d2)
        dmd = m11 * d1 * d1 + 2.0 * m12 * d1 * d2 + m22 * d2 * d2
        t = (d1 * mv1 + d2 * mv2 - lin) / dmd
        if t > 0.0:
            v1, v2 = t * d1, t * d2
            g1 = m11 * v1 + m12 * v2 - mv1 + w0 * s0 + w2 * s2 + w3 * s3
            g2 = m12 * v1 + m22 * v2 - mv2 + w1 * s1 - w2 * s2 + w3 * s3
            i = _RAY_LINE[k]
            a1, a2 = A_COLS[i]
            if abs(a1 * g1 + a2 * g2) <= w[i] * (a1 * a1 + a2 * a2):
                return (v1, v2)
    # origin: M v* in the zonogon, tested on the normals of all four generators
    for n1, n2 in _NORMALS:
        if abs(n1 * mv1 + n2 * mv2) > w0 * abs(n1) + w1 * abs(n2) + w2 * abs(n1 - n2) + w3 * abs(n1 + n2):
            return None
    return (0.0, 0.0)


def _free_candidates(m11, m12, m22, vs1, vs2, w):
    """Stationary points of the sector, ray and origin faces that lie in their face."""
    det = m11 * m22 - m12 * m12
    i11, i12, i22 = m22 / det, -m12 / det, m11 / det
    out = [(0.0, 0.0)]
    w0, w1, w2, w3 = w
    for s0, s1, s2, s3 in _SECTOR_SIGNS:
        g1 = w0 * s0 + w2 * s2 + w3 * s3
        g2 = w1 * s1 - w2 * s2 + w3 * s3
        v1 = vs1 - (i11 * g1 + i12 * g2)
        v2 = vs2 - (i12 * g1 + i22 * g2)
        if s0 * v1 >= 0.0 and s1 * v2 >= 0.0 and s2 * (v1 - v2) >= 0.0 and s3 * (v1 + v2) >= 0.0:
            out.append((v1, v2))
    mv1 = m11 * vs1 + m12 * vs2
    mv2 = m12 * vs1 + m22 * vs2
    for (d1, d2), (s0, s1, s2, s3) in zip(_RAYS, _RAY_SIGNS):
        dmd = m11 * d1 * d1 + 2.0 * m12 * d1 * d2 + m22 * d2 * d2
        lin = w0 * s0 * d1 + w1 * s1 * d2 + w2 * s2 * (d1 - d2) + w3 * s3 * (d1 + d2)
        t = (d1 * mv1 + d2 * mv2 - lin) / dmd
        if t > 0.0:
            out.append((t * d1, t * d2))
    return out


def _stop_line_candidates(m11, m12, m22, vs1, vs2, w, stops):
    """Stationary points on pieces of stop lines, the lines' crossings with the slip lines,
    and the crossings of pairs of stop lines."""
    out = []
    for st in stops:
        nn = st.n1 * st.n1 + st.n2 * st.n2
        p1, p2 = st.b * st.n1 / nn, st.b * st.n2 / nn
        e1, e2 = -st.n2, st.n1
        breaks = []
        for a1, a2 in A_COLS:
            ae = a1 * e1 + a2 * e2
            if ae != 0.0:
                breaks.append(-(a1 * p1 + a2 * p2) / ae)
        breaks.sort()
        for t in breaks:
            out.append((p1 + t * e1, p2 + t * e2))
        # one probe parameter inside every interval between breakpoints, ends included
        probes = [breaks[0] - 1.0] + [0.5 * (x + y) for x, y in zip(breaks, breaks[1:])] + [breaks[-1] + 1.0]
        lows = [-math.inf] + breaks
        highs = breaks + [math.inf]
        eme = m11 * e1 * e1 + 2.0 * m12 * e1 * e2 + m22 * e2 * e2
        d1, d2 = p1 - vs1, p2 - vs2
        emd = e1 * (m11 * d1 + m12 * d2) + e2 * (m12 * d1 + m22 * d2)
        for tp, lo, hi in zip(probes, lows, highs):
            s = _signs(p1 + tp * e1, p2 + tp * e2)
            lin = sum(wi * si * (a1 * e1 + a2 * e2) for wi, si, (a1, a2) in zip(w, s, A_COLS))
            t = -(emd + lin) / eme
            if lo <= t <= hi:
                out.append((p1 + t * e1, p2 + t * e2))
    for j in range(len(stops)):
        for k in range(j + 1, len(stops)):
            a, b = stops[j], stops[k]
            det = a.n1 * b.n2 - a.n2 * b.n1
            if det != 0.0:
                out.append(((a.b * b.n2 - a.n2 * b.b) / det, (a.n1 * b.b - a.b * b.n1) / det))
    return out


def _feasible(v1, v2, stops, tol) -> bool:
    return all(st.n1 * v1 + st.n2 * v2 >= st.b - tol * (1.0 + abs(st.b)) for st in stops)


def solve_velocity(
    m11: float, m12: float, m22: float, vs1: float, vs2: float, w: tuple[float, ...], stops: tuple[Stop, ...] = ()
) -> tuple[float, float]:
    """The exact minimiser v⁺ of the primal problem (see the module docstring).

    Args:
        m11, m12, m22: entries of the symmetric positive-definite inertia used in the step (kg·m²).
        vs1, vs2: v*, the velocity after the external impulses (rad/s).
        w: the four impulse capacities h·c_i ≥ 0 (N·m·s).
        stops: the one-sided velocity constraints to respect.
    """
    if not stops:
        fast = _fast_optimum(m11, m12, m22, vs1, vs2, w)
        if fast is not None:
            return fast
    cands = _free_candidates(m11, m12, m22, vs1, vs2, w)
    if stops:
        tol = 1e-12
        cands = [c for c in cands if _feasible(c[0], c[1], stops, tol)]
        cands += [c for c in _stop_line_candidates(m11, m12, m22, vs1, vs2, w, stops) if _feasible(*c, stops, tol)]
        if not cands:  # contradictory stops (only from round-off at a corner): stay put
            return (0.0, 0.0)
    best = cands[0]
    fbest = _objective(m11, m12, m22, vs1, vs2, w, *best)
    for c in cands[1:]:
        f = _objective(m11, m12, m22, vs1, vs2, w, *c)
        if f < fbest:
            best, fbest = c, f
    return best


def _least_norm_split(cols, lo, hi, r1, r2):
    """Least-norm z with Σ z_k·cols_k = r and lo ≤ z ≤ hi (cols: 2-vectors).

    Solved on the dual: z = clip(Gᵀy), G·clip(Gᵀy) = r, by a semismooth Newton method with an
    exact line search on the (convex, piecewise-quadratic) dual function. Exact once the
    clipping pattern is right; when r is unreachable by round-off, returns the nearest.
    """
    n = len(cols)
    if n == 0:
        return []
    if n == 1:  # one stuck actuator (slipping along its line) or one stop
        c1, c2 = cols[0]
        return [min(max((c1 * r1 + c2 * r2) / (c1 * c1 + c2 * c2), lo[0]), hi[0])]
    # the unconstrained least-norm split Gᵀ(GGᵀ)⁻¹r, when it respects the bounds
    g11 = g12 = g22 = 0.0
    for c1, c2 in cols:
        g11 += c1 * c1
        g12 += c1 * c2
        g22 += c2 * c2
    det = g11 * g22 - g12 * g12
    if det > 1e-12 * (g11 + g22) ** 2:
        y1 = (g22 * r1 - g12 * r2) / det
        y2 = (-g12 * r1 + g11 * r2) / det
        z = [c1 * y1 + c2 * y2 for c1, c2 in cols]
        if all(lo[k] <= z[k] <= hi[k] for k in range(n)):
            return z
    y1 = y2 = 0.0

    def z_of(y1, y2):
        return [min(max(c1 * y1 + c2 * y2, lo[k]), hi[k]) for k, (c1, c2) in enumerate(cols)]

    scale = 1.0 + abs(r1) + abs(r2)
    for _ in range(60):
        z = z_of(y1, y2)
        f1 = sum(zk * c[0] for zk, c in zip(z, cols)) - r1
        f2 = sum(zk * c[1] for zk, c in zip(z, cols)) - r2
        if abs(f1) + abs(f2) <= 1e-14 * scale:
            return z
        h11 = h12 = h22 = 0.0
        for k, (c1, c2) in enumerate(cols):
            s = c1 * y1 + c2 * y2
            if lo[k] < s < hi[k] or (s == lo[k] and f1 * c1 + f2 * c2 > 0) or (s == hi[k] and f1 * c1 + f2 * c2 < 0):
                h11 += c1 * c1
                h12 += c1 * c2
                h22 += c2 * c2
        tr = h11 + h22
        det = h11 * h22 - h12 * h12
        if tr == 0.0:  # nothing free yet: steepest descent on the dual
            d1, d2 = -f1, -f2
        elif det > 1e-10 * tr * tr:
            d1 = -(h22 * f1 - h12 * f2) / det
            d2 = -(-h12 * f1 + h11 * f2) / det
        else:  # rank one: Newton within the range of H only (a pseudo-inverse step)
            u1, u2 = (h11, h12) if h11 >= h22 else (h12, h22)
            nu = math.hypot(u1, u2)
            u1, u2 = u1 / nu, u2 / nu
            fu = u1 * f1 + u2 * f2
            k = fu / tr
            # the part of F outside H's range sees no curvature here: steepest descent on it
            n1, n2 = f1 - fu * u1, f2 - fu * u2
            d1, d2 = -k * u1 - n1, -k * u2 - n2
        step = _exact_line_search(cols, lo, hi, r1, r2, y1, y2, d1, d2)
        y1 += step * d1
        y2 += step * d2
    return z_of(y1, y2)


def _exact_line_search(cols, lo, hi, r1, r2, y1, y2, d1, d2) -> float:
    """Exact minimiser t ≥ 0 of the dual along y + t·d.

    The derivative φ'(t) = Σ_k e_k·clip(s_k + t·e_k) − rᵀd (e_k = c_kᵀd) is piecewise linear
    and non-decreasing; walk its breakpoints to the root.
    """
    s = [c1 * y1 + c2 * y2 for c1, c2 in cols]
    e = [c1 * d1 + c2 * d2 for c1, c2 in cols]
    rd = r1 * d1 + r2 * d2
    breaks = sorted(
        t
        for sk, ek, lk, hk in zip(s, e, lo, hi)
        if ek != 0.0
        for t in ((lk - sk) / ek, (hk - sk) / ek)
        if 0.0 < t < math.inf
    )
    t0 = 0.0
    for t1 in breaks + [math.inf]:
        tm = t0 + 1.0 if t1 == math.inf else 0.5 * (t0 + t1)
        alpha = -rd  # φ'(t) = alpha + beta·t on (t0, t1)
        beta = 0.0
        for sk, ek, lk, hk in zip(s, e, lo, hi):
            x = sk + tm * ek
            if x <= lk:
                alpha += ek * lk
            elif x >= hk:
                alpha += ek * hk
            else:
                alpha += ek * sk
                beta += ek * ek
        if beta > 0.0:
            root = -alpha / beta
            if root <= t1:
                return max(root, t0)
        elif alpha >= 0.0:
            return t0
        t0 = t1
    return t0 if t0 < math.inf else 1.0


def _velocity_with_stops(m11, m12, m22, vs1, vs2, w, stops):
    """v⁺ with the stops by an outer active set: solve with the stops found violated so far,
    add any the answer violates, repeat (a convex optimum does not move when a constraint it
    satisfies is added). Returns (v1, v2, the stops that were imposed)."""
    considered: list[Stop] = []
    for _ in range(len(stops) + 1):
        v1, v2 = solve_velocity(m11, m12, m22, vs1, vs2, w, tuple(considered))
        viol = [st for st in stops if st not in considered and st.n1 * v1 + st.n2 * v2 < st.b - 1e-12 * (1 + abs(st.b))]
        if not viol:
            break
        considered += viol
    return v1, v2, considered


def step_velocity(m11, m12, m22, vs1, vs2, w, stops=()) -> tuple[float, float]:
    """Only the step velocity v⁺ of :func:`solve` (for fixed-point passes that need no impulses)."""
    v1, v2, _ = _velocity_with_stops(m11, m12, m22, vs1, vs2, w, stops)
    return v1, v2


def solve(
    m11: float,
    m12: float,
    m22: float,
    vs1: float,
    vs2: float,
    w: tuple[float, float, float, float],
    stops: tuple[Stop, ...] = (),
) -> FrictionResult:
    """Solve one friction step exactly: velocity, actuator and stop impulses."""
    v1, v2, considered = _velocity_with_stops(m11, m12, m22, vs1, vs2, w, stops)
    # recover impulses: r = M (v⁺ − v*) = A λ + N μ
    d1, d2 = v1 - vs1, v2 - vs2
    r1 = m11 * d1 + m12 * d2
    r2 = m12 * d1 + m22 * d2
    tol = 1e-11 * (1.0 + abs(vs1) + abs(vs2))
    at_rest = v1 == 0.0 and v2 == 0.0
    lam = [0.0, 0.0, 0.0, 0.0]
    stuck = [False, False, False, False]
    cols: list[tuple[float, float]] = []
    lo: list[float] = []
    hi: list[float] = []
    where: list[int] = []  # 0..3: an actuator, 4 + j: stop j
    for i, s in enumerate((v1, v2, v1 - v2, v1 + v2)):
        wi = w[i]
        if at_rest or -tol <= s <= tol:
            stuck[i] = True
            if wi > 0.0:
                cols.append(A_COLS[i])
                lo.append(-wi)
                hi.append(wi)
                where.append(i)
        elif wi > 0.0:
            li = -wi if s > 0.0 else wi
            lam[i] = li
            r1 -= li * A_COLS[i][0]
            r2 -= li * A_COLS[i][1]
    mu = [0.0] * len(stops)
    if considered:
        vmag = abs(v1) + abs(v2)
        for j, st in enumerate(stops):
            if st in considered and abs(st.n1 * v1 + st.n2 * v2 - st.b) <= 1e-10 * (1.0 + abs(st.b) + vmag):
                cols.append((st.n1, st.n2))
                lo.append(0.0)
                hi.append(math.inf)
                where.append(4 + j)
    if cols:
        for zk, idx in zip(_least_norm_split(cols, lo, hi, r1, r2), where):
            if idx < 4:
                lam[idx] = zk
            else:
                mu[idx - 4] = zk
    return FrictionResult(
        (v1, v2), (lam[0], lam[1], lam[2], lam[3]), tuple(mu), (stuck[0], stuck[1], stuck[2], stuck[3])
    )
