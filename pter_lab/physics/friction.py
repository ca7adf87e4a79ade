"""The exact maximal-dissipation friction step of the four passive actuators, with joint stops.

Per step, with M the (2, 2) inertia used for the step, ``v*`` the velocity the external
impulses alone would give, and w_i = h·c_i the impulse capacities (N·m·s) of the four
actuators, the step velocity v⁺ is

    v⁺ = argmin_v  ½ (v − v*)ᵀ M (v − v*) + Σ_i w_i |a_iᵀ v|     s.t.  n_jᵀ v ≥ b_j

(the primal form; its dual is the M-nearest point to the origin of the zonogon
{v* + M⁻¹Aλ : |λ_i| ≤ w_i}, with the joint-stop impulses μ_j ≥ 0 as extra one-sided
variables). The primal is a strictly convex problem in two variables whose non-smooth lines
a_iᵀv = 0 all pass through the origin, so it is solved *exactly* by enumeration: the
minimiser lies in the relative interior of one face of the arrangement (a sector, a ray, the
origin, a piece of a stop line, a crossing of a stop line with a slip line, a corner of two
stop lines) and is that face's stationary point. The face is *decided by the optimality
conditions* (a subgradient within each stuck actuator's capacity, stop impulses ≥ 0,
feasibility), not by comparing objectives, which near a crossing cannot tell points apart
closer than ~√ε. Points on a slip line are constructed exactly on it, so a stuck actuator has
a slip of exactly 0.0 and a slipping one a nonzero slip.

Then the impulses λ (and μ) are recovered from M(v⁺ − v*) = Aλ + Nμ: slipping actuators give
λ_i = −w_i·sign(s_i); the stuck ones and the stops the step imposed share the rest by the
exact least-norm split (:func:`least_norm_split`), which meets the balance to round-off. A
stop takes only what friction cannot: when the free optimum respects every stop, no stop is
imposed and μ = 0 even if v⁺ touches a stop.

Everything is plain Python floats: at this size numpy's per-call cost dominates.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

# Slip directions a_i (brake1, brake2, clutch_direct, clutch_inverting): s_i = a_iᵀθ̇, torque A·t.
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
        stop_impulse: impulses μ_j ≥ 0 of the stops passed in, same order (N·m·s); 0 for a
            stop the step did not need to impose.
        stuck: per actuator, True when its slip a_iᵀv⁺ is exactly 0.0 (see the module docstring).
    """

    v: tuple[float, float]
    impulse: tuple[float, float, float, float]
    stop_impulse: tuple[float, ...]
    stuck: tuple[bool, bool, bool, bool]


def _objective(m11, m12, m22, vs1, vs2, w, v1, v2) -> float:
    d1, d2 = v1 - vs1, v2 - vs2
    q = 0.5 * (m11 * d1 * d1 + 2.0 * m12 * d1 * d2 + m22 * d2 * d2)
    return q + w[0] * abs(v1) + w[1] * abs(v2) + w[2] * abs(v1 - v2) + w[3] * abs(v1 + v2)


def _sector_point(k, i11, i12, i22, vs1, vs2, w):
    """The stationary point of open sector k if it lies strictly inside the sector, else None."""
    s0, s1, s2, s3 = _SECTOR_SIGNS[k]
    g1 = w[0] * s0 + w[2] * s2 + w[3] * s3
    g2 = w[1] * s1 - w[2] * s2 + w[3] * s3
    v1 = vs1 - (i11 * g1 + i12 * g2)
    v2 = vs2 - (i12 * g1 + i22 * g2)
    if s0 * v1 > 0.0 and s1 * v2 > 0.0 and s2 * (v1 - v2) > 0.0 and s3 * (v1 + v2) > 0.0:
        return (v1, v2)
    return None


def _ray_point(k, m11, m12, m22, mv1, mv2, w):
    """The stationary point on ray k (the start of sector k) if its kink absorbs the rest of
    the gradient, else None."""
    d1, d2 = _RAYS[k]
    s0, s1, s2, s3 = _RAY_SIGNS[k]
    lin = w[0] * s0 * d1 + w[1] * s1 * d2 + w[2] * s2 * (d1 - d2) + w[3] * s3 * (d1 + d2)
    dmd = m11 * d1 * d1 + 2.0 * m12 * d1 * d2 + m22 * d2 * d2
    t = (d1 * mv1 + d2 * mv2 - lin) / dmd
    if t > 0.0:
        v1, v2 = t * d1, t * d2
        g1 = m11 * v1 + m12 * v2 - mv1 + w[0] * s0 + w[2] * s2 + w[3] * s3
        g2 = m12 * v1 + m22 * v2 - mv2 + w[1] * s1 - w[2] * s2 + w[3] * s3
        i = _RAY_LINE[k]
        a1, a2 = A_COLS[i]
        if abs(a1 * g1 + a2 * g2) <= w[i] * (a1 * a1 + a2 * a2):
            return (v1, v2)
    return None


def _in_zonogon(mv1, mv2, w) -> bool:
    """M v* lies in the zonogon Σ w_i [−1, 1] a_i (the origin is the optimum), tested on the
    normals of all four generators."""
    for n1, n2 in _NORMALS:
        if abs(n1 * mv1 + n2 * mv2) > w[0] * abs(n1) + w[1] * abs(n2) + w[2] * abs(n1 - n2) + w[3] * abs(n1 + n2):
            return False
    return True


def _fast_optimum(m11, m12, m22, vs1, vs2, w):
    """The optimum without stops, recognised by its optimality conditions, or None.

    A sector candidate strictly inside its sector, a ray candidate whose kink subgradient is
    within its capacity, or the origin when M v* lies in the zonogon Σ w_i [−1, 1] a_i: each
    is the global optimum by convexity. None (rare, near ties) leaves it to the full
    enumeration.

    The order of the tests is the one every engine uses (the batch engine's numpy step and its
    compiled kernel too): the sector v* lies in, the ray at its start, the ray at its end, the
    origin, then every sector and its starting ray outward from v*'s truncated angle. With
    exact arithmetic only one face can pass; in floating point two can, when the optimum is
    within round-off of a face (e.g. |v*₂| ~ 1e-229 beside a zero-capacity brake), and the
    same order then gives every engine the same face, hence the same stuck flags.
    """
    det = m11 * m22 - m12 * m12
    i11, i12, i22 = m22 / det, -m12 / det, m11 / det
    mv1 = m11 * vs1 + m12 * vs2
    mv2 = m12 * vs1 + m22 * vs2
    angle = math.atan2(vs2, vs1) * _EIGHTHS
    home = math.floor(angle) % 8
    v = _sector_point(home, i11, i12, i22, vs1, vs2, w)
    v = v or _ray_point(home, m11, m12, m22, mv1, mv2, w)
    v = v or _ray_point((home + 1) % 8, m11, m12, m22, mv1, mv2, w)
    if v is not None:
        return v
    if _in_zonogon(mv1, mv2, w):
        return (0.0, 0.0)
    for k in _ORDER[int(angle) % 8]:
        v = _sector_point(k, i11, i12, i22, vs1, vs2, w) or _ray_point(k, m11, m12, m22, mv1, mv2, w)
        if v is not None:
            return v
    return None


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


# Exact points of each slip line a_iᵀv = 0: t·_LINE_DIRS[i] has a_iᵀv == 0.0 in floating point.
_LINE_DIRS: tuple[tuple[float, float], ...] = ((0.0, 1.0), (-1.0, 0.0), (1.0, 1.0), (-1.0, 1.0))
# Relative tolerance of the optimality test of a candidate (KKT residual over the problem's
# momentum scale): the optimum passes at round-off (~1e-15); a point that fails is at least
# this far, relatively, from satisfying the conditions.
KKT_TOL = 1e-12


def _stop_line_candidates(m11, m12, m22, vs1, vs2, w, stops):
    """Candidates on the stop lines: their crossings with the slip lines (constructed exactly
    on the slip line), the corners of pairs of stop lines, and the stationary points of the
    pieces of each stop line between its crossings."""
    out = []
    for st in stops:
        for e1, e2 in _LINE_DIRS:
            ne = st.n1 * e1 + st.n2 * e2
            if ne != 0.0:
                t = st.b / ne
                out.append((t * e1, t * e2))
    for j in range(len(stops)):
        for k in range(j + 1, len(stops)):
            a, b = stops[j], stops[k]
            det = a.n1 * b.n2 - a.n2 * b.n1
            if det != 0.0:
                out.append(((a.b * b.n2 - a.n2 * b.b) / det, (a.n1 * b.b - a.b * b.n1) / det))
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
        # one probe parameter inside every interval between breakpoints, ends included
        probes = [breaks[0] - 1.0] + [0.5 * (x + y) for x, y in zip(breaks, breaks[1:])] + [breaks[-1] + 1.0]
        lows = [-math.inf] + breaks
        highs = breaks + [math.inf]
        eme = m11 * e1 * e1 + 2.0 * m12 * e1 * e2 + m22 * e2 * e2
        d1, d2 = p1 - vs1, p2 - vs2
        emd = e1 * (m11 * d1 + m12 * d2) + e2 * (m12 * d1 + m22 * d2)
        w0e, w1e, w2e, w3e = w[0] * e1, w[1] * e2, w[2] * (e1 - e2), w[3] * (e1 + e2)  # w_i·a_iᵀe
        for tp, lo, hi in zip(probes, lows, highs):
            s0, s1, s2, s3 = _signs(p1 + tp * e1, p2 + tp * e2)
            t = -(emd + (s0 * w0e + s1 * w1e + s2 * w2e + s3 * w3e)) / eme
            if lo < t < hi:
                out.append((p1 + t * e1, p2 + t * e2))
    return out


def _gap_tol(st: Stop, v1: float, v2: float) -> float:
    """Round-off allowance of n·v − b: within it a stop counts as touched (and as respected)."""
    return 1e-12 * (1.0 + abs(st.b) + abs(st.n1 * v1) + abs(st.n2 * v2))


def _feasible(v1, v2, stops) -> bool:
    for n1, n2, b in stops:
        x1, x2 = n1 * v1, n2 * v2
        if x1 + x2 - b < -1e-12 * (1.0 + abs(b) + abs(x1) + abs(x2)):  # _gap_tol
            return False
    return True


def _kkt_parts(m11, m12, m22, vs1, vs2, w, stops, v1, v2):
    """What the optimality conditions at v leave to the stuck actuators and touched stops.

    Slipping actuators take λ_i = −w_i·sign(a_iᵀv); actuator i is stuck iff a_iᵀv == 0.0
    exactly (candidates on slip lines are built exactly on them). Returns (r1, r2, lam, stuck,
    gens, touched): r = M(v − v*) − Σ_slipping λ_i a_i, which the stuck actuators (|λ_i| ≤ w_i)
    and the touched stops (μ_j ≥ 0) must produce exactly; gens lists the stuck actuators with
    w_i > 0, touched the indices of the stops with n·v = b to round-off.
    """
    d1, d2 = v1 - vs1, v2 - vs2
    r1 = m11 * d1 + m12 * d2
    r2 = m12 * d1 + m22 * d2
    lam = [0.0, 0.0, 0.0, 0.0]
    stuck = [False, False, False, False]
    gens = []
    for i, s in enumerate((v1, v2, v1 - v2, v1 + v2)):
        wi = w[i]
        if s == 0.0:
            stuck[i] = True
            if wi > 0.0:
                gens.append(i)
        elif wi > 0.0:
            li = -wi if s > 0.0 else wi
            lam[i] = li
            a1, a2 = A_COLS[i]
            r1 -= li * a1
            r2 -= li * a2
    touched = [j for j, st in enumerate(stops) if abs(st.n1 * v1 + st.n2 * v2 - st.b) <= _gap_tol(st, v1, v2)]
    return r1, r2, lam, stuck, gens, touched


def _kkt_violation(m11, m12, m22, vs1, vs2, w, stops, v1, v2) -> float:
    """Relative residual of the optimality conditions at a stop-feasible v (0 at the optimum).

    The conditions hold iff r (see :func:`_kkt_parts`) lies in the polygon
    P = {Σ z_i a_i + Σ μ_j n_j : |z_i| ≤ w_i, μ_j ≥ 0}. P is a Minkowski sum of segments and
    rays, so its edges are parallel to its generators: r ∈ P iff uᵀr ≤ h_P(u) (its support
    function) for every u among ±(generator) and ±(generator rotated by 90°). The largest
    excess, over the problem's momentum scale, is returned.
    """
    r1, r2, _, _, gens, touched = _kkt_parts(m11, m12, m22, vs1, vs2, w, stops, v1, v2)
    scale = (
        abs(m11 * v1) + abs(m12 * v2) + abs(m12 * v1) + abs(m22 * v2)
        + abs(m11 * vs1) + abs(m12 * vs2) + abs(m12 * vs1) + abs(m22 * vs2)
        + 2.0 * (w[0] + w[1] + w[2] + w[3])
    )  # fmt: skip
    if scale == 0.0:
        return 0.0
    seg = [(A_COLS[i][0], A_COLS[i][1], w[i]) for i in gens]
    ray = [(stops[j].n1, stops[j].n2) for j in touched]
    if not seg and not ray:
        return (abs(r1) + abs(r2)) / scale
    worst = 0.0
    for c1, c2 in [(c[0], c[1]) for c in seg] + ray:
        for u1, u2 in ((c1, c2), (-c1, -c2), (-c2, c1), (c2, -c1)):
            h = 0.0
            for a1, a2, wi in seg:
                h += wi * abs(a1 * u1 + a2 * u2)
            if any(n1 * u1 + n2 * u2 > 0.0 for n1, n2 in ray):
                continue  # h_P(u) = ∞
            excess = (u1 * r1 + u2 * r2 - h) / (abs(u1) + abs(u2))
            if excess > worst:
                worst = excess
    return worst / scale


def _optimum(m11, m12, m22, vs1, vs2, w, stops, fast=False):
    """(v⁺, decided): the minimiser, and whether it passed the optimality test.

    Without stops the fast path recognises the optimum by its optimality conditions. Else
    (stops, or a near tie the fast path leaves open) the candidates of every face that can
    hold the optimum are sorted by objective and the first that passes the optimality test
    (:func:`_kkt_violation` ≤ KKT_TOL) is the optimum: the objective only orders the tests,
    it does not decide (near a crossing of lines it cannot tell points apart closer than
    ~√ε). If none passes (round-off in a degenerate corner), the least objective is taken
    and ``decided`` is False. If the free optimum respects the stops it is the optimum; if
    not, the optimum touches a stop (convexity), so only stop-line candidates are tried.
    ``fast`` passes :func:`_fast_optimum`'s answer when the caller has it.
    """
    if fast is False:
        fast = _fast_optimum(m11, m12, m22, vs1, vs2, w)
    if fast is not None and _feasible(fast[0], fast[1], stops):
        return fast, True
    cands = [] if fast is not None else _free_candidates(m11, m12, m22, vs1, vs2, w)
    if stops:
        cands += _stop_line_candidates(m11, m12, m22, vs1, vs2, w, stops)
        cands = [c for c in cands if _feasible(c[0], c[1], stops)]
        if not cands:  # contradictory stops (only from round-off at a corner): stay put
            return (0.0, 0.0), False
    ranked = sorted(cands, key=lambda c: _objective(m11, m12, m22, vs1, vs2, w, *c))
    for c in ranked:
        if _kkt_violation(m11, m12, m22, vs1, vs2, w, stops, c[0], c[1]) <= KKT_TOL:
            return c, True
    return ranked[0], False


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
    return _optimum(m11, m12, m22, vs1, vs2, w, stops)[0]


def least_norm_split(
    cols: list[tuple[float, float]] | tuple[tuple[float, float], ...],
    lo: list[float] | tuple[float, ...],
    hi: list[float] | tuple[float, ...],
    r1: float,
    r2: float,
) -> list[float]:
    """The least-norm z with Σ_k z_k·cols_k = r and lo ≤ z ≤ hi, exactly (a pure function).

    This is how the impulse M(v⁺ − v*) left to the stuck actuators (lo = −w_i, hi = w_i) and
    the touched stops (lo = 0, hi = ∞) is split among them when the split is not unique: the
    least-norm split, min ½‖z‖². Its optimality conditions are z = clip(Gᵀy, lo, hi) and
    G·z = r for some y ∈ R² (G the 2×n matrix of the columns). The problem is strictly convex,
    so z is unique, and finite: each component is at lo, at hi or free (z_k = c_kᵀy). When G
    has rank 2 some valid pattern has free columns of rank 2 (a tight bound can always be
    declared free), and for such a pattern y is the solution of one 2×2 system, so G·z = r
    holds to round-off by construction (a pattern is accepted when its conditions hold to a
    round-off allowance, and its z then clipped into the bounds). The patterns are tried (first the one of the
    unconstrained split, then the clip patterns it leads to, then all of them) until one
    meets its sign conditions. When none does, r lies outside the reachable set
    P = {Gz : lo ≤ z ≤ hi}: by round-off, and the closest to meeting them is clipped to the
    bounds (the balance is then off by that round-off); by more, and the least-norm split of
    the point of P nearest to r is returned. When every column is parallel (rank 1) the split
    is the exact root of a monotone piecewise-linear equation along the line (the nearest
    point of P again when r is off the line or beyond its ends).

    Args:
        cols: the n columns c_k (2-vectors).
        lo, hi: bounds per column (−∞ < lo_k ≤ 0 ≤ hi_k ≤ ∞).
        r1, r2: the vector r to produce.

    Returns:
        The n components z_k, in the order of ``cols``.
    """
    n = len(cols)
    if n == 0:
        return []
    c01, c02 = cols[0]
    if n == 1:  # one column: the projection of r on it, clipped
        z = (c01 * r1 + c02 * r2) / (c01 * c01 + c02 * c02)
        return [lo[0] if z < lo[0] else (hi[0] if z > hi[0] else z)]
    g11 = g12 = g22 = 0.0
    rank2 = False
    for c1, c2 in cols:
        g11 += c1 * c1
        g12 += c1 * c2
        g22 += c2 * c2
        if not rank2 and _not_parallel(c01, c02, c1, c2):
            rank2 = True
    if not rank2:
        return _split_on_line(cols, lo, hi, r1, r2)
    det = g11 * g22 - g12 * g12
    y1 = (g22 * r1 - g12 * r2) / det
    y2 = (g11 * r2 - g12 * r1) / det
    z = [c1 * y1 + c2 * y2 for c1, c2 in cols]
    if all(lk <= zk <= hk for zk, lk, hk in zip(z, lo, hi)):
        return z  # the unconstrained least-norm split Gᵀ(GGᵀ)⁻¹r
    pat = _clip_pattern(cols, lo, hi, y1, y2)
    base = abs(r1) + abs(r2)
    best = None
    seen = set()
    start = tuple(pat)
    # clip patterns of the current y (a semismooth Newton walk: usually one or two steps)
    for _ in range(2 * n):
        key = tuple(pat)
        if key in seen:
            break
        seen.add(key)
        got = _solve_pattern(cols, lo, hi, r1, r2, key, base)
        if got is None:
            break
        viol, z, y1, y2 = got
        if viol <= 0.0:
            return _clip(z, lo, hi)
        if best is None or viol < best[0]:
            best = (viol, z)
            start = key
        pat = _clip_pattern(cols, lo, hi, y1, y2)
    # every pattern (3^4 for four stuck actuators, ×2 per touched stop), nearest first
    choices = [(0, -1, 1) if hk < math.inf else (0, -1) for hk in hi]
    for key in _patterns_by_distance(choices, start):
        if key in seen:
            continue
        got = _solve_pattern(cols, lo, hi, r1, r2, key, base)
        if got is None:
            continue
        viol, z, _, _ = got
        if viol <= 0.0:
            return _clip(z, lo, hi)
        if best is None or viol < best[0]:
            best = (viol, z)
    if best is not None and best[0] <= 1e-9 * base:  # outside by round-off: clip the closest
        return _clip(best[1], lo, hi)
    near = _nearest_split(cols, lo, hi, r1, r2)
    if near is None:  # P is the whole plane: r is reachable, only round-off failed every pattern
        assert best is not None  # rank 2: some pattern has free columns of rank 2
        return _clip(best[1], lo, hi)
    return near


def _nearest_split(cols, lo, hi, r1, r2):
    """The least-norm split of the point of P = {Gz : lo ≤ z ≤ hi} nearest to an r outside P.

    The nearest point lies on an edge of the polygon P, and every edge has an outer normal u
    among the columns turned by 90°: on it the columns with c_kᵀu > 0 sit at hi, those with
    c_kᵀu < 0 at lo, and the ones parallel to the edge (c_kᵀu = 0) span it, shared by the
    one-dimensional least-norm split. Every edge is tried; the nearest wins.
    """
    best = None
    for c1, c2 in cols:
        for u1, u2 in ((-c2, c1), (c2, -c1)):
            base1 = base2 = 0.0
            par = []
            bounded = True
            for k, ((a1, a2), lk, hk) in enumerate(zip(cols, lo, hi)):
                au = a1 * u1 + a2 * u2
                if _not_parallel(a1, a2, c1, c2):
                    b = hk if au > 0.0 else lk
                    if b == math.inf or b == -math.inf:
                        bounded = False
                        break
                    base1 += b * a1
                    base2 += b * a2
                else:
                    par.append(k)
            if not bounded:
                continue
            zpar = _split_on_line([cols[k] for k in par], [lo[k] for k in par], [hi[k] for k in par],
                                  r1 - base1, r2 - base2)  # fmt: skip
            p1, p2 = base1, base2
            for k, zk in zip(par, zpar):
                p1 += zk * cols[k][0]
                p2 += zk * cols[k][1]
            d = (r1 - p1) ** 2 + (r2 - p2) ** 2
            if best is None or d < best[0]:
                z = [0.0] * len(cols)
                for k, ((a1, a2), lk, hk) in enumerate(zip(cols, lo, hi)):
                    z[k] = hk if a1 * u1 + a2 * u2 > 0.0 else lk
                for k, zk in zip(par, zpar):
                    z[k] = zk
                best = (d, z)
    return None if best is None else best[1]  # None: no bounded edge, P is the whole plane


def _clip(z, lo, hi):
    return [lk if zk < lk else (hk if zk > hk else zk) for zk, lk, hk in zip(z, lo, hi)]


def _patterns_by_distance(choices, start):
    """Every pattern (one value of choices[k] per k), by Hamming distance from start."""
    n = len(start)
    for d in range(1, n + 1):
        for where in itertools.combinations(range(n), d):
            alts = [[c for c in choices[k] if c != start[k]] for k in where]
            for vals in itertools.product(*alts):
                key = list(start)
                for k, v in zip(where, vals):
                    key[k] = v
                yield tuple(key)


def _clip_pattern(cols, lo, hi, y1, y2):
    """The clip pattern of z = clip(Gᵀy) (see :func:`_solve_pattern`), with the clipped
    columns nearest to their bound declared free until the free ones have rank 2."""
    pat = []
    gaps = []
    f1 = f2 = 0.0  # a free column, once there is one
    rank2 = False
    for k, ((c1, c2), lk, hk) in enumerate(zip(cols, lo, hi)):
        s = c1 * y1 + c2 * y2
        if s < lk:
            pat.append(-1)
            gaps.append(((lk - s) / (abs(c1) + abs(c2)), k))
        elif s > hk:
            pat.append(1)
            gaps.append(((s - hk) / (abs(c1) + abs(c2)), k))
        else:
            pat.append(0)
            if not rank2:
                if f1 == 0.0 and f2 == 0.0:
                    f1, f2 = c1, c2
                elif _not_parallel(f1, f2, c1, c2):
                    rank2 = True
    if not rank2:
        for _, k in sorted(gaps):
            c1, c2 = cols[k]
            pat[k] = 0
            if f1 == 0.0 and f2 == 0.0:
                f1, f2 = c1, c2
            elif _not_parallel(f1, f2, c1, c2):
                break
    return pat


def _not_parallel(a1, a2, b1, b2) -> bool:
    return abs(a1 * b2 - a2 * b1) > 1e-13 * (abs(a1) + abs(a2)) * (abs(b1) + abs(b2))


def _solve_pattern(cols, lo, hi, r1, r2, pat, base):
    """One clip pattern of :func:`least_norm_split` (−1: at lo, 1: at hi, 0: free).

    Returns None when the free columns have rank < 2, else (violation, z, y1, y2): the
    largest breach of the pattern's conditions (lo ≤ c_kᵀy ≤ hi for the free ones, c_kᵀy ≤ lo
    or ≥ hi for the clipped ones) beyond a round-off allowance, ≤ 0 when all hold.
    """
    h11 = h12 = h22 = 0.0
    big = base
    for (c1, c2), p, lk, hk in zip(cols, pat, lo, hi):
        if p == 0:
            h11 += c1 * c1
            h12 += c1 * c2
            h22 += c2 * c2
        else:
            b = lk if p < 0 else hk
            r1 -= b * c1
            r2 -= b * c2
            big += abs(b) * (abs(c1) + abs(c2))
    det = h11 * h22 - h12 * h12
    if det <= 1e-12 * (h11 + h22) * (h11 + h22):
        return None
    y1 = (h22 * r1 - h12 * r2) / det
    y2 = (h11 * r2 - h12 * r1) / det
    tol = 1e-13 * big
    viol = -math.inf
    z = []
    for (c1, c2), p, lk, hk in zip(cols, pat, lo, hi):
        s = c1 * y1 + c2 * y2
        if p == 0:
            z.append(s)
            e = lk - s if s < lk else s - hk
        elif p < 0:
            z.append(lk)
            e = s - lk
        else:
            z.append(hk)
            e = hk - s
        e = e / (abs(c1) + abs(c2)) - tol
        if e > viol:
            viol = e
    return viol, z, y1, y2


def _split_on_line(cols, lo, hi, r1, r2):
    """:func:`least_norm_split` when every column is parallel to u: z_k = clip(α_k·s) with
    α_k = c_kᵀu and s the root of Σ α_k·clip(α_k·s) = uᵀr (non-decreasing, piecewise linear
    in s), found exactly by walking its breakpoints; clipped to its range if uᵀr is outside."""
    c01, c02 = cols[0]
    nu = math.hypot(c01, c02)
    u1, u2 = c01 / nu, c02 / nu
    alpha = [c1 * u1 + c2 * u2 for c1, c2 in cols]
    rho = u1 * r1 + u2 * r2
    # z_k(s) = clip(α_k s, lo_k, hi_k); the breakpoints in s where a component clips
    breaks = sorted(
        {b / a for a, lk, hk in zip(alpha, lo, hi) if a != 0.0 for b in (lk, hk) if -math.inf < b < math.inf}
    )

    def g_parts(s):  # g(s) = A + B·s on the interval containing s
        a_sum = b_sum = 0.0
        for a, lk, hk in zip(alpha, lo, hi):
            x = a * s
            if x <= lk:
                a_sum += a * lk
            elif x >= hk:
                a_sum += a * hk
            else:
                b_sum += a * a
        return a_sum, b_sum

    edges = [-math.inf] + breaks + [math.inf]
    s_root = None
    for left, right in zip(edges, edges[1:]):
        if left == -math.inf:
            mid = right - 1.0 if right < math.inf else 0.0
        elif right == math.inf:
            mid = left + 1.0
        else:
            mid = 0.5 * (left + right)
        a_sum, b_sum = g_parts(mid)
        if b_sum > 0.0:
            s = (rho - a_sum) / b_sum
            if s <= right:
                s_root = max(s, left)
                break
        elif a_sum >= rho:
            s_root = left if left > -math.inf else mid
            break
    if s_root is None:
        s_root = breaks[-1] if breaks else 0.0
    return [min(max(a * s_root, lk), hk) for a, lk, hk in zip(alpha, lo, hi)]


def _velocity_with_stops(m11, m12, m22, vs1, vs2, w, stops):
    """v⁺ with the stops by an outer active set: solve with the stops found violated so far,
    add any the answer violates, repeat (a convex optimum does not move when a constraint it
    satisfies is added). Returns (v1, v2, the stops that were imposed, decided)."""
    considered: list[Stop] = []
    fast = _fast_optimum(m11, m12, m22, vs1, vs2, w)
    for _ in range(len(stops) + 1):
        (v1, v2), decided = _optimum(m11, m12, m22, vs1, vs2, w, tuple(considered), fast)
        viol = [st for st in stops if st not in considered and st.n1 * v1 + st.n2 * v2 - st.b < -_gap_tol(st, v1, v2)]
        if not viol:
            break
        considered += viol
    return v1, v2, considered, decided


def step_velocity(m11, m12, m22, vs1, vs2, w, stops=()) -> tuple[float, float]:
    """Only the step velocity v⁺ of :func:`solve` (for fixed-point passes that need no impulses)."""
    v1, v2, _, _ = _velocity_with_stops(m11, m12, m22, vs1, vs2, w, stops)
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
    if stops:
        v1, v2, considered, _ = _velocity_with_stops(m11, m12, m22, vs1, vs2, w, stops)
        imposed = tuple(considered)
    else:
        fast = _fast_optimum(m11, m12, m22, vs1, vs2, w)
        v1, v2 = fast if fast is not None else _optimum(m11, m12, m22, vs1, vs2, w, ())[0]
        imposed = ()
    r1, r2, lam, stuck, gens, touched = _kkt_parts(m11, m12, m22, vs1, vs2, w, imposed, v1, v2)
    mu = [0.0] * len(stops)
    cols = [A_COLS[i] for i in gens] + [(imposed[j].n1, imposed[j].n2) for j in touched]
    if cols:
        lo = [-w[i] for i in gens] + [0.0] * len(touched)
        hi = [w[i] for i in gens] + [math.inf] * len(touched)
        z = least_norm_split(cols, lo, hi, r1, r2)
        for i, zk in zip(gens, z):
            lam[i] = zk
        for j, zk in zip(touched, z[len(gens) :]):
            mu[stops.index(imposed[j])] = zk
    return FrictionResult(
        (v1, v2), (lam[0], lam[1], lam[2], lam[3]), tuple(mu), (stuck[0], stuck[1], stuck[2], stuck[3])
    )
