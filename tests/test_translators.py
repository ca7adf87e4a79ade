"""Torque translators (pter_lab.control.translators): cone, geometric, naive.

References are independent of the code under test: numpy/scipy (lsq_linear, linprog),
brute-force enumeration, and exact certificates (the variational inequality of a nearest
point, checked against every corner of the zonogon).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog, lsq_linear

from pter_lab.control.translators import TRANSLATORS, get_translator
from pter_lab.control.translators.base import Translation
from pter_lab.control.translators.cone import TINY
from pter_lab.errors import InputError
from pter_lab.physics.friction import A_COLS

A = np.array(A_COLS, dtype=float).T  # (2, 4)
CONE = TRANSLATORS["cone"]
GEOM = TRANSLATORS["geometric"]
NAIVE = TRANSLATORS["naive"]


# ---------------------------------------------------------------- reference helpers


def sgn(d: float) -> float:
    return 1.0 if d > 0 else (-1.0 if d < 0 else 0.0)


def rays(directions) -> np.ndarray:
    """(2, 4): column i is the torque ray r_i = −d_i·a_i (zero for d_i = 0)."""
    return A * np.array([-sgn(d) for d in directions])


def caps_bound(c_max) -> np.ndarray:
    return np.array([c if c > 0 else 0.0 for c in c_max], dtype=float)


def active(directions, c_max) -> list[int]:
    return [i for i in range(4) if sgn(directions[i]) != 0 and c_max[i] > 0]


def scale_of(tau) -> float:
    return max(abs(tau[0]), abs(tau[1]))


def corners(directions, c_max) -> np.ndarray:
    """All points Σ t_i r_i with t_i ∈ {0, c_i} (the zonogon's vertices are among them), (k, 2)."""
    R = rays(directions)
    c = caps_bound(c_max)
    act = active(directions, c_max)
    pts = []
    for bits in itertools.product((0, 1), repeat=len(act)):
        t = np.zeros(4)
        for b, i in zip(bits, act, strict=True):
            t[i] = c[i] * b
        pts.append(R @ t)
    return np.array(pts)


def depth_in_z(tau, directions, c_max) -> float:
    """How far ``tau`` lies inside the zonogon Z, from its nearest edge (0 outside it or on a
    Z with no inside: a segment or a point); by the convex hull of its corners."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(corners(directions, c_max))
    except (QhullError, ValueError):  # fewer than 3 corners, or all on one line
        return 0.0
    return max(0.0, -float(np.max(hull.equations[:, :2] @ np.asarray(tau, float) + hull.equations[:, 2])))


def nearest_lsq(tau, directions, c_max) -> np.ndarray:
    """Nearest point of the zonogon by scipy's bounded least squares (BVLS)."""
    act = active(directions, c_max)
    if not act:
        return np.zeros(2)
    k = _normaliser(tau, c_max)
    act = [i for i in act if c_max[i] / k > 0]
    if not act:
        return np.zeros(2)
    R = rays(directions)[:, act]
    c = caps_bound(c_max)[act] / k
    res = lsq_linear(R, np.asarray(tau, float) / k, bounds=(np.zeros(len(act)), c), method="bvls", tol=1e-14)
    return (R @ res.x) * k


def bounds_signed(directions, c_max) -> list[tuple[float, float]]:
    out = []
    for d, c in zip(directions, caps_bound(c_max), strict=True):
        s = sgn(d)
        out.append((-c, 0.0) if s > 0 else ((0.0, c) if s < 0 else (0.0, 0.0)))
    return out


# HiGHS's default feasibility tolerance (1e-7) would call τ = (1, 6e-8) from brake 1 alone feasible
HIGHS_TIGHT = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


def _normaliser(tau, c_max) -> float:
    """A positive scale for the scipy references (their tolerances are absolute)."""
    m = max([abs(tau[0]), abs(tau[1])] + [c for c in c_max if c > 0])
    return m if m > 0 else 1.0


def lp_min_cost(tau, directions, c_max, subset=None):
    """min Σ|τ_i| s.t. A τ = tau, τ_i in its signed interval (only ``subset`` nonzero): (status, cost).

    Solved on the problem scaled to unit size (the LP is scale invariant; HiGHS's tolerances
    are absolute).
    """
    k = _normaliser(tau, c_max)
    b = [(lo / k, hi / k) for lo, hi in bounds_signed(directions, c_max)]
    if subset is not None:
        b = [bi if i in subset else (0.0, 0.0) for i, bi in enumerate(b)]
    cost = [-sgn(d) for d in directions]
    res = linprog(cost, A_eq=A, b_eq=np.asarray(tau, float) / k, bounds=b, method="highs", options=HIGHS_TIGHT)
    return res.status, (res.fun * k if res.status == 0 else math.inf)


def lp_violation(tau, directions, c_max) -> float:
    """Phase-1 LP: least Σ|A τ − tau| over τ in its box (0 iff the LP is feasible), in units
    of the problem's scale (max of |tau_j| and the capacities)."""
    k = _normaliser(tau, c_max)
    b = [(lo / k, hi / k) for lo, hi in bounds_signed(directions, c_max)] + [(0.0, None)] * 4
    aeq = np.hstack([A, np.eye(2), -np.eye(2)])
    res = linprog(
        [0, 0, 0, 0, 1, 1, 1, 1],
        A_eq=aeq,
        b_eq=np.asarray(tau, float) / k,
        bounds=b,
        method="highs",
        options=HIGHS_TIGHT,
    )
    assert res.status == 0
    return res.fun


def brute_pairs(tau, directions, c_max, tol):
    """Feasible singles and pairs by brute force: list of (cost, support)."""
    R = rays(directions)
    c = caps_bound(c_max)
    T = np.asarray(tau, float)
    act = active(directions, c_max)
    out = []
    for i in act:
        r = R[:, i]
        t = r @ T / (r @ r)
        if -tol <= t <= c[i] + tol and np.linalg.norm(t * r - T) <= tol:
            out.append((max(t, 0.0), (i,)))
    for i, j in itertools.combinations(act, 2):
        t = np.linalg.solve(R[:, [i, j]], T)
        if np.all(t >= -tol) and t[0] <= c[i] + tol and t[1] <= c[j] + tol:
            out.append((float(np.clip(t, 0, None).sum()), (i, j)))
    return out


def check_common(tr: Translation, tau, directions, c_max) -> None:
    """Invariants every translator keeps."""
    caps = np.array(tr.capacities, dtype=float)
    assert caps.shape == (4,) and len(tr.tau_achieved) == 2
    assert np.all(np.isfinite(caps)) and all(math.isfinite(x) for x in tr.tau_achieved)
    assert np.all(caps >= 0.0)
    assert np.all(caps <= caps_bound(c_max))
    for i, d in enumerate(directions):
        if sgn(d) == 0:
            assert caps[i] == 0.0, "an actuator with no slip sign must not be commanded"
        else:  # the torque it gives, −d_i·cap_i, never has positive power (torque·slip ≤ 0)
            assert (-sgn(d) * caps[i]) * sgn(d) <= 0.0
    # honest: the reported torque is the one the capacities give on the rays
    ach = rays(directions) @ caps
    s = scale_of(tau) + caps.sum()
    assert np.allclose(tr.tau_achieved, ach, rtol=0, atol=1e-12 * s + 1e-300)
    if scale_of(tau) < TINY:  # a zero desired torque
        assert tr.reachable and tr.capacities == (0.0,) * 4
    if tr.reachable:
        err = np.abs(np.asarray(tr.tau_achieved) - np.asarray(tau, float)).max()
        assert err <= 1e-12 * s or (scale_of(tau) < TINY and tr.tau_achieved == (0.0, 0.0)), err


# ---------------------------------------------------------------- strategies

signs = st.sampled_from([-1.0, 0.0, 1.0])
dirs4 = st.tuples(signs, signs, signs, signs)
cap = st.one_of(st.just(0.0), st.floats(0.0, 10.0), st.integers(0, 12).map(lambda k: k / 4))
caps4 = st.tuples(cap, cap, cap, cap)
torque = st.one_of(st.just(0.0), st.floats(-20.0, 20.0), st.integers(-40, 40).map(lambda k: k / 4))
tau2 = st.tuples(torque, torque)


# ---------------------------------------------------------------- registry


def test_registry_names_and_unknown():
    assert set(TRANSLATORS) == {"cone", "geometric", "naive"}
    for name, tr in TRANSLATORS.items():
        assert tr.name == name
        assert get_translator(name) is tr
    with pytest.raises(InputError) as ei:
        get_translator("pinv")
    e = ei.value
    assert (e.source, e.field, e.found, e.expected) == (
        "Python call",
        "translator",
        "pinv",
        "one of: cone, geometric, naive",
    )


# ---------------------------------------------------------------- all translators


@pytest.mark.parametrize("name", ["cone", "geometric", "naive"])
@settings(max_examples=400, deadline=None)
@given(tau=tau2, directions=dirs4, c_max=caps4)
def test_common_invariants(name, tau, directions, c_max):
    check_common(TRANSLATORS[name].translate(tau, directions, c_max), tau, directions, c_max)


@pytest.mark.parametrize("name", ["cone", "geometric", "naive"])
def test_degenerate_cases(name):
    tr = TRANSLATORS[name]
    full = (6.0, 6.0, 6.0, 6.0)
    # all directions zero: nothing can be commanded
    r = tr.translate((1.0, -2.0), (0, 0, 0, 0), full)
    assert r.capacities == (0.0,) * 4 and r.tau_achieved == (0.0, 0.0) and not r.reachable
    # zero capacities
    r = tr.translate((1.0, -2.0), (1, -1, 1, -1), (0.0,) * 4)
    assert r.capacities == (0.0,) * 4 and not r.reachable
    # zero desired torque: reachable with nothing
    r = tr.translate((0.0, 0.0), (1, -1, 1, -1), full)
    assert r.capacities == (0.0,) * 4 and r.tau_achieved == (0.0, 0.0) and r.reachable
    # non-finite desired torque: all off
    r = tr.translate((math.nan, 1.0), (1, -1, 1, -1), full)
    assert r.capacities == (0.0,) * 4 and not r.reachable
    # tiny capacities
    tiny = (1e-300, 1e-300, 1e-300, 1e-300)
    r = tr.translate((1e-300, 0.0), (-1, -1, -1, -1), tiny)
    check_common(r, (1e-300, 0.0), (-1, -1, -1, -1), tiny)
    # unlimited capacity: finite answers
    for tau in ((1.0, 2.0), (-7.0, 3.0), (0.0, -1.0)):
        r = tr.translate(tau, (1, -1, 1, -1), (math.inf,) * 4)
        check_common(r, tau, (1, -1, 1, -1), (math.inf,) * 4)
        r = tr.translate(tau, (-1, 0, 0, 0), (math.inf, 1.0, 1.0, 1.0))
        check_common(r, tau, (-1, 0, 0, 0), (math.inf, 1.0, 1.0, 1.0))
    # a single brake along its own ray (naive keeps only the pseudo-inverse's third of it)
    r = tr.translate((-2.0, 0.0), (1, 0, 0, 0), full)
    if name == "naive":
        assert r.capacities == (2.0 / 3.0, 0.0, 0.0, 0.0) and not r.reachable
        return
    assert r.capacities == (2.0, 0.0, 0.0, 0.0) and r.tau_achieved == (-2.0, 0.0) and r.reachable


# ---------------------------------------------------------------- cone


def inside_problem():
    """A desired torque built from t strictly inside the capacity box (so inside Z)."""
    return st.tuples(
        dirs4,
        st.tuples(*[st.floats(0.1, 10.0)] * 4),
        st.tuples(*[st.floats(0.01, 0.99)] * 4),
    )


def dyadic_inside_problem():
    """Exactly representable problems: t on a grid that includes the box corners."""
    return st.tuples(
        dirs4,
        st.tuples(*[st.integers(0, 8)] * 4),
        st.tuples(*[st.integers(0, 8)] * 4),
    )


def check_cone_inside(tau, directions, c_max):
    r = CONE.translate(tau, directions, c_max)
    check_common(r, tau, directions, c_max)
    assert r.reachable
    caps = np.array(r.capacities)
    nnz = int(np.count_nonzero(caps))
    s = scale_of(tau)
    tol = 1e-9 * max(s, 1e-300)
    feas = brute_pairs(tau, directions, c_max, tol)
    strict = brute_pairs(tau, directions, c_max, -tol)  # feasible with a margin
    if strict:
        assert nnz <= 2
    if feas and nnz <= 2:
        assert caps.sum() <= min(f[0] for f in feas) + tol
    if s < TINY:
        assert nnz == 0
    elif not feas:
        assert nnz >= 3
        # fewest actuators, then cheapest: no triple is cheaper than the chosen support
        best3 = min(lp_min_cost(tau, directions, c_max, set(sub))[1] for sub in itertools.combinations(range(4), 3))
        if nnz == 3:
            assert caps.sum() <= best3 + 1e-8 * (1 + s)
        else:
            assert best3 == math.inf
    return nnz


@settings(max_examples=600, deadline=None)
@given(inside_problem())
def test_cone_inside_exact_and_cheapest(prob):
    directions, c_max, u = prob
    t = np.array(u) * np.array(c_max)
    tau = tuple(float(x) for x in rays(directions) @ t)
    check_cone_inside(tau, directions, c_max)


@settings(max_examples=600, deadline=None)
@given(dyadic_inside_problem())
def test_cone_inside_exact_dyadic(prob):
    directions, ck, tk = prob
    c_max = tuple(k / 4 for k in ck)
    t = np.minimum(np.array(tk) / 4, c_max)
    tau = tuple(float(x) for x in rays(directions) @ t)  # exact: small dyadic numbers
    check_cone_inside(tau, directions, c_max)


def test_cone_needs_three_when_capacity_limited():
    # r1, r2, r4 of capacity 1: τ = (2, 1.5) needs all three, no pair reaches it
    r = CONE.translate((2.0, 1.5), (-1, -1, 0, -1), (1.0, 1.0, 1.0, 1.0))
    assert r.reachable and r.capacities == (1.0, 0.5, 0.0, 1.0) and r.tau_achieved == (2.0, 1.5)


def test_cone_prefers_cheapest_pair():
    # (1, 0.3) from r1 and r4 costs 1.0, from r1 and r2 costs 1.3
    r = CONE.translate((1.0, 0.3), (-1, -1, 1, -1), (6.0,) * 4)
    assert r.capacities == pytest.approx((0.7, 0.0, 0.0, 0.3), abs=1e-15) and r.reachable
    # the diagonal: one clutch (cost 1) rather than both brakes (cost 2)
    r = CONE.translate((1.0, 1.0), (-1, -1, 0, -1), (6.0,) * 4)
    assert r.capacities == (0.0, 0.0, 0.0, 1.0)


def check_cone_nearest(tau, directions, c_max):
    r = CONE.translate(tau, directions, c_max)
    check_common(r, tau, directions, c_max)
    if scale_of(tau) < TINY:
        return r
    p = np.asarray(r.tau_achieved)
    T = np.asarray(tau, float)
    s = max(1.0, scale_of(tau), float(caps_bound(c_max).sum()))
    # certificate: p is the nearest point of Z iff (T − p)·(z − p) ≤ 0 for every z in Z
    # (enough: every corner, the vertices being among them); as a cosine, so that a p
    # off along the boundary (a second-order change of distance) is caught too
    z = corners(directions, c_max) - p
    zn = np.linalg.norm(z, axis=1)
    far = zn > 1e-7 * s
    e = np.linalg.norm(T - p)
    assert np.all(z[far] @ (T - p) <= 1e-9 * zn[far] * e + 1e-12 * s * s)
    # and scipy's bounded least squares agrees
    q = nearest_lsq(tau, directions, c_max)
    assert np.linalg.norm(p - q) <= 1e-9 * s
    dist = np.linalg.norm(T - q)
    if dist > 1e-9 * s:
        assert not r.reachable
    if r.reachable:
        assert dist <= 1e-9 * s
    return r


@settings(max_examples=800, deadline=None)
@given(tau=tau2, directions=dirs4, c_max=caps4)
def test_cone_nearest_point(tau, directions, c_max):
    check_cone_nearest(tau, directions, c_max)


def test_cone_nearest_point_random_sample():
    rng = np.random.default_rng(7)
    outside = 0
    for _ in range(3000):
        directions = tuple(float(x) for x in rng.choice([-1.0, 0.0, 1.0], 4, p=[0.4, 0.2, 0.4]))
        c_max = tuple(float(x) for x in rng.uniform(0, 6, 4))
        tau = tuple(float(x) for x in rng.uniform(-15, 15, 2))
        outside += not check_cone_nearest(tau, directions, c_max).reachable
    assert outside > 500  # the sample does exercise the projection


def test_cone_projection_known():
    # only the direct clutch can give −x (ray (−1, 1)): projection onto it
    r = CONE.translate((-5.0, 0.3), (-1, -1, 1, -1), (6.0,) * 4)
    assert not r.reachable
    assert r.capacities == pytest.approx((0.0, 0.0, 2.65, 0.0), abs=1e-14)
    # beyond the far corner of the box of the two brakes
    r = CONE.translate((3.0, 4.0), (-1, -1, 0, 0), (1.0, 2.0, 6.0, 6.0))
    assert not r.reachable and r.capacities == (1.0, 2.0, 0.0, 0.0) and r.tau_achieved == (1.0, 2.0)


def test_cone_projection_short_edge():
    # a tiny edge at the nearest vertex: squared distances tie in floating point, the exact
    # nearest point is the origin (the direct clutch's short edge leads away from it)
    r = CONE.translate((-6.0, -6.0), (-1, -1, -1, -1), (1.0, 0.0, 2.0**-24, 0.0))
    assert r.capacities == (0.0, 0.0, 0.0, 0.0) and not r.reachable


@settings(max_examples=400, deadline=None)
@given(
    directions=st.tuples(*[st.sampled_from([-1.0, 1.0])] * 4),
    c_max=st.tuples(*[st.floats(0.5, 6.0)] * 4),
    angle=st.floats(0.0, 2 * math.pi),
    push=st.sampled_from([1e-9, 1e-6]),
)
def test_membership_is_tight(directions, c_max, angle, push):
    """A vertex of Z is reachable (by cone and geometric); pushed out along a normal of its
    normal cone by a relative 1e-9, it is not, for any translator, and the cone returns the
    vertex (the unique decomposition: full capacity where n·r_i > 0)."""
    n = np.array([math.cos(angle), math.sin(angle)])
    R = rays(directions)
    t = np.where(n @ R > 0, np.array(c_max), 0.0)
    v = R @ t
    s = max(1.0, float(np.abs(v).max()))
    assert CONE.translate(tuple(v), directions, c_max).reachable
    assert GEOM.translate(tuple(v), directions, c_max).reachable
    T = tuple(v + push * s * n)
    r = CONE.translate(T, directions, c_max)
    assert not r.reachable
    assert np.allclose(r.capacities, t, rtol=0, atol=1e-12 * s)
    assert not GEOM.translate(T, directions, c_max).region_found
    assert not NAIVE.translate(T, directions, c_max).reachable


# ---------------------------------------------------------------- geometric


def check_geometric(tau, directions, c_max):
    r = GEOM.translate(tau, directions, c_max)
    check_common(r, tau, directions, c_max)
    assert r.region_found is r.reachable
    if scale_of(tau) < TINY:
        return r
    s = scale_of(tau)
    sc = s + float(caps_bound(c_max).sum())
    # the cone translator decides membership of the same set by another route; the two may
    # part only within their round-off allowances of the boundary (a torque 1e-12 of the scale
    # off a degenerate, segment-shaped Z: tau = (1, 1e-12), c_max = (1, 0, 0, 0))
    if r.region_found != CONE.translate(tau, directions, c_max).reachable:
        gap = float(np.hypot(*(nearest_lsq(tau, directions, c_max) - np.asarray(tau, float))))
        assert gap <= 1e-9 * sc, f"cone and geometric disagree {gap / sc:.2e} of the scale from Z"
    if s < 1e-6 * sc:  # HiGHS's absolute tolerances cannot resolve it
        return r
    status, cost = lp_min_cost(tau, directions, c_max)
    viol = lp_violation(tau, directions, c_max)  # relative to the problem's scale
    if viol > 1e-8:
        assert not r.region_found
        assert status == 2
    if status == 0 and viol == 0.0 and not r.region_found:
        # HiGHS takes a torque within its feasibility tolerance of Z as in Z; the exact test does
        # not (tau = (1e-15, 4.5e-5) with brake 2 alone: no τ1 but 0 is reachable). Only a torque
        # that near Z's edge (or a Z with no inside) may part them: deeper inside, a miss is a bug
        depth = depth_in_z(tau, directions, c_max)
        assert depth <= 1e-9 * sc, f"geometric finds no region for {tau}, {depth / sc:.2e} of the scale inside Z"
    if r.region_found:
        # the point of least total capacity (the LP optimum)
        assert status == 0
        assert sum(r.capacities) <= cost + 1e-9 * sc
        # Eq. 16: the clutch torques follow from the brake torques and the desired torque
        t = [-sgn(d) * c for d, c in zip(directions, r.capacities, strict=True)]
        t1, t2 = tau
        assert t[2] == pytest.approx((t1 - t2 - t[0] + t[1]) / 2, rel=0, abs=1e-12 * sc + 1e-300)
        assert t[3] == pytest.approx((t1 + t2 - t[0] - t[1]) / 2, rel=0, abs=1e-12 * sc + 1e-300)
    return r


@settings(max_examples=800, deadline=None)
@given(tau=tau2, directions=dirs4, c_max=caps4)
def test_geometric_region_matches_linprog(tau, directions, c_max):
    check_geometric(tau, directions, c_max)


def test_geometric_random_sample_region_counts():
    rng = np.random.default_rng(11)
    missing = 0
    n = 2000
    for _ in range(n):
        directions = tuple(float(x) for x in rng.choice([-1.0, 1.0], 4))
        c_max = tuple(float(x) for x in rng.uniform(0, 6, 4))
        tau = tuple(float(x) for x in rng.uniform(-12, 12, 2))
        missing += not check_geometric(tau, directions, c_max).region_found
    print(f"geometric: no valid region in {missing}/{n} random problems")
    assert 0 < missing < n


def test_geometric_fallback_least_clutch_violation():
    """Without a region, the brake torques are those of the box whose Eq. 16 clutch torques
    violate their bounds least (sum of squares): checked against a dense grid of the box."""
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(300):
        directions = tuple(float(x) for x in rng.choice([-1.0, 0.0, 1.0], 4, p=[0.45, 0.1, 0.45]))
        c_max = tuple(float(x) for x in rng.uniform(0, 6, 4))
        tau = tuple(float(x) for x in rng.uniform(-10, 10, 2))
        r = GEOM.translate(tau, directions, c_max)
        if r.region_found:
            continue
        checked += 1
        b = bounds_signed(directions, c_max)
        t1, t2 = tau

        def violation(x, y, b=b, t1=t1, t2=t2):
            tdir = (t1 - t2 - x + y) / 2
            tinv = (t1 + t2 - x - y) / 2
            vd = tdir - np.clip(tdir, *b[2])
            vi = tinv - np.clip(tinv, *b[3])
            return vd * vd + vi * vi

        x = -sgn(directions[0]) * r.capacities[0]
        y = -sgn(directions[1]) * r.capacities[1]
        gx, gy = np.meshgrid(np.linspace(*b[0], 201), np.linspace(*b[1], 201))
        assert violation(x, y) <= violation(gx, gy).min() + 1e-12
        assert violation(x, y) > 0
    assert checked > 100


def test_geometric_fallback_known():
    # brake 1 can only push −x, nothing else: τ = (+1, 0) has no region; fallback all off
    r = GEOM.translate((1.0, 0.0), (1, 0, 0, 0), (6.0, 6.0, 6.0, 6.0))
    assert r.region_found is False and r.reachable is False
    assert r.capacities == (0.0,) * 4 and r.tau_achieved == (0.0, 0.0)
    # τ = (2, 1.5) with r1, r2, r4 of capacity 1: a region (a single point) exists
    r = GEOM.translate((2.0, 1.5), (-1, -1, 0, -1), (1.0, 1.0, 1.0, 1.0))
    assert r.region_found and r.capacities == (1.0, 0.5, 0.0, 1.0)


# ---------------------------------------------------------------- naive


def naive_reference(tau, directions, c_max):
    t = np.linalg.pinv(A) @ np.asarray(tau, float)
    caps = np.zeros(4)
    for i, d in enumerate(directions):
        if sgn(d) != 0 and np.sign(t[i]) == -sgn(d) and c_max[i] > 0:
            caps[i] = min(abs(t[i]), c_max[i])
    return caps


@settings(max_examples=600, deadline=None)
@given(tau=tau2, directions=dirs4, c_max=caps4)
def test_naive_matches_definition(tau, directions, c_max):
    r = NAIVE.translate(tau, directions, c_max)
    check_common(r, tau, directions, c_max)
    if scale_of(tau) < TINY:
        return
    ref = naive_reference(tau, directions, c_max)
    s = scale_of(tau)
    assert np.allclose(r.capacities, ref, rtol=0, atol=1e-14 * s + 1e-300)
    ach = rays(directions) @ ref
    assert r.reachable == bool(np.abs(ach - np.asarray(tau, float)).max() <= 1e-12 * s + 1e-300 * (s == 0))


def test_naive_known():
    # pinv of (3, 0) = (1, 0, 1, 1): all positive, rays all positive → exact
    r = NAIVE.translate((3.0, 0.0), (-1, -1, -1, -1), (6.0,) * 4)
    assert r.capacities == (1.0, 0.0, 1.0, 1.0) and r.reachable
    # the direct clutch slipping the wrong way: its share is dropped → unreachable
    r = NAIVE.translate((3.0, 0.0), (-1, -1, 1, -1), (6.0,) * 4)
    assert r.capacities == (1.0, 0.0, 0.0, 1.0) and r.tau_achieved == (2.0, 1.0) and not r.reachable


# ---------------------------------------------------------------- comparison


def test_cone_reaches_at_least_as_often():
    rng = np.random.default_rng(3)
    n = 4000
    counts = {"cone": 0, "geometric": 0, "naive": 0}
    for _ in range(n):
        directions = tuple(float(x) for x in rng.choice([-1.0, 0.0, 1.0], 4, p=[0.45, 0.1, 0.45]))
        c_max = tuple(float(x) for x in rng.uniform(0, 6, 4))
        tau = tuple(float(x) for x in rng.uniform(-10, 10, 2))
        res = {k: TRANSLATORS[k].translate(tau, directions, c_max) for k in counts}
        for k, r in res.items():
            counts[k] += r.reachable
        # the cone's set is the whole achievable set: whatever another reaches, it reaches
        assert res["cone"].reachable or not (res["geometric"].reachable or res["naive"].reachable)
        # and Charles' region, done exactly, exists exactly for the achievable torques
        assert res["geometric"].reachable == res["cone"].reachable
    print(f"reachable out of {n}: {counts}")
    assert counts["cone"] >= counts["geometric"] and counts["cone"] >= counts["naive"]
    assert counts["naive"] < counts["cone"]


def test_a_torque_linprog_cannot_tell_from_z_is_judged_exactly():
    """Found by the property test above: HiGHS's tolerance takes τ1 = 1e-15 as 0."""
    r = check_geometric((1e-15, 4.5249039029536676e-05), (-1.0, -1.0, -1.0, -1.0), (0.0, 1.0, 0.0, 0.0))
    assert not r.region_found and r.tau_achieved == (0.0, 4.5249039029536676e-05)


def test_the_depth_inside_z_is_the_distance_to_its_nearest_edge():
    """The reference the linprog check leans on: on brakes 1 and 2 alone Z is the box [0, 1]²
    (for negative slip directions), and a segment when only one acts."""
    box = ((-1.0, -1.0, 0.0, 0.0), (1.0, 1.0, 0.0, 0.0))
    assert depth_in_z((0.3, 0.5), *box) == pytest.approx(0.3, abs=1e-12)
    assert depth_in_z((0.9, 0.5), *box) == pytest.approx(0.1, abs=1e-12)
    assert depth_in_z((1.5, 0.5), *box) == 0.0
    assert depth_in_z((0.0, 0.5), (-1.0, -1.0, -1.0, -1.0), (0.0, 1.0, 0.0, 0.0)) == 0.0
