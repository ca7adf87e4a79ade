"""One physics step, batched against the scalar ``dynamics.step`` (the reference), MJX-style:
kick scalar states into non-trivial places (moving, slipping, stuck, at a stop, coupled and
decoupled devices side by side), copy them in, run one step in both, compare every field of
``StepInfo`` by name.

Every test runs on both implementations of the batched step (``engine``: numpy, and the
numba kernel).

_TOLERANCE: the batch runs the scalar's formulas in the scalar's order, and members the
scalar steps otherwise (a stop imposed) are stepped by the scalar itself, so agreement is to
round-off: 1e-12 relative to each field's scale.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pter_lab.batch import dynamics as bdyn
from pter_lab.batch.device import BatchDevice
from pter_lab.physics import dynamics
from pter_lab.physics.device import ActuatorSpec, Device
from pter_lab.physics.dynamics import State, StepInfo

_TOLERANCE = 1e-12
DT = 0.001


def _devices() -> list[Device]:
    base = Device.default()
    return [
        base,
        Device.load("decoupled"),
        replace(base, m11=0.08, m22=0.03, m12=-0.02, l1=0.25, l2=0.35,
                actuators=(ActuatorSpec(4.0, 0.0, 0.0),) + (ActuatorSpec(2.0, 0.03, 0.02),) * 3),  # fmt: skip
        replace(base, limits=None),
    ]


def _kicked(rng: np.random.Generator, n: int):
    """States, commands and forces of n members: interior poses, poses at and beyond a stop
    moving into it, still and fast members, stuck brakes and slipping clutches."""
    devs = _devices()
    members = [devs[i % len(devs)] for i in range(n)]
    theta = np.empty((n, 2))
    for i, d in enumerate(members):
        lim = d.limits or Device.default().limits
        t1 = rng.uniform(*lim.theta1)
        el = rng.uniform(*lim.elbow)
        theta[i] = (t1, t1 + el)
        if i % 5 == 0:  # right at the lower θ1 stop, or a hair inside the elbow limit
            theta[i, 0] = lim.theta1[0] + rng.choice([0.0, 1e-6, -1e-7])
            theta[i, 1] = theta[i, 0] + lim.elbow[0] + abs(rng.normal(0.0, 0.01))
    omega = rng.normal(0.0, 1.5, (n, 2)) * rng.choice([0.0, 1e-4, 1.0], (n, 1))
    omega[::5, 0] = -abs(omega[::5, 0]) - 0.5  # into the stop
    coil = rng.uniform(0.0, 3.0, (n, 4)) * rng.choice([0.0, 1.0], (n, 4))
    command = rng.uniform(0.0, 7.0, (n, 4)) * rng.choice([0.0, 1.0], (n, 4))
    command[::7] = [6.0, 6.0, 0.0, 0.0]  # brakes locked
    force = rng.normal(0.0, 10.0, (n, 2)) * rng.choice([0.0, 1.0], (n, 1))
    motor = rng.normal(0.0, 0.5, (n, 2)) * rng.choice([0.0, 1.0], (n, 1))
    return members, theta, omega, coil, command, force, motor


def _compare(name: str, got: np.ndarray, want, i: int) -> None:
    want = np.asarray(want, dtype=float)
    got = np.asarray(got, dtype=float)
    scale = 1.0 + np.abs(want)
    assert np.all(np.abs(got - want) <= _TOLERANCE * scale), f"member {i}: {name} {got} != {want}"


@pytest.mark.parametrize("stops", [True, False])
def test_one_step_every_field_equals_the_scalar(stops, engine):
    rng = np.random.default_rng(42 + stops)
    n = 400
    members, theta, omega, coil, command, force, motor = _kicked(rng, n)
    dev = BatchDevice.from_devices(members, DT)
    (t1, t2, w1, w2, c), info = bdyn.step(dev, theta[:, 0].copy(), theta[:, 1].copy(), omega[:, 0].copy(),
                                          omega[:, 1].copy(), coil.copy(), command, force[:, 0].copy(),
                                          force[:, 1].copy(), DT, motor_torque=motor, stops=stops)  # fmt: skip
    assert set(StepInfo._fields) <= set(info._fields), "a scalar StepInfo field the batch does not give"
    hit_stop = 0
    for i, d in enumerate(members):
        st, si = dynamics.step(d, State(tuple(theta[i]), tuple(omega[i]), tuple(coil[i])), tuple(command[i]),
                               tuple(force[i]), DT, motor_torque=tuple(motor[i]), stops=stops)  # fmt: skip
        _compare("theta", (t1[i], t2[i]), st.theta, i)
        _compare("omega", (w1[i], w2[i]), st.omega, i)
        _compare("coil", c[i], st.coil, i)
        for name in StepInfo._fields:
            _compare(name, getattr(info, name)[i], getattr(si, name), i)
        _compare("residual", info.residual[i], si.residual, i)
        hit_stop += si.stop_torque != (0.0, 0.0)
    if stops:
        assert hit_stop >= 10, "the kicked states should include stop impacts"


def test_a_step_split_on_its_end_velocity_equals_the_scalar(engine):
    """Elbow rates about the sub-step threshold (h·|ω1 − ω2| = MAX_ELBOW_TURN, 50 rad/s at
    1 ms) under hand forces: the scalar splits a step whose end velocity crosses it even when
    its start does not, and the batch step gives the same numbers for each member."""
    d = replace(Device.default(), limits=None)
    n = 300
    rng = np.random.default_rng(9)
    rate = dynamics.MAX_ELBOW_TURN / DT * rng.uniform(0.995, 1.0, n)  # just under it at the start
    theta = np.tile(d.inverse_kinematics(0.0, 0.40), (n, 1)) + rng.normal(0.0, 0.2, (n, 2))
    omega = np.stack((-0.5 * rate, 0.5 * rate), axis=1)
    force = rng.normal(0.0, 40.0, (n, 2))
    command = np.zeros((n, 4))
    dev = BatchDevice.from_devices([d] * n, DT)
    (t1, t2, w1, w2, _), info = bdyn.step(dev, theta[:, 0].copy(), theta[:, 1].copy(), omega[:, 0].copy(),
                                          omega[:, 1].copy(), np.zeros((n, 4)), command, force[:, 0].copy(),
                                          force[:, 1].copy(), DT)  # fmt: skip
    ends = 0
    for i in range(n):
        st, si = dynamics.step(d, State(tuple(theta[i]), tuple(omega[i])), (0.0,) * 4, tuple(force[i]), DT)
        assert DT * abs(omega[i, 0] - omega[i, 1]) <= dynamics.MAX_ELBOW_TURN
        ends += si.substeps > 1
        _compare("theta", (t1[i], t2[i]), st.theta, i)
        _compare("omega", (w1[i], w2[i]), st.omega, i)
        for name in StepInfo._fields:
            _compare(name, getattr(info, name)[i], getattr(si, name), i)
    assert 10 <= ends <= n - 10, "some steps split on their end velocity, some not"


def test_decoupled_books_close_to_round_off(engine):
    """With m12 = 0 every booked work adds up to ΔKE (the scalar's own claim), member by member."""
    rng = np.random.default_rng(5)
    n = 300
    dev = BatchDevice.from_devices([Device.load("decoupled")] * n, DT)
    th = np.stack((rng.uniform(0.0, 1.0, n), rng.uniform(1.2, 2.0, n)), axis=1)
    om = rng.normal(0.0, 2.0, (n, 2))
    command = rng.uniform(0.0, 1.0, (n, 4))
    f = rng.normal(0.0, 10.0, (n, 2))
    _, info = bdyn.step(dev, th[:, 0], th[:, 1], om[:, 0], om[:, 1], np.zeros((n, 4)), command,
                        f[:, 0], f[:, 1], DT)  # fmt: skip
    scale = 1e-12 * (1.0 + np.abs(info.kinetic_before) + np.abs(info.human_work))
    assert np.all(np.abs(info.residual) <= scale)
    assert np.all(info.power <= 1e-12)  # passive: no actuator gives energy


def test_a_locked_brake_pair_holds_exactly(engine):
    """Both brakes at full capacity against a moderate force: every member stays put, slip 0.0."""
    n = 50
    d = Device.default()
    dev = BatchDevice.from_devices([d] * n, DT)
    th1 = np.full(n, 0.6)
    th2 = np.full(n, 2.0)
    cap = np.tile([6.0, 6.0, 0.0, 0.0], (n, 1))
    angle = np.linspace(0.0, 2.0 * math.pi, n)
    fx, fy = 5.0 * np.cos(angle), 5.0 * np.sin(angle)
    coil = cap.copy()
    w1 = np.zeros(n)
    w2 = np.zeros(n)
    for _ in range(20):
        (th1, th2, w1, w2, coil), info = bdyn.step(dev, th1, th2, w1, w2, coil, cap, fx, fy, DT)
    assert np.all(th1 == 0.6) and np.all(th2 == 2.0)
    assert np.all(info.stuck[:, :2])
    assert np.all(info.slip == 0.0)


def test_take_picks_the_members_devices_and_arrays():
    """``BatchDevice.take`` (the predictions' rows, repeats allowed, taken again from a take):
    each row's scalar device and array values are its member's."""
    devs = [Device.default(), replace(Device.default(), l1=0.31), replace(Device.default(), l2=0.29)]
    bd = BatchDevice.from_devices(devs, 0.001)
    idx = np.array([2, 0, 2, 1])
    sub = bd.take(idx)
    assert len(sub.devices) == sub.n == 4
    assert [sub.devices[k] for k in range(4)] == [devs[i] for i in idx] == list(sub.devices)
    assert list(sub.devices[1:3]) == [devs[0], devs[2]]
    np.testing.assert_array_equal(sub.l1, bd.l1[idx])
    np.testing.assert_array_equal(sub.stop_rows, bd.stop_rows[idx])
    again = sub.take(np.array([3, 3, 0]))
    assert list(again.devices) == [devs[1], devs[1], devs[2]]
    np.testing.assert_array_equal(again.c_max, bd.c_max[[1, 1, 2]])
    idx[0] = 1  # the take keeps its own rows
    assert sub.devices[0] is devs[2]


def test_a_session_and_its_kalman_estimator_share_one_device_stack():
    """The law's stack of the members' devices serves its Kalman estimator and the session;
    a session on other device objects (or another dt) builds its own."""
    from pter_lab.batch.control import make_batch_law
    from pter_lab.batch.session import BatchSession
    from pter_lab.scenario import Scenario

    sc = Scenario.from_yaml(Path(__file__).resolve().parents[2] / "scenarios" / "guided_square.yaml")
    b = BatchSession.from_scenarios([sc, sc], law="impedance", translator="cone")
    b.step()  # the estimator is built at its first step
    assert b.device is b.law.device_stack and b.law._kalman.batch_device is b.device
    devs = list(b.device.devices)
    assert b.device.stacks(devs, b.device.dt) and not b.device.stacks(devs, 2 * b.device.dt)
    others = [Device.default(), devs[1]]  # equal, but another object
    assert not b.device.stacks(others, b.device.dt)
    law = make_batch_law("impedance", devs, [sc.path, sc.path], None, "cone", b.device.dt, 2)
    own = BatchSession(others, [sc.path, sc.path], law, dt=b.device.dt)
    assert own.device is not law.device_stack and np.array_equal(own.device.m11, law.device_stack.m11)
