"""The browser lab's physics in its own process (pter_lab.ui.physics_process), against the real
child process: it runs elsewhere, it is fed plain data, its snapshot is what the session
computes, and a killed child is reported and replaced. No timing assertions.

The last test opens one headless Chromium page (skipped without /usr/bin/chromium unless
PTER_LAB_REQUIRE_BROWSER=1) to see that a restart is told to the browser.
"""

from __future__ import annotations

import os
import pickle
import signal
from pathlib import Path

import pytest

from pter_lab.paths import load_path
from pter_lab.physics.hand import HandParams
from pter_lab.ui.physics_process import PhysicsProcess, build_session, is_plain, live_spec, scenario_spec
from tests.ui_helpers import wait_until

REPO = Path(__file__).resolve().parent.parent


def _spec(law="impedance", params=None, translator="cone", path="base_arc.yaml"):
    p = load_path(REPO / "paths" / path) if path else None
    return live_spec("default", 0.001, HandParams(), False, 0, None, law, params, translator, p), p


@pytest.fixture
def physics():
    made = []

    def make(spec, path=None, **kw):
        r = PhysicsProcess(spec, build_session(spec, path=path), nice_boost=0, **kw).start()
        made.append(r)
        return r

    yield make
    for r in made:
        r.stop()


def test_the_physics_runs_in_another_process(physics):
    spec, p = _spec()
    r = physics(spec, p)
    assert r.pid is not None and r.pid != os.getpid()
    assert r.ping()["pid"] == r.pid
    k0 = r.snapshot.frame.k
    wait_until(lambda: r.snapshot.frame.k > k0 + 20, 10.0, what="the child to step")
    assert r.snapshot.session.law.name == "impedance"  # the server's copy of the session, for the panels


def test_specs_and_commands_are_plain_data_that_survive_pickling(physics):
    spec, p = _spec(law="damping", translator="geometric")
    for s in (spec, scenario_spec(sorted((REPO / "scenarios").glob("*.yaml"))[0])):
        assert is_plain(s) and pickle.loads(pickle.dumps(s)) == s
    assert not is_plain({"x": object()}) and not is_plain((1, p))
    r = physics(spec, p)
    r.log = []
    r.set_target((0.12, 0.36))
    r.set_target(None)
    from pter_lab.control import make_law

    dev = r.session.device
    r.set_law(make_law("impedance", dev, p, {"stiffness": 4000.0}, "cone", 0.001), "cone")
    r.set_path(load_path(REPO / "paths" / "radial_line.yaml"))
    spec2, p2 = _spec(law="free", path=None)
    r.swap(spec2, build_session(spec2))
    for op in (r.pause, r.single_step, r.play, r.reset, r.start_recording):
        op()
    r.stop_recording()
    ops = [m[0] for m in r.log]
    assert ops == ["target", "target", "law", "path", "swap", "pause", "step", "play", "reset", "rec_start",
                   "rec_stop"]  # fmt: skip
    for msg in r.log:
        assert is_plain(msg), msg
        assert pickle.loads(pickle.dumps(msg)) == msg
    wait_until(lambda: r.snapshot.session.law.name == "free", 10.0, what="the swapped session")
    assert not r.errors


def test_the_snapshot_is_what_the_session_computes(physics):
    """N single steps in the child, with a hand target, equal N steps of the same session here."""
    spec, p = _spec(law="impedance")
    r = physics(spec, p, paused=True)
    wait_until(lambda: r.snapshot.seq > 0 and r.snapshot.paused, 10.0, what="a paused snapshot")
    r.set_target((0.12, 0.36))
    n = 40
    for _ in range(n):
        r.single_step()
    wait_until(lambda: r.snapshot.frame.k == n, 10.0, what=f"{n} single steps")
    snap = r.snapshot
    local = build_session(pickle.loads(pickle.dumps(spec)))
    local.set_live_target((0.12, 0.36))
    for _ in range(n):
        local.step()
    f, g = snap.frame, local.frame
    assert f.k == g.k == n
    assert f.state == g.state  # exact: the same loop, the same floating-point operations
    assert f.info == g.info and f.hand_force == g.hand_force and f.target == g.target
    assert f.out.capacities == g.out.capacities and f.out.tau_desired == g.out.tau_desired
    assert f.path_error == g.path_error
    assert snap.ledger.as_dict() == local.ledger.as_dict()
    assert snap.t == pytest.approx(n * 0.001, abs=1e-12)


def test_an_error_in_the_physics_is_reported_and_the_loop_goes_on(physics):
    spec, p = _spec()
    r = physics(spec, p)
    r.inject_error("a law that fails")
    wait_until(lambda: r.errors, 10.0, what="the error to be reported")
    assert "a law that fails" in str(r.errors[-1])
    k = r.snapshot.frame.k
    wait_until(lambda: r.snapshot.frame.k > k + 20, 10.0, what="the loop to go on")
    assert r.restarts == 0


def test_a_killed_physics_process_is_reported_and_replaced(physics):
    notes = []
    spec, p = _spec(law="damping")
    r = physics(spec, p, on_restart=notes.append)
    wait_until(lambda: r.snapshot.frame.k > 20, 10.0, what="steps")
    old = r.pid
    os.kill(old, signal.SIGKILL)
    wait_until(lambda: r.restarts == 1 and r.pid != old, 30.0, what="a new physics process")
    assert notes and "killed (SIGKILL)" in notes[0] and "restarted" in notes[0]
    assert any("SIGKILL" in str(e) for e in r.errors)
    wait_until(lambda: r.ping()["pid"] == r.pid, 10.0, what="the new process to answer")
    k = r.snapshot.frame.k
    wait_until(lambda: r.snapshot.frame.k > k + 20, 10.0, what="the new process to step")
    assert r.snapshot.session.law.name == "damping" and r.alive


def test_thread_mode_runs_the_same_code_in_this_process(physics):
    spec, p = _spec()
    r = physics(spec, p, mode="thread")
    assert r.ping()["pid"] == os.getpid()
    wait_until(lambda: r.snapshot.frame.k > 20, 10.0, what="steps")


def test_a_browser_is_told_when_the_physics_restarts(make_lab, page_on):
    lab = make_lab(law="free")
    page, client = page_on(lab)
    old = lab.runner.pid
    os.kill(old, signal.SIGKILL)
    page.get_by_text("Physics restarted").first.wait_for(timeout=30_000)
    page.get_by_text("killed (SIGKILL)", exact=False).first.wait_for(timeout=5_000)
    wait_until(lambda: lab.runner.pid != old and "error(s) in the physics" in lab.panel.status.content, 10.0,
               what="the status to say so")  # fmt: skip


def test_a_scenario_session_runs_in_the_child_as_pter_lab_run_runs_it(physics):
    """A scripted scenario, single-stepped in the child, equals the same scenario stepped here."""
    from pter_lab.scenario import Scenario
    from pter_lab.session import Session

    file = REPO / "scenarios" / "guided_base_arc.yaml"
    spec = scenario_spec(file)
    r = physics(spec, paused=True)
    wait_until(lambda: r.snapshot.seq > 0 and r.snapshot.paused, 10.0, what="a paused snapshot")
    n = 60
    for _ in range(n):
        r.single_step()
    wait_until(lambda: r.snapshot.frame.k == n, 10.0, what=f"{n} single steps")
    local = Session.from_scenario(Scenario.from_yaml(file))
    for _ in range(n):
        local.step()
    f, g = r.snapshot.frame, local.frame
    assert f.state == g.state and f.target == g.target and f.hand_force == g.hand_force
    assert r.snapshot.ledger.as_dict() == local.ledger.as_dict()
    assert r.snapshot.session.script.targets  # the server's copy knows a script drives the hand


def test_a_scenarios_noise_generator_reaches_the_lab_the_child_and_its_recordings(make_lab, tmp_path):
    """``serve --scenario`` of a ``noise: philox`` file: the lab's live sessions (the server's copy
    and the child's, built from the plain spec) draw Philox noise and run alike, and a recording
    saved from it names the generator (it replays with it)."""
    import yaml

    from pter_lab.physics.noise import PhiloxNoise
    from pter_lab.scenario import Scenario
    from pter_lab.session import Session
    from pter_lab.ui.realtime import Recording

    d = yaml.safe_load((REPO / "scenarios" / "guided_base_arc.yaml").read_text())
    d["path"] = str(REPO / "paths" / "base_arc.yaml")
    d["noise"] = "philox"
    file = tmp_path / "philox.yaml"
    file.write_text(yaml.safe_dump(d), encoding="utf-8")
    lab = make_lab(scenario=file, law=None)
    assert lab.live.noise == "philox"
    spec, server_copy = lab.new_live_session("impedance", None, "cone", load_path(REPO / "paths" / "base_arc.yaml"))
    assert spec["noise"] == "philox" and isinstance(server_copy.sensors.noise, PhiloxNoise)
    child = build_session(pickle.loads(pickle.dumps(spec)))
    assert isinstance(child.sensors.noise, PhiloxNoise)
    child.run(100)
    server_copy.run(100)
    assert child.state == server_copy.state
    s = lab.runner.session
    assert isinstance(s.sensors.noise, PhiloxNoise) and s.noise == "philox"
    law = s.law
    rec = Recording(session=s, start_k=0, start_theta=s.state.theta, start_omega=s.state.omega, every=20,
                    law=law.name, translator=getattr(law.translator, "name", None), params=dict(law.p), path=s.path,
                    samples=[(0.0, (0.0, 0.4)), (0.1, (0.01, 0.4))], end_t=0.1)  # fmt: skip
    saved = Scenario.from_yaml(lab.save_recording(rec, "philox drag"))
    assert saved.noise == "philox"
    assert isinstance(Session.from_scenario(saved).sensors.noise, PhiloxNoise)
