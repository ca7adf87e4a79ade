"""The compiled physics step (numba) against the scalar core and the numpy batch step.

The kernel runs the scalar's formulas member by member, so it is held to the scalar friction
solve and ``dynamics.step`` at round-off (1e-12 of each field's scale), and to the numpy batch
step (the same faces, the same order) at the same tolerance over random states, commands,
hand forces and motor torques. A member the kernel does not settle is flagged and stepped by
the scalar core; the tests accept a flag, never a wrong number.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.batch import compiled_step as cs
from pter_lab.batch import dynamics as bdyn
from pter_lab.batch.device import BatchDevice
from pter_lab.batch.dynamics import BatchStepInfo
from pter_lab.physics import friction
from pter_lab.physics.device import Device
from pter_lab.physics.friction import A_COLS
from tests.batch.test_batch_dynamics import DT, _kicked
from tests.batch.test_batch_friction import _random_problems, _tie_problems

_TOLERANCE = 1e-12

pytestmark = pytest.mark.skipif(not cs.AVAILABLE, reason="numba is not installed (the `fast` and `test` extras)")


def _solve(m11, m12, m22, vs1, vs2, w):
    """The kernel's friction step member by member: v (N, 2), λ (N, 4), stuck (N, 4), ok (N,)."""
    n = len(vs1)
    v = np.zeros((n, 2))
    lam = np.zeros((n, 4))
    stuck = np.zeros((n, 4), dtype=bool)
    ok = np.zeros(n, dtype=bool)
    scratch = (np.empty((6, 4)), np.empty((4, 4), dtype=bool))
    for i in range(n):
        v1, v2, good = cs.velocity(m11[i], m12[i], m22[i], vs1[i], vs2[i], w[i])
        if good:
            good = cs.impulses(m11[i], m12[i], m22[i], vs1[i], vs2[i], w[i], v1, v2, lam[i], stuck[i], scratch)
        v[i], ok[i] = (v1, v2), good
    return v, lam, stuck, ok


def test_kernel_friction_step_equals_the_scalar_solve():
    rng = np.random.default_rng(7)
    m11, m12, m22, vs1, vs2, w = _random_problems(rng, 3000)
    v, lam, stuck, ok = _solve(m11, m12, m22, vs1, vs2, w)
    assert ok.mean() > 0.99, "near ties only go to the scalar core"
    for i in np.flatnonzero(ok):
        ref = friction.solve(float(m11[i]), float(m12[i]), float(m22[i]), float(vs1[i]), float(vs2[i]),
                             tuple(map(float, w[i])))  # fmt: skip
        scale = 1.0 + abs(vs1[i]) + abs(vs2[i])
        assert np.all(np.abs(v[i] - ref.v) <= _TOLERANCE * scale), i
        assert tuple(stuck[i]) == ref.stuck, i
        assert np.all(np.abs(lam[i] - ref.impulse) <= _TOLERANCE * (1.0 + w[i].sum())), i
    kinds = stuck[ok].sum(axis=1)
    assert (kinds == 0).any() and (kinds == 1).any() and (kinds == 4).any()


def test_kernel_round_off_ties_go_the_same_way_as_the_scalar():
    """Where two faces pass at round-off, the kernel takes the scalar's face: the same velocity
    to the bit, the same stuck flags."""
    m11, m12, m22, vs1, vs2, w = _tie_problems(np.random.default_rng(5), 3000)
    v, _, stuck, ok = _solve(m11, m12, m22, vs1, vs2, w)
    assert ok.mean() > 0.99
    for i in np.flatnonzero(ok):
        ref = friction.solve(float(m11[i]), float(m12[i]), float(m22[i]), float(vs1[i]), float(vs2[i]),
                             tuple(map(float, w[i])))  # fmt: skip
        assert tuple(v[i]) == ref.v, i
        assert tuple(stuck[i]) == ref.stuck, i


def test_kernel_answers_meet_the_optimality_conditions():
    """Zero slip where stuck, full capacity against the slip where slipping, |λ| ≤ w,
    M(v⁺ − v*) = A λ, and no actuator gives energy."""
    rng = np.random.default_rng(11)
    m11, m12, m22, vs1, vs2, w = _random_problems(rng, 2000)
    v, lam, stuck, ok = _solve(m11, m12, m22, vs1, vs2, w)
    v1, v2 = v[ok, 0], v[ok, 1]
    m11, m12, m22, vs1, vs2, w, lam, stuck = (a[ok] for a in (m11, m12, m22, vs1, vs2, w, lam, stuck))
    slips = np.stack((v1, v2, v1 - v2, v1 + v2), axis=1)
    assert np.all(slips[stuck] == 0.0)
    assert np.all(np.abs(lam) <= w * (1.0 + 1e-12) + 1e-18)
    slipping = ~stuck & (w > 0.0)
    assert np.array_equal(lam[slipping], -w[slipping] * np.sign(slips[slipping]))
    a = np.array(A_COLS)
    scale = 1e-12 * (1.0 + np.abs(m11 * vs1) + np.abs(m22 * vs2) + w.sum(axis=1))
    assert np.all(np.abs(lam @ a[:, 0] - (m11 * (v1 - vs1) + m12 * (v2 - vs2))) <= scale)
    assert np.all(np.abs(lam @ a[:, 1] - (m12 * (v1 - vs1) + m22 * (v2 - vs2))) <= scale)
    assert np.all(lam * slips <= 0.0)


def test_kernel_split_of_four_stuck_actuators_is_the_least_norm_split():
    rng = np.random.default_rng(3)
    n = 2000
    w = rng.uniform(0.0, 0.006, (n, 4)) * rng.choice([0.01, 1.0], (n, 4))
    a = np.array(A_COLS)
    z0 = rng.uniform(-1.0, 1.0, (n, 4)) * w
    r1, r2 = z0 @ a[:, 0], z0 @ a[:, 1]
    use = np.ones(4, dtype=bool)
    scratch = (np.empty((6, 4)), np.empty((4, 4), dtype=bool))
    settled = 0
    for i in range(n):
        z = np.zeros(4)
        if not cs.split4(r1[i], r2[i], w[i], use, z, scratch):
            continue
        settled += 1
        ref = friction.least_norm_split(A_COLS, list(-w[i]), list(w[i]), float(r1[i]), float(r2[i]))
        assert np.allclose(z, ref, rtol=0.0, atol=1e-13 * (1.0 + w[i].sum())), i
        assert abs(z @ a[:, 0] - r1[i]) <= 1e-15 and abs(z @ a[:, 1] - r2[i]) <= 1e-15
    assert settled > 0.99 * n


def _step_both(members, theta, omega, coil, command, force, motor, stops=True):
    """The batched step of the same members by the kernel and by numpy."""
    dev = BatchDevice.from_devices(members, DT)
    out = []
    for on in (True, False):
        was = cs.set_enabled(on)
        try:
            out.append(bdyn.step(dev, theta[:, 0].copy(), theta[:, 1].copy(), omega[:, 0].copy(),
                                 omega[:, 1].copy(), coil.copy(), command.copy(), force[:, 0].copy(),
                                 force[:, 1].copy(), DT, motor_torque=motor.copy(), stops=stops))  # fmt: skip
        finally:
            cs.set_enabled(was)
    return out


def _assert_same(a, b) -> None:
    (sa, ia), (sb, ib) = a, b
    for x, y in zip(sa, sb):
        assert np.all(np.abs(x - y) <= _TOLERANCE * (1.0 + np.abs(y)))
    for name in BatchStepInfo._fields:
        x, y = getattr(ia, name), getattr(ib, name)
        if name == "passes":  # a member left to the scalar core counts the scalar's passes
            continue
        if x.dtype == bool:
            assert np.array_equal(x, y), name
        else:
            assert np.all(np.abs(x - y) <= _TOLERANCE * (1.0 + np.abs(y))), name
    assert np.all(np.abs(ia.residual - ib.residual) <= _TOLERANCE * (1.0 + np.abs(ib.kinetic_before)))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), stops=st.booleans())
def test_kernel_step_equals_the_numpy_step_on_random_states(seed, stops):
    """Moving, slipping, stuck, at and beyond a stop, coupled and decoupled, with hand forces
    and motor torques: every state and every field of the step's books."""
    rng = np.random.default_rng(seed)
    _assert_same(*_step_both(*_kicked(rng, 60), stops=stops))


def test_kernel_leaves_what_it_does_not_settle_to_the_scalar_core():
    """A non-finite input gets the scalar core's error; an elbow too fast for one step is split
    by the scalar core (so the books still close) in a batch that steps the others itself."""
    d = Device.default()
    n = 4
    th = np.tile(d.inverse_kinematics(0.0, 0.40), (n, 1))
    om = np.zeros((n, 2))
    om[1] = (-40.0, 40.0)  # h·|ω1 − ω2| = 0.08 > MAX_ELBOW_TURN: the scalar splits the step
    cmd = np.tile([0.5, 0.5, 0.2, 0.0], (n, 1))
    f = np.tile([3.0, -2.0], (n, 1))
    a, b = _step_both([d] * n, th, om, np.zeros((n, 4)), cmd, f, np.zeros((n, 2)))
    _assert_same(a, b)
    assert a[1].substeps[1] > 1 and np.all(a[1].substeps[[0, 2, 3]] == 1)
    f[2, 0] = np.nan
    was = cs.set_enabled(True)
    try:
        dev = BatchDevice.from_devices([d] * n, DT)
        try:
            bdyn.step(dev, th[:, 0], th[:, 1], om[:, 0], om[:, 1], np.zeros((n, 4)), cmd, f[:, 0], f[:, 1], DT)
        except bdyn.dynamics.StepError as e:
            assert "batch member 2" in str(e) and "non-finite" in str(e)
        else:
            raise AssertionError("a NaN hand force was stepped")
    finally:
        cs.set_enabled(was)


def test_kernel_sends_every_stop_a_member_runs_into_to_the_scalar_core():
    """At each of the six joint limits (θ1, θ2, elbow; low and high), moving into it: the
    kernel leaves the member to the scalar core, which imposes the stop; away from the limits
    nothing is imposed. Same numbers as the numpy step."""
    d = Device.default()
    lim = d.limits
    mid1, mid_el = sum(lim.theta1) / 2, sum(lim.elbow) / 2
    poses, vels = [], []
    for t1, el, w in (
        (lim.theta1[0], mid_el, (-2.0, -2.0)), (lim.theta1[1], mid_el, (2.0, 2.0)),
        (mid1, lim.elbow[0], (2.0, -2.0)), (mid1, lim.elbow[1], (-2.0, 2.0)),
    ):  # fmt: skip
        poses.append((t1, t1 + el))
        vels.append(w)
    for t2, w in ((lim.theta2[0], (0.0, -2.0)), (lim.theta2[1], (0.0, 2.0))):
        t1 = min(max(t2 - mid_el, lim.theta1[0] + 0.05), lim.theta1[1] - 0.05)
        poses.append((t1, t2))
        vels.append(w)
    n = len(poses)
    theta, omega = np.array(poses), np.array(vels)
    free = np.vstack((theta, [[mid1, mid1 + mid_el]]))
    args = (np.zeros((n + 1, 4)), np.zeros((n + 1, 4)), np.zeros((n + 1, 2)), np.zeros((n + 1, 2)))
    a, b = _step_both([d] * (n + 1), free, np.vstack((omega, [[0.3, -0.2]])), *args)
    _assert_same(a, b)
    info = a[1]
    inside = (info.stop_torque[:n] != 0.0).any(axis=1)
    assert inside.sum() >= 4, f"only {inside.sum()} of the limits hit"  # θ2 rows may be outside the others
    assert np.all(info.stop_torque[n] == 0.0)
