"""Bad input, from files and the command line: a clear InputError (exit 2), never a hang, a
crash or a number the physics cannot take.

Every test here fed the landed code an input that crashed it, hung it, read gigabytes, or
passed silently; each now checks the one-line message and that nothing else happened.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from io import StringIO
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab import config
from pter_lab.cli import main
from pter_lab.config import BOUNDS, LOADERS, MAX_FILE_BYTES, MAX_NODES, Fields, parse_yaml
from pter_lab.errors import InputError
from pter_lab.paths import load_path, path_from_dict
from pter_lab.physics.device import Device
from pter_lab.report import Progress
from pter_lab.scenario import Scenario
from tests.procs import sigint_as_at_a_terminal

REPO = Path(__file__).resolve().parent.parent
DEVICE_TEXT = (REPO / "pter_lab" / "data" / "pter.yaml").read_text()


def scenario_text(**over: str) -> str:
    keys = {
        "version": "1",
        "name": "short",
        "device": "default",
        "path": str(REPO / "paths" / "straight_line.yaml"),
        "controller": "{law: impedance, translator: cone}",
        "duration": "0.2",
        "dt": "0.001",
        "sensors": "realistic",
        "seed": "0",
        "start": "{handle: [0.0, 0.35]}",
        "hand": "{targets: [{t: 0.0, at: [0.0, 0.35]}, {t: 0.2, at: [0.02, 0.36]}]}",
    }
    keys.update(over)
    return "".join(f"{k}: {v}\n" for k, v in keys.items() if v != "DROP")


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    f = tmp_path / name
    f.write_text(text, encoding="utf-8")
    return f


def run_err(capsys, *argv: str, code: int = 2) -> str:
    """Run the CLI in-process; assert the exit code and one line without traceback; the line."""
    assert main(list(argv)) == code
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    return err


def device_with(**over: str) -> str:
    text = DEVICE_TEXT
    for old, new in over.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


# -- numbers: non-finite or huge never reach the physics -------------------------------------------------
HUGE = [
    ({"hand": "{targets: [{t: 0.0, at: [1.0e+308, 0.4]}]}"}, "hand.targets[0].at[0]"),
    ({"start": "{handle: [1.0e+308, 0.4]}"}, "start.handle[0]"),
    ({"duration": "1.0e+300", "dt": "1.0e-300"}, "duration"),
    ({"dt": "1.0e-300"}, "dt"),
    ({"dt": "1e-12"}, "dt"),
    ({"duration": ".inf"}, "duration"),
    ({"start": "{joints_deg: [.nan, 90]}"}, "start.joints_deg[0]"),
    ({"start": "{joints_deg: [30, 90], joint_velocity_deg_s: [1e300, 0]}"}, "start.joint_velocity_deg_s[0]"),
    ({"hand": "{stiffness: 1e300}"}, "hand.stiffness"),
    ({"hand": "{max_force: 1e9}"}, "hand.max_force"),
    ({"hand": "{forces: [{from: 0, to: 1e300, constant: [1, 0]}]}"}, "hand.forces[0].to"),
    ({"hand": "{forces: [{from: 0, to: 1, constant: [1e300, 0]}]}"}, "hand.forces[0].constant[0]"),
    ({"hand": "{forces: [{from: 0, to: 1, push_toward: [0, 1e300], magnitude: 1}]}"}, "push_toward[1]"),
    ({"seed": "1" + "0" * 30}, "seed"),
    ({"controller": "{law: impedance, params: {stiffness: 1e300}}"}, "controller.params.stiffness"),
]


@pytest.mark.parametrize("over, field", HUGE, ids=[f for _, f in HUGE])
def test_huge_or_non_finite_scenario_numbers_exit_2(tmp_path, capsys, over, field):
    sc = write(tmp_path, scenario_text(**over))
    err = run_err(capsys, "run", str(sc))
    assert str(sc) in err and field in err and "expected" in err


DEVICE_BAD = [
    ({"l1: 0.30": "l1: 1.0e+308"}, "links.l1"),
    ({"l1: 0.30": "l1: 1e-9"}, "links.l1"),
    ({"m11: 0.060": "m11: 1e-300"}, "inertia.m11"),
    ({"m12: 0.012": "m12: 0.05195"}, "inertia.m12"),  # |m12| > 0.999·sqrt(m11·m22)
    ({"angle_range_deg: 340": "angle_range_deg: 1.0e-300"}, "sensors.angle_range_deg"),
    ({"velocity_cutoff_hz: 40": "velocity_cutoff_hz: 1e300"}, "sensors.velocity_cutoff_hz"),
    ({"theta1: [-60, 150]": "theta1: [-1e300, 150]"}, "joint_limits_deg.theta1[0]"),
    ({"brake1:           {max_torque: 6.0": "brake1:           {max_torque: 1e300"}, "brake1.max_torque"),
    ({"time_constant: 0.015, residual: 0.01}\n  brake2": "time_constant: 1e30, residual: 0.01}\n  brake2"},
     "brake1.time_constant"),
]  # fmt: skip


@pytest.mark.parametrize("over, field", DEVICE_BAD, ids=[f for _, f in DEVICE_BAD])
def test_huge_device_numbers_exit_2(tmp_path, capsys, over, field):
    write(tmp_path, device_with(**over), "dev.yaml")
    sc = write(tmp_path, scenario_text(device="dev.yaml"))
    err = run_err(capsys, "run", str(sc))
    assert "dev.yaml" in err and field in err


PATH_BAD = [
    ("shape: circle\ncenter: [0, 0]\nradius: 1e308\n", "radius"),
    ("shape: arc\ncenter: [0, 0]\nradius: 0.4\nstart_deg: 1e300\nend_deg: 90\n", "start_deg"),
    ("shape: line\nstart: [0, 0.3]\nend: [1e308, 0.4]\n", "end[0]"),
    ("shape: polyline\npoints: [[0, 0.3], [0.1, .inf]]\n", "points[1][1]"),
    ("shape: line\nstart: [0, 0.3]\nend: [0.1, 0.3]\nspeed: 1e9\n", "speed"),
]


@pytest.mark.parametrize("text, field", PATH_BAD, ids=[f for _, f in PATH_BAD])
def test_huge_path_numbers_exit_2(tmp_path, capsys, text, field):
    p = write(tmp_path, "version: 1\n" + text, "p.yaml")
    err = run_err(capsys, "paths", "check", str(p))
    assert "p.yaml" in err and field in err


@settings(max_examples=60, deadline=None)
@given(kind=st.sampled_from(sorted(BOUNDS)), x=st.floats(allow_nan=True, allow_infinity=True))
def test_check_number_accepts_exactly_its_range(kind, x):
    b = config.bound(kind)
    inside = math.isfinite(x) and (b.low < x if b.low_open else b.low <= x) and x <= b.high
    try:
        got = config.check_number(x, "f.yaml", "k", within=kind)
    except InputError as err:
        assert not inside and "f.yaml: k: found" in str(err)
    else:
        assert inside and got == x


def test_every_bundled_file_is_inside_every_bound():
    for f in sorted((REPO / "scenarios").glob("*.yaml")):
        Scenario.from_yaml(f)
    for f in sorted((REPO / "paths").glob("*.yaml")):
        load_path(f)
    for f in sorted((REPO / "pter_lab" / "data").glob("*.yaml")):
        Device.from_yaml(f)


# -- YAML bombs and files that are not files ------------------------------------------------------------------
BILLION_LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 9)}]\n" for i in range(8)
)


@pytest.mark.parametrize("loader", LOADERS, ids=[c.__name__ for c in LOADERS])
def test_billion_laughs_is_refused_before_building_anything(loader):
    assert len(BILLION_LAUGHS) < 700  # 9^9 strings once expanded
    with pytest.raises(InputError, match=r"bomb\.yaml: line 1, column 4: found an anchor \(&a\)"):
        parse_yaml(BILLION_LAUGHS, "bomb.yaml", loader=loader)
    with pytest.raises(InputError, match=r"line 2, column 4: found an alias \(\*a\)"):
        parse_yaml("a: [1]\nb: *a\n", "alias.yaml", loader=loader)


@pytest.mark.parametrize("loader", LOADERS, ids=[c.__name__ for c in LOADERS])
@pytest.mark.parametrize("open_, close", [("[", "]"), ("{a: ", "}")])
def test_deep_nesting_is_an_input_error_not_a_recursion_error(loader, open_, close):
    with pytest.raises(InputError, match=f"nested more than {config.MAX_DEPTH} deep"):
        parse_yaml(open_ * 1000 + close * 1000, "deep.yaml", loader=loader)
    assert parse_yaml(open_ * 20 + close * 20, "ok.yaml", loader=loader) is not None


def test_too_many_values_are_refused(monkeypatch):
    monkeypatch.setattr(config, "MAX_NODES", 1000)  # the rule, on a small file (the real limit is 400,000)
    assert parse_yaml("[" + ",".join(["0"] * 999) + "]", "ok.yaml") == [0] * 999  # 1000 values with the list
    with pytest.raises(InputError, match="many.yaml: line 1, column 2000: found more than 1000 values"):
        parse_yaml("[" + ",".join(["0"] * 1000) + "]", "many.yaml")
    assert MAX_NODES * 2 > MAX_FILE_BYTES / 5  # the count binds before the size for short values


def test_oversized_file_is_refused_from_its_size_without_reading(tmp_path, capsys):
    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:  # sparse: 3 GB that take no disk and would take minutes to read
        fh.truncate(3_000_000_000)
    err = run_err(capsys, "run", str(big))
    assert "big.yaml" in err and "3000000000 bytes" in err and str(MAX_FILE_BYTES) in err
    with pytest.raises(InputError, match="bytes"):
        parse_yaml("x" * (MAX_FILE_BYTES + 1), "text")


@pytest.mark.parametrize("special", ["/dev/zero", "/dev/null", "folder"])
def test_special_files_are_refused(tmp_path, capsys, special):
    target = str(tmp_path) if special == "folder" else special
    if not os.path.exists(target):
        pytest.skip(f"{target} not on this system")
    err = run_err(capsys, "run", target)
    assert "expected a regular file" in err


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_without_writer_does_not_hang(tmp_path, capsys):
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    sc = write(tmp_path, scenario_text(path=str(fifo)))
    for argv in (["run", str(fifo)], ["run", str(sc)], ["paths", "check", str(fifo)]):
        result: list[int] = []
        worker = threading.Thread(target=lambda a=argv, r=result: r.append(main(a)), daemon=True)
        worker.start()
        worker.join(timeout=30)
        assert not worker.is_alive(), f"{argv} hangs on a FIFO"
        err = capsys.readouterr().err
        assert result == [2] and "FIFO" in err and "Traceback" not in err, err


def test_messages_never_show_a_whole_huge_value(tmp_path, capsys):
    for over in ({"dt": "[" + ", ".join(["1"] * 20_000) + "]"}, {"name": "'" + "n" * 500_000 + "'"},
                 {"hand": "{targets: " + "[" + ", ".join(["7"] * 20_000) + "]}"}):  # fmt: skip
        sc = write(tmp_path, scenario_text(**over))
        err = run_err(capsys, "run", str(sc))
        assert len(err) < 400 + len(str(sc)), len(err)
    assert len(str(InputError("s", "f", "x" * 1_000_000, "e"))) < 400


# -- strings ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("loader", LOADERS, ids=[c.__name__ for c in LOADERS])
def test_lone_surrogates_are_refused_by_the_loader(loader):
    with pytest.raises(InputError, match=r"s\.yaml: line 1, column \d+: found .*(Unicode|surrogate)"):
        parse_yaml('name: "\\ud800"\n', "s.yaml", loader=loader)


def test_lone_surrogates_in_any_string_field_exit_2(tmp_path, capsys):
    for over in ({"name": '"\\ud800"'}, {"device": '"\\udfff.yaml"'}, {"sensors": '"\\ud800"'}):
        sc = write(tmp_path, scenario_text(**over))
        err = run_err(capsys, "run", str(sc))
        assert str(sc) in err
    data = {"version": 1, "name": "\ud800", "shape": "line", "start": [0, 0.3], "end": [0.1, 0.3]}
    with pytest.raises(InputError, match="upload: name: .*no lone surrogates"):
        path_from_dict(data, "upload")
    with pytest.raises(InputError, match="not valid Unicode"):
        parse_yaml("name: \ud800\n", "upload")


@pytest.mark.parametrize("name, why", [('"bell\\x07"', "U+0007"), ('"two\\nlines"', "U+000A"),
                                        ('"' + "n" * 201 + '"', "at most 200")])  # fmt: skip
def test_names_are_one_line_of_text_of_bounded_length(tmp_path, capsys, name, why):
    sc = write(tmp_path, scenario_text(name=name))
    err = run_err(capsys, "run", str(sc))
    assert "name" in err and why in err
    p = write(tmp_path, f"version: 1\nname: {name}\nshape: line\nstart: [0, 0.3]\nend: [0.1, 0.3]\n", "p.yaml")
    assert why in run_err(capsys, "paths", "check", str(p))


@pytest.mark.parametrize("char", ["\u202e", "\u200b", "\ufeff", "\u2066"])
def test_names_with_invisible_or_reversing_characters_are_refused(tmp_path, capsys, char):
    """A right-to-left override or a zero-width character would let a name read as another."""
    sc = write(tmp_path, scenario_text(name=f'"guided {char}arc"'))
    err = run_err(capsys, "run", str(sc))
    assert f"U+{ord(char):04X}" in err and "name" in err and char not in err


@pytest.mark.parametrize("name", ['"=HYPERLINK(\\"http://x\\")"', '"+1"', '"-x"', '"@SUM(A1)"', '" =1+2"'])
def test_names_a_spreadsheet_would_run_as_formulas_are_refused_where_results_hold_them(tmp_path, capsys, name):
    """results.csv holds path and condition names: a cell beginning with =, +, - or @ is a
    formula to a spreadsheet. A scenario's name is in no results file, and may."""
    sc = write(tmp_path, scenario_text(name=name))
    assert main(["run", str(sc)]) == 0
    capsys.readouterr()
    p = write(tmp_path, f"version: 1\nname: {name}\nshape: line\nstart: [0, 0.3]\nend: [0.1, 0.3]\n", "p.yaml")
    assert "does not begin with =, +, -, @" in run_err(capsys, "paths", "check", str(p))
    study = write(tmp_path, f"version: 1\npaths: [{REPO / 'paths' / 'straight_line.yaml'}]\nusers: 2\n"
                            f"duration: 0.1\nconditions: [{{law: free, name: {name}}}]\n", "st.yaml")  # fmt: skip
    err = run_err(capsys, "study", str(study), "--out", str(tmp_path / "o"))
    assert "conditions[0].name: found" in err and "does not begin with" in err


def test_a_path_name_taken_from_its_file_s_name_says_so(tmp_path, capsys):
    p = write(tmp_path, "version: 1\nshape: line\nstart: [0, 0.3]\nend: [0.1, 0.3]\n", "-5mm.yaml")
    err = run_err(capsys, "paths", "check", str(p))
    assert "name: found '-5mm' (taken from the file's name, as it has no `name:`: give it one)" in err

@pytest.mark.parametrize("name", ['"\u3000\u2800"', '"\u3164"', '"\u0301\u0302"', '"\uffff"', '" \u115f "'])
def test_names_that_show_nothing_are_refused(tmp_path, capsys, name):
    sc = write(tmp_path, scenario_text(name=name))
    assert "name" in run_err(capsys, "run", str(sc))


def test_a_noncharacter_is_refused_and_an_emoji_newer_than_python_s_tables_is_not(tmp_path, capsys):
    sc = write(tmp_path, scenario_text(name='"arc \\uffff"'))
    assert "(noncharacter U+FFFF)" in run_err(capsys, "run", str(sc))
    sc = write(tmp_path, scenario_text(name='"drag \\U0001FA77"'))  # Unicode 15.0: Python 3.11's tables are 14.0
    assert Scenario.from_yaml(sc).name == "drag \U0001fa77"


def test_unicode_names_that_are_text_are_fine(tmp_path):
    sc = write(tmp_path, scenario_text(name='"Bahn über den Kreis, r = 0.40 m — ok ✓"'))
    assert Scenario.from_yaml(sc).name == "Bahn über den Kreis, r = 0.40 m — ok ✓"
    sc = write(tmp_path, scenario_text(name='"e\u0301t\u00e9 a-b"'))  # a combining accent on a letter; a dash inside
    assert Scenario.from_yaml(sc).name == "e\u0301t\u00e9 a-b"


# -- numbers YAML 1.1 reads as strings; duplicate keys ------------------------------------------------------------
@pytest.mark.parametrize("loader", LOADERS, ids=[c.__name__ for c in LOADERS])
def test_yaml_1_2_floats_are_numbers(loader):
    words = ["1e9", "1e-3", "1.0e300", "-2E+2", ".5", "-.5e1", "1.5", "3."]
    got = parse_yaml("".join(f"k{i}: {w}\n" for i, w in enumerate(words)), "f", loader=loader)
    assert [got[f"k{i}"] for i in range(len(words))] == [float(w) for w in words]
    got = parse_yaml("a: 12\nb: e9\nc: 1e\nd: '1e9'\n", "f", loader=loader)
    assert got == {"a": 12, "b": "e9", "c": "1e", "d": "1e9"}


@pytest.mark.parametrize("loader", LOADERS, ids=[c.__name__ for c in LOADERS])
def test_yaml_1_1_readings_are_gone(loader):
    """YAML 1.2's core schema: no sexagesimal, underscores, yes/on booleans, 0-octal or dates
    (PyYAML's YAML 1.1 reads `1:30` as 90, `closed: yes` as true and `010` as 8)."""
    text = "a: 1:30\nb: 0.4_0\nc: yes\nd: on\ne: 010\nf: 0o17\ng: 0x1F\nh: 2001-12-14\ni: True\nj: -0\nk: No\n"
    got = parse_yaml(text, "f", loader=loader)
    assert got == {"a": "1:30", "b": "0.4_0", "c": "yes", "d": "on", "e": 10, "f": 15, "g": 31, "h": "2001-12-14",
                   "i": True, "j": 0, "k": "No"}  # fmt: skip
    with pytest.raises(InputError, match=r"f: line 2, column 4: found an integer of 5000 digits, expected at most"):
        parse_yaml("a: 1\nb: " + "7" * 5000 + "\n", "f", loader=loader)


@pytest.mark.parametrize("loader", LOADERS, ids=[c.__name__ for c in LOADERS])
@pytest.mark.parametrize("value", ["!!bool maybe", "!!timestamp bogus", "!!float ''", "!!float '_'", "!!int 1_000",
                                   "!!float 1:30", "!!str 5", "! x", "!!python/object:os.system x", "!!map {a: 1}",
                                   "!!seq [1]", "!local 3"])  # fmt: skip
def test_explicit_tags_are_refused_where_they_stand(loader, value):
    # PyYAML's YAML 1.1 constructors crashed on some (a KeyError for !!bool maybe) and read
    # others the 1.1 way (!!int 1_000 as 1000): a tag is refused, with its line and column
    with pytest.raises(InputError, match=r"^f: line 2, column 7: found an explicit tag \(!"):
        parse_yaml(f"version: 1\nseed: {value}\n", "f", loader=loader)


@pytest.mark.parametrize("loader", LOADERS, ids=[c.__name__ for c in LOADERS])
def test_a_merge_key_is_a_key_like_any_other(loader):
    # YAML 1.1's `<<` merge is not in 1.2's core schema: the key stays, and the file's fields refuse it by name
    assert parse_yaml("a: 1\n<<: {b: 2}\n", "f", loader=loader) == {"a": 1, "<<": {"b": 2}}


def test_a_tag_in_any_file_kind_exits_2_with_one_line(tmp_path, capsys):
    p = tmp_path / "p.yaml"
    p.write_text("version: 1\nshape: circle\ncenter: [0, 0.35]\nradius: !!bool nope\n")
    err = run_err(capsys, "paths", "check", str(p))
    assert "radius" not in err and "line 4, column 9: found an explicit tag (!!bool)" in err
    p.write_text("version: 1\nshape: circle\n<<: {center: [0, 0.35], radius: 0.1}\n")
    assert "p.yaml: <<: found an unknown key, expected one of" in run_err(capsys, "paths", "check", str(p))


def test_a_yaml_1_1_boolean_is_refused_by_its_field(tmp_path, capsys):
    p = tmp_path / "p.yaml"
    p.write_text("version: 1\nshape: polyline\npoints: [[0, 0.3], [0.1, 0.3], [0.1, 0.4]]\nclosed: yes\n")
    err = run_err(capsys, "paths", "check", str(p))
    assert "closed: found 'yes', expected true or false" in err


def test_exponent_numbers_in_files_are_read_and_range_checked(tmp_path, capsys):
    sc = write(tmp_path, scenario_text(dt="1e-3"))
    assert Scenario.from_yaml(sc).dt == 0.001
    sc = write(tmp_path, scenario_text(duration="1e9"))
    err = run_err(capsys, "run", str(sc))
    assert "duration: found 1000000000.0" in err and "<= 3600" in err and "a number" in err


@pytest.mark.parametrize("loader", LOADERS, ids=[c.__name__ for c in LOADERS])
def test_a_number_a_float_does_not_hold_keeps_its_text(loader):
    """1e-400 reads as 0.0 and 1e999 as inf: each is that float, shown as written; a number that
    is 0 or inf as written (0e-400, .inf) and every other one is a plain float."""
    import pickle

    import yaml

    got = parse_yaml("a: 1e-400\nb: 1e999\nc: -1E+999\nd: [-0.5e-400]\ne: 0e-400\nf: .inf\ng: 1.5e3\n", "f",
                     loader=loader)  # fmt: skip
    assert [repr(got[k]) for k in "abc"] + [repr(got["d"][0])] == ["1e-400", "1e999", "-1E+999", "-0.5e-400"]
    assert (got["a"], got["b"], got["c"]) == (0.0, math.inf, -math.inf) and type(float(got["a"])) is float
    assert all(type(got[k]) is float for k in "efg") and repr(got["e"]) == "0.0" and repr(got["f"]) == "inf"
    assert repr(pickle.loads(pickle.dumps(got["a"]))) == "1e-400"
    assert yaml.safe_load(yaml.safe_dump(got)) == {**got, "c": -math.inf}  # it is written (as a float)
    if hasattr(yaml, "CSafeDumper"):  # by libyaml's dumper too
        assert yaml.safe_load(yaml.dump(got, Dumper=yaml.CSafeDumper)) == {**got, "c": -math.inf}


STUDY_TEXT = f"version: 1\npaths: [{REPO / 'paths' / 'straight_line.yaml'}]\nusers: 2\nconditions: [{{law: free}}]\n"


@pytest.mark.parametrize("command, text, needle", [
    ("run", scenario_text(duration="1e-400"), "duration: found 1e-400, expected a number > 0 (in (0, 3600] s)"),
    ("run", scenario_text(duration="1e999"), "duration: found 1e999, expected a finite number"),
    ("run", scenario_text(seed="1e-400"), "seed: found 1e-400, expected an integer (digits, no point or exponent)"),
    ("run", scenario_text(start="{handle: [0.0, -1e999]}"), "start.handle[1]: found -1e999, expected a finite number"),
    ("run", scenario_text(hand="{stiffness: [1e-400]}"), "hand.stiffness: found [1e-400], expected a number"),
    ("study", STUDY_TEXT + "duration: 1e-400\n", "duration: found 1e-400, expected a number > 0 (in (0, 3600] s)"),
    ("study", STUDY_TEXT + "duration: 1e999\n", "duration: found 1e999, expected a finite number"),
    ("paths check", "version: 1\nshape: circle\ncenter: [0, 0.38]\nradius: 1e-400\n",
     "radius: found 1e-400, expected a number >= 0.001"),
])  # fmt: skip
def test_a_message_shows_a_number_as_its_file_writes_it(tmp_path, capsys, command, text, needle):
    f = write(tmp_path, text)
    out = ["--out", str(tmp_path / "o")] if command == "study" else []
    assert f"{f}: {needle}" in run_err(capsys, *command.split(), str(f), *out)


@pytest.mark.parametrize("flag, needle", [
    ("1e-400", "--duration: found 1e-400, expected a number > 0 (in (0, 3600] s)"),
    ("1e999", "--duration: found 1e999, expected a finite number"),
    ("-0.5e-400", "--duration: found -0.5e-400, expected a number > 0"),
])  # fmt: skip
def test_a_flag_message_shows_a_number_as_typed(tmp_path, capsys, flag, needle):
    f = write(tmp_path, STUDY_TEXT + "duration: 1.0\n")
    assert f"command line: {needle}" in run_err(capsys, "study", str(f), f"--duration={flag}", "--out",
                                                str(tmp_path / "o"))  # fmt: skip


@pytest.mark.parametrize("loader", LOADERS, ids=[c.__name__ for c in LOADERS])
def test_duplicate_keys_name_both_lines(loader):
    with pytest.raises(InputError, match=r"d\.yaml: line 4, column 1: found the key 'dt' a second time \(first at l"):
        parse_yaml("a: 1\ndt: 0.001\nb: 2\ndt: 0.002\n", "d.yaml", loader=loader)
    with pytest.raises(InputError, match=r"line 3, column 3: found the key 'x' a second time \(first at line 2\)"):
        parse_yaml("b:\n  x: 1\n  x: 2\n", "d.yaml", loader=loader)


def test_a_duplicate_key_in_a_scenario_exits_2(tmp_path, capsys):
    sc = write(tmp_path, scenario_text() + "dt: 0.002\n")
    err = run_err(capsys, "run", str(sc))
    assert "line 12, column 1: found the key 'dt' a second time (first at line 7)" in err


# -- referenced files, typos --------------------------------------------------------------------------------------
@pytest.mark.parametrize("key", ["path", "device"])
def test_a_missing_referenced_file_names_the_referring_file_and_field(tmp_path, capsys, key):
    sc = write(tmp_path, scenario_text(**{key: "nowhere.yaml"}))
    err = run_err(capsys, "run", str(sc))
    assert err.startswith(f"pter-lab: error: {sc}: {key}: found 'nowhere.yaml' (no such file)"), err


def test_a_referenced_folder_or_fifo_is_named_as_such(tmp_path, capsys):
    (tmp_path / "d.yaml").mkdir()
    sc = write(tmp_path, scenario_text(path="d.yaml"))
    assert f"{sc}: path: found 'd.yaml' (a folder)" in run_err(capsys, "run", str(sc))


@pytest.mark.parametrize("text, typo", [
    ("shape: circle\ncenter: [0, 0]\nraduis: 0.4\n", "raduis"),
    ("shpae: circle\ncenter: [0, 0]\nradius: 0.4\n", "shpae"),
    ("shape: circle\ncenter: [0, 0]\nradius: 0.4\nnull: 1\n", "null"),  # as written (Python's None read "None")
    ("shape: circle\ncenter: [0, 0]\nradius: 0.4\n~: 1\n", "null"),
    ("shape: circle\ncenter: [0, 0]\nradius: 0.4\ntrue: 1\n", "true"),
])  # fmt: skip
def test_a_mistyped_path_key_is_reported_as_itself(tmp_path, capsys, text, typo):
    p = write(tmp_path, "version: 1\n" + text, "p.yaml")
    err = run_err(capsys, "paths", "check", str(p))
    assert f"p.yaml: {typo}: found an unknown key" in err and "missing" not in err


@pytest.mark.parametrize("old, new, typo", [
    ("links: {l1: 0.30, l2: 0.30}", "linsk: {l1: 0.30, l2: 0.30}", "linsk"),
    ("links: {l1: 0.30, l2: 0.30}", "links: {l1: 0.30, l_2: 0.30}", "links.l_2"),
    ("{m11: 0.060, m22", "{m_11: 0.060, m22", "inertia.m_11"),
    ("sensors: {angle_bits", "sensors: {anglebits", "sensors.anglebits"),
])  # fmt: skip
def test_a_mistyped_device_key_is_reported_as_itself(tmp_path, capsys, old, new, typo):
    write(tmp_path, device_with(**{old: new}), "dev.yaml")
    sc = write(tmp_path, scenario_text(device="dev.yaml"))
    err = run_err(capsys, "run", str(sc))
    assert f"dev.yaml: {typo}: found an unknown key" in err


def test_a_mistyped_target_key_is_reported_as_itself(tmp_path, capsys):
    sc = write(tmp_path, scenario_text(hand="{targets: [{t: 0.0, att: [0, 0.35]}]}"))
    assert "hand.targets[0].att: found an unknown key" in run_err(capsys, "run", str(sc))


# -- unbounded work -------------------------------------------------------------------------------------------------
def test_too_many_steps_is_an_input_error(tmp_path, capsys):
    sc = write(tmp_path, scenario_text(duration="3600", dt="1e-5"))
    err = run_err(capsys, "run", str(sc))
    assert "360000000 steps" in err and f"at most {config.MAX_STEPS} steps" in err


def test_a_recorded_run_has_a_row_limit(tmp_path, capsys):
    sc = write(tmp_path, scenario_text(duration="1500", dt="0.001"))
    err = run_err(capsys, "run", str(sc), "--trace", str(tmp_path / "t.csv"))
    assert "1500000 steps with --trace" in err and not (tmp_path / "t.csv").exists()


def test_too_many_targets_forces_and_points(tmp_path):
    data = Fields(config.parse_yaml(scenario_text(hand="{}"), str(tmp_path / "s.yaml")), str(tmp_path / "s.yaml"))
    data.data["hand"] = {"targets": [{"t": i * 1e-3, "at": [0.0, 0.35]} for i in range(config.MAX_TARGETS + 1)]}
    with pytest.raises(InputError, match=f"hand.targets: found a list of {config.MAX_TARGETS + 1} items"):
        Scenario.from_fields(data)
    data.data["hand"] = {"forces": [{"from": 0, "to": 1, "constant": [0, 0]}] * (config.MAX_FORCES + 1)}
    with pytest.raises(InputError, match="hand.forces: found a list of"):
        Scenario.from_fields(Fields(data.data, data.source))
    pts = [[0.1 * math.cos(i * 1e-3), 0.4 + 0.1 * math.sin(i * 1e-3)] for i in range(config.MAX_POINTS + 1)]
    with pytest.raises(InputError, match=f"points: found a list of {config.MAX_POINTS + 1} points"):
        path_from_dict({"version": 1, "shape": "polyline", "points": pts}, "drawn")


def test_a_50_mb_point_list_is_refused_by_size(tmp_path, capsys):
    p = tmp_path / "huge.yaml"
    with open(p, "w") as fh:
        fh.write("version: 1\nshape: polyline\npoints: [")
        fh.write("[0.0, 0.3], " * 300_000)  # 3.6 MB is enough to show the rule
        fh.write("[0.1, 0.3]]\n")
    err = run_err(capsys, "paths", "check", str(p))
    assert "huge.yaml" in err and f"at most {MAX_FILE_BYTES} bytes" in err


# -- the command line -----------------------------------------------------------------------------------------------
def test_version(capsys):
    from pter_lab import __version__

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"pter-lab {__version__}"


def test_plot_extension_is_checked_before_the_run(tmp_path, capsys):
    sc = write(tmp_path, scenario_text())
    out = tmp_path / "m.json"
    err = run_err(capsys, "run", str(sc), "--json", str(out), "--plot", str(tmp_path / "out.txt"))
    assert "--plot" in err and ".png, .pdf, .svg" in err
    assert not out.exists() and sorted(os.listdir(tmp_path)) == ["s.yaml"]


def test_an_unwritable_output_is_found_before_the_run(tmp_path, capsys):
    sc = write(tmp_path, scenario_text())
    out = tmp_path / "m.json"
    err = run_err(capsys, "run", str(sc), "--json", str(out), "--trace", str(tmp_path / "no" / "t.csv"))
    assert "--trace" in err and "existing folder" in err
    assert sorted(os.listdir(tmp_path)) == ["s.yaml"]
    err = run_err(capsys, "run", str(sc), "--json", str(tmp_path))
    assert "not a folder" in err
    err = run_err(capsys, "run", str(sc), "--json", str(sc))
    assert "an input of the run" in err
    err = run_err(capsys, "run", str(sc), "--json", str(out), "--trace", str(out))
    assert "other than the one --json writes" in err
    assert sorted(os.listdir(tmp_path)) == ["s.yaml"]


@pytest.mark.parametrize("argv, words", [
    (["--translator", "bogus"], ["--translator", "'bogus'", "cone, geometric, naive"]),
    (["--law", "free", "--translator", "bogus"], ["'bogus'", "one of"]),
    (["--law", "free", "--translator", "cone"], ["'cone'", "law 'free' takes none"]),
    (["--law", "damping", "--translator", "naive"], ["law 'damping' takes none"]),
    (["--law", "nope"], ["--law", "'nope'"]),
])  # fmt: skip
def test_translator_and_law_names_are_checked(tmp_path, capsys, argv, words):
    sc = write(tmp_path, scenario_text())
    err = run_err(capsys, "run", str(sc), *argv)
    for w in words:
        assert w in err, (w, err)


def test_a_scenario_translator_for_a_law_that_takes_none_is_an_error(tmp_path, capsys):
    sc = write(tmp_path, scenario_text(controller="{law: free, translator: cone}"))
    assert "controller.translator: found 'cone', expected no translator: law 'free' takes none" in run_err(
        capsys, "run", str(sc)
    )


def test_compare_translators_for_laws_that_take_none(tmp_path, capsys):
    sc = write(tmp_path, scenario_text())
    err = run_err(capsys, "compare", str(sc), "--laws", "free,lock", "--translators", "cone")
    assert "--translators" in err and "expected no --translators: laws free, lock take none" in err
    err = run_err(capsys, "compare", str(sc), "--laws", "free", "--translators", "cone")
    assert "expected no --translators: law free takes none" in err


def test_outputs_keep_the_permissions_of_a_plain_file(tmp_path):
    sc = write(tmp_path, scenario_text())
    out = tmp_path / "m.json"
    assert main(["run", str(sc), "--json", str(out)]) == 0
    plain = tmp_path / "plain"
    plain.write_text("x")
    assert out.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777
    assert sorted(os.listdir(tmp_path)) == ["m.json", "plain", "s.yaml"]


def test_plot_title_names_law_and_translator_and_says_capacities(tmp_path):
    import matplotlib

    sc = write(tmp_path, scenario_text())
    svg = tmp_path / "p.svg"
    with matplotlib.rc_context({"svg.fonttype": "none"}):  # keep the text as text
        assert main(["run", str(sc), "--plot", str(svg), "--translator", "geometric"]) == 0
        text = svg.read_text()
        assert "actuator capacities" in text and "capacitys" not in text and "actuator torques" in text
        assert "short — law impedance + translator geometric" in text
        pdf = tmp_path / "p.pdf"
        assert main(["run", str(sc), "--plot", str(pdf), "--law", "lock"]) == 0
        assert pdf.read_bytes()[:5] == b"%PDF-"


def _long_run(tmp_path: Path, signum: int) -> tuple[subprocess.CompletedProcess, Path]:
    sc = write(tmp_path, scenario_text(duration="900"))
    old = tmp_path / "m.json"
    old.write_text('{"old": true}\n')
    cmd = [sys.executable, "-m", "pter_lab.cli", "run", str(sc), "--json", str(old), "--trace", str(tmp_path / "t.csv")]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_as_at_a_terminal)  # fmt: skip
    deadline = time.monotonic() + 60
    while not any(".part." in n for n in os.listdir(tmp_path)):  # outputs reserved: the run starts
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err), old


@pytest.mark.parametrize("signum, code, name", [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "SIGINT")])
def test_an_interrupted_run_writes_nothing_and_says_so(tmp_path, signum, code, name):
    r, old = _long_run(tmp_path, signum)
    assert r.returncode == code, r.stderr
    assert "Traceback" not in r.stderr and r.stderr.strip().count("\n") == 0
    assert f"interrupted by {name} after" in r.stderr and "of 900000 steps: no output written" in r.stderr
    assert old.read_text() == '{"old": true}\n'  # untouched, not half-written
    assert sorted(os.listdir(tmp_path)) == ["m.json", "s.yaml"]  # no trace, no temporary files


_LATE_CTRL_C = """
import os, signal, sys

class Late:
    def __del__(self):  # runs as __main__ is torn down: after CPython has stopped handling signals
        os.kill(os.getpid(), signal.SIGINT)

late = Late()
sys.argv = ["pter-lab", *sys.argv[1:]]
from pter_lab.cli import entry
entry()
"""


@pytest.mark.parametrize("program, code", [(_LATE_CTRL_C, 0), (_LATE_CTRL_C.replace("entry()", "sys.exit(main())")
                                                                .replace("import entry", "import main"), -2)])
def test_a_ctrl_c_after_the_command_finished_does_not_change_its_exit(tmp_path, program, code):
    """The program's entry ignores a Ctrl-C during the interpreter's teardown (a finished study
    then ended with 130 and no line); calling main alone shows that the window is real."""
    sc = write(tmp_path, scenario_text(duration="0.05"))
    r = subprocess.run([sys.executable, "-c", program, "run", str(sc), "--json", str(tmp_path / "m.json")], cwd=REPO,
                       capture_output=True, text=True, timeout=120, preexec_fn=sigint_as_at_a_terminal)  # fmt: skip
    assert r.returncode == code, r.stderr
    assert (tmp_path / "m.json").is_file() and "Traceback" not in r.stderr


def test_a_step_the_physics_cannot_compute_exits_1_with_one_line(tmp_path, capsys):
    dev = device_with(**{"m12: 0.012": "m12: 0.0519", "joint_limits_deg: {theta1: [-60, 150], theta2: [30, 240], "
                         "elbow: [25, 155]}": "joint_limits_deg: none"})  # fmt: skip
    write(tmp_path, dev, "dev.yaml")
    sc = write(tmp_path, "version: 1\ndevice: dev.yaml\ncontroller: {law: free}\nduration: 1.0\ndt: 0.05\n"
                         "sensors: ideal\nstart: {joints_deg: [0, 90], joint_velocity_deg_s: [36000, -36000]}\n"
                         "hand: {stiffness: 0, damping: 0}\n")  # no hand (a spring sampled at 20 Hz is refused)
    err = run_err(capsys, "run", str(sc), "--json", str(tmp_path / "m.json"), code=1)
    assert "simulation failed at t = " in err and "step 1 of 20" in err and "no output written" in err
    err = run_err(capsys, "compare", str(sc), "--json", str(tmp_path / "m.json"), code=1)
    assert "simulation failed in s.yaml: free: " in err and "no output written" in err
    assert sorted(os.listdir(tmp_path)) == ["dev.yaml", "s.yaml"]


# -- progress -------------------------------------------------------------------------------------------------------
class Ticks:
    """A clock that advances a fixed amount per reading (deterministic time for Progress)."""

    def __init__(self, step: float) -> None:
        self.t = 0.0
        self.step = step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


def test_progress_off_a_terminal_is_a_line_every_5_s_by_time():
    out = StringIO()
    p = Progress("long.yaml", 10_000_000, stream=out, clock=Ticks(1.0))
    assert not p.tty and p.every == 5.0
    for done in range(1, 21):  # 20 calls, 1 s apart, very little progress each
        p(done)
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 4 and all(line.startswith("long.yaml: ") and "steps (" in line for line in lines)
    assert "s elapsed, about" in lines[0] and "\r" not in out.getvalue()


def test_progress_on_a_terminal_is_a_bar_with_time_left():
    out = StringIO()
    p = Progress("s.yaml", 100, stream=out, tty=True, clock=Ticks(0.1))
    for done in range(10, 101, 10):
        p(done)
    p.close()
    text = out.getvalue()
    assert text.count("\r") >= 3 and "% " in text and "s left" in text and text.endswith("\n")
    assert "100.0 %" in text


def test_the_cli_progress_reaches_a_non_terminal_stderr(tmp_path, capfd, monkeypatch):
    import pter_lab.report as report

    monkeypatch.setattr(report, "LOG_EVERY", 0.0)  # a line at every check instead of every 5 s
    sc = write(tmp_path, scenario_text(duration="1.0"))
    assert main(["run", str(sc)]) == 0
    err = capfd.readouterr().err
    assert "s.yaml: 1000/1000 steps (100.0 %)" in err and "s.yaml: 500/1000 steps (50.0 %)" in err



def test_the_workspace_check_of_a_very_long_path_takes_bounded_samples():
    from pter_lab.paths.check import MAX_SAMPLES, workspace_problems

    class CountingDevice(Device):
        calls = 0

        def reach_problem(self, x, y):
            CountingDevice.calls += 1
            return super().reach_problem(x, y)

    dev = CountingDevice()
    pts = [[-9.9 if i % 2 else 9.9, -9.9 + 19.8 * i / 59] for i in range(60)]  # 1,170 m of zig-zag
    # a path file that long is refused (MAX_PATH_LENGTH); the sampling stays bounded for any path
    with pytest.raises(InputError, match="at most 50 m long"):
        path_from_dict({"version": 1, "shape": "polyline", "points": pts}, "zigzag")
    from pter_lab.paths import Polyline

    path = Polyline([tuple(p) for p in pts])
    assert path.length > 1000.0
    problems = workspace_problems(path, dev)
    assert problems and problems[0].s_from == 0.0  # it starts 14 m from the base
    bisections = 64 * (2 * len(problems) + 2)  # each edge: ~40 halvings of at most 20 m down to 1e-6 m
    assert CountingDevice.calls <= MAX_SAMPLES + 1 + len(pts) + len(problems) + bisections


def test_bytes_that_are_not_utf8_are_refused_with_their_offset(tmp_path, capsys):
    f = tmp_path / "latin1.yaml"
    f.write_bytes("version: 1\nname: K\xf6ln\n".encode("latin-1"))
    err = run_err(capsys, "paths", "check", str(f))
    assert "latin1.yaml: byte 18: found bytes that are not UTF-8 text" in err
    assert parse_yaml("name: Köln\n".encode(), "upload") == {"name": "Köln"}
    with pytest.raises(InputError, match="upload: byte 7: found bytes that are not UTF-8"):
        parse_yaml(b"name: K\xf6ln\n", "upload")


def _extreme(rng, kind: str) -> float:
    """A number of ``kind``: often an end of its range, else log-uniform (or uniform) inside."""
    b = config.bound(kind)
    r = rng.random()
    if r < 0.15:
        x = b.high
    elif r < 0.3:
        x = b.low
    elif b.low > 0 and b.high / b.low > 100:
        x = math.exp(rng.uniform(math.log(b.low), math.log(b.high)))
    else:
        x = rng.uniform(b.low, b.high)
    x = min(max(x, b.low), b.high)  # exp(log(low)) may round below low
    if b.low_open and x <= b.low:
        x = b.low + max(1e-9, abs(b.low) * 1e-9)
    return x


@settings(max_examples=25, deadline=None)
@given(rng=st.randoms(use_true_random=False))
def test_any_file_inside_the_ranges_runs_or_fails_with_one_line(tmp_path_factory, rng):
    """Devices and scenarios with numbers anywhere in their ranges (ends included): the run
    ends with 0, 1 (a step the physics cannot compute) or 2 (a path outside this device's
    workspace), never a traceback, and a run that ends 0 wrote finite numbers."""
    import json

    from pter_lab.control import LAWS
    from pter_lab.physics.device import ACTUATORS

    tmp = tmp_path_factory.mktemp("fuzz")
    m11, m22 = _extreme(rng, "inertia"), _extreme(rng, "inertia")
    sensors = {"angle_bits": int(_extreme(rng, "angle_bits")), "angle_range_deg": _extreme(rng, "angle_range"),
               "angle_noise_deg": _extreme(rng, "angle_noise"), "velocity_cutoff_hz": _extreme(rng, "cutoff"),
               "force_noise_N": _extreme(rng, "force_noise")}  # fmt: skip
    device = {
        "version": 1, "links": {"l1": _extreme(rng, "length"), "l2": _extreme(rng, "length")},
        "inertia": {"m11": m11, "m22": m22, "m12": rng.uniform(-0.999, 0.999) * math.sqrt(m11 * m22)},
        "joint_limits_deg": rng.choice(["none", "default"]), "sensors": sensors,
        "actuators": {a: {"max_torque": _extreme(rng, "max_torque"), "time_constant": _extreme(rng, "time_constant"),
                          "residual": 0.0} for a in ACTUATORS},
    }  # fmt: skip
    dt = _extreme(rng, "dt")
    coord = [_extreme(rng, "coordinate"), _extreme(rng, "coordinate")]
    scenario = {
        "version": 1, "device": "dev.yaml", "controller": {"law": rng.choice(sorted(LAWS))},
        "duration": dt * rng.randint(1, 20), "dt": dt, "sensors": rng.choice(["ideal", "realistic"]),
        "seed": rng.randint(0, 2**32 - 1),
        "start": {"joints_deg": [30.0, 100.0],
                  "joint_velocity_deg_s": [_extreme(rng, "angular_velocity"), _extreme(rng, "angular_velocity")]},
        "hand": {"stiffness": _extreme(rng, "stiffness"), "damping": _extreme(rng, "damping"),
                 "max_force": _extreme(rng, "force"), "targets": [{"t": 0.0, "at": coord}],
                 "forces": [{"from": 0.0, "to": 3600.0,
                             "constant": [_extreme(rng, "force_component"), _extreme(rng, "force_component")]}]},
    }  # fmt: skip
    if rng.random() < 0.5:
        scenario["path"] = str(REPO / "paths" / "straight_line.yaml")
    (tmp / "dev.yaml").write_text(json.dumps(device))  # JSON is YAML
    if rng.random() < 0.7:  # most runs: a hand the coupling check lets through (else it is refused)
        mass = Device.from_yaml(tmp / "dev.yaml").least_handle_mass()  # b >= k·dt, k·dt² + 2·b·dt <= 2·mass
        k = rng.random() * min(2.0 * mass / (3.0 * dt**2), config.bound("stiffness").high)
        b_lo, b_hi = k * dt, min((2.0 * mass - k * dt**2) / (2.0 * dt), config.bound("damping").high)
        scenario["hand"].update(stiffness=k, damping=b_lo + rng.uniform(0.001, 0.999) * max(0.0, b_hi - b_lo))
    (tmp / "s.yaml").write_text(json.dumps(scenario))
    out = tmp / "m.json"
    stderr = StringIO()
    saved, sys.stderr = sys.stderr, stderr
    saved_out, sys.stdout = sys.stdout, StringIO()
    try:
        code = main(["run", str(tmp / "s.yaml"), "--json", str(out)])
    finally:
        sys.stderr, sys.stdout = saved, saved_out
    err = stderr.getvalue().strip()
    assert code in (0, 1, 2), err
    if code == 0:
        m = json.loads(out.read_text())
        assert all(math.isfinite(v) for v in (*m["final"]["joints_deg"], *m["final"]["joint_velocity_deg_s"]))
        assert m["passivity"]["violations"] == 0 or m["law"] == "active"
    else:
        assert err.count("\n") == 0 and "Traceback" not in err and not out.exists(), err
        assert ("simulation failed" in err) if code == 1 else ("workspace" in err or ": hand." in err), err


def test_text_lines_bound_each_line_and_the_whole_and_drop_one_bom():
    import io

    from pter_lab.config import text_lines

    def lines(data: bytes, limit: int = 100, max_line: int | None = None) -> list[str]:
        return list(text_lines(io.BytesIO(data), "f.csv", "a table", limit, max_line))

    assert lines(b"\xef\xbb\xbfa,b\r\n\xef\xbb\xbfc\n") == ["a,b\r\n", "\ufeffc\n"]  # only the first line's
    assert lines(b"x" * 100) == ["x" * 100] and lines(b"") == []
    with pytest.raises(InputError, match="more than 100 bytes, expected a table of at most 100 bytes"):
        lines(b"x" * 60 + b"\n" + b"y" * 41)
    assert lines(b"abc\n" * 3, max_line=4) == ["abc\n"] * 3
    with pytest.raises(InputError) as info:
        lines(b"abc\nabcde\n", max_line=4)
    assert info.value.field == "line 2" and "a line of more than 4 bytes" in info.value.found
    with pytest.raises(InputError) as info:
        lines(b"ok\n\xff\xfe\n")
    assert (info.value.field, info.value.found) == ("line 2, byte 1", "bytes that are not UTF-8 text")


def test_open_regular_refuses_what_is_not_a_regular_file_unread(tmp_path):
    from pter_lab.config import open_regular

    fifo = tmp_path / "p"
    os.mkfifo(fifo)  # opening it to read would block: it must be refused before
    for f, found in ((fifo, "FIFO"), ("/dev/zero", "device"), (tmp_path, "folder"), (tmp_path / "none", "no such")):
        with pytest.raises(InputError) as info:
            with open_regular(f, str(f), "a table", 10):
                pass
        assert found in info.value.found, info.value
    big = tmp_path / "big"
    big.write_bytes(b"x" * 11)
    with pytest.raises(InputError, match="a file of 11 bytes, expected a table of at most 10 bytes"):
        with open_regular(big, str(big), "a table", 10):
            pass


def test_a_replay_of_a_scenario_the_physics_cannot_compute_is_one_line(tmp_path, capsys):
    """serve --replay runs a scenario before serving; a step it cannot compute is reported as
    `run` reports it (the time and the step), not as a traceback; so in the browser's loader."""
    from pter_lab.replay import load_replay

    dev = device_with(**{"m12: 0.012": "m12: 0.0519", "joint_limits_deg: {theta1: [-60, 150], theta2: [30, 240], "
                         "elbow: [25, 155]}": "joint_limits_deg: none"})  # fmt: skip
    write(tmp_path, dev, "dev.yaml")
    sc = write(tmp_path, "version: 1\ndevice: dev.yaml\ncontroller: {law: free}\nduration: 1.0\ndt: 0.05\n"
                         "sensors: ideal\nstart: {joints_deg: [0, 90], joint_velocity_deg_s: [36000, -36000]}\n"
                         "hand: {stiffness: 0, damping: 0}\n")  # no hand (a spring sampled at 20 Hz is refused)
    with pytest.raises(InputError) as info:
        load_replay(sc)
    assert "a run that fails at t = 0 s (step 1 of 20" in info.value.found
    err = run_err(capsys, "serve", "--replay", str(sc), "--port", "0")
    assert "a run that fails at t = 0 s" in err and "see pter-lab run" in err


def test_serve_refuses_a_translator_the_scenario_law_does_not_take(capsys):
    err = run_err(capsys, "serve", "--scenario", str(REPO / "scenarios" / "free_drag.yaml"), "--translator", "cone")
    assert "--translator" in err and "law 'free' takes none" in err


@pytest.mark.parametrize("flag", ["--laws", "--translators"])
def test_compare_refuses_an_empty_list_of_names(tmp_path, capsys, flag):
    sc = write(tmp_path, scenario_text())
    err = run_err(capsys, "compare", str(sc), flag, " , ")
    assert flag in err and "one or more comma-separated names" in err


def test_a_missing_start_says_what_to_write(tmp_path, capsys):
    sc = write(tmp_path, scenario_text(start="DROP"))
    err = run_err(capsys, "run", str(sc))
    assert "start: found nothing" in err and "start: {handle: [x, y]}" in err and "joints_deg" in err


@pytest.mark.parametrize("key", ["stiffness", "damping", "max_force"])
def test_a_hand_arm_value_beside_a_simulated_user_is_refused_not_ignored(tmp_path, capsys, key):
    """A follower's arm is its own (user.params): a `hand:` value there had been read and then
    had no effect on the run."""
    sc = write(tmp_path, scenario_text(hand=f"{{{key}: 300}}", user="{model: follower, seed: 1}"))
    err = run_err(capsys, "run", str(sc))
    assert f"hand.{key}: found 300" in err and f"user.params.{key}" in err


def test_a_scenario_with_a_user_writes_no_hand_block_and_reads_back_the_same(tmp_path):
    from pter_lab.scenario import Scenario

    sc = Scenario.from_yaml(write(tmp_path, scenario_text(hand="DROP", user="{model: follower, seed: 1}")))
    data = sc.to_dict()
    assert "hand" not in data and data["user"]["seed"] == 1
    back = tmp_path / "back.yaml"
    sc.save(back)
    again = Scenario.from_yaml(back)
    assert again.user == sc.user and again.hand == sc.hand


def test_messages_show_control_and_format_characters_escaped(tmp_path, capsys):
    # an unknown key (or a file name) is the user's text: ESC sequences cleared the terminal,
    # a carriage return overwrote the message, a newline broke the one line, U+202E reversed it
    p = tmp_path / "p.yaml"
    p.write_text('version: 1\nshape: circle\ncenter: [0, 0.35]\nradius: 0.1\n"\\e[2J\\e[31mRED\\r\\u202eX\\nY": 1\n')
    err = run_err(capsys, "paths", "check", str(p))
    assert "\\x1b[2J\\x1b[31mRED\\r\\u202eX\\nY: found an unknown key" in err
    assert "\n" not in err.strip() and not any(c in err for c in "\x1b\r\u202e")


def test_numpy_scalars_are_numbers_and_integers_for_the_python_api():
    """The API is handed numpy's scalars (a sweep's array element): float32/int64 are numbers,
    int64 an integer (returned as a Python int); numpy's bool is no number, as bool is not."""
    import numpy as np

    from pter_lab.control import make_law

    assert config.check_number(np.float32(0.5), "api", "x") == 0.5
    assert type(config.check_number(np.int64(3), "api", "x")) is float
    got = config.check_integer(np.int64(2**62), "api", "seed", minimum=0)
    assert got == 2**62 and type(got) is int
    with pytest.raises(InputError, match="an integer"):
        config.check_integer(np.float64(3.0), "api", "seed")
    for flag in (True, np.bool_(True)):
        with pytest.raises(InputError, match="a number"):
            config.check_number(flag, "api", "x")
    law = make_law("damping", Device(), None, {"normal_damping": np.float32(2.0), "lag_compensation": np.int64(1)})
    assert law.p["normal_damping"] == 2.0 and law.lag_compensation


@pytest.mark.parametrize("start, field", [("{joints_deg: [90, 270]}", "start.joints_deg"),
                                          ("{joints_deg: [10, 10]}", "start.joints_deg"),
                                          ("{handle: [0, 0.6]}", "start.handle")])  # fmt: skip
def test_a_start_where_the_jacobian_is_singular_is_refused(tmp_path, capsys, start, field):
    """With no joint limits the arm may start stretched out or folded onto the base: the laws
    that invert J would ask for millions of N·m there."""
    dev = device_with(**{"joint_limits_deg: {theta1: [-60, 150], theta2: [30, 240], elbow: [25, 155]}":
                         "joint_limits_deg: none"})  # fmt: skip
    write(tmp_path, dev, "dev.yaml")
    sc = write(tmp_path, scenario_text(device="dev.yaml", start=start, path="DROP", hand="DROP",
                                       controller="{law: force}"))  # fmt: skip
    err = run_err(capsys, "run", str(sc))
    assert f"{field}: found" in err and "the Jacobian is singular there" in err


def test_an_apparent_mass_between_none_and_its_least_is_refused_everywhere(tmp_path, capsys):
    """impedance's `mass` is 0 or >= 1e-4 kg: in a batch's per-member arrays (any numpy type)
    and in a random sweep's range, which would draw values between (the scalar engine then
    stopped mid-study and the batch engine picked such a candidate)."""
    from dataclasses import replace

    import numpy as np

    from pter_lab.batch.session import BatchSession

    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_base_arc.yaml")
    for params, found in (({"mass": [1e-300, 0.0]}, "mass[0]: found 1e-300"),
                          ({"mass": np.float32(1e-30)}, "mass[0]: found 1.0000000031710769e-30"),
                          ({"estimator": [0.0, 0.5]}, "estimator[1]: found 0.5")):  # fmt: skip
        with pytest.raises(InputError, match=re.escape(found)):
            BatchSession.from_scenarios([replace(sc, seed=s) for s in range(2)], law="impedance",
                                        translator="cone", params=params)  # fmt: skip
    study = write(tmp_path, f"version: 1\npaths: [{REPO / 'paths' / 'straight_line.yaml'}]\nusers: 3\nduration: 0.05\n"
                            "conditions: [{law: free}]\nsweep: {law: impedance, random: {samples: 4, ranges: "
                            "{mass: [0, 0.0004]}}}\n", "st.yaml")  # fmt: skip
    err = run_err(capsys, "study", str(study), "--out", str(tmp_path / "o"))
    assert "sweep.random.ranges.mass: found [0, 0.0004], expected a range that draws no value in (0, 0.0001)" in err


def test_the_force_laws_speed_is_minus_1_or_a_speed_never_another_negative(tmp_path, capsys):
    """−1 is a flag (the path file's speed), not a point of the scale: −0.5 ran as −1 did. Refused
    in a file, a batch member, a study condition and a random sweep range; −1 and 0.2 run."""
    from dataclasses import replace

    from pter_lab.batch.session import BatchSession

    def with_speed(v: str) -> Path:
        return write(tmp_path, scenario_text(controller=f"{{law: force, translator: cone, params: {{speed: {v}}}}}"))

    err = run_err(capsys, "run", str(with_speed("-0.5")))
    assert "controller.params.speed: found -0.5, expected -1 (the path file's speed) or a value in [0, 1] m/s" in err
    for ok in ("-1", "0.2", "0"):
        assert main(["run", str(with_speed(ok))]) == 0
    capsys.readouterr()
    sc = Scenario.from_yaml(with_speed("-1"))
    with pytest.raises(InputError, match=re.escape("speed[1]: found -0.01, expected -1 (the path file's speed)")):
        BatchSession.from_scenarios([replace(sc, seed=s) for s in range(2)], law="force", translator="cone",
                                    params={"speed": [-1.0, -0.01]})  # fmt: skip
    head = f"version: 1\npaths: [{REPO / 'paths' / 'straight_line.yaml'}]\nusers: 3\nduration: 0.05\n"
    study = write(tmp_path, head + "conditions: [{law: force, params: {speed: [-1, -0.3]}}]\n", "st.yaml")
    assert "speed[1]: found -0.3, expected -1 (the path file's speed)" in run_err(capsys, "study", str(study))
    study = write(tmp_path, head + "conditions: [{law: free}]\nsweep: {law: force, random: {samples: 4, ranges: "
                                   "{speed: [-1, 0.3]}}}\n", "st.yaml")  # fmt: skip
    err = run_err(capsys, "study", str(study), "--out", str(tmp_path / "o"))
    assert ("sweep.random.ranges.speed: found [-1, 0.3], expected a range within [0, 1] (-1 is a flag, the path "
            "file's speed: put it on a `grid:`)") in err, err


@pytest.mark.parametrize("name", ['"   "', '"\\u3164"'])
def test_a_device_name_that_shows_nothing_is_refused(tmp_path, capsys, name):
    write(tmp_path, device_with(**{"name: P-TER (illustrative parameters)": f"name: {name}"}), "dev.yaml")
    sc = write(tmp_path, scenario_text(device="dev.yaml"))
    assert "dev.yaml: name: found" in run_err(capsys, "run", str(sc))
