"""What a crafted page can send over a real websocket to the lab's viser server, and what the
lab does with it (no browser: :class:`tests.ui_helpers.PageSocket` speaks viser's wire protocol,
and reads back what the server sends that connection and the others).

- a frame viser cannot make a message of (a text frame, an unknown type, a missing field, a
  string for a number) is one server line and a note to its page, and the connection reads on;
- a GUI update whose ``updates`` is not a map is refused, whatever its uuid;
- a number that is not finite, or a dropdown value the dropdown does not offer, is refused
  before viser stores it: no other page, and no page that connects later, ever sees it;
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
from pathlib import Path

import pytest

from tests.ui_helpers import PageSocket, client_of, wait_until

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
