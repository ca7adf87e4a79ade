"""The batched path projection against the scalar path objects, field by field.

Every bundled path file and a few constructed shapes (a long polyline that the scalar code
vectorises, an arc whose ends clamp, closed and open splines) are queried at random points in
and around the workspace, at points on the curve pushed off along its normal, and along
moving sequences that exercise the spline's warm start; each member's answer must be the
scalar ``path.nearest`` of the same query with the same hint.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.batch import compiled_step
from pter_lab.batch.paths import BatchNearest, batch_path
from pter_lab.paths import Arc, Circle, Line, Nearest, Polyline, Spline, load_path

# Both engines run the same float operations in the same order, with CPython's hypot and atan2
# (pter_lab.batch.pymath), so every field is the scalar's to the bit (==), the spline's Newton
# projection included.
PATH_FILES = sorted((Path(__file__).resolve().parents[2] / "paths").glob("*.yaml"))

EXTRA = {
    "long_polyline": Polyline([(0.3 * math.cos(a), 0.25 + 0.2 * math.sin(2 * a)) for a in np.linspace(0, 3, 40)]),
    "closed_polyline": Polyline([(-0.1, 0.3), (0.1, 0.3), (0.15, 0.45), (-0.05, 0.5)], closed=True),
    "arc_clamped": Arc((0.0, 0.1), 0.3, 200.0, 20.0),
    "line": Line((-0.2, 0.3), (0.25, 0.45)),
    "circle": Circle((0.05, 0.35), 0.12),
    "open_spline": Spline([(-0.2, 0.3), (-0.05, 0.45), (0.1, 0.32), (0.22, 0.42)]),
    "closed_spline": Spline([(-0.1, 0.3), (0.1, 0.28), (0.16, 0.42), (0.0, 0.52), (-0.15, 0.44)], closed=True),
}


def _all_paths():
    out = [(p.stem, load_path(p)) for p in PATH_FILES]
    out += list(EXTRA.items())
    return out


PATHS = _all_paths()
IDS = [name for name, _ in PATHS]


def assert_nearest_equal(batch: BatchNearest, scalar: list[Nearest], what: str) -> None:
    """Every field of the batched answer is the scalar answers' (==), by name."""
    for field in Nearest._fields:
        ref = np.array([getattr(s, field) for s in scalar], dtype=float)
        got = np.asarray(getattr(batch, field), dtype=float)
        assert got.shape == ref.shape, f"{what}: {field} shape {got.shape} != {ref.shape}"
        np.testing.assert_array_equal(got, ref, err_msg=f"{what}: {field}")


def _queries(path, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random points in a box around the workspace, and points on the path pushed off it."""
    box = rng.uniform((-0.6, -0.2), (0.6, 0.62), size=(n, 2))
    s = rng.uniform(0.0, path.length, n)
    on = np.array([path.point_at(v) for v in s])
    nrm = np.array([path.normal_at(v) for v in s])
    off = on + nrm * rng.normal(0.0, 0.02, (n, 1))
    ends = np.array([path.point_at(0.0), path.point_at(path.length)])
    near_ends = ends[rng.integers(0, 2, n)] + rng.normal(0.0, 0.01, (n, 2))
    q = np.vstack([box, on, off, near_ends])
    return q[:, 0].copy(), q[:, 1].copy()


@pytest.mark.parametrize(("name", "path"), PATHS, ids=IDS)
def test_nearest_matches_scalar_without_hint(name, path, engine):
    x, y = _queries(path, np.random.default_rng(1), 150)
    got = batch_path(path).nearest(x, y)
    ref = [path.nearest(float(a), float(b)) for a, b in zip(x, y, strict=True)]
    assert_nearest_equal(got, ref, name)
    np.testing.assert_array_equal(batch_path(path).distance(x, y), [r.distance for r in ref])


@pytest.mark.parametrize(("name", "path"), PATHS, ids=IDS)
def test_nearest_matches_scalar_with_hints(name, path, engine):
    """A drag along the path and across it: each step warm-started from the previous answer,
    in both engines; hints from unrelated points too (the answer must not depend on them)."""
    rng = np.random.default_rng(2)
    n, steps = 24, 30
    s0 = rng.uniform(0.0, path.length, n)
    speed = rng.normal(0.0, 0.01, n)
    wobble = rng.normal(0.0, 0.015, n)
    bp = batch_path(path)
    hint = np.full(n, np.nan)
    hints_scalar: list[float | None] = [None] * n
    for k in range(steps):
        s = s0 + speed * k
        base = np.array([path.point_at(v) for v in s])
        nrm = np.array([path.normal_at(v) for v in s])
        q = base + nrm * (wobble * math.sin(0.3 * k))[:, None]
        got = bp.nearest(q[:, 0], q[:, 1], hint)
        ref = [path.nearest(float(a), float(b), hint_s=h) for (a, b), h in zip(q, hints_scalar, strict=True)]
        assert_nearest_equal(got, ref, f"{name} step {k}")
        hint = got.s.copy()
        hints_scalar = [r.s for r in ref]
    # unrelated hints
    x, y = _queries(path, rng, 40)
    h = rng.uniform(-path.length, 2 * path.length, x.size)
    h[::5] = np.nan
    got = bp.nearest(x, y, h)
    ref = [path.nearest(float(a), float(b), hint_s=None if math.isnan(v) else float(v)) for a, b, v in zip(x, y, h)]
    assert_nearest_equal(got, ref, f"{name} random hints")


@pytest.mark.parametrize(("name", "path"), PATHS, ids=IDS)
def test_wrap_and_arc_delta_match_scalar(name, path):
    rng = np.random.default_rng(3)
    a = rng.uniform(-2 * path.length, 3 * path.length, 200)
    b = rng.uniform(-2 * path.length, 3 * path.length, 200)
    bp = batch_path(path)
    np.testing.assert_array_equal(bp.wrap(a), [path.wrap(float(v)) for v in a])
    np.testing.assert_array_equal(bp.arc_delta(a, b), [path.arc_delta(float(u), float(v)) for u, v in zip(a, b)])


def test_spline_is_the_exact_projection():
    """Independent of the scalar code: at the batch answer the residual c − q is normal to the
    curve, and no point of a dense sampling of the curve is nearer than the answer."""
    path = EXTRA["closed_spline"]
    x, y = _queries(path, np.random.default_rng(4), 60)
    near = batch_path(path).nearest(x, y)
    dense = path.sample(20001)
    dmin = np.hypot(dense[None, :, 0] - x[:, None], dense[None, :, 1] - y[:, None]).min(axis=1)
    assert np.all(near.distance <= dmin + 1e-12)
    # first-order optimality: (q − c)·t = 0 at the answer
    ex, ey = x - near.point[:, 0], y - near.point[:, 1]
    assert np.all(np.abs(ex * near.tangent[:, 0] + ey * near.tangent[:, 1]) < 1e-9)
    np.testing.assert_allclose(near.distance, np.hypot(ex, ey), rtol=1e-15)


@settings(max_examples=40, deadline=None)
@given(
    st.sampled_from(range(len(PATHS))),
    st.lists(st.tuples(st.floats(-0.7, 0.7), st.floats(-0.3, 0.7)), min_size=1, max_size=12),
)
def test_any_points_match_scalar(k, pts):
    name, path = PATHS[k]
    q = np.array(pts, dtype=float)
    got = batch_path(path).nearest(q[:, 0], q[:, 1])
    assert_nearest_equal(got, [path.nearest(float(a), float(b)) for a, b in q], name)


@pytest.mark.skipif(not compiled_step.AVAILABLE, reason="numba is not installed (the `fast` and `test` extras)")
@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from([k for k, (_, p) in enumerate(PATHS) if isinstance(p, Polyline)]),
    st.lists(st.tuples(st.floats(-0.7, 0.7), st.floats(-0.3, 0.7)), min_size=1, max_size=40),
)
def test_compiled_polyline_projection_is_the_numpy_one_to_the_bit(k, pts):
    """The compiled polyline projection and the numpy one give every field equal (==), at
    random points and at every vertex (where the answer switches from a segment to a vertex)."""
    path = PATHS[k][1]
    q = np.vstack([np.array(pts, dtype=float), np.array(path.points, dtype=float)])
    bp = batch_path(path)
    was = compiled_step.set_enabled(False)
    try:
        ref = bp.nearest(q[:, 0], q[:, 1])
        compiled_step.set_enabled(True)
        got = bp.nearest(q[:, 0], q[:, 1])
    finally:
        compiled_step.set_enabled(was)
    for field in BatchNearest._fields:
        np.testing.assert_array_equal(getattr(got, field), getattr(ref, field), err_msg=field)


def test_unknown_shape_is_refused():
    with pytest.raises(TypeError, match="no batch projection"):
        batch_path(object())  # type: ignore[arg-type]


@pytest.mark.parametrize(("name", "path"), PATHS, ids=IDS)
def test_follower_queries_are_the_scalar_to_the_bit(name, path, engine):
    """What the batched users ask (``nearest_s``, ``point_at``, ``tangent_at``) is the scalar
    answer exactly (==), at random arc lengths, at every vertex and end
    (where the polyline's tangent switches to the vertex tangent), and at random points, the
    spline's projection included."""
    rng = np.random.default_rng(5)
    bp = batch_path(path)
    s = rng.uniform(-path.length, 2 * path.length, 300)
    s[:3] = (0.0, path.length, -0.0)
    if isinstance(path, Polyline):
        s = np.concatenate((s, path.vertex_s, np.nextafter(np.array(path.vertex_s), np.inf)))
    px, py = bp.point_at(s)
    tx, ty = bp.tangent_at(s)
    np.testing.assert_array_equal(np.stack((px, py), axis=1), [path.point_at(float(v)) for v in s])
    np.testing.assert_array_equal(np.stack((tx, ty), axis=1), [path.tangent_at(float(v)) for v in s])
    x, y = _queries(path, rng, 60)
    got = bp.nearest_s(x, y, np.full(x.size, np.nan))
    ref = np.array([path.nearest(float(a), float(b)).s for a, b in zip(x, y)])
    np.testing.assert_array_equal(got, ref)
