"""What a browser or the ``serve`` command line can send, and what the lab does with it (no browser).

The boundary checks of :mod:`pter_lab.ui.guard` (hand targets, strings that reach the page,
upload bounds), the ``serve`` address checks and their command line, and the law diagnostics
in the status. Upload messages are handed to a real viser server's own dispatch (as a browser's
would be); the tests that need a real page are in ``test_ui_browser.py``.
"""

from __future__ import annotations

import math
import os
import re
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.errors import InputError
from pter_lab.ui import guard
from tests.ui_helpers import dispatch, wait_until

REPO = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
HOSTILE_NAME = '<b id=pwn>bold</b><img src=x onerror="alert(1)"> & `code` *x*'


# -- hand targets -----------------------------------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(st.tuples(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True)))
def test_a_hand_target_is_finite_and_bounded_or_refused(pos):
    try:
        x, y = guard.hand_target(pos)
    except InputError as err:
        assert "hand gizmo" in str(err)
        assert not all(math.isfinite(v) and abs(v) <= guard.MAX_TARGET_M for v in pos)
        return
    assert (x, y) == pos and all(math.isfinite(v) and abs(v) <= guard.MAX_TARGET_M for v in (x, y))


@pytest.mark.parametrize("pos", [(math.nan, 0.3), (0.1, math.inf), (-math.inf, 0.0), (1e308, 0.4), (0.0, -6.0),
                                 ("x", 0.1), (0.1,), None])  # fmt: skip
def test_hostile_hand_targets_are_refused(pos):
    with pytest.raises(InputError):
        guard.hand_target(pos)


def test_the_hand_spring_stays_finite_at_the_largest_accepted_target():
    """The bound is physical: at the farthest accepted target the (saturated) hand force is finite."""
    from pter_lab.physics.hand import HandParams

    hp = HandParams()
    m = guard.MAX_TARGET_M
    f = hp.force((m, -m), (0.0, 0.0), (0.0, 0.4), (0.0, 0.0))
    assert math.isfinite(f[0]) and math.isfinite(f[1])
    assert math.hypot(*f) == pytest.approx(hp.max_force)
    g = hp.force((1e308, 0.4), (0.0, 0.0), (0.0, 0.4), (0.0, 0.0))  # what the guard keeps out
    assert not all(math.isfinite(v) for v in g)


# -- strings that reach the page --------------------------------------------------------------------
_FORMAT = re.compile("[\u061c\u200b-\u200f\u202a-\u202e\u2060-\u2064\u2066-\u2069\ufeff]")
"""Bidirectional overrides and isolates, zero-width characters: written out here, not imported."""


def test_shown_text_loses_bidirectional_and_zero_width_characters():
    assert guard.clean_text("evil\u202egnp.yaml") == "evil\ufffdgnp.yaml"
    assert guard.clean_text("a\u200bb\u2066c\ufeff") == "a\ufffdb\ufffdc\ufffd"

@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=st.characters(min_codepoint=0, max_codepoint=0x10FFFF), max_size=400))
def test_cleaned_text_always_encodes_for_the_websocket(s):
    out = guard.clean_text(s, 100)
    msgpack.packb(out)  # a lone surrogate here would raise, and viser would close every websocket
    out.encode("utf-8")
    assert len(out) <= 100 and guard.is_clean(out)
    assert _FORMAT.search(out) is None  # nothing that reorders or hides what is shown
    if guard.is_clean(s) and _FORMAT.search(s) is None and len(s) <= 100:
        assert out == s  # clean text passes unchanged
    escaped = guard.md(s)
    msgpack.packb(escaped)
    assert "<" not in escaped and ">" not in escaped


def test_lone_surrogates_do_not_encode_and_are_replaced():
    with pytest.raises(UnicodeEncodeError):
        msgpack.packb("\ud800")
    assert guard.clean_text("a\ud800b\udfffc") == "a\ufffdb\ufffdc"
    assert not guard.is_clean("\ud800") and guard.is_clean("plain ✓ text")


def test_markdown_escaping_leaves_no_element_and_reads_back_literally():
    escaped = guard.md(HOSTILE_NAME)
    assert "<" not in escaped and ">" not in escaped
    # undoing the escapes (what a markdown renderer shows) gives the original text back
    shown = re.sub(r"\\(.)", r"\1", escaped)
    import html

    assert html.unescape(shown) == HOSTILE_NAME


def test_markdown_escaping_breaks_every_autolink_and_reads_back_without_the_joiners():
    """GitHub markdown (viser's page) links an e-mail address, ``www.`` and ``http(s)://`` in
    plain text whatever their escapes; a word joiner after ``@``, ``www`` and ``http(s)`` stops
    it, and the text reads back as given once the joiners are dropped (Chromium: test_ui_browser)."""
    import html

    name = "me@example.com, WWW.example.org or HTTPS://example.com/x (http://a.b) mailto:x@y.z"
    escaped = guard.md(name)
    assert re.search(r"@(?!\u2060)|www(?!\u2060)|https?:", escaped, re.I) is None
    assert html.unescape(re.sub(r"\\(.)", r"\1", escaped)).replace("\u2060", "") == name
    assert guard.md("base_arc v2") == "base\\_arc v2"  # names without addresses get no joiner


def test_a_carriage_return_is_a_line_break_in_shown_text_and_no_part_of_a_name():
    assert guard.clean_text("a\r\nb\rc\nd") == "a\nb\nc\nd"
    for esc in (guard.md, guard.md_code):
        assert "\r" not in esc("r\r\r<b>x</b>") and "\n" not in esc("r\r\r<b>x</b>")
    assert not guard.is_clean("a\rb.yaml") and guard.is_clean("a\tb.yaml")


def test_a_code_span_shows_a_path_or_command_literally_and_copies_as_it_is():
    import markdown_it  # markdown-it-py: installed with viser (through rich)

    render = markdown_it.MarkdownIt("commonmark").render
    for text in ("pter-lab run /srv/www.lab/me@x/http:/a b.yaml", "a`b``c", "`edge`", "<b id=pwn>x</b> *y*"):
        out = render(guard.md_code(text))
        assert out.count("<code>") == 1 and "<b" not in out and "<em>" not in out, out
        inner = out[out.index("<code>") + 6:out.index("</code>")]
        import html

        assert html.unescape(inner).strip() == text.strip(), (text, inner)
    assert "\u2060" not in guard.md_code("www.example.org me@example.org")


def test_file_names_that_are_not_utf8_are_not_listed(tmp_path):
    from pter_lab.ui import files

    (tmp_path / "good.yaml").write_text("x: 1\n")
    bad = os.path.join(os.fsencode(tmp_path), b"\xff\xfe.yaml")
    with open(bad, "w") as fh:
        fh.write("x: 1\n")
    for disguised in ("square\u202elmay.txt.yaml", "ci\u200brcle.yaml", "a\rb.yaml"):  # shows as another name
        (tmp_path / disguised).write_text("x: 1\n")
    names = files.list_yaml(tmp_path)
    assert names == ["good.yaml"]
    msgpack.packb(names)


# -- law diagnostics in the status ------------------------------------------------------------------
def test_law_diagnostics_line_reports_the_fit_residual_and_the_region():
    from pter_lab.control.base import ControlOutput
    from pter_lab.ui.panels import law_diagnostics

    caps = (0.0, 0.0, 0.0, 0.0)
    out = ControlOutput(caps, (0.0, 0.0), (0.0, 0.0), False, extra={"fit_residual": 0.0123})
    assert "damping fit residual ‖C(c) − C*‖ = 0.0123 N·m·s/rad" in law_diagnostics(out)
    assert "(exact)" in law_diagnostics(ControlOutput(caps, (0.0, 0.0), (0.0, 0.0), True, extra={"fit_residual": 0.0}))
    assert "no geometric region" in law_diagnostics(ControlOutput(caps, None, None, False, extra={"region_found": 0.0}))
    assert "region found ✓" in law_diagnostics(ControlOutput(caps, None, None, True, extra={"region_found": 1.0}))
    assert law_diagnostics(ControlOutput(caps)) == ""


def _status_number(lab, pattern: str) -> float:
    m = wait_until(lambda: re.search(pattern, lab.panel.status.content), 10.0, what=pattern)
    return float(m.group(1))


def _residual(lab) -> float:
    out = lab.runner.snapshot.frame.out
    return out.extra.get("fit_residual", 0.0) if out is not None else 0.0


def test_status_shows_the_damping_fit_residual_of_the_running_law(make_lab, paths_dir):
    """Off the diagonal-dominance cone the NNLS fit has a residual > 0; the status shows the law's own number."""
    lab = make_lab(law="damping", path=paths_dir / "radial_line.yaml")
    lab.runner.set_target((0.15, 0.35))  # off the line, where C* is far from dominant
    wait_until(lambda: _residual(lab) > 1.0, 10.0, what="a fit residual")
    lab.runner.pause()
    wait_until(lambda: lab.runner.snapshot.paused, 5.0, what="pause")
    lab.panel.status.content = ""
    shown = _status_number(lab, r"damping fit residual ‖C\(c\) − C\*‖ = ([0-9.eE+-]+) N·m·s/rad")
    want = lab.runner.snapshot.frame.out.extra["fit_residual"]
    assert want > 1.0
    assert shown == pytest.approx(want, rel=1e-2)


def test_status_shows_whether_the_geometric_region_was_found(make_lab):
    lab = make_lab(law="impedance", translator="geometric")
    wait_until(lambda: lab.runner.snapshot.frame.out is not None, 5.0, what="a step")
    wait_until(lambda: "geometric region" in lab.panel.status.content, 10.0, what="the region in the status")


# -- uploads: bounded before they are buffered ------------------------------------------------------
def _start(lab, uid: str, size: int, parts: int, name: str = "p.yaml"):
    from viser import _messages

    return _messages.FileTransferStartUpload(lab.panel.upload._impl.uuid, uid, name, "application/x-yaml", parts, size)


def _part(lab, uid: str, i: int, content: bytes):
    from viser import _messages

    return _messages.FileTransferPart(lab.panel.upload._impl.uuid, uid, i, content)


def test_an_upload_announced_too_big_is_refused_at_its_start_and_its_parts_never_buffered(make_lab):
    lab = make_lab()
    chunk = b"x" * (512 * 1024)  # the browser's part size
    size = 200 * 1024 * 1024
    dispatch(lab, _start(lab, "big", size, size // len(chunk)), client_id=7)
    assert lab.uploads.refused == 1
    peak = 0
    for i in range(0, 400, 40):  # a sample of the 400 parts
        dispatch(lab, _part(lab, "big", i, chunk), client_id=7)
        peak = max(peak, lab.uploads.buffered_bytes())
    assert peak == 0 and "big" not in lab.server.gui._current_file_upload_states
    assert lab.uploads.parts_dropped == 10 and lab.uploads.in_flight == 0
    assert lab.runner.alive and not lab.runner.errors


def test_an_upload_sending_more_than_it_announced_is_dropped(make_lab):
    lab = make_lab()
    dispatch(lab, _start(lab, "liar", 1000, 1), client_id=7)
    assert "liar" in lab.server.gui._current_file_upload_states
    dispatch(lab, _part(lab, "liar", 0, b"y" * (1 << 20)), client_id=7)
    assert "liar" not in lab.server.gui._current_file_upload_states
    assert lab.uploads.dropped == 1 and lab.uploads.buffered_bytes() == 0


def test_an_upload_that_never_completes_is_dropped_after_the_timeout(make_lab):
    lab = make_lab()
    states = lab.server.gui._current_file_upload_states
    dispatch(lab, _start(lab, "slow", 40_000, 2), client_id=7)
    dispatch(lab, _part(lab, "slow", 0, b"z" * 20_000), client_id=7)
    assert lab.uploads.buffered_bytes() == 20_000
    lab.uploads.timeout = 0.2  # the lab's view loop sweeps ten times a second
    wait_until(lambda: "slow" not in states, 10.0, what="the stalled upload to be dropped")
    assert lab.uploads.dropped == 1 and lab.uploads.in_flight == 0 and lab.uploads.buffered_bytes() == 0


def test_uploads_in_flight_are_bounded(make_lab):
    lab = make_lab()
    n = guard.MAX_UPLOADS_IN_FLIGHT
    for i in range(n + 3):
        dispatch(lab, _start(lab, f"u{i}", 60_000, 1), client_id=7)
    assert lab.uploads.in_flight == n and lab.uploads.refused == 3
    assert len(lab.server.gui._current_file_upload_states) == n


def test_an_upload_named_with_a_lone_surrogate_is_refused(make_lab, paths_dir):
    lab = make_lab()
    before = sorted(p.name for p in paths_dir.iterdir())
    good = (REPO / "paths" / "straight_line.yaml").read_bytes()
    dispatch(lab, _start(lab, "sur", len(good), 1, name="\ud800.yaml"), client_id=7)
    dispatch(lab, _part(lab, "sur", 0, good), client_id=7)
    assert lab.uploads.refused == 1 and "sur" not in lab.server.gui._current_file_upload_states
    assert sorted(p.name for p in paths_dir.iterdir()) == before


# -- serve: host and port ---------------------------------------------------------------------------
BAD_ADDRESSES = [
    ("127.0.0.1", 99999, "--port"), ("127.0.0.1", -1, "--port"), ("127.0.0.1", True, "--port"),
    ("203.0.113.7", 8080, "--host"), ("no-such-host.invalid", 8080, "--host"), ("", 8080, "--host"),
]  # fmt: skip


@pytest.mark.parametrize(("host", "port", "field"), BAD_ADDRESSES)
def test_serve_address_checks(host, port, field):
    from pter_lab.ui.serve_args import check_address

    with pytest.raises(InputError, match=re.escape(field)):
        check_address(host, port)


def test_a_busy_port_is_reported_not_an_error():
    from pter_lab.ui.serve_args import check_address

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert check_address("127.0.0.1", port).busy
    assert not check_address("127.0.0.1", 0).busy


@pytest.mark.parametrize("args", [["--port", "99999"], ["--port", "-1"], ["--host", "203.0.113.7"]])
def test_serve_with_a_bad_address_exits_2_with_one_line(args):
    r = subprocess.run([sys.executable, "-m", "pter_lab.cli", "serve", *args], cwd=REPO, env=ENV, capture_output=True,
                       text=True, timeout=60)  # fmt: skip  (before the fix: a hang, killed by the timeout)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and r.stderr.startswith("pter-lab: error: command line: --")
    assert len(r.stderr.strip().splitlines()) == 1


def _read_until(proc, pattern: str, lines: list[str], limit: int = 40) -> re.Match | None:
    for _ in range(limit):
        line = proc.stdout.readline()
        if not line:
            return None
        lines.append(line)
        m = re.search(pattern, line)
        if m:
            return m
    return None


def test_serve_on_a_busy_port_says_which_port_it_took(paths_dir):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = subprocess.Popen([sys.executable, "-m", "pter_lab.cli", "serve", "--port", str(port), "--law", "free",
                                 "--paths-dir", str(paths_dir)], cwd=REPO, env=ENV, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)  # fmt: skip
        lines: list[str] = []
        try:
            m = _read_until(proc, r"port (\d+) is busy.*serving on port (\d+) instead", lines)
        finally:
            proc.send_signal(signal.SIGTERM)
            out, err = proc.communicate(timeout=20)
        assert m is not None, "".join(lines) + out + err
        assert int(m.group(1)) == port and int(m.group(2)) != port
        assert proc.returncode == 0 and "Traceback" not in err


def _serve_in_its_own_group(paths_dir) -> subprocess.Popen:
    """`pter-lab serve` in a new session (its own process group, to be signalled whole)."""
    return subprocess.Popen([sys.executable, "-m", "pter_lab.cli", "serve", "--port", "0", "--law", "free",
                             "--paths-dir", str(paths_dir)], cwd=REPO, env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)  # fmt: skip


def _kill_group(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()


def test_a_signal_to_the_whole_process_group_stops_serve_without_a_restart(paths_dir):
    # Ctrl-C at a terminal, `timeout`, systemd and docker signal the process group: the physics
    # process ignores it and the server stops it (it died first, and was restarted while the
    # server shut down, 2 times in 9 with `predictive`)
    proc = _serve_in_its_own_group(paths_dir)
    lines: list[str] = []
    try:
        m = _read_until(proc, r"physics in process (\d+)", lines)
        assert m is not None, "".join(lines)
        child = int(m.group(1))
        os.kill(child, signal.SIGTERM)  # the child alone: ignored, so it lives and is not restarted
        # and its forkserver (its parent), which SIGTERM killed: the child's exit status went with
        # it, read as a death (exit code 255), and the physics was restarted while serve shut down
        forkserver = int(Path(f"/proc/{child}/stat").read_text().rsplit(")", 1)[1].split()[1])
        assert forkserver != proc.pid, "the physics process is not the forkserver's child"
        os.kill(forkserver, signal.SIGTERM)
        time.sleep(1.0)
        os.kill(child, 0)
        os.kill(forkserver, 0)  # (ProcessLookupError if it died)
        os.killpg(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        _kill_group(proc)
    text = "".join(lines) + out + err
    assert proc.returncode == 0 and "Traceback" not in err, text
    assert "restarted" not in text and "the physics process" not in err and "stopping after" in out, text



def _forkservers_of(pid: int) -> list[int]:
    """The multiprocessing forkservers that are children of process ``pid``."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmd = (d / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == pid and b"forkserver" in cmd:
            found.append(int(d.name))
    return found


def _blocks_sigterm(pid: int) -> bool:
    status = Path(f"/proc/{pid}/status").read_text()
    blocked = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigBlk:")), 16)
    ignored = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigIgn:")), 16)
    bit = 1 << (signal.SIGTERM - 1)
    return bool((blocked | ignored) & bit)


def test_a_forkserver_started_again_after_a_restart_is_deaf_to_sigterm_too(paths_dir):
    """A restart runs on the watcher thread; the forkserver it starts again (the first one
    died) must keep SIGTERM out as the first one does, or the group's SIGTERM restarts the
    physics during shutdown again."""
    proc = _serve_in_its_own_group(paths_dir)
    lines: list[str] = []
    try:
        assert _read_until(proc, r"physics in process (\d+)", lines) is not None, "".join(lines)
        first = _forkservers_of(proc.pid)
        assert len(first) == 1 and _blocks_sigterm(first[0])
        os.kill(first[0], signal.SIGKILL)  # its physics process then reads as dead: restarted
        said: list[str] = []  # serve says so on stderr, within seconds
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not any("restarted" in x for x in said):
            if select.select([proc.stderr], [], [], 0.5)[0]:
                said.append(proc.stderr.readline())
        assert any("restarted" in x for x in said), "".join(lines + said)
        deadline = time.monotonic() + 20
        again: list[int] = []
        while time.monotonic() < deadline and not again:
            again = [p for p in _forkservers_of(proc.pid) if p != first[0]]
            time.sleep(0.1)
        assert len(again) == 1 and _blocks_sigterm(again[0])
        os.killpg(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        _kill_group(proc)
    text = "".join(lines + said) + out + err
    assert proc.returncode == 0 and "Traceback" not in err, text
    assert text.count("restarted") == 1, text


# -- shutdown keeps what was recorded ---------------------------------------------------------------
def _record_a_while(lab, seconds: float = 0.3) -> None:
    lab.runner.start_recording()
    wait_until(lambda: lab.runner.snapshot.recording, 5.0, what="recording")
    t0 = lab.runner.snapshot.t
    wait_until(lambda: lab.runner.snapshot.t > t0 + seconds, 10.0, what="some recorded time")


def test_shutdown_saves_the_recording_in_progress(make_lab, paths_dir):
    from pter_lab.scenario import Scenario

    lab = make_lab(law="manual")
    _record_a_while(lab)
    lines = lab.save_unsaved_recordings()
    files = sorted((paths_dir.parent / "recordings").glob("*.yaml"))
    assert len(files) == 1 and len(lines) == 1 and str(files[0]) in lines[0]
    sc = Scenario.from_yaml(files[0])
    assert sc.controller.law == "manual" and sc.duration >= 0.3 and len(sc.script.targets) >= 15
    assert lab.save_unsaved_recordings() == []  # nothing left to save


def test_shutdown_saves_elsewhere_when_the_recordings_folder_cannot_be_written(make_lab, paths_dir, tmp_path,
                                                                               monkeypatch):  # fmt: skip
    import tempfile

    from pter_lab.scenario import Scenario

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    lab = make_lab(law="manual")
    (paths_dir.parent / "recordings").write_text("a file where the recordings folder should be")
    _record_a_while(lab)
    lines = lab.save_unsaved_recordings()
    files = sorted((tmp_path / "tmp" / "pter-lab-recordings").glob("*.yaml"))
    assert len(files) == 1, lines
    assert any("not writable" in line for line in lines) and any(str(files[0]) in line for line in lines)
    assert Scenario.from_yaml(files[0]).controller.law == "manual"


def test_shutdown_keeps_a_recording_whose_typed_name_the_files_refuse(make_lab, paths_dir):
    """A name the path rules refuse (`-x`: a formula to a spreadsheet; only a Hangul filler:
    blank) would leave the drag unsaved at shutdown: it is saved under the default name."""
    from pter_lab.scenario import Scenario

    lab = make_lab(law="manual")
    lab.panel.rec_name.value = "\u3164"
    _record_a_while(lab)
    lines = lab.save_unsaved_recordings()
    files = sorted((paths_dir.parent / "recordings").glob("*.yaml"))
    assert len(files) == 1 and any("was refused" in line and "saved as 'live drag'" in line for line in lines), lines
    assert Scenario.from_yaml(files[0]).name == "live drag"
