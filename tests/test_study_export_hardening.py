"""`pter-lab study export` against hostile results files and --out targets; the report's
escaping of user-supplied names; per-path statistics of path files that share a stem."""

from __future__ import annotations

import csv
import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pter_lab.cli import main
from pter_lab.config import Fields, load_yaml
from pter_lab.study.outputs import md_text, path_keys
from pter_lab.study.run import run_study
from pter_lab.study.spec import METRICS, StudySpec
from pter_lab.study.trials import digest, freeze

REPO = Path(__file__).resolve().parent.parent
PATHS = REPO / "paths"


def _run(tmp: Path, d: dict) -> Path:
    out = tmp / "run"
    run_study(StudySpec.from_fields(Fields(d, str(tmp / "study.yaml"))), out, progress=False)
    return out


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A tiny study (2 users × free and impedance × 1 path, 0.05 s); its path file copied beside it."""
    tmp = tmp_path_factory.mktemp("export")
    shutil.copy(PATHS / "offset_circle.yaml", tmp / "pa.yaml")
    d = {"version": 1, "name": "tiny", "paths": [str(tmp / "pa.yaml")], "users": 2, "duration": 0.05,
         "conditions": [{"law": "free"}, {"law": "impedance", "translator": "cone", "params": {"stiffness": 1000}}],
         "baseline": "free"}  # fmt: skip
    out = _run(tmp, d)
    with open(out / "results.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return tmp, out / "results.csv", rows


def _write(file: Path, rows: list[dict], columns: list[str] | None = None, before: str = "") -> Path:
    buf = io.StringIO()
    w = csv.DictWriter(buf, columns or list(rows[0]), lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    file.write_text(before + buf.getvalue(), encoding="utf-8")
    return file


def _export(capsys, results, row, out) -> tuple[int, str]:
    capsys.readouterr()
    code = main(["study", "export", str(results), str(row), "--out", str(out)])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def _impedance_row(rows: list[dict]) -> int:
    return next(int(r["row"]) for r in rows if r["law"] == "impedance")


# -- --out -------------------------------------------------------------------------------------------
def test_out_may_not_be_the_results_file(study, capsys, tmp_path):
    _, results, _ = study
    keep = tmp_path / "keep.csv"
    shutil.copy(results, keep)
    before = keep.read_bytes()
    code, err = _export(capsys, keep, 0, keep)
    assert code == 2 and "--out" in err and "results file" in err
    assert keep.read_bytes() == before
    link = tmp_path / "link.csv"
    link.symlink_to(keep)
    code, err = _export(capsys, keep, 0, link)
    assert code == 2 and "results file" in err and keep.read_bytes() == before and link.is_symlink()


def test_out_may_not_be_the_rows_path_file_or_device_file(study, capsys, tmp_path):
    tmp, results, rows = study
    pa = tmp_path / "pa.yaml"
    dev = tmp_path / "dev.yaml"
    shutil.copy(tmp / "pa.yaml", pa)
    shutil.copy(REPO / "pter_lab" / "data" / "pter.yaml", dev)
    dev_digest = digest(freeze(load_yaml(dev)[0]))  # as a study on that device writes it
    csv_file = _write(tmp_path / "r.csv", [dict(r, path_file=str(pa), device=str(dev), device_digest=dev_digest)
                                           for r in rows])  # fmt: skip
    saved = pa.read_bytes(), dev.read_bytes()
    (tmp_path / "sub").mkdir()
    for out in (pa, os.path.join(str(tmp_path), "sub", "..", "pa.yaml"), dev):
        code, err = _export(capsys, csv_file, 0, out)
        assert code == 2 and "--out" in err and ("path file" in err or "device file" in err), err
    assert (pa.read_bytes(), dev.read_bytes()) == saved
    # and a good --out still works: the scenario names both files relative to itself
    code, _ = _export(capsys, csv_file, 0, tmp_path / "trial.yaml")
    text = (tmp_path / "trial.yaml").read_text()
    assert code == 0 and "path: pa.yaml" in text and "device: dev.yaml" in text


def test_out_may_not_be_a_folder_or_a_device(study, capsys, tmp_path):
    _, results, _ = study
    code, err = _export(capsys, results, 0, tmp_path)
    assert code == 2 and "a folder" in err
    code, err = _export(capsys, results, 0, "/dev/null")
    assert code == 2 and "--out: found '/dev/null' (not a regular file)" in err


def test_a_row_that_does_not_load_leaves_an_existing_out_as_it_was(study, capsys, tmp_path):
    _, results, rows = study
    bad = _write(tmp_path / "bad.csv", [dict(r, duration="nan") for r in rows])
    out = tmp_path / "mine.yaml"
    out.write_text("# my own scenario\n", encoding="utf-8")
    code, err = _export(capsys, bad, 0, out)
    assert code == 2 and "row 0, column duration" in err
    assert out.read_text() == "# my own scenario\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "mine.yaml"]  # no temporary file left


# -- reading the results file ------------------------------------------------------------------------------
@pytest.mark.parametrize("column", ["phase", "condition", "law", "row", "user.speed"])
def test_a_missing_column_is_named(study, capsys, tmp_path, column):
    _, _, rows = study
    f = _write(tmp_path / "r.csv", rows, [c for c in rows[0] if c != column])
    code, err = _export(capsys, f, 0, tmp_path / "x.yaml")
    assert code == 2 and f"no column '{column}'" in err and str(f) in err
    assert not (tmp_path / "x.yaml").exists()


@pytest.mark.parametrize(
    "column, value, impedance, expected",
    [
        ("param.stiffness", "abc", True, "expected a number"),
        ("param.stiffness", "nan", True, "expected a finite number"),
        ("param.stiffness", "1e308", True, "expected a number <="),
        ("user.speed", "nan", False, "expected a finite number"),
        ("user.delay", "1e308", False, "expected"),
        ("duration", "nan", False, "expected a finite number"),
        ("dt", "-1", False, "expected a number >="),
        ("law", "bogus", False, "expected one of: free"),
        ("translator", "bogus", True, "expected one of: cone"),
        ("condition", "free\nsecond line", False, "one line"),
        ("device", "../../etc/passwd", False, "absolute device file"),
        ("user_seed", "-3", False, "expected an integer from 0"),
        ("user", "1.5", False, "expected an integer"),
        ("sensors", "bogus", False, "expected one of: realistic, ideal"),
        ("sensor_seed", "99999999999", False, "expected an integer <="),
        ("phase", "x", False, "expected one of: main, train"),  # (it was taken as it was)
        ("path_digest", "", False, "found an empty cell, expected the digest of the path file"),  # (skipped)
    ],
)  # fmt: skip
def test_a_bad_value_is_exit_2_naming_the_file_row_and_column(study, capsys, tmp_path, column, value, impedance,
                                                               expected):  # fmt: skip
    _, _, rows = study
    n = _impedance_row(rows) if impedance else 0
    changed = [dict(r) for r in rows]
    changed[n][column] = value
    f = _write(tmp_path / "r.csv", changed)
    code, err = _export(capsys, f, n, tmp_path / "x.yaml")
    assert code == 2, err
    assert err.startswith(f"pter-lab: error: {f}: row {n}, column {column}: found ") and expected in err, err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.yaml").exists()


def test_a_device_or_path_file_that_is_not_one_is_refused_without_its_contents(study, capsys, tmp_path):
    _, _, rows = study
    secret = tmp_path / "secret.txt"
    secret.write_text("TOPSECRET_KEY: hunter2\n", encoding="utf-8")
    targets = [str(secret)] + (["/etc/passwd"] if os.path.isfile("/etc/passwd") else [])
    for target in targets:
        for column in ("device", "path_file"):
            f = _write(tmp_path / "r.csv", [dict(r, **{column: target}) for r in rows])  # every row names it
            code, err = _export(capsys, f, 0, tmp_path / "x.yaml")
            assert code == 2 and f"row 0, column {column}: found '{target}'" in err, err
            assert "TOPSECRET" not in err and "hunter2" not in err and "root:" not in err, err
            assert not (tmp_path / "x.yaml").exists()


def test_a_device_file_that_only_some_rows_name_is_refused(study, capsys, tmp_path):
    _, _, rows = study
    dev = tmp_path / "dev.yaml"
    shutil.copy(REPO / "pter_lab" / "data" / "pter.yaml", dev)
    changed = [dict(r) for r in rows]
    changed[1]["device"] = str(dev)
    changed[1]["device_digest"] = digest(freeze(load_yaml(dev)[0]))  # as a study on that device writes it
    f = _write(tmp_path / "r.csv", changed)
    code, err = _export(capsys, f, 1, tmp_path / "x.yaml")
    assert code == 2 and "row 1, column device: found" in err and "the one device every row" in err, err


def test_a_bom_before_the_header_is_read(study, capsys, tmp_path):
    _, results, rows = study
    f = _write(tmp_path / "bom.csv", rows, before="\ufeff")
    assert _export(capsys, f, 1, tmp_path / "a.yaml")[0] == 0
    assert _export(capsys, results, 1, tmp_path / "b.yaml")[0] == 0
    assert (tmp_path / "a.yaml").read_text() == (tmp_path / "b.yaml").read_text()


def test_an_empty_file_or_a_header_alone_says_so(study, capsys, tmp_path):
    _, results, _ = study
    empty = tmp_path / "empty.csv"
    empty.write_text("", encoding="utf-8")
    code, err = _export(capsys, empty, 0, tmp_path / "x.yaml")
    assert code == 2 and f"{empty}: found an empty file, expected a results.csv" in err
    head = tmp_path / "head.csv"
    head.write_text(results.read_text(encoding="utf-8").splitlines()[0] + "\n", encoding="utf-8")
    code, err = _export(capsys, head, 0, tmp_path / "x.yaml")
    assert code == 2 and "no data rows" in err and ".. -1" not in err


def test_a_short_row_is_named_by_its_line(study, capsys, tmp_path):
    _, results, _ = study
    f = tmp_path / "short.csv"
    f.write_text(results.read_text(encoding="utf-8").splitlines()[0] + "\n0,main,0\n", encoding="utf-8")
    code, err = _export(capsys, f, 0, tmp_path / "x.yaml")
    assert code == 2 and "line 2: found a row of 3 cells" in err


def test_a_device_file_as_results_is_refused_unread(capsys, tmp_path):
    code, err = _export(capsys, "/dev/zero", 0, tmp_path / "x.yaml")
    assert code == 2 and "/dev/zero: found a device file, expected a regular file" in err


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_as_results_is_refused_without_waiting(tmp_path):
    fifo = tmp_path / "results.csv"
    os.mkfifo(fifo)
    p = subprocess.run([sys.executable, "-m", "pter_lab.cli", "study", "export", str(fifo), "0", "--out",
                        str(tmp_path / "x.yaml")], capture_output=True, text=True, timeout=60)  # fmt: skip
    assert p.returncode == 2 and "FIFO" in p.stderr and "Traceback" not in p.stderr



def test_a_fifo_as_summary_beside_the_results_is_not_waited_on(study, tmp_path):
    """`study export` reads the summary.json beside the results (which software made them), and a
    study's default --out check reads the folder's: a FIFO there hung both; it is passed over."""
    _, results, _ = study
    d = tmp_path / "d"
    d.mkdir()
    shutil.copy(results, d / "results.csv")
    os.mkfifo(d / "summary.json")
    p = subprocess.run([sys.executable, "-m", "pter_lab.cli", "study", "export", str(d / "results.csv"), "0",
                        "--out", str(tmp_path / "x.yaml")], capture_output=True, text=True, timeout=60)  # fmt: skip
    assert p.returncode == 0 and (tmp_path / "x.yaml").is_file(), p.stderr
    study_file = tmp_path / "tiny.yaml"
    study_file.write_text("version: 1\nname: t\npaths: [%s]\nusers: 1\nduration: 0.01\nconditions: [{law: free}]\n"
                          % (PATHS / "offset_circle.yaml"), encoding="utf-8")  # fmt: skip
    default_out = tmp_path / "out" / "tiny"
    default_out.mkdir(parents=True)
    os.mkfifo(default_out / "summary.json")
    env = {**os.environ, "PYTHONPATH": str(REPO)}  # this checkout's code, run from another folder
    p = subprocess.run([sys.executable, "-m", "pter_lab.cli", "study", str(study_file), "--quiet"], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert p.returncode == 2 and "summary.json" in p.stderr and "Traceback" not in p.stderr, p.stderr

def test_export_reads_the_summary_beside_the_results_once(study, tmp_path, capsys, monkeypatch):
    """The study file an export may not overwrite and the note on the code that computed the
    rows both come from the summary.json beside the results: read once, not once for each."""
    from pter_lab.study import export, runner

    _, results, _ = study
    reads = []
    read = export.read_summary
    monkeypatch.setattr(export, "read_summary", lambda folder: reads.append(Path(folder)) or read(folder))
    monkeypatch.setattr(runner, "code_fingerprint", lambda: ("9.9", "0123456789abcdef"))
    code, err = _export(capsys, results, 1, tmp_path / "x.yaml")
    assert code == 0 and err.count("\n") == 1 and "this is pter-lab 9.9 with code 0123456789abcdef" in err, err
    assert reads == [results.parent]


def test_export_through_a_link_to_the_results_still_keeps_the_study_file(study, tmp_path, capsys):
    """The summary is read beside the results a link points to: it was read beside the link,
    found none, and the study file that made the results was overwritten with exit 0."""
    tmp, results, _ = study
    (tmp_path / "elsewhere").mkdir()
    link = tmp_path / "elsewhere" / "results.csv"
    link.symlink_to(results)
    code, err = _export(capsys, link, 0, tmp / "study.yaml")
    assert code == 2 and "the study file" in err and str(results.parent / "summary.json") in err, err
    assert not (tmp / "study.yaml").exists()


# -- the report ------------------------------------------------------------------------------------------
NAME = "<img src=x onerror=alert(1)> | pipe"
BASE = "<script>x</script> | a"
ODD = "two lines `code` [x](javascript:1) *b*"  # a newline is refused at load (one line of text)


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    """A study with HTML and Markdown in its names and two path files that share a stem."""
    tmp = tmp_path_factory.mktemp("report")
    for folder, src in (("pa", "offset_circle.yaml"), ("pb", "straight_line.yaml")):
        (tmp / folder).mkdir()
        shutil.copy(PATHS / src, tmp / folder / "arc.yaml")
    d = {"version": 1, "name": NAME, "paths": [str(tmp / "pa" / "arc.yaml"), str(tmp / "pb" / "arc.yaml")],
         "users": 3, "duration": 0.1, "baseline": BASE,
         "conditions": [{"law": "free", "name": BASE}, {"law": "damping", "name": ODD}, {"law": "active"}]}  # fmt: skip
    out = _run(tmp, d)
    with open(out / "results.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return out, rows, (out / "report.md").read_text(encoding="utf-8"), json.loads((out / "summary.json").read_text())


def _unescaped_pipes(line: str) -> int:
    return len(re.findall(r"(?<!\\)\|", line))


def test_names_in_the_report_are_escaped(hostile):
    _, _, report, _ = hostile
    assert report.startswith("# Study: &lt;img src=x onerror=alert(1)&gt; \\| pipe\n")
    assert "<img" not in report and "<script" not in report and "</script>" not in report
    assert "| &lt;script&gt;x&lt;/script&gt; \\| a |" in report
    assert "| two lines \\`code\\` \\[x\\](javascript:1) \\*b\\* |" in report
    assert "against &lt;script&gt;x&lt;/script&gt; \\| a, Holm-corrected" in report  # no code span to break out of
    assert "`" not in report.replace("\\`", "").replace("`active`", "")


def test_table_rows_have_as_many_cells_as_their_header(hostile):
    _, _, report, _ = hostile
    for block in report.split("\n\n"):
        lines = [ln for ln in block.splitlines() if ln.startswith("|")]
        if lines:
            assert {_unescaped_pipes(ln) for ln in lines} == {_unescaped_pipes(lines[0])}, block


def test_md_text_leaves_plain_names_alone_and_escapes_the_rest():
    for plain in ("free", "impedance+cone stiffness=1000 damping=30", "velocity_field+naive", "base_arc",
                  "sweep impedance+cone stiffness=6000 damping=120", "passive laws vs the active twin",
                  "Arc about the base, r = 0.40 m", "in 2 processes (tcp://127.0.0.1:8786)"):  # fmt: skip
        assert md_text(plain) == plain
    assert md_text("a & b <i>") == "a &amp; b &lt;i&gt;"
    assert md_text("x\\|y") == "x\\\\\\|y"  # a backslash cannot un-escape the pipe
    assert md_text("a\r\nb\tc\x1b[31m\ud800") == "a  b c\ufffd\\[31m\ufffd"
    assert md_text("arc\u202ecri\u200b") == "arc\ufffdcri\ufffd"  # a bidi override reversed the row shown


def test_md_text_opens_no_emphasis_strikethrough_or_autolink():
    """What a CommonMark renderer with GitHub's tables and strikethrough makes of a hostile
    name in a table cell: its text, literally, and no element (autolinks, an extension this
    renderer lacks, are checked on the text: their ``www.`` and ``https:`` are escaped; an
    e-mail address stays a link to itself under GitHub's renderer, which nothing stops)."""
    import markdown_it  # markdown-it-py: installed with viser (through rich)

    md = markdown_it.MarkdownIt("commonmark").enable(["table", "strikethrough"])
    name = "SUM(A1) _u_ ~~s~~ ~t~ *b* __c__ [l](x) `k` <i>"
    html_out = md.render(f"| {md_text(name)} |\n|---|\n")
    assert html_out.count("<th>") == 1 and "SUM(A1) _u_ ~~s~~ ~t~ *b* __c__ [l](x) `k` &lt;i&gt;" in html_out
    for tag in ("<em>", "<strong>", "<s>", "<del>", "<a ", "<code>", "<i>"):
        assert tag not in html_out, tag
    assert md_text("www.evil.example https://x.example/a ftp://y.example mail@x.example tcp://h:1") == (
        "www\\.evil.example https\\://x.example/a ftp\\://y.example mail@x.example tcp://h:1")


def test_compare_table_shows_a_file_name_literally(tmp_path, capsys):
    # a scenario's file name is the first cell of compare's Markdown table: `|` split the row,
    # `<script>` and ESC reached stdout as they were
    sc = tmp_path / "a|b<script>\x1b[2J.yaml"
    text = (REPO / "scenarios" / "lock_holds.yaml").read_text().replace("path: ../paths/", f"path: {PATHS}/")
    sc.write_text(text.replace("duration: 3.0", "duration: 0.05"))
    assert main(["compare", str(sc)]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if "script" in line)
    assert "a\\|b&lt;script&gt;\ufffd\\[2J" in row and "\x1b" not in row


def test_two_path_files_with_one_stem_keep_their_own_statistics(hostile):
    _, rows, report, summary = hostile
    assert summary["paths"] == ["pa/arc", "pb/arc"]
    for m, (col, scale, _) in METRICS.items():
        per = summary["metrics"][m]["per_path"]
        assert list(per) == ["pa/arc", "pb/arc"]
        for key, folder in (("pa/arc", "pa"), ("pb/arc", "pb")):
            vals = {}
            for r in rows:
                if r["phase"] == "main" and r["condition"] == "active" and Path(r["path_file"]).parent.name == folder:
                    if r[col] != "":
                        vals.setdefault(r["user"], []).append(float(r[col]) * scale)
            want = float(np.mean([np.mean(v) for v in vals.values()]))
            assert per[key]["active"]["mean"] == pytest.approx(want, rel=1e-12), (m, key)
    rms = summary["metrics"]["rms_error_mm"]["per_path"]
    assert rms["pa/arc"]["active"]["mean"] != rms["pb/arc"]["active"]["mean"]
    assert "| condition | pa/arc | pb/arc |" in report
    assert "(pa/arc, pb/arc)" in report


def test_path_keys_are_stems_unless_stems_repeat():
    assert path_keys(["/s/paths/base_arc.yaml", "/s/paths/square.yaml"]) == ["base_arc", "square"]
    assert path_keys(["/a/pa/arc.yaml", "/a/pb/arc.yaml", "/a/x.yaml"]) == ["pa/arc", "pb/arc", "x"]
    assert path_keys(["/a/p/arc.yaml", "/b/p/arc.yaml", "/c/arc.yml"]) == ["arc (0)", "arc (1)", "c/arc"]
    keys = path_keys(["/a/p/arc.yaml", "/b/p/arc.yaml", "/c/arc (0).yaml"])
    assert len(set(keys)) == 3


# -- what export refuses, found by an attacker pass -----------------------------------------------------
def test_export_refuses_the_study_flags_it_would_ignore(study, capsys, tmp_path):
    _, results, _ = study
    for extra in (["--duration", "5"], ["--users", "3"], ["--workers", "3"], ["--quiet"], ["--engine", "batch"]):
        capsys.readouterr()
        code = main(["study", "export", str(results), "0", "--out", str(tmp_path / "t.yaml"), *extra])
        err = capsys.readouterr().err
        assert code == 2 and f"{extra[0]}: found" in err and "no study flag with `study export`" in err, err
    assert not (tmp_path / "t.yaml").exists()


def test_export_reads_the_row_number_as_the_row_column_writes_it(study, capsys, tmp_path):
    _, results, rows = study
    for row in ("01", "1.0", "+1", "1_0", "-1"):
        code, err = _export(capsys, results, row, tmp_path / "t.yaml")
        assert code == 2 and f"ROW: found {row!r}, expected a row number as in the `row` column" in err, err
    # two rows numbered alike (an edited file): which one is meant is not guessed
    twice = _write(tmp_path / "r.csv", rows + [dict(rows[2], row="1")])
    code, err = _export(capsys, twice, 1, tmp_path / "t.yaml")
    assert code == 2 and "row 1: found two rows numbered so" in err


def test_export_writes_only_a_scenario_file_the_replayers_read(study, capsys, tmp_path):
    _, results, _ = study
    code, err = _export(capsys, results, 0, tmp_path / "t.txt")
    assert code == 2 and "--out: found" in err and "ending in .yaml or .yml" in err
    assert _export(capsys, results, 0, tmp_path / "t.YML")[0] == 0


def test_export_refuses_an_unknown_user_column_and_underscored_numbers(study, capsys, tmp_path):
    _, results, rows = study
    bogus = _write(tmp_path / "u.csv", [dict(r, **{"user.bogus": "1"}) for r in rows])
    code, err = _export(capsys, bogus, 0, tmp_path / "t.yaml")
    assert code == 2 and "user.bogus: found an unknown column" in err
    under = _write(tmp_path / "d.csv", [dict(r, duration="0_05") for r in rows])
    code, err = _export(capsys, under, 0, tmp_path / "t.yaml")
    assert code == 2 and "duration: found '0_05', expected a number" in err, err
