"""The browser lab under what an independent tester did to it (no browser: a real Lab, a real
viser server and its own message dispatch, a real physics runner):

- a recording too short to save is discarded with a notice, not kept for ever (it blocked every
  new recording until a restart);
- a new law or path ends the recording running (a recording replays under one law on one path;
  before, the drag under the second law was saved as under the first);
- clicks in draw mode from viser's thread pool redraw the draft one at a time (two at once
  replaced each other's scene nodes: tracebacks and a stale point count);
- a text box's value is cleaned before viser stores and relays it to the other browsers;
- a replay time outside the run is put back in the box as the time shown;
- a draft is saved at shutdown under the default name when its typed name is refused, and a
  draft that is no path is printed with every point.
"""

from __future__ import annotations

import threading
from pathlib import Path
from types import SimpleNamespace

import pytest

from pter_lab.errors import InputError
from pter_lab.scenario import Scenario
from tests.test_ui_recording_limits import _recording
from tests.ui_helpers import dispatch, wait_until

REPO = Path(__file__).resolve().parent.parent


def test_a_recording_too_short_to_save_is_discarded_with_a_notice_and_recording_goes_on(make_lab, paths_dir):
    """Paused, Start recording, Stop and save: one sample. Kept, every retry failed and Start
    recording was refused until the lab restarted."""
    lab = make_lab(law="manual")
    panel = lab.panel
    panel.pending_recording = _recording(lab, [(0.0, (0.0, 0.4))])
    panel._save_recording(None)
    assert panel.pending_recording is None and not panel.btn_rec_retry.visible
    assert "nothing saved" in panel.rec_info.content and "1 sample" in panel.rec_info.content
    assert not (paths_dir.parent / "recordings").exists() or not list((paths_dir.parent / "recordings").iterdir())
    panel._on_record(SimpleNamespace(client=None))  # a new recording starts
    wait_until(lambda: lab.runner.snapshot.recording, 10.0, what="a new recording")


@pytest.mark.parametrize("change", ["law", "path"])
def test_a_new_law_or_path_ends_the_recording_and_the_drag_so_far_is_saved_as_it_ran(make_lab, paths_dir, change):
    lab = make_lab(law="free")
    panel = lab.panel
    start_path = lab.runner.snapshot.session.path.name
    lab.runner.set_target((0.05, 0.40))
    panel._on_record(SimpleNamespace(client=None))
    wait_until(lambda: lab.runner.snapshot.recording and lab.runner.snapshot.t > 0.3, 20.0, what="a recording")
    if change == "law":
        assert panel._apply_law(None, "lock", None)
    else:
        from pter_lab.paths import load_path

        panel.set_path(load_path(paths_dir / "square.yaml"), paths_dir / "square.yaml")
    wait_until(lambda: lab.runner.snapshot.recording_interrupted, 10.0, what="the recording to be cut")
    assert any(title == "Recording interrupted" and f"the {change} changed" in body for title, body in lab.notices)
    assert "the law or path changed" in " ".join(panel_status(lab))
    wait_until(lambda: (lab.runner.snapshot.session.law.name == "lock") if change == "law"
               else (lab.runner.snapshot.session.path is not None
                     and lab.runner.snapshot.session.path.name != start_path), 10.0,
               what="the new setting to run")  # fmt: skip
    t_after = lab.runner.snapshot.t
    rec = lab.runner.stop_recording()
    assert rec is not None and rec.law == "free" and rec.end_t < t_after
    file = lab.save_recording(rec, "cut drag")
    sc = Scenario.from_yaml(file)
    assert sc.controller.law == "free" and sc.path is not None and sc.path.name == start_path
    panel._on_record(SimpleNamespace(client=None))  # and the next recording runs under the new setting
    wait_until(lambda: lab.runner.snapshot.recording, 10.0, what="a new recording")


def panel_status(lab) -> list[str]:
    from pter_lab.ui.panels import status_lines

    return status_lines(lab.runner.snapshot, holder=None, mode="live hand")


def test_clicks_in_draw_mode_from_many_threads_redraw_the_draft_one_at_a_time(make_lab):
    """Viser runs click callbacks in a thread pool: 8 threads click 40 points each; every
    redraw runs whole, and the scene and the count show all 320 points at the end."""
    lab = make_lab(law="free")
    panel = lab.panel
    panel.draw_mode.value = True
    errors: list[BaseException] = []

    def clicks(k: int) -> None:
        for i in range(40):
            x = -0.15 + 0.3 * ((k * 40 + i) % 320) / 320
            try:
                panel.on_scene_click(SimpleNamespace(client=None, ray_origin=(x, 0.40, 1.0),
                                                     ray_direction=(0.0, 0.0, -1.0)))  # fmt: skip
            except BaseException as exc:  # a redraw that lost the race raised here
                errors.append(exc)

    threads = [threading.Thread(target=clicks, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors[:3]
    assert len(panel.draft) == 320
    assert len(lab.scene.draft_points.points) == 320 and lab.scene.draft_points.visible
    assert panel.draw_info.content == "320 points"


def test_a_typed_text_is_cleaned_before_viser_stores_and_relays_it(make_lab):
    from viser import _messages

    lab = make_lab(law="free")
    box = lab.panel.draw_name
    for typed, shown in [("evil\u202egnp.exe\u200b\u2066x", "evil\ufffdgnp.exe\ufffd\ufffdx"),
                         ("a\x00b\x07cd", "a\ufffdb\ufffdcd"), ("x" * 2_000_000, "x" * 199 + "…")]:  # fmt: skip
        dispatch(lab, _messages.GuiUpdateMessage(box._impl.uuid, {"value": typed}), client_id=7)
        wait_until(lambda shown=shown: box.value == shown, 5.0, what="the cleaned value")
    assert lab.runner.alive


def test_a_replay_time_outside_the_run_is_put_back_as_the_time_shown(make_lab):
    lab = make_lab(law="free", replay=str(REPO / "scenarios" / "lock_holds.yaml"))
    rp = lab.replay
    wait_until(lambda: rp.active, 30.0, what="the replay")
    for typed, shown in ((1e9, rp.replay.duration), (-5.0, rp.replay.start)):
        rp._quiet = True
        rp.slider.value = typed
        rp._quiet = False
        rp._on_slider(None)
        assert rp.t == shown and rp.slider.value == shown


def test_saving_the_drawn_path_being_followed_keeps_the_recording_and_writes_one_file(make_lab, paths_dir):
    """Draw, Use drawn path, Start recording, Save drawn path, Stop and save: the save gave the
    path a file and made a new path object of it, which cut the recording ("the path changed")
    and left the recording to save the same path again under another name. Now the path being
    followed takes the file: the recording goes on and names it; a different draft still
    changes the path."""
    lab = make_lab(law="free")
    panel = lab.panel
    ev = SimpleNamespace(client=None)
    panel.draft[:] = [(-0.20, 0.46), (-0.07, 0.50), (0.07, 0.50), (0.20, 0.46)]
    panel._on_use(ev)
    k0 = lab.runner.snapshot.frame.k
    wait_until(lambda: lab.runner.snapshot.session.path.kind == "spline" and lab.runner.snapshot.frame.k > k0 + 50,
               10.0, what="the drawn path to run in the physics")  # fmt: skip
    followed = lab.runner.snapshot.session.path
    lab.runner.set_target((-0.19, 0.46))
    panel._on_record(ev)
    wait_until(lambda: lab.runner.snapshot.recording and lab.runner.snapshot.t > 0.2, 20.0, what="a recording")
    before = set(paths_dir.glob("*.yaml"))
    panel.draft[:] = [(-0.20, 0.46), (-0.07, 0.50), (0.07, 0.50), (0.20, 0.46)]
    panel._on_save(ev)
    (saved,) = set(paths_dir.glob("*.yaml")) - before
    assert lab.file_of(followed) == saved.resolve() and lab.runner.snapshot.session.path is followed
    assert lab.runner.snapshot.recording and not lab.runner.snapshot.recording_interrupted
    assert not any(title == "Recording interrupted" for title, _ in lab.notices)
    file = lab.save_recording(lab.runner.stop_recording(), "drag on a drawn path")
    assert set(paths_dir.glob("*.yaml")) - before == {saved}  # the path is not written a second time
    assert Scenario.from_yaml(file).path_spec == f"../{paths_dir.name}/{saved.name}"
    panel.draft[:] = [(-0.20, 0.46), (0.0, 0.52), (0.20, 0.46)]  # another drawing: a new path
    panel._on_save(ev)
    wait_until(lambda: lab.runner.snapshot.session.path is not followed, 10.0, what="the new path")


def test_closing_the_lab_saves_the_drawn_path_and_the_draft(make_lab, paths_dir):
    """Nothing drawn is lost at shutdown: the drawn path being followed (Use drawn path, never
    saved) and the draft (points clicked, not used) are written to the paths folder, each said;
    a draft that is no path is said with its points; a lab with nothing drawn writes nothing."""
    from pter_lab.paths import load_path

    lab = make_lab(law="free")
    panel = lab.panel
    before = set(paths_dir.glob("*.yaml"))
    assert lab.save_unsaved_paths() == []  # the bundled path it started on has its file
    ev = SimpleNamespace(client=None)
    panel.draft[:] = [(-0.20, 0.46), (-0.07, 0.50), (0.07, 0.50), (0.20, 0.46)]
    panel._on_use(ev)
    wait_until(lambda: lab.runner.snapshot.session.path.kind == "spline", 10.0, what="the drawn path to run")
    panel.draft[:] = [(-0.20, 0.40), (0.0, 0.45), (0.20, 0.40)]
    lines = lab.save_unsaved_paths()
    assert len(lines) == 2 and "the path being followed" in lines[0] and "the draft was saved" in lines[1], lines
    new = sorted(set(paths_dir.glob("*.yaml")) - before)
    assert len(new) == 2
    points = sorted(tuple(map(tuple, load_path(f).to_dict()["points"])) for f in new)
    assert points == sorted([((-0.20, 0.46), (-0.07, 0.50), (0.07, 0.50), (0.20, 0.46)),
                             ((-0.20, 0.40), (0.0, 0.45), (0.20, 0.40))])  # fmt: skip
    panel.draft[:] = [(0.1, 0.4)]
    (line,) = lab.save_unsaved_paths()  # the followed path has its file now; a one-point draft is no path
    assert "the draft (1 point) was not saved" in line and "(0.1000, 0.4000)" in line


def test_a_recording_started_right_after_a_new_path_records_on_it(make_lab):
    """The physics ran a runner command (start recording) at once but a session change queued
    just before it (the new path) only at the next step: a recording started right after Use
    drawn path was saved as on the old path, though the drag ran on the new one."""
    lab = make_lab(law="free")
    panel = lab.panel
    ev = SimpleNamespace(client=None)
    for _ in range(5):  # back to back, as two quick clicks; a few times (the race is within a step)
        panel.draft[:] = [(-0.20, 0.46), (-0.07, 0.50), (0.07, 0.50), (0.20, 0.46)]
        panel._on_use(ev)
        want = lab.runner.session.path
        panel._on_record(ev)
        wait_until(lambda: lab.runner.snapshot.recording, 10.0, what="a recording")
        k = lab.runner.snapshot.frame.k
        wait_until(lambda k=k: lab.runner.snapshot.frame.k > k + 40, 10.0, what="steps")
        rec = lab.runner.stop_recording()
        assert rec is not None and rec.path is not None and rec.path.to_dict() == want.to_dict()


def test_replay_loads_are_one_at_a_time_and_close_gives_back_the_live_session_as_it_was(make_lab):
    """Replay selected scenario pressed twice at once ran two headless loads, and the second
    replay took the first's pause of the live session for the live state: Close replay left
    the live session paused."""
    lab = make_lab(law="impedance")
    panel, replay = lab.panel, lab.replay
    ev = SimpleNamespace(client=None)
    panel.scenario.value = "scenarios/guided_base_arc.yaml"
    assert not lab.runner.snapshot.paused
    opened = []
    start = replay.start
    replay.start = lambda rep: (opened.append(rep), start(rep))
    clicks = [threading.Thread(target=replay._on_load, args=(ev,)) for _ in range(3)]
    for t in clicks:
        t.start()
    for t in clicks:
        t.join(120.0)
    assert len(opened) == 1 and replay.active
    replay._on_load(ev)  # a replay over a replay: the live session's state is still the first one's
    assert len(opened) == 2
    replay.stop()
    wait_until(lambda: not lab.runner.snapshot.paused, 10.0, what="the live session playing again")


def test_the_replay_folder_says_a_scenario_is_being_run_while_it_loads_and_what_it_said_if_that_fails(
        make_lab, monkeypatch):  # fmt: skip
    """Replay selected scenario ran the file headless for seconds with nothing on the page to
    say so. The folder says it while the run goes on; a load that fails gives back what the
    folder said before (and the error is notified)."""
    import pter_lab.ui.replay as ui_replay

    lab = make_lab(law="impedance")
    replay = lab.replay
    seen = []
    real = ui_replay.load_replay
    monkeypatch.setattr(ui_replay, "load_replay", lambda f: (seen.append(replay.info.content), real(f))[1])
    lab.panel.scenario.value = "scenarios/guided_base_arc.yaml"
    replay._on_load(SimpleNamespace(client=None))
    assert "*loading*" in seen[0] and "guided_base_arc.yaml" in seen[0] and "run headless" in seen[0]
    assert replay.active and replay.info.content.startswith("**replaying**")
    replay.stop()

    def refused(f):
        seen.append(replay.info.content)
        raise InputError(str(f), "duration", "-1", "a positive duration")

    monkeypatch.setattr(ui_replay, "load_replay", refused)
    shown = replay.info.content
    replay._on_load(SimpleNamespace(client=None))
    assert "*loading*" in seen[-1] and replay.info.content == shown and not replay.active
    # a load over an open replay, closed while it runs: the folder keeps what Close said (it put
    # back "replaying …" of the replay just closed)
    monkeypatch.setattr(ui_replay, "load_replay", real)
    replay._on_load(SimpleNamespace(client=None))
    assert replay.active
    monkeypatch.setattr(ui_replay, "load_replay", lambda f: (replay.stop(), real(f))[1])
    replay._on_load(SimpleNamespace(client=None))
    assert not replay.active and "**replaying**" not in replay.info.content, replay.info.content


def test_shutdown_keeps_a_draft_whose_typed_name_the_rules_refuse(make_lab, paths_dir):
    """`-my loop` in Path name: the draft was "not saved: a name that does not begin with =, +,
    -, @ …" and no file was written; it is saved under the default name, as a recording is."""
    from pter_lab.paths import load_path

    lab = make_lab(law="free")
    panel = lab.panel
    before = set(paths_dir.glob("*.yaml"))
    panel.draw_name.value = "-my loop"
    drawn = [(-0.20, 0.46), (-0.07, 0.50), (0.07, 0.50), (0.20, 0.46), (0.12, 0.40)]
    panel.draft[:] = drawn
    (line,) = lab.save_unsaved_paths()
    (new,) = set(paths_dir.glob("*.yaml")) - before
    assert "'-my loop' was refused" in line and "named 'drawn path'" in line and str(new) in line, line
    path = load_path(new)
    assert path.name == "drawn path" and [tuple(p) for p in path.to_dict()["points"]] == drawn


def test_shutdown_prints_every_point_of_a_draft_that_is_no_path(make_lab, paths_dir):
    """A draft the path rules refuse (here 60 m long, over the 50 m a path may be) is printed:
    every point of it (only the first 20 were, and the rest were lost)."""
    lab = make_lab(law="free")
    pts = [(-0.2 if i % 2 else 0.2, 0.35 + 0.0005 * i) for i in range(150)]
    lab.panel.draft[:] = pts
    (line,) = lab.save_unsaved_paths()
    assert "the draft (150 points) was not saved" in line and "50 m" in line, line
    assert line.count("), (") == 149 and f"({pts[-1][0]:.4f}, {pts[-1][1]:.4f})" in line
