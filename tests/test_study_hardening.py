"""pter-lab study against hostile or damaged input: a changed device file, limits on the work,
bad flags, damaged chunk files, output names taken by folders, and a quiet Ctrl-C on Dask.

Every bad input exits 2 with one line naming the file (or flag), the field and the value, and
no traceback."""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

import pytest
import yaml

from pter_lab.cli import main
from pter_lab.study.runner import rows_digest
from tests.procs import interrupt_study

REPO = Path(__file__).resolve().parent.parent
PATHS = REPO / "paths"
DEVICE = REPO / "pter_lab" / "data" / "pter.yaml"
TEN = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
IMPEDANCE_PARAMS = ("stiffness", "damping", "tangent_damping", "mass", "slip_deadband", "estimator", "lag_compensation")


def tiny(**over) -> dict:
    d = {
        "version": 1,
        "name": "hardening",
        "paths": [str(PATHS / "offset_circle.yaml")],
        "users": 2,
        "duration": 0.05,
        "chunk": 1,
        "conditions": [{"law": "free"}, {"law": "impedance"}],
        "baseline": "free",
    }
    d.update(over)
    return d


def write(tmp_path: Path, d: dict, name: str = "s.yaml") -> Path:
    f = tmp_path / name
    f.write_text(yaml.safe_dump(d), encoding="utf-8")
    return f


def run(argv: list[str], capsys) -> tuple[int, str]:
    code = main(["study", *argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def bad(argv: list[str], capsys, *needles: str) -> str:
    """The command exits 2 with one line on stderr holding every needle."""
    code, err = run(argv, capsys)
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


# -- 1. a device file's contents are part of the chunk ids ---------------------------------------
def test_a_changed_device_file_runs_its_chunks_again(tmp_path, capsys):
    dev = tmp_path / "dev.yaml"
    shutil.copy(DEVICE, dev)
    f = write(tmp_path, tiny(device="dev.yaml"))
    out = tmp_path / "o"
    assert run([str(f), "--out", str(out), "--quiet"], capsys)[0] == 0
    first = (out / "results.csv").read_bytes()
    text = dev.read_text(encoding="utf-8")
    assert "m11: 0.060" in text
    dev.write_text(text.replace("m11: 0.060", "m11: 0.6"), encoding="utf-8")
    assert run([str(f), "--out", str(out), "--quiet"], capsys)[0] == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["timing"]["chunks_reused"] == 0 and s["timing"]["trials_run"] == 4
    assert (out / "results.csv").read_bytes() != first
    # the same contents again: every chunk of the first run is reused, the same rows
    dev.write_text(text, encoding="utf-8")
    assert run([str(f), "--out", str(out), "--quiet"], capsys)[0] == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["timing"]["chunks_reused"] == 4 and s["timing"]["trials_run"] == 0
    assert (out / "results.csv").read_bytes() == first


def test_chunk_ids_of_a_bundled_device_are_the_plain_hash_of_the_trials():
    """Studies on "default"/"decoupled" keep the chunk ids they had (their finished chunks
    are reused); only a device file's trials carry (and hash) the device's contents."""
    import hashlib
    from dataclasses import asdict

    from pter_lab.config import Fields
    from pter_lab.study.runner import chunk_id, make_trials
    from pter_lab.study.spec import StudySpec
    from pter_lab.study.trials import DeviceFileTrial, Trial

    for device in ("default", "decoupled"):
        spec = StudySpec.from_fields(Fields(tiny(device=device), "/tmp/s.yaml"))
        trials = make_trials(spec, "main", spec.conditions, range(2))
        assert {type(t) for t in trials} == {Trial}
        # the fields trials had before the noise generator was one (the default's is not hashed)
        before = [{k: v for k, v in asdict(t).items() if k != "noise"} for t in trials]
        text = json.dumps(before, sort_keys=True, default=str)
        assert chunk_id(trials) == hashlib.sha256(text.encode()).hexdigest()[:20]
        philox = StudySpec.from_fields(Fields({**tiny(device=device), "noise": "philox"}, "/tmp/s.yaml"))
        other = make_trials(philox, "main", philox.conditions, range(2))
        assert {t.noise for t in other} == {"philox"} and chunk_id(other) != chunk_id(trials)
    spec = StudySpec.from_fields(Fields(tiny(device=str(DEVICE)), "/tmp/s.yaml"))
    trials = make_trials(spec, "main", spec.conditions, range(2))
    assert {type(t) for t in trials} == {DeviceFileTrial}
    fields = [k for k, f in Trial.__dataclass_fields__.items() if not f.kw_only]
    assert trials[0].device() == Trial(*[getattr(trials[0], k) for k in fields]).device()


def test_chunk_ids_are_those_of_the_code_before_the_noise_field():
    """A chunk id pinned from the code before studies named a noise generator (896c6f3): a
    default-noise trial hashes as it did (older output folders resume), a philox one does not."""
    from dataclasses import replace

    from pter_lab.study.runner import chunk_id
    from pter_lab.study.trials import Trial, freeze
    from pter_lab.users import FollowerParams

    path = freeze({"version": 1, "name": "line", "kind": "line", "start": [-0.1, 0.4], "end": [0.1, 0.4]})
    t = Trial("main", 3, 123456789, FollowerParams(), 0, "/studies/p/line.yaml", path, "impedance+cone", "impedance",
              "cone", (("stiffness", 1500.0),), "default", 1.0, 0.001, False)  # fmt: skip
    assert (chunk_id([t]), chunk_id([t], "batch")) == ("1d849f2e318327f77d5a", "41c16999264f4858104a")
    ph = replace(t, noise="philox")
    assert chunk_id([ph]) != "1d849f2e318327f77d5a" and chunk_id([ph], "batch") != "41c16999264f4858104a"


# -- 2. limits on the work ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "over, needles",
    [
        ({"users": 1e9}, ["users: found 1000000000.0, expected an integer (digits, no point or exponent)"]),
        ({"users": 10**9}, ["users: found 1000000000,"]),
        ({"dt": 1e-12}, ["dt: found 1e-12", ">= 1e-05"]),
        ({"duration": 1e6}, ["duration: found 1000000.0", "<= 3600"]),
        ({"duration": 3600, "dt": 1e-4}, ["dt: found dt = 0.0001 s for a duration of 3600 s (36000000 steps)",
                                          "at most 10000000 steps per trial"]),
        ({"duration": math.inf}, ["duration: found inf, expected a finite number"]),
        ({"sweep": {"law": "impedance", "grid": {k: list(TEN) for k in IMPEDANCE_PARAMS}}},
         ["sweep.grid: found a grid of 10000000 candidates", "at most 10000 sweep candidates"]),
        ({"conditions": [{"law": "free"}, {"law": "impedance", "params": {k: list(TEN) for k in IMPEDANCE_PARAMS}}]},
         ["conditions[1].params: found an entry of 10000000 conditions", "at most 1000 conditions"]),
        ({"conditions": [{"law": "impedance", "translator": ["cone", "naive"],
                          "params": {"stiffness": list(range(501))}}]},
         ["conditions[0].params: found an entry of 1002 conditions (2 × 501)", "at most 1000 conditions"]),
        ({"conditions": [{"law": "impedance", "params": {"stiffness": list(range(600))}},
                         {"law": "damping", "params": {"normal_damping": list(range(401))}}]},
         ["conditions[1].params: found an entry of 401 conditions (1 × 401), after 600 in the entries before"]),
        ({"users": 100000, "conditions": [{"law": "free"}, {"law": "impedance", "params": {"stiffness": TEN}}]},
         ["users: found 100000 users, so 1100000 trials", "at most 1000000 trials"]),
        ({"paths": [str(PATHS / "offset_circle.yaml")] * 1001}, ["paths: found a list of 1001 path files"]),
    ],
)
def test_limits_on_the_work_are_bad_input_before_anything_runs(tmp_path, capsys, over, needles):
    f = write(tmp_path, tiny(**over))
    t0 = time.perf_counter()
    bad([str(f), "--out", str(tmp_path / "o"), "--quiet"], capsys, str(f), *needles)
    assert time.perf_counter() - t0 < 20
    assert not (tmp_path / "o").exists()


def test_a_thousand_conditions_are_allowed():
    from pter_lab.config import Fields
    from pter_lab.study.spec import MAX_CONDITIONS, StudySpec

    d = tiny(conditions=[{"law": "impedance", "translator": ["cone", "naive"], "params": {"stiffness": list(
        range(500))}}], baseline="impedance+cone stiffness=0")  # fmt: skip
    spec = StudySpec.from_fields(Fields(d, "/tmp/s.yaml"))
    assert len(spec.conditions) == MAX_CONDITIONS


@pytest.mark.parametrize(
    "flags, needles",
    [
        (["--users", "1000000000"], ["command line: --users: found 1000000000", "at most 100000 users"]),
        (["--users", "60000"], ["--users: found 60000 users, so 1200000 trials", "at most 1000000 trials"]),
        (["--duration", "inf"], ["--duration: found inf, expected a finite number"]),
        (["--duration", "nan"], ["--duration: found nan, expected a finite number"]),
        (["--duration", "1e6"], ["--duration: found 1000000.0", "<= 3600"]),
        (["--duration", "2000", "--users", "1"], ["--duration: found dt = 0.0001 s for a duration of 2000 s"]),
        (["--workers", "1000"], ["--workers: found 1000, expected an integer from 1 to 256"]),
        (["--workers", "0"], ["--workers: found 0"]),
    ],
)
def test_flags_are_bounded_and_finite(tmp_path, capsys, flags, needles):
    d = tiny(conditions=[{"law": "free"}, {"law": "impedance", "params": {"stiffness": TEN[:9]}}],
             paths=[str(PATHS / "offset_circle.yaml"), str(PATHS / "straight_line.yaml")])  # fmt: skip
    if "2000" in flags:
        d["dt"] = 1e-4
    f = write(tmp_path, d)
    bad([str(f), "--out", str(tmp_path / "o"), "--quiet", *flags], capsys, *needles)
    assert not (tmp_path / "o").exists()


# -- 3. an empty translator list ------------------------------------------------------------------
def test_an_empty_translator_list_is_bad_input_not_a_dropped_condition(tmp_path, capsys):
    f = write(tmp_path, tiny(conditions=[{"law": "free"}, {"law": "impedance", "translator": []}]))
    bad([str(f), "--out", str(tmp_path / "o")], capsys,
        f"{f}: conditions[1].translator: found [], expected a translator name or a non-empty list of them")  # fmt: skip
    sw = {"law": "impedance", "translator": [], "grid": {"stiffness": [1000, 2000]}}
    f = write(tmp_path, tiny(sweep=sw))
    bad([str(f), "--out", str(tmp_path / "o")], capsys, "sweep.translator: found []")


# -- 4. a scheduler address that is not one ---------------------------------------------------------
@pytest.mark.parametrize("address", ["not a url", "", "tcp://"])
def test_a_malformed_scheduler_address_is_bad_input(tmp_path, capsys, address):
    pytest.importorskip("distributed")
    f = write(tmp_path, tiny(users=1))
    bad([str(f), "--out", str(tmp_path / "o"), "--scheduler", address, "--quiet"], capsys,
        "command line: --scheduler: found", "expected the address of a running Dask scheduler")  # fmt: skip


# -- 5. damaged chunk files -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """A finished tiny study: its folder and results."""
    root = tmp_path_factory.mktemp("clean")
    f = write(root, tiny())
    out = root / "o"
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 0
    return f, out, (out / "results.csv").read_bytes()


def _damage(rows: list, how: str) -> list:
    r = rows[0]
    metric = "path_error_m.rms"
    if how == "empty row":
        rows[0] = {}
    elif how == "condition":
        r["condition"] = "zzz"
    elif how == "html metric":
        r[metric] = "<b>x</b>"
    elif how == "nan metric":
        r[metric] = math.nan
    elif how == "inf metric":
        r["energy_J.human_work"] = -math.inf
    elif how == "bool metric":
        r["passivity.violations"] = True
    elif how == "float user":
        r["user"] = float(r["user"])
    elif how == "extra key":
        r["extra"] = 1.0
    elif how == "missing key":
        del r[metric]
    elif how == "not a mapping":
        rows[0] = [1, 2]
    elif how == "user param":
        r["user.delay"] = r["user.delay"] + 1e-9
    elif how == "null where never null":
        r[metric] = None
    elif how == "one row less":
        rows.pop()
    elif how == "absurd metric":
        r[metric] = 1.7e308  # finite, but the study's sums would overflow
    elif how == "negative count":
        r["passivity.violations"] = -(10**30)
    elif how == "huge energy":
        r["energy_J.human_work"] = -1e13
    elif how == "other steps":
        r["steps"], r["sim_time_s"] = r["steps"] - 5, (r["steps"] - 5) * 0.001
    else:
        raise AssertionError(how)
    return rows


@pytest.mark.parametrize(
    "how",
    ["empty row", "condition", "html metric", "nan metric", "inf metric", "bool metric", "float user", "extra key",
     "missing key", "not a mapping", "user param", "null where never null", "one row less", "not JSON",
     "rows not a list", "deep nesting", "absurd metric", "negative count", "huge energy", "other steps",
     "in range, checksum stale"],
)  # fmt: skip
def test_a_damaged_chunk_is_run_again_and_said_so(clean, tmp_path, capsys, how):
    f, src, want = clean
    out = tmp_path / "o"
    shutil.copytree(src, out)
    victim = sorted((out / "chunks").glob("*.json"))[1]
    data = json.loads(victim.read_text())
    if how == "not JSON":
        victim.write_text('{"rows": [', encoding="utf-8")
    elif how == "rows not a list":
        victim.write_text(json.dumps({"engine": "scalar", "rows": {"a": 1}}), encoding="utf-8")
    elif how == "deep nesting":  # json.loads recurses: RecursionError, not ValueError
        victim.write_text("[" * 100_000 + "]" * 100_000, encoding="utf-8")
    elif how == "in range, checksum stale":  # a plausible value: only the checksum tells
        data["rows"][0]["path_error_m.rms"] *= 10.0
        victim.write_text(json.dumps(data), encoding="utf-8")
    else:  # the checksum made to match: the rows' own check must find it
        data["rows"] = _damage(data["rows"], how)
        data["rows_sha256"] = rows_digest(data["rows"])
        victim.write_text(json.dumps(data), encoding="utf-8")  # NaN and Infinity as JSON allows them
    code, err = run([str(f), "--out", str(out), "--quiet"], capsys)
    assert code == 0, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "damaged chunk file" in lines[0] and victim.name in lines[0], err
    assert "running it again" in lines[0]
    s = json.loads((out / "summary.json").read_text())
    assert s["timing"]["trials_run"] == 1 and s["timing"]["chunks_reused"] == 3
    assert (out / "results.csv").read_bytes() == want
    # the chunk was written again, whole: the next run reuses everything, silently
    code, err = run([str(f), "--out", str(out), "--quiet"], capsys)
    assert code == 0 and err.strip() == ""
    assert json.loads((out / "summary.json").read_text())["timing"]["chunks_reused"] == 4


def _copy_of_clean(clean, tmp_path: Path, victim: int) -> tuple[Path, Path, Path]:
    """(study file, a copy of the clean study's folder, the copy's ``victim``-th chunk file)."""
    f, src, _ = clean
    out = tmp_path / "o"
    shutil.copytree(src, out)
    return f, out, sorted((out / "chunks").glob("*.json"))[victim]


def test_a_chunk_file_that_is_a_folder_is_bad_input_before_the_work(clean, tmp_path, capsys):
    f, out, victim = _copy_of_clean(clean, tmp_path, 2)
    victim.unlink()
    victim.mkdir()
    (out / "results.csv").unlink()
    line = bad([str(f), "--out", str(out), "--quiet"], capsys, "--out", str(victim), "a folder")
    assert "chunk" in line
    assert victim.is_dir() and not (out / "results.csv").exists()  # nothing moved, nothing run


# -- 6. output names taken by folders -------------------------------------------------------------
def test_the_output_names_are_every_file_a_study_writes(clean):
    from pter_lab.study.run import OUTPUT_FILES

    _, out, _ = clean
    written = {p.name for p in out.iterdir() if p.name != "chunks"}
    assert written <= set(OUTPUT_FILES)
    assert {"results.csv", "summary.json", "report.md"} <= written


@pytest.mark.parametrize("name", ["results.csv", "summary.json", "report.md", "ci.png", "differences.png"])
def test_an_output_name_that_is_a_folder_is_bad_input_before_the_work(tmp_path, capsys, name):
    f = write(tmp_path, tiny())
    out = tmp_path / "o"
    (out / name).mkdir(parents=True)
    (out / name / "keep.txt").write_text("mine", encoding="utf-8")
    bad([str(f), "--out", str(out), "--quiet"], capsys, "--out", str(out / name), "a folder")
    assert not list(out.glob("chunks/*.json"))  # nothing ran
    assert (out / name / "keep.txt").read_text(encoding="utf-8") == "mine"


def test_an_output_folder_that_is_a_file_is_bad_input(tmp_path, capsys):
    f = write(tmp_path, tiny())
    out = tmp_path / "o"
    out.write_text("mine", encoding="utf-8")
    bad([str(f), "--out", str(out), "--quiet"], capsys, "--out", str(out))
    assert out.read_text(encoding="utf-8") == "mine"


# -- 7. Ctrl-C on a LocalCluster --------------------------------------------------------------------
def test_ctrl_c_on_a_local_cluster_prints_one_line_and_no_worker_tracebacks(tmp_path):
    pytest.importorskip("distributed")
    f = write(tmp_path, tiny(users=10, duration=0.2, paths=[str(PATHS / "offset_circle.yaml"),
                                                            str(PATHS / "straight_line.yaml")]))  # fmt: skip
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "pter_lab.cli", "study", str(f), "--out", str(out), "--workers", "2", "--quiet"]
    proc, err = interrupt_study(cmd, out, 2, group=True)
    assert proc.returncode == 130, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted by SIGINT; finished chunks are kept" in lines[0], err
    deadline = time.monotonic() + 30  # and no worker is left behind
    while time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        pytest.fail("worker processes of the interrupted study are still running")


def test_the_costliest_chunks_are_handed_out_first():
    """Chunks go to the workers by expected cost (steps × the law's step_cost): predictive's
    chunk first, whatever its place in the study, so two workers do not end on it alone."""
    from pter_lab.control import LAWS
    from pter_lab.study.runner import ChunkStore, make_trials, run_trials
    from pter_lab.study.spec import StudySpec

    class Recorder:
        engine = "scalar"

        def __init__(self):
            self.order: list[str] = []

        def map(self, work, progress):
            for j, trials in enumerate(work):
                self.order.append(trials[0].law)
                yield j, [{"user": t.user} for t in trials], 0.0

    assert LAWS["predictive"].step_cost > max(c.step_cost for n, c in LAWS.items() if n != "predictive")
    d = tiny(conditions=[{"law": "free"}, {"law": "damping"}, {"law": "predictive", "translator": "cone"}],
             users=2)  # fmt: skip
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "s.yaml"
        f.write_text(yaml.safe_dump(d))
        spec = StudySpec.from_yaml(f)
        trials = make_trials(spec, "main", spec.conditions, range(spec.users))
        ex = Recorder()
        rows, _ = run_trials(trials, ChunkStore(Path(tmp) / "out"), ex, 10, "study", show_progress=False)
    assert ex.order[0] == "predictive" and sorted(ex.order) == sorted({"free", "damping", "predictive"})
    assert [r["user"] for r in rows] == [t.user for t in trials]  # back in the trials' order


# -- 8. outputs onto the study's own inputs; names; what a study file may name -------------------------
def test_a_study_never_writes_onto_its_own_files(tmp_path, capsys):
    """A path file named like an output, or an output that links to the study file: refused
    before any work, and both files stay as they were."""
    out = tmp_path / "o"
    out.mkdir()
    shutil.copy(PATHS / "straight_line.yaml", out / "report.md")
    f = write(tmp_path, tiny(paths=["o/report.md"]))
    saved = (out / "report.md").read_bytes()
    bad([str(f), "--out", str(out), "--quiet"], capsys, "--out", "which holds report.md but no summary.json")
    bad([str(f), "--out", str(out), "--quiet", "--replace"], capsys, "--out", "report.md", "the path file")
    assert (out / "report.md").read_bytes() == saved and not (out / "chunks").exists()
    g = write(tmp_path, tiny(), "g.yaml")
    out2 = tmp_path / "o2"
    out2.mkdir()
    (out2 / "summary.json").symlink_to(g)
    before = g.read_bytes()
    bad([str(g), "--out", str(out2), "--quiet"], capsys, "--out", "which holds summary.json but no summary.json")
    bad([str(g), "--out", str(out2), "--quiet", "--replace"], capsys, "--out", "summary.json", "the study file")
    assert g.read_bytes() == before and (out2 / "summary.json").is_symlink()


@pytest.mark.parametrize("over, field, needles", [
    ({"name": "a\x07b"}, "name", ["U+0007", "visible text"]),
    ({"name": "x" * 201}, "name", ["201 characters", "at most 200"]),
    ({"name": " "}, "name", ["visible text"]),
    ({"conditions": [{"law": "free", "name": "a\u202eb"}], "baseline": "a\u202eb"}, "conditions[0].name",
     ["U+202E"]),
    ({"conditions": [{"law": "free", "name": ""}], "baseline": ""}, "conditions[0].name", ["visible text"]),
    ({"paths": ["a\0b"]}, "paths[0]", ["NUL"]),
    ({"conditions": [{"law": "free"}, {"law": "impedance", "params": {"estimator": 0.5}}]},
     "conditions[1].params.estimator", ["0.5", "'filter' or 'kalman'"]),
    ({"conditions": [{"law": "free"}, {"law": "predictive", "params": {"plan_every": 1.5}}]},
     "conditions[1].params.plan_every", ["1.5", "integer"]),
    ({"conditions": [{"law": "free"}, {"law": "impedance", "params": {"lag_compensation": [0, 0.5]}}]},
     "conditions[1].params.lag_compensation[1]", ["0.5"]),
])  # fmt: skip
def test_names_and_parameters_are_checked_as_in_a_scenario(tmp_path, capsys, over, field, needles):
    f = write(tmp_path, tiny(**over))
    bad([str(f), "--out", str(tmp_path / "o"), "--quiet"], capsys, f"{f}: {field}: found", *needles)
    assert not (tmp_path / "o").exists()


def test_a_parameter_by_name_is_read_as_in_a_scenario():
    from pter_lab.config import Fields
    from pter_lab.study.spec import StudySpec

    d = tiny(conditions=[{"law": "free"}, {"law": "impedance", "params": {"estimator": ["filter", "kalman"]}}])
    spec = StudySpec.from_fields(Fields(d, "s.yaml"))
    assert [c.params_dict().get("estimator") for c in spec.conditions] == [None, 0.0, 1.0]


def test_a_folder_whose_name_is_not_utf8_is_refused_before_the_work(tmp_path, capsys):
    folder = Path(os.fsdecode(os.fsencode(tmp_path) + b"/bad\xffdir"))
    folder.mkdir()
    shutil.copy(PATHS / "straight_line.yaml", folder / "line.yaml")
    f = write(folder, tiny(paths=["line.yaml"]))
    bad([str(f), "--out", str(folder / "o"), "--quiet"], capsys, "paths[0]", "UTF-8", "rename the folder")
    assert not (folder / "o").exists()


def test_an_out_whose_chunks_is_a_file_names_that_file(tmp_path, capsys):
    from pter_lab.cli import main

    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"version": 1, "paths": [str(REPO / "paths" / "base_arc.yaml")], "users": 1,
                                 "duration": 0.01, "conditions": [{"law": "free"}]}), encoding="utf-8")  # fmt: skip
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "chunks").write_text("mine", encoding="utf-8")
    assert main(["study", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"({tmp_path / 'o' / 'chunks'}: File exists), expected a writable folder whose `chunks` is a folder" in err
    assert (tmp_path / "o" / "chunks").read_text() == "mine"


# -- chunk files of other code; exports on changed files; an earlier run's figures ---------------
def test_chunks_of_other_code_are_run_again_never_mixed(clean, tmp_path, capsys, monkeypatch):
    """A chunk file names the code that computed it: after a code change (another version, an
    edited checkout) its rows are another model's, so a rerun computes them again and says so;
    a folder whose files lost half their chunks does not mix the two models' rows."""
    from pter_lab.study import runner

    f, src, want = clean
    out = tmp_path / "o"
    shutil.copytree(src, out)
    mine = runner.code_fingerprint()
    chunk_files = sorted((out / "chunks").glob("*.json"))
    assert {tuple(json.loads(c.read_text())["code"]) for c in chunk_files} == {mine}
    assert json.loads((out / "summary.json").read_text())["software"]["code"] == mine[1]
    monkeypatch.setattr(runner, "code_fingerprint", lambda: ("9.9", "0123456789abcdef"))
    chunk_files[0].unlink()  # an interrupted run of the other code: some chunks of each
    code, err = run([str(f), "--out", str(out), "--quiet"], capsys)
    assert code == 0
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "3 chunk files" in lines[0] and "computed by other code" in lines[0], err
    assert f"pter-lab {mine[0]} with code {mine[1]}" in lines[0]
    assert "pter-lab 9.9 with code 0123456789abcdef" in lines[0]
    s = json.loads((out / "summary.json").read_text())
    assert s["timing"]["trials_run"] == 4 and s["timing"]["chunks_reused"] == 0
    assert s["software"]["code"] == "0123456789abcdef"
    for c in (out / "chunks").glob("*.json"):
        assert json.loads(c.read_text())["code"] == ["9.9", "0123456789abcdef"]
    # a chunk file that names no code (written before files named theirs): run again too
    victim = sorted((out / "chunks").glob("*.json"))[0]
    data = json.loads(victim.read_text())
    del data["code"]
    victim.write_text(json.dumps(data), encoding="utf-8")
    code, err = run([str(f), "--out", str(out), "--quiet"], capsys)
    assert code == 0 and "1 chunk file in" in err and "no code recorded" in err, err
    assert json.loads((out / "summary.json").read_text())["timing"]["trials_run"] == 1


def test_a_chunk_file_s_code_record_is_shown_not_trusted(clean, tmp_path, capsys):
    f, out, victim = _copy_of_clean(clean, tmp_path, 0)
    data = json.loads(victim.read_text())
    data["code"] = ["\x1b[2J<script>", "zz"]
    victim.write_text(json.dumps(data), encoding="utf-8")
    code, err = run([str(f), "--out", str(out), "--quiet"], capsys)
    assert code == 0 and "an unreadable code record" in err and "<script>" not in err and "\x1b" not in err


def _export_study(tmp_path: Path, capsys) -> tuple[Path, Path, Path]:
    """A finished tiny study on a copied device file and path file: (results, device, path)."""
    dev, path = tmp_path / "dev.yaml", tmp_path / "line.yaml"
    shutil.copy(DEVICE, dev)
    shutil.copy(PATHS / "offset_circle.yaml", path)
    f = write(tmp_path, tiny(device="dev.yaml", paths=["line.yaml"], conditions=[{"law": "free"}, {"law": "damping"}]))
    out = tmp_path / "o"
    assert run([str(f), "--out", str(out), "--quiet"], capsys)[0] == 0
    return out / "results.csv", dev, path


@pytest.mark.parametrize("cell", ["+1", " 1", "1.0", "\u0661", "01"])
def test_export_names_a_row_cell_that_is_no_row_number_and_refuses_a_huge_line(tmp_path, capsys, cell):
    """A `row` cell a study would not write is named by its data row and column (it read as
    "ROW: found 1, expected a row number … (0 .. 3)" on the command line); a line past 65,536
    bytes is refused, as a trace's is."""
    import csv

    results, _, _ = _export_study(tmp_path, capsys)
    rows = list(csv.reader(results.open(newline="", encoding="utf-8")))
    rows[2][0] = cell
    with results.open("w", newline="", encoding="utf-8") as fh:
        csv.writer(fh).writerows(rows)
    bad(["export", str(results), "1", "--out", str(tmp_path / "t.yaml")], capsys,
        f"{results}: data row 2, column row: found {cell!r}, expected a row number as a study writes it")
    rows[2][0] = "1"
    rows[2][-1] = "x" * 70_000
    with results.open("w", newline="", encoding="utf-8") as fh:
        csv.writer(fh).writerows(rows)
    bad(["export", str(results), "1", "--out", str(tmp_path / "t.yaml")], capsys,
        f"{results}: line 3: found a line of more than 65536 bytes")
    assert not (tmp_path / "t.yaml").exists()


def test_results_name_the_digests_of_the_files_their_trials_ran_on(tmp_path, capsys):
    import csv

    from pter_lab.config import load_yaml
    from pter_lab.paths import load_path
    from pter_lab.study.trials import digest, freeze

    results, dev, path = _export_study(tmp_path, capsys)
    rows = list(csv.DictReader(results.open(encoding="utf-8")))
    assert {r["path_digest"] for r in rows} == {digest(freeze(load_path(path).to_dict()))}
    assert {r["device_digest"] for r in rows} == {digest(freeze(load_yaml(dev)[0]))}
    assert all(len(r["path_digest"]) == 16 for r in rows)


@pytest.mark.parametrize("changed", ["device", "path"])
def test_export_refuses_a_file_changed_since_the_study(tmp_path, capsys, changed):
    """A row replays exactly only on the files it ran on: a device or path file edited since
    the study is refused (naming the row, the column and the file), and accepted again once
    restored; an edit that leaves the contents as read (a comment) is not a change."""
    results, dev, path = _export_study(tmp_path, capsys)
    victim = dev if changed == "device" else path
    text = victim.read_text(encoding="utf-8")
    victim.write_text("# a comment, the same contents\n" + text, encoding="utf-8")
    scenario = tmp_path / "trial.yaml"
    assert main(["study", "export", str(results), "3", "--out", str(scenario)]) == 0
    if changed == "device":
        edited = text.replace("m11: 0.060", "m11: 0.061")
    else:
        edited = text.replace("radius: 0.08", "radius: 0.081")
    assert edited != text
    victim.write_text(edited, encoding="utf-8")
    capsys.readouterr()
    line = bad(["export", str(results), "3", "--out", str(tmp_path / "t2.yaml")], capsys,
               str(results), "row 3, column " + changed + "_digest", "has changed since the study ran", str(victim))
    assert "Traceback" not in line
    assert not (tmp_path / "t2.yaml").exists()
    victim.write_text(text, encoding="utf-8")
    assert main(["study", "export", str(results), "3", "--out", str(tmp_path / "t2.yaml")]) == 0


@pytest.mark.parametrize("engine", ["scalar", "batch"])
def test_a_step_the_physics_cannot_compute_is_one_line_naming_the_trial(tmp_path, capsys, monkeypatch, engine):
    """As `run` says it: exit 1, one line naming the trial(s) and the time, no traceback. (The
    failure is raised by the `impedance` law after 20 steps: a device whose step really fails is
    refused by the files' checks now.)"""
    from pter_lab.batch.control.impedance import BatchImpedance
    from pter_lab.control.impedance import Impedance
    from pter_lab.physics.dynamics import StepError

    cls = Impedance if engine == "scalar" else BatchImpedance
    real, calls = cls.control, {"n": 0}

    def control(self, *a, **kw):
        calls["n"] += 1
        if calls["n"] > 20:
            raise StepError("the implicit midpoint step did not converge (injected)")
        return real(self, *a, **kw)

    monkeypatch.setattr(cls, "control", control)
    f = write(tmp_path, tiny())
    code, err = run([str(f), "--out", str(tmp_path / "o"), "--quiet", "--engine", engine], capsys)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 1 and len(lines) == 1, err
    assert lines[0].startswith("pter-lab study: simulation failed in ") and "under impedance+cone" in lines[0]
    assert "at t = 0.02 s" in lines[0] and "(injected)" in lines[0] and "finished chunks are kept" in lines[0]


def test_the_default_out_folder_is_not_another_study_s(tmp_path, capsys, monkeypatch):
    """Two study files of one name in two folders share the default out/<name>: the second
    is refused (exit 2, nothing run) until it is given its own --out; the same study resumes."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first = write(tmp_path / "a", tiny(), "x.yaml")
    assert run([str(first), "--quiet"], capsys)[0] == 0
    before = (tmp_path / "out" / "x" / "results.csv").read_bytes()
    bad([str(write(tmp_path / "b", tiny(users=3), "x.yaml")), "--quiet"], capsys,
        "--out: found nothing, so out/x, which holds the results of", str(first), "an --out folder for this study")
    assert (tmp_path / "out" / "x" / "results.csv").read_bytes() == before
    assert run([str(first), "--quiet"], capsys)[0] == 0  # the same study: resumed
    assert run([str(tmp_path / "b" / "x.yaml"), "--quiet", "--out", str(tmp_path / "other")], capsys)[0] == 0
    assert run([str(tmp_path / "b" / "x.yaml"), "--quiet", "--replace"], capsys)[0] == 0  # asked for
    summary = json.loads((tmp_path / "out" / "x" / "summary.json").read_text(encoding="utf-8"))
    assert summary["source_path"] == os.path.realpath(tmp_path / "b" / "x.yaml")


def test_an_out_folder_of_another_study_is_refused_unless_replace(tmp_path, capsys):
    """A typed --out that names another study's folder (its summary.json names another study
    file) is refused before any work, its results kept byte for byte; --replace replaces them
    with this study's (which then resumes there without it)."""
    a = write(tmp_path, tiny(), "a.yaml")
    b = write(tmp_path, tiny(users=3), "b.yaml")
    o = tmp_path / "o"
    assert run([str(a), "--out", str(o), "--quiet"], capsys)[0] == 0
    before = {n: (o / n).read_bytes() for n in ("results.csv", "summary.json", "report.md")}
    chunks = sorted(p.name for p in (o / "chunks").iterdir())
    bad([str(b), "--out", str(o), "--quiet"], capsys, f"--out: found {o}, which holds the results of",
        str(a), "a folder for this study (or --replace")
    assert {n: (o / n).read_bytes() for n in before} == before
    assert sorted(p.name for p in (o / "chunks").iterdir()) == chunks
    assert run([str(b), "--out", str(o), "--quiet", "--replace"], capsys)[0] == 0
    summary = json.loads((o / "summary.json").read_text(encoding="utf-8"))
    assert summary["source_path"] == os.path.realpath(b) and summary["users"] == 3
    assert run([str(b), "--out", str(o), "--quiet"], capsys)[0] == 0  # its own folder now: resumes
    assert run([str(a), "--out", str(o), "--quiet", "--replace"], capsys)[0] == 0  # a's chunks reused
    assert (o / "results.csv").read_bytes() == before["results.csv"]


def test_results_no_summary_names_are_not_replaced_but_an_interrupted_folder_is_free(tmp_path, capsys):
    """A folder with a results.csv whose summary.json is missing, corrupt or not a mapping is
    refused (whose results they are cannot be told), unless --replace; a folder holding only
    chunks (a study stopped before its outputs) is taken, its chunks kept."""
    a = write(tmp_path, tiny(), "a.yaml")
    b = write(tmp_path, tiny(users=3), "b.yaml")
    o = tmp_path / "o"
    assert run([str(a), "--out", str(o), "--quiet"], capsys)[0] == 0
    before = (o / "results.csv").read_bytes()
    for damage in ("{", "[1, 2]", '{"source_path": 5}', None):
        if damage is None:
            (o / "summary.json").unlink()
        else:
            (o / "summary.json").write_text(damage, encoding="utf-8")
        bad([str(b), "--out", str(o), "--quiet"], capsys, f"--out: found {o}, which holds results.csv, ",
            "but no summary.json that names its study", "or --replace")  # fmt: skip
        assert (o / "results.csv").read_bytes() == before
    assert run([str(b), "--out", str(o), "--quiet", "--replace"], capsys)[0] == 0
    for name in ("results.csv", "summary.json", "report.md", "ci.png", "differences.png"):
        (o / name).unlink(missing_ok=True)  # (figures: with matplotlib)
    chunks = sorted(p.name for p in (o / "chunks").iterdir())
    assert run([str(a), "--out", str(o), "--quiet"], capsys)[0] == 0  # only chunks: free, and they stay
    assert set(chunks) <= {p.name for p in (o / "chunks").iterdir()}
    assert (o / "results.csv").read_bytes() == before


@pytest.mark.parametrize("names", [("report.md",), ("summary.json", "ci.png"), ("differences.png",)])
def test_files_of_the_users_own_with_a_studys_output_names_are_not_replaced(tmp_path, capsys, names):
    """A folder with a report.md, summary.json or figure that no study's summary names (the
    user's own notes) is refused before any work and left as it was; --replace takes it."""
    a = write(tmp_path, tiny(), "a.yaml")
    o = tmp_path / "o"
    o.mkdir()
    mine = {n: f"my own {n}: not a study's\n".encode() for n in names}
    for n, text in mine.items():
        (o / n).write_bytes(text)
    order = ("results.csv", "summary.json", "report.md", "ci.png", "differences.png")
    held = ", ".join(sorted(names, key=order.index))
    bad([str(a), "--out", str(o), "--quiet"], capsys, f"--out: found {o}, which holds {held} but no summary.json "
        "that names its study", "or --replace")  # fmt: skip
    assert {n: (o / n).read_bytes() for n in mine} == mine and sorted(p.name for p in o.iterdir()) == sorted(names)
    assert run([str(a), "--out", str(o), "--quiet", "--replace"], capsys)[0] == 0
    assert json.loads((o / "summary.json").read_text(encoding="utf-8"))["source_path"] == os.path.realpath(a)


def test_export_never_writes_onto_the_study_file_its_results_name(tmp_path, capsys):
    """The study file that made the results (summary.json's source_path) is an input of an
    export, as the results, path and device files are: refused as --out, left as it was."""
    a = write(tmp_path, tiny(), "a.yaml")
    o = tmp_path / "o"
    assert run([str(a), "--out", str(o), "--quiet"], capsys)[0] == 0
    before = a.read_bytes()
    bad(["export", str(o / "results.csv"), "1", "--out", str(a)], capsys, "--out: found ",
        f"expected a file other than the study file {os.path.realpath(a)} (named by {o / 'summary.json'})")
    assert a.read_bytes() == before


def test_export_says_when_the_study_ran_on_other_code(clean, tmp_path, capsys, monkeypatch):
    """A row replays exactly with the code that computed it (summary.json's `software`): an
    export from another code's study is written, and stderr says the replay may differ."""
    from pter_lab.study import runner

    f, out, _ = _copy_of_clean(clean, tmp_path, 0)
    scen = tmp_path / "t.yaml"
    assert main(["study", "export", str(out / "results.csv"), "1", "--out", str(scen)]) == 0
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(runner, "code_fingerprint", lambda: ("9.9", "0123456789abcdef"))
    assert main(["study", "export", str(out / "results.csv"), "1", "--out", str(scen)]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "computed by pter-lab" in err
    assert "this is pter-lab 9.9 with code 0123456789abcdef" in err and "may differ from the row" in err


def test_a_path_that_starts_where_the_jacobian_is_singular_is_refused(tmp_path, capsys):
    """Every trial starts on its path's start point, as a scenario's `start:` (which refuses
    such a pose): a study names the path before any work."""
    dev = DEVICE.read_text(encoding="utf-8").replace(
        "joint_limits_deg: {theta1: [-60, 150], theta2: [30, 240], elbow: [25, 155]}", "joint_limits_deg: none")
    assert "joint_limits_deg: none" in dev
    (tmp_path / "nolim.yaml").write_text(dev, encoding="utf-8")
    (tmp_path / "edge.yaml").write_text("version: 1\nname: edge\nshape: line\nstart: [0.6, 0.0]\nend: [0.4, 0.1]\n")
    f = write(tmp_path, tiny(device="nolim.yaml", paths=["edge.yaml"]))
    bad([str(f), "--out", str(tmp_path / "o"), "--quiet"], capsys, "paths[0]: found 'edge.yaml'",
        "the Jacobian is singular")
    assert not (tmp_path / "o").exists()


def test_the_default_out_check_knows_a_study_by_its_file_not_by_how_it_was_typed(tmp_path, capsys, monkeypatch):
    """The same study typed relative to two folders is one study (it resumes); another file
    typed the same way is another (refused)."""
    (tmp_path / "d").mkdir()
    write(tmp_path / "d", tiny(), "x.yaml")
    monkeypatch.chdir(tmp_path)
    assert run(["d/x.yaml", "--out", "d/out/x", "--quiet"], capsys)[0] == 0
    monkeypatch.chdir(tmp_path / "d")
    assert run(["x.yaml", "--quiet"], capsys)[0] == 0  # out/x here is d/out/x: the same study
    (tmp_path / "e").mkdir()
    write(tmp_path / "e", tiny(users=3), "x.yaml")
    (tmp_path / "e" / "out").symlink_to(tmp_path / "d" / "out")
    monkeypatch.chdir(tmp_path / "e")
    bad(["x.yaml", "--quiet"], capsys, "which holds the results of", str(tmp_path / "d" / "x.yaml"))
