"""A live recording of the browser lab is bounded so that its file always loads again
(pter_lab.ui.realtime.MAX_RECORDING_SAMPLES), and a save whose file does not read back leaves
no file behind (Lab.save_recording). Real runner, real Lab, real files; no browser."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from pter_lab.config import MAX_FILE_BYTES, MAX_NODES, MAX_TARGETS, bound
from pter_lab.control import make_law
from pter_lab.errors import InputError
from pter_lab.paths import load_path
from pter_lab.physics.device import Device
from pter_lab.scenario import Scenario
from pter_lab.session import Session
from pter_lab.ui import app, files, realtime
from pter_lab.ui.panels import status_lines
from pter_lab.ui.realtime import (
    MAX_RECORDING_SAMPLES,
    RECORDING_HEADER_BYTES,
    RECORDING_SAMPLE_BYTES,
    RealtimeRunner,
    Recording,
    recording_limit_s,
)
from tests.ui_helpers import wait_until

REPO = Path(__file__).resolve().parent.parent


def test_the_cap_keeps_the_worst_file_within_the_file_limit_with_margin():
    worst = MAX_RECORDING_SAMPLES * RECORDING_SAMPLE_BYTES + RECORDING_HEADER_BYTES
    assert worst <= 0.9 * MAX_FILE_BYTES
    assert MAX_RECORDING_SAMPLES <= MAX_TARGETS and 7 * MAX_RECORDING_SAMPLES + 1000 <= MAX_NODES
    assert recording_limit_s(0.001) == pytest.approx(359.98)  # 6 min at 50 Hz
    assert recording_limit_s(0.05) <= bound("time").high  # the slowest sampling still gives valid times


def test_a_recording_stops_on_its_own_at_exactly_the_cap():
    """The runner's own loop (stepped here, no clock): at a 20 ms step every step is a sample."""
    dev = Device.default()
    path = load_path(REPO / "paths" / "base_arc.yaml")
    s = Session(dev, path, make_law("free", dev, path, None, "cone", 0.02), dt=0.02)
    s.set_live_target((0.1, 0.38))
    r = RealtimeRunner(s, nice_boost=0)
    r.start_recording()
    r._drain_commands()
    for _ in range(MAX_RECORDING_SAMPLES - 2):
        r._step_session()
    snap = r._make_snapshot()
    assert snap.recording and not snap.recording_full  # one sample short
    r._step_session()
    snap = r._make_snapshot()
    assert not snap.recording and snap.recording_interrupted and snap.recording_full
    assert "stopped at its limit" in " ".join(status_lines(snap, holder=None, mode="live hand"))
    for _ in range(50):  # the physics goes on; nothing more is recorded
        r._step_session()
    r.start_recording()  # refused while the full one waits to be saved
    r._drain_commands()
    assert r._recording is None
    rec = r._interrupted
    r._interrupted = None  # (what stop_recording does, without its thread)
    assert rec.full and len(rec.samples) == MAX_RECORDING_SAMPLES
    assert rec.end_t == pytest.approx(recording_limit_s(0.02)) and rec.samples[-1][0] == pytest.approx(rec.end_t)
    assert not r._make_snapshot().recording_full


def test_the_lab_says_the_recording_stopped_at_its_limit_and_saves_it(make_lab, paths_dir, monkeypatch):
    """A Lab (physics in a thread of this process, so a small cap reaches it): recording stops
    at the cap by itself, every browser is told (the limit and what to do), the status says so,
    the physics keeps running and the recording saves and loads normally."""
    cap = 30
    monkeypatch.setattr(realtime, "MAX_RECORDING_SAMPLES", cap)
    monkeypatch.setattr(app, "MAX_RECORDING_SAMPLES", cap)
    lab = make_lab(law="manual", physics="thread")
    lab.runner.start_recording()
    wait_until(lambda: lab.runner.snapshot.recording_full, 20.0, what="the recording to reach its cap")
    snap = lab.runner.snapshot
    assert not snap.recording and not snap.paused
    title, body = wait_until(lambda: next((n for n in lab.notices if "limit" in n[0]), None), 10.0,
                             what="the notification")  # fmt: skip
    assert title == "Recording stopped at its limit"
    assert f"{cap} samples" in body and "min" in body and "Stop and save recording" in body
    assert "Start recording" in body
    wait_until(lambda: "limit" in lab.panel.rec_info.content, 5.0, what="the recording panel")
    t0 = snap.t
    wait_until(lambda: lab.runner.snapshot.t > t0 + 0.1, 10.0, what="the physics to go on")
    rec = lab.runner.stop_recording()
    assert rec is not None and rec.full and len(rec.samples) == cap
    assert rec.end_t == pytest.approx(recording_limit_s(lab.runner.session.dt))
    file = lab.save_recording(rec, "capped drag")
    assert len(Scenario.from_yaml(file).script.targets) == cap
    wait_until(lambda: not lab.runner.snapshot.recording_interrupted, 5.0, what="the flag to clear")
    lab.runner.start_recording()  # and a new one can start
    wait_until(lambda: lab.runner.snapshot.recording, 5.0, what="a new recording")
    assert sum(1 for n in lab.notices if "limit" in n[0]) == 1  # told once


def _worst_coordinates(n: int) -> list[float]:
    """Coordinates inside the accepted range whose YAML text is the longest a double has
    (24 characters: sign, 17 digits, a three-digit exponent)."""
    rng = random.Random(0)
    out: list[float] = []
    while len(out) < n:
        x = -rng.uniform(1.0, 9.99) * 1e-300
        if len(repr(x)) == 24:
            out.append(x)
    return out


def _recording(lab, samples) -> Recording:
    s = lab.runner.session
    law = s.law
    return Recording(session=s, start_k=0, start_theta=s.state.theta, start_omega=s.state.omega, every=20,
                     law=law.name, translator=getattr(law.translator, "name", None), params=dict(law.p),
                     path=s.path, samples=samples, end_t=samples[-1][0])  # fmt: skip


def test_the_file_of_a_recording_at_the_cap_loads_even_with_the_longest_numbers(make_lab, paths_dir):
    lab = make_lab(law="impedance")
    xs = _worst_coordinates(997)
    # times with the most digits a recording at the cap can have (9 decimals, up to 900 s at a 50 ms step)
    samples = [(round(100.000000001 + i * 0.044444441, 9), (xs[i % 997], xs[(i * 7 + 3) % 997]))
               for i in range(MAX_RECORDING_SAMPLES)]  # fmt: skip
    assert max(len(repr(t)) for t, _ in samples) == 13
    rec = _recording(lab, samples)
    file = lab.save_recording(rec, "\U0001f916" * 80)  # a name YAML must escape: 10 bytes a character
    size = file.stat().st_size
    assert size <= MAX_RECORDING_SAMPLES * RECORDING_SAMPLE_BYTES + RECORDING_HEADER_BYTES <= MAX_FILE_BYTES
    sc = Scenario.from_yaml(file)
    assert len(sc.script.targets) == MAX_RECORDING_SAMPLES
    assert sc.script.targets[-1].at == samples[-1][1] and sc.script.targets[-1].t == samples[-1][0]
    # each sample takes at most RECORDING_SAMPLE_BYTES (14-character times would add one more byte here)
    rest = file.read_text(encoding="utf-8").split("  targets:\n", 1)[1]
    per_sample = len(rest.encode()) / MAX_RECORDING_SAMPLES
    assert RECORDING_SAMPLE_BYTES - 2 <= per_sample <= RECORDING_SAMPLE_BYTES


def test_a_recording_over_the_cap_is_refused_before_anything_is_written(make_lab, paths_dir):
    lab = make_lab(law="manual")
    rec = _recording(lab, [(0.02 * i, (0.0, 0.4)) for i in range(MAX_RECORDING_SAMPLES + 1)])
    with pytest.raises(InputError, match=f"at most {MAX_RECORDING_SAMPLES} samples"):
        lab.save_recording(rec, "too long")
    assert not list((paths_dir.parent / "recordings").glob("*.yaml"))


def test_a_save_that_does_not_read_back_leaves_no_file_and_keeps_the_recording(make_lab, paths_dir):
    """A sample outside the coordinate range: the written file does not read back. It is
    removed (and only it: the file already there under the same name stays as it was), the
    recording stays in memory to retry, and the notification's text says why."""
    lab = make_lab(law="manual")
    rec_dir = paths_dir.parent / "recordings"
    rec_dir.mkdir()
    old = rec_dir / "live_drag.yaml"
    old.write_text("# an earlier recording\n")
    before = {p.name: p.read_bytes() for p in rec_dir.iterdir()}
    rec = _recording(lab, [(0.0, (0.0, 0.4)), (0.02, (25.0, 0.4)), (0.04, (0.0, 0.4))])
    with pytest.raises(InputError) as err:
        lab.save_recording(rec, "live drag")
    text = str(err.value)
    assert "live_drag_2.yaml" in text and "does not read back" in text and "removed" in text
    assert "hand.targets[1].at[0]: found 25.0" in text and "[-10, 10] m" in text  # why: the value and its range
    assert {p.name: p.read_bytes() for p in rec_dir.iterdir()} == before
    # through the panel (Stop and save, then Retry): kept every time, nothing left behind
    panel = lab.panel
    panel.rec_name.value = "live drag"
    panel.pending_recording = rec
    for _ in range(2):
        panel._save_recording(None)
        assert panel.pending_recording is rec and panel.btn_rec_retry.visible
        assert "kept, not saved" in panel.rec_info.content
        assert {p.name: p.read_bytes() for p in rec_dir.iterdir()} == before
    lines = lab.save_unsaved_recordings()  # on shutdown: reported, no file written
    assert len(lines) == 1 and "was not saved" in lines[0] and "removed" in lines[0]
    assert {p.name: p.read_bytes() for p in rec_dir.iterdir()} == before


def test_a_write_that_fails_leaves_no_partial_file(tmp_path):
    with pytest.raises(UnicodeEncodeError):
        files.write_new(tmp_path, "broken", "version: 1\nname: \ud800\n")
    assert list(tmp_path.iterdir()) == []
