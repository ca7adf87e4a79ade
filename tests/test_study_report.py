"""The study report's per-path tables and its passivity-gap table, recomputed from results.csv."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest
from test_study import spec_of, study_dict

from pter_lab.study.outputs import passivity_gap
from pter_lab.study.run import run_study


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    out = tmp_path_factory.mktemp("gap")
    d = study_dict(users=3, duration=0.2, conditions=[{"law": "free"}, {"law": "damping"}, {"law": "active"}])
    summary = run_study(spec_of(d), out, progress=False)
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return summary, rows, (out / "report.md").read_text()


def _mean_mm(rows, cond, path_stem):
    v = [1e3 * float(r["path_error_m.rms"]) for r in rows
         if r["phase"] == "main" and r["condition"] == cond and Path(r["path_file"]).stem == path_stem]  # fmt: skip
    assert v
    return float(np.mean(v))


def test_per_path_table_holds_each_paths_mean_over_users(ran):
    summary, rows, report = ran
    for p in summary["paths"]:
        for c in ("free", "damping", "active"):
            e = summary["metrics"]["rms_error_mm"]["per_path"][p][c]
            assert e["mean"] == pytest.approx(_mean_mm(rows, c, p), rel=1e-12)
    section = report.split("## Per path: RMS path error (mm)")[1].split("##")[0]
    row = next(line for line in section.splitlines() if line.startswith("| damping |"))
    cells = [c.strip() for c in row.strip("|").split("|")][1:]
    for p, cell in zip(summary["paths"], cells):
        assert float(cell.split()[0]) == pytest.approx(_mean_mm(rows, "damping", p), abs=0.005)


def test_passivity_gap_is_the_best_non_active_mean_over_the_twins(ran):
    summary, rows, report = ran
    for p in summary["paths"]:
        best, mean, ratio = passivity_gap(summary, p)
        means = {c: _mean_mm(rows, c, p) for c in ("free", "damping")}
        assert best == min(means, key=means.get) and mean == pytest.approx(means[best], rel=1e-12)
        assert ratio == pytest.approx(means[best] / _mean_mm(rows, "active", p), rel=1e-12)
        line = re.search(rf"^\| {p} \| {re.escape(best)} \| [0-9.]+ \| ([0-9.]+)× \|$", report, re.M)
        assert line and float(line.group(1)) == pytest.approx(ratio, abs=0.005)


def test_no_gap_table_without_an_active_twin():
    summary = {"conditions": [{"name": "free", "law": "free"}],
               "metrics": {"rms_error_mm": {"per_path": {"p": {"free": {"mean": 1.0}}}}}}  # fmt: skip
    assert passivity_gap(summary, "p") is None


def _tool(name: str):
    import importlib.util

    file = Path(__file__).parents[1] / "tools" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, file)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_compare_results_finds_the_one_changed_cell_and_the_missing_row(ran, tmp_path, capsys):
    summary, rows, _ = ran
    tool = _tool("compare_results")
    a = tmp_path / "a.csv"
    b = tmp_path / "b.csv"
    cols = list(rows[0])
    changed = [dict(r) for r in rows]
    target = next(i for i, r in enumerate(changed) if r["condition"] == "damping")
    x = float(changed[target]["path_error_m.rms"])
    changed[target]["path_error_m.rms"] = repr(x * (1 + 3e-6))
    for file, data in ((a, rows), (b, changed[:-1])):
        with open(file, "w", newline="") as fh:
            w = csv.DictWriter(fh, cols, lineterminator="\n")
            w.writeheader()
            w.writerows(data)
    assert tool.main([str(a), str(a)]) == 0
    out = tool.compare(*tool.pair(a, b))
    assert out["main", "damping"]["differ"] == 1 and out["main", "free"]["differ"] == 0
    assert out["main", "damping"]["worst"]["path_error_m.rms"] == pytest.approx(3e-6 / (1 + 3e-6), rel=1e-9)
    assert tool.main([str(a), str(b)]) == 1  # the last row is missing from b
    assert "1 only in the first" in capsys.readouterr().out
    assert tool.main([str(a), str(tmp_path / "none.csv")]) == 2


def test_a_report_over_few_users_says_the_smallest_p_its_test_can_give():
    """The note's bound is scipy's own: n differences of one sign give exactly 2/2^n."""
    import numpy as np

    from pter_lab.study.outputs import FEW_USERS, _few_users_lines
    from pter_lab.study.stats import wilcoxon_p

    for n in range(3, FEW_USERS):
        assert wilcoxon_p(np.arange(1.0, n + 1)) == 2.0 / 2**n
        text = _few_users_lines(n, 4)[1]
        assert f"n = {n}" in text and f"{2.0 / 2**n:.3g}" in text and f"{min(1.0, 4 * 2.0 / 2**n):.3g}" in text
    assert "no difference can be significant" in _few_users_lines(3, 4)[1]
    assert _few_users_lines(FEW_USERS, 4) == []


def test_the_caution_also_comes_when_many_conditions_keep_holm_above_005():
    from pter_lab.study.outputs import FEW_USERS, _few_users_lines

    # 10 users: the smallest Wilcoxon p is 2/1024; across 26 conditions Holm cannot go below 0.0508
    assert _few_users_lines(FEW_USERS, 25) == []
    text = _few_users_lines(FEW_USERS, 26)[1]
    assert "no difference can be significant at 0.05" in text and "0.0508" in text and "compare fewer" in text


def test_the_report_names_the_holm_family_and_the_conditions_short_of_users(tmp_path):
    # free2 is free again: its differences are all zero, so no test, and Holm counts 2 conditions
    d = study_dict(users=3, duration=0.2, sensors="ideal",
                   conditions=[{"law": "free"}, {"name": "free2", "law": "free"}, {"law": "damping"},
                               {"law": "impedance", "translator": "cone"}])  # fmt: skip
    summary = run_study(spec_of(d), tmp_path, progress=False)
    report = (tmp_path / "report.md").read_text()
    e = summary["metrics"]["rms_error_mm"]["overall"]
    assert e["free2"]["p_holm"] is None and e["damping"]["holm_family"] == 2
    assert "Holm-corrected per metric across the other conditions that have a test (3 other conditions; fewer " \
           "where a condition's differences are all zero (no test, —): RMS path error (mm): 2" in report
    assert "nor Holm's correction across 2 conditions below 0.5" in report
    assert "Fewer users" not in report
    # a summary with a condition short of users says which and how many
    from pter_lab.study.outputs import report_markdown

    e["damping"]["n_users"] = 2
    assert "the smallest n of any metric: damping (n = 2)" in report_markdown(summary)


def _write_rows(file: Path, rows: list[dict]) -> Path:
    """``rows`` as a results CSV (the header of the first row's keys)."""
    with open(file, "w", newline="") as fh:
        w = csv.DictWriter(fh, list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return file


def test_paired_tool_gives_the_reports_difference_against_the_baseline(ran, tmp_path, capsys):
    summary, rows, _ = ran
    out = _write_rows(tmp_path / "results.csv", rows)
    tool = _tool("paired")
    assert tool.main([str(out), "damping", "free"]) == 0
    e = summary["metrics"]["rms_error_mm"]["overall"]["damping"]
    text = capsys.readouterr().out
    assert f"damping − free: {e['diff_mean']:.4g} " in text and f"Wilcoxon p = {e['p_wilcoxon']:.2g}" in text
    assert tool.main([str(out), "damping", "nope"]) == 2


def test_a_condition_named_with_math_text_gets_its_figures(tmp_path):
    # the figures came last, after every trial: `$\frac{ $` crashed them and no results were written
    d = study_dict(users=2, duration=0.1, sensors="ideal",
                   conditions=[{"law": "free"}, {"name": "x $\\frac{ $", "law": "damping"}])  # fmt: skip
    summary = run_study(spec_of(d), tmp_path, progress=False)
    assert summary["figures"] == ["ci.png", "differences.png"]
    assert (tmp_path / "results.csv").is_file() and (tmp_path / "ci.png").read_bytes()[:4] == b"\x89PNG"


def test_wilcoxon_on_a_few_nonzero_counts_is_exact_not_the_normal_approximation():
    """Passivity violations (a count) non-zero for 5 of 20 users: scipy's default dropped the
    zeros and took the normal approximation on 5 values, p = 0.025; the exact test over the
    5 values' sign patterns cannot go below 2/2⁵ = 0.0625 (and there it is)."""
    import numpy as np
    from scipy import stats

    from pter_lab.study.stats import EXACT_SIGNS, SAMPLED_SIGNS, wilcoxon_p

    d = np.zeros(20)
    d[:5] = 1.0
    assert stats.wilcoxon(d).pvalue < 0.03  # what the report printed
    assert wilcoxon_p(d) == 0.0625
    d[:5] = [1.0, 2.0, 2.0, 3.0, 1.0]  # ties too
    assert wilcoxon_p(d) == 0.0625
    rng = np.random.default_rng(4)
    for _ in range(40):  # a few non-zero, with zeros and ties: never below the exact least p
        n = int(rng.integers(1, EXACT_SIGNS + 1))
        d = np.r_[np.zeros(int(rng.integers(1, 10))), rng.integers(-3, 4, n).astype(float)]
        nz = int(np.count_nonzero(d))
        if nz == 0:
            assert wilcoxon_p(d) is None
            continue
        if nz == 1:
            assert wilcoxon_p(d) == 1.0  # 2/2¹
            continue
        every = stats.wilcoxon(d[d != 0], method=stats.PermutationMethod(n_resamples=np.inf)).pvalue
        assert wilcoxon_p(d) == every >= 2.0 / 2**nz
    # 14–25 non-zero with ties: 9,999 drawn patterns, the same p on every call, near the exact one
    d = np.r_[np.zeros(5), np.repeat([1.0, -1.0, 2.0, 3.0], [7, 2, 3, 2])]
    exact = stats.wilcoxon(d[d != 0], method=stats.PermutationMethod(n_resamples=np.inf)).pvalue
    p = wilcoxon_p(d)
    assert p == wilcoxon_p(d.copy()) and abs(p - exact) < 4 * np.sqrt(exact * (1 - exact) / 9_999) + 1e-4
    # continuous differences (no zeros, no ties), and many non-zero ones: scipy's own choice
    x = rng.normal(0.3, 1.0, 30)
    assert wilcoxon_p(x) == stats.wilcoxon(x).pvalue
    y = np.r_[np.zeros(3), np.round(rng.normal(0.5, 1.0, SAMPLED_SIGNS + 5), 1)]
    assert wilcoxon_p(y) == stats.wilcoxon(y).pvalue


def test_a_small_real_value_is_not_shown_as_zero():
    """The columns' fixed decimals showed a significant −1.07e-4 J difference as
    "-0.000 [-0.000, -0.000]"; an exact 0 (no violations) still reads 0."""
    from pter_lab.study.outputs import _f

    assert _f(-1.07e-4, "+.3f") == "-0.00011" and _f(-3.0e-5, "+.3f") == "-3e-05" and _f(0.083, ".1f") == "0.1"
    assert _f(0.04, "+.1f") == "+0.04" and _f(0.0, "+.1f") == "+0.0" and _f(0.0, ".1f") == "0.0"
    assert _f(1.2345, ".2f") == "1.23" and _f(None, ".2f") == "—"
    assert _f(-9.3e-18, "+.3f") == "+0.000" and _f(-0.0, "+.3f") == "+0.000"  # round-off and −0 read 0


def test_paired_tool_means_both_conditions_over_the_users_that_have_both(ran, tmp_path, capsys):
    """A user without a finite value in B is left out of A's mean too: the two means are over
    the same users as their difference (the difference of the printed means is the printed
    mean difference); a condition given twice is refused."""
    _, rows, _ = ran
    tool = _tool("paired")
    edited = [dict(r) for r in rows]
    gone = next(r for r in edited if r["phase"] == "main" and r["condition"] == "damping" and r["user"] != "0")
    gone["path_error_m.rms"] = ""
    f = tmp_path / "results.csv"
    with open(f, "w", newline="") as fh:
        w = csv.DictWriter(fh, list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(edited)
    assert tool.main([str(f), "damping", "free"]) == 0
    out = capsys.readouterr().out
    users = sorted({r["user"] for r in rows if r["phase"] == "main"} - {gone["user"]})

    def mean_of(cond):
        mine = [r for r in rows if r["phase"] == "main" and r["condition"] == cond]
        per = [np.mean([1e3 * float(r["path_error_m.rms"]) for r in mine if r["user"] == u]) for u in users]
        return float(np.mean(per))

    assert f"{len(users)} users with both" in out
    assert f"damping: {mean_of('damping'):.4g}   free: {mean_of('free'):.4g}" in out
    assert f"damping − free: {mean_of('damping') - mean_of('free'):.4g} [" in out
    assert tool.main([str(f), "free", "free"]) == 2
    assert "given twice" in capsys.readouterr().err


def test_compare_results_matches_trials_not_their_row_numbers(ran, tmp_path, capsys):
    """A study without `damping` numbers its rows otherwise but gives the same trials: every
    shared row agrees, though its `row` does not (the tool printed "row 2.50e-01")."""
    _, rows, _ = ran
    d = study_dict(users=3, duration=0.2, conditions=[{"law": "free"}, {"law": "active"}])
    run_study(spec_of(d), tmp_path / "b", progress=False)
    a = _write_rows(tmp_path / "a.csv", rows)
    tool = _tool("compare_results")
    ra, rb = tool.pair(a, tmp_path / "b" / "results.csv")
    moved = [k for k in set(ra) & set(rb) if ra[k]["row"] != rb[k]["row"]]
    assert moved  # the case at hand: shared trials at other positions
    out = tool.compare(ra, rb)
    assert set(out) == {("main", "free"), ("main", "active")}
    for c in out.values():
        assert c["rows"] == 6 and c["differ"] == 0 and not any(c["worst"].values()) and not c["text"]
    assert tool.main([str(a), str(tmp_path / "b" / "results.csv")]) == 1  # damping's rows: only in the first
    text = capsys.readouterr().out
    assert re.search(r"^main +free +6 +0 .* - +0\.00e\+00$", text, re.M), text
    assert " row " not in text


def test_compare_results_tells_two_path_files_of_one_name_apart(tmp_path, capsys):
    """a/circle.yaml and b/circle.yaml (one `name:` too) in one study: matched by (phase, condition,
    user, path name) their trials were 2 per condition, not 4, and a rerun that wrote its rows in
    another order was compared a/ against b/. Matched by path file, the same study in another
    folder agrees row for row; two rows of one trial are refused."""
    from test_study import PATHS

    text = (PATHS / "offset_circle.yaml").read_text()
    for folder, radius in (("a", "0.08"), ("b", "0.07")):
        (tmp_path / "x" / folder).mkdir(parents=True)
        (tmp_path / "x" / folder / "circle.yaml").write_text(text.replace("radius: 0.08", f"radius: {radius}"))
    d = study_dict(users=2, duration=0.1, paths=[str(tmp_path / "x" / f / "circle.yaml") for f in "ab"],
                   conditions=[{"law": "free"}, {"law": "damping"}])  # fmt: skip
    run_study(spec_of(d), tmp_path / "out", progress=False)
    a = tmp_path / "out" / "results.csv"
    with open(a, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len({r["path"] for r in rows}) == 1 and len({r["path_file"] for r in rows}) == 2
    moved = [dict(r, path_file=r["path_file"].replace(f"{tmp_path}/x/", "/elsewhere/y/")) for r in rows[::-1]]
    b = _write_rows(tmp_path / "b.csv", moved)
    tool = _tool("compare_results")
    out = tool.compare(*tool.pair(a, b))
    for c in out.values():  # every trial matched, against itself: only its folder differs
        assert c["rows"] == 4 and c["differ"] == 4 and not any(c["worst"].values()) and c["text"] == {"path_file"}
    assert tool.main([str(a), str(b)]) == 0
    assert "8 rows in" in capsys.readouterr().out
    # a rerun on a/circle.yaml alone: its rows still match a/ (one part would name it circle.yaml)
    only_a = _write_rows(tmp_path / "only_a.csv", [r for r in moved if "/a/" in r["path_file"]])
    assert tool.main([str(a), str(only_a)]) == 1
    assert "4 in both, 4 only in the first" in capsys.readouterr().out
    twice = _write_rows(tmp_path / "twice.csv", rows + rows[:1])
    assert tool.main([str(a), str(twice)]) == 2
    err = capsys.readouterr().err
    assert f"{twice}: line 10: found the trial of line 2 again (phase 'main', condition 'free', user '0', " \
           "path file 'a/circle.yaml'), expected one row per phase, condition, user and path file" in err, err


def test_compare_results_names_a_duplicate_trial_by_its_line_in_the_file(ran, tmp_path, capsys):
    """Two rows of one trial are named by the lines a user opening the file sees (the header line
    1, a blank line counted, a cell holding a line break two lines), not by their data rows (the
    message said "data row 7" of what was line 9)."""
    _, rows, _ = ran
    tool = _tool("compare_results")
    data = [dict(r) for r in rows] + [dict(rows[0])]
    data[2]["device"] = "two\nlines"
    twice = _write_rows(tmp_path / "twice.csv", data)
    lines = twice.read_text().split("\n")
    twice.write_text("\n".join(lines[:1] + [""] + lines[1:]))  # a blank line 2: the first row on line 3
    assert tool.main([str(_write_rows(tmp_path / "a.csv", rows)), str(twice)]) == 2
    n = len(rows) + 1 + 1 + 1 + 1  # header, blank line, the rows, the one line more of "two\nlines", the copy
    err = capsys.readouterr().err
    assert f"error: {twice}: line {n}: found the trial of line 3 again (phase 'main', condition " \
           f"{rows[0]['condition']!r}, user {rows[0]['user']!r}, path file " in err, err
    assert "Traceback" not in err


def test_compare_results_names_the_columns_only_one_file_has(ran, tmp_path, capsys):
    """A column in one file only was dropped without a word (a rerun without `progress_m` agreed,
    exit 0, its headline cell 0.00e+00). Each file's own columns are named, the headline shows
    `-`, and the exit code is 1, as for a row in one file only."""
    _, rows, _ = ran
    tool = _tool("compare_results")
    a = _write_rows(tmp_path / "a.csv", rows)
    b = _write_rows(tmp_path / "b.csv", [dict({k: v for k, v in r.items() if k != "progress_m"}, extra="1")
                                         for r in rows])  # fmt: skip
    assert tool.main([str(a), str(a)]) == 0
    assert "only in" not in capsys.readouterr().out.split("\n", 1)[1]
    assert tool.main([str(a), str(b)]) == 1
    text = capsys.readouterr().out
    assert f"1 column only in {a} (not compared): progress_m\n" in text, text
    assert f"1 column only in {b} (not compared): extra\n" in text, text
    assert f"{len(rows)} in both, 0 only in the first, 0 only in the second" in text
    line = next(s for s in text.splitlines() if s.startswith("main ") and " free " in s)
    assert line.split()[2:7] == ["6", "0", "0.00e+00", "0.00e+00", "0.00e+00"] and line.split()[7] == "-", line
    # a file of a header alone: its columns are its header's
    header = tmp_path / "header.csv"
    header.write_text(a.read_text().split("\n", 1)[0] + "\n")
    assert tool.main([str(header), str(b)]) == 1
    text = capsys.readouterr().out
    assert f"only in {header} (not compared): progress_m\n" in text and f"only in {b} (not compared): extra\n" in text


def test_compare_results_shows_nan_against_a_number_as_nan(ran, tmp_path, capsys):
    """NaN against a number counted as a differing row, yet its worst difference read 0.00e+00.
    It is `nan`, the worst of all, with the two values; NaN against NaN (any spelling) is equal,
    as is an infinity against itself."""
    _, rows, _ = ran
    tool = _tool("compare_results")
    fa, fb = [dict(r) for r in rows], [dict(r) for r in rows]
    d = next(i for i, r in enumerate(rows) if r["condition"] == "damping")
    x = fa[d]["path_error_m.rms"]
    fb[d]["path_error_m.rms"] = "nan"
    f = next(i for i, r in enumerate(rows) if r["condition"] == "free")
    fa[f]["path_error_m.rms"], fb[f]["path_error_m.rms"] = "nan", "NaN"
    fa[f]["progress_m"], fb[f]["progress_m"] = "inf", "inf"
    g = next(i for i, r in enumerate(rows) if r["condition"] == "active")
    fb[g]["energy_J.human_work"] = "-inf"
    a, b = _write_rows(tmp_path / "a.csv", fa), _write_rows(tmp_path / "b.csv", fb)
    out = tool.compare(*tool.pair(a, b))
    damping, free, active = (out["main", c] for c in ("damping", "free", "active"))
    assert damping["differ"] == 1 and np.isnan(damping["worst"]["path_error_m.rms"])
    assert damping["nan"] == {"path_error_m.rms": (x, "nan")}
    assert free["differ"] == 0 and not any(free["worst"].values()) and not free["nan"]
    assert active["differ"] == 1 and np.isnan(active["worst"]["energy_J.human_work"])
    assert tool.main([str(a), str(b)]) == 0
    text = capsys.readouterr().out
    line = next(s for s in text.splitlines() if s.startswith("main ") and " damping " in s)
    assert line.split()[2:9] == ["6", "1", "nan", "0.00e+00", "0.00e+00", "0.00e+00", "path_error_m.rms"], line
    assert line.split()[9] == "nan" and line.endswith(f"not measured (NaN or infinity): path_error_m.rms {x} vs nan")
    line = next(s for s in text.splitlines() if s.startswith("main ") and " active " in s)
    assert "energy_J.human_work nan" in " ".join(line.split()) and line.endswith(" vs -inf"), line
    line = next(s for s in text.splitlines() if s.startswith("main ") and " free " in s)
    assert line.split()[2:] == ["6", "0", "0.00e+00", "0.00e+00", "0.00e+00", "0.00e+00", "-", "0.00e+00"], line


def test_compare_results_takes_one_number_written_two_ways_as_the_same(ran, tmp_path):
    """`1.0` against `1` (another writer's spelling) counted as a differing row whose worst
    difference was 0 and that named no column: the same number is the same cell."""
    _, rows, _ = ran
    tool = _tool("compare_results")
    fa, fb = [dict(r) for r in rows], [dict(r) for r in rows]
    d = next(i for i, r in enumerate(rows) if r["condition"] == "damping")
    fa[d]["path_error_m.rms"], fb[d]["path_error_m.rms"] = "0.0125", "1.25e-2"
    fa[d]["progress_m"], fb[d]["progress_m"] = "1.0", "1"
    out = tool.compare(*tool.pair(_write_rows(tmp_path / "a.csv", fa), _write_rows(tmp_path / "b.csv", fb)))
    assert out["main", "damping"]["differ"] == 0 and not any(out["main", "damping"]["worst"].values())
    fb[d]["progress_m"] = "1.5"  # a real difference still counts, and names its column
    out = tool.compare(*tool.pair(_write_rows(tmp_path / "a.csv", fa), _write_rows(tmp_path / "c.csv", fb)))
    assert out["main", "damping"]["differ"] == 1 and out["main", "damping"]["worst"]["progress_m"] > 0.3


def test_compare_results_keeps_the_phases_apart(ran, tmp_path, capsys):
    """A sweep's training rows (phase `train`) and its reported ones (`main`) of one condition
    were pooled in one line of the table: training rows that differ looked like reported ones
    that do. Each phase has its own lines."""
    _, rows, _ = ran
    tool = _tool("compare_results")
    train = [dict(r, phase="train") for r in rows]
    moved = [dict(r, progress_m=repr(float(r["progress_m"]) * (1 + 1e-3))) for r in train]
    a, b = _write_rows(tmp_path / "a.csv", rows + train), _write_rows(tmp_path / "b.csv", rows + moved)
    out = tool.compare(*tool.pair(a, b))
    assert set(out) == {(p, c) for p in ("main", "train") for c in ("free", "damping", "active")}
    for c in ("free", "damping", "active"):
        main = out["main", c]
        assert main["rows"] == 6 and main["differ"] == 0 and not any(main["worst"].values())
        assert out["train", c]["rows"] == 6 and out["train", c]["differ"] == 6
        assert out["train", c]["worst"]["progress_m"] == pytest.approx(1e-3 / (1 + 1e-3), rel=1e-6)
    assert tool.main([str(a), str(b)]) == 0
    text = capsys.readouterr().out
    assert re.search(r"^phase +condition +rows +differ ", text, re.M), text
    assert re.search(r"^main +damping +6 +0 .* - +0\.00e\+00$", text, re.M), text
    assert re.search(r"^train +damping +6 +6 .* progress_m +9\.99e-04$", text, re.M), text


def test_a_report_over_one_user_calls_no_interval_rough(tmp_path):
    """One reported user: every interval is — and the caution says an interval needs 2 users,
    not that a BCa interval over 1 value is rough."""
    d = study_dict(users=1, duration=0.1, sensors="ideal", conditions=[{"law": "free"}, {"law": "damping"}])
    run_study(spec_of(d), tmp_path, progress=False)
    report = (tmp_path / "report.md").read_text()
    tables = [ln for ln in report.splitlines() if ln.startswith(("| free |", "| damping |"))]
    assert tables and all("[—, —]" in ln and not re.search(r"\[[-+0-9]", ln) for ln in tables)
    assert "is rough" not in report and "BCa interval over" not in report
    assert "**Few users (n = 1).**" in report and "across 1 condition below 1:" in report
    assert "A bootstrap interval needs 2 users or more: over 1 user the tables show none (—)." in report


def test_a_condition_left_with_one_user_says_its_intervals_show_none(ran):
    from pter_lab.study.outputs import report_markdown

    summary = json.loads(json.dumps(ran[0]))
    assert "needs 2 users" not in report_markdown(summary)
    e = summary["metrics"]["rms_error_mm"]["overall"]["damping"]
    e.update(n_users=1, ci95=[None, None])
    report = report_markdown(summary)
    assert "damping (n = 1)" in report and "A bootstrap interval needs 2 users or more: where n is 1 or 0" in report


def test_the_figures_tick_labels_do_not_run_together(ran):
    """Progress-speed differences of −0.001…−0.015 m/s got ~9 ticks of 7 characters each on a
    4-inch panel (`-0.015-0.0125-0.010…`); human work in 1e-4 J likewise."""
    from pter_lab import plotting
    from pter_lab.study.outputs import _figure

    plt = plotting.pyplot()
    summary = json.loads(json.dumps(ran[0]))
    for m, (lo, hi) in (("progress_speed_m_s", (-0.0155, -0.001)), ("human_work_J", (-2.4e-4, 2.6e-4))):
        for e in summary["metrics"][m]["overall"].values():
            e.update(mean=(lo + hi) / 2, ci95=[lo, hi], diff_mean=(lo + hi) / 2, diff_ci95=[lo, hi])
    for diff in (False, True):
        fig = _figure(plt, summary, diff)
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax in fig.axes:
            lo, hi = sorted(ax.get_xlim())
            labels = [t for t in ax.get_xticklabels() if t.get_text() and lo <= t.get_position()[0] <= hi]
            assert len(labels) >= 2
            boxes = sorted((t.get_window_extent(renderer) for t in labels), key=lambda b: b.x0)
            gaps = [b.x0 - a.x1 for a, b in zip(boxes, boxes[1:])]
            assert min(gaps) > 5, (ax.get_xlabel(), [t.get_text() for t in labels])  # pixels between labels
        plt.close(fig)
