"""Batched simulated users against the scalar Follower, member by member, bit for bit."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.batch import compiled_step
from pter_lab.batch.pymath import hypot_numpy as _hyp
from pter_lab.batch.users import BatchFollowers
from pter_lab.paths import load_path
from pter_lab.users import FollowerParams
from pter_lab.users.follower import Follower


@given(seed=st.integers(0, 2**63 - 1), sizes=st.lists(st.integers(1, 700), min_size=1, max_size=6))
@settings(max_examples=30, deadline=None)
def test_block_draws_equal_single_draws(seed, sizes):
    """What the block scheme relies on: numpy's normals do not depend on how they are split."""
    whole = np.random.default_rng(seed).standard_normal(sum(sizes))
    rng = np.random.default_rng(seed)
    parts = np.concatenate([rng.standard_normal(k) for k in sizes])
    one = np.random.default_rng(seed)
    singles = np.array([one.standard_normal() for _ in range(sum(sizes))])
    assert np.array_equal(whole, parts)
    assert np.array_equal(whole, singles)


_ANY = st.floats(allow_nan=True, allow_infinity=True)


def _compiled_hypot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    if not compiled_step.AVAILABLE:
        pytest.skip("numba is not installed (the `fast` and `test` extras have it)")
    from pter_lab.batch.pymath import hypot_members

    out = np.empty(x.shape[0])
    hypot_members(x, y, out)
    return out


HYPOTS = {"numpy": _hyp, "compiled": _compiled_hypot}


@pytest.mark.parametrize("kind", HYPOTS)
@given(pairs=st.lists(st.tuples(_ANY, _ANY), min_size=1, max_size=40))
@settings(max_examples=200, deadline=None)
def test_hypot_is_pythons_to_the_bit(kind, pairs):
    """The batched users' hypot (numpy and compiled) is Python's ``math.hypot`` bit for bit, for
    any floats (zeros, subnormals, huge, inf, NaN included): a Python whose ``math.hypot``
    rounds otherwise fails here."""
    x = np.array([a for a, _ in pairs])
    y = np.array([b for _, b in pairs])
    want = [math.hypot(a, b) for a, b in pairs]
    got = HYPOTS[kind](x, y)
    for g, w in zip(got.tolist(), want):
        assert (g == w and math.copysign(1.0, g) == math.copysign(1.0, w)) or (math.isnan(g) and math.isnan(w))


@pytest.mark.parametrize("kind", HYPOTS)
def test_hypot_matches_on_a_million_magnitudes(kind):
    rng = np.random.default_rng(3)
    n = 1_000_000
    x = rng.normal(0.0, 1.0, n) * 10.0 ** rng.uniform(-12, 6, n)
    y = np.where(rng.uniform(size=n) < 0.3, x * rng.uniform(0.999, 1.001, n), rng.normal(0.0, 1.0, n))
    # and the edges of the ranges: subnormal pairs, the smallest normals, the largest finite
    edge = np.array([5e-324, 1e-310, 2.0**-1024, 2.0**-1022, 2.0**-1022 * 1.5, 1e300, 1.7e308, 1.0, 0.0])
    x = np.concatenate((x, np.repeat(edge, len(edge)), -np.tile(edge, len(edge))))
    y = np.concatenate((y, np.tile(edge, len(edge)), np.repeat(edge, len(edge))))
    want = np.array([math.hypot(a, b) for a, b in zip(x.tolist(), y.tolist())])
    assert np.array_equal(HYPOTS[kind](x, y), want)


def _people():
    base = FollowerParams()
    return [
        base,
        replace(base, delay=0.0, onset=0.0, intent_rate=5.0, intent_duration=0.05),  # no delay, many episodes
        replace(base, delay=0.25, speed=0.3, noise=0.3, wander=0.02, wander_tau=0.05, max_force=3.0),  # saturates
        replace(base, delay=0.1, intent_rate=0.0, noise=0.0, wander=0.0, gain=0.0),  # no randomness used
        replace(base, delay=0.013, intent_rate=20.0, intent_duration=0.0, intent_force=0.0),
    ]


MIXED = ["paths/base_arc.yaml", "paths/offset_circle.yaml", "paths/square.yaml", "paths/radial_line.yaml"]


@pytest.mark.parametrize("path_file", ["paths/base_arc.yaml", "paths/offset_circle.yaml", "paths/square.yaml", "mixed"])
def test_batch_followers_equal_scalar_followers(path_file, engine):
    """N followers fed the same handle motion give the scalar forces exactly (==), every step,
    on both engines (numpy operations, compiled loops), with per-member delays, open and
    closed paths, intent episodes and saturation; "mixed"
    puts members on different paths in one batch (each path's members queried together, two
    of them on equal but distinct path objects)."""
    people = _people()
    if path_file == "mixed":
        paths = [load_path(MIXED[i % len(MIXED)]) for i in range(len(people))]
    else:
        paths = [load_path(path_file)] * len(people)
    seeds = [11, 2**40 + 3, 7, 123456789, 0]
    dt = 0.001
    starts = []
    for i, path in enumerate(paths):
        x0, y0 = path.point_at(0.0)
        starts.append((x0 + 0.01 * i, y0 - 0.005 * i))
    scalar = [Follower(p, s) for p, s in zip(people, seeds)]
    for u, h, path in zip(scalar, starts, paths):
        u.reset(path, dt, h)
    batch = BatchFollowers(people, seeds)
    batch.reset(paths, dt, np.array([h[0] for h in starts]), np.array([h[1] for h in starts]))
    assert len(batch._groups) == min(len(set(map(id, paths))), len(MIXED))
    # the handle follows its own arm loosely (a crude point mass), so the loop is closed
    pos = np.array(starts, dtype=float)
    vel = np.zeros_like(pos)
    for k in range(2500):
        t = k * dt
        got = batch.force(t, pos[:, 0].copy(), pos[:, 1].copy(), vel[:, 0].copy(), vel[:, 1].copy())
        want = [u.force(t, (float(p[0]), float(p[1])), (float(v[0]), float(v[1]))) for u, p, v in zip(scalar, pos, vel)]
        want = np.array(want)
        assert np.array_equal(np.stack(got, axis=1), want), f"step {k}"
        vel = 0.98 * vel + dt * want / 2.0
        pos = pos + dt * vel
    assert np.isfinite(pos).all()
    assert batch.eq.shape == (len(people), 2)


def test_closed_loop_members_are_independent(engine):
    """A member's force does not depend on who else is in the batch (its streams are its own)."""
    path = load_path("paths/offset_circle.yaml")
    people = _people()
    seeds = [5, 6, 7, 8, 9]
    x0, y0 = path.point_at(0.0)
    hx, hy = np.full(5, x0), np.full(5, y0)
    full = BatchFollowers(people, seeds)
    full.reset([path] * 5, 0.001, hx, hy)
    alone = BatchFollowers(people[2:3], seeds[2:3])
    alone.reset([path], 0.001, hx[:1], hy[:1])
    for k in range(300):
        a = full.force(k * 0.001, hx, hy, np.zeros(5), np.zeros(5))
        b = alone.force(k * 0.001, hx[:1], hy[:1], np.zeros(1), np.zeros(1))
        assert a[0][2] == b[0][0] and a[1][2] == b[1][0]
    assert math.isfinite(float(a[0][2]))


def test_follower_needs_a_path():
    b = BatchFollowers([FollowerParams()], [1])
    with pytest.raises(ValueError, match="path"):
        b.reset([None], 0.001, np.zeros(1), np.zeros(1))
