"""What a crafted page can send over a real websocket to the lab's viser server, and what the
lab does with it (no browser: :class:`tests.ui_helpers.PageSocket` speaks viser's wire protocol,
and reads back what the server sends that connection and the others).

- a drawn path whose typed name the name rules refuse is said to be refused for its name, and
  at shutdown it is saved under the default name.
"""

from __future__ import annotations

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
