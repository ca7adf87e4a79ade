"""The predictive law: its prediction is the simulator's own step, and it stays passive."""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.control import make_law
from pter_lab.control.base import Observation
from pter_lab.control.predictive import CANDIDATES, Predictive
from pter_lab.errors import InputError
from pter_lab.paths import load_path
from pter_lab.physics import dynamics
from pter_lab.physics.device import Device
from pter_lab.physics.dynamics import State
from pter_lab.scenario import Scenario
from pter_lab.session import Session

REPO = Path(__file__).resolve().parent.parent
PATHS = ("base_arc", "radial_line", "figure_eight", "square", "s_curve", "offset_circle", "straight_line")


def drag_session(name: str, params: dict) -> Session:
    """The guided drag ``name`` with realistic sensors under predictive with ``params``."""
    sc = Scenario.from_yaml(REPO / "scenarios" / f"guided_{name}.yaml")
    law = make_law("predictive", sc.device, sc.path, params, "cone", sc.dt)
    return Session(sc.device, sc.path, law, dt=sc.dt, hand=sc.hand, script=sc.script, sensors_ideal=sc.sensors_ideal,
                   seed=sc.seed, noise=sc.noise, start=sc.start)  # fmt: skip


def ideal_session(name: str, params: dict | None = None) -> Session:
    params = {"horizon_steps": 1, **(params or {})}
    sc = dataclasses.replace(Scenario.from_yaml(REPO / "scenarios" / f"guided_{name}.yaml"), sensors_ideal=True)
    law = make_law("predictive", sc.device, sc.path, params, "cone", sc.dt)
    return Session(sc.device, sc.path, law, dt=sc.dt, hand=sc.hand, script=sc.script, sensors_ideal=True,
                   start=sc.start)  # fmt: skip


@pytest.mark.parametrize("name, params", [("base_arc", {}), ("square", {}), ("square", {"lag_compensation": 1})])
def test_one_step_prediction_is_the_sessions_next_state(name, params):
    """With ideal sensors the law's predicted next state for the command it chose (angles,
    node velocities and coil state) is the session's actual next state, step after step
    (with lag compensation too: the prediction is of the command sent)."""
    s = ideal_session(name, params)
    chosen = set()
    for _ in range(1500):
        s.step()
        pred = s.law.last_prediction
        assert pred is not None
        for a, b in zip(pred.theta + pred.omega + pred.coil, s.state.theta + s.state.omega + s.state.coil):
            assert abs(a - b) <= 1e-12 * (1.0 + abs(b)), (s.k, pred, s.state)
        chosen.add(int(s.frame.out.extra["candidate"]))
    assert len(chosen) > 1  # the choice was exercised, not the cone answer every step


def test_the_coil_copy_follows_the_devices_lag():
    """The law's coil state after each command is the device's, realistic sensors and all."""
    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_radial_line.yaml")
    s = Session.from_scenario(sc, law="predictive")
    for _ in range(400):
        s.step()
        assert s.law.coil_model == s.state.coil


@pytest.mark.parametrize("params", [{}, {"plan_every": 3}, {"plan_every": 2, "reference": 1}])
def test_deterministic_and_passive_on_a_drag(params):
    """Two runs with the same seed agree to the bit; the books show no actuator doing work
    (planning every step, and spread over 2 or 3 steps)."""
    runs = []
    for _ in range(2):
        s = drag_session("figure_eight", params)
        s.run(1500)
        runs.append((s.state, s.ledger.human_work, s.tracker.err_sq))
        assert s.ledger.violations == 0 and s.ledger.max_actuator_power <= 1e-9
    assert runs[0] == runs[1]


def test_candidate_sets_nest():
    """Set 0 is the cone answer alone, set 1 its family, set 2 the full structured set; every
    candidate lies in [0, c_max]."""
    dev = Device.default()
    path = load_path(REPO / "paths" / "base_arc.yaml")
    sizes = []
    for c in (0, 1, 2):
        law = make_law("predictive", dev, path, {"candidates": c}, "cone")
        cone = (1.0, 0.0, 4.0, 0.5)
        cands = law.candidates(cone)
        assert cands[0] == cone
        for u in cands:
            assert all(0.0 <= a <= m for a, m in zip(u, law.c_max))
        sizes.append(len(cands))
    assert sizes == [1, 5, len(CANDIDATES)]


@st.composite
def situations(draw):
    dev = Device.default()
    path = load_path(REPO / "paths" / f"{draw(st.sampled_from(PATHS))}.yaml")
    s = draw(st.floats(0.0, path.length))
    px, py = path.point_at(s)
    nx, ny = path.normal_at(s)
    off = draw(st.floats(-0.02, 0.02))
    x, y = px + off * nx, py + off * ny
    if dev.reach_problem(x, y) is not None:
        x, y = px, py
    th = dev.inverse_kinematics(x, y)
    w = (draw(st.floats(-3.0, 3.0)), draw(st.floats(-3.0, 3.0)))
    f = (draw(st.floats(-30.0, 30.0)), draw(st.floats(-30.0, 30.0)))
    coil = tuple(draw(st.floats(0.0, 6.0)) for _ in range(4))
    params = {
        "horizon_steps": draw(st.sampled_from([1, 3, 10])),
        "chained": draw(st.sampled_from([0, 1])),
        "candidates": draw(st.sampled_from([1, 2])),
        "reference": draw(st.sampled_from([0, 1])),
        "lag_compensation": draw(st.sampled_from([0, 1])),
        "plan_every": draw(st.sampled_from([1, 2, 3])),
    }
    return dev, path, th, w, f, coil, params


@settings(max_examples=60, deadline=None)
@given(situations())
def test_passive_by_construction(sit):
    """Random poses near a path, velocities, hand forces, coil states and horizons: the
    command is finite and within [0, c_max], and the physics step it leads to has no
    actuator doing positive work."""
    dev, path, th, w, f, coil, params = sit
    law = make_law("predictive", dev, path, params, "cone")
    assert isinstance(law, Predictive)
    law.coil_model = coil
    # plan_every calls: a plan spread over them completes within, and each command is checked
    completed = 0
    for _ in range(int(params["plan_every"])):
        out = law.control(Observation(0.0, th, w, f))
        completed += law.last_prediction is not None
        u = out.capacities
        assert all(math.isfinite(a) and 0.0 <= a <= m for a, m in zip(u, law.c_max)), u
        _, info = dynamics.step(dev, State(th, w, coil), u, f, 0.001)
        assert all(p <= 1e-9 for p in info.power), info.power
        assert all(sw <= 1e-15 for sw in info.slip_work), info.slip_work
    assert completed >= 1  # the first plan completed within plan_every calls


@pytest.mark.parametrize("name, params", [("square", {"plan_every": 3}), ("figure_eight", {"plan_every": 2,
                         "reference": 1}), ("s_curve", {"plan_every": 4, "candidates": 1, "lag_compensation": 1})])
def test_a_plan_spread_over_steps_is_the_one_step_plan_from_its_start(name, params):
    """With ``plan_every`` = k the plan's predictions are made over up to k steps from the
    state it started from: its choice, cost and predicted state are, to the bit, those of the
    law planning every step given that same start (a copy of the law taken then, with
    plan_every 1); no step makes more than ⌈predictions / k⌉ of them; in between the chosen
    candidate is held by kind, rebuilt from each step's state."""
    s = drag_session(name, params)
    k = params["plan_every"]
    jobs = (len(CANDIDATES) if params.get("candidates", 2) == 2 else 5) + params.get("reference", 0)
    quota = -(-jobs // k)  # predictions a step may make: the distinct candidates' (and the twin's), over k
    plans = 0
    start = None
    for _ in range(1200):
        if s.law.plan is None:  # this step starts a plan: the same law, planning every step
            twin = copy.deepcopy(s.law)
            twin.p["plan_every"] = 1.0
            k0 = s.k
        f = s.step()
        if s.k - 1 == k0:  # what the law was given on the plan's first step
            start = Observation(k0 * s.dt, f.reading.theta, f.reading.omega, f.reading.force)
        assert 1 <= f.out.extra["predictions"] <= quota
        if s.law.plan is not None:
            assert s.law.last_prediction is None
            continue
        ref = twin.step(start)
        age = s.k - 1 - k0
        assert age <= k - 1 and s.law.index == int(ref.extra["candidate"])
        assert f.out.extra["predicted_cost"] == ref.extra["predicted_cost"]
        assert s.law.last_prediction == twin.last_prediction is not None
        if age == 0:
            assert f.out.capacities == ref.capacities
        plans += 1
    assert plans >= 1200 // k - 1
    assert s.ledger.violations == 0


@pytest.mark.parametrize("field, value, expected", [("plan_every", 0, ">= 1"), ("plan_every", 2.5, "an integer"),
                         ("plan_every", 11, "<= 10"), ("plan_every", "fast", "an integer"),
                         ("horizon_steps", 1.5, "an integer"), ("candidates", 0.5, "an integer")])
def test_bad_params_are_refused_by_name(field, value, expected):
    dev = Device.default()
    with pytest.raises(InputError, match=expected) as e:
        make_law("predictive", dev, None, {field: value}, "cone")
    assert field in str(e.value) and str(value) in str(e.value)
