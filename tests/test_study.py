"""pter-lab study: the study file, the statistics against independent references, outputs,
resuming, chunk independence, honest sweeps and exact export/replay."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from pter_lab.cli import main
from pter_lab.config import Fields
from pter_lab.control import LAWS
from pter_lab.errors import InputError
from pter_lab.scenario import Scenario
from pter_lab.session import Session
from pter_lab.study import stats
from pter_lab.study.outputs import FEW_USERS, report_markdown
from pter_lab.study.run import run_study
from pter_lab.study.runner import chunks, make_trials
from pter_lab.study.spec import METRICS, StudySpec
from pter_lab.study.trials import metrics_row
from tests.procs import interrupt_study

REPO = Path(__file__).resolve().parent.parent
PATHS = REPO / "paths"


def study_dict(**over) -> dict:
    d = {
        "version": 1,
        "name": "tiny",
        "paths": [str(PATHS / "offset_circle.yaml"), str(PATHS / "straight_line.yaml")],
        "users": 4,
        "duration": 0.25,
        "chunk": 3,
        "conditions": [{"law": "free"}, {"law": "impedance", "translator": ["cone", "naive"]}, {"law": "damping"}],
        "baseline": "free",
    }
    d.update(over)
    return d


def spec_of(d: dict, source: str = "/tmp/study.yaml") -> StudySpec:
    return StudySpec.from_fields(Fields(d, source))


def read(file: Path) -> list[dict]:
    with open(file, newline="") as fh:
        return list(csv.DictReader(fh))


# -- the study file -------------------------------------------------------------------------------
def test_conditions_expand_translators_times_parameter_values():
    s = spec_of(study_dict(conditions=[
        {"law": "free"},
        {"law": "impedance", "translator": ["cone", "geometric"], "params": {"stiffness": [1000, 2000], "damping": 30}},
        {"name": "twin", "law": "active"},
    ]))  # fmt: skip
    names = [c.name for c in s.conditions]
    assert names == ["free", "impedance+cone stiffness=1000 damping=30", "impedance+cone stiffness=2000 damping=30",
                     "impedance+geometric stiffness=1000 damping=30", "impedance+geometric stiffness=2000 damping=30",
                     "twin"]  # fmt: skip
    assert s.conditions[2].params_dict() == {"stiffness": 2000.0, "damping": 30.0}
    assert s.conditions[0].translator is None and s.conditions[5].translator is None


@pytest.mark.parametrize(
    "change, message",
    [
        ({"usres": 4}, r"usres: found an unknown key"),
        ({"users": 0}, r"users: found 0, expected an integer >= 1"),
        ({"paths": []}, r"paths: found \[\], expected a non-empty list of path files"),
        ({"paths": ["nope.yaml"]}, r"nope.yaml"),
        ({"conditions": [{"law": "imedance"}]}, r"conditions\[0\].law: found 'imedance'"),
        ({"conditions": [{"law": "damping", "translator": "cone"}]}, r"conditions\[0\].translator: .*no translator"),
        ({"conditions": [{"law": "impedance", "translator": ["cone", "conn"]}]}, r"translator\[1\]: found 'conn'"),
        ({"conditions": [{"law": "impedance", "params": {"stifness": 1}}]}, r"params.stifness: found an unknown"),
        ({"conditions": [{"law": "impedance", "params": {"stifness": [1000, 2000]}}]},
         r"conditions\[0\]\.params\.stifness: found an unknown"),  # the key, not its value [0]
        ({"sweep": {"law": "impedance", "random": {"samples": 3, "ranges": {"stifness": [1, 5]}}}},
         r"sweep\.random\.ranges\.stifness: found an unknown"),
        ({"conditions": [{"law": "impedance", "params": {"stiffness": [1, -1]}}]}, r"stiffness\[1\]: found -1"),
        ({"conditions": [{"law": "free"}, {"law": "free"}]}, r"conditions: found 'free', expected condition names"),
        # the first repeat in file order is named (not the alphabetically first)
        ({"conditions": [{"law": "free"}, {"law": "active"}, {"law": "free"}, {"law": "active"}]},
         r"conditions: found 'free', expected condition names"),
        ({"conditions": [{"name": "x", "law": "impedance", "translator": ["cone", "naive"]}]}, r"name: found 'x'"),
        ({"baseline": "lock"}, r"baseline: found 'lock', expected one of: free,"),
        ({"noise": "Philox"}, r"noise: found 'Philox', expected one of: mt19937, philox"),
        ({"noise": ["philox"]}, r"noise: found \['philox'\]"),
        ({"population": {"params": {"delay": 5}}}, r"population.params.delay: found 5"),
        ({"sweep": {"law": "impedance"}}, r"sweep: .*exactly one of `grid:` or `random:`"),
        ({"sweep": {"law": "impedance", "grid": {"stiffness": 5}}}, r"sweep.grid.stiffness: found 5"),
        ({"sweep": {"law": "impedance", "grid": {"mass": [1]}, "train_fraction": 1.0}}, r"sweep.train_fraction"),
        ({"sweep": {"law": "impedance", "random": {"samples": 3, "ranges": {"stiffness": [5, 1]}}}}, r"\[5, 1\]"),
        ({"users": float("nan")}, r"users: found nan, expected an integer \(digits, no point or exponent\)$"),
        ({"users": 7.0}, r"users: found 7.0, expected an integer \(digits, no point or exponent\)$"),
        ({"seed": 2**63}, r"seed: found 9223372036854775808, expected an integer <= 9223372036854775807$"),
        ({"dt": 0.004, "population": {"params": {"correction_tau": [0.002, 0.1]}}},
         r"population.params.correction_tau: found 0.002 s with dt = 0.004 s"),
        # names are how the report and the statistics tell conditions apart: never two alike
        ({"conditions": [{"law": "impedance", "params": {"stiffness": [1000.0000001, 1000.0000002]}}]},
         r"conditions\[0\].params: found two conditions named 'impedance\+cone stiffness=1000', expected values that "
         r"differ within their first 6 significant digits"),
        ({"sweep": {"law": "impedance", "grid": {"stiffness": [1000, 1000]}}},
         r"sweep.grid: found two conditions named 'sweep impedance\+cone stiffness=1000'"),
        # −0 is 0 (it was a second candidate, "stiffness=-0", of the same value)
        ({"sweep": {"law": "impedance", "grid": {"stiffness": [0.0, -0.0]}}},
         r"sweep.grid: found two conditions named 'sweep impedance\+cone stiffness=0'"),
        ({"conditions": [{"law": "impedance", "params": {"stiffness": [0.0, -0.0]}}]},
         r"conditions\[0\].params: found two conditions named 'impedance\+cone stiffness=0'"),
        ({"sweep": {"law": "impedance", "grid": {"stiffness": [1000, 2000]}},
          "conditions": [{"law": "free"}, {"name": "sweep impedance+cone stiffness=1000", "law": "active"}]},
         r"sweep: found a candidate named 'sweep impedance\+cone stiffness=1000', the name of a condition"),
        ({"sweep": {"law": "impedance", "random": {"samples": 5, "ranges": {"lag_compensation": [0, 1]}}}},
         r"sweep.random: found two conditions named .*expected random samples whose names differ .*on a `grid:`"),
        # whole-number parameters are whole in every file: fractions are refused, not rounded
        ({"conditions": [{"law": "predictive", "params": {"horizon_steps": 2.5}}]},
         r"conditions\[0\].params.horizon_steps: found 2.5, expected an integer"),
        ({"conditions": [{"law": "direct", "params": {"dynamic": 0.3}}]},
         r"conditions\[0\].params.dynamic: found 0.3, expected an integer"),
        ({"sweep": {"law": "predictive", "random": {"samples": 2, "ranges": {"horizon_steps": [2, 12.5]}}}},
         r"sweep.random.ranges.horizon_steps\[1\]: found 12.5, expected an integer"),
    ],
)
def test_bad_study_files_are_reported_with_field_and_value(change, message):
    with pytest.raises(InputError, match=message) as err:
        spec_of(study_dict(**change))
    assert err.value.source == "/tmp/study.yaml"


def test_integer_fields_keep_the_integer_as_written():
    """A seed is read as the int it is: 2**53 + 1 was read through a float as 2**53 (two seeds, one
    population); 1e3 or 7.0 in an integer field is refused, not converted."""
    assert spec_of(study_dict(seed=2**53 + 1)).seed == 2**53 + 1
    assert spec_of(study_dict(seed=2**63 - 1)).seed == 2**63 - 1
    assert spec_of(study_dict(seed=2**53 + 1)).population.seed != spec_of(study_dict(seed=2**53)).population.seed
    for bad in (1e3, 7.0, 1e-400):
        with pytest.raises(InputError, match=r"seed: found .*, expected an integer \(digits, no point or exponent\)"):
            spec_of(study_dict(seed=bad))


def test_bad_study_file_exits_2_with_one_line(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(study_dict(users="many")), encoding="utf-8")
    assert main(["study", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "users: found 'many', expected an integer" in err[0]
    assert main(["study", str(f), "--workers", "0"]) == 2


def test_random_sweep_draws_whole_number_parameters_from_the_integers_of_their_range():
    sw = {"law": "predictive", "random": {"samples": 40, "seed": 3, "ranges": {"horizon_steps": [2, 5],
                                                                                "lookahead": [0.01, 0.08]}}}
    cands = spec_of(study_dict(sweep=sw)).sweep.candidates
    horizons = [c.params_dict()["horizon_steps"] for c in cands]
    assert set(horizons) == {2.0, 3.0, 4.0, 5.0}  # every integer of [2, 5], both ends included
    # the continuous parameter's draws are those of the same uniform numbers as before
    u = np.random.default_rng(3).random((40, 2))
    assert [c.params_dict()["lookahead"] for c in cands] == [0.01 + 0.07 * x for x in u[:, 1]]
    assert horizons == [float(min(2 + math.floor(x * 4.0), 5)) for x in u[:, 0]]


def test_a_path_file_given_twice_is_refused_however_it_is_spelled(tmp_path):
    (tmp_path / "link.yaml").symlink_to(PATHS / "base_arc.yaml")
    for second in (str(PATHS / ".." / "paths" / "base_arc.yaml"), "link.yaml"):
        with pytest.raises(InputError, match=r"paths\[1\]: found .*, the file of paths\[0\] .*expected each path file "
                           r"once"):  # fmt: skip
            spec_of(study_dict(paths=[str(PATHS / "base_arc.yaml"), second]), str(tmp_path / "s.yaml"))


def test_missing_device_and_path_files_are_named_by_the_study_field(tmp_path):
    with pytest.raises(InputError, match=r"device: found 'nodev.yaml' \(no such file\), expected an existing file"):
        spec_of(study_dict(device="nodev.yaml"), str(tmp_path / "s.yaml"))
    with pytest.raises(InputError, match=r"paths\[0\]: found 'nope.yaml' \(no such file\), expected an existing file"):
        spec_of(study_dict(paths=["nope.yaml"]), str(tmp_path / "s.yaml"))


def test_random_sweep_is_seeded_and_inside_its_ranges():
    sw = {"law": "impedance", "random": {"samples": 6, "seed": 3, "ranges": {"stiffness": [500, 4000]}}}
    a = spec_of(study_dict(sweep=sw)).sweep
    b = spec_of(study_dict(sweep=sw)).sweep
    assert a == b and len(a.candidates) == 6
    assert all(500 <= c.params_dict()["stiffness"] <= 4000 for c in a.candidates)


# -- statistics against independent references --------------------------------------------------
def holm_step_down(p: list[float], alpha: float) -> set[int]:
    """Holm's procedure as a test: reject in ascending order while p_(i) ≤ α/(m − i)."""
    order = sorted(range(len(p)), key=lambda i: p[i])
    rejected = set()
    for rank, i in enumerate(order):
        if p[i] <= alpha / (len(p) - rank):
            rejected.add(i)
        else:
            break
    return rejected


@settings(max_examples=200, deadline=None)
@given(p=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=12), alpha=st.sampled_from([0.01, 0.05, 0.1]))
def test_holm_adjusted_p_values_reproduce_the_step_down_procedure(p, alpha):
    adj = holm(p)
    assert {i for i, a in enumerate(adj) if a <= alpha} == holm_step_down(p, alpha)
    assert all(a >= q and a <= 1.0 for a, q in zip(adj, p))


holm = stats.holm


def test_holm_on_holms_own_example_and_with_gaps():
    # m = 4: sorted p 0.01, 0.02, 0.03, 0.04 → 0.04, 0.06, 0.06, 0.06
    assert holm([0.03, 0.01, 0.04, 0.02]) == pytest.approx([0.06, 0.04, 0.06, 0.06])
    assert holm([None, 0.5, None]) == [None, 0.5, None]


def test_paired_comparison_matches_direct_computation():
    rng = np.random.default_rng(1)
    base = rng.normal(5.0, 1.0, 25)
    values = {"a": dict(enumerate(base)), "b": dict(enumerate(base - 0.4 + rng.normal(0, 0.3, 25))),
              "c": dict(enumerate(base + rng.normal(0, 0.3, 25)))}  # fmt: skip
    out = stats.compare(values, ["a", "b", "c"], "a")
    d = np.array([values["b"][u] - values["a"][u] for u in range(25)])
    assert out["b"]["diff_mean"] == pytest.approx(d.mean(), rel=1e-12)
    assert out["b"]["p_wilcoxon"] == pytest.approx(sps.wilcoxon(d).pvalue, rel=1e-12)
    # Holm with two hypotheses: the smaller p doubled, the larger one kept (but not below that)
    pb, pc = out["b"]["p_wilcoxon"], out["c"]["p_wilcoxon"]
    first = min(1.0, 2.0 * min(pb, pc))
    second = max(first, max(pb, pc))
    assert (out["b"]["p_holm"], out["c"]["p_holm"]) == pytest.approx((first, second) if pb <= pc else (second, first))
    lo, hi = out["b"]["diff_ci95"]
    # the bootstrap CI of a mean of 25 near-normal values is close to the t interval
    t_lo, t_hi = sps.t.interval(0.95, 24, loc=d.mean(), scale=sps.sem(d))
    assert lo == pytest.approx(t_lo, abs=0.35 * (t_hi - t_lo)) and hi == pytest.approx(t_hi, abs=0.35 * (t_hi - t_lo))
    assert lo < d.mean() < hi
    assert "diff_mean" not in out["a"]


def test_constant_values_give_a_point_interval_and_no_test():
    out = stats.compare({"a": {0: 0.0, 1: 0.0, 2: 0.0}, "b": {0: 0.0, 1: 0.0, 2: 0.0}}, ["a", "b"], "a")
    assert out["b"]["ci95"] == [0.0, 0.0] and out["b"]["diff_ci95"] == [0.0, 0.0]
    assert out["b"]["p_wilcoxon"] is None and out["b"]["p_holm"] is None and out["b"]["holm_family"] == 0


def test_one_user_gives_a_mean_and_no_interval():
    out = stats.compare({"a": {0: 1.0}, "b": {0: 3.0}}, ["a", "b"], "a")
    assert out["b"]["mean"] == 3.0 and out["b"]["ci95"] == [None, None]
    assert out["b"]["diff_mean"] == 2.0 and out["b"]["diff_ci95"] == [None, None]


def test_holm_counts_only_the_conditions_with_a_test():
    # b equals the baseline (no test): the family is c and d, so c's smaller p is doubled, not tripled
    rng = np.random.default_rng(3)
    base = rng.normal(5.0, 1.0, 12)
    values = {"a": dict(enumerate(base)), "b": dict(enumerate(base)),
              "c": dict(enumerate(base - 0.5 + rng.normal(0, 0.2, 12))),
              "d": dict(enumerate(base + rng.normal(0, 1.0, 12)))}  # fmt: skip
    out = stats.compare(values, ["a", "b", "c", "d"], "a")
    pc, pd = out["c"]["p_wilcoxon"], out["d"]["p_wilcoxon"]
    assert pc < pd and out["b"]["p_holm"] is None
    assert out["c"]["p_holm"] == pytest.approx(2.0 * pc) and out["c"]["holm_family"] == 2
    # a NaN p (no test) is left out too, and does not push the others to 1
    assert holm([0.01, float("nan"), 0.03]) == [pytest.approx(0.02), None, pytest.approx(0.03)]


def test_every_interval_resamples_with_a_generator_of_its_own_values():
    # the interval is a function of the values alone: equal values, equal interval (a one-path
    # study's overall and per-path tables agree); other values get another generator (one seed
    # shared by all had moved every interval's ends the same way)
    rng = np.random.default_rng(5)
    v = dict(enumerate(rng.gamma(3.0, 4.0, 40)))
    w = dict(enumerate(rng.gamma(3.0, 4.0, 40)))
    out = stats.compare({"a": w, "b": v, "c": dict(v)}, ["a", "b", "c"], "a")
    assert out["b"]["ci95"] == out["c"]["ci95"]
    x = np.array(list(v.values()))
    r = sps.bootstrap((x,), np.mean, n_resamples=stats.N_RESAMPLES, method="BCa", rng=stats.interval_rng(x))
    assert out["b"]["ci95"] == [r.confidence_interval.low, r.confidence_interval.high]
    shared = sps.bootstrap((x,), np.mean, n_resamples=stats.N_RESAMPLES, method="BCa",
                           rng=stats.interval_rng(np.array(list(w.values()))))  # fmt: skip
    assert out["b"]["ci95"] != [shared.confidence_interval.low, shared.confidence_interval.high]
    seeds = {int(stats.interval_rng(np.array(d)).integers(2**62)) for d in ([1.0, 2.0], [2.0, 1.0], [1.0, 2.5])}
    assert len(seeds) == 3


def test_users_are_the_unit_a_users_value_is_its_mean_over_paths():
    # user 1 has no value on path q, user 2 an infinite one: a mean over fewer paths would pair
    # unlike things, so they are left out of the condition
    rows = [{"condition": "a", "user": u, "path_file": p, "x": v}
            for u, p, v in ((0, "p", 1.0), (0, "q", 3.0), (1, "p", 5.0), (1, "q", None), (2, "p", 1.0),
                            (2, "q", float("inf")))]  # fmt: skip
    assert stats.per_user(rows, "x", 10.0) == {"a": {0: 20.0}}


# -- running -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    f = out / "tiny.yaml"
    f.write_text(yaml.safe_dump(study_dict()), encoding="utf-8")
    assert main(["study", str(f), "--out", str(out / "run"), "--quiet"]) == 0
    return f, out / "run"


def test_outputs_one_row_per_user_condition_path_with_documented_columns(tiny):
    f, out = tiny
    rows = read(out / "results.csv")
    assert len(rows) == 4 * 4 * 2
    assert {(r["user"], r["condition"], r["path_file"]) for r in rows}.__len__() == len(rows)
    cols = rows[0].keys()
    for c in ("row", "user_seed", "sensor_seed", "condition", "law", "translator", "user.delay", "user.stiffness",
              "path_error_m.rms", "energy_J.human_work", "energy_J.dissipated.brake1", "passivity.violations",
              "progress_speed_m_s", "torque_tracking.rms_error_Nm"):  # fmt: skip
        assert c in cols
    assert "wall_time_s" not in cols
    # the same user (seed, parameters) meets every condition; each path has its own sensor seed
    by_user = {}
    for r in rows:
        by_user.setdefault(r["user"], set()).add((r["user_seed"], r["user.delay"], r["user.speed"]))
    assert all(len(v) == 1 for v in by_user.values())
    seeds = {(r["user"], r["path_file"]): r["sensor_seed"] for r in rows}
    assert all(seeds[(r["user"], r["path_file"])] == r["sensor_seed"] for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["metrics"]) == set(METRICS)
    e = summary["metrics"]["rms_error_mm"]["overall"]["impedance+cone"]
    per_user = {}
    for r in rows:
        if r["condition"] == "impedance+cone":
            per_user.setdefault(r["user"], []).append(1e3 * float(r["path_error_m.rms"]))
    assert e["mean"] == pytest.approx(np.mean([np.mean(v) for v in per_user.values()]), rel=1e-12)
    assert e["ci95"][0] <= e["mean"] <= e["ci95"][1]
    report = (out / "report.md").read_text()
    for c in ("free", "impedance+cone", "impedance+naive", "damping"):
        assert f"| {c} |" in report
    assert (out / "ci.png").stat().st_size > 1000 and (out / "differences.png").stat().st_size > 1000
    assert all(int(r["passivity.violations"]) == 0 for r in rows)


def test_rerun_reuses_every_chunk_and_a_lost_chunk_is_rerun_identically(tiny):
    f, out = tiny
    before = (out / "results.csv").read_bytes()
    spec = StudySpec.from_yaml(f)
    s = run_study(spec, out, progress=False)
    assert s["timing"]["trials_run"] == 0 and (out / "results.csv").read_bytes() == before
    victim = sorted((out / "chunks").glob("*.json"))[2]
    n = len(json.loads(victim.read_text())["rows"])
    victim.unlink()
    s = run_study(spec, out, progress=False)
    assert s["timing"]["trials_run"] == n and (out / "results.csv").read_bytes() == before


def test_results_do_not_depend_on_how_the_work_is_chunked(tiny, tmp_path):
    f, out = tiny
    d = study_dict(chunk=1)
    spec = spec_of(d, str(f))
    run_study(spec, tmp_path, progress=False)
    assert (tmp_path / "results.csv").read_bytes() == (out / "results.csv").read_bytes()
    assert len(chunks(make_trials(spec, "main", spec.conditions, range(4)), 1)) == 4 * 4 * 2


def test_an_exported_trial_replays_exactly_under_pter_lab_run(tiny, tmp_path, capsys):
    f, out = tiny
    rows = read(out / "results.csv")
    for pick in (1, 6, 13):  # an impedance, a damping and a free trial, on both paths
        r = rows[pick]
        scen = tmp_path / f"trial{pick}.yaml"
        assert main(["study", "export", str(out / "results.csv"), r["row"], "--out", str(scen)]) == 0
        js = tmp_path / f"trial{pick}.json"
        assert main(["run", str(scen), "--json", str(js)]) == 0
        replay = metrics_row(json.loads(js.read_text()))
        for k, v in replay.items():
            want = r[k]
            got = "" if v is None else (repr(v) if isinstance(v, float) else str(v))
            assert got == want, (pick, k)
    capsys.readouterr()
    assert main(["study", "export", str(out / "results.csv"), "999", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "ROW: found 999" in capsys.readouterr().err


def test_sweep_picks_on_training_users_and_reports_held_out_users(tmp_path):
    sw = {"law": "impedance", "translator": "cone", "grid": {"stiffness": [300, 3000]}, "train_fraction": 0.4}
    d = study_dict(users=5, duration=0.4, paths=[str(PATHS / "offset_circle.yaml")], sweep=sw,
                   conditions=[{"law": "free"}])  # fmt: skip
    s = run_study(spec_of(d), tmp_path, progress=False)
    rows = read(tmp_path / "results.csv")
    train = [r for r in rows if r["phase"] == "train"]
    main_rows = [r for r in rows if r["phase"] == "main"]
    assert {int(r["user"]) for r in train} == {0, 1} and {int(r["user"]) for r in main_rows} == {2, 3, 4}
    means = {}
    for r in train:
        means.setdefault(r["condition"], []).append(1e3 * float(r["path_error_m.rms"]))
    best = min(means, key=lambda c: np.mean(means[c]))
    assert s["sweep"]["best"] == best
    assert {r["condition"] for r in main_rows} == {"free", best}
    assert s["metrics"]["rms_error_mm"]["overall"][best]["n_users"] == 3
    report = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "**A pick on few users (n = 2).** The candidates' means above are over 2 training users" in report
    assert "A pick on few users" not in report_markdown({**s, "n_train": FEW_USERS})
    assert "on 1 training user (mean" in report_markdown({**s, "n_train": 1})


def test_bundled_study_compares_every_passive_law_and_the_twin_and_runs_small(tmp_path):
    f = REPO / "studies" / "passive_laws.yaml"
    spec = StudySpec.from_yaml(f)
    assert spec.users - spec.n_train >= 200 and len(spec.paths) >= 3
    laws = {c.law for c in spec.conditions}
    guided = {n for n, c in LAWS.items() if c.passive and n not in ("free", "lock", "manual")}
    assert laws >= guided | {"active", "free"}
    for law in ("force", "velocity_field", "impedance"):
        assert {c.translator for c in spec.conditions if c.law == law} == {"cone", "geometric", "naive"}
    out = tmp_path / "b"
    assert main(["study", str(f), "--users", "4", "--duration", "0.1", "--out", str(out), "--quiet"]) == 0
    rows = read(out / "results.csv")
    n_train = StudySpec.from_yaml(f).with_overrides(users=4).n_train
    assert len([r for r in rows if r["phase"] == "main"]) == (4 - n_train) * 3 * (len(spec.conditions) + 1)
    assert all(int(r["passivity.violations"]) == 0 for r in rows if r["law"] != "active")


def test_trial_scenario_is_what_its_exported_file_reads_back_as():
    spec = spec_of(study_dict())
    t = make_trials(spec, "main", spec.conditions[1:2], [2])[1]
    direct = t.scenario()
    from_file = Scenario.from_fields(Fields(t.scenario_dict(), "/tmp/t.yaml"))
    for field in ("device", "controller", "duration", "dt", "sensors_ideal", "seed", "noise", "hand", "script", "user"):
        assert getattr(direct, field) == getattr(from_file, field), field
    assert direct.start == from_file.start and direct.path == from_file.path
    a, b = Session.from_scenario(direct), Session.from_scenario(from_file)
    a.run(200)
    b.run(200)
    assert a.state == b.state and math.isfinite(a.state.theta[0])


@pytest.mark.parametrize("signame, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_ctrl_c_keeps_finished_chunks_and_a_rerun_resumes(tmp_path, signame, code):
    """Ctrl-C, and SIGTERM as a batch scheduler or `kill` sends it: one line, chunks kept."""
    import signal
    import sys

    f = tmp_path / "long.yaml"
    f.write_text(yaml.safe_dump(study_dict(users=10, chunk=1, duration=0.2)), encoding="utf-8")
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "pter_lab.cli", "study", str(f), "--out", str(out)]
    proc, err = interrupt_study(cmd, out, 3, timeout=60, signum=getattr(signal, signame))
    assert proc.returncode == code, err
    assert f"interrupted by {signame}; finished chunks are kept" in err and "Traceback" not in err
    kept = len(list((out / "chunks").glob("*.json")))
    assert 3 <= kept < 10 * 4 * 2 and not (out / "results.csv").exists()
    s = run_study(StudySpec.from_yaml(f), out, progress=False)
    assert s["timing"]["chunks_reused"] == kept
    assert s["timing"]["trials_run"] == 10 * 4 * 2 - kept


def test_progress_prints_lines_with_an_eta_when_not_on_a_terminal():
    import io

    from pter_lab.study.runner import Progress

    buf = io.StringIO()
    p = Progress(10, "study", stream=buf, every=0.0)
    p.skip(4)
    p(3)
    p(3)
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("study: 7/10 trials (70 %)") and "eta 0:00:0" in lines[0]
    assert lines[-1].startswith("study: 10/10 trials (100 %)")
    quiet = io.StringIO()
    q = Progress(10, "study", stream=quiet, every=3600.0)
    q(1)
    q(1)
    q(8)
    assert len(quiet.getvalue().splitlines()) == 2  # the first and the last only


def test_workers_and_scheduler_together_are_bad_input(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(study_dict()), encoding="utf-8")
    assert main(["study", str(f), "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"]) == 2
    assert "either --workers or --scheduler" in capsys.readouterr().err


@pytest.mark.parametrize("out", ["", "  "])
def test_an_empty_out_is_bad_input_not_the_default_folder(tmp_path, capsys, monkeypatch, out):
    """`--out ''` (e.g. an unset shell variable) wrote to out/<study> in the current folder."""
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(study_dict()), encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    assert main(["study", str(f), "--out", out, "--quiet"]) == 2
    assert f"--out: found {out!r}, expected the folder to write the results in" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
