"""The sensors' two noise generators (``noise: mt19937 | philox``): each the stream it names,
the same in both engines, chosen by scenario and study files, carried into results and exports.

Philox words are compared with numpy's own ``Philox`` bit for bit; the Gaussians of the numpy
batch step go through numpy's log/sin/cos (an ulp from the C library's for a few in 10⁴
arguments), hence _TOLERANCE for them.
"""

from __future__ import annotations

import csv
import json
import math
import random
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.batch.noise import (
    MersenneBatchNoise,
    MixedBatchNoise,
    PhiloxBatchNoise,
    batch_noise,
    philox_blocks,
    philox_gauss4,
    philox_keys,
)
from pter_lab.batch.session import BatchSession
from pter_lab.cli import main
from pter_lab.config import Fields
from pter_lab.errors import InputError
from pter_lab.physics.device import SensorSpec
from pter_lab.physics.noise import MersenneNoise, PhiloxNoise, gaussians, make_noise, philox_key
from pter_lab.physics.sensors import Sensors
from pter_lab.scenario import Scenario
from pter_lab.session import Session
from pter_lab.study.spec import StudySpec
from pter_lab.study.trials import metrics_row

_TOLERANCE = 1e-15
SEEDS = [0, 1, 2, 99, 12345, 2**31 - 1, 2**32 - 1]
REPO = Path(__file__).resolve().parents[2]
GUIDED = REPO / "scenarios" / "guided_base_arc.yaml"


# -- the generators ---------------------------------------------------------------------------------
def test_keys_are_numpys_philox_keys():
    for s in SEEDS:
        assert list(philox_key(s)) == np.random.Philox(s).state["state"]["key"].tolist()
    keys = philox_keys(SEEDS)
    assert keys.dtype == np.uint64 and keys.shape == (len(SEEDS), 2)


def test_blocks_are_numpys_philox_words():
    """Block k is numpy's Philox's words 4(k − 1) … 4k − 1, bit for bit, across 300 readings."""
    keys = philox_keys(SEEDS)
    refs = [np.random.Philox(s) for s in SEEDS]
    for k in range(1, 301):
        assert np.array_equal(philox_blocks(keys, k), np.array([r.random_raw(4) for r in refs])), k


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 2**64 - 1), min_size=2, max_size=2), st.integers(1, 2**40))
def test_blocks_at_any_key_and_counter_are_numpys(key, counter):
    """Any key (not only SeedSequence's) and a counter far out: numpy's Philox set to
    (counter − 1) and stepped once gives the same block, on numpy and in the compiled kernel."""
    ref = np.random.Philox(key=np.array(key, dtype=np.uint64), counter=counter - 1).random_raw(4).tolist()
    keys = np.array([key], dtype=np.uint64)
    assert philox_blocks(keys, counter)[0].tolist() == ref
    noise = PhiloxBatchNoise([0])
    noise.keys, noise.reads = keys, counter - 1
    got = noise.next4()[0]
    assert np.all(np.abs(got - np.array(gaussians(ref))) <= _TOLERANCE * np.maximum(1.0, np.abs(got)))


def test_philox_gaussians_are_box_muller_on_numpys_doubles():
    words = np.random.Philox(5).random_raw(4).reshape(1, 4)
    u = np.random.Generator(np.random.Philox(5)).random(4)  # numpy's own doubles of these words
    r1 = math.sqrt(-2.0 * math.log(1.0 - u[1]))
    r2 = math.sqrt(-2.0 * math.log(1.0 - u[3]))
    ref = [math.cos(2 * math.pi * u[0]) * r1, math.sin(2 * math.pi * u[0]) * r1,
           math.cos(2 * math.pi * u[2]) * r2, math.sin(2 * math.pi * u[2]) * r2]  # fmt: skip
    assert np.allclose(philox_gauss4(words)[0], ref, rtol=1e-15, atol=0.0)
    assert gaussians(words[0].tolist()) == tuple(ref)


def test_philox_noise_is_standard_normal():
    """60,000 Gaussians of one stream: mean 0 and variance 1 within their sampling error, and
    scipy's normality test does not reject them."""
    from scipy import stats

    noise = PhiloxNoise(11)
    g = np.array([noise.next4() for _ in range(15_000)]).ravel()
    assert abs(g.mean()) < 4.0 / math.sqrt(len(g))
    assert abs(g.var() - 1.0) < 4.0 * math.sqrt(2.0 / len(g))
    assert stats.normaltest(g).pvalue > 1e-3


def test_scalar_generators_are_the_streams_they_name():
    """mt19937 is ``random.Random(seed).gauss``; philox reading k is block k + 1 (past the
    scalar's first draw-ahead of 64 blocks); a bad name is refused."""
    mt, ref = MersenneNoise(3), random.Random(3)
    ph, keys = PhiloxNoise(3), philox_keys([3])
    for k in range(200):
        assert mt.next4() == tuple(ref.gauss(0.0, 1.0) for _ in range(4))
        assert ph.next4() == gaussians(philox_blocks(keys, k + 1)[0].tolist()), k
    assert isinstance(make_noise("philox", 1), PhiloxNoise) and isinstance(make_noise("mt19937", 1), MersenneNoise)
    with pytest.raises(ValueError, match="expected one of mt19937, philox"):
        make_noise("pcg64", 1)


def test_mersenne_readings_are_the_ones_before_the_choice():
    """A ``mt19937`` reading is ``random.gauss(0, σ)`` added as before the generator was a
    choice (θ1, θ2, then fx, fy), to the bit."""
    spec = SensorSpec(force_noise_N=0.7)
    sens = Sensors(spec, 0.001, seed=21)
    rng = random.Random(21)
    q = sens.quantum
    for k in range(300):
        th, om, f = (0.3 + 1e-4 * k, 1.2 - 2e-4 * k), (0.1, -0.2), (1.5, -2.5)
        r = sens.read(th, om, f)
        want = (round((th[0] + rng.gauss(0.0, sens.angle_noise)) / q) * q,
                round((th[1] + rng.gauss(0.0, sens.angle_noise)) / q) * q)  # fmt: skip
        assert r.theta == want
        assert r.force == (f[0] + rng.gauss(0.0, spec.force_noise_N), f[1] + rng.gauss(0.0, spec.force_noise_N))


@pytest.mark.parametrize("kinds", [["philox"] * 7, ["mt19937", "philox"] * 3 + ["philox"]])
def test_batch_streams_are_the_scalar_ones_per_member(kinds, engine):
    """Every member's stream is its scalar generator's (bit for bit with the kernel); a batch of
    both kinds runs each on its own rows; philox holds 16 bytes a member."""
    noise = batch_noise(kinds, SEEDS)
    refs = [make_noise(k, s) for k, s in zip(kinds, SEEDS)]
    for _ in range(200):  # across an MT19937 twist and the scalar philox's draw-ahead
        g = noise.next4()
        ref = np.array([r.next4() for r in refs])
        if engine == "compiled":
            assert np.array_equal(g, ref)
        else:
            assert np.all(np.abs(g - ref) <= _TOLERANCE * np.maximum(1.0, np.abs(ref)))
    if len(set(kinds)) == 1:
        assert isinstance(noise, PhiloxBatchNoise) and noise.nbytes() == 16 * len(SEEDS)
    else:
        assert isinstance(noise, MixedBatchNoise)
        mt = sum(k == "mt19937" for k in kinds)
        assert noise.nbytes() == 16 * (len(kinds) - mt) + 2496 * mt + 8 * len(kinds)
    assert MersenneBatchNoise(SEEDS).nbytes() == 2496 * len(SEEDS)
    with pytest.raises(ValueError, match="noise generator 'pcg64'"):
        batch_noise(["pcg64"] * 7, SEEDS)


# -- sessions ---------------------------------------------------------------------------------------
def test_a_guided_drag_under_philox_is_the_same_in_both_engines_and_not_the_mersenne_run(engine):
    """impedance + cone on a guided drag, realistic sensors, one batch of both generators: each
    member's angles at every step of the first 0.5 s are its scalar session's (to the bit with
    the kernel, 1e-9 rad without); the two generators' runs of one seed differ."""
    sc = replace(Scenario.from_yaml(GUIDED), sensors_ideal=False)
    scs = [replace(sc, noise=k, seed=s) for k, s in (("philox", 4), ("mt19937", 4), ("philox", 9))]
    batch = BatchSession.from_scenarios(scs)
    refs = [Session.from_scenario(x) for x in scs]
    tol = 0.0 if engine == "compiled" else 1e-9
    for k in range(500):
        batch.step()
        for i, ref in enumerate(refs):
            ref.step()
            d = max(abs(ref.state.theta[0] - batch.theta1[i]), abs(ref.state.theta[1] - batch.theta2[i]))
            assert d <= tol, (scs[i].noise, k, d)
    assert refs[0].sensors.noise.__class__ is PhiloxNoise and refs[1].sensors.noise.__class__ is MersenneNoise
    assert refs[0].state != refs[1].state
    one = BatchSession([sc.device] * 2, [sc.path] * 2, BatchSession.from_scenarios([sc] * 2).law, noise="philox")
    assert one.noise == ("philox", "philox") and isinstance(one.sensors.noise, PhiloxBatchNoise)  # one name: all


# -- files --------------------------------------------------------------------------------------------
def _scenario_dict(**over) -> dict:
    d = yaml.safe_load(GUIDED.read_text())
    d["path"] = str((GUIDED.parent / d["path"]).resolve())
    d.update(over)
    return d


def test_scenario_names_its_generator_and_writes_it_back():
    """A file without ``noise:`` is mt19937 and is written back without it (files made before the
    field read and write as they did); ``noise: philox`` round-trips."""
    plain = Scenario.from_fields(Fields(_scenario_dict(), "/tmp/s.yaml"))
    assert plain.noise == "mt19937" and "noise" not in plain.to_dict()
    ph = Scenario.from_fields(Fields(_scenario_dict(noise="philox"), "/tmp/s.yaml"))
    assert ph.noise == "philox" and ph.to_dict()["noise"] == "philox"
    assert Scenario.from_fields(Fields(ph.to_dict(), "/tmp/s.yaml")).noise == "philox"
    with pytest.raises(InputError) as e:
        Scenario.from_fields(Fields(_scenario_dict(noise="pcg64"), "/tmp/s.yaml"))
    assert (e.value.source, e.value.field, e.value.found) == ("/tmp/s.yaml", "noise", "'pcg64'")
    assert "one of: mt19937, philox" in e.value.expected


@pytest.mark.parametrize("value, found", [("pcg64", "'pcg64'"), (7, "7"), ("<b>x</b>", "'<b>x</b>'")])
def test_a_bad_noise_field_exits_2_with_one_line(value, found, tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(_scenario_dict(noise=value)), encoding="utf-8")
    assert main(["run", str(f)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert f"{f}: noise: found {found}" in err


# -- studies --------------------------------------------------------------------------------------------
def _study(tmp_path: Path, **over) -> Path:
    d = {
        "version": 1, "name": "noise", "paths": [str(REPO / "paths" / "offset_circle.yaml")], "users": 3,
        "duration": 0.3, "chunk": 2, "conditions": [{"law": "free"}, {"law": "impedance"}], "baseline": "free",
    }  # fmt: skip
    d.update(over)
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(d), encoding="utf-8")
    return f


def _rows(file: Path) -> list[dict]:
    with open(file, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def philox_study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("philox")
    f = _study(tmp, noise="philox")
    for engine in ("scalar", "batch"):
        assert main(["study", str(f), "--out", str(tmp / engine), "--engine", engine, "--quiet"]) == 0
    return tmp


def test_a_philox_study_is_the_same_on_both_engines_and_says_its_generator(philox_study):
    """Rows name the generator (``noise``); the batch engine's results.csv is the scalar's (to the
    bit with the kernels); the summary and the report name it too."""
    from pter_lab.batch import compiled_step

    scalar, batch = philox_study / "scalar" / "results.csv", philox_study / "batch" / "results.csv"
    rows = _rows(scalar)
    assert rows and {r["noise"] for r in rows} == {"philox"}
    if compiled_step.enabled():
        assert batch.read_bytes() == scalar.read_bytes()
    assert json.loads((philox_study / "scalar" / "summary.json").read_text())["noise"] == "philox"
    assert "realistic sensors (philox noise)" in (philox_study / "scalar" / "report.md").read_text()
    spec = StudySpec.from_yaml(philox_study / "s.yaml")
    assert spec.noise == "philox"


def test_a_philox_trial_exports_and_replays_exactly(philox_study, tmp_path):
    rows = _rows(philox_study / "scalar" / "results.csv")
    r = rows[-1]  # an impedance trial: the noise reaches the law
    scen = tmp_path / "t.yaml"
    assert main(["study", "export", str(philox_study / "scalar" / "results.csv"), r["row"], "--out", str(scen)]) == 0
    assert yaml.safe_load(scen.read_text())["noise"] == "philox"
    js = tmp_path / "t.json"
    assert main(["run", str(scen), "--json", str(js)]) == 0
    for k, v in metrics_row(json.loads(js.read_text())).items():
        assert ("" if v is None else (repr(v) if isinstance(v, float) else str(v))) == r[k], k


def test_results_written_before_the_noise_column_still_export(tmp_path, capsys):
    """A results.csv without the ``noise`` column exports its trials (as mt19937, what they ran
    with); a bad ``noise`` cell is refused naming the row and the column. (Chunk files written
    before the column are other code's, run again: tests/test_study_hardening.py.)"""
    f = _study(tmp_path)
    out = tmp_path / "out"
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 0
    rows = _rows(out / "results.csv")
    old = tmp_path / "old.csv"
    with open(old, "w", newline="") as fh:
        w = csv.DictWriter(fh, [c for c in rows[0] if c != "noise"], extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    scen = tmp_path / "t.yaml"
    assert main(["study", "export", str(old), rows[-1]["row"], "--out", str(scen)]) == 0
    assert "noise" not in yaml.safe_load(scen.read_text())
    js = tmp_path / "t.json"
    assert main(["run", str(scen), "--json", str(js)]) == 0
    assert repr(json.loads(js.read_text())["path_error_m"]["rms"]) == rows[-1]["path_error_m.rms"]
    bad = tmp_path / "bad.csv"
    with open(bad, "w", newline="") as fh:
        w = csv.DictWriter(fh, list(rows[0]))
        w.writeheader()
        w.writerows([{**r, "noise": "pcg64"} for r in rows])
    capsys.readouterr()
    assert main(["study", "export", str(bad), rows[-1]["row"], "--out", str(tmp_path / "b.yaml")]) == 2
    err = capsys.readouterr().err
    assert f"row {rows[-1]['row']}, column noise: found 'pcg64'" in err and "Traceback" not in err
