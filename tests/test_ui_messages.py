"""What a crafted page can send over a real websocket to the lab's viser server, and what the
lab does with it (no browser: :class:`tests.ui_helpers.PageSocket` speaks viser's wire protocol,
and reads back what the server sends that connection and the others).

- a frame viser cannot make a message of (a text frame, an unknown type, a missing field, a
  string for a number) is one server line and a note to its page, and the connection reads on;
- a GUI update whose ``updates`` is not a map is refused, whatever its uuid;
- a number that is not finite, or a dropdown value the dropdown does not offer, is refused
  before viser stores it: no other page, and no page that connects later, ever sees it;
- so is a number outside its slider's or number box's range as it is when the value comes
  (the replay slider's is the loaded run's), and a value or click for an input that is
  disabled or hidden (the page's own frame-rate box, which the lab's page script writes, is
  still taken);
- a camera message that is no camera (NaN, a field of view outside (0, π), a near or far
  plane that is not positive) is one server line and a note, and the client's camera keeps
  its last good values;
- a refused input is named by its label;
- a drawn path whose typed name the name rules refuse is said to be refused for its name, and
  at shutdown it is saved under the default name.
"""

from __future__ import annotations

import gc
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pter_lab.control import LAWS
from tests.ui_helpers import PAGE_CAMERA, PageSocket, client_of, wait_until

REPO = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
DRAWN = [(-0.20, 0.46), (-0.07, 0.50), (0.07, 0.50), (0.20, 0.46), (0.12, 0.40)]
"""Five reachable points of the plane (m), a path's worth."""


def _page(lab) -> PageSocket:
    known = set(lab.server.get_clients())
    page = PageSocket(lab.url)
    client = client_of(lab, known)
    wait_until(lambda: client.client_id in lab.hand.client_ids, 10.0, what="the lab to take the page")
    page.client_id = client.client_id
    return page


def _update(uuid, value) -> dict:
    return {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}}


def _click(x: float, y: float) -> dict:
    return {"type": "ScenePointerMessage", "event_type": "click", "ray_origin": [x, y, 1.0],
            "ray_direction": [0.0, 0.0, -1.0], "screen_pos": [[0.5, 0.5]], "modifier": None}  # fmt: skip


def _relays(handle) -> list:
    """Every value viser relays to the other pages from a page's update of ``handle``, from now
    on (its broadcast, as it makes it: its send buffer then merges an update with a later one
    of the same input, so a value the lab puts back at once may never reach another socket)."""
    seen: list = []
    relay = handle._impl.sync_cb

    def record(client_id, updates) -> None:
        seen.append(updates.get("value"))
        relay(client_id, updates)

    handle._impl.sync_cb = record
    return seen


def _still_reads(lab, page: PageSocket, text: str) -> None:
    """The connection is open and the server still acts on what it sends."""
    page.send(_update(lab.panel.rec_name._impl.uuid, text))
    wait_until(lambda: lab.panel.rec_name.value == text, 10.0, what="a good message to be taken")
    assert page.open


# -- frames viser cannot build -------------------------------------------------------------------------
def test_frames_viser_cannot_build_are_one_line_each_and_the_connection_reads_on(make_lab, capfd):
    """Before: `connection handler failed` and a traceback (AssertionError, KeyError, TypeError,
    ValueError) for each, and the connection closed."""
    lab = make_lab(law="free")
    with _page(lab) as page:
        capfd.readouterr()
        camera = {"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, 0.3, 1.2],
                  "fov": 0.9, "near": 0.01, "far": 100.0, "image_height": 800, "image_width": 1280,
                  "look_at": [0.0, 0.3, 0.0], "up_direction": [0.0, 1.0, 0.0]}  # fmt: skip
        bad = [
            ("hello", "found a text frame"),
            ({"type": "NoSuchMessage"}, "type: found 'NoSuchMessage', expected a viser message type"),
            ({"type": "GuiUpdateMessage", "uuid": "x"}, "GuiUpdateMessage: found no updates"),
            ({**camera, "fov": "x"}, "ViewerCameraMessage.fov: found 'x', expected float"),
            ({**camera, "image_width": "wide"}, "ViewerCameraMessage.image_width: found 'wide', expected int"),
            ({"type": "TransformControlsUpdateMessage", "name": "/hand", "wxyz": [1.0, 0.0, 0.0, 0.0],
              "position": ["a", "b", "c"]}, "TransformControlsUpdateMessage.position: found"),
            ({"type": "FileTransferStartUpload", "source_component_uuid": lab.panel.upload._impl.uuid,
              "transfer_uuid": "t", "filename": "p.yaml", "mime_type": "application/x-yaml", "part_count": "one",
              "size_bytes": "ten"}, "FileTransferStartUpload.part_count: found 'one', expected int"),
            (b"\xa3a\xed\xa0\x80", "found bytes that do not decode"),  # a lone surrogate's bytes: not UTF-8
        ]  # fmt: skip
        for frame, said in bad:
            if isinstance(frame, dict):
                page.send(frame)
            else:
                page.send_frame(frame)
            page.wait_notification(re.escape(said))
        _still_reads(lab, page, "after the bad frames")
        err = capfd.readouterr().err
        lines = [line for line in err.splitlines() if "refused" in line]
        assert len(lines) == len(bad), err
        for line, (_, said) in zip(lines, bad):
            assert said in line and line.startswith("pter-lab serve: a browser's message was refused: "), line
        assert "Traceback" not in err and "connection handler failed" not in err, err
    assert lab.runner.alive and not lab.runner.errors


def test_a_stream_of_unreadable_frames_is_said_a_few_times_not_once_each(make_lab, capfd):
    from pter_lab.ui import guard

    lab = make_lab(law="free")
    with _page(lab) as page:
        capfd.readouterr()
        for _ in range(3 * guard.REFUSALS_SAID):
            page.send({"type": "NoSuchMessage"})
        _still_reads(lab, page, "after the stream")
        err = capfd.readouterr().err
    assert sum("refused" in line for line in err.splitlines()) == guard.REFUSALS_SAID, err


# -- GUI updates ---------------------------------------------------------------------------------------
def test_a_gui_update_whose_updates_are_no_map_is_refused_whatever_its_uuid(make_lab, capfd):
    """`updates: 3` with an unknown uuid: the guard let it through (no input of that uuid) and
    its text cleaning raised (`'int' object has no attribute 'get'`, a task's traceback)."""
    lab = make_lab(law="free")
    known = lab.panel.draw_name._impl.uuid
    with _page(lab) as page:
        capfd.readouterr()
        shapes = [(5, 3), ("no-such-input", 3), (known, 3), (known, ["value"]), ([1], {"value": "x"})]
        for uuid, updates in shapes:
            page.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": updates})
        wait_until(lambda: sum("GUI update: found uuid" in b for _, b in page.notifications()) == len(shapes), 10.0,
                   what="one refusal for each")  # fmt: skip
        _still_reads(lab, page, "after the bad updates")
        gc.collect()  # (an unretrieved task exception is printed when its task is collected)
        err = capfd.readouterr().err
    assert "Traceback" not in err and "Task exception" not in err, err
    assert all(t == "Input ignored" for t, b in page.notifications() if "GUI update" in b)
    assert lab.panel.draw_name.value == "drawn path"


@pytest.mark.parametrize("bad", [math.nan, -math.inf, math.inf])
def test_a_replay_time_that_is_not_finite_reaches_no_other_page(make_lab, bad):
    """With no replay open, the time slider's callback does nothing: `-inf` stayed as its value
    and viser relayed it to every other page, and to every page that connected later."""
    lab = make_lab(law="free")
    slider = lab.replay.slider
    with _page(lab) as sender, _page(lab) as other:
        sender.send(_update(slider._impl.uuid, bad))
        title, body = sender.wait_notification("replay time")
        assert title == "Input ignored" and "replay time (s): found" in body and "expected finite numbers" in body
        wait_until(lambda: sender.values_sent(slider._impl.uuid) == [0.0], 10.0, what="the sender's slider put back")
        _still_reads(lab, sender, "after the time")
        with _page(lab) as later:
            _still_reads(lab, later, "a later page")
            assert later.values_sent(slider._impl.uuid) == []  # it starts with the slider as the server made it
        assert other.values_sent(slider._impl.uuid) == []
    assert slider.value == 0.0


def test_a_scenario_the_dropdown_does_not_offer_reaches_no_other_page(make_lab):
    lab = make_lab(law="free")
    dd = lab.panel.scenario
    before = dd.value
    hostile = "<img src=x onerror=alert(1)>"
    with _page(lab) as sender, _page(lab) as other:
        sender.send(_update(dd._impl.uuid, hostile))
        title, body = sender.wait_notification("Scenario: found")
        assert "expected one of the dropdown's options" in body and "<img" in body
        wait_until(lambda: sender.values_sent(dd._impl.uuid) == [before], 10.0, what="the sender's dropdown put back")
        sender.send(_update(dd._impl.uuid, dd.options[-1]))  # an offered one is taken and relayed
        wait_until(lambda: dd.value == dd.options[-1], 10.0, what="an offered scenario")
        wait_until(lambda: other.values_sent(dd._impl.uuid) == [dd.options[-1]], 10.0, what="it relayed")
        with _page(lab) as later:
            _still_reads(lab, later, "a later page")
            assert hostile not in later.values_sent(dd._impl.uuid)
    assert all(hostile not in str(m) for m in later.received)


def test_a_refused_input_is_named_by_its_label(make_lab):
    """`browser: ?: found 'abc', expected a float value`: the guard looked for a label where
    viser 1.1.1 keeps none (it is in the handle's props)."""
    lab = make_lab(law="impedance")
    panel = lab.panel
    stiffness = panel.param_handles["stiffness"]
    cases = [(stiffness, "abc"), (panel.law, 3), (panel.draw_mode, "yes"), (panel.rec_name, 5),
             (lab.replay.speed_dd, 2.0)]  # fmt: skip
    with _page(lab) as page:
        for handle, value in cases:
            page.send(_update(handle._impl.uuid, value))
        wait_until(lambda: len(page.notifications()) >= len(cases), 10.0, what="a refusal for each")
    bodies = [b for t, b in page.notifications() if t == "Input ignored"]
    assert not any(b.startswith("browser: ?") for b in bodies), bodies
    labels = [stiffness.label.replace("\u2060", ""), "Law", "Draw mode", "Recording name", "replay speed"]
    for label, (_, value) in zip(labels, cases):
        assert any(b.startswith(f"browser: {label}: found {value!r}, expected a ") for b in bodies), (label, bodies)
    assert "stiffness" in labels[0] and "\ufffd" not in " ".join(bodies)


# -- ranges, and inputs that are off -------------------------------------------------------------------
def test_a_slider_value_outside_its_range_reaches_no_other_page(make_lab):
    """`brake1` past either end of its slider: viser stored it and relayed it to every other
    page, and only then did the lab's callback put it back. Its two ends are still taken."""
    lab = make_lab(law="manual")
    h = lab.panel.param_handles["brake1"]
    uuid, lo, hi, v0 = h._impl.uuid, h.min, h.max, h.value
    assert lo <= v0 < hi  # (so that sending hi, then lo, changes the value twice)
    bad = [hi + 0.5, lo - 0.5, 1e308]
    relayed = _relays(h)
    with _page(lab) as sender, _page(lab) as other:
        for v in bad:
            sender.send(_update(uuid, v))
            title, _ = sender.wait_notification(re.escape(f"found {v!r}, expected a value from {lo:g} to {hi:g}"))
            assert title == "Input ignored"
        wait_until(lambda: sender.values_sent(uuid) == [v0] * len(bad), 10.0, what="the sender's slider put back")
        assert h.value == v0 and lab.runner.snapshot.session.law.p["brake1"] == v0
        step = h._impl.props.step
        # its ends are in its range; within a step past one (the page's arrow keys round to the
        # slider's precision) is put at that end
        for v, at in ((hi, hi), (lo, lo), (hi + 0.4 * step, hi), (lo - 0.4 * step, lo)):
            sender.send(_update(uuid, v))
            wait_until(lambda at=at: lab.runner.snapshot.session.law.p["brake1"] == at, 10.0, what=f"brake1 = {at}")
            wait_until(lambda at=at: other.values_sent(uuid)[-1:] == [at], 10.0, what=f"{at} relayed")
        assert not set(bad) & set(other.values_sent(uuid)), other.values_sent(uuid)
        assert hi + 0.4 * step not in other.values_sent(uuid) and lo - 0.4 * step not in other.values_sent(uuid)
    assert relayed == [hi, lo, hi, lo]
    assert lab.runner.alive and not lab.runner.errors


def _short_run(tmp_path: Path, seconds: float) -> Path:
    """A scenario of ``seconds`` (a replay of it runs it headless when loaded)."""
    text = (REPO / "scenarios" / "guided_base_arc.yaml").read_text()
    text = text.replace("duration: 8.0", f"duration: {seconds}").replace("path: ../paths/", f"path: {REPO}/paths/")
    file = tmp_path / "short.yaml"
    file.write_text(text)
    return file


def test_the_replay_time_slider_takes_the_range_of_the_run_loaded(make_lab, tmp_path):
    """Its range is 0 … 1 s until a replay is loaded, then the run's: a time in the run but
    past 1 s is taken, a time past the run's end (a page sends each value typed in the
    slider's box) is the end, and no page sees the time sent."""
    from pter_lab.replay import load_replay

    lab = make_lab(law="free")
    slider = lab.replay.slider
    uuid = slider._impl.uuid
    with _page(lab) as sender, _page(lab) as other:
        lab.replay.start(load_replay(_short_run(tmp_path, 1.5)))  # what *Replay selected scenario* does
        end = slider.max
        assert end > 1.2 and not slider.disabled
        relayed = _relays(slider)
        sender.send(_update(uuid, 1.2))
        wait_until(lambda: lab.replay.t == 1.2, 10.0, what="t = 1.2 s")
        sender.send(_update(uuid, end + 0.25))
        wait_until(lambda: lab.replay.t == end, 10.0, what="the run's end")
        wait_until(lambda: other.values_sent(uuid)[-1:] == [end], 10.0, what="the end relayed")
        sender.send(_update(uuid, -3.0))
        wait_until(lambda: lab.replay.t == slider.min, 10.0, what="the run's start")
        assert end + 0.25 not in other.values_sent(uuid) and -3.0 not in other.values_sent(uuid)
        assert not [b for _, b in sender.notifications() if "replay time" in b]
    assert relayed == [1.2, end, slider.min]


def test_a_number_box_is_bounded_by_its_min_and_max_either_of_which_may_be_open(make_lab):
    lab = make_lab(law="free")
    gui = lab.server.gui  # (the lab's own boxes have both bounds: these have one, or none)
    boxed, floor, free = (gui.add_number("boxed", 1.0, min=0.0, max=10.0, step=0.1),
                          gui.add_number("floor", 1.0, min=0.0, step=0.1), gui.add_number("free", 1.0))  # fmt: skip
    relayed = [_relays(h) for h in (boxed, floor, free)]
    with _page(lab) as sender, _page(lab) as other:
        sender.send(_update(boxed._impl.uuid, 10.5))
        sender.wait_notification(re.escape("boxed: found 10.5, expected a value from 0 to 10"))
        sender.send(_update(floor._impl.uuid, -1.0))
        sender.wait_notification(re.escape("floor: found -1.0, expected a value of at least 0"))
        taken = [(boxed, 10.05, 10.0), (floor, 1e300, 1e300), (free, -1e300, -1e300)]  # (10.05: within a step)
        for h, v, _ in taken:
            sender.send(_update(h._impl.uuid, v))
        for h, _, at in taken:
            wait_until(lambda h=h, at=at: other.values_sent(h._impl.uuid)[-1:] == [at], 10.0, what=f"{at} relayed")
        assert not {10.5, 10.05} & set(other.values_sent(boxed._impl.uuid))
        assert -1.0 not in other.values_sent(floor._impl.uuid)
    assert [h.value for h, _, _ in taken] == [at for _, _, at in taken] and relayed == [[at] for _, _, at in taken]


def test_an_input_that_is_disabled_or_hidden_takes_no_value_and_no_click(make_lab):
    """With no replay open, its time slider, speed and Play are disabled; a crafted page still
    moved the slider (viser relayed 0.5 to every page) and pressed Play, and viser 1.1.1's own
    page lets one type in a disabled slider's box: put back, without a note. The recording's
    Retry button is hidden until a save fails: a page that sends it a click is told."""
    lab = make_lab(law="free")
    rp = lab.replay
    hidden = lab.server.gui.add_text("hidden box", "kept", visible=False)
    assert rp.slider.disabled and rp.speed_dd.disabled and rp.btn_play.disabled
    assert not lab.panel.btn_rec_retry.visible
    relayed = [_relays(h) for h in (rp.slider, rp.speed_dd, hidden)]
    with _page(lab) as sender, _page(lab) as other:
        sends = [(rp.slider, 0.5, None), (rp.speed_dd, "2×", None), (rp.btn_play, True, None),
                 (hidden, "changed", "hidden box: found the value 'changed' while the input is hidden"),
                 (lab.panel.btn_rec_retry, True, "Retry saving recording: found a click while the input is hidden")]
        for h, v, said in sends:
            sender.send(_update(h._impl.uuid, v))
            if said is not None:
                sender.wait_notification(said)
        wait_until(lambda: sender.values_sent(rp.slider._impl.uuid) == [0.0], 10.0, what="the slider put back")
        assert not [b for _, b in sender.notifications() if "disabled" in b or "replay" in b.lower()]
        _still_reads(lab, sender, "after the inputs that are off")
        for h, _, _ in sends:
            assert other.values_sent(h._impl.uuid) == [], h.label
    assert (rp.slider.value, rp.speed_dd.value, hidden.value) == (0.0, "1×", "kept") and not rp.playing
    assert relayed == [[], [], []]
    assert not lab.panel.btn_rec_retry.visible and lab.runner.alive and not lab.runner.errors


def test_a_page_still_reports_its_frame_rate_through_its_own_disabled_box(make_lab):
    """The Hand folder's "This page" box is disabled (no one types in it) and the lab's page
    script writes each page's frame rate into it: it is the page's own (no other page has it),
    and its value is taken."""
    lab = make_lab(law="free")
    with _page(lab) as page:
        client = lab.server.get_clients()[page.client_id]
        box = next(h for h in client.gui._gui_input_handle_from_uuid.values() if h.label == "This page")
        assert box.disabled
        page.send(_update(box._impl.uuid, "page fps 42.0"))
        wait_until(lambda: lab.panel.page_fps.get(page.client_id, (None,))[0] == 42.0, 10.0, what="the rate")
    assert not any("This page" in b for _, b in page.notifications())


# -- the camera ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(("fov", "taken"), [(1e-300, False), (math.radians(0.9), False), (math.radians(1.0), True),
                                           (1.3, True), (math.radians(179.0), True), (math.radians(179.5), False)])
def test_a_field_of_view_is_taken_from_1_to_179_degrees(fov, taken):
    """A page's fov of 1e-300 rad was taken, and the view fitted to it put the camera ~1e300 m
    above the plane (viser's page keeps the 75° it starts with)."""
    from types import SimpleNamespace

    from pter_lab.ui.guard import camera_problem

    msg = SimpleNamespace(**{**PAGE_CAMERA, "fov": fov})
    problem = camera_problem(msg)
    assert (problem is None) == taken, problem
    if not taken:
        assert problem.startswith("ViewerCameraMessage.fov: found") and "from 1° to 179°" in problem


def test_a_camera_that_is_no_camera_is_refused_and_the_client_keeps_its_last(make_lab, capfd):
    """viser stored a page's camera as it came: `fov: NaN` became the client's field of view."""
    lab = make_lab(law="free")
    nan, inf = math.nan, math.inf
    bad = [("fov", nan), ("fov", 0.0), ("fov", math.pi), ("position", [nan, 0.3, 1.2]),
           ("wxyz", [0.0, 0.0, 0.0, 0.0]), ("look_at", [0.0, inf, 0.0]), ("up_direction", [0.0, 0.0, 0.0]),
           ("near", -0.01), ("far", inf), ("image_width", -1280)]  # fmt: skip
    with _page(lab) as page:
        cam = lab.server.get_clients()[page.client_id].camera
        # the lab fits its view to the page's first camera (it moves the camera): after that
        wait_until(lambda: lab.camera.fits >= 1, 10.0, what="the camera to fit the workspace")
        good = (cam.fov, cam.near, cam.far, cam.image_width, tuple(cam.position), tuple(cam.wxyz),
                tuple(cam.look_at), tuple(cam.up_direction))  # fmt: skip
        capfd.readouterr()
        for field, value in bad:
            page.send({**PAGE_CAMERA, field: value})
            page.wait_notification(re.escape(f"ViewerCameraMessage.{field}"))
            assert (cam.fov, cam.near, cam.far, cam.image_width, tuple(cam.position), tuple(cam.wxyz),
                    tuple(cam.look_at), tuple(cam.up_direction)) == good, field  # fmt: skip
        page.send({**PAGE_CAMERA, "fov": 1.0})  # a good one is still taken
        wait_until(lambda: cam.fov == 1.0, 10.0, what="a good camera")
        assert page.open
        err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if "refused" in line]
    assert len(lines) == len(bad) and all("ViewerCameraMessage." in line for line in lines), err
    assert "Traceback" not in err and lab.runner.alive and not lab.runner.errors


# -- a drawn path's name -------------------------------------------------------------------------------
def _draw(lab, page: PageSocket, name: str) -> None:
    page.send(_update(lab.panel.draw_mode._impl.uuid, True))
    wait_until(lambda: lab.panel.draw_mode.value, 10.0, what="draw mode")
    for x, y in DRAWN:
        page.send(_click(x, y))
    page.send(_update(lab.panel.draw_name._impl.uuid, name))
    wait_until(lambda: len(lab.panel.draft) == len(DRAWN) and lab.panel.draw_name.value == name, 10.0,
               what="the points and the name")  # fmt: skip


@pytest.mark.parametrize("button", ["btn_use", "btn_save"])
def test_use_or_save_with_a_name_the_rules_refuse_says_the_name_is_the_problem(make_lab, paths_dir, button):
    """`-my loop` (a formula to a spreadsheet): "No path yet", though the points make one."""
    lab = make_lab(law="free")
    before = set(paths_dir.iterdir())
    path0 = lab.runner.snapshot.session.path
    with _page(lab) as page:
        _draw(lab, page, "-my loop")
        page.send(_update(getattr(lab.panel, button)._impl.uuid, True))
        title, body = page.wait_notification("Path name")
        assert title == "Path name refused", (title, body)
        assert body.startswith("Path name: found '-my loop', expected a name that does not begin with ="), body
        assert "the points are kept" in body
        assert not any(t == "No path yet" for t, _ in page.notifications())
        page.send(_update(lab.panel.draw_name._impl.uuid, "my loop"))  # another name: it goes through
        wait_until(lambda: lab.panel.draw_name.value == "my loop", 10.0, what="the new name")
        page.send(_update(getattr(lab.panel, button)._impl.uuid, True))
        wait_until(lambda: lab.runner.snapshot.session.path is not path0, 10.0, what="the drawn path to be followed")
    assert lab.runner.snapshot.session.path.name == "my loop"
    assert (set(paths_dir.iterdir()) != before) == (button == "btn_save")


def test_serve_stopped_by_sigterm_saves_a_draft_whose_name_the_rules_refuse(paths_dir):
    """The steps of the report: Draw mode, 5 points clicked, `-my loop` typed, SIGTERM. Before:
    `the draft (5 points) was not saved: a name that does not begin with …` and no file."""
    from pter_lab.paths import load_path

    proc = subprocess.Popen([sys.executable, "-m", "pter_lab.cli", "serve", "--port", "0", "--law", "free",
                             "--paths-dir", str(paths_dir)], cwd=REPO, env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    before = set(paths_dir.iterdir())
    try:
        url = None
        for _ in range(40):
            m = re.match(r"pter-lab serve: (http://\S+)", proc.stdout.readline())
            if m:
                url = m.group(1)
                break
        assert url is not None
        with PageSocket(url) as page:
            page.uuid_of("Take the hand")  # the lab took the page: its own Hand folder came
            page.send(_update(page.uuid_of("Path name"), "-my loop"))  # (taken before the clicks that follow)
            page.send(_update(page.uuid_of("Draw mode"), True))
            for x, y in DRAWN:
                page.send(_click(x, y))
            wait_until(lambda: any(m.get("type") == "GuiUpdateMessage" and m["updates"].get("_markdown") == "5 points"
                                   for m in list(page.received)), 20.0, what="5 points in the page")  # fmt: skip
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    (new,) = set(paths_dir.iterdir()) - before
    path = load_path(new)
    assert path.name == "drawn path" and [tuple(p) for p in path.to_dict()["points"]] == DRAWN
    (line,) = [x for x in out.splitlines() if "the draft" in x]
    assert "'-my loop' was refused" in line and str(new) in line, out
    assert proc.returncode == 0 and "Traceback" not in err, err


def test_the_force_laws_speed_is_its_flag_by_a_checkbox_and_a_speed_by_its_slider(make_lab):
    """force's speed is −1 (the path file's speed) or 0 … 1 m/s: the flag has its checkbox, the
    slider starts at 0 (a drag or an arrow key from the flag crossed −0.99 … −0.01, which a
    file refuses); a value below the slider's 0 is refused and put back."""
    lab = make_lab(law="force")
    with _page(lab) as page:
        speed = lab.panel.param_handles["speed"]
        box, flag = lab.panel.flag_handles["speed"]
        assert flag == -1.0 and box.value is True and speed.min == 0.0 and speed.disabled
        assert box.label.startswith("speed: the path file's speed")
        page.send(_update(box._impl.uuid, False))
        wait_until(lambda: lab.runner.snapshot.session.law.p["speed"] == 0.0, 10.0, what="the slider's 0")
        wait_until(lambda: not speed.disabled, 5.0, what="the slider on")
        page.send(_update(speed._impl.uuid, 0.3))
        wait_until(lambda: lab.runner.snapshot.session.law.p["speed"] == 0.3, 10.0, what="speed 0.3")
        page.send(_update(speed._impl.uuid, -0.5))
        page.wait_notification(r"found -0\.5, expected a value from 0 to 1")  # (refused: the value was 0.3 already)
        wait_until(lambda: speed.value == 0.3, 5.0, what="-0.5 put back")
        assert lab.runner.snapshot.session.law.p["speed"] == 0.3
        page.send(_update(box._impl.uuid, True))
        wait_until(lambda: lab.runner.snapshot.session.law.p["speed"] == -1.0, 10.0, what="the flag taken")
        wait_until(lambda: speed.disabled, 5.0, what="the slider off")


def test_the_parameters_folder_says_what_the_law_runs_at(make_lab):
    """viser's page can show a value in a box that it never sent, so the folder's first line
    reads the running law's values: a value taken, one a box's minimum held (0 typed first on
    the way to a fraction), and one refused (put back) each show as the law has them."""
    from pter_lab.control import make_law
    from pter_lab.ui.panels import param_label, running_words

    lab = make_lab(law="force")
    readout = lab.panel.params_running
    with _page(lab) as page:
        tc = lab.panel.param_handles["time_constant"]
        wait_until(lambda: "time constant (s) = 0.003 ·" in readout.content, 10.0, what="the default shown")
        for sent, shown in ((0.25, "0.25"), (0.0, "0.001"), (5.0, "0.001"), (0.12345, "0.12345")):
            page.send(_update(tc._impl.uuid, sent))
            wait_until(lambda s=shown: f"time constant (s) = {s} ·" in readout.content, 10.0, what=f"{shown} shown")
            assert lab.runner.snapshot.session.law.p["time_constant"] == float(shown)
        assert readout.content.startswith("*running:* ") and "speed (m/\u2060s) = -1" in readout.content
    s = lab.runner.snapshot.session
    for name in LAWS:  # every parameter, named as its slider is, with its value, in the law's order
        law = make_law(name, s.device, s.path, None, "cone", s.dt)
        cls = type(law)
        items = running_words(law).removeprefix("*running:* ").split(" · ")
        if not cls.params:
            assert items == ["no parameters"]
            continue
        assert items == [f"{param_label(name, q.name, q.unit)} = {float(law.p[q.name]):.6g}" for q in cls.params]


def test_a_flood_of_refused_updates_is_said_ten_times_and_an_upload_button_takes_none(make_lab, capfd):
    """30 out-of-range values: the page is told of 10 (the rest put back without a note); a GUI
    update to the *Upload path* button (its value is a file, sent only by uploads) was cast by
    viser and printed a traceback each time; the lab offers no share link, so a page's request
    for one opens nothing."""
    from viser import _messages

    from pter_lab.ui.guard import NOTICES_PER_WINDOW

    lab = make_lab(law="manual")
    h = lab.panel.param_handles["brake1"]
    ws = lab.server._websock_server
    assert _messages.ShareUrlRequest not in ws._incoming_handlers
    assert _messages.ShareUrlDisconnect not in ws._incoming_handlers
    capfd.readouterr()
    with _page(lab) as page:
        for k in range(30):
            page.send(_update(h._impl.uuid, h.max + 100.0 + k))
        for v in (None, "x", 5, [1, 2]):
            page.send(_update(lab.panel.upload._impl.uuid, v))
        _still_reads(lab, page, "after the flood")
        wait_until(lambda: len(page.notifications()) >= NOTICES_PER_WINDOW, 10.0, what="the notices")
        time.sleep(0.5)
        assert len(page.notifications()) == NOTICES_PER_WINDOW, page.notifications()
    assert "Traceback" not in capfd.readouterr().err
    assert lab.runner.snapshot.session.law.p["brake1"] == h.value <= h.max
    assert lab.runner.alive and not lab.runner.errors
