"""The batched Kalman estimator against N scalar ``ModelKalman``s, member by member.

The reference is the scalar estimator itself (:mod:`pter_lab.control.estimators.kalman`),
one instance per member, fed the same observations and commands. The sequences are
realistic: a true device stepped by the scalar physics under random capacity commands, hand
forces and (some members) motor torques, seen through quantised, noisy angles; a few
members are given an impact the model does not see (a jump of the angles beyond the restart
threshold) and a few are reset in mid-run.

_TOLERANCE: 1e-12 on angles (rad), velocities (rad/s) and coil states (N·m), and 1e-12
relative on the covariance. The batch runs the scalar's arithmetic in the scalar's order; the
only differences are numpy's sin/cos against the C library's in the last bit.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pter_lab.batch.control.estimators import BatchKalman
from pter_lab.batch.session import BatchSession
from pter_lab.control import make_law
from pter_lab.control.base import Observation
from pter_lab.control.estimators.kalman import RESET_INNOVATION, ModelKalman
from pter_lab.physics import dynamics
from pter_lab.physics.device import Device
from pter_lab.physics.dynamics import State
from pter_lab.scenario import Scenario
from pter_lab.session import Session

_TOLERANCE = 1e-12
ROOT = Path(__file__).resolve().parents[2]
DT = 0.001
DEFAULT = Device.load("default")
DECOUPLED = Device.load("decoupled")


def _truth_run(rng: np.random.Generator, n: int, steps: int, devices, *, jumps: bool = True):
    """Per step k: the sensed (t, θ, ω, F) of every member and the commands (capacities,
    motor torque) the 'law' sends after seeing them, from a true device stepped by the scalar
    physics (quantised angles with noise, backward-difference velocity)."""
    states = [State((rng.uniform(0.3, 1.2), 0.0), (rng.normal(0, 0.5), rng.normal(0, 0.5))) for _ in range(n)]
    states = [State((s.theta[0], s.theta[0] + rng.uniform(0.8, 2.0)), s.omega) for s in states]
    motored = rng.random(n) < 0.3
    jump_at = np.where(rng.random(n) < 0.4, rng.integers(50, steps - 50, n), -1) if jumps else np.full(n, -1)
    prev = None
    for k in range(steps):
        theta = np.empty((n, 2))
        for i, (d, s) in enumerate(zip(devices, states)):
            q = math.radians(d.sensors.angle_range_deg) / 2**d.sensors.angle_bits
            noisy = np.array(s.theta) + rng.normal(0.0, math.radians(d.sensors.angle_noise_deg), 2)
            theta[i] = np.round(noisy / q) * q
            if k == jump_at[i]:  # an impact the model did not see
                theta[i] += 2.0 * RESET_INNOVATION * q
        omega = np.zeros((n, 2)) if prev is None else (theta - prev) / DT
        prev = theta
        force = rng.normal(0.0, 3.0, (n, 2))
        caps = rng.uniform(0.0, 0.6, (n, 4)) * (rng.random((n, 4)) < 0.5)
        motor = np.where(motored[:, None], rng.normal(0.0, 0.2, (n, 2)), 0.0)
        yield k * DT, theta, omega, force, caps, motor
        for i, d in enumerate(devices):
            states[i], _ = dynamics.step(d, states[i], tuple(caps[i]), tuple(force[i]), DT,
                                         motor_torque=tuple(motor[i]))  # fmt: skip


def _assert_same(batch: BatchKalman, ref: list[ModelKalman], got_theta, got_omega, seen, where: str) -> None:
    for i, e in enumerate(ref):
        if e.state is None:
            assert not batch.started[i], f"{where}: member {i} started, scalar not"
            continue
        np.testing.assert_allclose(batch.theta[i], e.state.theta, rtol=0, atol=_TOLERANCE, err_msg=f"{where} θ {i}")
        np.testing.assert_allclose(batch.omega[i], e.state.omega, rtol=0, atol=_TOLERANCE, err_msg=f"{where} ω {i}")
        np.testing.assert_allclose(batch.coil[i], e.state.coil, rtol=0, atol=_TOLERANCE, err_msg=f"{where} coil {i}")
        np.testing.assert_allclose(batch.P(i), e.P, rtol=_TOLERANCE, atol=1e-300, err_msg=f"{where} P {i}")
        assert batch.resets[i] == e.resets, f"{where}: member {i} resets {batch.resets[i]} != {e.resets}"
        np.testing.assert_allclose(got_theta[i], seen[i].theta, rtol=0, atol=_TOLERANCE)
        np.testing.assert_allclose(got_omega[i], seen[i].omega, rtol=0, atol=_TOLERANCE)


@pytest.mark.parametrize("seed", [1, 2])
def test_matches_scalar_kalman_member_by_member(seed, engine):
    """600 steps of 12 members (both bundled devices), commands, forces, motor torques,
    unseen impacts (restarts) and mid-run resets: estimate, coil, covariance and restart
    count equal the scalar estimators' at every step; the restarts do happen."""
    n, steps = 12, 600
    rng = np.random.default_rng(seed)
    devices = [DECOUPLED if i % 4 == 3 else DEFAULT for i in range(n)]
    ref = [ModelKalman(d, DT) for d in devices]
    batch = BatchKalman(devices, DT)
    on = rng.random(n) < 0.85  # the rest are never updated: untouched
    reset_at = {200: rng.random(n) < 0.3, 401: rng.random(n) < 0.3}
    for k, (t, theta, omega, force, caps, motor) in enumerate(_truth_run(rng, n, steps, devices)):
        if k in reset_at:
            batch.reset(reset_at[k])
            for i in np.flatnonzero(reset_at[k]):
                ref[i].reset()
        tt = np.full(n, t)
        got_theta, got_omega = batch.update(on, tt, theta, omega)
        seen = [e.update(Observation(t, tuple(theta[i]), tuple(omega[i]), tuple(force[i]))) if on[i] else None
                for i, e in enumerate(ref)]  # fmt: skip
        np.testing.assert_array_equal(got_theta[~on], theta[~on])
        _assert_same(batch, [e if on[i] else ModelKalman(devices[i], DT) for i, e in enumerate(ref)],
                     got_theta, got_omega, seen, f"seed {seed} step {k}")  # fmt: skip
        batch.commanded(on, caps, force, motor)
        for i in np.flatnonzero(on):
            ref[i].commanded(tuple(caps[i]), tuple(force[i]), tuple(motor[i]))
        for i in np.flatnonzero(batch.started):  # the covariance stays a covariance
            assert np.linalg.eigvalsh(batch.P(i)).min() > -1e-15
    assert sum(e.resets for e in ref) > 0, "no restart exercised"
    assert not batch.started[~on].any()


def test_a_member_that_cannot_be_stepped_coasts_as_the_scalar_and_the_others_stay_exact(engine):
    """A non-finite estimate makes the physics step raise StepError: that member coasts (the
    scalar estimator's fallback), the others are stepped exactly as before."""
    n = 5
    rng = np.random.default_rng(9)
    devices = [DEFAULT] * n
    ref = [ModelKalman(d, DT) for d in devices]
    batch = BatchKalman(devices, DT)
    everyone = np.ones(n, dtype=bool)
    for k, (t, theta, omega, force, caps, motor) in enumerate(_truth_run(rng, n, 40, devices, jumps=False)):
        if k == 0:
            omega[2] = (math.inf, 0.0)  # member 2 starts from a velocity the model cannot step
        got_theta, got_omega = batch.update(everyone, np.full(n, t), theta, omega)
        seen = [e.update(Observation(t, tuple(theta[i]), tuple(omega[i]), tuple(force[i]))) for i, e in enumerate(ref)]
        _assert_same(batch, ref, got_theta, got_omega, seen, f"step {k}")
        batch.commanded(everyone, caps, force, motor)
        for i, e in enumerate(ref):
            e.commanded(tuple(caps[i]), tuple(force[i]), tuple(motor[i]))
    assert ref[2].resets == 1 and batch.resets.tolist() == [0, 0, 1, 0, 0]


_finite = st.floats(-1.0, 1.0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    members=st.lists(
        st.tuples(
            st.floats(0.2, 1.4), st.floats(0.3, 2.8), st.tuples(_finite, _finite), st.tuples(_finite, _finite),
            st.tuples(*[st.floats(0.0, 1.5)] * 4), st.tuples(st.floats(-20, 20), st.floats(-20, 20)),
            st.tuples(_finite, _finite), st.floats(-80.0, 80.0), st.booleans(), st.booleans(),
        ),
        min_size=1, max_size=8,
    )
)  # fmt: skip
def test_one_predict_and_correct_is_the_scalars(members, engine):
    """Any start (angles, elbow, velocities) at t = 0 or later, any commands, hand force and
    motor torque, and an innovation of up to ±80 quanta (restarts beyond 40): after one start
    and one predict-correct, each member is the scalar estimator's, estimate and covariance."""
    n = len(members)
    devices = [DECOUPLED if m[9] else DEFAULT for m in members]
    ref = [ModelKalman(d, DT) for d in devices]
    batch = BatchKalman(devices, DT)
    th = np.array([(m[0], m[0] + m[1]) for m in members])
    w = 3.0 * np.array([m[2] for m in members])
    t0 = np.array([0.0 if m[8] else 0.25 for m in members])
    everyone = np.ones(n, dtype=bool)
    batch.update(everyone, t0, th, w)
    caps, force = np.array([m[4] for m in members]), np.array([m[5] for m in members])
    motor = np.array([m[6] for m in members])
    batch.commanded(everyone, caps, force, motor)
    q = batch.quantum
    th2 = th + DT * w + np.array([m[7] for m in members])[:, None] * q[:, None] * np.array([1.0, -0.5])
    w2 = np.array([m[3] for m in members])
    got = batch.update(everyone, t0 + DT, th2, w2)
    seen = []
    for i, e in enumerate(ref):
        e.update(Observation(float(t0[i]), tuple(th[i]), tuple(w[i]), tuple(force[i])))
        e.commanded(tuple(caps[i]), tuple(force[i]), tuple(motor[i]))
        seen.append(e.update(Observation(float(t0[i] + DT), tuple(th2[i]), tuple(w2[i]), tuple(force[i]))))
    _assert_same(batch, ref, *got, seen, "one step")


def _scalar_session(sc: Scenario, params: dict | None, i: int) -> Session:
    c = sc.controller
    if params is not None:
        params = {k: float(v[i]) for k, v in params.items()}
    lw = make_law(c.law, sc.device, sc.path, params or c.params, c.translator, sc.dt, source=sc.source)
    return Session(sc.device, sc.path, lw, dt=sc.dt, hand=sc.hand, script=sc.script,
                   sensors_ideal=sc.sensors_ideal, seed=sc.seed, noise=sc.noise, start=sc.start,
                   name=sc.name)  # fmt: skip


MIXED = {"estimator": np.array([1, 1, 0, 1, 1, 0, 1, 1.0]), "lag_compensation": np.array([0, 1, 1, 0, 1, 0, 0, 1.0])}


@pytest.mark.parametrize(
    ("law", "params", "steps"),
    [(None, None, 600), ("impedance", MIXED, 500), ("active", None, 500)],
    ids=["own-law", "mixed-estimator-and-lag-compensation", "active-twin"],
)
def test_guided_drags_with_realistic_sensors_match_the_scalar_sessions(law, params, steps):
    """The 7 bundled guided drags (realistic sensors; the default kalman estimator unless
    mixed with the filter per member) and one more on the decoupled device, as one batch
    beside the scalar sessions: trajectory and each kalman member's estimate equal to 1e-12
    at every step. The active twin drives motors: its motor torque enters the prediction."""
    scs = [replace(Scenario.from_yaml(p), sensors_ideal=False) for p in sorted(ROOT.glob("scenarios/guided_*.yaml"))]
    scs.append(replace(scs[0], device=DECOUPLED, seed=11, name=scs[0].name + " (decoupled)"))
    scs = [sc.with_controller(law, None) for sc in scs]
    batch = BatchSession.from_scenarios(scs, params=params)
    refs = [_scalar_session(sc, params, i) for i, sc in enumerate(scs)]
    kalman = [r.law.estimator.name == "kalman" for r in refs]
    assert any(kalman) and (params is None) == all(kalman)
    assert (law == "active") == (not batch.law.passive)  # the twin's motor torque enters the prediction
    kal = None
    for k in range(steps):
        batch.step()
        kal = batch.law._kalman
        for i, ref in enumerate(refs):
            ref.step()
            d = max(abs(ref.state.theta[0] - batch.theta1[i]), abs(ref.state.theta[1] - batch.theta2[i]))
            assert d <= _TOLERANCE, f"{scs[i].name}: {d:.3g} rad apart at step {k + 1}"
            if not kalman[i]:
                continue
            st = ref.law.estimator.state
            e = max(abs(st.theta[0] - kal.theta[i, 0]), abs(st.theta[1] - kal.theta[i, 1]),
                    abs(st.omega[0] - kal.omega[i, 0]), abs(st.omega[1] - kal.omega[i, 1]))  # fmt: skip
            assert e <= _TOLERANCE, f"{scs[i].name}: estimate {e:.3g} apart at step {k + 1}"
    assert kal is not None and kal.started.tolist() == kalman
