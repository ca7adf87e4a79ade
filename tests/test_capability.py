"""The achievable-torque and handle-force sets against independent references.

References: scipy's ConvexHull of all 2⁴ corner combinations A·t (t_i ∈ {lo_i, hi_i}) for the
vertices, the closed form 4·Σ_{i<j}|g_i × g_j| for a zonogon's area, scipy's linprog for
membership (is there a t with lo ≤ t ≤ hi and A·t = τ?), and Jᵀ·F = τ for the handle map.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from pter_lab.physics import capability as cap
from pter_lab.physics.device import Device

# capacities are 0 or at least 1 µN·m: below that the areas are subnormal numbers (no digits left to compare)
caps = st.lists(st.one_of(st.just(0.0), st.floats(1e-6, 8.0)), min_size=4, max_size=4)
signs = st.lists(st.sampled_from([-1.0, 0.0, 1.0]), min_size=4, max_size=4)
DEV = Device.default()


def corners(lo, hi) -> np.ndarray:
    return np.array([cap.A @ np.array(t) for t in itertools.product(*zip(lo, hi, strict=True))])


def hull_vertices(points: np.ndarray) -> np.ndarray:
    return points[ConvexHull(points).vertices]


def same_vertex_sets(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    """Every point of ``a`` is a point of ``b`` and back, within ``tol`` (a corner of a generator
    below the tolerance may count as one or two vertices)."""
    return all(np.min(np.hypot(*(b - p).T)) < tol for p in a) and all(np.min(np.hypot(*(a - p).T)) < tol for p in b)


@settings(max_examples=150, deadline=None)
@given(caps, signs)
def test_vertices_are_the_convex_hull_of_all_sign_combinations(c, s):
    for lo, hi in (cap.intervals_now(c, s), cap.intervals_available(c, s)):
        v = cap.torque_set(lo, hi)
        pts = corners(lo, hi)
        extent = np.ptp(pts, axis=0)
        if len(v) >= 3 and np.all(extent > 1e-6) and cap.polygon_area(v) > 1e-9:
            ref = hull_vertices(pts)
            assert same_vertex_sets(v, ref, 1e-9), (v, ref)
            assert cap.polygon_area_signed(v) > 0  # counter-clockwise
            assert math.isclose(cap.polygon_area(v), ConvexHull(pts).volume, rel_tol=1e-9, abs_tol=1e-12)
        else:  # a point, a segment or a sliver too thin for the hull: every corner lies in it
            assert all(cap.contains(v, p, tol=1e-9) for p in pts)
            assert all(np.min(np.hypot(*(pts - q).T)) < 1e-9 for q in v)  # and its vertices are corners


@settings(max_examples=100, deadline=None)
@given(caps)
def test_all_stuck_area_is_the_zonogon_closed_form(c):
    lo, hi = cap.intervals_now(c, (0, 0, 0, 0))
    g = (cap.A * np.asarray(c)).T
    closed = 4.0 * sum(abs(g[i, 0] * g[j, 1] - g[i, 1] * g[j, 0]) for i in range(4) for j in range(i + 1, 4))
    assert math.isclose(cap.polygon_area(cap.torque_set(lo, hi)), closed, rel_tol=1e-12, abs_tol=1e-13 * max(c) ** 2)


@given(caps, signs)
@settings(max_examples=60, deadline=None)
def test_slipping_actuators_give_one_torque_and_do_no_positive_work(c, s):
    s = [x if x != 0.0 else 1.0 for x in s]  # all slipping
    v = cap.torque_set(*cap.intervals_now(c, s))
    assert len(v) == 1
    np.testing.assert_allclose(v[0], cap.A @ (-np.asarray(c) * np.sign(s)), atol=1e-12)
    # any velocity with these slip signs: the available set does no positive work on it
    for w in np.random.default_rng(0).normal(size=(40, 2)):
        slip = cap.A.T @ w
        for p in cap.torque_set(*cap.intervals_available(c, slip)):
            assert p @ w <= 1e-9


def lp_member(lo, hi, tau) -> bool:
    res = linprog(np.zeros(4), A_eq=cap.A, b_eq=tau, bounds=list(zip(lo, hi, strict=True)), method="highs")
    return res.status == 0


@settings(max_examples=80, deadline=None)
@given(caps, signs, st.floats(-15, 15), st.floats(-15, 15))
def test_membership_agrees_with_a_linear_program(c, s, x, y):
    lo, hi = cap.intervals_available(c, s)
    v = cap.torque_set(lo, hi)
    inside = cap.contains(v, (x, y), tol=1e-9)
    near_boundary = cap.distance_to(v, (x, y)) < 1e-6
    if not near_boundary:
        assert inside == lp_member(lo, hi, (x, y))


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.3, 2.0), st.floats(0.6, 2.4), caps, signs)
def test_handle_forces_hold_the_joint_torques(t1, t2, c, s):
    lo, hi = cap.intervals_available(c, s)
    J = np.array(DEV.jacobian(t1, t2))
    if abs(np.linalg.det(J)) < 1e-4:
        return
    tau = cap.torque_set(lo, hi)
    f = cap.force_set(DEV, (t1, t2), lo, hi)
    # every force vertex is J⁻ᵀ of a torque vertex: Jᵀ F reproduces the torque set
    back = f @ J  # rows: (Jᵀ F)ᵀ = Fᵀ J
    assert same_vertex_sets(back, tau, 1e-8 * max(1.0, np.abs(tau).max()))
    np.testing.assert_allclose(f, np.linalg.solve(J.T, np.asarray(back).T).T, atol=1e-9)
    if len(f) >= 3:
        assert cap.polygon_area_signed(f) >= 0
        assert math.isclose(cap.polygon_area(f), cap.polygon_area(tau) / abs(np.linalg.det(J)), rel_tol=1e-9,
                            abs_tol=1e-9)  # fmt: skip


def test_singular_jacobian_is_refused():
    with pytest.raises(ValueError, match="singular"):
        cap.to_handle(((0.1, 0.2), (0.05, 0.1)), np.zeros((1, 2)))


def test_workspace_map_area_times_det_j_is_the_torque_area():
    xy, area, radius = cap.workspace_map(DEV, n=12)
    assert len(xy) > 20 and np.all(area > 0) and np.all(radius > 0)
    tau_area = cap.polygon_area(cap.torque_set(*cap.intervals_now([a.max_torque for a in DEV.actuators], [0] * 4)))
    for (x, y), a in zip(xy, area, strict=True):
        th = DEV.inverse_kinematics(x, y)
        th = th if isinstance(th[0], float) else th[0]
        assert math.isclose(a * abs(np.linalg.det(np.array(DEV.jacobian(*th)))), tau_area, rel_tol=1e-6)
    assert np.all(radius**2 * math.pi <= area * (1 + 1e-9))  # the inscribed disc fits in the set


def test_explain_says_why():
    c_max = (6.0, 6.0, 6.0, 6.0)
    # everything slips (ω = (1, 0.5)) and the law wants a torque along the motion: cannot push
    w = np.array([1.0, 0.5])
    slip = cap.A.T @ w
    ok, text = cap.explain((2.0, 1.0), (0.0, 0.0), w, (0,) * 4, (0,) * 4, slip, c_max)
    assert ok is False and "only resist" in text and "+2.50 W" in text
    # a resisting torque beyond full capacity: outside the set
    ok, text = cap.explain((-40.0, -20.0), (-12.0, -6.0), w, c_max, c_max, slip, c_max)
    assert ok is False and "outside" in text
    # reachable, the coils still rising
    ok, text = cap.explain((-6.0, 0.0), (-2.0, 0.0), w, (6, 0, 0, 0), (2, 0, 0, 0), slip, c_max)
    assert ok is True and "coils still rising (brake 1 at 2.00 of the 6.00 N·m commanded)" in text
    # reachable and given
    ok, text = cap.explain((-6.0, 0.0), (-6.0, 0.0), w, (6, 0, 0, 0), (6, 0, 0, 0), slip, c_max)
    assert ok is True and "given" in text
    # at rest (all stuck): any torque within capacity is reachable, but stuck brakes only hold
    ok, text = cap.explain((3.0, 3.0), (0.0, 0.0), (0, 0), c_max, c_max, (0,) * 4, c_max)
    assert ok is True and "stuck" in text
    assert cap.explain(None, (0, 0), (0, 0), c_max, c_max, (0,) * 4, c_max) == (None, "")


def test_capability_command_writes_the_map_and_refuses_bad_arguments(tmp_path, capsys):
    from pter_lab.cli import main

    out = tmp_path / "map.png"
    assert main(["capability", "--out", str(out), "--grid", "10"]) == 0
    assert out.stat().st_size > 10_000 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "force-set area" in capsys.readouterr().out
    assert not list(tmp_path.glob(".*part*"))  # the temporary file was renamed
    assert main(["capability", "--out", str(tmp_path / "map.txt")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["capability", "--out", str(out), "--grid", "1"]) == 2
    # the coarsest grid allowed gives too few poses to triangulate: the poses are drawn themselves
    assert main(["capability", "--out", str(out), "--grid", "2"]) == 0 and out.read_bytes()[:4] == b"\x89PNG"
    assert main(["capability", "--out", str(tmp_path / "no" / "map.png")]) == 2
