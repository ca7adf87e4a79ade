"""The browser lab in a real headless Chromium against a real ``pter-lab serve`` (no mocks).

One browser per module; each test starts its own lab (in-process on a free loopback port,
with a private copy of the paths folder) except the first, which runs ``pter-lab serve
--port 0`` as a subprocess, reads the URL it prints and stops it with Ctrl-C. Every test saves
a screenshot in its ``tmp_path``.

Skipped when /usr/bin/chromium is missing (``apt-get install chromium``), unless
PTER_LAB_REQUIRE_BROWSER=1, in which case they fail. The few tests at the end check the UI's
pure helpers (geometry, file names, the real-time runner) and need no browser.
"""

from __future__ import annotations

import math
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.procs import sigint_as_at_a_terminal
from tests.ui_helpers import (
    CANVAS,
    VIEWPORT,
    dispatch,
    inside_canvas,
    text_input,
    to_page,
    wait_until,
)

REPO = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def handle_xy(lab) -> tuple[float, float]:
    snap = lab.runner.snapshot
    return snap.session.device.handle(*snap.frame.state.theta)


def gizmo_grip(xy) -> tuple[float, float, float]:
    """The centre of the gizmo's XY-plane square (~0.28·scale from its origin)."""
    from pter_lab.ui.hand import GIZMO_SCALE

    d = 0.28 * GIZMO_SCALE
    return (xy[0] + d, xy[1] + d, 0.01)


def steps_advance(lab, timeout: float = 5.0) -> None:
    k0 = lab.runner.snapshot.frame.k
    wait_until(lambda: lab.runner.snapshot.frame.k > k0 + 50, timeout, what="the physics to keep stepping")


# ---------------------------------------------------------------------------------------------------
@pytest.mark.browser
def test_serve_subprocess_renders_the_linkage(browser, tmp_path, paths_dir):
    """`pter-lab serve --port 0` prints its real URL; the page shows the linkage; Ctrl-C stops it."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "pter_lab.cli", "serve", "--port", "0", "--law", "manual",
         "--paths-dir", str(paths_dir)],
        cwd=REPO, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=sigint_as_at_a_terminal,
    )  # fmt: skip
    try:
        url = None
        t_end = time.monotonic() + 30
        lines = []
        while url is None and time.monotonic() < t_end:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"pter-lab serve: (http://127\.0\.0\.1:(\d+)/)", line)
            if m:
                url = m.group(1)
        assert url is not None, "".join(lines) + proc.stderr.read() if proc.poll() is not None else "".join(lines)
        assert int(re.search(r":(\d+)/", url).group(1)) > 0
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(url)
        page.wait_for_selector(CANVAS, timeout=20_000)
        page.get_by_text("Connected").first.wait_for(timeout=20_000)
        page.get_by_label("Law", exact=True).wait_for(timeout=20_000)
        # the live panel reports the physics running (its text is rendered by the server)
        page.get_by_text(re.compile(r"physics +\d+ Hz of 1000")).first.wait_for(timeout=10_000)
        time.sleep(1.0)
        shot = tmp_path / "serve.png"
        page.screenshot(path=str(shot))
        assert shot.stat().st_size > 10_000
        _assert_linkage_pixels(shot)
        page.close()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert "Traceback" not in err


def _assert_linkage_pixels(shot: Path) -> None:
    """The middle of the canvas (between the two docked panels) is not blank: lines were drawn."""
    try:
        from PIL import Image
    except ImportError:
        return
    img = Image.open(shot).convert("RGB")
    w, h = img.size
    crop = img.crop((int(0.3 * w), int(0.2 * h), int(0.7 * w), int(0.8 * h)))
    colours = crop.getcolors(maxcolors=1 << 20) or []
    blue = sum(n for n, (r, g, b) in colours if b > 150 and r < 120)  # the path and link 1
    dark = sum(n for n, (r, g, b) in colours if r < 60 and g < 60 and b < 60)  # base and handle
    assert blue > 500, f"no path/link pixels in the scene ({blue})"
    assert dark > 200, f"no base/handle pixels in the scene ({dark})"


@pytest.mark.browser
def test_law_dropdown_switches_the_session_law_and_a_scenario_plays(make_lab, page_on, tmp_path):
    lab = make_lab(law="free")
    page, _ = page_on(lab)
    page.get_by_label("Law", exact=True).click()
    page.get_by_role("option", name="manual", exact=True).click()
    wait_until(lambda: lab.runner.snapshot.session.law.name == "manual", 5.0, what="the law to become manual")
    # the sliders are the manual law's own params declarations
    from pter_lab.control import LAWS

    names = [q.name for q in LAWS["manual"].params]
    assert list(lab.panel.param_handles) == names
    page.get_by_text("clutch direct capacity").first.wait_for(timeout=5_000)  # labels in words (test_ui_panels)
    # moving a slider changes the running law's parameter
    lab.panel.param_handles["brake1"].value = 2.0
    wait_until(lambda: lab.runner.snapshot.session.law.p["brake1"] == 2.0, 5.0, what="brake1 = 2 N·m")
    page.get_by_label("Law", exact=True).click()
    page.get_by_role("option", name="lock", exact=True).click()
    wait_until(lambda: lab.runner.snapshot.session.law.name == "lock", 5.0, what="the law to become lock")
    assert lab.panel.param_handles == {}
    page.screenshot(path=str(tmp_path / "law.png"))
    # a bundled scenario plays as a scripted drag, with its own law; then back to the live hand
    page.get_by_label("Scenario", exact=True).click()
    page.get_by_role("option", name="scenarios/guided_base_arc.yaml", exact=True).click()
    page.get_by_role("button", name="Play scenario", exact=True).click()
    wait_until(lambda: lab.runner.snapshot.session.script.targets, 5.0, what="the scenario session")
    assert lab.runner.snapshot.session.law.name == "impedance"
    wait_until(lambda: lab.panel.law.value == "impedance", 5.0, what="the panel to show the scenario's law")
    wait_until(lambda: lab.runner.snapshot.t > 0.5, 5.0, what="the script to play")
    page.get_by_text("script drives the hand").first.wait_for(timeout=5_000)  # not "free"
    page.screenshot(path=str(tmp_path / "scenario.png"))
    page.get_by_role("button", name="Back to live hand", exact=True).click()
    wait_until(lambda: not lab.runner.snapshot.session.script.targets, 5.0, what="a live session again")
    assert lab.runner.snapshot.session.law.name == "impedance"


@pytest.mark.browser
def test_dragging_the_gizmo_moves_the_handle(make_lab, page_on, tmp_path):
    lab = make_lab(law="free")
    page, client = page_on(lab)
    x0, y0 = handle_xy(lab)
    start = to_page(page, client.camera, gizmo_grip((x0, y0)))
    goal_world = (x0 + 0.10, y0 - 0.06)
    end = to_page(page, client.camera, gizmo_grip(goal_world))
    assert inside_canvas(page, start) and inside_canvas(page, end)
    page.mouse.move(*start)
    page.mouse.down()
    page.mouse.move(*end, steps=4)
    wait_until(lambda: lab.hand.holder == client.client_id, 5.0, what="the browser to hold the hand")
    tgt = wait_until(lambda: lab.runner.snapshot.frame.target, 5.0, what="a live hand target")
    # the handle is pulled to where the gizmo was dragged
    wait_until(lambda: math.dist(handle_xy(lab), goal_world) < 0.02, 10.0, what="the handle to reach the drag point")
    page.screenshot(path=str(tmp_path / "drag.png"))
    page.mouse.up()
    assert math.dist(tgt, goal_world) < 0.05
    wait_until(lambda: lab.runner.snapshot.frame.target is None, 5.0, what="the hand to let go")
    assert lab.hand.holder is None
    # the gizmo snaps back to the handle
    giz = lab.hand._clients[client.client_id].gizmo
    wait_until(lambda: math.dist(tuple(giz.position[:2]), handle_xy(lab)) < 0.01, 5.0, what="the gizmo to snap back")
    assert math.dist(handle_xy(lab), (x0, y0)) > 0.05


@pytest.mark.browser
def test_draw_mode_click_and_save_writes_a_valid_path_file(make_lab, page_on, paths_dir, tmp_path):
    lab = make_lab(law="free")
    page, client = page_on(lab)
    page.get_by_label("Draw mode").check()
    wait_until(lambda: lab.panel.draw_mode.value, 5.0, what="draw mode on")
    points = [(-0.20, 0.46), (-0.07, 0.50), (0.07, 0.50), (0.20, 0.46)]  # clear of the handle's gizmo
    for p in points:
        xy = to_page(page, client.camera, (p[0], p[1], 0.0))
        assert inside_canvas(page, xy)
        page.mouse.click(*xy)
        n = points.index(p) + 1
        wait_until(lambda n=n: len(lab.panel.draft) >= n, 5.0, what=f"click {n} to be registered")
    assert len(lab.panel.draft) == len(points)
    for got, want in zip(lab.panel.draft, points, strict=True):
        assert math.dist(got, want) < 0.01
    text_input(page, "Path name").fill("my test path!")
    page.get_by_role("button", name="Save drawn path", exact=True).click()
    file = wait_until(lambda: (paths_dir / "my_test_path.yaml").exists() and paths_dir / "my_test_path.yaml", 5.0,
                      what="the path file")  # fmt: skip
    page.get_by_text("Path saved").first.wait_for(timeout=5_000)
    page.screenshot(path=str(tmp_path / "draw.png"))
    r = subprocess.run([sys.executable, "-m", "pter_lab.cli", "paths", "check", str(file)], cwd=REPO, env=ENV,
                       capture_output=True, text=True, timeout=60)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    # the session follows the new path, and the dropdown offers it
    wait_until(lambda: getattr(lab.runner.snapshot.session.path, "name", None) == "my test path!", 5.0,
               what="the session to follow the drawn path")  # fmt: skip
    assert lab.panel.path.value == "my_test_path.yaml"
    # saving the same name again never overwrites
    before = file.read_text()
    page.get_by_label("Draw mode").check()
    wait_until(lambda: lab.panel.draw_mode.value, 5.0, what="draw mode on again")  # (clicks before it: ignored)
    for p in points[:2]:
        page.mouse.click(*to_page(page, client.camera, (p[0], p[1] - 0.05, 0.0)))
    wait_until(lambda: len(lab.panel.draft) == 2, 5.0, what="two more clicks")
    page.get_by_role("button", name="Save drawn path", exact=True).click()
    wait_until(lambda: (paths_dir / "my_test_path_2.yaml").exists(), 5.0, what="a second, suffixed file")
    assert file.read_text() == before


@pytest.mark.browser
def test_energy_chart_receives_data(make_lab, page_on, tmp_path):
    lab = make_lab(law="manual")
    page, _ = page_on(lab)
    lab.runner.set_target((0.15, 0.35))
    page.get_by_text("Energy (J)").first.wait_for(timeout=10_000)

    def charted():
        data = lab.plots.energy.data
        return len(data[0]) >= 10 and max(abs(v) for v in data[1]) > 1e-4  # human work flowed in

    wait_until(charted, 10.0, what="energy samples with human work")
    t = lab.plots.energy.data[0]
    assert all(b > a for a, b in zip(t[:-1], t[1:], strict=True))
    assert len(lab.plots.power.data) == 5 and len(lab.plots.error.data) == 2
    assert page.locator(".uplot canvas").count() >= 3
    page.screenshot(path=str(tmp_path / "energy.png"))


@pytest.mark.browser
def test_two_pages_one_closes_mid_drag(make_lab, page_on, tmp_path):
    lab = make_lab(law="free")
    page_a, client_a = page_on(lab)
    page_b, client_b = page_on(lab, known={client_a.client_id}, viewport={"width": 1000, "height": 600})  # a watcher
    x0, y0 = handle_xy(lab)
    start = to_page(page_a, client_a.camera, gizmo_grip((x0, y0)))
    end = to_page(page_a, client_a.camera, gizmo_grip((x0 + 0.08, y0 - 0.04)))
    page_a.mouse.move(*start)
    page_a.mouse.down()
    page_a.mouse.move(*end, steps=4)
    wait_until(lambda: lab.hand.holder == client_a.client_id, 5.0, what="page A to hold the hand")
    wait_until(lambda: lab.runner.snapshot.frame.target is not None, 5.0, what="a live target")
    page_b.screenshot(path=str(tmp_path / "two_pages_b_watching.png"))
    page_a.close()  # mid-drag: the mouse button is still down
    wait_until(lambda: client_a.client_id not in lab.server.get_clients(), 10.0, what="page A to disconnect")
    wait_until(lambda: lab.hand.holder is None, 5.0, what="the hand to be released")
    wait_until(lambda: lab.runner.snapshot.frame.target is None, 5.0, what="the live target to be cleared")
    assert lab.runner.alive and not lab.runner.errors
    steps_advance(lab)
    assert client_b.client_id in lab.server.get_clients()
    giz = lab.hand._clients[client_b.client_id].gizmo
    wait_until(lambda: math.dist(tuple(giz.position[:2]), handle_xy(lab)) < 0.01, 5.0, what="B's gizmo on the handle")
    page_b.screenshot(path=str(tmp_path / "two_pages_b_after.png"))


@pytest.mark.browser
def test_bad_upload_shows_a_notification(make_lab, page_on, paths_dir, tmp_path):
    lab = make_lab(law="free")
    page, _ = page_on(lab)
    before = sorted(p.name for p in paths_dir.iterdir())
    bad = b"version: 1\nname: nonsense\nshape: blob\n"
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "bad_path.yaml", "mimeType": "application/x-yaml", "buffer": bad}]
    )
    page.get_by_text("Upload rejected").first.wait_for(timeout=10_000)
    page.get_by_text(re.compile(r"upload bad_path\.yaml: shape")).first.wait_for(timeout=5_000)
    page.screenshot(path=str(tmp_path / "bad_upload.png"))
    # too large: refused at its start message (three 512 KB parts, never buffered), before parsing
    big = b"# " + b"x" * (1500 * 1024) + b"\n"
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "huge.yaml", "mimeType": "application/x-yaml", "buffer": big}]
    )
    page.get_by_text(re.compile(r"at most 64 KB")).first.wait_for(timeout=10_000)
    assert lab.uploads.refused == 1 and lab.uploads.buffered_bytes() == 0
    # ... and the page knows the upload is over: its button works again, no endless progress notice
    from playwright.sync_api import expect

    expect(page.get_by_role("button", name="Upload path", exact=True)).to_be_enabled(timeout=10_000)
    expect(page.get_by_text("Uploading huge.yaml")).to_have_count(0, timeout=10_000)
    assert sorted(p.name for p in paths_dir.iterdir()) == before
    assert lab.runner.alive and not lab.runner.errors
    steps_advance(lab)
    # a good upload is saved into the paths folder and followed
    good = (REPO / "paths" / "straight_line.yaml").read_bytes()
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "../escape me.yaml", "mimeType": "application/x-yaml", "buffer": good}]
    )
    page.get_by_text("Path uploaded").first.wait_for(timeout=10_000)
    new = set(p.name for p in paths_dir.iterdir()) - set(before)
    assert len(new) == 1 and (paths_dir / new.pop()).parent == paths_dir
    assert not (paths_dir.parent / "escape me.yaml").exists()
    # ... and the current path downloads as a valid path file
    with page.expect_download(timeout=10_000) as dl:
        page.get_by_role("button", name="Download path", exact=True).click()
    got = tmp_path / dl.value.suggested_filename
    dl.value.save_as(got)
    from pter_lab.paths import load_path

    assert load_path(got).to_dict()["shape"] == "line"


@pytest.mark.browser
def test_record_a_live_drag_and_replay_it(make_lab, page_on, paths_dir, tmp_path):
    lab = make_lab(law="manual")
    page, client = page_on(lab)
    page.get_by_role("button", name="Start recording", exact=True).click()
    wait_until(lambda: lab.runner.snapshot.recording, 5.0, what="recording to start")
    x0, y0 = handle_xy(lab)
    page.mouse.move(*to_page(page, client.camera, gizmo_grip((x0, y0))))
    page.mouse.down()
    page.mouse.move(*to_page(page, client.camera, gizmo_grip((x0 + 0.08, y0 - 0.03))), steps=5)
    time.sleep(0.6)
    page.mouse.up()
    time.sleep(0.3)
    text_input(page, "Recording name").fill("drag test")
    rec_dir = paths_dir.parent / "recordings"
    rec_dir.write_text("a file where the recordings folder should be")  # the first save must fail
    page.get_by_role("button", name="Stop and save recording", exact=True).click()
    page.get_by_text("Recording not saved").first.wait_for(timeout=10_000)
    kept = lab.panel.pending_recording
    assert kept is not None  # kept, not lost
    # a second recording would take its place: refused until the first is saved
    page.get_by_role("button", name="Start recording", exact=True).click()
    page.get_by_text("Last recording not saved yet").first.wait_for(timeout=10_000)
    assert not lab.runner.snapshot.recording and lab.panel.pending_recording is kept
    rec_dir.unlink()
    page.get_by_role("button", name="Retry saving recording", exact=True).click()
    file = wait_until(lambda: rec_dir.is_dir() and next(iter(rec_dir.glob("*.yaml")), None), 10.0,
                      what="the recording file")  # fmt: skip
    page.get_by_text("Recording saved").first.wait_for(timeout=5_000)
    assert file.name == "drag_test.yaml" and lab.panel.pending_recording is None
    page.screenshot(path=str(tmp_path / "recorded.png"))
    from pter_lab.cli import main

    # the panel shows the replay command as code: copied from the page, it runs as it is
    shown = page.locator("code", has_text="pter-lab run").first.inner_text(timeout=5_000)
    args = shlex.split(shown)
    assert args[:2] == ["pter-lab", "run"] and Path(args[2]) == file and len(args) == 3, shown
    assert main(args[1:]) == 0  # `pter-lab run` replays it
    from pter_lab.scenario import Scenario

    sc = Scenario.from_yaml(file)
    assert sc.controller.law == "manual" and len(sc.script.targets) >= 20
    assert max(math.dist(k.at, (x0, y0)) for k in sc.script.targets) > 0.05  # the drag is in it


def _state_finite(lab) -> bool:
    st = lab.runner.snapshot.frame.state
    return all(math.isfinite(v) for v in (*st.theta, *st.omega))


@pytest.mark.browser
def test_hostile_browser_messages_never_reach_the_physics(make_lab, page_on, tmp_path):
    """NaN, inf and 1e308 from a gizmo, out-of-range slider values, a NaN click, a lone-surrogate
    file name — sent through viser's own dispatch as this page's connection — are refused at the
    boundary: the physics keeps stepping with a finite state, the page is told, and stays connected."""
    from viser import _messages

    lab = make_lab(law="manual")
    page, client = page_on(lab)
    owner = str(client.client_id)
    name = "/hand_gizmo"
    # (viser shows five notifications at once and queues the rest: each stage waits for its own)
    # a click with a NaN ray in draw mode adds no point
    lab.panel.draw_mode.value = True
    dispatch(lab, _messages.ScenePointerMessage("click", (math.nan, 0.3, 1.0), (0.0, 0.0, -1.0), ((0.5, 0.5),), None),
             client)  # fmt: skip
    page.get_by_text("Point not added").first.wait_for(timeout=10_000)
    assert lab.panel.draft == []
    lab.panel.draw_mode.value = False
    # an upload named with a lone surrogate is refused at its start message
    good = (REPO / "paths" / "straight_line.yaml").read_bytes()
    up = lab.panel.upload._impl.uuid
    dispatch(lab, _messages.FileTransferStartUpload(up, "sur", "\ud800.yaml", "application/x-yaml", 1, len(good)),
             client)  # fmt: skip
    dispatch(lab, _messages.FileTransferPart(up, "sur", 0, good), client)
    refused = re.compile(r"a file name that is not plain text, expected a plain file name \(valid UTF-8")
    page.get_by_text(refused).first.wait_for(timeout=10_000)

    # gizmo positions: a good one becomes the target, the bad ones are refused
    def gizmo(pos):
        dispatch(lab, _messages.TransformControlsUpdateMessage(name, (1.0, 0.0, 0.0, 0.0), pos, owner=owner), client)

    dispatch(lab, _messages.TransformControlsDragStartMessage(name, owner=owner), client)
    wait_until(lambda: lab.hand.holder == client.client_id, 5.0, what="the crafted drag to hold the hand")
    gizmo((0.10, 0.35, 0.01))
    wait_until(lambda: lab.runner.snapshot.frame.target is not None, 5.0, what="the good target")
    for bad in ((math.nan, 0.3, 0.01), (0.1, math.inf, 0.01), (1e308, 0.4, 0.01), (-math.inf, -math.inf, 0.0)):
        gizmo(bad)
    page.get_by_text("Hand target ignored").first.wait_for(timeout=10_000)
    assert lab.hand.refused == 4
    steps_advance(lab)
    tgt = lab.runner.snapshot.frame.target
    assert tgt is not None and math.dist(tgt, (0.10, 0.35)) < 0.05 and _state_finite(lab)
    dispatch(lab, _messages.TransformControlsDragEndMessage(name, owner=owner), client)
    wait_until(lambda: lab.runner.snapshot.frame.target is None, 5.0, what="the hand to let go")
    # slider values outside their range (or not finite): refused before viser takes them, the law unchanged
    h = lab.panel.param_handles["brake1"]
    b0 = lab.runner.snapshot.session.law.p["brake1"]
    for v in (math.nan, 1e308, -5.0, math.inf):
        dispatch(lab, _messages.GuiUpdateMessage(h._impl.uuid, {"value": v}), client)
        wait_until(lambda: h.value == b0, 5.0, what="the slider to be put back")
    page.get_by_text(re.compile(r"found 1e\+308, expected a value from")).first.wait_for(timeout=10_000)
    assert lab.runner.snapshot.session.law.p["brake1"] == b0
    # the physics ran through all of it, and the page is still connected and updated
    assert lab.runner.alive and not lab.runner.errors and not lab.runner.snapshot.paused
    steps_advance(lab)
    assert _state_finite(lab) and client.client_id in lab.server.get_clients()
    lab.panel.law_doc.content = "still connected after the hostile messages"
    page.get_by_text("still connected after the hostile messages").first.wait_for(timeout=10_000)
    page.screenshot(path=str(tmp_path / "hostile.png"))


@pytest.mark.browser
def test_html_and_lone_surrogates_in_uploads_are_shown_escaped_or_refused(make_lab, page_on, paths_dir, tmp_path):
    lab = make_lab(law="free")
    page, client = page_on(lab)
    hostile = '<b id=pwn>bold</b><img id=pwn2 src=x onerror="document.title=1">'
    text = (REPO / "paths" / "straight_line.yaml").read_text()
    text = re.sub(r"(?m)^name:.*$", "name: '" + hostile + "'", text)  # YAML single quotes: taken as written
    assert hostile in text
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "<i id=pwn3>x</i>.yaml", "mimeType": "application/x-yaml", "buffer": text.encode()}]
    )
    page.get_by_text("Path uploaded").first.wait_for(timeout=10_000)
    page.get_by_text(hostile).first.wait_for(timeout=10_000)  # shown literally, as text
    for sel in ("#pwn", "#pwn2", "#pwn3"):
        assert page.locator(sel).count() == 0, sel
    assert page.title() != "1"
    # an e-mail address and web addresses in a name are shown as text, never made links
    addresses = "mail me@example.com, see https://example.com/x or www.example.org"
    page.locator("input[type=file]").first.set_input_files(files=[{
        "name": "addresses.yaml", "mimeType": "application/x-yaml",
        "buffer": re.sub(r"(?m)^name:.*$", f"name: '{addresses}'", text).encode()}])  # fmt: skip
    wait_until(lambda: addresses in page.evaluate("document.body.innerText").replace("\u2060", ""), 10.0,
               what="the addresses shown as text")  # fmt: skip
    hrefs = page.evaluate("Array.from(document.querySelectorAll('a')).map(a => a.href)")
    assert not [h for h in hrefs if "example" in h], hrefs
    page.screenshot(path=str(tmp_path / "escaped.png"))
    # a path named with a lone surrogate (a YAML escape) is refused, never saved, and breaks no websocket
    before = sorted(p.name for p in paths_dir.iterdir())
    sur = re.sub(r"(?m)^name:.*$", lambda m: 'name: "\\ud800"', text)  # a YAML escape of a lone surrogate
    assert 'name: "\\ud800"' in sur
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "surrogate.yaml", "mimeType": "application/x-yaml", "buffer": sur.encode()}]
    )
    page.get_by_text("Upload rejected").first.wait_for(timeout=10_000)
    assert sorted(p.name for p in paths_dir.iterdir()) == before
    lab.panel.law_doc.content = "still connected after the surrogate"
    page.get_by_text("still connected after the surrogate").first.wait_for(timeout=10_000)
    assert client.client_id in lab.server.get_clients() and lab.runner.alive and not lab.runner.errors


@pytest.mark.browser
def test_sigterm_saves_the_recording_in_progress(browser, tmp_path, paths_dir):
    proc = subprocess.Popen(
        [sys.executable, "-m", "pter_lab.cli", "serve", "--port", "0", "--law", "manual",
         "--paths-dir", str(paths_dir)],
        cwd=REPO, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    rec_dir = paths_dir.parent / "recordings"
    try:
        url = None
        lines = []
        while url is None:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"pter-lab serve: (http://127\.0\.0\.1:\d+/)", line)
            url = m.group(1) if m else None
        assert url is not None, "".join(lines)
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(url)
        page.get_by_role("button", name="Start recording", exact=True).wait_for(timeout=20_000)
        page.get_by_role("button", name="Start recording", exact=True).click()
        page.get_by_text("● recording the live drag").first.wait_for(timeout=10_000)
        page.wait_for_timeout(600)
        page.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            out, err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
    assert proc.returncode == 0 and "Traceback" not in err, err
    m = re.search(r"the recording in progress \(([0-9.]+) s\) was saved to (\S+\.yaml)", out)
    assert m is not None, out + err
    file = Path(m.group(2))
    assert file.parent == rec_dir and file.is_file()
    from pter_lab.scenario import Scenario

    sc = Scenario.from_yaml(file)
    assert sc.controller.law == "manual" and len(sc.script.targets) >= 10 and sc.duration > 0.2


# -- the UI's helpers, no browser needed --------------------------------------------------------------
def test_workspace_outline_is_the_image_of_the_joint_limits():
    from pter_lab.physics.device import Device
    from pter_lab.ui import draw

    dev = Device.default()
    (outline,) = draw.workspace_outline(dev)
    assert math.dist(outline[0], outline[-1]) < 1e-12  # closed
    for x, y in outline[::7]:
        theta = dev._ik(x, y)
        assert dev.limits.problem(*theta, tol=1e-7) is None  # on the boundary, not outside

    # the start pose lies inside (ray casting), a point beyond reach outside
    def inside(px, py):
        c = False
        for (x1, y1), (x2, y2) in zip(outline[:-1], outline[1:], strict=True):
            if (y1 > py) != (y2 > py) and px < x1 + (py - y1) * (x2 - x1) / (y2 - y1):
                c = not c
        return c

    assert inside(0.0, 0.40) and not inside(0.0, 0.65) and not inside(0.0, 0.05)
    for x, y in [(0.0, 0.40), (0.3, 0.2), (-0.35, 0.3)]:
        assert inside(x, y) == (dev.reach_problem(x, y) is None)


def test_linkage_is_a_parallelogram():
    from pter_lab.physics.device import Device
    from pter_lab.ui import draw

    dev = Device.default()
    th1, th2 = 0.3, 1.9
    p = draw.linkage(dev.l1, dev.l2, th1, th2, 0.1)
    assert math.dist(p["handle"], dev.handle(th1, th2)) < 1e-12
    assert math.dist(p["elbow"], dev.elbow(th1)) < 1e-12
    coupler = p["coupler_end"] - p["link2_end"]
    link1 = p["elbow"] - p["base"]
    assert abs(coupler[0] * link1[1] - coupler[1] * link1[0]) < 1e-12  # parallel to link 1
    fa, q = p["handle"] - p["elbow"], p["coupler_end"] - p["elbow"]
    assert abs(fa[0] * q[1] - fa[1] * q[0]) < 1e-12  # the coupler joins the forearm
    for tau in (0.0, 3.0, -20.0):
        assert draw.torque_arc(0.05, th1, tau, 8.0).shape == (26, 2, 3)  # fixed shape


def test_file_names_are_sanitised_and_never_overwrite(tmp_path):
    from pter_lab.errors import InputError
    from pter_lab.ui import files

    assert files.sanitize_name("../../etc/passwd") == "etc_passwd"
    assert files.sanitize_name("my path!.yaml") == "my_path"
    assert files.sanitize_name("...", "x") == "x"
    assert len(files.sanitize_name("a" * 500)) == files.MAX_NAME
    a = files.write_new(tmp_path, "p", "one")
    b = files.write_new(tmp_path, "p", "two")
    assert (a.name, b.name) == ("p.yaml", "p_2.yaml") and a.read_text() == "one"
    outside = tmp_path.parent / "outside.yaml"
    outside.write_text("x")
    (tmp_path / "link.yaml").symlink_to(outside)
    assert files.list_yaml(tmp_path) == ["p.yaml", "p_2.yaml"]
    for bad in ("../outside.yaml", str(outside), "link.yaml", "nope.yaml"):
        with pytest.raises(InputError):
            files.resolve_in(tmp_path, bad)


def test_realtime_runner_keeps_time_and_applies_commands():
    from pter_lab.control import make_law
    from pter_lab.physics.device import Device
    from pter_lab.session import Session
    from pter_lab.ui.realtime import RealtimeRunner

    dev = Device.default()
    s = Session(dev, None, make_law("free", dev, None), dt=0.001)
    t0 = time.perf_counter()
    r = RealtimeRunner(s, nice_boost=0).start()
    try:
        r.post(lambda s: s.set_live_target((0.1, 0.4)))
        wait_until(lambda: r.snapshot.frame.target is not None and r.snapshot.t > 0.2, 10.0, what="steps")
        snap = r.snapshot
        assert snap.t <= time.perf_counter() - t0  # never ahead of the wall clock (no timing bound: a busy
        # machine makes it lag, and the backlog beyond max_lag is dropped)
        r.pause()
        wait_until(lambda: r.snapshot.paused, 2.0, what="pause")
        k = r.snapshot.frame.k
        r.single_step()
        wait_until(lambda: r.snapshot.frame.k == k + 1, 2.0, what="one step")
        time.sleep(0.1)
        assert r.snapshot.frame.k == k + 1
        r.reset()
        wait_until(lambda: r.snapshot.frame.k == 0, 2.0, what="reset")
        r.play()
        wait_until(lambda: r.snapshot.frame.k > 50, 2.0, what="play")
        assert not r.errors
    finally:
        r.stop()
    assert not r.alive


@pytest.mark.browser
def test_a_full_draft_and_an_unknown_law_are_refused_with_a_notification(make_lab, page_on):
    """A drawn path holds at most MAX_POINTS points (each click redraws it to every browser);
    a law name no dropdown offers, sent as this page's connection, changes nothing."""
    from viser import _messages

    from pter_lab.config import MAX_POINTS

    lab = make_lab(law="manual")
    page, client = page_on(lab)
    lab.panel.draw_mode.value = True
    lab.panel.draft[:] = [(0.0, 0.40 + 1e-5 * i) for i in range(MAX_POINTS)]
    dispatch(lab, _messages.ScenePointerMessage("click", (0.1, 0.45, 1.0), (0.0, 0.0, -1.0), ((0.5, 0.5),), None),
             client)  # fmt: skip
    page.get_by_text(f"a drawn path has at most {MAX_POINTS} points").first.wait_for(timeout=10_000)
    assert len(lab.panel.draft) == MAX_POINTS
    lab.panel.draft.clear()
    lab.panel.draw_mode.value = False
    dispatch(lab, _messages.GuiUpdateMessage(lab.panel.law._impl.uuid, {"value": "nope"}), client)
    # refused before viser stores it (it would relay it to every other page first)
    page.get_by_text("Law: found 'nope', expected one of the dropdown's options").first.wait_for(timeout=10_000)
    wait_until(lambda: lab.panel.law.value == "manual", 5.0, what="the dropdown put back")
    assert lab.runner.snapshot.session.law.name == "manual"


@pytest.mark.browser
def test_messages_viser_could_not_take_are_refused_before_it(make_lab, page_on):
    """A string for a slider's number, a property other than `value`, a click ray of strings
    (viser's own casts and asserts would raise: a traceback, a closed connection) and a
    translator the dropdown does not offer: each is refused with a note to its sender; the
    page stays connected, the physics keeps stepping, and law changes still work."""
    from viser import _messages

    lab = make_lab(law="manual")
    page, client = page_on(lab)
    slider = lab.panel.param_handles["brake1"]
    b0 = lab.runner.snapshot.session.law.p["brake1"]
    for msg in (_messages.GuiUpdateMessage(slider._impl.uuid, {"value": "x"}),
                _messages.GuiUpdateMessage(lab.panel.law._impl.uuid, {"options": "lock"}),
                _messages.GuiUpdateMessage(lab.panel.law._impl.uuid, {"value": 3}),
                _messages.ScenePointerMessage("click", ("a", "b", "c"), (0.0, 0.0, -1.0), ((0.5, 0.5),), None),
                _messages.ScenePointerMessage("click", None, None, ((0.5, 0.5),), None)):  # fmt: skip
        dispatch(lab, msg, client)  # no exception: viser's handler never sees it
    assert lab.messages.refused == 5
    page.get_by_text("Input ignored").first.wait_for(timeout=10_000)
    assert lab.runner.snapshot.session.law.p["brake1"] == b0 and lab.panel.law.value == "manual"
    assert isinstance(lab.panel.law.options, tuple) and "manual" in lab.panel.law.options  # not replaced
    # a translator the dropdown does not offer: refused, put back; the next law change works
    dispatch(lab, _messages.GuiUpdateMessage(lab.panel.translator._impl.uuid, {"value": "nope"}), client)
    page.get_by_text("Translator: found 'nope', expected one of the dropdown's options").first.wait_for(timeout=10_000)
    wait_until(lambda: lab.panel.translator.value == "cone", 5.0, what="the translator dropdown put back")
    dispatch(lab, _messages.GuiUpdateMessage(lab.panel.law._impl.uuid, {"value": "impedance"}), client)
    wait_until(lambda: lab.runner.snapshot.session.law.name == "impedance", 10.0, what="the law change")
    assert lab.runner.snapshot.session.law.translator.name == "cone"
    assert lab.runner.alive and not lab.runner.errors and client.client_id in lab.server.get_clients()


@pytest.mark.browser
def test_a_browser_s_own_inputs_are_guarded_too(make_lab, page_on):
    """The Hand folder's inputs are each browser's own (``client.gui``): viser dispatches their
    updates to that connection's handler, which the guard did not sit in front of, so a
    property other than `value` raised in viser (a traceback on the server). Refused now."""
    from viser import _messages

    lab = make_lab(law="manual")
    page, client = page_on(lab)
    own = list(client.gui._gui_input_handle_from_uuid.items())
    assert own, "the page has inputs of its own"
    for uid, _ in own:
        for updates in ({"label": "<b>x</b>"}, {"nonexistent": 1}):
            dispatch(lab, _messages.GuiUpdateMessage(uid, updates), client)  # no exception
    assert lab.messages.refused == 2 * len(own)
    page.get_by_text("Input ignored").first.wait_for(timeout=10_000)
    assert all("<b>" not in str(getattr(h._impl, "label", "")) for _, h in own)
    assert lab.runner.alive and not lab.runner.errors and client.client_id in lab.server.get_clients()
