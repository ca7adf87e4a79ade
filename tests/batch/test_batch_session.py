"""The batched loop against the scalar ``Session`` (the reference), member by member.

Every bundled scenario is a member of one batch (different paths, scripts, durations,
seeds and, for one extra member, a different device); the scalar sessions run beside it.

With the compiled kernels the batch runs the scalar's arithmetic with the scalar's functions
(the C library's sin, cos, log; CPython's hypot): angles at every step and every metric are
the scalar's to the bit (==, a zero's sign included). Without them (numpy's sin, cos and log,
which some CPUs round differently) the issue's bar, _TOLERANCE: 1e-9 rad on the angles at every
step and 1e-9 relative on every metric, with an absolute floor of 1e-15 in the metric's unit
for books that are pure round-off (a locked pair's `stopping` of −3e-33 J).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pter_lab.batch import compiled_step
from pter_lab.batch.control import VECTORISED
from pter_lab.batch.session import BatchSession
from pter_lab.control import LAWS, make_law
from pter_lab.control.translators import TRANSLATORS
from pter_lab.physics.device import Device
from pter_lab.scenario import Scenario
from pter_lab.session import Session

EXACT = compiled_step.enabled()
_TOLERANCE = 0.0 if EXACT else 1e-9
_FLOOR = 0.0 if EXACT else 1e-15
# Steps of each drag compared under ideal sensors: the first 3 s (the 3 s drags whole). The
# batch of 13 members costs ~10 ms a step on this shared machine; the full 10 s drags would
# make this file several minutes.
IDEAL_STEPS = 3000
ROOT = Path(__file__).resolve().parents[2]
BUNDLED = sorted((ROOT / "scenarios").glob("*.yaml"))
MANUAL = {"brake1": 0.3, "brake2": 0.0, "clutch_direct": 0.8, "clutch_inverting": 0.2}


def _scenarios(ideal: bool) -> list[Scenario]:
    scs = [Scenario.from_yaml(p) for p in BUNDLED]
    scs = [replace(sc, sensors_ideal=ideal) for sc in scs]
    # one more member: the first drag on the decoupled device with another seed
    scs.append(replace(scs[0], device=Device.load("decoupled"), seed=7, name=scs[0].name + " (decoupled)"))
    return scs


def _scalar(sc: Scenario, law: str, translator: str | None, params: dict | None) -> Session:
    if params is None:  # the scenario's own params that the law declares (as BatchSession.from_scenarios)
        params = sc.with_controller(law, translator).controller.params
    lw = make_law(law, sc.device, sc.path, params, translator, sc.dt, source=sc.source)
    return Session(sc.device, sc.path, lw, dt=sc.dt, hand=sc.hand, script=sc.script,
                   sensors_ideal=sc.sensors_ideal, seed=sc.seed, noise=sc.noise, start=sc.start,
                   name=sc.name)  # fmt: skip


def _flat(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flat(v, prefix + k + ".")
        elif isinstance(v, list):
            for i, x in enumerate(v):
                yield f"{prefix}{k}[{i}]", x
        else:
            yield prefix + k, v


def assert_same_metrics(got: dict, want: dict, where: str) -> None:
    g, w = dict(_flat(got)), dict(_flat(want))
    assert g.keys() == w.keys(), f"{where}: keys differ: {sorted(g.keys() ^ w.keys())}"
    for key, a in w.items():
        b = g[key]
        if isinstance(a, float) and isinstance(b, float) and not (math.isnan(a) and math.isnan(b)):
            assert abs(a - b) <= _TOLERANCE * abs(a) + _FLOOR, f"{where}: {key} {b} != {a}"
            assert not EXACT or math.copysign(1.0, a) == math.copysign(1.0, b), f"{where}: {key} {b} != {a}"
        else:
            assert a == b and type(a) is type(b), f"{where}: {key} {b!r} != {a!r}"


def _run_both(scs, law, translator, params, steps_cap=None, parted_within=None):
    """Step the batch and the scalar sessions side by side: angles to _TOLERANCE at every step
    and the metrics at each member's end (assert_same_metrics). ``parted_within`` (relative):
    without the kernels the trajectories may part at a quantisation flip, and then only the
    headline metrics are held, to that."""
    parted = parted_within is not None and not EXACT
    batch = BatchSession.from_scenarios(scs, law=law, translator=translator, params=params)
    refs = [_scalar(sc, law, translator, params) for sc in scs]
    ends = [sc.steps if steps_cap is None else min(sc.steps, steps_cap) for sc in scs]
    worst = 0.0
    for k in range(max(ends)):
        batch.step()
        for i, (ref, end) in enumerate(zip(refs, ends)):
            if k >= end:
                continue
            ref.step()
            d = max(abs(ref.state.theta[0] - batch.theta1[i]), abs(ref.state.theta[1] - batch.theta2[i]))
            worst = max(worst, d)
            assert parted or d <= _TOLERANCE, f"{scs[i].name} under {law}: {d:.3g} rad apart at step {k + 1}"
            if k + 1 == end:
                where = f"{scs[i].name} under {law}/{translator}"
                got, want = batch.metrics(i, scenario="x"), ref.metrics(scenario="x", wall_time=0.0)
                if not parted:
                    assert_same_metrics(got, want, where)
                    continue
                for key in ("rms", "max"):
                    assert got["path_error_m"][key] == pytest.approx(want["path_error_m"][key], rel=parted_within)
                assert got["energy_J"]["human_work"] == pytest.approx(want["energy_J"]["human_work"], rel=parted_within)
    return worst


@pytest.mark.parametrize(
    "law, translator, params",
    [("free", None, None), ("lock", None, None), ("manual", None, MANUAL)],
)
def test_ideal_sensors_every_bundled_scenario_same_trajectory_and_metrics(law, translator, params):
    _run_both(_scenarios(ideal=True), law, translator, params, steps_cap=IDEAL_STEPS)


@pytest.mark.parametrize(
    "law, translator, params",
    [("impedance", "cone", None), ("damping", "cone", None), ("manual", None, MANUAL)],
)
def test_realistic_sensors_first_half_second_agree(law, translator, params):
    """Each member draws its own seeded noise stream; until the first quantisation flip the
    trajectories are the scalar's (the first 0.5 s of every bundled drag, here)."""
    _run_both(_scenarios(ideal=False), law, translator, params, steps_cap=500)


def test_manual_capacities_above_c_max_are_sent_as_c_max_in_both_engines():
    """The manual law's range is the same for every device (0–100 N·m): a value above the
    actuator's c_max is the command c_max in the scalar law and the batch law alike."""
    _run_both(_scenarios(ideal=True)[:3], "manual", None, {**MANUAL, "brake1": 50.0, "clutch_direct": 6.5},
              steps_cap=200)  # fmt: skip


def test_realistic_sensors_whole_guided_drags():
    """The 7 guided drags whole (8 s each), realistic sensors, impedance + cone, one batch beside
    the scalar sessions. With the kernels every step's angles and each drag's metrics
    dictionary are the scalar's to the bit; without them numpy's functions may round
    differently, the first quantisation flip then parts the trajectories, and the issue's bar
    holds: the headline metrics within 2 %."""
    scs = [replace(Scenario.from_yaml(p), sensors_ideal=False) for p in sorted(ROOT.glob("scenarios/guided_*.yaml"))]
    assert len(scs) == 7
    _run_both(scs, "impedance", "cone", None, parted_within=0.02)


def test_metrics_of_a_member_are_the_scalar_metrics_dictionary():
    sc = Scenario.from_yaml(ROOT / "scenarios" / "clutch_holds_circle.yaml")
    batch = BatchSession.from_scenarios([sc])
    ref = Session.from_scenario(sc)
    for _ in range(300):
        batch.step()
        ref.step()
    got = batch.metrics(0, wall_time=1.5)
    want = ref.metrics(scenario=sc.name, wall_time=1.5)
    assert_same_metrics(got, want, sc.name)
    assert got["scenario"] == sc.name and got["law"] == "manual"


def test_reset_replays_the_same_run():
    scs = _scenarios(ideal=False)[:4]
    batch = BatchSession.from_scenarios(scs, law="manual", params=MANUAL)
    batch.run(200)
    first = batch.theta.copy()
    batch.reset()
    batch.run(200)
    assert np.array_equal(batch.theta, first)


def test_different_laws_or_dt_in_one_batch_are_refused():
    a = Scenario.from_yaml(ROOT / "scenarios" / "free_drag.yaml")
    b = Scenario.from_yaml(ROOT / "scenarios" / "lock_holds.yaml")
    with pytest.raises(ValueError, match="one law"):
        BatchSession.from_scenarios([a, b])
    with pytest.raises(ValueError, match="one dt"):
        BatchSession.from_scenarios([a, replace(a, dt=0.002)])


EVERY_LAW = [(n, t) for n, c in LAWS.items() for t in (sorted(TRANSLATORS) if c.uses_translator else [None])]


@pytest.mark.parametrize("law, translator", EVERY_LAW, ids=[f"{n}-{t}" if t else n for n, t in EVERY_LAW])
def test_ideal_sensors_every_law_and_translator_same_trajectory(law, translator):
    """Every registered law under each of its translators, vectorised or not, steers every
    bundled drag as the scalar session does (the first 0.4 s; the laws' own outputs are
    compared over random observations in test_batch_laws.py)."""
    params = MANUAL if law == "manual" else None
    _run_both(_scenarios(ideal=True), law, translator, params, steps_cap=400)


def test_realistic_sensors_predictive_vectorised_first_half_second():
    """The vectorised predictive law (every member planning every step) in a realistic-sensor
    batch: the first 0.5 s of every bundled drag are the scalar sessions'."""
    assert "predictive" in VECTORISED
    _run_both(_scenarios(ideal=False), "predictive", "cone", None, steps_cap=500)


def test_predictive_planning_over_several_steps_runs_in_the_same_batch():
    """Members with plan_every > 1 (the scalar law on a masked subset) beside members planning
    every step, with and without lag compensation (which the law applies to its candidates,
    not to its choice): each member is its scalar session."""
    scs = _scenarios(ideal=False)[:6]
    params = [{"plan_every": 1.0 + i % 3, "lag_compensation": float(i // 3)} for i in range(len(scs))]
    scs = [
        replace(sc, controller=replace(sc.controller, law="predictive", translator="cone", params=p))
        for sc, p in zip(scs, params)
    ]
    batch = BatchSession.from_scenarios(scs, law="predictive", translator="cone")
    assert batch.law.looped.tolist() == [i % 3 != 0 for i in range(6)]
    refs = [Session.from_scenario(sc, law="predictive", translator="cone") for sc in scs]
    for k in range(300):
        batch.step()
        for i, ref in enumerate(refs):
            ref.step()
            d = max(abs(ref.state.theta[0] - batch.theta1[i]), abs(ref.state.theta[1] - batch.theta2[i]))
            assert d <= _TOLERANCE, f"{scs[i].name}: {d:.3g} rad apart at step {k + 1}"
