"""The lab's panels in a real headless Chromium (no mocks): readable charts (§3), sharing the
hand and keeping the tuning (§4), the replay player (§5).

Values a browser would send (a slider moved to a number) go through viser's own message
dispatch (:func:`tests.ui_helpers.dispatch`); clicks and drags are real page events. The
charts are read back from the page through viser's uPlot testpoints
(``window.__viserTestpoints.uplots``). Skipped without /usr/bin/chromium unless
PTER_LAB_REQUIRE_BROWSER=1.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import pytest

from tests.ui_helpers import (
    dispatch,
    text_input,
    to_page,
    wait_until,
)

REPO = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.browser


def set_value(lab, handle, value, client) -> None:
    """What a browser sends when the user moves ``handle`` (a slider, a dropdown) to ``value``."""
    from viser import _messages

    dispatch(lab, _messages.GuiUpdateMessage(handle._impl.uuid, {"value": value}), client)


CHARTS_JS = """() => {
  const reg = (window.__viserTestpoints || {}).uplots || {};
  return Object.values(reg).map(({chart, createCount}) => ({
    title: chart.root.querySelector('.u-title') ? chart.root.querySelector('.u-title').textContent : '',
    xlabel: chart.axes[0].label, ylabel: chart.axes[1].label,
    xmin: chart.scales.x.min, xmax: chart.scales.x.max, ymin: chart.scales.y.min, ymax: chart.scales.y.max,
    ticks: Array.from(chart.root.querySelectorAll('.u-axis')).map(a => a.textContent),
    n: chart.data[0].length,
    finite: chart.data.slice(1).map(s => Array.from(s).filter(v => v !== null && Number.isFinite(v)).length),
    visible: chart.root.offsetParent !== null, createCount,
  }));
}"""


def charts(page) -> list[dict]:
    return page.evaluate(CHARTS_JS)


def handle_xy(lab) -> tuple[float, float]:
    snap = lab.runner.snapshot
    return snap.session.device.handle(*snap.frame.state.theta)


# -- §3 charts ------------------------------------------------------------------------------------------
def test_charts_have_labelled_axes_sane_ranges_and_survive_cycling_through_every_law(make_lab, page_on, tmp_path):
    from pter_lab.control import LAWS
    from pter_lab.ui.panels import STATUS_LINES

    lab = make_lab(law="impedance")
    page, client = page_on(lab)
    # empty charts: labelled axes, x = the last 30 s, y a small range around 0 (not 0…100)
    got = wait_until(lambda: [c for c in charts(page) if c["visible"]] if len(charts(page)) >= 3 else None, 15.0,
                     what="the charts in the page")  # fmt: skip
    shown = [c for c in got if c["visible"]]
    assert {c["ylabel"] for c in shown} == {"power (W)", "energy (J)", "path error (mm)"}
    assert all(c["xlabel"] == "time relative to now (s)" for c in shown)
    for c in shown:
        assert (c["xmin"], c["xmax"]) == (-30, 0)
        assert c["ymax"] - c["ymin"] < 50  # uPlot's empty default is 0…100
        for text in c["ticks"]:
            assert not re.search(r"(^|[^0-9.])[-−]0(\.0+)?($|[^0-9.])", text), text  # no "−0"
    heights = set()
    lines = set()
    lab.runner.set_target((0.14, 0.33))  # load: the hand pulls throughout
    for law in [*LAWS, "impedance"]:
        page.get_by_label("Law", exact=True).click()
        page.get_by_role("option", name=law, exact=True).click()
        wait_until(lambda law=law: lab.runner.snapshot.session.law.name == law, 10.0, what=f"law {law}")
        wait_until(lambda law=law: f"law **{law}**" in lab.panel.status.content, 5.0, what="the status")
        lines.add(lab.panel.status.content.count("  \n") + 1)
        heights.add(round(page.get_by_text(re.compile(r"^(running|paused)")).first.bounding_box()["height"]))
    assert lines == {STATUS_LINES}
    # then a reset (time jumps back to 0: the charts restart) and a session swap
    page.get_by_role("button", name="Reset", exact=True).click()
    wait_until(lambda: lab.runner.snapshot.t < 1.0, 10.0, what="the reset")
    page.get_by_role("button", name="Back to live hand").click()
    lab.runner.set_target((0.14, 0.33))
    # after all that under load: x still ends at now, every series drawn
    wait_until(lambda: lab.runner.snapshot.t > 1.5, 20.0, what="time to go on")
    def all_drawn():
        got = [c for c in charts(page) if c["visible"]]
        return got if all(c["n"] >= 10 and max(c["finite"]) >= 10 for c in got) else None

    got = wait_until(all_drawn, 20.0, what="every chart drawn with 10 samples or more")
    for c in got:
        assert (c["xmin"], c["xmax"]) == (-30, 0), c
    # legend values are on the page without hovering
    page.get_by_text(re.compile(r"brake 1\s+[−0-9.]+(e[−+-]?\d+)? W")).first.wait_for(timeout=5_000)
    page.get_by_text(re.compile(r"human in\s+[−0-9.]")).first.wait_for(timeout=5_000)
    page.screenshot(path=str(tmp_path / "charts_after_all_laws.png"))


def test_energy_detail_on_demand_and_motor_work_for_the_active_twin(make_lab, page_on, tmp_path):
    lab = make_lab(law="active")
    page, client = page_on(lab)
    lab.runner.set_target((0.12, 0.36))
    page.get_by_text(re.compile(r"motor in\s+[−0-9.]")).first.wait_for(timeout=10_000)
    page.get_by_text("stopping", exact=False).first.wait_for(timeout=5_000)  # explained under the chart
    n_visible = len([c for c in charts(page) if c["visible"]])
    page.get_by_label("Per-actuator energy detail").check()
    wait_until(lambda: len([c for c in charts(page) if c["visible"]]) == n_visible + 1, 10.0, what="the detail chart")
    page.get_by_text(re.compile(r"clutch direct slip\s+[−0-9.]")).first.wait_for(timeout=5_000)
    page.screenshot(path=str(tmp_path / "energy_detail.png"))


# -- §4 sharing the hand, tuning, sliders, uploads --------------------------------------------------------
def test_two_browsers_are_told_who_holds_the_hand_and_can_take_it_back(make_lab, page_on, tmp_path):
    from pter_lab.ui.hand import GIZMO_SCALE

    lab = make_lab(law="free")
    page_a, a = page_on(lab)
    page_b, b = page_on(lab, known={a.client_id})
    page_a.get_by_text("the hand is free").first.wait_for(timeout=10_000)
    # A drags its gizmo and keeps the button down
    x0, y0 = handle_xy(lab)
    d = 0.28 * GIZMO_SCALE
    page_a.mouse.move(*to_page(page_a, a.camera, (x0 + d, y0 + d, 0.01)))
    page_a.mouse.down()
    page_a.mouse.move(*to_page(page_a, a.camera, (x0 + d + 0.06, y0 + d - 0.03, 0.01)), steps=4)
    wait_until(lambda: lab.hand.holder == a.client_id, 5.0, what="A to hold the hand")
    page_a.get_by_text("you hold the hand").first.wait_for(timeout=5_000)
    page_b.get_by_text("another browser holds the hand").first.wait_for(timeout=5_000)
    assert not page_b.get_by_text(re.compile(r"browser \d+")).count()
    # B takes it back with the button: A is told, and A's gizmo snaps back to the handle
    page_b.get_by_role("button", name="Take the hand").click()
    wait_until(lambda: lab.hand.holder == b.client_id, 5.0, what="B to hold the hand")
    page_b.get_by_text("you hold the hand").first.wait_for(timeout=5_000)
    page_a.get_by_text("another browser holds the hand").first.wait_for(timeout=5_000)
    giz = lab.hand._clients[a.client_id].gizmo
    wait_until(lambda: math.dist(tuple(giz.position[:2]), handle_xy(lab)) < 0.005, 5.0, what="A's gizmo on the handle")
    page_a.mouse.move(*to_page(page_a, a.camera, (x0 + d + 0.09, y0 + d, 0.01)), steps=2)  # A's stale drag
    assert lab.hand.holder == b.client_id
    page_a.mouse.up()
    assert lab.hand.holder == b.client_id
    page_a.screenshot(path=str(tmp_path / "loser.png"))
    page_b.screenshot(path=str(tmp_path / "holder.png"))


def test_law_tuning_survives_a_switch_and_defaults_restore_it(make_lab, page_on):
    lab = make_lab(law="impedance")
    page, client = page_on(lab)
    stiff = lab.panel.param_handles["stiffness"]
    set_value(lab, stiff, 12000.0, client)
    wait_until(lambda: lab.runner.snapshot.session.law.p["stiffness"] == 12000.0, 5.0, what="stiffness 12000")
    for law in ("damping", "impedance"):
        page.get_by_label("Law", exact=True).click()
        page.get_by_role("option", name=law, exact=True).click()
        wait_until(lambda law=law: lab.runner.snapshot.session.law.name == law, 10.0, what=f"law {law}")
    assert lab.runner.snapshot.session.law.p["stiffness"] == 12000.0
    from pter_lab.ui.panels import param_label

    label = param_label("impedance", "stiffness", "N/m")
    wait_until(lambda: text_input(page, label).input_value() in ("12000", "12000.0"), 5.0, what="the slider")
    page.get_by_role("button", name="Defaults").click()
    wait_until(lambda: lab.runner.snapshot.session.law.p["stiffness"] == 3000.0, 5.0, what="the default stiffness")
    wait_until(lambda: text_input(page, label).input_value() in ("3000", "3000.0"), 5.0, what="the slider")


def test_predictive_plans_every_two_steps_in_the_lab_and_says_so(make_lab, page_on):
    from pter_lab.ui.panels import param_label

    lab = make_lab(law="impedance")
    page, client = page_on(lab)
    page.get_by_label("Law", exact=True).click()
    page.get_by_role("option", name="predictive", exact=True).click()
    wait_until(lambda: lab.runner.snapshot.session.law.name == "predictive", 10.0, what="law predictive")
    assert lab.runner.snapshot.session.law.p["plan_every"] == 2.0
    label = param_label("predictive", "plan_every", "steps")
    wait_until(lambda: text_input(page, label).input_value() in ("2", "2.0"), 5.0, what="the plan-every slider")
    assert "plans every 2 steps" in lab.panel.law_doc.content
    set_value(lab, lab.panel.param_handles["plan_every"], 1.0, client)  # the headless law, on request
    wait_until(lambda: lab.runner.snapshot.session.law.p["plan_every"] == 1.0, 5.0, what="plan_every 1")
    page.get_by_role("button", name="Defaults").click()
    wait_until(lambda: lab.runner.snapshot.session.law.p["plan_every"] == 2.0, 5.0, what="the lab's default")


def test_manual_sliders_end_at_the_actuators_capacity_and_labels_are_words(make_lab, page_on):
    from pter_lab.ui.panels import param_label

    lab = make_lab(law="manual")
    page, client = page_on(lab)
    caps = [a.max_torque for a in lab.runner.snapshot.session.device.actuators]
    for name, cap in zip(("brake1", "brake2", "clutch_direct", "clutch_inverting"), caps, strict=True):
        h = lab.panel.param_handles[name]
        assert h.max == cap
        page.get_by_text(param_label("manual", name, "N·m")).first.wait_for(timeout=5_000)
    set_value(lab, lab.panel.param_handles["brake1"], 50.0, client)  # beyond the slider: refused, not used
    wait_until(lambda: lab.panel.param_handles["brake1"].value == 0.0, 5.0, what="the slider put back")
    page.get_by_label("Law", exact=True).click()
    page.get_by_role("option", name="force", exact=True).click()
    page.get_by_text(param_label("force", "speed", "m/s")).first.wait_for(timeout=10_000)
    page.get_by_text(param_label("force", "tangent_accommodation", "m/(N·s)")).first.wait_for(timeout=5_000)


def test_a_rejected_upload_shows_one_message(make_lab, page_on, tmp_path):
    lab = make_lab(law="free")
    page, _ = page_on(lab)
    bad = b"version: 1\nname: nonsense\nshape: blob\n"
    page.locator("input[type=file]").first.set_input_files(
        files=[{"name": "bad_path.yaml", "mimeType": "application/x-yaml", "buffer": bad}]
    )
    page.get_by_text("Upload rejected").first.wait_for(timeout=10_000)
    wait_until(lambda: page.get_by_text("File uploaded successfully").count() == 0, 5.0,
               what="viser's success notice to go")  # fmt: skip
    page.wait_for_timeout(500)
    assert page.get_by_text("File uploaded successfully").count() == 0
    assert page.get_by_text("Upload rejected").count() == 1
    page.screenshot(path=str(tmp_path / "one_message.png"))


# -- §5 replay ------------------------------------------------------------------------------------------------
def _trace(tmp_path: Path, seconds: float = 1.0) -> Path:
    from pter_lab.cli import main

    text = (REPO / "scenarios" / "guided_base_arc.yaml").read_text()
    text = text.replace("duration: 8.0", f"duration: {seconds}").replace("path: ../paths/", f"path: {REPO}/paths/")
    sc = tmp_path / "short.yaml"
    sc.write_text(text)
    out = tmp_path / "run.csv"
    assert main(["run", str(sc), "--trace", str(out)]) == 0
    return out


def test_scrubbing_a_replay_moves_the_handle_to_the_recorded_position(make_lab, page_on, tmp_path):
    trace = _trace(tmp_path)
    with open(trace, newline="") as fh:
        rows = list(csv.DictReader(fh))
    lab = make_lab(law="free", replay=str(trace))
    page, client = page_on(lab)
    page.get_by_text("replaying").first.wait_for(timeout=10_000)
    assert lab.runner.snapshot.paused  # the live session waits
    for t in (0.25, 0.7311, 0.1):
        set_value(lab, lab.replay.slider, t, client)
        i = max(j for j, r in enumerate(rows) if float(r["t"]) <= t + 1e-12)
        want = (float(rows[i]["x"]), float(rows[i]["y"]))
        wait_until(lambda want=want: math.dist(tuple(lab.scene.handle.position[:2]), want) < 1e-6, 5.0,
                   what=f"the handle at the row of t = {t}")  # fmt: skip
        # the hand's target (the trace's hand_x, hand_y) is drawn with its spring to the handle
        hand = (float(rows[i]["hand_x"]), float(rows[i]["hand_y"]))
        wait_until(lambda hand=hand: lab.scene.target.visible and lab.scene.spring.visible
                   and math.dist(tuple(lab.scene.target.position[:2]), hand) < 1e-6, 5.0,
                   what=f"the hand target at the row of t = {t}")  # fmt: skip
        page.get_by_text(re.compile(rf"t = {float(rows[i]['t']):.3f} s of")).first.wait_for(timeout=15_000)
        caps = tuple(float(rows[i][f"cap_{a}"]) for a in ("brake1", "brake2", "clutch_direct", "clutch_inverting"))
        if lab.scene.show_forces:  # the achievable-force set is drawn from the row's capacities
            wait_until(lambda caps=caps: lab.scene.drawn_from and lab.scene.drawn_from[2] == caps, 5.0,
                       what="the force set of the row")  # fmt: skip
    # the charts follow: their last point is the slider's time (x = 0 is "now" = the slider)
    wait_until(lambda: any(c["visible"] and c["n"] > 50 for c in charts(page)), 5.0, what="replay charts")
    # play, pause, step
    page.get_by_role("button", name="Play replay").click()
    wait_until(lambda: lab.replay.t > 0.3, 5.0, what="the replay to play")
    page.get_by_role("button", name="Pause replay").click()
    wait_until(lambda: not lab.replay.playing, 5.0, what="the replay to pause")
    t_paused = lab.replay.t
    page.get_by_role("button", name="Step forward").click()
    wait_until(lambda: abs(lab.replay.t - min(t_paused + 0.02, lab.replay.replay.duration)) < 1e-9, 5.0,
               what="one step of 20 ms")  # fmt: skip
    page.screenshot(path=str(tmp_path / "replay.png"))
    page.get_by_role("button", name="Close replay").click()
    wait_until(lambda: not lab.replay.active, 5.0, what="back to live")


def test_a_non_finite_slider_time_is_refused(make_lab, page_on, tmp_path):
    trace = _trace(tmp_path, 0.3)
    lab = make_lab(law="free", replay=str(trace))
    page, client = page_on(lab)
    set_value(lab, lab.replay.slider, 0.2, client)
    wait_until(lambda: abs(lab.replay.t - 0.2) < 1e-12, 5.0, what="t = 0.2")
    set_value(lab, lab.replay.slider, float("nan"), client)
    set_value(lab, lab.replay.slider, 1e308, client)  # clamped to the end
    wait_until(lambda: lab.replay.t == lab.replay.replay.duration, 5.0, what="clamped to the end")
    assert lab.runner.alive and not lab.runner.errors


def test_a_value_the_server_sets_quietly_does_not_rebuild_the_law(make_lab):
    """The panel shows the session's law and translator by setting its own dropdowns quietly;
    their callbacks run later on viser's event loop, and must still know the set was quiet (a
    stale rebuild from the sliders undid a law the panel had just applied). A plain set from
    the server still acts, as a page's change would."""
    import asyncio

    lab = make_lab(law="impedance")
    panel, r = lab.panel, lab.runner

    def drained() -> None:  # every callback scheduled so far has run (the loop is FIFO)
        async def noop() -> None:
            return None

        asyncio.run_coroutine_threadsafe(noop(), lab.server.gui._event_loop).result(timeout=5.0)

    assert panel._apply_law(None, "impedance", {"stiffness": 12000.0})  # sliders not rebuilt
    panel._set_quietly(panel.translator, "naive")
    panel._set_quietly(panel.law, "damping")
    drained()
    law = r.snapshot.session.law if r.snapshot is not None else r.session.law
    assert (r.session.law.name, r.session.law.p["stiffness"]) == ("impedance", 12000.0)
    assert law.name == "impedance"
    assert (panel._quiet_sets[id(panel.translator)], panel._quiet_sets[id(panel.law)]) == (0, 0)
    panel._set_quietly(panel.translator, "naive")  # unchanged: no callback, nothing left counted
    assert panel._quiet_sets[id(panel.translator)] == 0
    panel._set_quietly(panel.law, "impedance")
    panel.translator.value = "geometric"  # not quiet: the law is rebuilt with it
    drained()
    wait_until(lambda: getattr(r.session.law.translator, "name", None) == "geometric", 5.0,
               what="the translator to change")  # fmt: skip
    assert r.session.law.name == "impedance"
