"""``cone`` for N members compiled with numba: the scalar
:mod:`pter_lab.control.translators.cone` ported line by line into a loop over members.

:meth:`BatchConeTranslator.translate <pter_lab.batch.control.translators.cone.BatchConeTranslator.translate>`
runs this when :func:`pter_lab.batch.compiled_step.enabled` (numba imported and the kernel not
switched off), else its numpy code. Each member goes through the scalar's stages with the
scalar's arithmetic in the scalar's order and its tolerances (``TOL``, ``TIE``, ``TINY``,
``HUGE`` imported from it): one ray, the cheapest pair, one actuator's segment, the nearest
point on the violated edges, the fewest-actuator basic solution inside Z (or, on the boundary
to within the tolerance, the nearest point on all edges). Every case compiles; no member goes
back to the scalar code. Inputs are read as the scalar reads them (:func:`batch_inputs`): a
desired torque that is not finite gives zeros, unreachable; a NaN or non-positive limit or a NaN
direction offers nothing; limits above ``HUGE`` (inf too) count as ``HUGE``.

Why compiled: the numpy version gathers (members, candidates) arrays per stage and spends most
of its time building temporaries; a loop over members touches each member's few candidates
only (N = 10,000, impedance + cone from step 300: 13.2 → 1.7 CPU ms a step). The scalar's
tuples per sign pattern (``_PATTERNS``) become the global arrays below (numba freezes them into
the kernel), indexed by pattern and candidate, with a count each.
"""

from __future__ import annotations

import itertools

import numpy as np

from pter_lab.batch.compiled_step import inlined, kernel
from pter_lab.batch.control.translators.base import BatchTranslation, batch_inputs
from pter_lab.control.translators.cone import _PATTERNS, HUGE, TIE, TINY, TOL

_NP = 81  # sign patterns: 3⁴
_NE = 8  # edges: two per offering actuator
_NC = max(len(v[3]) for v in _PATTERNS.values())  # candidate bases of the scalar _enumerate (18)


def pattern_index(signs: tuple[int, ...]) -> int:
    """Row of the sign pattern (s_i ∈ {−1, 0, 1}, (4,)) in the tables: base 3, s_0 first."""
    return ((signs[0] + 1) * 27 + (signs[1] + 1) * 9) + ((signs[2] + 1) * 3 + (signs[3] + 1))


def _tables() -> dict[str, np.ndarray]:
    """The scalar ``_PATTERNS`` as fixed-size arrays: per pattern the count of each kind of
    tuple (``*_n``) and the tuples' fields in the scalar's order (unused slots 0)."""
    f = np.zeros
    t = {
        "act_n": f(_NP, np.int64), "act_i": f((_NP, 4), np.int64), "act_r": f((_NP, 4, 3)),  # r1, r2, |r|²
        "pair_n": f(_NP, np.int64), "pair_i": f((_NP, 6, 2), np.int64), "pair_m": f((_NP, 6, 4)),
        "edge_n": f(_NP, np.int64), "edge_k": f((_NP, _NE), np.int64),
        "edge_g": f((_NP, _NE, 6)),  # r_k1, r_k2, |r_k|², n1, n2, |n|
        "edge_fn": f((_NP, _NE), np.int64), "edge_fj": f((_NP, _NE, 4), np.int64),
        "edge_fg": f((_NP, _NE, 4, 3)),  # n·r_j, r_j1, r_j2 of the actuators at capacity
        "comb_n": f(_NP, np.int64), "comb_i": f((_NP, _NC, 2), np.int64), "comb_m": f((_NP, _NC, 4)),
        "comb_fn": f((_NP, _NC), np.int64), "comb_fj": f((_NP, _NC, 4), np.int64),
        "comb_fr": f((_NP, _NC, 4, 2)),  # r_j1, r_j2 of the actuators at capacity
    }  # fmt: skip
    for signs, (act, pairs, edges, combos) in _PATTERNS.items():
        p = pattern_index(signs)
        t["act_n"][p] = len(act)
        for a, (i, r1, r2, nr) in enumerate(act):
            t["act_i"][p, a] = i
            t["act_r"][p, a] = (r1, r2, nr)
        t["pair_n"][p] = len(pairs)
        for q, (ia, ib, *m) in enumerate(pairs):
            t["pair_i"][p, q] = (ia, ib)
            t["pair_m"][p, q] = m
        t["edge_n"][p] = len(edges)
        for e, (k, *g, full) in enumerate(edges):
            t["edge_k"][p, e] = k
            t["edge_g"][p, e] = g
            t["edge_fn"][p, e] = len(full)
            for s, (j, npj, r1, r2) in enumerate(full):
                t["edge_fj"][p, e, s] = j
                t["edge_fg"][p, e, s] = (npj, r1, r2)
        t["comb_n"][p] = len(combos)
        for q, (ia, ib, m11, m12, m21, m22, full) in enumerate(combos):
            t["comb_i"][p, q] = (ia, ib)
            t["comb_m"][p, q] = (m11, m12, m21, m22)
            t["comb_fn"][p, q] = len(full)
            for s, (j, r1, r2) in enumerate(full):
                t["comb_fj"][p, q, s] = j
                t["comb_fr"][p, q, s] = (r1, r2)
    return t


assert all(pattern_index(s) == p for p, s in enumerate(itertools.product((-1, 0, 1), repeat=4)))
_T = _tables()
# module globals, so that numba freezes them into the kernel
_ACT_N, _ACT_I, _ACT_R = _T["act_n"], _T["act_i"], _T["act_r"]
_PAIR_N, _PAIR_I, _PAIR_M = _T["pair_n"], _T["pair_i"], _T["pair_m"]
_EDGE_N, _EDGE_K, _EDGE_G = _T["edge_n"], _T["edge_k"], _T["edge_g"]
_EDGE_FN, _EDGE_FJ, _EDGE_FG = _T["edge_fn"], _T["edge_fj"], _T["edge_fg"]
_COMB_N, _COMB_I, _COMB_M = _T["comb_n"], _T["comb_i"], _T["comb_m"]
_COMB_FN, _COMB_FJ, _COMB_FR = _T["comb_fn"], _T["comb_fj"], _T["comb_fr"]


@inlined
def _fill(a, v):
    """a[:] = v as a plain loop (the slice assignment costs ~40 ns a call in numba)."""
    for j in range(a.shape[0]):
        a[j] = v


@inlined
def _clip0(t, c):
    """The scalar ``0.0 if t <= 0.0 else (c if t > c else t)``."""
    return 0.0 if t <= 0.0 else (c if t > c else t)


@inlined
def _achieved(p, caps):
    """Σ caps_i·r_i over the offering actuators of pattern p (the scalar ``_achieved``): (x, y) N·m."""
    x = 0.0
    y = 0.0
    for a in range(_ACT_N[p]):
        t = caps[_ACT_I[p, a]]
        if t != 0.0:  # the scalar's `if t:` (True for NaN too)
            x += t * _ACT_R[p, a, 0]
            y += t * _ACT_R[p, a, 1]
    return x, y


@kernel
def _project(T1, T2, c, p, use, caps):
    """Capacities (caps, (4,), filled) of the nearest point to (T1, T2) on the edges of pattern
    p marked in ``use`` ((8,) bool, at least one): the scalar ``_project``, candidates in edge
    order, the first kept unless a later one is strictly nearer by the round-off-safe test."""
    best = -1
    bt = 0.0
    b1 = 0.0
    b2 = 0.0
    for e in range(_EDGE_N[p]):
        if not use[e]:
            continue
        p1 = 0.0
        p2 = 0.0
        for s in range(_EDGE_FN[p, e]):
            cj = c[_EDGE_FJ[p, e, s]]
            p1 += cj * _EDGE_FG[p, e, s, 1]
            p2 += cj * _EDGE_FG[p, e, s, 2]
        rk1, rk2, nk = _EDGE_G[p, e, 0], _EDGE_G[p, e, 1], _EDGE_G[p, e, 2]
        t = _clip0(((T1 - p1) * rk1 + (T2 - p2) * rk2) / nk, c[_EDGE_K[p, e]])
        q1 = p1 + t * rk1
        q2 = p2 + t * rk2
        if best < 0 or (q1 - b1) * (q1 + b1 - 2.0 * T1) + (q2 - b2) * (q2 + b2 - 2.0 * T2) < 0.0:
            best = e
            bt = t
            b1 = q1
            b2 = q2
    _fill(caps, 0.0)
    caps[_EDGE_K[p, best]] = bt
    for s in range(_EDGE_FN[p, best]):
        j = _EDGE_FJ[p, best, s]
        caps[j] = c[j]


@inlined
def _pair_times(R1, R2, m, ca, cb, tol):
    """The two times (N·m) of a pair of rays that build R = (R1, R2) through its inverse m (4,)
    (row-major 2×2), clipped to [0, ca] and [0, cb]; ok False when either is off its range by
    more than tol."""
    ta = R1 * m[0] + R2 * m[1]
    tb = R1 * m[2] + R2 * m[3]
    if not (-tol <= ta and ta <= ca + tol and -tol <= tb and tb <= cb + tol):
        return False, 0.0, 0.0
    return True, _clip0(ta, ca), _clip0(tb, cb)


@kernel
def _enumerate(T1, T2, c, p, caps):
    """The scalar ``_enumerate``: the fewest-actuator, then cheapest, basic solution of
    Σ t_i r_i = τ, 0 ≤ t ≤ c for pattern p, written into caps (4,); False when none is feasible."""
    best = -1
    bta = 0.0
    btb = 0.0
    bestn = 5
    bestcost = np.inf
    tie = TIE * (abs(T1) if abs(T1) > abs(T2) else abs(T2))
    for q in range(_COMB_N[p]):
        R1 = T1
        R2 = T2
        cost = 0.0
        nf = _COMB_FN[p, q]
        for s in range(nf):
            cj = c[_COMB_FJ[p, q, s]]
            R1 -= cj * _COMB_FR[p, q, s, 0]
            R2 -= cj * _COMB_FR[p, q, s, 1]
            cost += cj
        tol = TOL * (abs(T1) + abs(T2) + cost)
        ok, ta, tb = _pair_times(R1, R2, _COMB_M[p, q], c[_COMB_I[p, q, 0]], c[_COMB_I[p, q, 1]], tol)
        if ok:
            n = nf + (1 if ta > 0.0 else 0) + (1 if tb > 0.0 else 0)
            cost += ta + tb
            if n < bestn or (n == bestn and cost < bestcost - tie):
                bestn = n
                bestcost = cost
                best = q
                bta = ta
                btb = tb
    if best < 0:
        return False
    _fill(caps, 0.0)
    caps[_COMB_I[p, best, 0]] = bta
    caps[_COMB_I[p, best, 1]] = btb
    for s in range(_COMB_FN[p, best]):
        j = _COMB_FJ[p, best, s]
        caps[j] = c[j]
    return True


@inlined
def _inputs(d, cm, c):
    """The scalar's reading of one member's directions d (4,) and limits cm (4,) (N·m): fills the
    capacities c (4,) (0 off the rays, at most ``HUGE``) and returns the sign pattern's row."""
    p = 0
    for i in range(4):
        ci = cm[i]
        s = 0
        c[i] = 0.0
        if ci > 0.0:  # False for NaN
            ci = ci if ci < HUGE else HUGE
            if d[i] > 0.0:
                s = 1
                c[i] = ci
            elif d[i] < 0.0:
                s = -1
                c[i] = ci
        p = 3 * p + (s + 1)
    return p


@inlined
def _one_ray(T1, T2, c, p, tol, caps):
    """Stage 1: the first single ray that builds τ (always the cheapest); False when none does."""
    for a in range(_ACT_N[p]):
        i = _ACT_I[p, a]
        r1, r2, nr = _ACT_R[p, a, 0], _ACT_R[p, a, 1], _ACT_R[p, a, 2]
        dot = r1 * T1 + r2 * T2
        if dot > 0.0 and abs(r1 * T2 - r2 * T1) <= tol * nr:
            t = dot / nr
            if t <= c[i] + tol:
                caps[i] = t if t < c[i] else c[i]
                return True
    return False


@inlined
def _pair(T1, T2, c, p, tol, scale, caps):
    """Stage 2: the cheapest feasible pair (the first of those within ``TIE``); False when none is."""
    best = -1
    bta = 0.0
    btb = 0.0
    bestcost = np.inf
    tie = TIE * scale
    for q in range(_PAIR_N[p]):
        ok, ta, tb = _pair_times(T1, T2, _PAIR_M[p, q], c[_PAIR_I[p, q, 0]], c[_PAIR_I[p, q, 1]], tol)
        if ok and ta + tb < bestcost - tie:
            bestcost = ta + tb
            best = q
            bta = ta
            btb = tb
    if best < 0:
        return False
    caps[_PAIR_I[p, best, 0]] = bta
    caps[_PAIR_I[p, best, 1]] = btb
    return True


@inlined
def _violated(T1, T2, c, p, tol, use):
    """Marks in use (8,) the edges of pattern p whose half-plane τ violates; True if any."""
    out = False
    for e in range(_NE):
        use[e] = False
    for e in range(_EDGE_N[p]):
        h = 0.0
        for s in range(_EDGE_FN[p, e]):
            h += c[_EDGE_FJ[p, e, s]] * _EDGE_FG[p, e, s, 0]
        if _EDGE_G[p, e, 3] * T1 + _EDGE_G[p, e, 4] * T2 - h > tol * _EDGE_G[p, e, 5]:
            use[e] = True
            out = True
    return out


@inlined
def _member(T1, T2, c, p, caps, use):
    """The scalar ``ConeTranslator.translate`` of one finite member, capacities c (4,) read by
    :func:`_inputs` and pattern row p: fills caps (4,) (N·m); returns reachable."""
    _fill(caps, 0.0)
    scale = abs(T1) if abs(T1) > abs(T2) else abs(T2)
    if scale < TINY:
        return True
    if _ACT_N[p] == 0:
        return False
    tol = TOL * scale
    if _one_ray(T1, T2, c, p, tol, caps):
        return True
    if _pair(T1, T2, c, p, tol, scale, caps):
        return True
    if _ACT_N[p] == 1:  # Z is the segment [0, c·r]: project onto it
        i = _ACT_I[p, 0]
        r1, r2, nr = _ACT_R[p, 0, 0], _ACT_R[p, 0, 1], _ACT_R[p, 0, 2]
        caps[i] = _clip0((r1 * T1 + r2 * T2) / nr, c[i])
        return False
    if _violated(T1, T2, c, p, tol, use):
        _project(T1, T2, c, p, use, caps)
        return False
    if not (_COMB_N[p] > 0 and _enumerate(T1, T2, c, p, caps)):  # on the boundary: its nearest point
        _fill(use, True)
        _project(T1, T2, c, p, use, caps)
    return True


@kernel
def translate_members(T1, T2, finite, d, cm, caps, achieved, reachable):
    """The scalar ``ConeTranslator`` member by member, into caps (N, 4) (N·m), achieved (N, 2)
    (N·m) and reachable (N,) bool. T1, T2: (N,) desired torques (N·m), finite (N,) bool (a
    member with False gets zeros, unreachable, as the scalar); d: (N, 4) signs; cm: (N, 4) N·m."""
    c = np.empty(4)
    cap = np.empty(4)  # a local buffer, copied out: ~8 % faster than working on a view of caps
    use = np.empty(_NE, dtype=np.bool_)
    for m in range(T1.shape[0]):
        if finite[m]:
            p = _inputs(d[m], cm[m], c)
            reachable[m] = _member(T1[m], T2[m], c, p, cap, use)
            achieved[m, 0], achieved[m, 1] = _achieved(p, cap)
        else:
            _fill(cap, 0.0)
            achieved[m, 0] = 0.0
            achieved[m, 1] = 0.0
            reachable[m] = False
        for j in range(4):
            caps[m, j] = cap[j]


def translate(tau_desired: np.ndarray, directions: np.ndarray, c_max: np.ndarray) -> BatchTranslation:
    """Capacities (N·m, (N, 4)) realising ``tau_desired`` (N·m, (N, 2)) on the rays fixed by
    ``directions`` ((N, 4) signs) within ``c_max`` (N·m, (N, 4) or (4,)), by the kernel."""
    n, d, cm, T1, T2, finite = batch_inputs(tau_desired, directions, c_max)
    # contiguous float64 inputs: one compiled signature whatever the caller passes
    as_c = np.ascontiguousarray
    T1, T2, d, cm = (as_c(a, dtype=np.float64) for a in (T1, T2, d, cm))
    caps = np.empty((n, 4))
    achieved = np.empty((n, 2))
    reachable = np.empty(n, dtype=bool)
    translate_members(T1, T2, as_c(finite), d, cm, caps, achieved, reachable)
    return BatchTranslation(caps, achieved, reachable)
