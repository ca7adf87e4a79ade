"""Pure readouts of the browser lab: chart axes and tick labels, legend values, the status
block's fixed line count, parameter labels and slider ranges, and the replay loader (against
the trace `pter-lab run --trace` writes)."""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.cli import main
from pter_lab.control import LAWS, make_law
from pter_lab.errors import InputError
from pter_lab.paths import load_path
from pter_lab.physics.device import Device
from pter_lab.replay import load_replay
from pter_lab.session import TRACE_COLUMNS, Session
from pter_lab.ui.panels import STATUS_LINES, hand_text, param_maximum, status_lines
from pter_lab.ui.panels import param_label as _label
from pter_lab.ui.plots import MINUS, axis_fits, energy_row, nice_axis, tick_label, value_text
from pter_lab.ui.realtime import RealtimeRunner

REPO = Path(__file__).resolve().parent.parent

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


# -- axes --------------------------------------------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(finite, finite, st.sampled_from([0.01, 0.1, 1.0]))
def test_nice_axis_holds_the_data_and_zero_with_readable_distinct_ticks(a, b, min_span):
    lo, hi = min(a, b), max(a, b)
    ax = nice_axis(lo, hi, min_span)
    tol = 1e-9 * ax.step  # round-off past a tick is drawn at the edge
    assert ax.lo <= min(lo, 0.0) + tol and ax.hi >= max(hi, 0.0) - tol
    assert ax.hi - ax.lo >= min_span
    # the ticks: multiples of a 1/2/5 step, inside the range, the top one below the top edge
    m = ax.step / 10.0 ** math.floor(math.log10(ax.step) + 1e-9)
    assert min(abs(m - k) for k in (1.0, 2.0, 5.0)) < 1e-9
    assert ax.splits[0] >= ax.lo and ax.splits[-1] < ax.hi
    assert ax.hi - ax.splits[-1] == pytest.approx(0.2 * ax.step)
    assert 2 <= len(ax.splits) <= 12
    # labels: distinct, never "−0", parse back to the split within rounding
    assert len(set(ax.labels)) == len(ax.labels)
    for s, text in zip(ax.splits, ax.labels, strict=True):
        assert not re.fullmatch(f"{MINUS}0(\\.0*)?", text) and "-" not in text
        assert float(text.replace(MINUS, "-")) == pytest.approx(s, abs=1e-9 * max(1.0, abs(s)))
    assert axis_fits(ax, lo, hi, min_span)


def test_an_empty_chart_gets_a_small_range_around_zero_not_0_to_100():
    ax = nice_axis(math.nan, math.nan, 0.1)
    assert ax.lo < 0.0 < ax.hi and ax.hi - ax.lo < 0.2
    assert "0" in ax.labels


def test_tick_labels_of_tiny_negative_values_are_zero_not_minus_zero():
    assert tick_label(-1e-17, 0.001) == "0"
    assert tick_label(-0.0, 1.0) == "0"
    assert tick_label(-0.002, 0.001) == f"{MINUS}0.002"
    assert tick_label(30.0, 10.0) == "30"


def test_axis_is_kept_while_the_data_fills_it_and_replaced_when_it_leaves_or_shrinks():
    ax = nice_axis(-4.0, 0.0, 0.1)
    assert axis_fits(ax, -3.0, 0.0, 0.1)
    assert not axis_fits(ax, -9.0, 0.0, 0.1)  # left the range
    assert not axis_fits(ax, -0.2, 0.0, 0.1)  # fills under a third of it


def test_legend_values_use_a_real_minus_and_say_when_unknown():
    assert value_text(-0.1234, "W") == f"{MINUS}0.123 W"
    assert value_text(float("nan"), "W") == "—"
    assert value_text(-1e-15, "J") == "0 J"


# -- energy groups ------------------------------------------------------------------------------------
def test_energy_groups_add_up_to_the_ledger_and_close_the_books():
    dev = Device.default()
    path = load_path(REPO / "paths" / "base_arc.yaml")
    s = Session(dev, path, make_law("impedance", dev, path, None, "cone", 0.001))
    s.set_live_target((0.12, 0.36))
    for _ in range(400):
        s.step()
    led = s.ledger
    human, motor, kinetic, dissipated, transfer, *detail = energy_row(led)
    assert dissipated == pytest.approx(sum(detail[:6]))  # 4 slips + stopping + joint stops
    assert transfer == pytest.approx(detail[6] + detail[7])
    assert dissipated <= 0.0 and motor == 0.0
    # ΔKE = every booked work + the integrator's residual (transfer is internal: not a work)
    assert kinetic - led.kinetic_initial == pytest.approx(human + motor + dissipated + led.residual, abs=1e-9)


# -- status block ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("law", list(LAWS))
def test_status_block_has_the_same_line_count_for_every_law(law):
    dev = Device.default()
    path = load_path(REPO / "paths" / "base_arc.yaml")
    s = Session(dev, path, make_law(law, dev, path, None, "cone", 0.001))
    r = RealtimeRunner(s)
    shapes = [status_lines(r.snapshot, holder=None, mode="live hand")]
    s.set_live_target((0.1, 0.38))
    for _ in range(50):
        s.step()
    shapes.append(status_lines(r._make_snapshot(), holder=3, mode="live hand", errors=[ValueError("x")]))
    assert [len(x) for x in shapes] == [STATUS_LINES, STATUS_LINES]
    assert all(line.strip() for x in shapes for line in x)  # no empty line padding
    # before the first step nothing is known of the law's torque: said so, not "sets capacities"
    assert "τ desired: — (no step yet)" in shapes[0]
    if law in ("impedance", "force", "velocity_field"):  # laws that ask for a torque
        assert not any("sets capacities" in line for line in shapes[1])


def test_hand_text_tells_holder_loser_and_nobody():
    assert "you hold" in hand_text(4, 4)
    assert "another browser holds" in hand_text(4, 5)
    assert "free" in hand_text(4, None)
    assert not any(ch.isdigit() for ch in hand_text(4, 5))  # no browser ids
    assert "free" not in hand_text(4, None, scripted=True) and "script drives" in hand_text(4, 5, scripted=True)


# -- parameters --------------------------------------------------------------------------------------------
def test_parameter_labels_are_words_with_units_and_sentinels():
    def param_label(*a):  # what it says (it joins the unit to its word and the slash to the next)
        return _label(*a).replace("\u00a0", " ").replace("\u2060", "")

    assert param_label("force", "tangent_accommodation", "m/(N·s)") == "tangent accommodation (m/(N·s))"
    assert param_label("force", "speed", "m/s") == "speed (m/s)"  # (−1, the path's speed: its own checkbox)
    assert param_label("manual", "brake1", "N·m") == "brake 1 capacity (N·m)"
    assert param_label("manual", "estimator", "choice") == "estimator (0 = filter, 1 = Kalman)"
    for name, cls in LAWS.items():
        for q in cls.params:
            label = _label(name, q.name, q.unit)
            assert "_" not in label and "/ " not in label and not re.search("/[^\u2060]", label)


def test_manual_sliders_end_at_each_actuators_saturation():
    dev = Device.default()
    names = [q.name for q in LAWS["manual"].params][:4]  # the four capacity commands
    tops = [param_maximum("manual", n, 100.0, dev) for n in names]
    assert tops == [a.max_torque for a in dev.actuators]
    assert param_maximum("impedance", "stiffness", 20000.0, dev) == 20000.0


# -- replay loader -------------------------------------------------------------------------------------------
def _trace(tmp_path: Path) -> tuple[Path, Path]:
    sc = REPO / "scenarios" / "guided_base_arc.yaml"
    text = sc.read_text().replace("duration: 8.0", "duration: 0.5")
    short = tmp_path / "short.yaml"
    short.write_text(text.replace("path: ../paths/", f"path: {REPO}/paths/"))
    out = tmp_path / "t.csv"
    assert main(["run", str(short), "--trace", str(out)]) == 0
    return short, out


def test_replay_of_a_trace_gives_back_its_rows_and_picks_the_row_at_a_time(tmp_path):
    short, out = _trace(tmp_path)
    rep = load_replay(out)
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rep.n == len(rows) == 500 and rep.kind == "trace"
    for k in (0, 137, 499):
        for c in TRACE_COLUMNS:
            assert rep.columns[c][k] == float(rows[k][c])
    # the row at time t is the last at or before it
    for t in (0.0, 0.0995, 0.1, 0.2503, 0.5, 7.0):
        i = rep.index_at(t)
        ts = [float(r["t"]) for r in rows]
        expect = max([j for j, v in enumerate(ts) if v <= t + 1e-12], default=0)
        assert i == expect
    assert np.isnan(rep.columns["stopping"]).all()  # a trace does not hold it: not drawn


def test_replay_of_a_scenario_is_its_trace(tmp_path):
    short, out = _trace(tmp_path)
    a, b = load_replay(out), load_replay(short)
    assert b.kind == "scenario" and b.n == a.n
    for c in TRACE_COLUMNS:
        np.testing.assert_array_equal(np.nan_to_num(a.columns[c], nan=-7.0), np.nan_to_num(b.columns[c], nan=-7.0))
    assert np.isfinite(b.columns["stopping"]).all()


def test_the_kept_replay_run_is_keyed_by_the_start_pose_to_the_last_bit():
    """The scenario's fields write the start in degrees, where two angles one ulp apart can be
    one number: the key holds the pose itself."""
    from dataclasses import replace

    from pter_lab.replay import run_key
    from pter_lab.scenario import Scenario, Start

    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_base_arc.yaml")
    th1, th2 = sc.start.theta
    moved = replace(sc, start=Start((math.nextafter(th1, 1.0), th2), sc.start.omega))
    assert run_key(moved) != run_key(sc) and run_key(replace(sc)) == run_key(sc)


def test_a_scenario_loaded_again_for_replay_is_not_run_again_unless_what_it_runs_changed(tmp_path):
    """Replay selected scenario ran the file headless on every press (a six-minute recording:
    ~25 s each time). The last run is kept, keyed by what the run depends on: the same file
    gives the same replay at once; a changed scenario, a changed path file (the scenario
    unchanged) or another file runs again, and gives that run's rows."""
    path = tmp_path / "arc.yaml"
    path.write_text((REPO / "paths" / "base_arc.yaml").read_text())
    text = (REPO / "scenarios" / "guided_base_arc.yaml").read_text().replace("duration: 8.0", "duration: 0.3")
    sc = tmp_path / "short.yaml"
    sc.write_text(text.replace("path: ../paths/base_arc.yaml", f"path: {path}"))
    a = load_replay(sc)
    assert load_replay(sc) is a and a.n == 300
    with pytest.raises(ValueError, match="read-only"):  # shared with the next load: nobody may change it
        a.columns["x"][0] = 1.0
    sc.write_text(sc.read_text().replace("duration: 0.3", "duration: 0.2"))
    b = load_replay(sc)
    assert b is not a and b.n == 200
    arc = load_path(path)
    moved = {**arc.to_dict(), "center": [arc.to_dict()["center"][0] + 0.01, arc.to_dict()["center"][1]]}
    import yaml

    path.write_text(yaml.safe_dump(moved))
    c = load_replay(sc)
    assert c is not b and c.n == 200
    assert not np.array_equal(c.columns["path_error"], b.columns["path_error"])  # the moved path's run
    other = tmp_path / "copy.yaml"
    other.write_text(sc.read_text())
    d = load_replay(other)
    assert d is not c and d.source == str(other)
    np.testing.assert_array_equal(d.columns["x"], c.columns["x"])


@pytest.mark.parametrize(
    ("text", "field", "found"),
    [
        ("", "header", "empty file"),
        ("t,x\n0.1,0.2\n", "header", "no column theta1"),
        (",".join(TRACE_COLUMNS) + "\n" + ",".join(["0.1"] * 23) + ",abc\n", "line 2, column path_error", "'abc'"),
        (",".join(TRACE_COLUMNS) + "\n" + ",".join(["0.1"] * 2 + ["inf"] + ["0"] * 21) + "\n", "column theta2", "inf"),
        (",".join(TRACE_COLUMNS) + "\n" + "\n".join(",".join([t] + ["0"] * 23) for t in ("0.2", "0.1")) + "\n",
         "line 3, column t", "0.1 after 0.2"),
        (",".join(TRACE_COLUMNS) + "\n", "", "no rows"),
        # absurd numbers never reach the slider or the scene
        (",".join(TRACE_COLUMNS) + "\n" + ",".join(["0", "1e300"] + ["0"] * 22) + "\n", "column theta1", "1e300"),
        (",".join(TRACE_COLUMNS) + "\n" + ",".join(["1e300"] + ["0"] * 23) + "\n", "line 2, column t", "1e300"),
        (",".join(TRACE_COLUMNS) + "\n" + "\n".join(",".join([t] + ["0"] * 23) for t in ("0", "1e3")) + "\n",
         "line 3, column t", "a step of 1000"),
        (",".join(TRACE_COLUMNS) + "\n" + ",".join(["0"] * 5 + ["11"] + ["0"] * 18) + "\n", "column x", "11"),
        (",".join(TRACE_COLUMNS) + "\n" + ",".join(["0"] * 21 + ["-2e9", "0", "0"]) + "\n", "column kinetic", "-2e9"),
        (",".join(TRACE_COLUMNS) + "\n" + "," * 200_000 + "\n", "line 2", "a line of more than"),
        (",".join(TRACE_COLUMNS) + "\n" + ",".join(["0"] * 24) + "\n0,\xe9\n", "line 3, byte 3", "not UTF-8"),
        # found by an attacker pass: accepted before
        (",".join(TRACE_COLUMNS + ("x",)) + "\n" + ",".join(["0"] * 25) + "\n", "header", "the column 'x' twice"),
        (",".join(TRACE_COLUMNS) + "\n" + ",".join(["0"] * 25) + "\n", "line 2", "25 cells"),
        (",".join(TRACE_COLUMNS) + "\n" + ",".join(["0"] * 9 + ["-5"] + ["0"] * 14) + "\n", "column cap_brake1", "-5"),
        (",".join(TRACE_COLUMNS) + "\n" + ",".join(["0"] * 23 + ["-1"]) + "\n", "column path_error", "-1"),
        (",".join(TRACE_COLUMNS) + "\n" + ",".join(["0"] * 5 + ["1_0"] + ["0"] * 18) + "\n", "column x", "'1_0'"),
    ],
)
def test_bad_traces_are_refused_with_file_field_and_value(tmp_path, text, field, found):
    f = tmp_path / "bad.csv"
    f.write_bytes(text.encode("latin-1" if "\xe9" in text else "utf-8"))
    with pytest.raises(InputError) as info:
        load_replay(f)
    err = info.value
    assert err.source == str(f) and field in err.field and found in err.found


def test_a_trace_saved_with_a_bom_reads_as_without(tmp_path):
    _, out = _trace(tmp_path)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + out.read_bytes().replace(b"\n", b"\r\n"))  # and Windows line ends
    a, b = load_replay(out), load_replay(bom)
    for c in TRACE_COLUMNS:
        np.testing.assert_array_equal(a.columns[c], b.columns[c])


def test_replay_file_must_be_a_trace_or_a_scenario(tmp_path):
    f = tmp_path / "x.txt"
    f.write_text("hello")
    with pytest.raises(InputError, match="--replay"):
        load_replay(f)
    with pytest.raises(InputError, match="--replay"):
        load_replay(tmp_path / "missing.csv")


def test_replay_charts_show_the_whole_run_up_to_30_s():
    from pter_lab.ui.plots import WINDOW_S, Plots

    assert Plots.window_for(1.0) == 1.0 and Plots.window_for(0.3) == 0.5
    assert Plots.window_for(8.0) == 10.0 and Plots.window_for(500.0) == WINDOW_S
    assert Plots.window_for(0.0) == WINDOW_S
    for d in (0.001, 0.37, 3.0, 12.0, 29.0, 31.0):
        assert Plots.window_for(d) >= min(d, WINDOW_S)


def test_serve_replay_of_a_bad_file_exits_2_before_serving(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n0.1,0.2\n")
    assert main(["serve", "--replay", str(bad), "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "no column theta1" in err and "Traceback" not in err


def test_a_replayed_row_gives_back_the_steps_stuck_flags_and_slip_signs(tmp_path):
    from pter_lab.scenario import Scenario
    from pter_lab.ui.replay import recorded_step

    short, out = _trace(tmp_path)
    rep = load_replay(out)
    sc = Scenario.from_yaml(short)
    s = Session.from_scenario(sc)
    agree = 0
    for k in range(rep.n):
        info = s.step().info
        got = recorded_step(rep.columns, k)
        assert got.capacity == tuple(info.capacity) and got.torque == tuple(info.torque)
        assert got.stuck == tuple(info.stuck), (k, got.stuck, info.stuck, info.slip)
        for a, b, stuck in zip(got.slip, info.slip, info.stuck, strict=True):
            assert stuck or np.sign(a) == np.sign(b)
        agree += 1
    assert agree == 500
