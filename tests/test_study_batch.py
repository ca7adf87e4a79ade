"""The study's batch engine against the scalar engine: the same rows for the same trials."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from pter_lab.batch import compiled_step
from pter_lab.study.runner import chunks, make_trials
from pter_lab.study.spec import StudySpec
from pter_lab.study.trials import ENGINES, ScalarEngine, run_chunk


def _trials(laws, users=3, duration=0.5, path_index=1):
    spec = StudySpec.from_yaml("studies/passive_laws.yaml").with_overrides(users=users, duration=duration)
    conds = [c for c in spec.conditions if (c.law, c.translator) in laws]
    assert len(conds) == len(laws)
    return [t for t in make_trials(spec, "main", conds, range(users)) if t.path_index == path_index]


# With the compiled kernels the batch engine calls what the scalar calls (docs/studies.md, "Same
# numbers on both engines"): its rows are the scalar's to the bit. The numpy engine (no numba)
# calls numpy's sin, cos and log, which some CPUs' SIMD versions round differently: there the
# issue's bound, 1e-9 relative.
EXACT = compiled_step.enabled()


def _close(a, b, rel=1e-9, floor=1e-12):
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        if EXACT:  # to the bit, a zero's sign included
            return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)
        return abs(a - b) <= max(rel * max(abs(a), abs(b)), floor)
    return a == b and type(a) is type(b)


@pytest.mark.parametrize("laws", [[("free", None), ("damping", None)], [("impedance", "cone")]])
def test_batch_rows_match_scalar_rows(laws):
    """Every column of every row: with the kernels to the bit (a zero's sign included); without
    them identity, law and user parameters, counts and flags exactly, the metrics (floats) to
    1e-9 relative (1e-12 absolute floor for round-off-sized books)."""
    trials = _trials(laws)
    for ch in chunks(trials, 10):
        want = ScalarEngine().run_chunk(ch)
        got = run_chunk(ch, "batch")
        assert len(got) == len(want) == len(ch)
        for w, g in zip(want, got):
            assert list(w) == list(g)
            bad = {k: (w[k], g[k]) for k in w if not _close(w[k], g[k])}
            assert not bad
        assert any(r["energy_J.human_work"] > 0.0 for r in got)  # the users did push


def test_batch_rows_do_not_depend_on_the_chunk():
    """A trial's row is the same to the bit whichever trials share its batch (every seed is the
    user's, and every member's arithmetic is its own: no matrix product over the stacked
    members; ``tests/batch/test_batch_membership.py`` checks every law's trajectories)."""
    trials = _trials([("damping", None)], users=4, duration=0.3)
    whole = run_chunk(trials, "batch")
    parts = run_chunk(trials[:1], "batch") + run_chunk(trials[1:], "batch")
    assert whole == parts


def test_batch_engine_is_registered():
    assert ENGINES["batch"]().name == "batch"
    assert ENGINES["scalar"]().name == "scalar"


def test_cli_engines_write_the_same_csv(tmp_path):
    """`pter-lab study --engine batch` against `--engine scalar` on 6 users × 2 conditions × 1 path
    × 1 s, realistic sensors: with the kernels the same file byte for byte; without them the
    same header and rows, every column but the float metrics byte for byte, the float metrics to
    1e-9 relative (1e-12 absolute floor); the summary names its engine."""
    import csv
    import json

    import yaml

    from pter_lab.cli import main

    repo = Path(__file__).resolve().parent.parent
    study = {"version": 1, "name": "engines", "paths": [str(repo / "paths" / "offset_circle.yaml")], "users": 6,
             "duration": 1.0, "chunk": 6, "conditions": [{"law": "free"}, {"law": "impedance", "translator": "cone"}],
             "baseline": "free"}  # fmt: skip
    f = tmp_path / "engines.yaml"
    f.write_text(yaml.safe_dump(study), encoding="utf-8")
    tables = {}
    for eng in ("scalar", "batch"):
        assert main(["study", str(f), "--out", str(tmp_path / eng), "--quiet", "--engine", eng]) == 0
        with open(tmp_path / eng / "results.csv", newline="") as fh:
            tables[eng] = list(csv.reader(fh))
        assert json.loads((tmp_path / eng / "summary.json").read_text())["timing"]["engine"] == eng
    sc, bt = tables["scalar"], tables["batch"]
    assert sc[0] == bt[0] and len(sc) == len(bt) == 1 + 6 * 2
    if EXACT:
        assert (tmp_path / "scalar" / "results.csv").read_bytes() == (tmp_path / "batch" / "results.csv").read_bytes()
    for a, b in zip(sc[1:], bt[1:]):
        for col, x, y in zip(sc[0], a, b):
            if x == y:
                continue
            assert _close(float(x), float(y)), (col, x, y)


def test_batch_chunks_hold_a_condition_on_every_path():
    """Engine batch: a chunk is one (phase, condition) on every path for max(chunk,
    BATCH_MIN_USERS) consecutive users; every trial is in exactly one chunk; the scalar
    chunking is unchanged (one condition and one path per chunk)."""
    from pter_lab.study.runner import BATCH_MIN_USERS

    spec = StudySpec.from_yaml("studies/passive_laws.yaml").with_overrides(users=BATCH_MIN_USERS + 7, duration=0.1)
    conds = spec.conditions[:2]
    trials = make_trials(spec, "main", conds, range(spec.users))
    work = chunks(trials, 10, "batch")
    assert len(work) == 2 * 2  # 2 conditions, users in blocks of BATCH_MIN_USERS
    assert sorted(id(t) for c in work for t in c) == sorted(id(t) for t in trials)
    for c in work:
        assert len({(t.phase, t.condition) for t in c}) == 1
        assert {t.path_index for t in c} == set(range(len(spec.paths)))
        users = sorted({t.user for t in c})
        assert users == list(range(users[0], users[-1] + 1)) and len(c) == len(users) * len(spec.paths)
    assert len(work[0]) == BATCH_MIN_USERS * len(spec.paths)
    assert all(len({(t.path_index, t.condition) for t in c}) == 1 and len(c) <= 10 for c in chunks(trials, 10))


def test_small_blocks_of_one_law_share_a_batch():
    """A sweep's candidates (one law) on few users are merged, in order, until a chunk holds
    BATCH_MIN_MEMBERS trials: 9 candidates × 40 training users make two
    chunks of 5 and 4 candidates (600 and 480 members on the 3 paths), not 9 of 120; blocks of
    other laws never join them, and a full block stays alone."""
    from pter_lab.study.runner import BATCH_MIN_USERS

    spec = StudySpec.from_yaml("studies/passive_laws.yaml")
    train = make_trials(spec, "train", spec.sweep.candidates, range(40))
    work = chunks(train, 10, "batch")
    assert [(len(c), len({t.condition for t in c})) for c in work] == [(600, 5), (480, 4)]
    assert sorted(id(t) for c in work for t in c) == sorted(id(t) for t in train)
    conds = list(spec.conditions[:2]) + list(spec.sweep.candidates[:3])  # free, damping, 3 of impedance+cone
    main = make_trials(spec, "main", conds, range(40, 40 + BATCH_MIN_USERS + 7))
    work = chunks(main, 10, "batch")
    assert sorted(id(t) for c in work for t in c) == sorted(id(t) for t in main)
    for c in work:
        assert len({(t.phase, t.law) for t in c}) == 1
        assert {t.path_index for t in c} == set(range(len(spec.paths)))
    imp = [c for c in work if c[0].law == "impedance"]  # 3 × 207 user-conditions: 200, 207, 207, 7
    assert [len({(t.condition, t.user) for t in c}) for c in imp] == [200, 207, 207, 7]


def test_translators_of_one_law_share_a_batch():
    """On one path a condition's 200 users are 200 trials: the blocks of one law merge until a
    chunk holds BATCH_MIN_MEMBERS, whatever their translators; other laws stay apart."""
    from pter_lab.study.runner import BATCH_MIN_MEMBERS

    spec = StudySpec.from_yaml("benchmarks/studies/throughput.yaml").with_overrides(duration=0.01)
    trials = make_trials(spec, "main", spec.conditions, range(spec.users))
    work = chunks(trials, 10, "batch")
    assert sorted(id(t) for c in work for t in c) == sorted(id(t) for t in trials)
    sizes = {c[0].law: (len(c), sorted({t.translator or "" for t in c})) for c in work}
    assert len(work) == len(sizes) == 8  # one chunk a law
    assert sizes["impedance"] == (BATCH_MIN_MEMBERS, ["cone", "geometric", "naive"])
    assert all(n == 200 for law, (n, _) in sizes.items() if law != "impedance")


def test_merged_batch_rows_equal_one_batch_per_condition():
    """The rows of a chunk holding three sweep candidates are those of each candidate's own batch,
    to the bit."""
    from pter_lab.study.batch_engine import BatchEngine

    spec = StudySpec.from_yaml("studies/passive_laws.yaml").with_overrides(users=3, duration=0.15)
    trials = make_trials(spec, "train", spec.sweep.candidates[:3], range(3))
    (chunk,) = chunks(trials, 10, "batch")
    merged = BatchEngine().run_chunk(chunk)
    apart = []
    for name in dict.fromkeys(t.condition for t in chunk):
        apart += BatchEngine().run_chunk([t for t in chunk if t.condition == name])
    assert merged == apart
    assert len({r["condition"] for r in merged}) == 3


def test_chunk_files_are_not_shared_between_engines(tmp_path):
    """A chunk written by one engine is never read back by the other (their rows agree to
    round-off, not to the bit), even under the same id; the scalar ids are the plain hash of
    the trials (those of studies run before the engines were told apart)."""
    import hashlib
    import json
    from dataclasses import asdict

    from pter_lab.study.runner import ChunkStore, chunk_id

    trials = _trials([("free", None)], users=2, duration=0.1)
    before = [{k: v for k, v in asdict(t).items() if k != "noise"} for t in trials]  # the default noise: not hashed
    text = json.dumps(before, sort_keys=True, default=str)
    assert chunk_id(trials) == chunk_id(trials, "scalar") == hashlib.sha256(text.encode()).hexdigest()[:20]
    assert chunk_id(trials, "batch") != chunk_id(trials)
    store = ChunkStore(tmp_path)
    rows = [{"a": 1.0}, {"a": 2.0}]
    store.save("c", rows, 0.1, "batch")
    assert store.load("c", "batch") == rows
    assert store.load("c", "scalar") is None
    store.save("c", rows, 0.1, "scalar")
    assert store.load("c", "scalar") == rows and store.load("c", "batch") is None
    store.file("d").write_text(json.dumps({"rows": rows}), encoding="utf-8")  # no engine, no code recorded
    assert store.load("d") is None and store.load("d", "batch") is None and len(store.stale) == 1
    store.file("e").write_text("[1, 2]", encoding="utf-8")  # not a chunk file
    assert store.load("e") is None
