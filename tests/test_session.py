"""The session loop: bundled scenarios, passivity whatever the input, determinism."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.config import Fields
from pter_lab.control import make_law
from pter_lab.physics.device import Device
from pter_lab.physics.hand import HandParams, HandScript, ScriptedForce, TargetKey
from pter_lab.scenario import Scenario, Start
from pter_lab.session import Session

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((REPO / "scenarios").glob("*.yaml"))


@pytest.mark.parametrize("file", SCENARIOS, ids=[f.stem for f in SCENARIOS])
def test_every_bundled_scenario_loads_and_runs_passively(file):
    sc = Scenario.from_yaml(file)
    s = Session.from_scenario(sc)
    s.run(min(sc.steps, 800))
    m = s.metrics(scenario=sc.name, wall_time=0.0)
    assert m["passivity"]["violations"] == 0
    assert all(math.isfinite(v) for v in s.state.theta + s.state.omega)
    # the scenario survives a round trip through its own file format
    again = Scenario.from_fields(Fields(sc.to_dict(), str(file)))
    assert again.start.theta == pytest.approx(sc.start.theta, abs=1e-15)  # via degrees: an ulp
    assert again.script == sc.script and again.controller == sc.controller and again.hand == sc.hand


def test_bundled_scenarios_cover_every_path_and_the_basic_laws():
    scs = [Scenario.from_yaml(f) for f in SCENARIOS]
    paths = {Path(sc.path_spec).name for sc in scs if sc.path_spec}
    assert paths >= {p.name for p in (REPO / "paths").glob("*.yaml")}
    assert {sc.controller.law for sc in scs} >= {"free", "lock", "manual", "impedance"}


def test_clutch_scenarios_keep_the_handle_on_the_constraint():
    for name in ("clutch_holds_circle", "clutch_holds_radial_line"):
        sc = Scenario.from_yaml(REPO / "scenarios" / f"{name}.yaml")
        s = Session.from_scenario(sc)
        s.run(sc.steps)
        m = s.metrics(scenario=name, wall_time=0.0)
        # the 15 ms coil lag lets it drift a little before the clutch is at capacity
        assert m["path_error_m"]["max"] < 2e-5, name
        assert abs(m["progress_m"]) > 0.01  # it moved along the constraint


@settings(max_examples=60, deadline=None)
@given(
    law=st.sampled_from(["manual", "impedance", "damping", "force", "velocity_field", "lock", "free"]),
    translator=st.sampled_from(["cone", "geometric", "naive"]),
    caps=st.tuples(*[st.floats(0.0, 8.0) for _ in range(4)]),
    start=st.tuples(st.floats(-0.3, 0.3), st.floats(0.2, 0.55)),
    omega=st.tuples(st.floats(-8, 8), st.floats(-8, 8)),
    target=st.tuples(st.floats(-0.8, 0.8), st.floats(-0.8, 0.8)),
    push=st.tuples(st.floats(-30, 30), st.floats(-30, 30)),
    ideal=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_no_actuator_ever_does_positive_work(law, translator, caps, start, omega, target, push, ideal, seed):
    dev = Device.default()
    if dev.reach_problem(*start) is not None:
        start = (0.0, 0.40)
    from pter_lab.paths import load_path

    path = load_path(REPO / "paths" / "square.yaml")
    params = dict(zip(("brake1", "brake2", "clutch_direct", "clutch_inverting"), caps)) if law == "manual" else {}
    lw = make_law(law, dev, path, params, translator)
    script = HandScript(
        (TargetKey(0.0, start), TargetKey(0.2, target)),
        (ScriptedForce(0.05, 0.25, constant=push),),
    )
    s = Session(dev, path, lw, hand=HandParams(), script=script, sensors_ideal=ideal, seed=seed,
                start=Start(dev.inverse_kinematics(*start), omega))  # fmt: skip
    for _ in range(300):
        f = s.step()
        assert max(f.info.power) <= 1e-9
        assert all(math.isfinite(v) for v in f.state.theta + f.state.omega + f.info.torque)
    assert s.ledger.violations == 0
    assert all(d <= 0 for d in s.ledger.dissipated) and s.ledger.stopping <= 1e-12 and s.ledger.joint_stops <= 1e-12


def test_live_target_is_smoothed_without_force_spikes():
    dev = Device.default()
    s = Session(dev, None, make_law("free", dev, None), sensors_ideal=True)
    s.set_live_target((0.0, 0.40))
    s.run(50)
    s.set_live_target((0.10, 0.40))  # a 10 cm jump, as a 20 Hz browser update can make
    forces = [math.hypot(*s.step().hand_force) for _ in range(300)]
    # without smoothing the spring alone would jump to 400 N/m × 0.1 m = 40 N in one step
    steps = [abs(b - a) for a, b in zip(forces, forces[1:])]
    assert max(steps) < 2.0
    s.set_live_target(None)
    assert s.step().hand_force == (0.0, 0.0)


@pytest.mark.parametrize("estimator", ["filter", "kalman"])
def test_passivity_protects_where_the_active_twin_goes_unstable(estimator):
    """The hand lets go 1 cm off the line y = 0.35 m under a stiff undamped impedance. The
    active twin's motors put energy in with no hand at all (~1.6 J in 3 s) and the handle never
    settles: it oscillates across the line, about as far as it was let go, and is pushed along
    it. That holds for every sensor seed and either estimator (the file pins the filter; the
    Kalman estimate changes none of it), so four seeds of each are run."""
    sc = Scenario.from_yaml(REPO / "scenarios" / "released_off_path.yaml")
    c = sc.controller
    for seed in range(4):
        ctrl = dataclasses.replace(c, params={**c.params, "estimator": estimator})
        run = dataclasses.replace(sc, seed=seed, controller=ctrl)
        s = Session.from_scenario(run, law="active")  # the twin keeps the file's gains
        assert s.law.p["stiffness"] == 20000 and s.law.p["damping"] == 0
        x, off = [], []
        for _ in range(run.steps):
            hx, hy = run.device.handle(*s.step().state.theta)
            x.append(hx)
            off.append(hy - 0.35)
        off = np.array(off)
        e = s.metrics(scenario=run.name, wall_time=0.0)["energy_J"]
        assert e["motor_work"] > 0.5 and e["kinetic_final"] > 1e-3 and e["human_work"] == 0.0, seed
        assert np.sum(np.sign(off[1:]) * np.sign(off[:-1]) < 0) >= 40, seed  # across the line, on and on
        assert max(x) - x[0] > 0.05, seed  # and along it, with nobody pushing


@pytest.mark.parametrize("v", [(0.0, 0.3), (0.3, 0.0), (0.2, -0.2)], ids=["across", "along", "diagonal"])
def test_passive_impedance_catches_a_released_moving_handle(v):
    """Released 1 cm off the line while moving at 0.3 m/s (no hand), the passive impedance law
    never raises the kinetic energy in any step and stops the handle within ~1 cm of where it
    was let go (it can only brake the motion away from the path), while without a law the
    handle coasts tens of centimetres; the active twin, from the same start, gains energy."""
    sc = Scenario.from_yaml(REPO / "scenarios" / "released_off_path.yaml")
    th = sc.start.theta
    omega = tuple(float(x) for x in np.linalg.solve(np.array(sc.device.jacobian(*th)), np.array(v)))
    sc = dataclasses.replace(sc, start=Start(th, omega))
    runs = {}
    for law in ("impedance", "free", "active"):
        s = Session.from_scenario(sc, law=law)
        ke0 = sc.device.kinetic_energy(*th, *omega)
        prev, rise, moved = ke0, 0.0, 0.0
        x0 = np.array(sc.device.handle(*th))
        for _ in range(sc.steps):
            f = s.step()
            ke = f.info.kinetic_after
            rise, prev = max(rise, ke - prev), ke
            moved = max(moved, float(np.hypot(*(np.array(sc.device.handle(*f.state.theta)) - x0))))
        runs[law] = (ke0, rise, moved, s.metrics(scenario=sc.name, wall_time=0.0))
    ke0, rise, moved, m = runs["impedance"]
    assert rise <= 1e-12 and m["energy_J"]["kinetic_final"] == 0.0
    assert moved < 0.02 and m["path_error_m"]["max"] < 0.015
    assert runs["free"][2] > 0.1  # coasting, the same start goes > 10 cm
    ke0, rise, moved, m = runs["active"]
    assert rise > 1e-3 and m["energy_J"]["motor_work"] > 0.5


@pytest.mark.parametrize(
    "clutch, path, start",
    [("clutch_direct", "base_arc", [0.0, 0.40]), ("clutch_inverting", "radial_line", [0.0, 0.40])],
)
def test_manual_clutch_holds_the_constraint_to_1e9_under_a_scripted_drag(tmp_path, clutch, path, start):
    """A device without coil lag, the clutch held by `manual`, a scripted hand pushing in
    many directions: the handle stays on the base circle / radial line to 1e-9 m."""
    dev = (REPO / "pter_lab" / "data" / "pter.yaml").read_text().replace("time_constant: 0.015", "time_constant: 0")
    (tmp_path / "dev.yaml").write_text(dev)
    pushes = "\n".join(
        f"    - {{from: {0.25 * k}, to: {0.25 * k + 0.25}, constant: [{fx:.3f}, {fy:.3f}]}}"
        for k, (fx, fy) in enumerate((1.5 * math.cos(2.4 * j), 1.5 * math.sin(2.4 * j)) for j in range(12))
    )
    (tmp_path / "s.yaml").write_text(
        f"""version: 1
device: dev.yaml
path: {REPO / "paths" / (path + ".yaml")}
controller: {{law: manual, params: {{{clutch}: 6.0}}}}
duration: 3.0
sensors: realistic
start: {{handle: {start}}}
hand:
  forces:
{pushes}
"""
    )
    sc = Scenario.from_yaml(tmp_path / "s.yaml")
    s = Session.from_scenario(sc, record=True)
    s.run(sc.steps)
    x, y = (np.array([r[i] for r in s.rows]) for i in (5, 6))  # trace columns x, y
    if clutch == "clutch_direct":  # on the circle about the base through the start
        err = np.abs(np.hypot(x, y) - math.hypot(*start))
    else:  # on the radial line through the base and the start
        err = np.abs(x * start[1] - y * start[0]) / math.hypot(*start)
    assert err.max() < 1e-9
    assert np.hypot(x - start[0], y - start[1]).max() > 0.005  # the hand did move it along


def test_ledger_snapshot_does_not_move_with_later_steps():
    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_square.yaml")
    s = Session.from_scenario(sc)
    s.run(200)
    snap = s.ledger.snapshot()
    before = (list(snap.dissipated), list(snap.transfer), snap.human_work)
    s.run(200)
    assert (snap.dissipated, snap.transfer, snap.human_work) == before
    assert s.ledger.human_work != snap.human_work
