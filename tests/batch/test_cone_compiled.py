"""The compiled ``cone`` translator (:mod:`pter_lab.batch.control.translators.cone_compiled`)
against the scalar ``ConeTranslator`` row by row and against the numpy ``BatchConeTranslator``.

Rows span desired torques from below ``TINY`` to near overflow, every sign pattern (NaN
directions too), capacities with zeros, negatives, NaN, inf and values above ``HUGE``, and
non-finite desired torques; a guard checks that the rows reach every stage of the scalar code
(one ray, pair, segment, projection, three- and four-actuator decompositions).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.batch import compiled_step
from pter_lab.batch.control.translators import cone_compiled
from pter_lab.batch.control.translators.cone import BatchConeTranslator
from pter_lab.control.translators.cone import TOL, ConeTranslator
from tests.batch.test_batch_translators import _TOLERANCE, A, assert_translation_equal, edge_rows, random_rows

SCALAR = ConeTranslator()


def scaled_rows(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random rows at many scales, with odd capacities and non-finite entries sprinkled in."""
    tau, dirs, cmax = random_rows(rng, n)
    # scales: tiny (around TINY), small, ordinary (random_rows'), large, huge (near overflow)
    exps = np.array([-292.0, -5.0, 0.0, 6.0, 298.0])
    band = rng.integers(0, exps.size, n)
    keep = band == 2
    tau[~keep] *= 10.0 ** (exps[band[~keep], None] + rng.uniform(-3.0, 3.0, ((~keep).sum(), 1)))
    # capacities of matching size for some of the large and huge rows, so that those are inside Z too
    big = (band >= 3) & (rng.random(n) < 0.5)
    cmax[big] *= np.abs(tau[big]).max(axis=1, keepdims=True)
    # a tenth exactly on one actuator's ray (random torques never are), some beyond its capacity
    on = np.flatnonzero(rng.random(n) < 0.1)
    i = rng.integers(0, 4, on.size)
    ray = -dirs[on, i, None] * A[:, i].T
    u = np.where(rng.random(on.size) < 0.2, 1.0 + rng.uniform(0.0, 5e-14, on.size), rng.uniform(0.0, 1.3, on.size))
    tau[on] = ray * (cmax[on, i] * u)[:, None]  # u just above 1: at capacity to within TOL
    # a twentieth near the far corner of a four-ray zonogon (inside; often needs all four), some on it
    far = np.flatnonzero(rng.random(n) < 0.05)
    dirs[far] = rng.choice([-1.0, 1.0], (far.size, 4))
    cmax[far] = rng.uniform(0.5, 6.0, (far.size, 4))
    u = np.where(rng.random((far.size, 1)) < 0.1, 1.0, rng.uniform(0.8, 1.0, (far.size, 4)))
    tau[far] = np.einsum("ij,nj->ni", A, -dirs[far] * cmax[far] * u)
    # a fifth of those moved off by up to twice the tolerance TOL·max|τ_j|: the tolerance tests decide them
    near = np.concatenate((on, far))
    near = near[rng.random(near.size) < 0.2]
    tau[near] += TOL * np.abs(tau[near]).max(axis=1, keepdims=True) * rng.uniform(-2.0, 2.0, (near.size, 2))
    odd = rng.random((n, 4))
    cmax[odd < 0.02] = np.nan
    cmax[(odd >= 0.02) & (odd < 0.03)] = np.inf
    cmax[(odd >= 0.03) & (odd < 0.04)] = 1e302  # above HUGE
    cmax[(odd >= 0.04) & (odd < 0.05)] = -1.0
    dirs[rng.random((n, 4)) < 0.01] = np.nan
    bad = rng.random(n)
    tau[bad < 0.01, 0] = np.nan
    tau[(bad >= 0.01) & (bad < 0.02), 1] = np.inf
    tau[(bad >= 0.02) & (bad < 0.025)] = -np.inf
    return tau, dirs, cmax


def scalar_rows(tau, dirs, cmax):
    return [SCALAR.translate(tuple(t), tuple(d), tuple(c)) for t, d, c in zip(tau, dirs, cmax, strict=True)]


def numpy_translate(tau, dirs, cmax):
    """The numpy ``BatchConeTranslator`` whatever the switch says."""
    was = compiled_step.set_enabled(False)
    try:
        return BatchConeTranslator().translate(tau, dirs, cmax)
    finally:
        compiled_step.set_enabled(was)


def assert_batches_equal(got, want, what: str) -> None:
    """Two batch results agree: flags and the actuators used exactly, numbers to the tolerance."""
    np.testing.assert_array_equal(got.reachable, want.reachable, err_msg=f"{what}: reachable")
    np.testing.assert_array_equal(got.capacities > 0.0, want.capacities > 0.0, err_msg=f"{what}: actuators used")
    for field in ("capacities", "tau_achieved"):
        g, w = getattr(got, field), getattr(want, field)
        scale = float(np.max(np.abs(w[np.isfinite(w)]), initial=0.0))
        np.testing.assert_allclose(g, w, rtol=_TOLERANCE, atol=_TOLERANCE * scale, err_msg=f"{what}: {field}")


@pytest.fixture(scope="module")
def rows():
    return scaled_rows(np.random.default_rng(11), 20000)


def test_rows_reach_every_stage(rows):
    """Guard: the random rows exercise each stage, so the comparisons below test them all."""
    tau, dirs, cmax = rows
    out = cone_compiled.translate(tau, dirs, cmax)
    used = (out.capacities > 0.0).sum(axis=1)
    offered = ((cmax > 0.0) & (dirs != 0.0) & ~np.isnan(dirs)).sum(axis=1)
    finite = np.isfinite(tau).all(axis=1)
    r = out.reachable
    assert (r & (used == 1)).sum() > 100  # one ray
    assert (r & (used == 2)).sum() > 100  # pairs
    assert (r & (used == 3)).sum() > 20  # three actuators inside Z
    assert (r & (used == 4)).sum() > 50  # four
    assert (~r & finite & (offered == 1)).sum() > 50  # one actuator's segment
    assert (~r & finite & (offered >= 2)).sum() > 100  # projection onto the edges
    assert (r & (np.abs(tau).max(axis=1) < 1e-290)).sum() > 10  # below TINY
    assert (~finite).sum() > 100


def test_rows_match_scalar(rows):
    got = cone_compiled.translate(*rows)
    ref = scalar_rows(*rows)
    assert_translation_equal(got, ref, "compiled cone")
    used = np.array([t.capacities for t in ref]) > 0.0
    np.testing.assert_array_equal(got.capacities > 0.0, used, err_msg="compiled cone: actuators used")


def test_edge_rows_match_scalar():
    rows = edge_rows()
    assert_translation_equal(cone_compiled.translate(*rows), scalar_rows(*rows), "compiled cone")


def test_rows_match_numpy_batch(rows):
    assert_batches_equal(cone_compiled.translate(*rows), numpy_translate(*rows), "compiled vs numpy")
    edges = edge_rows()
    assert_batches_equal(cone_compiled.translate(*edges), numpy_translate(*edges), "compiled vs numpy, edge rows")


def test_ties_do_not_depend_on_round_off():
    """Torques a few ulps around an exact tie (brake 1 + direct clutch vs the two clutches) get
    the scalar's actuators, the same for all."""
    k = np.arange(-20, 21)
    tau = np.stack([3.0 + k * np.spacing(3.0), -1.0 - k * np.spacing(1.0)], axis=1)
    dirs = np.tile((-1.0, 0.0, -1.0, -1.0), (k.size, 1))
    cmax = np.full((k.size, 4), 6.0)
    got = cone_compiled.translate(tau, dirs, cmax)
    used = got.capacities > 0.0
    assert np.all(used == used[0])
    assert_translation_equal(got, scalar_rows(tau, dirs, cmax), "compiled cone, ties")


def test_input_layouts():
    """Capacity limits of shape (4,), lists, and strided views give what contiguous rows give."""
    tau, dirs, _ = random_rows(np.random.default_rng(6), 50)
    c = np.array([6.0, 5.0, 4.0, 3.0])
    ref = cone_compiled.translate(tau, dirs, np.tile(c, (50, 1)))
    wide = np.zeros((50, 4))
    wide[:, ::2] = tau  # tau as a strided view
    for got in (
        cone_compiled.translate(tau, dirs, c),
        cone_compiled.translate(tau.tolist(), dirs.tolist(), c.tolist()),
        cone_compiled.translate(wide[:, ::2], np.asfortranarray(dirs), c),
    ):
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_array_equal(a, b)
    empty = cone_compiled.translate(np.zeros((0, 2)), np.zeros((0, 4)), c)
    assert empty.capacities.shape == (0, 4) and empty.tau_achieved.shape == (0, 2) and empty.reachable.shape == (0,)


def test_batch_translator_dispatches_on_the_switch(engine, monkeypatch):
    """``BatchConeTranslator.translate`` runs the kernel exactly when the compiled engine is on,
    and matches the scalar either way."""
    calls = []
    kernel = cone_compiled.translate
    monkeypatch.setattr(cone_compiled, "translate", lambda *a: calls.append(1) or kernel(*a))
    rows = scaled_rows(np.random.default_rng(12), 2000)
    got = BatchConeTranslator().translate(*rows)
    assert len(calls) == (engine == "compiled")
    assert_translation_equal(got, scalar_rows(*rows), f"cone on {engine}")


_torque = st.one_of(
    st.floats(-50, 50),
    st.floats(-1e300, 1e300),
    st.floats(-1e-285, 1e-285),
    st.sampled_from([np.nan, np.inf, -np.inf, 0.0, -0.0]),
)
_capacity = st.one_of(st.floats(0.0, 8.0), st.sampled_from([0.0, -1.0, np.nan, np.inf, 1e301]), st.floats(0.0, 1e300))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.tuples(_torque, _torque),
            st.tuples(*[st.sampled_from([-1.0, 0.0, 1.0, np.nan])] * 4),
            st.tuples(*[_capacity] * 4),
        ),
        min_size=1,
        max_size=16,
    )
)
def test_any_rows_match_scalar(rows):
    tau = np.array([r[0] for r in rows])
    dirs = np.array([r[1] for r in rows])
    cmax = np.array([r[2] for r in rows])
    got = cone_compiled.translate(tau, dirs, cmax)
    assert_translation_equal(got, scalar_rows(tau, dirs, cmax), "compiled cone")
