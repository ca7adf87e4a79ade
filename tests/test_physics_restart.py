"""What a restart of the browser lab's physics process keeps (pter_lab.ui.physics_process),
against the real child process: the law, translator, parameters and path the user set in the
browser (for a live session and for a scenario), commands issued while the new process starts,
and a recording in progress. No timing assertions.

Each check compares the restarted process with the old one (or with a session stepped here)
step for step: the same loop, the same floating-point operations, so the frames are equal
exactly; and with the session the user had *not* configured, to show the check would see
the difference.
"""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import pytest

from pter_lab.control import make_law
from pter_lab.paths import load_path
from pter_lab.paths.files import spline_through
from pter_lab.physics.hand import HandParams
from pter_lab.scenario import Scenario
from pter_lab.session import Session
from pter_lab.ui.physics_process import PhysicsError, PhysicsProcess, build_session, live_spec, scenario_spec
from tests.ui_helpers import wait_until

REPO = Path(__file__).resolve().parent.parent
SCENARIO = REPO / "scenarios" / "guided_base_arc.yaml"
N = 60


@pytest.fixture
def physics():
    made = []

    def make(spec, **kw):
        r = PhysicsProcess(spec, build_session(spec), nice_boost=0, **kw).start()
        made.append(r)
        return r

    yield make
    for r in made:
        r.stop()


def _live_spec(law="impedance", params=None, translator="cone"):
    p = load_path(REPO / "paths" / "base_arc.yaml")
    return live_spec("default", 0.001, HandParams(), False, 0, None, law, params, translator, p)


def _steps(r, n: int, k0: int = 0):
    """``n`` single steps from step ``k0``; the snapshot after them."""
    for _ in range(n):
        r.single_step()
    wait_until(lambda: r.snapshot.frame.k == k0 + n, 10.0, what=f"{n} single steps")
    return r.snapshot


def _local(session: Session, n: int, target=None):
    if target is not None:
        session.set_live_target(target)
    for _ in range(n):
        session.step()
    return session


def _look(frame, ledger) -> tuple:
    """What a check compares: state, hand, the law's output, the path error, the books."""
    out = frame.out
    return (frame.k, frame.state, frame.target, frame.hand_force, out.capacities, out.tau_desired, frame.path_error,
            ledger.as_dict())  # fmt: skip


def _kill(r, sig=signal.SIGKILL) -> None:
    """Kill the physics process and wait for its successor to answer."""
    old, n = r.pid, r.restarts
    os.kill(old, sig)
    wait_until(lambda: r.restarts == n + 1 and r.pid != old, 30.0, what="a new physics process")
    wait_until(lambda: r.ping()["pid"] == r.pid, 10.0, what="the new process to answer")


def _user_changes(r, law: str, params: dict, translator: str, path) -> None:
    """What the panels do: a path loaded or drawn, then a law built on it (panels._apply_law)."""
    r.set_path(path)
    s = r.session
    r.set_law(make_law(law, s.device, s.path, params, translator, s.dt, source="browser"), translator)


def _changed_then_restarted(r, n: int):
    """The user's session reset and stepped ``n`` times in the old process, then the same in
    the restarted one (which starts paused at t = 0, as it was); both looks and the restart note."""
    r.reset()
    wait_until(lambda: r.snapshot.frame.k == 0, 10.0, what="the reset")
    before = _steps(r, n)
    before = _look(before.frame, before.ledger)
    _steps(r, 5, n)  # the old process's last snapshot is not the one compared below
    _kill(r)
    wait_until(lambda: r.snapshot.frame.k == 0, 10.0, what="the new process's first snapshot")
    assert r.snapshot.paused  # paused as it was (single steps pause)
    after = _steps(r, n)
    return before, _look(after.frame, after.ledger)


def test_a_scenario_changed_in_the_browser_restarts_as_changed(physics):
    """Law, translator, parameters and path changed by hand in a scenario's session survive a
    restart: the new process runs what the user had, not the file's impedance/cone on base_arc."""
    notes = []
    r = physics(scenario_spec(SCENARIO), paused=True, on_restart=notes.append)
    wait_until(lambda: r.snapshot.seq > 0, 10.0, what="a first snapshot")
    radial = load_path(REPO / "paths" / "radial_line.yaml")
    _user_changes(r, "impedance", {"stiffness": 9000.0, "damping": 25.0, "tangent_damping": 4.0}, "geometric", radial)
    before, after = _changed_then_restarted(r, N)
    assert after == before
    assert "same scenario, law, parameters and path" in notes[0] and "paused" in notes[0]
    assert not [e for e in r.errors if "SIGKILL" not in str(e)]
    # the file's own session differs within these steps: the comparison sees a lost change
    plain = _local(Session.from_scenario(Scenario.from_yaml(SCENARIO)), N)
    assert _look(plain.frame, plain.ledger) != after
    # and each change alone is seen: the law without the path, the path without the law
    changed = r._specs[r._current]
    assert changed["translator"] == "geometric" and changed["params"]["stiffness"] == 9000.0
    law_only = {k: v for k, v in changed.items() if k != "path"}
    path_only = dict(scenario_spec(SCENARIO), path=changed["path"])
    for spec in (law_only, path_only):
        alone = _local(build_session(spec), N)
        assert _look(alone.frame, alone.ledger) != after, spec


def test_a_live_session_keeps_its_law_and_drawn_path_over_a_restart(physics):
    """A drawn path and a law, translator and parameters chosen in the browser survive too;
    the hand target is sent again after the restart (the old one was released)."""
    r = physics(_live_spec(), paused=True)
    wait_until(lambda: r.snapshot.seq > 0, 10.0, what="a first snapshot")
    drawn = spline_through([(0.05, 0.30), (0.12, 0.36), (0.0, 0.42), (-0.10, 0.36)], name="drawn path")
    _user_changes(r, "damping", {"normal_damping": 800.0, "tangent_damping": 3.0}, "naive", drawn)
    r.set_target((0.12, 0.36))
    r.reset()
    wait_until(lambda: r.snapshot.frame.k == 0, 10.0, what="the reset")
    # the target stays set over the reset: the same drag in both processes
    b = _steps(r, N)
    before = _look(b.frame, b.ledger)
    _steps(r, 5, N)
    _kill(r)
    wait_until(lambda: r.snapshot.frame.k == 0, 10.0, what="the new process's first snapshot")
    assert r.snapshot.paused
    r.set_target((0.12, 0.36))  # the user grabs the hand again
    a = _steps(r, N)
    after = _look(a.frame, a.ledger)
    assert after == before
    first = _local(build_session(_live_spec()), N, (0.12, 0.36))  # the session before the user's changes
    assert _look(first.frame, first.ledger) != after


def test_commands_issued_while_the_new_process_starts_reach_it_in_order(physics):
    """Between the restart's start and the new process being ready, a law change, a hand
    target, single steps and a request are held and then delivered in the order they were issued.

    The window is held open: the commands are issued holding the handle's lock, which the
    restart needs to install the new process (it cannot become ready meanwhile); if the
    restart was already through when the lock was taken, the process is killed again."""
    r = physics(_live_spec(), paused=True)
    wait_until(lambda: r.snapshot.seq > 0, 10.0, what="a first snapshot")
    s = r.session
    law = make_law("impedance", s.device, s.path, {"stiffness": 7000.0, "damping": 15.0}, "geometric", s.dt)
    answer: list = []
    pinger = threading.Thread(target=lambda: answer.append(r.ping(timeout=30.0)))
    for _attempt in range(10):
        old, epoch = r.pid, r._epoch
        os.kill(old, signal.SIGKILL)
        wait_until(lambda e=epoch: r._epoch > e, 30.0, what="the restart to begin", interval=0.001)
        with r._lock:
            held = not r._ready.is_set()
            if held:
                r.set_law(law, "geometric")
                r.set_target((-0.08, 0.38))
                for _ in range(N):
                    r.single_step()
                pinger.start()  # its request goes once the lock is free
        if held:
            break
        wait_until(lambda o=old: r.ping()["pid"] == r.pid != o, 30.0, what="the new process")  # and try again
    assert held, "the restart was through before its window could be caught, 10 times"
    pinger.join(40.0)
    assert answer and answer[0]["pid"] == r.pid != old  # answered by the new process
    wait_until(lambda: r.snapshot.frame.k == N, 10.0, what="the held steps")
    snap = r.snapshot
    local = _local(build_session(_live_spec("impedance", law.p, "geometric")), N, (-0.08, 0.38))
    assert _look(snap.frame, snap.ledger) == _look(local.frame, local.ledger)
    default = _local(build_session(_live_spec()), N, (-0.08, 0.38))
    assert _look(default.frame, default.ledger) != _look(local.frame, local.ledger)


def test_commands_sent_to_a_stuck_process_are_kept_or_refused(physics):
    """A stuck process (SIGSTOP) is killed by the watchdog. What was sent to it meanwhile and
    never read: a pause is kept (the new process starts paused), a law change is kept (in the
    session's description), a request is refused with an error saying why, a recording that
    never started is said lost."""
    notes = []
    r = physics(scenario_spec(SCENARIO), on_restart=notes.append)
    wait_until(lambda: r.snapshot.frame.k > 20, 10.0, what="steps")
    os.kill(r.pid, signal.SIGSTOP)
    r.pause()
    s = r.session
    r.set_law(make_law("damping", s.device, s.path, {"normal_damping": 300.0}, None, s.dt), None)
    r.start_recording()
    with pytest.raises(PhysicsError, match="stopped answering"):
        r.ping(timeout=60.0)
    wait_until(lambda: r.restarts == 1, 30.0, what="the restart")
    wait_until(lambda: r.ping()["k"] == 0, 10.0, what="the new process")
    wait_until(lambda: r.snapshot.paused and r.snapshot.frame.k == 0, 10.0, what="a paused new process")
    assert "paused" in notes[0] and "recording started just before" in notes[0] and "lost" in notes[0]
    assert not r.snapshot.recording and not r.snapshot.recording_interrupted and r.stop_recording() is None
    snap = _steps(r, N)
    local = Session.from_scenario(Scenario.from_yaml(SCENARIO), law="damping")
    local.set_law(make_law("damping", local.device, local.path, {"normal_damping": 300.0}, None, local.dt))
    _local(local, N)
    assert _look(snap.frame, snap.ledger) == _look(local.frame, local.ledger)
    plain = _local(Session.from_scenario(Scenario.from_yaml(SCENARIO)), N)
    assert _look(plain.frame, plain.ledger) != _look(snap.frame, snap.ledger)


def test_a_recording_in_progress_survives_a_restart(physics):
    """A drag being recorded when the process dies is kept by the server up to its last
    streamed sample; *Stop recording* returns it, equal to the drag stepped here."""
    notes = []
    spec = _live_spec()
    r = physics(spec, paused=True, on_restart=notes.append)
    wait_until(lambda: r.snapshot.seq > 0, 10.0, what="a first snapshot")
    r.set_target((0.12, 0.36))
    r.start_recording()
    n = 200  # a sample every 20 steps (50 Hz at 1 ms): 11 samples
    _steps(r, n)
    wait_until(lambda: r._rec_copy is not None and len(r._rec_copy["samples"]) == 11, 10.0,
               what="the samples streamed to the server")  # fmt: skip
    _kill(r)
    assert "recording in progress is kept up to t = 0.20 s" in notes[0]
    wait_until(lambda: r.snapshot.recording_interrupted and not r.snapshot.recording, 10.0,
               what="the recording shown as cut short")  # fmt: skip
    rec = r.stop_recording()
    assert rec is not None and rec.session is r.session and rec.path is r.session.path
    local = build_session(spec)
    local.set_live_target((0.12, 0.36))
    expected = []
    for k in range(n + 1):
        if k % 20 == 0:
            f = local.frame
            at = f.target if f.target is not None else local.device.handle(*f.state.theta)
            expected.append((round(k * local.dt, 9), (float(at[0]), float(at[1]))))
        if k < n:
            local.step()
    assert rec.samples == expected and rec.end_t == expected[-1][0] and rec.start_k == 0
    assert (rec.law, rec.translator, rec.every) == ("impedance", "cone", 20)
    assert r.stop_recording() is None  # returned once
    wait_until(lambda: not r.snapshot.recording_interrupted, 10.0, what="the flag to clear")


def test_a_scenario_that_had_ended_restarts_paused_at_its_start(physics):
    """A script that ran to its end paused the physics; the restarted one waits for Play too
    (it does not play the script again by itself), then plays it from t = 0."""
    notes = []
    r = physics(scenario_spec(SCENARIO), stop_at=300, on_restart=notes.append)
    wait_until(lambda: r.snapshot.finished and r.snapshot.frame.k == 300, 30.0, what="the script's end")
    _kill(r)
    wait_until(lambda: r.snapshot.frame.k == 0 and r.snapshot.paused, 10.0, what="a paused new process")
    assert "paused" in notes[0] and not r.snapshot.finished
    _steps(r, 1)  # still paused: one step is one step
    r.play()
    wait_until(lambda: r.snapshot.finished and r.snapshot.frame.k == 300, 30.0, what="the script played again")
    local = _local(Session.from_scenario(Scenario.from_yaml(SCENARIO)), 300)
    assert _look(r.snapshot.frame, r.snapshot.ledger) == _look(local.frame, local.ledger)


def test_the_lab_panels_changes_to_a_scenario_survive_a_restart(make_lab):
    """The same through the lab's own panel code (``pter-lab serve --scenario``): a law and
    translator picked and a drawn path used in the panels, then the physics process killed."""
    lab = make_lab(scenario=SCENARIO, law=None)
    r, panel = lab.runner, lab.panel
    wait_until(lambda: r.snapshot.frame.k > 0, 10.0, what="steps")
    panel._set_quietly(panel.translator, "naive")
    assert panel._apply_law(None, "impedance", {"stiffness": 12000.0, "mass": 0.2})
    drawn = spline_through([(0.30, 0.20), (0.34, 0.14), (0.38, 0.10)], name="drawn path")
    panel.set_path(drawn, None)
    r.pause()
    before, after = _changed_then_restarted(r, N)
    assert after == before
    plain = _local(Session.from_scenario(Scenario.from_yaml(SCENARIO)), N)
    assert _look(plain.frame, plain.ledger) != after
    assert r.session.path is drawn and r.session.law.p["stiffness"] == 12000.0  # what the panels show


def test_a_recording_stopped_after_its_request_timed_out_is_kept(physics):
    """A process too slow to answer *Stop recording* in time stops the recording anyway when it
    gets to it: its late answer is kept for the next stop (not dropped as an unknown reply)."""
    r = physics(_live_spec(), paused=True)
    wait_until(lambda: r.snapshot.seq > 0, 10.0, what="a first snapshot")
    r.set_target((0.12, 0.36))
    r.start_recording()
    _steps(r, 100)
    os.kill(r.pid, signal.SIGSTOP)  # slow, not dead: continued long before the watchdog's 5 s
    try:
        with pytest.raises(TimeoutError):
            r.request("rec_stop", timeout=0.3)
    finally:
        os.kill(r.pid, signal.SIGCONT)
    wait_until(lambda: r.snapshot.recording_interrupted and not r.snapshot.recording, 10.0,
               what="the late answer, waiting to be saved")  # fmt: skip
    rec = r.stop_recording()
    assert rec is not None and len(rec.samples) == 6 and rec.end_t == pytest.approx(0.1, abs=1e-12)
    assert r.stop_recording() is None and r.restarts == 0


def _recording_200_steps(lab):
    """The lab's physics paused, a drag recorded over 200 single steps (0.2 s: 11 samples),
    all streamed to the server; the runner."""
    r = lab.runner
    r.pause()
    wait_until(lambda: r.snapshot.paused, 10.0, what="a paused physics")
    r.set_target((0.12, 0.36))
    r.start_recording()
    _steps(r, 200, r.snapshot.frame.k)
    wait_until(lambda: r._rec_copy is not None and len(r._rec_copy["samples"]) == 11, 10.0,
               what="the samples streamed to the server")  # fmt: skip
    return r


def test_shutdown_saves_a_kept_recording_and_the_one_started_after_the_restart(make_lab, paths_dir):
    """A drag cut short by a restart, and a second drag recorded in the new process and never
    stopped: closing the lab saves both (neither is lost silently)."""
    lab = make_lab(law="impedance")
    r = _recording_200_steps(lab)
    _kill(r)
    wait_until(lambda: r.snapshot.recording_interrupted, 10.0, what="the recording shown as cut short")
    r.set_target((0.12, 0.36))
    r.start_recording()
    _steps(r, 300, r.snapshot.frame.k)
    lines = lab.save_unsaved_recordings()
    files = sorted((paths_dir.parent / "recordings").glob("*.yaml"))
    assert len(files) == 2 and len(lines) == 2, lines
    durations = sorted(Scenario.from_yaml(f).duration for f in files)
    assert durations[0] == pytest.approx(0.2, abs=0.021) and durations[1] == pytest.approx(0.3, abs=0.021)
    assert lab.save_unsaved_recordings() == []


def test_shutdown_while_the_physics_is_stuck_saves_the_server_s_copy(make_lab, paths_dir):
    """Ctrl-C while the physics process does not answer (SIGSTOP) and a drag is being recorded:
    the stop times out (or the watchdog kills the process meanwhile), and closing the lab saves
    the server's streamed copy, said cut short. Before, the drag was dropped without a word."""
    lab = make_lab(law="impedance")
    r = _recording_200_steps(lab)
    os.kill(r.pid, signal.SIGSTOP)
    try:
        lines = lab.save_unsaved_recordings()
    finally:
        os.kill(r.pid, signal.SIGCONT)  # (a killed one ignores it)
    files = sorted((paths_dir.parent / "recordings").glob("*.yaml"))
    assert len(files) == 1 and len(lines) == 1 and "cut short: the physics did not answer" in lines[0], lines
    assert Scenario.from_yaml(files[0]).duration == pytest.approx(0.2, abs=1e-9)
    again = lab.save_unsaved_recordings()
    assert again == [], again


def test_shutdown_while_the_physics_is_stuck_says_a_recording_it_never_streamed_was_lost(make_lab, paths_dir):
    """A recording started just before the physics stopped answering, none of it copied to
    the server yet: closing the lab says it was lost (it said nothing when the stop timed out
    before the watchdog killed the process; when the watchdog is first, its restart note says
    it, on the console and to every browser)."""
    lab = make_lab(law="impedance")
    r = lab.runner
    wait_until(lambda: r.snapshot.frame.k > 20, 10.0, what="steps")
    os.kill(r.pid, signal.SIGSTOP)
    try:
        r.start_recording()
        lines = lab.save_unsaved_recordings()
    finally:
        os.kill(r.pid, signal.SIGCONT)
    said = [line for line in lines if "none of it had been copied" in line]

    def noted() -> list[str]:  # (the restart's note comes once the new process runs)
        return [body for _, body in lab.notices if "recording started just before" in body and "lost" in body]

    if not said:
        wait_until(lambda: noted(), 30.0, what="the restart's note")
    assert len(said) + len(noted()) >= 1 and len(lines) == len(said), (lines, list(lab.notices))
    assert not (paths_dir.parent / "recordings").exists()
