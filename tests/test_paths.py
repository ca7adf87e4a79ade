"""Path geometry, the path file format, the bundled paths and the workspace check.

Nearest-point answers are checked against brute force computed here from the raw geometry
(never from the class under test): dense sampling can only be farther than the exact
distance, and by at most half its spacing.
"""

from __future__ import annotations

import math
import subprocess
import sys
from itertools import pairwise
from pathlib import Path as FsPath

import numpy as np
import pytest
import yaml
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize_scalar

from pter_lab.errors import InputError
from pter_lab.paths import (
    Arc,
    Circle,
    Line,
    Nearest,
    Path,
    Polyline,
    Spline,
    check_path_files,
    load_path,
    path_from_dict,
    save_path,
    spline_through,
    workspace_problems,
)
from pter_lab.physics.device import Device

REPO = FsPath(__file__).resolve().parent.parent
BUNDLED = sorted((REPO / "paths").glob("*.yaml"))
FAST = settings(max_examples=60, deadline=None)

coord = st.floats(-0.6, 0.6, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord)
query = st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))


# -- brute force from the raw geometry ----------------------------------------------------------
def dense_segment(a, b, n=4001) -> np.ndarray:
    u = np.linspace(0.0, 1.0, n)[:, None]
    return np.asarray(a, float) * (1 - u) + np.asarray(b, float) * u


def dense_arc(center, radius, a0, a1, n=20001) -> np.ndarray:
    a = np.linspace(a0, a1, n)
    return np.stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)], axis=1)


def brute(samples: np.ndarray, q) -> float:
    return float(np.hypot(samples[:, 0] - q[0], samples[:, 1] - q[1]).min())


def spacing(samples: np.ndarray) -> float:
    return float(np.hypot(*np.diff(samples, axis=0).T).max())


def assert_exact_against(samples: np.ndarray, q, near: Nearest) -> None:
    """Sampled distance >= exact − 1e-12 and within the sampling error."""
    d_brute = brute(samples, q)
    assert d_brute >= near.distance - 1e-12
    assert d_brute <= near.distance + 0.5 * spacing(samples) + 1e-12


def check_consistent(path: Path, q, near: Nearest, *, interior: bool | None = None, tol: float = 1e-12) -> None:
    """Invariants every Nearest must satisfy."""
    (px, py), (tx, ty), (nx, ny) = near.point, near.tangent, near.normal
    assert near.distance == pytest.approx(math.hypot(q[0] - px, q[1] - py), abs=1e-12)
    assert abs(near.signed_offset) == pytest.approx(near.distance, abs=1e-15)
    assert math.hypot(tx, ty) == pytest.approx(1.0, abs=1e-12)
    assert (nx, ny) == pytest.approx((-ty, tx), abs=1e-15)
    side = (q[0] - px) * nx + (q[1] - py) * ny
    if abs(side) > 1e-9:
        assert math.copysign(1.0, side) == math.copysign(1.0, near.signed_offset)
    assert 0.0 <= near.s <= path.length
    if path.closed:
        assert near.s < path.length
    assert path.point_at(near.s) == pytest.approx(near.point, abs=tol)
    if interior is None:
        interior = 1e-6 < near.s < path.length - 1e-6 or path.closed
        if isinstance(path, Polyline):
            interior = interior and min(math.dist(near.point, p) for p in path.points) > 1e-12
    if interior and near.distance > 1e-9:
        # the offset from the curve is normal to it
        assert abs((q[0] - px) * tx + (q[1] - py) * ty) <= 1e-9 * max(1.0, near.distance)


# -- line, arc, circle, polyline: closed forms against brute force -------------------------------
@FAST
@given(a=point, b=point, q=query)
def test_line_nearest_is_exact(a, b, q):
    assume(math.dist(a, b) > 1e-3)
    line = Line(a, b)
    near = line.nearest(*q)
    assert_exact_against(dense_segment(a, b), q, near)
    check_consistent(line, q, near, interior=0.0 < near.s < line.length)
    assert near.curvature == 0.0
    assert near.tangent == pytest.approx(((b[0] - a[0]) / line.length, (b[1] - a[1]) / line.length))


@FAST
@given(c=point, r=st.floats(0.01, 0.5), a0=st.floats(-720, 720), sweep=st.floats(1.0, 359.0), q=query)
def test_arc_nearest_is_exact_and_clamps_at_the_ends(c, r, a0, sweep, q):
    arc = Arc(c, r, a0, a0 + sweep)
    assert arc.length == pytest.approx(r * math.radians(sweep), rel=1e-9)
    near = arc.nearest(*q)
    assert_exact_against(dense_arc(c, r, math.radians(a0), math.radians(a0 + sweep)), q, near)
    interior = 1e-9 < near.s < arc.length - 1e-9
    check_consistent(arc, q, near, interior=interior)
    assert near.curvature == pytest.approx(1.0 / r)
    if not interior:  # clamped: the answer is one of the two ends
        ends = [arc.point_at(0.0), arc.point_at(arc.length)]
        assert min(math.dist(near.point, e) for e in ends) < 1e-9 + 1e-12  # within the s band above


@FAST
@given(c=point, r=st.floats(0.01, 0.5), q=query)
def test_circle_nearest_is_exact(c, r, q):
    circle = Circle(c, r)
    near = circle.nearest(*q)
    assert_exact_against(dense_arc(c, r, 0.0, 2 * math.pi), q, near)
    assert near.distance == pytest.approx(abs(math.dist(c, q) - r), abs=1e-15)
    check_consistent(circle, q, near)
    inside = math.dist(c, q) < r
    assert (near.signed_offset > 0) == inside or near.distance < 1e-12  # the normal points at the centre


def test_circle_and_arc_conventions():
    c = Circle((0.1, 0.2), 0.5)
    assert c.closed and c.length == pytest.approx(math.pi)
    assert c.point_at(0.0) == pytest.approx((0.6, 0.2))  # s = 0 at polar angle 0
    assert c.tangent_at(0.0) == pytest.approx((0.0, 1.0))  # counter-clockwise
    assert c.point_at(c.length + 0.1) == pytest.approx(c.point_at(0.1))  # wraps
    n = c.nearest(0.1, 0.2 - 2.0)  # below the centre: polar angle 270 deg
    assert n.s == pytest.approx(0.75 * c.length)
    arc = Arc((0, 0), 1.0, 165.0, 15.0)  # counter-clockwise from 165 to 15: the long way, through 270
    assert arc.length == pytest.approx(math.radians(210))
    assert arc.point_at(arc.length / 2) == pytest.approx((0.0, -1.0))
    gap = arc.nearest(0.1, 0.9)  # in the gap, nearer the 15 deg end
    assert gap.s == pytest.approx(arc.length)
    assert gap.point == pytest.approx((math.cos(math.radians(15)), math.sin(math.radians(15))))


@FAST
@given(pts=st.lists(point, min_size=2, max_size=40), closed=st.booleans(), q=query)
def test_polyline_nearest_is_exact(pts, closed, q):
    assume(len(pts) >= (3 if closed else 2))
    ring = pts + ([pts[0]] if closed else [])
    assume(all(math.dist(a, b) > 1e-3 for a, b in pairwise(ring)))
    poly = Polyline(pts, closed=closed)
    near = poly.nearest(*q)
    samples = np.vstack([dense_segment(a, b, 2001) for a, b in pairwise(ring)])
    assert_exact_against(samples, q, near)
    at_vertex = min(math.dist(near.point, p) for p in pts) < 1e-12
    check_consistent(poly, q, near, interior=not at_vertex)
    assert poly.length == pytest.approx(sum(math.dist(a, b) for a, b in pairwise(ring)))


def test_long_polyline_uses_the_same_exact_projection():
    # more than 24 segments takes the vectorised branch; it must agree with brute force
    rng = np.random.default_rng(3)
    pts = [(0.3 * math.cos(a) * (1 + 0.2 * math.sin(5 * a)), 0.3 * math.sin(a)) for a in np.linspace(0, 6, 60)]
    poly = Polyline(pts)
    samples = np.vstack([dense_segment(a, b, 501) for a, b in pairwise(pts)])
    for q in rng.uniform(-0.5, 0.5, size=(200, 2)):
        near = poly.nearest(*q)
        assert_exact_against(samples, q, near)
        check_consistent(poly, q, near)


def test_name_defaults_to_the_file_stem(tmp_path):
    file = tmp_path / "my_circle.yaml"
    file.write_text(GOOD_CIRCLE.replace("name: c\n", ""))
    assert load_path(file).name == "my_circle"


def test_polyline_corner_tangent_is_the_bisector():
    sq = Polyline([(0, 0), (1, 0), (1, 1), (0, 1)], closed=True)
    n = sq.nearest(1.5, -0.5)  # outside the (1, 0) corner
    assert n.point == pytest.approx((1.0, 0.0))
    assert n.tangent == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))
    assert n.signed_offset < 0  # outside a counter-clockwise loop
    assert sq.tangent_at(n.s) == pytest.approx(n.tangent)
    assert sq.nearest(0.5, 0.2).signed_offset == pytest.approx(0.2)  # inside: normal side
    pts = sq.sample(41)
    assert any(np.allclose(p, (1.0, 1.0)) for p in pts)  # corners drawn sharp


# -- spline -------------------------------------------------------------------------------------
def reference_curve(points, closed):
    """The same interpolant, built independently: chord-length CubicSpline."""
    q = np.array(list(points) + ([points[0]] if closed else []), float)
    t = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(q, axis=0).T))])
    return CubicSpline(t, q, bc_type="periodic" if closed else "natural"), t


def reference_distance(points, closed, q) -> tuple[float, float]:
    """(brute-force min over 40k samples, refined min by minimize_scalar around every sampled local minimum)."""
    cs, t = reference_curve(points, closed)
    tt = np.linspace(0.0, t[-1], 40001)
    xy = cs(tt)
    d = np.hypot(xy[:, 0] - q[0], xy[:, 1] - q[1])
    d_brute = float(d.min())
    h = tt[1] - tt[0]
    best = d_brute
    local = [i for i in range(len(d)) if d[i] <= d[max(i - 1, 0)] and d[i] <= d[min(i + 1, len(d) - 1)]]
    for i in local:
        if d[i] > d_brute + 1e-4:
            continue
        lo, hi = max(0.0, tt[i] - 2 * h) - tt[i], min(t[-1], tt[i] + 2 * h) - tt[i]
        # minimise over the offset from the sample, so Brent's relative tolerance is tiny
        res = minimize_scalar(
            lambda u, t0=tt[i]: float(np.sum((cs(t0 + u) - q) ** 2)),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-14},
        )
        best = min(best, math.sqrt(float(res.fun)))
    return d_brute, best


FIG8 = [(0.15 * math.sin(u), 0.38 + 0.08 * math.sin(2 * u)) for u in np.linspace(0, 2 * math.pi, 17)[:-1]]
S_PTS = [(-0.2 + 0.05 * k, 0.38 + 0.06 * math.sin(math.pi * k / 4)) for k in range(9)]


@pytest.mark.parametrize("points,closed", [(FIG8, True), (S_PTS, False), ([(0, 0), (0.3, 0.1)], False)])
def test_spline_passes_through_its_points_in_order(points, closed):
    sp = Spline(points, closed=closed)
    s_prev = -1.0
    for p in points:
        n = sp.nearest(*p)
        assert n.distance < 1e-12
        if not closed:
            assert n.s > s_prev
            s_prev = n.s
    cs, t = reference_curve(points, closed)
    assert sp.length >= t[-1] - 1e-12  # arc length >= chord length


@settings(max_examples=40, deadline=None)
@given(which=st.sampled_from(["fig8", "s"]), q=st.tuples(st.floats(-0.3, 0.3), st.floats(0.2, 0.6)))
def test_spline_nearest_matches_brute_force_and_minimize_scalar(which, q):
    points, closed = (FIG8, True) if which == "fig8" else (S_PTS, False)
    sp = Spline(points, closed=closed)
    near = sp.nearest(*q)
    d_brute, d_ref = reference_distance(points, closed, q)
    assert near.distance <= d_brute + 1e-12
    assert near.distance == pytest.approx(d_ref, abs=1e-9)
    check_consistent(sp, q, near, tol=1e-9)


@settings(max_examples=25, deadline=None)
@given(pts=st.lists(point, min_size=3, max_size=8), closed=st.booleans(), q=query)
def test_random_spline_nearest_is_global(pts, closed, q):
    ring = pts + ([pts[0]] if closed else [])
    assume(all(math.dist(a, b) > 0.02 for a, b in pairwise(ring)))
    cs, t = reference_curve(pts, closed)
    assume(np.hypot(*cs(np.linspace(0, t[-1], 2001), 1).T).min() > 0.05)  # regular: no cusp
    sp = Spline(pts, closed=closed)
    near = sp.nearest(*q)
    d_brute, d_ref = reference_distance(pts, closed, q)
    assert near.distance <= d_brute + 1e-12
    assert near.distance == pytest.approx(d_ref, abs=1e-9)
    check_consistent(sp, q, near, tol=1e-9)


def test_spline_hint_never_changes_the_answer():
    sp = Spline(FIG8, closed=True)
    rng = np.random.default_rng(1)
    for _ in range(300):
        q = (rng.uniform(-0.2, 0.2), rng.uniform(0.28, 0.48))
        exact = sp.nearest(*q)
        for hint in (0.0, sp.length / 2, exact.s + 0.3, exact.s):
            warm = sp.nearest(*q, hint_s=hint)
            assert warm.distance == pytest.approx(exact.distance, abs=1e-12)
    # at the self-crossing, a hint on the wrong branch must still find the near branch
    crossing = sp.nearest(0.0, 0.38 + 0.004)
    assert crossing.distance < 0.004


def test_spline_is_arc_length_parametrised():
    sp = Spline(S_PTS)
    s = np.linspace(0.0, sp.length, 5001)
    xy = np.array([sp.point_at(v) for v in s])
    chords = np.hypot(*np.diff(xy, axis=0).T)
    assert chords.sum() == pytest.approx(sp.length, rel=1e-6)
    np.testing.assert_allclose(chords, s[1] - s[0], rtol=1e-4)  # unit speed
    for v in (0.0, 0.1, 0.25, sp.length):
        t = sp.tangent_at(v)
        assert math.hypot(*t) == pytest.approx(1.0)


def test_spline_curvature_sign_and_value():
    ring = [(0.1 * math.cos(a), 0.1 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 33)[:-1]]
    ccw = Spline(ring, closed=True)
    cw = Spline(ring[::-1], closed=True)
    for s in np.linspace(0, ccw.length, 7):
        assert ccw.curvature_at(s) == pytest.approx(10.0, rel=1e-2)
        assert cw.curvature_at(s) == pytest.approx(-10.0, rel=1e-2)
    assert ccw.length == pytest.approx(2 * math.pi * 0.1, rel=1e-4)
    n = ccw.nearest(0.0, 0.0)  # the centre: every point is (almost) as near
    assert n.distance == pytest.approx(0.1, rel=1e-3)


# -- arc-length bookkeeping -----------------------------------------------------------------------
@given(a=st.floats(-10, 10), b=st.floats(-10, 10))
def test_arc_delta_wraps_into_half_open_interval(a, b):
    c = Circle((0, 0), 0.3)
    length = c.length
    d = c.arc_delta(a, b)
    assert -length / 2 < d <= length / 2 + 1e-12
    k = (a + d - b) / length
    assert abs(k - round(k)) < 1e-9
    assert Line((0, 0), (1, 0)).arc_delta(a, b) == b - a


def test_arc_delta_examples():
    c = Circle((0, 0), 1.0)
    L = c.length
    assert c.arc_delta(0.1 * L, 0.9 * L) == pytest.approx(-0.2 * L)
    assert c.arc_delta(0.9 * L, 0.1 * L) == pytest.approx(0.2 * L)
    assert c.arc_delta(0.0, 0.5 * L) == pytest.approx(0.5 * L)
    assert c.arc_delta(0.5 * L, 0.0) == pytest.approx(0.5 * L)  # −L/2 maps to +L/2


def test_sample_shapes():
    for path in (Line((0, 0), (1, 0)), Circle((0, 0), 1), Spline(FIG8, closed=True), Spline(S_PTS)):
        pts = path.sample(50)
        assert pts.shape == (50, 2)
        assert pts[0] == pytest.approx(path.point_at(0.0))
        if path.closed:
            assert pts[-1] == pytest.approx(pts[0], abs=1e-9)


# -- files ----------------------------------------------------------------------------------------
ALL_SHAPES = [
    Line((-0.25, 0.35), (0.25, 0.35), name="l", speed=0.1),
    Arc((0, 0), 0.4, 15, 165, name="a"),
    Circle((0, 0.38), 0.08, name="c", speed=0.2),
    Polyline([(-0.08, 0.3), (0.08, 0.3), (0.08, 0.46)], closed=True, name="p"),
    Spline(S_PTS, name="s", speed=0.1),
    Spline(FIG8, closed=True, name="f8"),
]


@pytest.mark.parametrize("path", ALL_SHAPES, ids=lambda p: p.kind)
def test_save_and_load_round_trip(path, tmp_path):
    file = tmp_path / "p.yaml"
    save_path(path, file, comment="round trip")
    assert file.read_text().startswith("# round trip\n")
    back = load_path(file)
    assert back == path
    assert back.to_dict() == path.to_dict()
    assert path_from_dict(path.to_dict()) == path
    for q in [(0.01, 0.37), (0.2, 0.5), (-0.3, 0.1)]:
        assert back.nearest(*q) == path.nearest(*q)


def test_spline_through_drops_double_clicks_and_saves(tmp_path):
    clicks = [(0.0, 0.3), (0.0, 0.3), (0.1, 0.35), (0.1, 0.3502), (0.0, 0.42), (-0.1, 0.35), (0.0, 0.3)]
    sp = spline_through(clicks, closed=True, name="drawn")
    assert isinstance(sp, Spline) and sp.closed
    assert len(sp.points) == 4
    assert sp.speed == pytest.approx(0.10)
    save_path(sp, tmp_path / "drawn.yaml")
    assert load_path(tmp_path / "drawn.yaml") == sp
    with pytest.raises(InputError, match="points"):
        spline_through([(0, 0.3), (0, 0.3)], closed=False, source="browser")


GOOD_CIRCLE = "version: 1\nname: c\nshape: circle\ncenter: [0.0, 0.38]\nradius: 0.08\n"
BAD = {
    "unknown key": (GOOD_CIRCLE + "colour: red\n", "colour"),
    "key of another shape": ("version: 1\nshape: line\nstart: [0, 0.3]\nend: [0.1, 0.3]\nradius: 0.4\n", "radius"),
    "wrong type": ("version: 1\nshape: circle\ncenter: [0, 0.38]\nradius: big\n", "radius"),
    "wrong type in a vector": ("version: 1\nshape: circle\ncenter: [0, x]\nradius: 0.1\n", "center[1]"),
    "vector of wrong length": ("version: 1\nshape: circle\ncenter: [0, 0.3, 1]\nradius: 0.1\n", "center"),
    "missing key": ("version: 1\nshape: circle\ncenter: [0, 0.38]\n", "radius"),
    "zero radius": ("version: 1\nshape: circle\ncenter: [0, 0.38]\nradius: 0\n", "radius"),
    "negative radius": ("version: 1\nshape: arc\ncenter: [0, 0]\nradius: -1\nstart_deg: 0\nend_deg: 90\n", "radius"),
    "too few points": ("version: 1\nshape: polyline\npoints: [[0, 0.3]]\n", "points"),
    "closed polyline of 2": ("version: 1\nshape: polyline\nclosed: true\npoints: [[0, 0.3], [0.1, 0.3]]\n", "points"),
    "closed spline of 2": ("version: 1\nshape: spline\nclosed: true\npoints: [[0, 0.3], [0.1, 0.3]]\n", "points"),
    "bad point": ("version: 1\nshape: spline\npoints: [[0, 0.3], [0.1]]\n", "points[1]"),
    "repeated point": ("version: 1\nshape: spline\npoints: [[0, 0.3], [0, 0.3], [0.1, 0.3]]\n", "points[1]"),
    "closing point repeated": (
        "version: 1\nshape: polyline\nclosed: true\npoints: [[0, 0.3], [0.1, 0.3], [0, 0.4], [0, 0.3]]\n",
        "points[3]",
    ),
    "points not a list": ("version: 1\nshape: spline\npoints: 3\n", "points"),
    "closed not a bool": ("version: 1\nshape: spline\nclosed: 'yes'\npoints: [[0, 0.3], [0.1, 0.3]]\n", "closed"),
    "zero-length line": ("version: 1\nshape: line\nstart: [0, 0.3]\nend: [0, 0.3]\n", "end"),
    "empty arc": ("version: 1\nshape: arc\ncenter: [0, 0]\nradius: 0.4\nstart_deg: 10\nend_deg: 370\n", "end_deg"),
    "speed <= 0": (GOOD_CIRCLE + "speed: 0\n", "speed"),
    "speed not a number": (GOOD_CIRCLE + "speed: fast\n", "speed"),
    "unknown shape": ("version: 1\nshape: triangle\n", "shape"),
    "missing shape": ("version: 1\nname: x\n", "shape"),
    "missing version": ("shape: circle\ncenter: [0, 0.38]\nradius: 0.08\n", "version"),
    "wrong version": (GOOD_CIRCLE.replace("version: 1", "version: 2"), "version"),
    "name not a string": (GOOD_CIRCLE.replace("name: c", "name: [1]"), "name"),
    "not a mapping": ("- 1\n- 2\n", "(top level)"),
    "yaml syntax error": ("version: 1\nshape: circle\ncenter: [0, 0.38\nradius: 0.08\n", "line "),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_path_files_name_file_and_field(case, tmp_path):
    text, field = BAD[case]
    file = tmp_path / "bad_path.yaml"
    file.write_text(text)
    with pytest.raises(InputError) as info:
        load_path(file)
    message = str(info.value)
    assert message.startswith(str(file))
    assert field in message
    assert "expected" in message
    if case == "yaml syntax error":
        assert "column" in message
    else:
        assert info.value.field.startswith(field) or info.value.field == field
    code, lines = check_path_files([file], Device.default())
    assert code == 2 and lines == [message]


def test_missing_file(tmp_path):
    code, lines = check_path_files([tmp_path / "nope.yaml"], Device.default())
    assert code == 2 and "nope.yaml" in lines[0] and "no such file" in lines[0]


# -- bundled paths and the workspace check ------------------------------------------------------------
@pytest.mark.parametrize("file", BUNDLED, ids=lambda f: f.name)
def test_bundled_path_loads_and_lies_in_the_workspace(file):
    path = load_path(file)
    text = file.read_text()
    assert text.startswith("#"), "each bundled path says what it is for"
    assert path.speed == pytest.approx(0.10) and path.name
    assert workspace_problems(path, Device.default()) == []
    code, lines = check_path_files([file], Device.default())
    assert code == 0
    assert lines == [f"{file}: ok ({path.kind}, length {path.length:.3f} m)"]
    for q in [(0.0, 0.38), (0.2, 0.3), (-0.1, 0.5)]:
        check_consistent(path, q, path.nearest(*q), tol=1e-9)


def test_the_bundled_set():
    names = {f.stem for f in BUNDLED}
    assert {"base_arc", "radial_line", "straight_line", "offset_circle", "figure_eight", "square", "s_curve"} <= names
    arc = load_path(REPO / "paths" / "base_arc.yaml")
    assert isinstance(arc, Arc) and arc.center == (0.0, 0.0) and arc.radius == 0.40
    radial = load_path(REPO / "paths" / "radial_line.yaml")
    (x0, y0), (x1, y1) = radial.start, radial.end
    assert x0 * y1 - x1 * y0 == pytest.approx(0.0)  # on a ray from the base
    assert isinstance(load_path(REPO / "paths" / "offset_circle.yaml"), Circle)
    f8 = load_path(REPO / "paths" / "figure_eight.yaml")
    assert isinstance(f8, Spline) and f8.closed
    xs = f8.sample(400)[:, 0]
    assert xs.max() == pytest.approx(0.15, abs=0.005) and xs.min() == pytest.approx(-0.15, abs=0.005)


def test_full_circle_about_the_base_is_not_reachable():
    dev = Device.default()
    r = 0.40
    half_elbow = math.acos(r / 0.6)  # δ/2 at this radius
    phi_hi = math.radians(240) - half_elbow  # θ2 limit
    phi_lo = math.radians(-60) + half_elbow + 2 * math.pi  # θ1 limit, next turn
    out = workspace_problems(Circle((0, 0), r), dev)
    assert out and out[0].s_from == pytest.approx(r * phi_hi, abs=1e-5)
    assert out[-1].s_to == pytest.approx(r * phi_lo, abs=1e-5)
    assert "theta" in out[0].reason


def test_partly_outside_path_is_reported_with_its_s_range(tmp_path):
    file = tmp_path / "too_close.yaml"
    save_path(Line((0.0, 0.05), (0.0, 0.5), name="too close to the base"), file)
    code, lines = check_path_files([file], Device.default())
    assert code == 2
    r_min = 0.6 * math.cos(math.radians(155) / 2)  # elbow limit 155 deg
    assert len(lines) == 1
    assert lines[0].startswith(f"{file}: s = 0.000..{r_min - 0.05:.3f} m outside the workspace: elbow = ")
    assert lines[0].endswith("deg outside [25, 155] deg")
    (p,) = workspace_problems(load_path(file), Device.default())
    assert p.s_from == 0.0 and p.s_to == pytest.approx(r_min - 0.05, abs=1e-5)


def test_outside_range_through_the_start_of_a_closed_path():
    # s = 0 of a circle is its rightmost point, here beyond the 0.60 m reach; between
    # r = 0.6·cos(12.5°) and 0.6 the elbow limit (25°) is what is broken
    center, r = (0.35, 0.35), 0.15
    circle = Circle(center, r)
    beta, dist = math.atan2(center[1], center[0]), math.hypot(*center)

    def crossing(radius: float) -> tuple[float, float]:
        """Arc lengths where the circle crosses the circle of ``radius`` about the base."""
        half = math.acos((radius**2 - dist**2 - r * r) / (2 * r * dist))
        return (r * (beta - half)) % circle.length, r * (beta + half)

    out = workspace_problems(circle, Device.default())
    assert [p.reason.split(" ")[0] for p in out] == ["elbow", "elbow", "radius"]
    first, second, reach = out
    assert reach.s_from > reach.s_to and "(through s = 0)" in reach.describe()
    assert (reach.s_from, reach.s_to) == pytest.approx(crossing(0.6), abs=1e-5)
    lo, hi = crossing(0.6 * math.cos(math.radians(12.5)))
    assert (first.s_from, first.s_to) == pytest.approx((reach.s_to, hi), abs=1e-5)
    assert (second.s_from, second.s_to) == pytest.approx((lo, reach.s_from), abs=1e-5)


def test_geometry_is_a_leaf():
    code = "import sys, pter_lab.paths; print(any(m.startswith('pter_lab.physics') for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("shape", ["spline", "polyline"])
def test_a_long_zig_zag_is_refused_before_its_table_is_built(tmp_path, shape):
    """A 12 KB zig-zag spline file had asked for gigabytes (its look-up table grows with its
    length): a path longer than MAX_PATH_LENGTH along its points is an input error naming
    `points`, at once, from a file and from the browser's upload route (path_from_dict)."""
    import tracemalloc

    from pter_lab.config import MAX_PATH_LENGTH
    from pter_lab.errors import InputError
    from pter_lab.paths import path_from_dict

    pts = [[(0.2 if i % 2 else -0.2), 0.3 + 1e-4 * i] for i in range(2500)]  # inside the reach
    data = {"version": 1, "name": "zz", "shape": shape, "points": pts}
    tracemalloc.start()
    with pytest.raises(InputError) as err:
        path_from_dict(data, "upload.yaml")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert err.value.field == "points" and f"at most {MAX_PATH_LENGTH:g} m long" in str(err.value)
    assert peak < 50e6
    f = tmp_path / "zz.yaml"
    f.write_text(yaml.safe_dump(data))
    r = subprocess.run([sys.executable, "-m", "pter_lab.cli", "paths", "check", str(f)], capture_output=True,
                       text=True, timeout=120)  # fmt: skip
    assert r.returncode == 2 and "points" in r.stderr and "Traceback" not in r.stderr


def test_a_spline_that_swings_far_wider_than_its_points_is_refused():
    """The curve's own length is bounded too (before its table): Spline raises ValueError,
    which a path file reports against `points`."""
    from pter_lab.paths.spline import MAX_CURVE_LENGTH, Spline

    with pytest.raises(ValueError, match=f"at most {MAX_CURVE_LENGTH:g} m"):
        Spline([[0.0, 0.0], [30.0, 0.0], [60.0, 1.0], [90.0, 0.0], [120.0, 0.5]])
    assert Spline([[0.0, 0.3], [0.1, 0.35], [0.2, 0.3]]).length < 1.0


def test_a_spline_that_crowds_its_curve_into_a_few_mm_is_refused(tmp_path):
    # every point apart, every limit kept: 9,999 points cycling round a 1.1 µm square took
    # 150-240 ms a step (the exact search refined ~5,000 intervals a query); a circle retraced
    # 101 times 23 ms
    cyc = [[-0.05 + 1.1e-6 * (i % 2), 0.4 + 1.1e-6 * ((i // 2) % 2)] for i in range(9999)]
    retrace = [[0.05 * math.cos(a), 0.35 + 0.05 * math.sin(a)] for a in np.linspace(0, 2 * math.pi * 101, 9999)]
    for pts in (cyc, retrace):
        f = tmp_path / "p.yaml"
        f.write_text(yaml.safe_dump({"version": 1, "shape": "spline", "points": pts}))
        with pytest.raises(InputError, match=r"p.yaml: points: found 9999 points, expected a curve with at most 64 "
                                             r"of its table points in any 5 mm square \(this one: \d+\)"):  # fmt: skip
            load_path(f)
    # what is not crowded loads: a spiral of 1 mm pitch, a small closed spline, the bundled ones
    radius = [(a, 0.02 + 0.001 * a / (2 * math.pi)) for a in np.linspace(0, 20 * math.pi, 400)]
    spiral = [[r * math.cos(a), 0.35 + r * math.sin(a)] for a, r in radius]
    small = [[0.02 * math.cos(a), 0.35 + 0.02 * math.sin(a)] for a in np.linspace(0, 2 * math.pi, 20, endpoint=False)]
    assert Spline(spiral).length > 1.2 and Spline(small, closed=True).closed
    for f in (REPO / "paths").glob("*.yaml"):
        load_path(f)
