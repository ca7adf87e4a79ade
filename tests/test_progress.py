"""Progress along the path (``progress_m``): the nearest point's arc steps, except where it
changes branches (a self-crossing), where the handle's move along the tangent counts instead.

Closed forms: a handle that moves along the path itself progresses by the arc it covered; one
that wobbles across the figure-eight's crossing (where the nearest point flips between the two
passes) still does; a corner cut on the square counts the arc between its two nearest points.
The batch tracker gives the scalar's numbers member by member.
"""

from __future__ import annotations

import math

import numpy as np

from pter_lab.batch.session import BatchTracker
from pter_lab.paths import load_path
from pter_lab.paths.base import BRANCH_JUMP, progress_step
from pter_lab.session import Tracker

EIGHT = load_path("paths/figure_eight.yaml")
SQUARE = load_path("paths/square.yaml")


def _walk(path, s0: float, s1: float, n: int, wobble: float = 0.0):
    """Handle positions along the path from arc length s0 to s1 (n steps), pushed ``wobble``
    (m) to alternate sides along the normal."""
    out = []
    for k, s in enumerate(np.linspace(s0, s1, n)):
        x, y = path.point_at(float(s) % path.length if path.closed else float(s))
        near = path.nearest(x, y)
        side = wobble * (1 if k % 2 else -1)
        out.append((x + side * near.normal[0], y + side * near.normal[1]))
    return out


def _progress(path, points) -> float:
    tr = Tracker()
    for x, y in points:
        tr.path(path, x, y)
    return tr.progress


def test_a_handle_on_the_path_progresses_by_the_arc_it_covered():
    for path, s0, s1 in ((EIGHT, 0.30, 1.25), (SQUARE, 0.05, 0.9 * SQUARE.length), (EIGHT, 0.9, 0.2)):
        pts = _walk(path, s0, s1, 4000)
        assert abs(_progress(path, pts) - (s1 - s0)) < 1e-6, (path.name, s0, s1)


def test_wobbling_through_the_crossing_does_not_jump_branches():
    """Through the figure-eight's crossing (s = 0 and s = L/2 meet at (0, 0.38)) with the hand
    2 mm to either side: the nearest point flips between the passes; the shorter way between
    the flipped arc lengths would count about ±L/2 a flip, the tangent move counts the step."""
    half = EIGHT.length / 2
    pts = _walk(EIGHT, half - 0.05, half + 0.05, 400, wobble=0.002)
    flips = sum(abs(EIGHT.arc_delta(EIGHT.nearest(*a).s, EIGHT.nearest(*b).s)) > 0.1 for a, b in zip(pts, pts[1:]))
    assert flips >= 2  # the case is real: the nearest point does flip (6 times here)
    assert abs(_progress(EIGHT, pts) - 0.10) < 0.01


def test_a_corner_cut_counts_the_arc_between_its_nearest_points():
    """Inside the square's corner (90°) the nearest point goes from one side to the other: the
    arc between them is 1/sin 45° = 1.41× the straight distance, within BRANCH_JUMP, so it is
    counted as the path's own progress."""
    assert 1.0 / math.sin(math.radians(45.0)) < BRANCH_JUMP
    tr = Tracker()
    c = 0.25 * SQUARE.length  # a corner of the closed square (its points: 4 equal sides)
    cx, cy = SQUARE.point_at(c)
    t0, t1 = SQUARE.tangent_at(c - 0.01), SQUARE.tangent_at(c + 0.01)
    inward = (t1[0] - t0[0], t1[1] - t0[1])  # toward the inside of the turn
    a = (cx - 0.004 * t0[0] + 0.003 * inward[0], cy - 0.004 * t0[1] + 0.003 * inward[1])
    b = (cx + 0.004 * t1[0] + 0.003 * inward[0], cy + 0.004 * t1[1] + 0.003 * inward[1])
    tr.path(SQUARE, *a)
    tr.path(SQUARE, *b)
    assert tr.progress == SQUARE.arc_delta(SQUARE.nearest(*a).s, SQUARE.nearest(*b).s) > 0.005


def test_progress_step_is_the_tangent_move_beyond_the_jump_ratio():
    assert progress_step(0.02, 0.01, (1.0, 0.0), 0.3, 0.4) == 0.02
    assert progress_step(-0.45, 0.02, (0.6, 0.8), 0.001, 0.002) == 0.6 * 0.001 + 0.8 * 0.002
    assert progress_step(0.0, 0.0, (1.0, 0.0), 0.5, 0.0) == 0.0  # the nearest point did not move


def test_batch_tracker_is_the_scalar_one_member_by_member():
    rng = np.random.default_rng(3)
    walks = [_walk(EIGHT, s0, s0 + 0.4, 600, wobble=w) for s0, w in ((0.35, 0.002), (0.8, 0.0), (0.1, 0.004))]
    walks.append(_walk(SQUARE, 0.1, 0.8, 600, wobble=0.003))
    paths = [EIGHT, EIGHT, EIGHT, SQUARE]
    batch = BatchTracker(paths)
    scalar = [Tracker() for _ in paths]
    for k in range(600):
        xy = np.array([w[k] for w in walks]) + rng.normal(0.0, 1e-4, (4, 2))
        batch.path(xy[:, 0], xy[:, 1])
        for tr, p, (x, y) in zip(scalar, paths, xy):
            tr.path(p, float(x), float(y))
    got = batch.progress
    want = np.array([tr.progress for tr in scalar])
    assert np.all(np.abs(got - want) <= 1e-12), (got, want)
