"""The invariants of the physics (docs/physics.md, docs/energy.md) and their closed forms, on the physics step."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pter_lab.physics.dynamics import State, step
from tests.conftest import ideal_device, start_pose

OFF = (0.0, 0.0, 0.0, 0.0)


def run(device, state, command, steps, h, *, hand=(0.0, 0.0), motor=(0.0, 0.0), stops=True):
    infos = []
    for _ in range(steps):
        state, info = step(device, state, command, hand, h, motor_torque=motor, stops=stops)
        infos.append(info)
    return state, infos


def test_a_held_joint_does_not_creep():
    """Brake 1 at 6 N·m against 3 N·m: stuck, θ1 moves less than 1e-12 rad in 5 s."""
    dev = ideal_device(0.0)
    th = start_pose(dev)
    s, infos = run(dev, State(th, (0.0, 0.0)), (6.0, 0.0, 0.0, 0.0), 5000, 1e-3, motor=(3.0, 0.0))
    assert abs(s.theta[0] - th[0]) < 1e-12
    assert all(i.stuck[0] for i in infos)
    assert infos[-1].torque[0] == pytest.approx(-3.0, abs=1e-12)  # exactly what holds it


@pytest.mark.parametrize("h", [1e-3, 5e-4])
def test_brake_slips_at_exactly_capacity(h):
    """Brake 1 at 1 N·m against 3 N·m, decoupled: θ1 − θ1(0) = (3 − 1)/m11 · t²/2.

    The discrete scheme (v_{k+1} = v_k + h·a, θ_{k+1} = θ_k + h·v_{k+1}) gives exactly
    a·h²·n(n+1)/2; that differs from the closed form by a·h·t/2, first order in h.
    """
    dev = ideal_device(0.0)
    th = start_pose(dev)
    a = (3.0 - 1.0) / dev.m11
    n = int(round(0.5 / h))
    s, infos = run(dev, State(th, (0.0, 0.0)), (1.0, 0.0, 0.0, 0.0), n, h, motor=(3.0, 0.0))
    moved = s.theta[0] - th[0]
    assert moved == pytest.approx(a * h * h * n * (n + 1) / 2, rel=1e-9)
    t = n * h
    err = moved - a * t * t / 2
    assert err == pytest.approx(a * h * t / 2, rel=1e-6)
    assert all(i.torque[0] == pytest.approx(-1.0, rel=1e-12) for i in infos)
    assert s.theta[1] == th[1]


def test_halving_h_halves_the_brake_error():
    dev = ideal_device(0.0)
    th = start_pose(dev)
    a = 2.0 / dev.m11
    errs = []
    for h in (2e-3, 1e-3, 5e-4):
        n = int(round(0.4 / h))
        s, _ = run(dev, State(th, (0.0, 0.0)), (1.0, 0.0, 0.0, 0.0), n, h, motor=(3.0, 0.0))
        errs.append(abs(s.theta[0] - th[0] - a * 0.4**2 / 2))
    assert errs[1] / errs[0] == pytest.approx(0.5, rel=1e-6)
    assert errs[2] / errs[1] == pytest.approx(0.5, rel=1e-6)


def _clutch_case(index, w0):
    dev = ideal_device(0.0)
    cmd = [0.0] * 4
    cmd[index] = 0.5
    s, infos = run(dev, State(start_pose(dev), w0), tuple(cmd), 3000, 1e-3)
    return dev, s, infos


def test_direct_clutch_transfers_momentum_and_loses_the_analytic_energy():
    w0 = (4.0, 1.0)
    dev, s, infos = _clutch_case(2, w0)
    m11, m22 = dev.m11, dev.m22
    wf = (m11 * w0[0] + m22 * w0[1]) / (m11 + m22)
    assert s.omega == pytest.approx((wf, wf), rel=1e-9)
    loss = 0.5 * m11 * m22 / (m11 + m22) * (w0[0] - w0[1]) ** 2
    booked = sum(i.slip_work[2] for i in infos) + sum(i.stopping for i in infos)
    assert -booked == pytest.approx(loss, rel=1e-9)
    assert m11 * s.omega[0] + m22 * s.omega[1] == pytest.approx(m11 * w0[0] + m22 * w0[1], rel=1e-12)
    # the clutch moved energy into the slower link 2, and ends stuck
    assert infos[0].transfer[0] > 0 and infos[-1].stuck[2]


def test_inverting_clutch_drives_the_links_to_opposite_rates():
    w0 = (2.5, 1.0)
    dev, s, infos = _clutch_case(3, w0)
    m11, m22 = dev.m11, dev.m22
    w1 = (m11 * w0[0] - m22 * w0[1]) / (m11 + m22)
    assert s.omega == pytest.approx((w1, -w1), rel=1e-9)
    assert s.omega[0] + s.omega[1] == pytest.approx(0.0, abs=1e-12)
    loss = 0.5 * m11 * m22 / (m11 + m22) * (w0[0] + w0[1]) ** 2
    booked = sum(i.slip_work[3] for i in infos) + sum(i.stopping for i in infos)
    assert -booked == pytest.approx(loss, rel=1e-9)
    assert m11 * s.omega[0] - m22 * s.omega[1] == pytest.approx(m11 * w0[0] - m22 * w0[1], rel=1e-12)


def _energy_series(dev, h, seconds, w0=(2.0, -1.5), every=100):
    s = State(start_pose(dev), w0)
    e0 = dev.kinetic_energy(*s.theta, *s.omega)
    out = []
    for k in range(int(round(seconds / h))):
        s, _ = step(dev, s, OFF, (0.0, 0.0), h, stops=False)
        if k % every == 0:
            out.append(dev.kinetic_energy(*s.theta, *s.omega) / e0 - 1.0)
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("w0", [(2.0, -1.5), (24.0, -24.0)])
def test_free_coast_keeps_energy_for_60_s_without_drift(w0):
    """From (24, −24) rad/s the elbow rate swings about the sub-step threshold (50 rad/s at
    1 ms): split on the start velocity alone, the step map switched unsymmetrically between 1
    and 2 sub-steps and the energy drifted (4.8e-4 after 60 s, growing); split on the start and
    the end velocity, the error stays ~1.7e-5."""
    dev = ideal_device(0.012)
    rel = _energy_series(dev, 1e-3, 60.0, w0=w0)
    assert np.max(np.abs(rel)) < 1e-4
    # no growth trend: the error of the last 10 s is no larger than that of the first 10 s (x1.5)
    n = len(rel) // 6
    assert np.max(np.abs(rel[-n:])) <= 1.5 * np.max(np.abs(rel[:n])) + 1e-12


@pytest.mark.slow
def test_a_strongly_coupled_free_coast_does_not_drift():
    """ρ = 0.99 at 1 ms: steps split where the links pass the aligned pose; before the end
    velocity was checked the energy fell from 1.3 % off in the first 5 s to 4.2 % in the last."""
    dev = dataclasses.replace(ideal_device(0.0495), m11=0.05, m22=0.05)
    rel = _energy_series(dev, 1e-3, 30.0, w0=(5.0, -3.0), every=10)
    n = len(rel) // 6
    assert np.max(np.abs(rel)) < 0.02
    assert np.max(np.abs(rel[-n:])) <= 1.2 * np.max(np.abs(rel[:n]))


def test_free_coast_error_is_second_order():
    dev = ideal_device(0.012)
    e1 = np.max(np.abs(_energy_series(dev, 2e-3, 5.0, every=50)))
    e2 = np.max(np.abs(_energy_series(dev, 1e-3, 5.0, every=100)))
    assert 3.0 < e1 / e2 < 5.0  # ≈ 4: second order


def test_ledger_closes_to_round_off_on_the_decoupled_device():
    """A busy run: hand forces, clutches slipping and sticking, stops hit (limits on)."""
    dev = ideal_device(0.0, limits=True, lag=0.015, residual=0.01)
    s = State(start_pose(dev), (0.0, 0.0))
    rng = np.random.default_rng(3)
    resid = 0.0
    hit_stop = False
    for k in range(4000):
        if k % 200 == 0:
            cmd = tuple(rng.uniform(0, 2, 4) * (rng.random(4) > 0.4))
            f = tuple(rng.normal(0, 15, 2))
        s, info = step(dev, s, cmd, f, 1e-3)
        resid += info.residual
        hit_stop |= info.joint_stops != 0.0
    assert abs(resid) < 1e-9
    assert hit_stop


def test_coupled_residual_is_small_and_shrinks_with_h():
    """m12 ≠ 0: the books close up to the integrator's error, which is first order in h
    when impulses act (measured: 1.2e-5 of the human work at h = 1 ms for this drag)."""
    dev = ideal_device(0.012, limits=False, lag=0.0, residual=0.01)
    out = []
    for h in (2e-3, 1e-3, 5e-4):
        s = State(start_pose(dev), (0.0, 0.0))
        resid = human = 0.0
        for k in range(int(round(2.0 / h))):
            t = k * h
            f = (3.0 * math.cos(3 * t), 3.0 * math.sin(2 * t))
            s, info = step(dev, s, (0.2, 0.1, 0.3, 0.0), f, h)
            resid += info.residual
            human += info.human_work
        out.append(abs(resid) / human)
    assert out[1] < 3e-5
    assert out[1] / out[0] == pytest.approx(0.5, abs=0.05)
    assert out[2] / out[1] == pytest.approx(0.5, abs=0.05)


@pytest.mark.parametrize("m12", [0.0, 0.012])
@pytest.mark.parametrize("clutch", [2, 3])
def test_a_locked_clutch_holds_its_circle_or_line_exactly(m12, clutch):
    """l1 = l2: direct clutch locked → r constant; inverting → polar angle constant."""
    dev = ideal_device(m12, limits=False, residual=0.01)
    s = State(start_pose(dev, 0.05, 0.40), (0.0, 0.0))
    cmd = [0.0] * 4
    cmd[clutch] = 6.0
    x0 = dev.handle(*s.theta)
    r0, phi0 = math.hypot(*x0), math.atan2(x0[1], x0[0])
    for k in range(3000):
        ang = 2 * math.pi * k / 750.0  # pushing in every direction in turn, within what 6 N·m holds
        f = (4.0 * math.cos(ang), 4.0 * math.sin(ang))
        s, info = step(dev, s, tuple(cmd), f, 1e-3)
        assert info.stuck[clutch]
        x = dev.handle(*s.theta)
        if clutch == 2:
            assert abs(math.hypot(*x) - r0) < 1e-9
        else:
            # distance from the radial line through the base at polar angle φ0
            assert abs(x[0] * math.sin(phi0) - x[1] * math.cos(phi0)) < 1e-9
    moved = math.hypot(x[0] - x0[0], x[1] - x0[1])
    assert moved > 0.01  # it really moved along the constraint


def test_joint_stops_are_inelastic_and_hold():
    dev = ideal_device(0.012, limits=True)
    lo = dev.limits.elbow[0]
    th = start_pose(dev, 0.0, 0.55)  # elbow near its lower limit
    s = State(th, (1.0, -1.0))  # closing the elbow fast
    elbows = []
    for _ in range(400):
        s, info = step(dev, s, OFF, (0.0, 0.0), 1e-3)
        elbows.append(s.theta[1] - s.theta[0])
        assert info.joint_stops <= 1e-15
    hit = next(k for k, d in enumerate(elbows) if abs(d - lo) < 1e-12)
    assert min(elbows) >= lo - 1e-12
    # inelastic: once at the stop it stays there (no bounce), while the links keep turning
    assert max(abs(d - lo) for d in elbows[hit:]) < 1e-9
    assert abs(s.omega[0]) > 0.1


def test_no_nan_near_singularity_limits_and_teleported_targets():
    from pter_lab.physics.hand import HandParams

    dev = ideal_device(0.012, limits=True, lag=0.015, residual=0.01)
    hand = HandParams()
    s = State(start_pose(dev, 0.0, 0.58), (0.0, 0.0))
    rng = np.random.default_rng(0)
    target = (0.0, 0.58)
    for k in range(6000):
        if k % 300 == 0:
            target = tuple(rng.uniform(-0.7, 0.7, 2))  # teleport, even outside the workspace
        x = dev.handle(*s.theta)
        (a, b), (c, d) = dev.jacobian(*s.theta)
        xd = (a * s.omega[0] + b * s.omega[1], c * s.omega[0] + d * s.omega[1])
        f = hand.force(target, (0.0, 0.0), x, xd)
        s, info = step(dev, s, tuple(rng.uniform(0, 6, 4)), f, 1e-3)
        assert all(map(math.isfinite, s.theta + s.omega))
        assert dev.limits.problem(*s.theta, tol=1e-9) is None
        assert max(info.power) <= 1e-9


def test_coil_lag_is_the_exact_first_order_response():
    from pter_lab.physics.dynamics import effective_capacity

    dev = ideal_device(0.0, lag=0.015, residual=0.01)
    coil = (0.0,) * 4
    for k in range(1, 31):
        coil, cap = effective_capacity(dev, coil, (3.0, 0.0, 10.0, -1.0), 1e-3)
        assert coil[0] == pytest.approx(3.0 * (1 - math.exp(-k * 1e-3 / 0.015)), rel=1e-12)
        assert coil[2] == pytest.approx(6.0 * (1 - math.exp(-k * 1e-3 / 0.015)), rel=1e-12)  # saturated command
        assert cap[1] == 0.01 and cap[3] == 0.01  # residual drag when off
