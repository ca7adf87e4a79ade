"""The compiled per-member path queries (:mod:`pter_lab.batch.path_table`) against the scalar
shapes, and the tracker and path frame that use them against their numpy groups.

The table's kernels repeat each scalar shape's arithmetic in its order, so their answers are
the scalar's to the bit (distances through ``hypot`` to an ulp of the lengths: numba's is
libm's, Python's its own); the tracker and frame are held to the numpy groups to 1e-12 (those use numpy's
``arctan2``, which can differ from ``math.atan2`` in the last bit).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.batch import compiled_step, path_table
from pter_lab.batch.control.common import PathFrame
from pter_lab.batch.session import BatchTracker
from pter_lab.paths import Arc, Circle, Line, Polyline, Spline, load_path

pytestmark = pytest.mark.skipif(not compiled_step.AVAILABLE, reason="numba is not installed (the `fast` extra)")

ROOT = Path(__file__).resolve().parents[2]
SHAPES = {p.stem: load_path(p) for p in sorted((ROOT / "paths").glob("*.yaml"))}
SHAPES |= {
    "open_polyline": Polyline([(-0.2, 0.3), (-0.05, 0.45), (0.1, 0.32), (0.22, 0.42)]),
    "closed_polyline": Polyline([(-0.1, 0.3), (0.1, 0.3), (0.15, 0.45), (-0.05, 0.5)], closed=True),
    "long_polyline": Polyline([(0.3 * math.cos(a), 0.25 + 0.2 * math.sin(2 * a)) for a in np.linspace(0, 3, 40)]),
    "arc_clamped": Arc((0.0, 0.1), 0.3, 200.0, 20.0),
    "line": Line((-0.2, 0.3), (0.25, 0.45)),
    "circle": Circle((0.05, 0.35), 0.12),
}
SHAPES = {k: p for k, p in SHAPES.items() if path_table.supported(p)}
NAMES = sorted(SHAPES)
coord = st.floats(-0.6, 0.6, allow_nan=False)


def _one(p):
    return path_table.PathTable([p])


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=150, deadline=None)
@given(x=coord, y=coord)
def test_nearest_is_the_scalar_shapes(name, x, y):
    p = SHAPES[name]
    tb = _one(p)
    px, py, d, s, tx, ty, c, off = path_table.nearest(tb.shape, tb.segs, tb.verts, 1, x, y)
    want = p.nearest(x, y)
    assert (px, py) == want.point and s == want.s and (tx, ty) == want.tangent and c == want.curvature
    assert (-ty, tx) == want.normal
    # hypot: an ulp of a ~0.5 m length (an arc's r − hypot keeps it absolute, not relative)
    assert d == pytest.approx(want.distance, rel=0.0, abs=2.3e-16)
    assert off == pytest.approx(want.signed_offset, rel=0.0, abs=2.3e-16)


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=150, deadline=None)
@given(u=st.floats(-0.5, 1.5, allow_nan=False))
def test_point_tangent_wrap_arc_delta_are_the_scalar_shapes(name, u):
    p = SHAPES[name]
    tb = _one(p)
    vertices = list(getattr(p, "vertex_s", ()))
    for s in [u * p.length, 0.0, p.length, -p.length, 2 * p.length, *vertices]:
        x, y, tx, ty = path_table.point_tangent(tb.shape, tb.segs, tb.verts, 1, s)
        assert (x, y) == p.point_at(s) and (tx, ty) == p.tangent_at(s), s
        assert path_table.wrap(tb.shape, 1, s) == p.wrap(s)
        assert path_table.arc_delta(tb.shape, 1, 0.3 * p.length, s) == p.arc_delta(0.3 * p.length, s)


def test_table_is_none_for_a_spline_or_without_the_kernels():
    spline = Spline([(-0.2, 0.3), (-0.05, 0.45), (0.1, 0.32), (0.22, 0.42)])
    assert path_table.table([SHAPES["square"], spline]) is None
    assert path_table.table([SHAPES["square"], None]) is not None
    was = compiled_step.set_enabled(False)
    try:
        assert path_table.table([SHAPES["square"]]) is None
    finally:
        compiled_step.set_enabled(was)


def _walk(n: int, steps: int, seed: int) -> np.ndarray:
    """(steps, n, 2) handle positions: random walks through the workspace (m)."""
    rng = np.random.default_rng(seed)
    start = rng.uniform((-0.2, 0.25), (0.2, 0.5), size=(n, 2))
    return start + np.cumsum(rng.normal(0.0, 0.004, size=(steps, n, 2)), axis=0)


@pytest.mark.parametrize("seed", [0, 1])
def test_tracker_and_frame_equal_the_numpy_groups(seed):
    """A batch mixing every supported shape and members without a path: the compiled tracker's
    books and the frame's fields equal the numpy groups' step after step."""
    members = [SHAPES[k] for k in NAMES] * 3 + [None, None]
    compiled_tr, groups_tr = BatchTracker(members), BatchTracker(members)
    assert compiled_tr.table is not None
    groups_tr.table = None
    compiled_fr, groups_fr = PathFrame(members, len(members)), PathFrame(members, len(members))
    assert compiled_fr.table is not None
    groups_fr.table = None
    for xy in _walk(len(members), 400, seed):
        x, y = xy[:, 0].copy(), xy[:, 1].copy()
        np.testing.assert_allclose(compiled_tr.path(x, y), groups_tr.path(x, y), rtol=1e-12, atol=1e-14)
        a, b = compiled_fr.at((x, y)), groups_fr.at((x, y))
        for field, u, v in zip(a._fields, a, b, strict=True):
            np.testing.assert_allclose(u, v, rtol=1e-12, atol=1e-14, err_msg=field)
        np.testing.assert_allclose(compiled_fr.state.s, groups_fr.state.s, rtol=1e-12, atol=1e-14)
    for key in ("n", "err_sq", "err_max", "progress", "hint", "last"):
        np.testing.assert_allclose(getattr(compiled_tr, key), getattr(groups_tr, key), rtol=1e-10, atol=1e-13,
                                   err_msg=key)  # fmt: skip
    assert compiled_tr.n[-1] == 0 and math.isnan(compiled_tr.hint[-1])
    assert (compiled_tr.n[:-2] == 400).all()
    assert np.abs(compiled_tr.progress[:-2]).max() > 0.01  # the walks moved along their paths


def test_a_study_batch_uses_the_table_and_falls_back_when_the_kernels_are_off():
    """A bundled-study batch (simulated users, its 3 paths) answers its tracker, its law's frame
    and its users from the table; with the kernels turned off after it is built, from the
    numpy groups, and a step gives the same path errors both ways (1e-12)."""
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_study_engines import study_session

    a, b = study_session(30, "impedance", "cone"), study_session(30, "impedance", "cone")
    assert a.tracker.table is not None and a.law.frame.table is not None and a.users._table is not None
    a.run(300)
    was = compiled_step.set_enabled(False)
    try:
        b.run(300)
    finally:
        compiled_step.set_enabled(was)
    np.testing.assert_allclose(a.path_error, b.path_error, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.tracker.progress, b.tracker.progress, rtol=1e-9, atol=1e-12)
