"""The exact friction step of :mod:`pter_lab.physics.friction` for N members at once.

Same problem, same answer: per member, v⁺ = argmin ½‖v − v*‖²_M + Σ w_i |a_iᵀ v| (s.t. the
joint stops), decided by optimality conditions, never by iteration or a tolerance on the
objective. For all members at once the candidates of every face of the arrangement are
computed as (N, 8) arrays — the stationary point of each of the 8 open sectors (valid when
strictly inside it), of each of the 8 rays (valid when t > 0 and the kink's subgradient is
within the stuck actuator's capacity) and the origin (valid when M v* lies in the zonogon
Σ w_i [−1, 1] a_i) — and each member takes the valid face the scalar fast path would have
tried first (sector and ray order outward from the sector of v*). A convex problem has one
optimum, so a valid face is it.

Rare members go through the scalar functions on a masked subset: those whose conditions
hold on no face (near ties, left to the scalar enumeration) and the impulse split when two
or more actuators with capacity are stuck and no pattern below settles it. (Joint stops are
the business of :mod:`pter_lab.batch.dynamics`: a member whose free optimum breaks a stop is
stepped by the scalar core.)

Impulses are recovered as in the scalar ``solve``: an actuator is stuck when its slip is
exactly zero; slipping actuators give λ_i = −w_i·sign(s_i);
one stuck actuator takes the projection of the rest, clipped to its capacity; more stuck
ones share the rest by the least-norm split (enumerated over the free/clipped patterns of the
4 actuators, vectorised; the scalar split on the few members no pattern settles).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from pter_lab.physics import friction as scalar
from pter_lab.physics.friction import _ORDER, _RAY_LINE, _RAY_SIGNS, _RAYS, _SECTOR_SIGNS, A_COLS

_A = np.array(A_COLS)  # (4, 2)
_SS = np.array(_SECTOR_SIGNS)  # (8, 4) sign pattern of each open sector
_RD = np.array(_RAYS)  # (8, 2) ray directions
_RS = np.array(_RAY_SIGNS)  # (8, 4) sign pattern of each ray
_RL = np.array(_RAY_LINE)  # (8,) the actuator whose slip line holds each ray
# rank[h, k]: position of face k in the scalar fast path's order when v* lies in sector h
_RANK = np.array([[_ORDER[h].index(k) for k in range(8)] for h in range(8)])
# per ray: Σ_i w_i s_i (a_iᵀd) = lin, coefficient of w_i is s_i·(a_iᵀd), exactly ±1, ±2 or 0
_RAY_LIN = tuple(_RS[:, i] * (_RD @ _A[i]) for i in range(4))
_RAY_A = _A[_RL]  # (8, 2) the stuck actuator's column per ray
_RAY_AA = (_RAY_A * _RAY_A).sum(axis=1)  # (8,)
_NORMALS = tuple((-a2, a1) for a1, a2 in A_COLS)
_NONE = 99


def _inverse(m11, m12, m22):
    det = m11 * m22 - m12 * m12
    return m22 / det, -m12 / det, m11 / det


def _fast_velocity_all(m11, m12, m22, vs1, vs2, w):
    """:func:`fast_velocity` with every face of every member computed at once ((N, 8) arrays,
    each member taking its valid face of lowest rank in the scalar order: the same face, so
    the same numbers); fewer numpy calls, more arithmetic: the faster way for small N.

    Args:
        m11, m12, m22: (N,) entries of the step inertia (kg·m²).
        vs1, vs2: (N,) v* (rad/s).
        w: (N, 4) impulse capacities h·c_i (N·m·s).
    """
    i11, i12, i22 = _inverse(m11, m12, m22)
    w0, w1, w2, w3 = w[:, 0:1], w[:, 1:2], w[:, 2:3], w[:, 3:4]
    c1, c2 = vs1[:, None], vs2[:, None]
    mv1 = m11 * vs1 + m12 * vs2
    mv2 = m12 * vs1 + m22 * vs2
    home = (np.trunc(np.arctan2(vs2, vs1) * scalar._EIGHTHS).astype(np.int64)) % 8
    rank = _RANK[home]  # (N, 8)
    # sectors
    s0, s1, s2, s3 = _SS[:, 0], _SS[:, 1], _SS[:, 2], _SS[:, 3]
    g1 = w0 * s0 + w2 * s2 + w3 * s3
    g2 = w1 * s1 - w2 * s2 + w3 * s3
    j11, j12, j22 = i11[:, None], i12[:, None], i22[:, None]
    sv1 = c1 - (j11 * g1 + j12 * g2)
    sv2 = c2 - (j12 * g1 + j22 * g2)
    ok_s = (s0 * sv1 > 0.0) & (s1 * sv2 > 0.0) & (s2 * (sv1 - sv2) > 0.0) & (s3 * (sv1 + sv2) > 0.0)
    # rays
    d1, d2 = _RD[:, 0], _RD[:, 1]
    r0, r1, r2, r3 = _RS[:, 0], _RS[:, 1], _RS[:, 2], _RS[:, 3]
    lin = w0 * _RAY_LIN[0] + w1 * _RAY_LIN[1] + w2 * _RAY_LIN[2] + w3 * _RAY_LIN[3]
    n11, n12, n22 = m11[:, None], m12[:, None], m22[:, None]
    dmd = n11 * (d1 * d1) + 2.0 * n12 * (d1 * d2) + n22 * (d2 * d2)
    q1, q2 = mv1[:, None], mv2[:, None]
    t = (d1 * q1 + d2 * q2 - lin) / dmd
    rv1, rv2 = t * d1, t * d2
    k1 = n11 * rv1 + n12 * rv2 - q1 + w0 * r0 + w2 * r2 + w3 * r3
    k2 = n12 * rv1 + n22 * rv2 - q2 + w1 * r1 - w2 * r2 + w3 * r3
    wl = w[:, _RL]
    ok_r = (t > 0.0) & (np.abs(_RAY_A[:, 0] * k1 + _RAY_A[:, 1] * k2) <= wl * _RAY_AA)
    # the first valid face in the scalar order
    key = np.minimum(np.where(ok_s, 2 * rank, _NONE), np.where(ok_r, 2 * rank + 1, _NONE))
    face = key.argmin(axis=1)
    found = key[np.arange(len(face)), face] < _NONE
    is_ray = (key.min(axis=1) % 2) == 1
    idx = np.arange(len(face))
    v1 = np.where(is_ray, rv1[idx, face], sv1[idx, face])
    v2 = np.where(is_ray, rv2[idx, face], sv2[idx, face])
    # origin: M v* in the zonogon, on the normals of all four generators
    origin = np.ones(len(vs1), dtype=bool)
    for a, b in _NORMALS:
        cap = w[:, 0] * abs(a) + w[:, 1] * abs(b) + w[:, 2] * abs(a - b) + w[:, 3] * abs(a + b)
        origin &= np.abs(a * mv1 + b * mv2) <= cap
    v1 = np.where(found, v1, 0.0)
    v2 = np.where(found, v2, 0.0)
    return v1, v2, found | origin


_ALL_FACES_BELOW = 1024
"""Members below which :func:`fast_velocity` computes every face at once (same numbers)."""


def fast_velocity(m11, m12, m22, vs1, vs2, w):
    """v⁺ (N,), (N,) without stops, and ok: (N,) bool, False where no face's conditions held.

    The scalar fast path's loop, for every member at once: the faces in the scalar's order
    outward from the sector of v* (sector k, then the ray at its start), each tried only on
    the members no earlier face settled, so each member takes the first valid face, as the
    scalar does; then the origin.

    Args:
        m11, m12, m22: (N,) entries of the step inertia (kg·m²).
        vs1, vs2: (N,) v* (rad/s).
        w: (N, 4) impulse capacities h·c_i (N·m·s).
    """
    n = len(vs1)
    if n < _ALL_FACES_BELOW:
        return _fast_velocity_all(m11, m12, m22, vs1, vs2, w)
    i11, i12, i22 = _inverse(m11, m12, m22)
    mv1 = m11 * vs1 + m12 * vs2
    mv2 = m12 * vs1 + m22 * vs2
    home = (np.trunc(np.arctan2(vs2, vs1) * scalar._EIGHTHS).astype(np.int64)) % 8
    v1, v2 = np.zeros(n), np.zeros(n)
    found = np.zeros(n, dtype=bool)
    rest = np.arange(n)  # the members not settled yet, and their arrays (compacted as they settle)
    cur = (m11, m12, m22, i11, i12, i22, vs1, vs2, mv1, mv2, w, home)
    for off in (0, 1, -1, 2, -2, 3, -3, 4):
        a11, a12, a22, j11, j12, j22, c1, c2, q1, q2, ww, hm = cur
        k = (hm + off) % 8
        sv1, sv2, ok_s = _sector(k, j11, j12, j22, c1, c2, ww)
        rv1, rv2, ok_r = _ray(k, a11, a12, a22, q1, q2, ww)
        ok_r &= ~ok_s
        hit = ok_s | ok_r
        if hit.any():
            at = rest[hit]
            v1[at] = np.where(ok_s[hit], sv1[hit], rv1[hit])
            v2[at] = np.where(ok_s[hit], sv2[hit], rv2[hit])
            found[at] = True
            keep = ~hit
            if not keep.any():
                break
            rest = rest[keep]
            cur = tuple(a[keep] for a in cur)
    # origin: M v* in the zonogon, on the normals of all four generators
    origin = np.ones(n, dtype=bool)
    for a, b in _NORMALS:
        cap = w[:, 0] * abs(a) + w[:, 1] * abs(b) + w[:, 2] * abs(a - b) + w[:, 3] * abs(a + b)
        origin &= np.abs(a * mv1 + b * mv2) <= cap
    return v1, v2, found | origin


def _sector(k, i11, i12, i22, vs1, vs2, w):
    """The stationary point of open sector k (N,) of every member and whether it lies strictly
    inside it (the scalar fast path's sector test): (v1, v2, ok)."""
    ss = _SS[k]
    s0, s1, s2, s3 = ss[:, 0], ss[:, 1], ss[:, 2], ss[:, 3]
    w0, w1, w2, w3 = w[:, 0], w[:, 1], w[:, 2], w[:, 3]
    g1 = w0 * s0 + w2 * s2 + w3 * s3
    g2 = w1 * s1 - w2 * s2 + w3 * s3
    sv1 = vs1 - (i11 * g1 + i12 * g2)
    sv2 = vs2 - (i12 * g1 + i22 * g2)
    ok = (s0 * sv1 > 0.0) & (s1 * sv2 > 0.0) & (s2 * (sv1 - sv2) > 0.0) & (s3 * (sv1 + sv2) > 0.0)
    return sv1, sv2, ok


def _ray(k, m11, m12, m22, mv1, mv2, w):
    """The stationary point on ray k (N,) of every member and whether its kink absorbs the
    rest (the scalar fast path's ray test): (v1, v2, ok)."""
    w0, w1, w2, w3 = w[:, 0], w[:, 1], w[:, 2], w[:, 3]
    d = _RD[k]
    d1, d2 = d[:, 0], d[:, 1]
    rs = _RS[k]
    r0, r1, r2, r3 = rs[:, 0], rs[:, 1], rs[:, 2], rs[:, 3]
    lin = w0 * _RAY_LIN[0][k] + w1 * _RAY_LIN[1][k] + w2 * _RAY_LIN[2][k] + w3 * _RAY_LIN[3][k]
    dmd = m11 * (d1 * d1) + 2.0 * m12 * (d1 * d2) + m22 * (d2 * d2)
    t = (d1 * mv1 + d2 * mv2 - lin) / dmd
    rv1, rv2 = t * d1, t * d2
    k1 = m11 * rv1 + m12 * rv2 - mv1 + w0 * r0 + w2 * r2 + w3 * r3
    k2 = m12 * rv1 + m22 * rv2 - mv2 + w1 * r1 - w2 * r2 + w3 * r3
    ra = _RAY_A[k]
    wl = w[np.arange(len(k)), _RL[k]]
    return rv1, rv2, (t > 0.0) & (np.abs(ra[:, 0] * k1 + ra[:, 1] * k2) <= wl * _RAY_AA[k])


def home_velocity(m11, m12, m22, vs1, vs2, w):
    """The faces the scalar fast path meets first — the sector of v* and the two rays that
    bound it — and the origin, for every member with (N,) arrays: v⁺ (N,), (N,) and ok (N,)
    bool where one of them meets its optimality conditions (the usual case: slipping, one
    actuator stuck, at rest)."""
    i11, i12, i22 = _inverse(m11, m12, m22)
    w0, w1, w2, w3 = w[:, 0], w[:, 1], w[:, 2], w[:, 3]
    mv1 = m11 * vs1 + m12 * vs2
    mv2 = m12 * vs1 + m22 * vs2
    # the sector v* lies in (floor: the outward search after these starts from the truncated
    # angle, the next sector for negative angles); the scalar fast path tests the same faces
    # in the same order, so a round-off tie between two faces goes the same way in both
    home = (np.floor(np.arctan2(vs2, vs1) * scalar._EIGHTHS).astype(np.int64)) % 8
    sv1, sv2, ok_s = _sector(home, i11, i12, i22, vs1, vs2, w)
    av1, av2, ok_a = _ray(home, m11, m12, m22, mv1, mv2, w)
    bv1, bv2, ok_b = _ray((home + 1) % 8, m11, m12, m22, mv1, mv2, w)
    origin = np.ones(len(vs1), dtype=bool)
    for a, b in _NORMALS:
        cap = w0 * abs(a) + w1 * abs(b) + w2 * abs(a - b) + w3 * abs(a + b)
        origin &= np.abs(a * mv1 + b * mv2) <= cap
    v1 = np.where(ok_s, sv1, np.where(ok_a, av1, np.where(ok_b, bv1, 0.0)))
    v2 = np.where(ok_s, sv2, np.where(ok_a, av2, np.where(ok_b, bv2, 0.0)))
    return v1, v2, ok_s | ok_a | ok_b | origin


def velocity(m11, m12, m22, vs1, vs2, w):
    """v⁺ (N,), (N,) without stops: the home faces for all, every face for the members they do
    not settle, the scalar enumeration for the few no face settles."""
    v1, v2, ok = home_velocity(m11, m12, m22, vs1, vs2, w)
    if not ok.all():
        rest = np.flatnonzero(~ok)
        r1, r2, rok = fast_velocity(m11[rest], m12[rest], m22[rest], vs1[rest], vs2[rest], w[rest])
        v1[rest], v2[rest] = r1, r2
        ok[rest] = rok
    if not ok.all():
        for i in np.flatnonzero(~ok):
            v1[i], v2[i] = scalar.solve_velocity(m11[i], m12[i], m22[i], vs1[i], vs2[i], tuple(w[i]))
    return v1, v2


# Least-norm split patterns of 4 stuck actuators: each one free (0), at its low bound (−1) or
# its high bound (+1); patterns with fewer than 2 free columns leave y undetermined and go
# to the scalar split.
_PATTERNS = np.array([p for p in itertools.product((0, -1, 1), repeat=4) if p.count(0) >= 2])


def split4(r1, r2, w, use):
    """Least-norm z (N, 4) with Σ z_i a_i = r over the actuators in ``use`` (N, 4) bool, |z_i| ≤ w_i.

    The optimality conditions of min ½‖z‖² s.t. A z = r, −w ≤ z ≤ w: z = clip(Aᵀy, −w, w) for a
    multiplier y (2,). Every pattern of free/clipped columns with ≥ 2 free ones fixes y by a
    2×2 solve; the pattern whose z and clipped sides are consistent with y is the solution
    (unique: the problem is strictly convex). Returns (z, ok (N,) bool).
    """
    lo = np.where(use, -w, 0.0)
    hi = np.where(use, w, 0.0)
    a1, a2 = _A[:, 0], _A[:, 1]
    # first the unconstrained least-norm split Gᵀ(GGᵀ)⁻¹r over the used columns (the usual answer)
    f = use.astype(float)
    g11 = (f * (a1 * a1)).sum(axis=1)
    g12 = (f * (a1 * a2)).sum(axis=1)
    g22 = (f * (a2 * a2)).sum(axis=1)
    det = g11 * g22 - g12 * g12
    with np.errstate(divide="ignore", invalid="ignore"):
        y1 = (g22 * r1 - g12 * r2) / det
        y2 = (g11 * r2 - g12 * r1) / det
        s = a1 * y1[:, None] + a2 * y2[:, None]
    z_best = np.where(use, s, 0.0)
    ok = (det > 1e-12 * (g11 + g22) ** 2) & ((lo <= z_best) & (z_best <= hi)).all(axis=1)
    rest = np.flatnonzero(~ok)
    # then a semismooth Newton walk on the clip patterns: each y gives the pattern of clip(Aᵀy),
    # whose 2×2 solve gives the next y (one or two steps from the unconstrained split)
    for _ in range(4):
        if not len(rest):
            return z_best, ok
        sr, ur, lr, hr = s[rest], use[rest], lo[rest], hi[rest]
        free = ur & (lr <= sr) & (sr <= hr)
        z, s_new, hit = _solve_pattern(r1[rest], r2[rest], lr, hr, ur, free, ur & (sr < lr), ur & (sr > hr))
        z_best[rest[hit]] = z[hit]
        ok[rest[hit]] = True
        s[rest] = s_new
        rest = rest[~hit]
    if len(rest):
        z, got = _split_patterns(r1[rest], r2[rest], lo[rest], hi[rest], use[rest])
        z_best[rest] = z
        ok[rest] = got
    return z_best, ok


def _solve_pattern(r1, r2, lo, hi, use, free, clip_lo, clip_hi):
    """One clip pattern per member ((N, 4) masks): the 2×2 solve for y with the clipped columns
    at their bounds, z, Aᵀy, and whether the pattern's conditions hold (free columns within
    their bounds, clipped ones beyond them; free columns of rank 2)."""
    a1, a2 = _A[:, 0], _A[:, 1]
    fixed = np.where(clip_lo, lo, 0.0) + np.where(clip_hi, hi, 0.0)
    q1, q2 = r1, r2  # r less the clipped columns' parts, taken off one by one (the scalar's order)
    for i in range(4):
        clipped = use[:, i] & (clip_lo[:, i] | clip_hi[:, i])
        q1 = np.where(clipped, q1 - fixed[:, i] * a1[i], q1)
        q2 = np.where(clipped, q2 - fixed[:, i] * a2[i], q2)
    f = free.astype(float)
    g11 = (f * (a1 * a1)).sum(axis=1)
    g12 = (f * (a1 * a2)).sum(axis=1)
    g22 = (f * (a2 * a2)).sum(axis=1)
    det = g11 * g22 - g12 * g12
    with np.errstate(divide="ignore", invalid="ignore"):
        y1 = (g22 * q1 - g12 * q2) / det
        y2 = (-g12 * q1 + g11 * q2) / det
        s = a1 * y1[:, None] + a2 * y2[:, None]  # Aᵀy (N, 4)
    fits = np.where(free, (lo <= s) & (s <= hi), True)
    fits &= np.where(clip_lo, s <= lo, True) & np.where(clip_hi, s >= hi, True)
    hit = (det > 1e-12 * (g11 + g22) ** 2) & fits.all(axis=1)
    return np.where(free, s, np.where(use, fixed, 0.0)), s, hit


def _split_patterns(r1, r2, lo, hi, use):
    """:func:`split4` over every free/clipped pattern, for the few members the walk leaves."""
    n = len(r1)
    z_best = np.zeros((n, 4))
    ok = np.zeros(n, dtype=bool)
    for p in _PATTERNS:
        # unused actuators must be "free" in the pattern (they contribute nothing either way)
        valid = ~((p != 0)[None, :] & ~use).any(axis=1) & ~ok
        if not valid.any():
            continue
        free = (p == 0)[None, :] & use
        z, _, hit = _solve_pattern(r1, r2, lo, hi, use, free, (p == -1)[None, :] & use, (p == 1)[None, :] & use)
        hit &= valid
        if hit.any():
            z_best[hit] = z[hit]
            ok |= hit
            if ok.all():
                break
    return z_best, ok


def impulses(m11, m12, m22, vs1, vs2, w, v1, v2):
    """Actuator impulses λ (N, 4) and stuck flags (N, 4) of the solved velocities, as ``friction.solve``."""
    d1, d2 = v1 - vs1, v2 - vs2
    r1 = m11 * d1 + m12 * d2
    r2 = m12 * d1 + m22 * d2
    slips = np.stack((v1, v2, v1 - v2, v1 + v2), axis=1)
    stuck = slips == 0.0  # candidates on a slip line are built exactly on it
    has = w > 0.0
    slipping = ~stuck & has
    lam = np.where(slipping, np.where(slips > 0.0, -w, w), 0.0)
    for i in range(4):
        a1, a2 = A_COLS[i]
        r1 = r1 - lam[:, i] * a1
        r2 = r2 - lam[:, i] * a2
    use = stuck & has
    count = use.sum(axis=1)
    one = count == 1
    if one.any():
        col = use.argmax(axis=1)
        c1, c2 = _A[col, 0], _A[col, 1]
        wi = w[np.arange(len(col)), col]
        z = np.minimum(np.maximum((c1 * r1 + c2 * r2) / (c1 * c1 + c2 * c2), -wi), wi)
        put = np.zeros_like(lam)
        put[np.arange(len(col)), col] = z
        lam = np.where(one[:, None] & use, put, lam)
    many = count >= 2
    if many.any():
        idx = np.flatnonzero(many)
        z, ok = split4(r1[idx], r2[idx], w[idx], use[idx])
        sub = lam[idx]
        sub[use[idx]] = z[use[idx]]
        lam[idx] = sub
        for j in idx[~ok]:
            lam[j] = _scalar_split(r1[j], r2[j], w[j], use[j], lam[j])
    return lam, stuck


def _scalar_split(r1, r2, w, use, lam):
    cols = [A_COLS[i] for i in range(4) if use[i]]
    lo = [-w[i] for i in range(4) if use[i]]
    hi = [w[i] for i in range(4) if use[i]]
    out = np.array(lam, dtype=float)
    for zk, i in zip(scalar.least_norm_split(cols, lo, hi, float(r1), float(r2)), [i for i in range(4) if use[i]]):
        out[i] = zk
    return out


def _check() -> None:  # the ray coefficients are exact small integers (so sums match the scalar's)
    for c in _RAY_LIN:
        assert all(float(x).is_integer() for x in c)
    assert math.isclose(scalar._EIGHTHS, 4.0 / math.pi)


_check()
