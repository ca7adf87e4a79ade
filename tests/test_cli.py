"""The command line: outputs with the fixed keys and columns, and bad input → exit 2."""

from __future__ import annotations

import csv
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pter_lab.cli import main
from pter_lab.session import HAND_COLUMNS, TRACE_COLUMNS

REPO = Path(__file__).resolve().parent.parent
SCEN = REPO / "scenarios"

METRIC_KEYS = {
    "scenario", "law", "translator", "steps", "sim_time_s", "wall_time_s", "path_error_m", "progress_m",
    "energy_J", "passivity", "torque_tracking", "final",
}  # fmt: skip
ENERGY_KEYS = {"kinetic_initial", "kinetic_final", "human_work", "stopping", "joint_stops", "motor_work", "residual",
               "dissipated", "clutch_transfer", "created_total", "created_max_step",
               "impact_correction"}  # fmt: skip


def short_scenario(tmp_path: Path, body: str = "", **over) -> Path:
    """A valid 0.3 s scenario file in tmp_path; ``body`` replaces keys textually."""
    text = {
        "version": "1",
        "name": "short",
        "device": "default",
        "path": str(REPO / "paths" / "straight_line.yaml"),
        "controller": "{law: impedance, translator: cone}",
        "duration": "0.3",
        "dt": "0.001",
        "sensors": "realistic",
        "seed": "0",
        "start": "{handle: [0.0, 0.35]}",
        "hand": "{targets: [{t: 0.0, at: [0.0, 0.35]}, {t: 0.3, at: [0.03, 0.37]}]}",
    }
    text.update({k: str(v) for k, v in over.items()})
    f = tmp_path / "s.yaml"
    f.write_text("".join(f"{k}: {v}\n" for k, v in text.items() if v != "DROP") + body)
    return f


def test_run_writes_metrics_trace_and_plot(tmp_path, capsys):
    sc = short_scenario(tmp_path)
    out_json, out_csv, out_png = tmp_path / "m.json", tmp_path / "t.csv", tmp_path / "p.png"
    assert main(["run", str(sc), "--json", str(out_json), "--trace", str(out_csv), "--plot", str(out_png)]) == 0
    summary = capsys.readouterr().out
    assert "path error" in summary and "passivity" in summary
    m = json.loads(out_json.read_text())
    assert set(m) == METRIC_KEYS and set(m["energy_J"]) == ENERGY_KEYS
    assert set(m["energy_J"]["dissipated"]) == {"brake1", "brake2", "clutch_direct", "clutch_inverting"}
    assert m["steps"] == 300 and m["sim_time_s"] == pytest.approx(0.3)
    assert m["passivity"]["violations"] == 0
    assert all(v <= 0 for v in m["energy_J"]["dissipated"].values())
    rows = list(csv.reader(out_csv.open()))
    assert tuple(rows[0]) == TRACE_COLUMNS + HAND_COLUMNS and len(rows) == 301
    assert float(rows[-1][0]) == pytest.approx(0.3)
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _trace_columns(file: Path) -> dict[str, list[float]]:
    with file.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: [float(r[k]) for r in rows] for k in rows[0]}


def test_the_trace_names_the_point_the_hand_pulls_toward(tmp_path):
    # a scripted hand: the target keyed in the file, linearly interpolated, at each step's start
    sc = short_scenario(tmp_path)
    out = tmp_path / "t.csv"
    assert main(["run", str(sc), "--trace", str(out)]) == 0
    c = _trace_columns(out)
    for k in (0, 1, 150, 299):
        t = k * 0.001  # the row of step k is written at its end, t = (k + 1)·dt
        assert c["t"][k] == (k + 1) * 0.001  # as counted, not a running sum (which ended 1e-15 off)
        assert c["hand_x"][k] == pytest.approx(0.03 * t / 0.3, abs=1e-12)
        assert c["hand_y"][k] == pytest.approx(0.35 + 0.02 * t / 0.3, abs=1e-12)
    # a script of forces only holds no target: NaN, and the trace still replays, with no hand drawn
    forces = short_scenario(tmp_path, hand="{forces: [{from: 0.0, to: 0.3, constant: [1.0, 0.0]}]}")
    assert main(["run", str(forces), "--trace", str(out)]) == 0
    c = _trace_columns(out)
    assert all(v != v for v in c["hand_x"] + c["hand_y"])
    from pter_lab.replay import load_replay

    rep = load_replay(out)
    assert np.isnan(rep.columns["hand_x"]).all() and rep.n == 300


def test_compares_dissipation_holds_the_stops_loss_and_an_active_laws_summary_says_so(tmp_path, capsys):
    """A drag into the elbow stop: the "dissip. J" column is slip + stopping + stops (the stop's
    loss is nearly all of it); the active twin's passivity line says what its motors did."""
    sc = short_scenario(tmp_path, path=str(REPO / "paths" / "radial_line.yaml"), controller="{law: free}",
                        duration="1.0", sensors="ideal", start="{handle: [0.0, 0.40]}",
                        hand="{stiffness: 400, damping: 6, max_force: 40, targets: [{t: 0.0, at: [0.0, 0.40]}, "
                             "{t: 0.2, at: [0.0, 0.62]}]}")  # fmt: skip
    out = tmp_path / "m.json"
    assert main(["compare", str(sc), "--laws", "free", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    e = json.loads(out.read_text())[0]["energy_J"]
    assert e["joint_stops"] < -1.0  # (the drag hits the stop: the case is what it says)
    total = sum(e["dissipated"].values()) + e["stopping"] + e["joint_stops"]
    row = next(line for line in table.splitlines() if line.startswith("| s "))
    assert f"| {total:.3f} " in row and f"{total - e['joint_stops']:.3f}" not in row, row
    assert main(["run", str(short_scenario(tmp_path)), "--law", "active"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "passivity" in x)
    assert "of the brakes and clutches; an active law: its motors did " in line
    assert main(["run", str(short_scenario(tmp_path))]) == 0
    assert "active law" not in capsys.readouterr().out


def test_a_simulated_persons_trace_holds_the_arm_equilibrium_point(tmp_path):
    # the follower's arm pulls toward x_eq; with no motor noise, no intent and the least arm
    # damping a sampled spring may have (stiffness·dt) its force is the spring's,
    # stiffness·(x_eq − x), but for damping·(v_eq − ẋ): at most 0.3 N·s/m × 0.5 m/s
    user = "{model: follower, seed: 4, params: {noise: 0.0, intent_rate: 0.0, damping: 0.3, stiffness: 300.0}}"
    sc = short_scenario(tmp_path, hand="DROP", user=user)
    out = tmp_path / "t.csv"
    assert main(["run", str(sc), "--trace", str(out)]) == 0
    c = _trace_columns(out)
    x = [0.0] + c["x"]  # the handle at each step's start: the start pose, then the rows before
    y = [0.0] + c["y"]
    for k in (50, 150, 299):
        assert math.isfinite(c["hand_x"][k]) and math.isfinite(c["hand_y"][k])
        assert c["fx"][k] == pytest.approx(300.0 * (c["hand_x"][k] - x[k]), abs=0.15)
        assert c["fy"][k] == pytest.approx(300.0 * (c["hand_y"][k] - y[k]), abs=0.15)


def test_law_and_translator_override(tmp_path):
    sc = short_scenario(tmp_path)
    out = tmp_path / "m.json"
    assert main(["run", str(sc), "--law", "free", "--json", str(out)]) == 0
    m = json.loads(out.read_text())
    assert m["law"] == "free" and m["translator"] is None and m["torque_tracking"] is None
    assert main(["run", str(sc), "--translator", "naive", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["translator"] == "naive"


def test_same_seed_same_run_bit_for_bit(tmp_path):
    sc = short_scenario(tmp_path)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    main(["run", str(sc), "--trace", str(a)])
    main(["run", str(sc), "--trace", str(b)])
    assert a.read_bytes() == b.read_bytes()
    sc2 = short_scenario(tmp_path, seed=1)
    c = tmp_path / "c.csv"
    main(["run", str(sc2), "--trace", str(c)])
    assert c.read_bytes() != a.read_bytes()


BAD = [
    # (override or extra text, words the message must contain)
    ({"duration": "-1"}, ["duration", "> 0"]),
    ({"dt": "0"}, ["dt", ">= 1e-05", "[1e-05, 0.05] s"]),
    ({"dt": "fast"}, ["dt", "'fast'", "a number"]),
    ({"controller": "{law: teleport}"}, ["controller.law", "'teleport'", "one of"]),
    ({"controller": "{law: impedance, translator: magic}"}, ["controller.translator", "one of"]),
    ({"controller": "{law: impedance, params: {stifness: 10}}"}, ["controller.params.stifness", "unknown parameter"]),
    ({"controller": "{law: impedance, params: {stiffness: -10}}"}, ["controller.params.stiffness", ">= 0"]),
    ({"colour": "red"}, ["colour", "unknown key"]),
    ({"duration": "DROP", "durration": "2.0"}, ["durration", "unknown key", "duration"]),
    ({"name": "DROP", "duration": "DROP"}, ["duration", "missing"]),
    ({"start": "{handle: [0.0, 0.9]}"}, ["start.handle", "workspace"]),
    ({"start": "{joints_deg: [-80, 40]}"}, ["start.joints_deg", "theta1"]),
    ({"sensors": "perfect"}, ["sensors", "realistic, ideal"]),
    ({"hand": "{targets: [{t: 1.0, at: [0, 0.4]}, {t: 0.5, at: [0, 0.4]}]}"}, ["hand.targets[1].t", "later"]),
    ({"hand": "{forces: [{from: 1.0, to: 0.5, constant: [1, 0]}]}"}, ["hand.forces[0].to", "after"]),
    ({"hand": "{stiffnes: 3}"}, ["hand.stiffnes", "unknown key"]),
    ({"device": "nowhere.yaml"}, ["nowhere.yaml", "no such file"]),
    ({"version": "2"}, ["version", "<= 1"]),
]


@pytest.mark.parametrize("over, words", BAD, ids=[", ".join(w[:1]) for _, w in BAD])
def test_bad_scenarios_exit_2_with_one_clear_line(tmp_path, capsys, over, words):
    sc = short_scenario(tmp_path, **over)
    assert main(["run", str(sc)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert str(sc) in err or "nowhere.yaml" in err
    for w in words:
        assert w in err, (w, err)


def test_yaml_syntax_error_names_line_and_column(tmp_path, capsys):
    f = tmp_path / "broken.yaml"
    f.write_text("version: 1\nname: [unclosed\nduration: 1\n")
    assert main(["run", str(f)]) == 2
    err = capsys.readouterr().err
    assert "broken.yaml" in err and "line" in err and "column" in err


def test_path_outside_the_workspace_is_rejected(tmp_path, capsys):
    p = tmp_path / "far.yaml"
    p.write_text("version: 1\nshape: line\nstart: [0.0, 0.3]\nend: [0.0, 0.7]\n")
    sc = short_scenario(tmp_path, path=str(p))
    assert main(["run", str(sc)]) == 2
    err = capsys.readouterr().err
    assert "path" in err and "workspace" in err
    assert main(["paths", "check", str(p)]) == 2


def test_paths_check_accepts_every_bundled_path(capsys):
    files = sorted(str(p) for p in (REPO / "paths").glob("*.yaml"))
    assert len(files) >= 7
    assert main(["paths", "check", *files]) == 0
    assert capsys.readouterr().out.count("ok") >= len(files)


def test_unknown_law_on_the_command_line(tmp_path, capsys):
    sc = short_scenario(tmp_path)
    assert main(["run", str(sc), "--law", "nope"]) == 2
    assert "'nope'" in capsys.readouterr().err


def test_usage_errors_exit_2_without_traceback():
    r = subprocess.run([sys.executable, "-m", "pter_lab.cli", "run"], capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 2 and "Traceback" not in r.stderr


@pytest.mark.parametrize("args", [["study", "s.yaml", "--users", "1_0"], ["study", "s.yaml", "--duration", "1_0"],
                                  ["study", "s.yaml", "--workers", "2_0"], ["capability", "--out", "m.png", "--grid",
                                  "1_0"], ["serve", "--port", "8_080"]])  # fmt: skip
def test_number_flags_refuse_pythons_underscores(args, capsys):
    # int("1_0") is 10: a flag is read as the files' numbers are, without underscores
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "invalid" in err and "_0" in err and "Traceback" not in err


@pytest.mark.parametrize(("laws", "found"), [("free,free", "each name once ('free' is given twice)"),
                                             ("free,,lock", "comma-separated names, none empty"),
                                             ("free,", "comma-separated names, none empty")])  # fmt: skip
def test_compare_refuses_a_law_twice_or_an_empty_name(laws, found, tmp_path, capsys):
    assert main(["compare", str(short_scenario(tmp_path)), "--laws", laws]) == 2
    assert f"--laws: found {laws!r}, expected {found}" in capsys.readouterr().err


def test_a_scenario_or_path_named_with_no_visible_text_is_refused(tmp_path, capsys):
    for name in ('""', '"   "'):
        assert main(["run", str(short_scenario(tmp_path, name=name))]) == 2
        assert "name: found" in capsys.readouterr().err
    p = tmp_path / "p.yaml"
    p.write_text("version: 1\nname: ''\nshape: circle\ncenter: [0, 0.35]\nradius: 0.05\n")
    assert main(["paths", "check", str(p)]) != 0
    assert "name: found ''" in capsys.readouterr().err


def test_console_script_runs_a_bundled_scenario(tmp_path):
    exe = Path(sys.executable).parent / "pter-lab"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "pter_lab.cli"]
    r = subprocess.run([*cmd, "run", str(SCEN / "lock_holds.yaml"), "--json", str(tmp_path / "m.json")],
                       capture_output=True, text=True, cwd=REPO)  # fmt: skip
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["law"] == "lock" and m["path_error_m"]["max"] < 1e-9  # locked: the handle never moved


def test_unwritable_outputs_are_input_errors(tmp_path, capsys):
    sc = short_scenario(tmp_path)
    assert main(["run", str(sc), "--json", str(tmp_path / "no" / "dir" / "m.json")]) == 2
    assert "--json" in capsys.readouterr().err


def test_an_output_onto_a_fifo_is_refused_and_the_fifo_kept(tmp_path, capsys):
    """Renaming the finished file onto a device or FIFO would replace it (as root, /dev/null
    itself): such a target is refused before the run."""
    import os
    import stat

    sc = short_scenario(tmp_path)
    fifo = tmp_path / "pipe.png"  # a name --plot accepts
    os.mkfifo(fifo)
    for flag in ("--json", "--trace", "--plot"):
        assert main(["run", str(sc), flag, str(fifo)]) == 2
        err = capsys.readouterr().err
        assert flag in err and "regular file" in err and "Traceback" not in err
        assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert main(["compare", str(sc), "--laws", "free", "--json", str(fifo)]) == 2
    assert "regular file" in capsys.readouterr().err
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_outputs_never_overwrite_the_files_a_scenario_names(tmp_path, capsys):
    """The path and device files a scenario reads are inputs too (one had been overwritten by
    --json): every output flag of run and compare refuses them, and they stay as they were."""
    path = tmp_path / "p.yaml"
    path.write_text((REPO / "paths" / "straight_line.yaml").read_text())
    dev = tmp_path / "dev.yaml"
    dev.write_text((REPO / "pter_lab" / "data" / "pter.yaml").read_text())
    sc = short_scenario(tmp_path, path="p.yaml", device="dev.yaml")
    before = {f: f.read_bytes() for f in (path, dev, sc)}
    for target in (path, dev, sc):
        for flag in ("--json", "--trace"):
            assert main(["run", str(sc), flag, str(target)]) == 2
            err = capsys.readouterr().err
            assert "an input of the run" in err and "Traceback" not in err
        assert main(["compare", str(sc), "--laws", "free", "--json", str(target)]) == 2
        assert "an input of the run" in capsys.readouterr().err
    assert {f: f.read_bytes() for f in before} == before
    assert main(["run", str(sc), "--json", str(tmp_path / "m.json")]) == 0  # and the run itself works


@pytest.mark.parametrize(("law", "flag", "value"), [("free", "--estimator", "filter"),
                                                    ("manual", "--estimator", "kalman"),
                                                    ("lock", "--lag-compensation", "on")])  # fmt: skip
def test_an_option_the_law_would_ignore_is_refused(tmp_path, capsys, law, flag, value):
    """As the same key in a scenario's params is: a flag the law has no parameter for."""
    sc = short_scenario(tmp_path)
    assert main(["run", str(sc), "--law", law, flag, value]) == 2
    err = capsys.readouterr().err
    assert flag in err and repr(law) in err and "Traceback" not in err
    assert main(["run", str(sc), "--law", "impedance", flag, value]) == 0  # a law that has it


@pytest.mark.parametrize(("law", "translator"), [("damping", "naive"), ("direct", "cone"), ("nope", None)])
def test_serve_refuses_a_translator_for_a_law_that_takes_none(capsys, law, translator):
    """Before the server starts (it had started and dropped the translator)."""
    argv = ["serve", "--law", law, "--port", "0"] + (["--translator", translator] if translator else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert ("--translator" if translator else "--law") in err and "Traceback" not in err


def test_names_in_figures_are_shown_literally_not_as_math_text(tmp_path):
    # matplotlib's math text parsed `$...$` in a name: `$\frac{ $` crashed the figure
    sc = short_scenario(tmp_path, name='"bad $\\\\frac{ $ and $\\\\alpha$"')
    out = tmp_path / "p.png"
    assert main(["run", str(sc), "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("argv", [["study", "export", "--help"], ["study", "export", "out/results.csv", "-h"]])
def test_study_export_help_is_exports_own(argv, capsys):
    """`study export --help` describes export's arguments, not the study's flags it refuses."""
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: pter-lab study export RESULTS_CSV ROW --out SCENARIO.yaml")
    assert "RESULTS_CSV" in out and "--workers" not in out and "--engine" not in out


def test_study_help_is_the_studys(capsys):
    assert main(["study", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--workers" in out and "`study export --help`" in " ".join(out.split())


@pytest.mark.parametrize("argv, flag", [
    (["serve", "--path", "nope.yaml"], "--path"),
    (["serve", "--scenario", "nope.yaml"], "--scenario"),
    (["capability", "--out", "m.png", "--device", "nolimits"], "--device"),
    (["paths", "check", str(REPO / "paths" / "base_arc.yaml"), "--device", "nolimits"], "--device"),
])  # fmt: skip
def test_a_missing_file_given_by_a_flag_is_named_by_the_flag(argv, flag, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"command line: {flag}: found 'no" in err and "(no such file)" in err
    assert list(tmp_path.iterdir()) == []


def test_compare_runs_each_scenario_once(capsys):
    f = REPO / "scenarios" / "free_drag.yaml"
    assert main(["compare", str(f), str(REPO / "scenarios" / ".." / "scenarios" / "free_drag.yaml")]) == 2
    assert "SCENARIO: found" in capsys.readouterr().err


def test_the_summary_of_a_run_that_starts_moving_balances_its_books(tmp_path, capsys):
    """A run that starts with kinetic energy (and stop impacts on the coupled device) prints
    where its energy went: kinetic start → end, and the impact correction; the printed works
    add up to the printed ΔKE to the printed digits."""
    f = tmp_path / "coast.yaml"
    f.write_text("version: 1\nname: coast\nduration: 0.4\nsensors: ideal\nstart: {joints_deg: [66.4435, 113.5565], "
                 "joint_velocity_deg_s: [572.96, -572.96]}\n", encoding="utf-8")  # fmt: skip
    assert main(["run", str(f), "--json", str(tmp_path / "m.json")]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.strip().startswith("energy"))
    e = json.loads((tmp_path / "m.json").read_text())["energy_J"]
    assert e["kinetic_initial"] > 4.0 and e["impact_correction"] > 0.0
    assert f"kinetic {e['kinetic_initial']:.4f} → {e['kinetic_final']:.4f} J" in line
    assert f"impact correction {e['impact_correction']:.2e} J" in line
    nums = [float(x) for x in re.findall(r"[-+]?\d+\.\d+(?:e[-+]\d+)?", line)]
    human, motors, diss, stopping, stops, k0, k1 = nums[:7]
    assert abs((k1 - k0) - (human + motors + diss + stopping + stops)) < 3e-4  # 5 printed roundings of 5e-5


def test_run_and_compare_read_each_scenario_file_once(tmp_path, monkeypatch, capsys):
    """The file whose path and device files the outputs must not overwrite is the file run:
    read once (it was read twice, and a 2 MB file of targets took twice its load)."""
    import pter_lab.config as config
    import pter_lab.scenario as scenario

    reads: list[str] = []
    real = config.load_yaml

    def counted(path, *a, **kw):
        reads.append(Path(path).name)
        return real(path, *a, **kw)

    monkeypatch.setattr(config, "load_yaml", counted)
    monkeypatch.setattr(scenario, "load_yaml", counted)
    sc = short_scenario(tmp_path)
    assert main(["run", str(sc), "--json", str(tmp_path / "m.json")]) == 0
    assert reads.count(sc.name) == 1
    reads.clear()
    assert main(["compare", str(sc), "--laws", "free,damping"]) == 0
    assert reads.count(sc.name) == 1
    capsys.readouterr()


def test_paths_check_reports_good_files_on_stdout_and_errors_on_stderr(capsys):
    """`paths check nope.yaml square.yaml >o 2>e` left o empty: a failed file sent every line,
    the good file's "ok" too, to stderr; and the missing file's line had no `pter-lab: error:`."""
    square, far = str(REPO / "paths" / "square.yaml"), str(REPO / "paths" / "nope.yaml")
    assert main(["paths", "check", far, square]) == 2
    cap = capsys.readouterr()
    assert cap.out == f"{square}: ok (polyline, length 0.640 m)\n"
    assert cap.err == f"pter-lab: error: {far}: found no such file, expected a YAML file\n"


def test_a_rerun_after_a_code_change_names_the_study_once(tmp_path, capsys):
    """Chunks computed by other code (here: files naming another version) are run again and
    stderr says so, `pter-lab study: N chunk files …`, not `pter-lab study: study: …`; the
    sweep's training phase still says it is the sweep's."""
    import yaml

    study = {"version": 1, "name": "tiny", "paths": [str(REPO / "paths" / "straight_line.yaml")], "users": 3,
             "duration": 0.1, "sensors": "ideal", "chunk": 2, "conditions": [{"law": "free"}, {"law": "damping"}],
             "baseline": "free", "sweep": {"law": "impedance", "grid": {"stiffness": [1000, 2000]}}}  # fmt: skip
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(study))
    out = tmp_path / "o"
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 0
    first = (out / "results.csv").read_bytes()
    capsys.readouterr()
    for phase in ("main", "train"):  # one chunk file of each phase, as another pter-lab wrote it
        chunk = next(c for c in sorted((out / "chunks").glob("*.json"))
                     if json.loads(c.read_text())["rows"][0]["phase"] == phase)  # fmt: skip
        data = json.loads(chunk.read_text())
        data["code"] = ["0.0.1", "0123456789abcdef"]
        chunk.write_text(json.dumps(data))
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 0
    lines = capsys.readouterr().err.splitlines()
    ending = f" in {out / 'chunks'} computed by other code (pter-lab 0.0.1 with code 0123456789abcdef; this is"
    assert len(lines) == 2, lines
    assert lines[0].startswith(f"pter-lab study: sweep (training): 1 chunk file{ending}"), lines
    assert lines[1].startswith(f"pter-lab study: 1 chunk file{ending}"), lines
    assert (out / "results.csv").read_bytes() == first
