"""The batched friction step against the scalar one (the reference), member by member.

_TOLERANCE: both solve the same exact problem with the same formulas; a vectorised
candidate and its scalar twin differ at most by the order of a few roundings, so 1e-12
relative to the velocity scale (the scalar fallback on near ties is bit for bit).
"""

from __future__ import annotations

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from pter_lab.batch import friction as bfriction
from pter_lab.physics import friction
from pter_lab.physics.friction import A_COLS

_TOLERANCE = 1e-12


def _random_problems(rng: np.random.Generator, n: int):
    m11 = rng.uniform(0.02, 0.1, n)
    m22 = rng.uniform(0.02, 0.1, n)
    m12 = rng.uniform(-0.9, 0.9, n) * np.sqrt(m11 * m22)
    vs = rng.normal(0.0, 1.0, (n, 2)) * rng.choice([1e-3, 0.1, 3.0], (n, 1))
    w = rng.uniform(0.0, 0.006, (n, 4)) * rng.choice([0.0, 0.1, 1.0], (n, 4))
    return m11, m12, m22, vs[:, 0].copy(), vs[:, 1].copy(), w


def _scalar(m11, m12, m22, vs1, vs2, w):
    out = [friction.solve(float(a), float(b), float(c), float(d), float(e), tuple(map(float, f)))
           for a, b, c, d, e, f in zip(m11, m12, m22, vs1, vs2, w)]  # fmt: skip
    v = np.array([r.v for r in out])
    lam = np.array([r.impulse for r in out])
    stuck = np.array([r.stuck for r in out])
    return v, lam, stuck


def test_batch_velocity_and_impulses_equal_the_scalar_solve():
    rng = np.random.default_rng(7)
    m11, m12, m22, vs1, vs2, w = _random_problems(rng, 3000)
    v1, v2 = bfriction.velocity(m11, m12, m22, vs1, vs2, w)
    lam, stuck = bfriction.impulses(m11, m12, m22, vs1, vs2, w, v1, v2)
    rv, rlam, rstuck = _scalar(m11, m12, m22, vs1, vs2, w)
    scale = 1.0 + np.abs(vs1) + np.abs(vs2)
    assert np.all(np.abs(v1 - rv[:, 0]) <= _TOLERANCE * scale)
    assert np.all(np.abs(v2 - rv[:, 1]) <= _TOLERANCE * scale)
    assert np.array_equal(stuck, rstuck), "stuck flags differ"
    assert np.all(np.abs(lam - rlam) <= _TOLERANCE * (1.0 + w.sum(axis=1, keepdims=True)))
    # the sample reaches every kind of answer: slipping, one stuck, all at rest
    kinds = stuck.sum(axis=1)
    assert (kinds == 0).any() and (kinds == 1).any() and (kinds == 4).any()


def test_optimality_conditions_hold_for_every_member():
    """The answer is the optimum: a stuck actuator has exactly zero slip, a slipping one
    carries its full capacity against its slip, no impulse exceeds its capacity, and
    M(v⁺ − v*) = A λ (the impulses balance)."""
    rng = np.random.default_rng(11)
    m11, m12, m22, vs1, vs2, w = _random_problems(rng, 2000)
    v1, v2 = bfriction.velocity(m11, m12, m22, vs1, vs2, w)
    lam, stuck = bfriction.impulses(m11, m12, m22, vs1, vs2, w, v1, v2)
    slips = np.stack((v1, v2, v1 - v2, v1 + v2), axis=1)
    assert np.all(slips[stuck] == 0.0)
    assert np.all(np.abs(lam) <= w * (1.0 + 1e-12) + 1e-18)
    slipping = ~stuck & (w > 0.0)
    assert np.allclose(lam[slipping], -w[slipping] * np.sign(slips[slipping]), rtol=0.0, atol=1e-18)
    a = np.array(A_COLS)
    r1 = m11 * (v1 - vs1) + m12 * (v2 - vs2)
    r2 = m12 * (v1 - vs1) + m22 * (v2 - vs2)
    scale = 1e-12 * (1.0 + np.abs(m11 * vs1) + np.abs(m22 * vs2) + w.sum(axis=1))
    assert np.all(np.abs(lam @ a[:, 0] - r1) <= scale)
    assert np.all(np.abs(lam @ a[:, 1] - r2) <= scale)
    # passivity: every actuator's power λ_i s_i ≤ 0
    assert np.all(lam * slips <= 0.0)


@settings(max_examples=60, deadline=None)
@given(
    m=st.tuples(st.floats(0.01, 0.2), st.floats(0.01, 0.2), st.floats(-0.95, 0.95)),
    vs=st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
    w=st.tuples(*[st.floats(0.0, 0.01)] * 4),
)
@example(m=(0.125, 0.125, 0.0), vs=(1.0, -5.0208036614237555e-229), w=(0.0, 0.0, 0.0078125, 0.0078125))
def test_one_member_equals_scalar(m, vs, w):
    m11, m22, rho = m
    m12 = rho * (m11 * m22) ** 0.5
    arr = lambda x: np.array([x], dtype=float)  # noqa: E731
    wa = np.array([w], dtype=float)
    v1, v2 = bfriction.velocity(arr(m11), arr(m12), arr(m22), arr(vs[0]), arr(vs[1]), wa)
    lam, stuck = bfriction.impulses(arr(m11), arr(m12), arr(m22), arr(vs[0]), arr(vs[1]), wa, v1, v2)
    ref = friction.solve(m11, m12, m22, vs[0], vs[1], w)
    sc = 1.0 + abs(vs[0]) + abs(vs[1])
    assert abs(v1[0] - ref.v[0]) <= _TOLERANCE * sc and abs(v2[0] - ref.v[1]) <= _TOLERANCE * sc
    assert tuple(stuck[0]) == ref.stuck
    assert np.all(np.abs(lam[0] - np.array(ref.impulse)) <= _TOLERANCE * (1.0 + sum(w)))


def _tie_problems(rng, n):
    """Problems whose optimum is within round-off of a face: one component of v* tiny (down to
    1e-300, either sign), that joint's brake without capacity, the clutches' pull on it equal
    and opposite, so a sector point and a ray point both pass their tests in floating point."""
    m11, m12, m22, vs1, vs2, w = _random_problems(rng, n)
    tiny = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-300, -17, n)
    joint = rng.integers(0, 2, n)
    big = rng.uniform(-5.0, 5.0, n)
    vs1 = np.where(joint == 0, tiny, big)
    vs2 = np.where(joint == 1, tiny, big)
    w = w.copy()
    w[np.arange(n), joint] = 0.0
    w[:, 3] = w[:, 2]
    m12 = np.where(rng.random(n) < 0.5, 0.0, m12)
    return m11, m12, m22, vs1, vs2, w


def test_round_off_ties_go_the_same_way_as_the_scalar():
    """Where two faces pass at round-off, the batch takes the one the scalar takes: the same
    velocity to the bit and the same stuck flags (the faces are tried in one order everywhere)."""
    rng = np.random.default_rng(5)
    m11, m12, m22, vs1, vs2, w = _tie_problems(rng, 3000)
    v1, v2 = bfriction.velocity(m11, m12, m22, vs1, vs2, w)
    _, stuck = bfriction.impulses(m11, m12, m22, vs1, vs2, w, v1, v2)
    for i in range(len(vs1)):
        ref = friction.solve(float(m11[i]), float(m12[i]), float(m22[i]), float(vs1[i]), float(vs2[i]),
                             tuple(map(float, w[i])))  # fmt: skip
        assert (v1[i], v2[i]) == ref.v, i
        assert tuple(stuck[i]) == ref.stuck, i


def test_split_of_four_stuck_actuators_equals_the_scalar_least_norm_split():
    rng = np.random.default_rng(3)
    n = 4000
    w = rng.uniform(0.0, 0.006, (n, 4)) * rng.choice([0.01, 1.0], (n, 4))
    # r inside the zonogon Σ w_i [−1, 1] a_i (what an at-rest member leaves to its actuators)
    z = rng.uniform(-1.0, 1.0, (n, 4)) * w
    a = np.array(A_COLS)
    r1, r2 = z @ a[:, 0], z @ a[:, 1]
    use = np.ones((n, 4), dtype=bool)
    got, ok = bfriction.split4(r1, r2, w, use)
    assert ok.mean() > 0.99  # the few others go to the scalar split in impulses()
    for i in np.flatnonzero(ok)[:1500]:
        ref = friction.least_norm_split(A_COLS, list(-w[i]), list(w[i]), float(r1[i]), float(r2[i]))
        assert np.allclose(got[i], ref, rtol=0.0, atol=1e-13 * (1.0 + w[i].sum()))
    # the split produces r and respects the bounds
    assert np.allclose(got[ok] @ a[:, 0], r1[ok], rtol=0.0, atol=1e-15)
    assert np.allclose(got[ok] @ a[:, 1], r2[ok], rtol=0.0, atol=1e-15)
    assert np.all(np.abs(got[ok]) <= w[ok] * (1.0 + 1e-12))


def test_fast_path_is_the_scalar_fast_path_either_way():
    """``fast_velocity`` has two ways to the same answer (every face of every member at once
    for small batches, the scalar's face loop on the shrinking set of unsettled members for
    large ones): both give, for each member, the scalar fast path's face and numbers to the
    bit (==), and the same "no face" members, so no member's result depends on the batch size."""
    rng = np.random.default_rng(13)
    m11, m12, m22, vs1, vs2, w = _random_problems(rng, 3000)
    on_line = rng.choice([1.0, -1.0, 0.0], 3000)
    vs2[::3] = (vs1 * on_line)[::3]  # v* on the slip lines: ties between a sector and its rays
    small = bfriction._fast_velocity_all(m11, m12, m22, vs1, vs2, w)
    assert len(vs1) >= bfriction._ALL_FACES_BELOW
    large = bfriction.fast_velocity(m11, m12, m22, vs1, vs2, w)
    for a, b in zip(small, large):
        assert np.array_equal(a, b)
    v1, v2, ok = large
    ref = [friction._fast_optimum(*map(float, (a, b, c, d, e)), tuple(map(float, f)))
           for a, b, c, d, e, f in zip(m11, m12, m22, vs1, vs2, w)]  # fmt: skip
    assert np.array_equal(ok, [r is not None for r in ref])
    got = np.stack((v1, v2), axis=1)[ok]
    assert np.array_equal(got, np.array([r for r in ref if r is not None]))
    assert ok.mean() > 0.9
