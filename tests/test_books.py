"""The energy books: physical works that converge as h → 0, and what the session reports."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pter_lab.control import make_law
from pter_lab.control.base import ControlOutput, Law, Observation
from pter_lab.physics.device import Device
from pter_lab.physics.dynamics import State, step
from pter_lab.physics.hand import HandScript, ScriptedForce
from pter_lab.scenario import Scenario, Start
from pter_lab.session import TRACE_COLUMNS, Session
from tests.conftest import REPO, ideal_device, start_pose

COL = {c: i for i, c in enumerate(TRACE_COLUMNS)}


def push_session(dev: Device, law: Law, force: tuple[float, float], seconds: float, **kw) -> Session:
    script = HandScript((), (ScriptedForce(0.0, seconds + 1.0, constant=force),))
    return Session(dev, None, law, script=script, sensors_ideal=True, start=Start(start_pose(dev)), **kw)


def guided(name: str, h: float, **kw) -> Session:
    sc = Scenario.from_yaml(REPO / "scenarios" / f"{name}.yaml")
    sc = dataclasses.replace(sc, dt=h, sensors_ideal=True)
    s = Session.from_scenario(sc, law="impedance", translator="cone", **kw)
    s.run(int(round(sc.duration / h)))
    return s


def test_a_held_handle_books_no_human_work():
    """Brakes locked (`lock`), a 10 N push for 4 s: the handle does not move, so the hand does
    no work. (Booked as h·τᵀ(ṽ + v*)/2 it was 0.16–0.64 J, an O(h) artefact.)"""
    dev = Device.default()
    s = push_session(dev, make_law("lock", dev, None), (6.0, -8.0), 4.3)
    s.run(300)  # the coils need ~0.1 s to hold 10 N; the handle moves a little meanwhile
    before, x0 = s.ledger.snapshot(), dev.handle(*s.state.theta)
    s.run(4000)
    assert dev.handle(*s.state.theta) == x0
    assert abs(s.ledger.human_work - before.human_work) < 1e-6
    assert abs(s.ledger.stopping - before.stopping) < 1e-6


@pytest.mark.parametrize("law", ["free", "impedance"])
def test_human_work_is_the_sum_of_force_times_displacement_of_the_trace(law):
    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_base_arc.yaml")
    s = Session.from_scenario(sc, law=law, record=True)
    s.run(4000)
    r = np.array(s.rows)
    x = np.vstack([s.device.handle(*s.start.theta), r[:, [COL["x"], COL["y"]]]])
    fdx = np.sum(r[:, COL["fx"]] * np.diff(x[:, 0]) + r[:, COL["fy"]] * np.diff(x[:, 1]))
    assert s.ledger.human_work > 0.05
    assert abs(s.ledger.human_work - fdx) < 1e-9
    assert r[-1, COL["human_work"]] == s.ledger.human_work


@pytest.mark.slow
def test_halving_h_changes_the_books_of_a_guided_drag_by_little():
    """guided_base_arc, impedance + cone, ideal sensors: the trajectory has converged at
    1 ms; the human work must have too, and the discretisation term `stopping` halves."""
    a, b = guided("guided_base_arc", 1e-3), guided("guided_base_arc", 5e-4)
    ha, hb = a.ledger.human_work, b.ledger.human_work
    assert abs(ha - hb) < 0.02 * abs(hb)
    assert b.ledger.stopping / a.ledger.stopping == pytest.approx(0.5, abs=0.05)
    assert abs(a.ledger.residual) < 1e-4 * ha and abs(b.ledger.residual) < abs(a.ledger.residual)
    for led in (a.ledger, b.ledger):  # each slip work converges too (within 2 %)
        assert all(d <= 0.0 for d in led.dissipated)
    assert sum(a.ledger.dissipated) == pytest.approx(sum(b.ledger.dissipated), rel=0.02)


def test_a_motor_held_by_a_stuck_brake_books_no_motor_work():
    """The active twin's motor work is its torque over the joints' displacement: zero when held."""
    dev = ideal_device(0.0)
    s = State(start_pose(dev), (0.0, 0.0))
    total = 0.0
    for _ in range(1000):
        s, info = step(dev, s, (6.0, 0.0, 0.0, 0.0), (0.0, 0.0), 1e-3, motor_torque=(3.0, 0.0))
        total += info.motor_work
        assert abs(info.residual) < 1e-15
    assert total == 0.0


def test_motor_work_is_torque_times_joint_displacement():
    dev = ideal_device(0.012)
    s = State(start_pose(dev), (0.5, -0.3))
    th0 = s.theta
    motor = (0.4, -0.25)
    total = 0.0
    for _ in range(500):
        s, info = step(dev, s, (0.0, 0.0, 0.3, 0.0), (1.0, 2.0), 1e-3, motor_torque=motor)
        total += info.motor_work
    moved = (s.theta[0] - th0[0], s.theta[1] - th0[1])
    assert total == pytest.approx(motor[0] * moved[0] + motor[1] * moved[1], rel=1e-12, abs=1e-15)


class BuggyPassive(Law):
    """A law that says it is passive and still asks for motor torque."""

    name = "buggy"
    passive = True

    def control(self, obs: Observation) -> ControlOutput:
        return ControlOutput((0.0, 0.0, 0.0, 0.0), motor_torque=(2.0, -1.5))


def test_a_passive_law_cannot_drive_the_motors():
    dev = Device.default()
    law = BuggyPassive(dev, None, {}, None, 1e-3)
    s = Session(dev, None, law, sensors_ideal=True)
    s.run(500)
    assert s.ledger.motor_work == 0.0
    assert s.ledger.kinetic < 1e-12  # at rest, no hand: nothing may move it
    assert s.frame.out.motor_torque == (0.0, 0.0)


def test_a_stop_impact_of_the_coupled_device_creates_no_energy():
    """Coupled device driven into the elbow stop at 20 rad/s (1 ms). The midpoint metric of
    the impact step made the node energy come out above every booked work (+1.2e-2 J over a
    run); the inelastic impact now takes that excess out, the ledger reports it, and the
    created energy is exactly the sum and maximum of the steps' positive residuals."""
    dev = Device.default()
    s = Session(dev, None, make_law("free", dev, None), sensors_ideal=True,
                start=Start(dev.inverse_kinematics(0.0, 0.55), (10.0, -10.0)))  # fmt: skip
    pos, fixes = [], []
    for _ in range(400):
        info = s.step().info
        pos.append(max(0.0, info.residual))
        fixes.append(info.impact_fix)
        if info.stop_torque != (0.0, 0.0):
            assert info.residual <= 1e-12  # no energy created in an impact step
    assert s.ledger.joint_stops < -0.1  # it hit the stop
    assert max(fixes) > 0.0 and s.ledger.impact_correction == pytest.approx(sum(fixes), rel=1e-12)
    assert s.ledger.created_max_step == max(pos)
    assert s.ledger.created_total == pytest.approx(sum(pos), rel=1e-12)
    e = s.metrics(scenario="x", wall_time=0.0)["energy_J"]
    assert e["created_max_step"] == max(pos) and e["impact_correction"] == s.ledger.impact_correction
    # the correction is small next to the loss the stop booked
    assert s.ledger.impact_correction < 1e-2 * -s.ledger.joint_stops
    assert s.ledger.residual < 1e-6


def test_coast_into_a_stop_the_node_velocity_is_only_scaled():
    """The impact correction scales the node velocity; it leaves the angles to the step."""
    dev = Device.default()
    s = State(dev.inverse_kinematics(0.0, 0.55), (10.0, -10.0))
    for _ in range(400):
        s0 = s
        s, info = step(dev, s, (0.0,) * 4, (0.0, 0.0), 1e-3)
        assert s.theta == (s0.theta[0] + 1e-3 * info.velocity[0], s0.theta[1] + 1e-3 * info.velocity[1])
        assert info.kinetic_after - info.kinetic_before <= info.human_work + 1e-15


def test_the_decoupled_device_creates_no_energy():
    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_base_arc.yaml")
    sc = dataclasses.replace(sc, device=dataclasses.replace(sc.device, m12=0.0))
    s = Session.from_scenario(sc)
    s.run(3000)
    assert s.ledger.created_max_step < 1e-15 and abs(s.ledger.residual) < 1e-12


def test_law_diagnostics_reach_the_metrics():
    dev = Device.default()
    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_base_arc.yaml")
    for law, translator, key in (("damping", None, "fit_residual"), ("impedance", "geometric", "region_found")):
        s = Session.from_scenario(sc, law=law, translator=translator)
        vals = [s.step().out.extra[key] for _ in range(1500)]
        tt = s.metrics(scenario="x", wall_time=0.0)["torque_tracking"]
        if key == "fit_residual":
            assert tt["fit_residual_rms"] == pytest.approx(math.sqrt(np.mean(np.square(vals))), rel=1e-12)
            assert tt["fit_residual_max"] == max(vals) and tt["region_found_fraction"] is None
        else:
            assert tt["region_found_fraction"] == pytest.approx(np.mean(vals), rel=1e-12)
            assert tt["fit_residual_rms"] is None
    assert dev.m12 > 0.0


def test_a_stuck_brake_reports_zero_velocity_where_users_read_it():
    """Coupled device, brake 1 holding, the hand moving link 2: joint 1 does not move, and the
    trace, the final metrics and the frame say 0 for it (the node velocity is not 0)."""
    dev = Device.default()
    law = make_law("manual", dev, None, {"brake1": 6.0})
    s = push_session(dev, law, (-6.0, 2.0), 1.0, record=True)
    s.state = s.state._replace(coil=(6.0, 0.0, 0.0, 0.0))
    th1 = s.state.theta[0]
    node = []
    for _ in range(600):
        f = s.step()
        assert f.info.stuck[0] and f.info.velocity[0] == 0.0
        node.append(abs(f.state.omega[0]))
    assert s.state.theta[0] == th1 and abs(s.state.theta[1] - s.start.theta[1]) > 0.05
    assert max(node) > 1e-6  # M(θ)⁻¹p at the node is not the velocity that moved the angles
    r = np.array(s.rows)
    assert np.all(r[:, COL["omega1"]] == 0.0) and np.max(np.abs(r[:, COL["omega2"]])) > 0.1
    assert s.metrics(scenario="x", wall_time=0.0)["final"]["joint_velocity_deg_s"][0] == 0.0


@pytest.mark.parametrize("law", ["free", "damping", "impedance"])
def test_the_metrics_close_on_their_own_from_a_moving_start(law):
    """kinetic_final − kinetic_initial − (every work) = residual, read off the metrics alone,
    also when the run starts moving (a coast: the start's energy is in kinetic_initial)."""
    dev = Device.default()
    theta = start_pose(dev)
    s = Session(dev, None, make_law(law, dev, None, None, "cone" if law == "impedance" else None, 0.001),
                sensors_ideal=True, start=Start(theta, (1.0, -0.5)))  # rad/s
    s.run(400)
    e = s.metrics(scenario="coast", wall_time=0.0)["energy_J"]
    assert e["kinetic_initial"] > 1e-3 and e["impact_correction"] == 0.0
    works = (e["human_work"] + e["motor_work"] + sum(e["dissipated"].values()) + e["stopping"]
             + e["joint_stops"])  # fmt: skip
    assert e["kinetic_final"] - e["kinetic_initial"] - works == pytest.approx(e["residual"], abs=1e-12)
