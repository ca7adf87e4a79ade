"""Simulated users: the follower's model pieces against closed forms, determinism, the
population, and the scenario/session hook."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.config import Fields
from pter_lab.errors import InputError
from pter_lab.paths import Line, load_path
from pter_lab.scenario import Scenario
from pter_lab.session import Session
from pter_lab.users import DEFAULT_RANGES, Follower, FollowerParams, Population, ScriptUser, min_jerk_ramp, user_seed

REPO = Path(__file__).resolve().parent.parent
QUIET = dict(noise=0.0, wander=0.0, intent_rate=0.0)  # a follower with every random part off


def scenario_dict(law="free", user=None, path="offset_circle", duration=2.0, **extra) -> dict:
    p = load_path(REPO / "paths" / f"{path}.yaml")
    d = {
        "version": 1,
        "path": str(REPO / "paths" / f"{path}.yaml"),
        "controller": {"law": law},
        "duration": duration,
        "sensors": "ideal",
        "start": {"handle": list(p.point_at(0.0))},
        "user": user if user is not None else {"model": "follower", "seed": 3},
    }
    d.update(extra)
    return d


def run(d: dict, source: str = "test.yaml") -> tuple[Session, dict]:
    sc = Scenario.from_fields(Fields(d, source))
    s = Session.from_scenario(sc, record=True)
    s.run(sc.steps)
    return s, s.metrics(scenario="t", wall_time=0.0)


# -- the pieces ---------------------------------------------------------------------------------
def test_min_jerk_ramp_is_the_minimum_jerk_profile():
    tau = np.linspace(0.0, 1.0, 2001)
    r = np.array([min_jerk_ramp(x) for x in tau])
    assert r[0] == 0.0 and r[-1] == 1.0 and min_jerk_ramp(0.5) == pytest.approx(0.5, abs=1e-15)
    assert np.all(np.diff(r) >= 0.0)
    # zero velocity and acceleration at both ends (Flash & Hogan 1985): 30τ²(1−τ)², 60τ(1−τ)(1−2τ)
    h = 1e-4
    for end in (0.0, 1.0):
        v = (min_jerk_ramp(end + h) - min_jerk_ramp(end - h)) / (2 * h)
        assert abs(v) < 1e-6
    assert min_jerk_ramp(-1.0) == 0.0 and min_jerk_ramp(2.0) == 1.0
    v = np.gradient(r, tau)
    assert v[1000] == pytest.approx(30 * 0.25 * 0.25, rel=1e-5)


def held_follower(offset: float, **kw) -> tuple[Follower, tuple[float, float]]:
    """A follower on the line y = 0.35 whose handle is held `offset` below its start point."""
    path = Line((-0.25, 0.35), (0.25, 0.35), name="line", speed=None)
    params = FollowerParams(**{**QUIET, "speed": 1e-9, "gain": 0.0, **kw})  # the reference stays put
    f = Follower(params, seed=11)
    x = (-0.25, 0.35 - offset)
    f.reset(path, 0.001, (-0.25, 0.35))
    return f, x


def test_motor_noise_grows_in_proportion_to_the_commanded_force():
    sds = []
    for offset in (0.01, 0.02):
        f, x = held_follower(offset, noise=0.08, noise_tau=0.02)
        forces = np.array([f.force(k * 0.001, x, (0.0, 0.0)) for k in range(20000)])
        command = 350.0 * offset  # K·(x_eq − x) in y; no motion, no damper force
        assert forces[:, 1].mean() == pytest.approx(command, rel=0.02)
        sd = forces.std(axis=0)
        # per axis SD = noise·|F| (2 × 500 correlation times: a few % sampling error)
        assert sd[1] == pytest.approx(0.08 * command, rel=0.12)
        assert sd[0] == pytest.approx(0.08 * command, rel=0.12)
        sds.append(sd[1])
    assert sds[1] / sds[0] == pytest.approx(2.0, rel=0.15)


def test_quiet_follower_force_is_the_arm_spring_damper():
    f, x = held_follower(0.02)
    fx, fy = f.force(0.0, x, (0.01, -0.02))
    eq, veq = f.target
    assert fx == pytest.approx(350.0 * (eq[0] - x[0]) + 8.0 * (veq[0] - 0.01), abs=1e-12)
    assert fy == pytest.approx(350.0 * (eq[1] - x[1]) + 8.0 * (veq[1] + 0.02), abs=1e-12)


def test_correction_sees_the_handle_only_after_the_visual_delay():
    path = Line((-0.25, 0.35), (0.25, 0.35), name="line", speed=None)
    dt, delay = 0.001, 0.12
    f = Follower(FollowerParams(**{**QUIET, "speed": 1e-9, "gain": 0.8, "delay": delay, "correction_tau": 0.1}), 5)
    f.reset(path, dt, (-0.25, 0.35))
    # the handle jumps 1 cm off the path at step 100 and stays there
    jump, d = 100, round(delay / dt)
    eqs = []
    for k in range(400):
        x = (-0.25, 0.35) if k < jump else (-0.25, 0.34)
        f.force(k * dt, x, (0.0, 0.0))
        eqs.append(f.target[0][1])
    eqs = np.array(eqs) - 0.35
    assert np.all(np.abs(eqs[: jump + d]) < 1e-15)  # nothing seen yet: no correction
    # then a first-order correction toward gain × seen error, in closed form (one Euler step
    # of ċ = (g·e − c)/τ per step): c_n = g·e·(1 − (1 − dt/τ)^n), n steps since it was seen
    n = np.arange(1, 400 - jump - d + 1)
    expected = 0.8 * 0.01 * (1.0 - (1.0 - dt / 0.1) ** n)
    np.testing.assert_allclose(eqs[jump + d :], expected, rtol=1e-9, atol=1e-15)


def test_wander_has_its_stationary_sd():
    path = Line((-0.25, 0.35), (0.25, 0.35), name="line", speed=None)
    p = FollowerParams(**{**QUIET, "wander": 0.01, "wander_tau": 0.05, "speed": 1e-3, "gain": 0.0})
    f = Follower(p, 2)
    f.reset(path, 0.001, (-0.25, 0.35))
    off = []
    for k in range(60000):
        f.force(k * 0.001, (-0.25, 0.35), (0.0, 0.0))
        off.append(f.target[0][1] - 0.35)
    # 60 s / 0.05 s = 1200 time constants: the SD is within a few % of the parameter
    assert np.std(off[1000:]) == pytest.approx(0.01, rel=0.1)


def test_follower_in_free_space_moves_at_its_preferred_speed():
    # quiet follower, free device, ideal sensors: progress = v·(D − onset/2) (the ramp's area)
    user = {"model": "follower", "seed": 1, "params": {**QUIET, "speed": 0.08, "onset": 0.5, "lead": 0.2}}
    s, m = run(scenario_dict("free", user, duration=3.0))
    assert m["progress_m"] == pytest.approx(0.08 * (3.0 - 0.25), rel=0.02)
    assert m["path_error_m"]["max"] < 0.004
    assert m["passivity"]["violations"] == 0


def test_a_lagging_handle_slows_the_reference_down():
    # the lock law holds the handle: the person's reference stops `lead` ahead of it
    user = {"model": "follower", "seed": 1, "params": {**QUIET, "speed": 0.1, "onset": 0.2, "lead": 0.03}}
    sc = Scenario.from_fields(Fields(scenario_dict("lock", user, path="straight_line", duration=3.0), "t.yaml"))
    s = Session.from_scenario(sc)
    s.run(sc.steps)
    assert abs(s.metrics(scenario="t", wall_time=0)["progress_m"]) < 1e-3  # the brakes hold
    # the reference is compared as it was `delay` ago: it can overrun `lead` by ≤ v·(delay + dt)
    ahead = s.user._s_ref - s.user._s_seen
    assert 0.03 - 1e-3 < ahead <= 0.03 + 0.1 * (0.15 + 0.001)


def test_the_same_seed_gives_the_same_person_exactly():
    d = scenario_dict("impedance", {"model": "follower", "seed": 9}, duration=1.0, sensors="realistic", seed=4)
    a, ma = run(d)
    b, mb = run(d)
    assert a.rows == b.rows and ma == mb
    c, _ = run({**d, "user": {"model": "follower", "seed": 10}})
    assert c.rows != a.rows


def test_intent_episode_pushes_off_the_path():
    quiet = {"model": "follower", "seed": 4, "params": {**QUIET, "speed": 0.05}}
    pushy = {"model": "follower", "seed": 4, "params": {**QUIET, "speed": 0.05, "intent_rate": 5.0,
                                                           "intent_force": 6.0, "intent_duration": 1.0}}  # fmt: skip
    _, mq = run(scenario_dict("free", quiet, duration=2.0))
    _, mp = run(scenario_dict("free", pushy, duration=2.0))
    assert mp["path_error_m"]["max"] > 3 * mq["path_error_m"]["max"]


LAWS = [("free", None), ("damping", None), ("force", "cone"), ("velocity_field", "cone"), ("impedance", "cone"),
        ("impedance", "geometric"), ("impedance", "naive")]  # fmt: skip


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31), law=st.sampled_from(LAWS), path=st.sampled_from(["base_arc", "square"]))
def test_any_population_user_under_any_passive_law_stays_passive(seed, law, path):
    params = Population(seed=seed).params_for_seed(seed).as_dict()
    d = scenario_dict(law[0], {"model": "follower", "seed": seed, "params": params}, path=path, duration=0.4,
                      sensors="realistic")  # fmt: skip
    if law[1]:
        d["controller"]["translator"] = law[1]
    _, m = run(d)
    assert m["passivity"]["violations"] == 0
    e = m["energy_J"]
    assert e["human_work"] + sum(e["dissipated"].values()) + e["stopping"] + e["joint_stops"] == pytest.approx(
        e["kinetic_final"], abs=1e-4
    )


# -- population -----------------------------------------------------------------------------------
def test_population_users_are_reproducible_inside_their_ranges_and_independent_of_order():
    pop = Population(seed=5)
    a = [pop.user(i) for i in range(30)]
    b = [pop.user(i) for i in reversed(range(30))][::-1]
    assert a == b
    assert len({s for s, _ in a}) == 30
    for _, p in a:
        for name, (lo, hi) in DEFAULT_RANGES.items():
            assert lo <= getattr(p, name) <= hi
    assert a[0][0] == user_seed(5, 0) and Population(seed=6).user(0) != a[0]


def test_population_ranges_cover_the_literature_figures():
    r = DEFAULT_RANGES
    assert 0.10 <= r["delay"][0] and r["delay"][1] <= 0.25
    assert 100.0 <= r["stiffness"][0] and r["stiffness"][1] <= 1000.0


def test_population_file_errors_name_the_field():
    with pytest.raises(InputError, match=r"population.params.sped: found an unknown parameter"):
        Population.from_fields(Fields({"params": {"sped": 1}}, "s.yaml", "population"), 0)
    with pytest.raises(InputError, match=r"population.params.delay: found \[0.3, 0.1\]"):
        Population.from_fields(Fields({"params": {"delay": [0.3, 0.1]}}, "s.yaml", "population"), 0)
    with pytest.raises(InputError, match=r"population.params.gain\[1\]: found 1.5, expected a number <= 0.99"):
        Population.from_fields(Fields({"params": {"gain": [0.5, 1.5]}}, "s.yaml", "population"), 0)
    pop = Population.from_fields(Fields({"params": {"delay": 0.2, "speed": [0.05, 0.06]}}, "s.yaml", "p"), 3)
    _, p = pop.user(0)
    assert p.delay == 0.2 and 0.05 <= p.speed <= 0.06


# -- scenario hook --------------------------------------------------------------------------------
def test_scenario_user_round_trips_through_its_file_format():
    d = scenario_dict("impedance", {"model": "follower", "seed": 7, "params": {"speed": 0.09}})
    sc = Scenario.from_fields(Fields(d, "t.yaml"))
    assert sc.user.seed == 7 and sc.user.params.speed == 0.09
    again = Scenario.from_fields(Fields(sc.to_dict(), "t.yaml"))
    assert again.user == sc.user


@pytest.mark.parametrize(
    "change, message",
    [
        ({"user": {"model": "robot"}}, r"user.model: found 'robot', expected one of: follower"),
        ({"user": {"model": "script"}}, r"user.model: found 'script', expected follower \(a scripted drag is a "
         r"scenario without `user:`"),
        # the correction's Euler update diverges (NaN forces) when its time constant is under dt/2
        ({"dt": 0.004, "user": {"model": "follower", "params": {"correction_tau": 0.003}}},
         r"user.params.correction_tau: found 0.003 s with dt = 0.004 s, expected a correction time constant of at "
         r"least one step"),
        ({"user": {"model": "follower", "params": {"delay": 2}}}, r"user.params.delay: found 2"),
        ({"user": {"model": "follower", "speed": 1}}, r"user.speed: found an unknown key"),
        ({"hand": {"targets": [{"t": 0, "at": [0, 0.4]}]}}, r"user: .*either `user:` or `hand.targets`"),
    ],
)
def test_bad_user_entries_are_reported(change, message):
    with pytest.raises(InputError, match=message):
        Scenario.from_fields(Fields({**scenario_dict(), **change}, "t.yaml"))


@pytest.mark.parametrize("params, dt, needle", [
    ({"correction_tau": 0.003}, 0.004, "user.params.correction_tau: found 0.003 s with dt = 0.004 s, expected a "
                                       "correction time constant of at least one step (dt)"),
    ({"stiffness": 5000, "damping": 1}, 0.001, "user.params.damping: found 1 N·s/m with stiffness 5000 N/m at "
                                               "dt = 0.001 s, expected damping >= stiffness·dt = 5 N·s/m"),
])  # fmt: skip
def test_a_followers_steps_are_checked_once_for_a_file_and_for_python(monkeypatch, params, dt, needle):
    """A scenario's `user:` and a follower given to a Session in Python are checked against the
    step by one function (each had its own two checks), with one message; a file's `user:` is read
    whole first (its `path:`), as a session's follower comes after its other arguments."""
    from pter_lab import scenario

    calls = []
    steps = scenario._follower_steps
    monkeypatch.setattr(scenario, "_follower_steps", lambda *a, **k: calls.append(a[3]) or steps(*a, **k))
    d = scenario_dict(user={"model": "follower", "seed": 3, "params": params}, dt=dt)
    with pytest.raises(InputError) as file_err:
        Scenario.from_fields(Fields(d, "t.yaml"))
    sc = Scenario.from_fields(Fields(scenario_dict(dt=dt), "t.yaml"))
    from pter_lab.control import make_law

    law = make_law("free", sc.device, sc.path)
    with pytest.raises(InputError) as python_err:
        Session(sc.device, sc.path, law, dt=dt, user=Follower(FollowerParams(**params), 3))
    assert file_err.value.reason().startswith(needle) and python_err.value.reason() == file_err.value.reason()
    assert calls == ["t.yaml", "t.yaml", "Session 'session'"]
    del d["path"]
    with pytest.raises(InputError, match=r"^t.yaml: user: .*expected a `path:` for the follower to follow"):
        Scenario.from_fields(Fields(d, "t.yaml"))


def test_a_sessions_hand_is_read_as_a_built_scenarios(monkeypatch):
    """`Session(hand=..., script=...)` and a Scenario built in Python turn their hand and script into
    a scenario's `hand:` and read it by one piece of code (the session had its own copy of the
    hand's reading and its step check), with one message."""
    from pter_lab import scenario
    from pter_lab.physics.hand import HandParams, HandScript, TargetKey

    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_square.yaml")
    seen = []
    given, person = scenario._given_hand, scenario._person
    monkeypatch.setattr(scenario, "_given_hand", lambda *a: seen.append("given") or given(*a))
    monkeypatch.setattr(scenario, "_person", lambda f, *a, **k: seen.append(f.source) or person(f, *a, **k))
    hand = HandParams(stiffness=5000.0, damping=1.0)
    script = HandScript((TargetKey(0.0, (0.0, 0.4)), TargetKey(1.0, (0.05, 0.4))))
    with pytest.raises(InputError) as built:
        dataclasses.replace(sc, hand=hand, script=script)
    from pter_lab.control import make_law

    assert seen == ["given", f"Scenario built in Python (from {sc.source})"]
    seen.clear()
    with pytest.raises(InputError) as session:
        Session(sc.device, sc.path, make_law("free", sc.device, sc.path), hand=hand, script=script)
    assert seen == ["given", "Session 'session'"]
    assert built.value.reason() == session.value.reason()
    assert session.value.reason().startswith("hand.damping: found 1 N·s/m with stiffness 5000 N/m at dt = 0.001 s")


def test_script_user_is_the_sessions_own_scripted_hand():
    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_square.yaml")
    ref = Session.from_scenario(sc, record=True)
    ref.run(1500)
    other = Session.from_scenario(dataclasses.replace(sc), record=True)
    other.user = ScriptUser(sc.hand, sc.script)
    other.reset()
    other.run(1500)
    assert other.rows == ref.rows


def test_a_follower_follows_the_new_path_when_the_session_path_changes():
    # the browser picks another path mid-drag: the person follows it from where the handle is
    user = {"model": "follower", "seed": 2, "params": {**QUIET, "speed": 0.05}}
    sc = Scenario.from_fields(Fields(scenario_dict("free", user, path="base_arc", duration=4.0), "t.yaml"))
    s = Session.from_scenario(sc)
    s.run(1000)
    x0 = s.device.handle(*s.state.theta)
    line = Line((x0[0] - 0.02, x0[1] + 0.02), (x0[0] - 0.02, x0[1] + 0.2), name="new")  # 2 cm away, upward
    s.set_path(line)
    assert s.user.path is line and s.user._s_ref == line.nearest(*x0).s == 0.0
    s.run(2500)
    x = s.device.handle(*s.state.theta)
    assert line.nearest(*x).distance < 0.004  # on the new path (the quiet person's error is mm)
    assert line.nearest(*x).s > 0.08  # and along it, at the person's speed
    with pytest.raises(ValueError, match="a follower needs a path"):
        s.set_path(None)
    assert s.path is line  # a failed change changes nothing


def test_intent_episodes_start_after_exponential_gaps_from_the_end_of_the_last():
    # a renewal process: gaps of mean 1/intent_rate begin when an episode ends, so episodes
    # start at intent_rate / (1 + intent_rate·intent_duration) per second
    p = FollowerParams(**{**QUIET, "intent_rate": 2.0, "intent_duration": 0.2, "intent_force": 1.0})
    starts = 0
    for seed in range(60):
        u = Follower(p, seed)
        u.reset(load_path(REPO / "paths" / "offset_circle.yaml"), 0.01, (0.0, 0.4))
        ends = set()
        for k in range(1000):  # 10 s
            u.force(k * 0.01, (0.0, 0.4), (0.0, 0.0))
            ends.add(u._intent_end)
        starts += len(ends - {-math.inf})
    rate = starts / (60 * 10.0)
    assert rate == pytest.approx(2.0 / (1.0 + 2.0 * 0.2), rel=0.1)  # 1.43 /s, not 2 (a Poisson process)


def test_follower_without_a_path_is_an_error():
    d = scenario_dict()
    del d["path"]
    d["start"] = {"handle": [0.0, 0.4]}
    with pytest.raises(InputError, match=r"user: .*a `path:`"):
        Scenario.from_fields(Fields(d, "t.yaml"))


def test_exported_style_scenario_runs_from_a_file(tmp_path):
    import yaml

    f = tmp_path / "trial.yaml"
    f.write_text(yaml.safe_dump(scenario_dict("impedance", duration=0.5)), encoding="utf-8")
    sc = Scenario.from_yaml(f)
    s = Session.from_scenario(sc)
    s.run(sc.steps)
    assert math.isfinite(s.metrics(scenario="t", wall_time=0)["path_error_m"]["rms"])


def test_the_files_page_gives_every_follower_default_and_limit_as_the_code_has_them():
    """docs/files.md's table of a scenario user's parameters: the default, the accepted range
    and the population's range of each, as the code has them (a user reads the file, not the code)."""
    from pter_lab.users.follower import PARAM_BOUNDS, PARAM_NAMES

    text = (Path(__file__).resolve().parent.parent / "docs" / "files.md").read_text(encoding="utf-8")
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[0].startswith("`") and cells[0].strip("`") in PARAM_NAMES:
            rows[cells[0].strip("`")] = cells
    assert list(rows) == list(PARAM_NAMES)
    d = FollowerParams()
    for name, (_, _, default, accepted, population) in rows.items():
        assert float(default) == getattr(d, name), name
        lo, hi = (float(v) for v in accepted.strip("[]").split(","))
        assert (lo, hi) == PARAM_BOUNDS[name], name
        a, b = DEFAULT_RANGES[name]
        got = population.split(" ")[0].split("–")
        assert (float(got[0]), float(got[-1])) == (a, b), name
