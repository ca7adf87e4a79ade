"""``cone`` for N members: the paper's torque translation algorithm, the scalar
:mod:`pter_lab.control.translators.cone` step by step on arrays.

The zonogon's combinatorics depend only on the pattern of ray signs (3⁴ = 81 patterns). The
scalar module precomputes them per pattern (``_PATTERNS``: the offering actuators, the pair
inverses, the edges with their outer normals and full-capacity sets, the candidate bases of
the three- and four-actuator decompositions); here the same tuples are laid out as (81, …)
arrays and gathered per member by its pattern, so every stage runs on (members, candidates)
arrays with the scalar's arithmetic in the scalar's order and its tolerances (``TOL``, ``TIE``,
``TINY``, ``HUGE`` imported from it):

1. the single rays (the first feasible one wins);
2. the pairs (the cheapest feasible one; costs within ``TIE`` of the best so far do not
   replace it, as in the scalar loop);
3. one offering actuator: the projection onto its segment;
4. outside Z: the nearest point on the violated edges (candidates compared in edge order by
   the scalar's round-off-safe test);
5. inside Z with three or four actuators: the fewest-actuator, then cheapest, basic solution;
   on the boundary to within the tolerance, the nearest point on all edges.

Sums the scalar code accumulates over a subset of actuators are written as the same sums in
the same order with the absent terms exactly 0 (x + 0 = x), so nothing is reassociated.

When :func:`pter_lab.batch.compiled_step.enabled` (numba), ``translate`` runs the compiled
member loop of :mod:`pter_lab.batch.control.translators.cone_compiled` instead; this numpy code
is the fallback without numba.
"""

from __future__ import annotations

import itertools

import numpy as np

from pter_lab.batch import compiled_step
from pter_lab.batch.control.translators import cone_compiled
from pter_lab.batch.control.translators.base import BatchTranslation, batch_inputs
from pter_lab.control.translators.cone import _PATTERNS, HUGE, TIE, TINY, TOL
from pter_lab.physics.friction import A_COLS

_A1 = np.array([a[0] for a in A_COLS])
_A2 = np.array([a[1] for a in A_COLS])
_PAIRS = tuple(itertools.combinations(range(4), 2))
_PA = np.array([p[0] for p in _PAIRS])
_PB = np.array([p[1] for p in _PAIRS])
_NE = 8  # edges: two per offering actuator
_NC = max(len(v[3]) for v in _PATTERNS.values())  # candidate bases of _enumerate (18)
_POW3 = np.array([1, 3, 9, 27])
_NR = _A1 * _A1 + _A2 * _A2


def _pattern_index(signs: tuple[int, ...]) -> int:
    return sum((s + 1) * 3**i for i, s in enumerate(signs))


def _tables() -> dict[str, np.ndarray]:
    """The scalar ``_PATTERNS`` as arrays indexed by pattern (``_pattern_index``)."""
    t = {
        "pair_m": np.zeros((81, 6, 4)),
        "pair_ok": np.zeros((81, 6), dtype=bool),
        "e_ok": np.zeros((81, _NE), dtype=bool),
        "e_k": np.zeros((81, _NE), dtype=np.int64),
        "e_r1": np.zeros((81, _NE)),
        "e_r2": np.zeros((81, _NE)),
        "e_nk": np.ones((81, _NE)),
        "e_n1": np.zeros((81, _NE)),
        "e_n2": np.zeros((81, _NE)),
        "e_nn": np.ones((81, _NE)),
        "e_wh": np.zeros((81, _NE, 4)),  # n·r_j for j at capacity, else 0
        "e_w1": np.zeros((81, _NE, 4)),  # r_j1 for j at capacity, else 0
        "e_w2": np.zeros((81, _NE, 4)),
        "e_full": np.zeros((81, _NE, 4), dtype=bool),
        "c_ok": np.zeros((81, _NC), dtype=bool),
        "c_ia": np.zeros((81, _NC), dtype=np.int64),
        "c_ib": np.zeros((81, _NC), dtype=np.int64),
        "c_m": np.zeros((81, _NC, 4)),
        "c_w1": np.zeros((81, _NC, 4)),
        "c_w2": np.zeros((81, _NC, 4)),
        "c_full": np.zeros((81, _NC, 4), dtype=bool),
        "c_nfull": np.zeros((81, _NC), dtype=np.int64),
    }
    for signs, (_act, pairs, edges, combos) in _PATTERNS.items():
        p = _pattern_index(signs)
        for ia, ib, m11, m12, m21, m22 in pairs:
            col = _PAIRS.index((ia, ib))
            t["pair_m"][p, col] = (m11, m12, m21, m22)
            t["pair_ok"][p, col] = True
        for e, (k, rk1, rk2, nk, n1, n2, nn, full) in enumerate(edges):
            t["e_ok"][p, e] = True
            t["e_k"][p, e] = k
            t["e_r1"][p, e], t["e_r2"][p, e], t["e_nk"][p, e] = rk1, rk2, nk
            t["e_n1"][p, e], t["e_n2"][p, e], t["e_nn"][p, e] = n1, n2, nn
            for j, npj, r1, r2 in full:
                t["e_wh"][p, e, j], t["e_w1"][p, e, j], t["e_w2"][p, e, j] = npj, r1, r2
                t["e_full"][p, e, j] = True
        for q, (ia, ib, m11, m12, m21, m22, full) in enumerate(combos):
            t["c_ok"][p, q] = True
            t["c_ia"][p, q], t["c_ib"][p, q] = ia, ib
            t["c_m"][p, q] = (m11, m12, m21, m22)
            t["c_nfull"][p, q] = len(full)
            for j, r1, r2 in full:
                t["c_w1"][p, q, j], t["c_w2"][p, q, j] = r1, r2
                t["c_full"][p, q, j] = True
    return t


_T = _tables()
# the edge data gathered per member in one go: (81, 20, 8) = r1, r2, |r|², n1, n2, |n|, k, ok,
# then n·r_j, r_j1, r_j2 (j = 0..3) of the actuators at capacity (0 for the others)
_E = np.ascontiguousarray(
    np.stack(
        [*(_T[f] for f in ("e_r1", "e_r2", "e_nk", "e_n1", "e_n2", "e_nn")),
         _T["e_k"].astype(float), _T["e_ok"].astype(float),
         *np.moveaxis(_T["e_wh"], -1, 0), *np.moveaxis(_T["e_w1"], -1, 0), *np.moveaxis(_T["e_w2"], -1, 0)],
        axis=1,
    )
)  # fmt: skip


def _sum4(w: np.ndarray) -> np.ndarray:
    """w[..., 0] + w[..., 1] + w[..., 2] + w[..., 3], in that order (the scalar loop's)."""
    return ((w[..., 0] + w[..., 1]) + w[..., 2]) + w[..., 3]


def _clip0(t: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The scalar ``0.0 if t <= 0.0 else (c if t > c else t)``."""
    return np.where(t <= 0.0, 0.0, np.where(t > c, c, t))


class BatchConeTranslator:
    """The scalar ``ConeTranslator`` for N members (module docstring); stateless."""

    name = "cone"

    def translate(self, tau_desired: np.ndarray, directions: np.ndarray, c_max: np.ndarray) -> BatchTranslation:
        """Capacities (N·m, (N, 4)) realising ``tau_desired`` (N·m, (N, 2)) on the rays fixed by
        ``directions`` ((N, 4) signs) within ``c_max`` (N·m, (N, 4) or (4,))."""
        if compiled_step.enabled():
            return cone_compiled.translate(tau_desired, directions, c_max)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # as Python floats do
            return self._translate(tau_desired, directions, c_max)

    def _translate(self, tau_desired, directions, c_max) -> BatchTranslation:
        n, d, cm, T1, T2, finite = batch_inputs(tau_desired, directions, c_max)
        cpos = cm > 0.0  # False for NaN
        pos = cpos & (d > 0.0)
        neg = cpos & (d < 0.0)
        act = pos | neg
        sg = pos - neg.astype(float)
        c = np.minimum(cm, HUGE)
        c[~act] = 0.0
        r1 = -sg * _A1
        r2 = -sg * _A2
        nr = np.abs(sg) * _NR  # r1² + r2², exactly (1 or 2)
        nact = act.sum(axis=1)
        a1, a2 = np.abs(T1), np.abs(T2)
        scale = np.where(a1 > a2, a1, a2)
        tol = TOL * scale
        caps = np.zeros((n, 4))
        reach = finite & (scale < TINY)
        pending = finite & ~reach & (nact > 0)
        # 1. one ray (the first feasible one)
        dot = r1 * T1[:, None] + r2 * T2[:, None]
        t = dot / nr
        ok = (
            act
            & (dot > 0.0)
            & (np.abs(r1 * T2[:, None] - r2 * T1[:, None]) <= tol[:, None] * nr)
            & (t <= c + tol[:, None])
            & pending[:, None]
        )
        has = ok.any(axis=1)
        if has.any():
            r = np.flatnonzero(has)
            i = np.argmax(ok[r], axis=1)
            ti, ci = t[r, i], c[r, i]
            caps[r, i] = np.where(ti < ci, ti, ci)
            reach |= has
            pending &= ~has
        rest = np.flatnonzero(pending)
        if rest.size:
            pat = ((sg[rest] + 1.0) @ _POW3).astype(np.int64)
            sub = self._rest(T1[rest], T2[rest], c[rest], nact[rest], scale[rest], tol[rest], pat, r1[rest], r2[rest],
                             nr[rest], act[rest])  # fmt: skip
            caps[rest], reach[rest] = sub
        # Σ caps_i r_i in actuator order; the terms left out are ±0 (r_i1 = 0 for brake 2,
        # r_i2 = 0 for brake 1, caps 0 off the rays), which the scalar sum does not see either
        cr1 = caps * r1
        cr2 = caps * r2
        x = (cr1[:, 0] + cr1[:, 2]) + cr1[:, 3]
        y = (cr2[:, 1] + cr2[:, 2]) + cr2[:, 3]
        return BatchTranslation(caps, np.stack((x, y), axis=1), reach)

    def _rest(self, T1, T2, c, nact, scale, tol, pat, r1, r2, nr, act):
        """Stages 2–5 for the members no single ray serves: (capacities (M, 4), reachable (M,))."""
        m = T1.shape[0]
        caps = np.zeros((m, 4))
        reach = np.zeros(m, dtype=bool)
        rows = np.arange(m)
        # 2. the cheapest feasible pair (the first of those within TIE)
        pm = _T["pair_m"].take(pat, axis=0)
        ta = T1[:, None] * pm[..., 0] + T2[:, None] * pm[..., 1]
        tb = T1[:, None] * pm[..., 2] + T2[:, None] * pm[..., 3]
        ca, cb = c[:, _PA], c[:, _PB]
        tl = tol[:, None]
        feas = _T["pair_ok"][pat] & (-tl <= ta) & (ta <= ca + tl) & (-tl <= tb) & (tb <= cb + tl)
        ta = _clip0(ta, ca)
        tb = _clip0(tb, cb)
        tie = TIE * scale
        best = np.full(m, np.inf)
        col = np.zeros(m, dtype=np.int64)
        for p in range(len(_PAIRS)):
            cost = ta[:, p] + tb[:, p]
            better = feas[:, p] & (cost < best - tie)
            best = np.where(better, cost, best)
            col = np.where(better, p, col)
        done = best < np.inf
        if done.any():
            r = rows[done]
            k = col[done]
            caps[r, _PA[k]] = ta[r, k]
            caps[r, _PB[k]] = tb[r, k]
            reach[r] = True
        # 3. one offering actuator: Z is the segment [0, c·r]
        seg = ~done & (nact == 1)
        if seg.any():
            r = rows[seg]
            i = np.argmax(act[r], axis=1)
            caps[r, i] = _clip0((r1[r, i] * T1[r] + r2[r, i] * T2[r]) / nr[r, i], c[r, i])
        # 4. outside Z: the nearest point on the violated edges
        left = rows[~done & ~seg]
        if left.size:
            Ta, Tb, cl, pl, tl = T1[left], T2[left], c[left], pat[left], tol[left]
            ed = _Edges(Ta, Tb, cl, pl)
            viol = ed.ok & (ed.n1 * Ta[:, None] + ed.n2 * Tb[:, None] - ed.h > tl[:, None] * ed.nn)
            out = viol.any(axis=1)
            if out.any():
                caps[left[out]] = ed.nearest(viol)[out]
            # 5. inside Z with three or four actuators (or on its boundary)
            inside = ~out
            if inside.any():
                q = np.flatnonzero(inside)
                found, fcaps = self._enumerate(Ta[q], Tb[q], cl[q], pl[q], scale[left[q]])
                fb = ~found
                if fb.any():  # on the boundary to within the tolerance: its nearest point
                    fcaps[fb] = ed.nearest(ed.ok)[q[fb]]
                caps[left[q]] = fcaps
                reach[left[q]] = True
        return caps, reach

    @staticmethod
    def _enumerate(T1, T2, c, pat, scale):
        """The scalar ``_enumerate`` for each member: (found (M,), capacities (M, 4))."""
        m = T1.shape[0]
        full = _T["c_full"][pat]
        cw = c[:, None, :]
        w1 = cw * _T["c_w1"][pat]
        w2 = cw * _T["c_w2"][pat]
        R1 = (((T1[:, None] - w1[..., 0]) - w1[..., 1]) - w1[..., 2]) - w1[..., 3]
        R2 = (((T2[:, None] - w2[..., 0]) - w2[..., 1]) - w2[..., 2]) - w2[..., 3]
        cost = _sum4(np.where(full, cw, 0.0))
        tol = TOL * (np.abs(T1)[:, None] + np.abs(T2)[:, None] + cost)
        mm = _T["c_m"][pat]
        ta = R1 * mm[..., 0] + R2 * mm[..., 1]
        tb = R1 * mm[..., 2] + R2 * mm[..., 3]
        ia, ib = _T["c_ia"][pat], _T["c_ib"][pat]
        ca = np.take_along_axis(c, ia, axis=1)
        cb = np.take_along_axis(c, ib, axis=1)
        feas = _T["c_ok"][pat] & (-tol <= ta) & (ta <= ca + tol) & (-tol <= tb) & (tb <= cb + tol)
        ta = _clip0(ta, ca)
        tb = _clip0(tb, cb)
        count = _T["c_nfull"][pat] + (ta > 0.0) + (tb > 0.0)
        cost = cost + (ta + tb)
        tie = TIE * scale
        bestn = np.full(m, 5)
        bestc = np.full(m, np.inf)
        col = np.zeros(m, dtype=np.int64)
        for q in range(_NC):
            nq, cq = count[:, q], cost[:, q]
            better = feas[:, q] & ((nq < bestn) | ((nq == bestn) & (cq < bestc - tie)))
            bestn = np.where(better, nq, bestn)
            bestc = np.where(better, cq, bestc)
            col = np.where(better, q, col)
        rows = np.arange(m)
        caps = np.where(full[rows, col], c, 0.0)
        caps[rows, ia[rows, col]] = ta[rows, col]
        caps[rows, ib[rows, col]] = tb[rows, col]
        return bestn < 5, caps


class _Edges:
    """The edges of each member's zonogon (the scalar edge tuples, gathered by pattern), with
    their full-capacity points P0 and the half-plane offsets h = n·P0."""

    def __init__(self, T1, T2, c, pat) -> None:
        self.T1, self.T2, self.c = T1, T2, c
        e = _E.take(pat, axis=0)  # (M, 20, 8)
        self.r1, self.r2, self.nk, self.n1, self.n2, self.nn = (e[:, i] for i in range(6))
        self.k = e[:, 6].astype(np.int64)
        self.ok = e[:, 7] > 0.0
        self.full = _T["e_full"].take(pat, axis=0)
        c0, c1, c2, c3 = (c[:, j, None] for j in range(4))
        self.h = ((c0 * e[:, 8] + c1 * e[:, 9]) + c2 * e[:, 10]) + c3 * e[:, 11]
        self.p1 = ((c0 * e[:, 12] + c1 * e[:, 13]) + c2 * e[:, 14]) + c3 * e[:, 15]
        self.p2 = ((c0 * e[:, 16] + c1 * e[:, 17]) + c2 * e[:, 18]) + c3 * e[:, 19]

    def nearest(self, use: np.ndarray) -> np.ndarray:
        """Capacities (M, 4) of the nearest point to τ on the edges marked in ``use`` (M, 8)
        (the scalar ``_project``: the first candidate, then any strictly nearer one)."""
        T1, T2 = self.T1[:, None], self.T2[:, None]
        ck = np.take_along_axis(self.c, self.k, axis=1)
        t = _clip0(((T1 - self.p1) * self.r1 + (T2 - self.p2) * self.r2) / self.nk, ck)
        q1 = self.p1 + t * self.r1
        q2 = self.p2 + t * self.r2
        m = T1.shape[0]
        have = np.zeros(m, dtype=bool)
        b1 = np.zeros(m)
        b2 = np.zeros(m)
        col = np.zeros(m, dtype=np.int64)
        t1, t2 = self.T1, self.T2
        for e in range(_NE):
            x, y = q1[:, e], q2[:, e]
            better = use[:, e] & (~have | ((x - b1) * (x + b1 - 2.0 * t1) + (y - b2) * (y + b2 - 2.0 * t2) < 0.0))
            b1 = np.where(better, x, b1)
            b2 = np.where(better, y, b2)
            col = np.where(better, e, col)
            have |= use[:, e]
        rows = np.arange(m)
        caps = np.where(self.full[rows, col], self.c, 0.0)
        caps[rows, self.k[rows, col]] = t[rows, col]
        return caps
