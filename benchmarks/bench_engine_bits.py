"""Random study files on both engines: which rows does the batch engine give to the bit?

Each seed writes a random study file (1–3 bundled paths, the default or the decoupled device,
2–7 simulated users with default or widened population ranges, dt 0.5–4 ms, 0.4–1.2 s, ideal
sensors unless ``--realistic``, 1–3 conditions of random laws, translators and parameter values
drawn inside their declared ranges), runs it with ``pter-lab study --engine scalar`` and
``--engine batch``, and compares the two ``results.csv`` cell by cell. It prints, per seed,
whether the files are identical, and over all seeds the rows that differ by the condition's law
(with its translator) and by path kind, the columns that differ, and the largest relative
difference of the headline metrics (RMS and max path error, human work, progress).

With the compiled kernels the tests hold the engines to the bit on the bundled scenarios; this
measures it on random studies (since 2026-12-24: every file identical, ideal and realistic
sensors). Without numba (``PTER_LAB_COMPILED=0``) the bar is 1e-9, and the files are identical
where numpy's sin, cos and log are the C library's.

Run: .venv/bin/python benchmarks/bench_engine_bits.py [--seeds 1 40] [--realistic] [--noise philox] [--keep DIR]
(about 15 s a seed on this machine.)
"""

from __future__ import annotations

import argparse
import csv
import random
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pter_lab.control import LAWS  # noqa: E402
from pter_lab.control.translators import TRANSLATORS  # noqa: E402

PATHS = ("base_arc", "figure_eight", "offset_circle", "radial_line", "s_curve", "square", "straight_line")
CHOICES = {"estimator", "lag_compensation"}  # drawn 0 or 1
FIXED = {"chained", "reference", "candidates", "dynamic", "clutches", "nominal_follows_push", "horizon_steps",
         "plan_every"}  # fmt: skip
HEADLINE = ("path_error_m.rms", "path_error_m.max", "energy_J.human_work", "progress_m")


def study_file(seed: int, sensors: str, noise: str = "mt19937") -> dict:
    """The random study of ``seed`` (a dict for yaml); ``noise``: the sensors' generator (named in
    the file when it is not the default, drawn from nothing: the study is otherwise the same)."""
    r = random.Random(seed)
    conds = []
    for _ in range(r.randint(1, 3)):
        law = r.choice([name for name in LAWS if name != "lock"])
        c: dict = {"law": law}
        if getattr(LAWS[law], "uses_translator", False):
            c["translator"] = r.choice(sorted(TRANSLATORS))
        ps = {}
        for p in LAWS[law].params:
            if p.name in CHOICES:
                if r.random() < 0.3:
                    ps[p.name] = r.choice([0, 1])
            elif p.name not in FIXED and r.random() < 0.4:
                hi = min(p.maximum, max(p.default * 4, p.minimum + 1e-3))
                ps[p.name] = round(r.uniform(p.minimum, hi), 4)
        if ps:
            c["params"] = ps
        if c not in conds:  # two equal entries would be one condition named twice
            conds.append(c)
    pop: dict = {"model": "follower"}
    if r.random() < 0.5:
        pop["params"] = {"speed": [0.03, 0.25], "delay": [0.05, 0.3], "stiffness": [100, 900], "noise": [0.0, 0.15]}
    return {
        "version": 1,
        "name": f"engine bits {seed}",
        "device": r.choice(["default", str(ROOT / "pter_lab/data/pter_decoupled.yaml")]),
        "paths": [str(ROOT / "paths" / f"{p}.yaml") for p in r.sample(PATHS, r.randint(1, 3))],
        "users": r.randint(2, 7),
        "seed": r.randint(0, 10**6),
        "population": pop,
        "duration": r.choice([0.4, 0.8, 1.2]),
        "dt": r.choice([0.0005, 0.001, 0.002, 0.004]),
        "sensors": sensors,
        "chunk": r.randint(1, 5),
        "conditions": conds,
        **({} if noise == "mt19937" else {"noise": noise}),
    }


def run(study: Path, out: Path, engine: str) -> list[dict]:
    cmd = [sys.executable, "-m", "pter_lab.cli", "study", str(study), "--out", str(out), "--engine", engine, "--quiet"]
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    with open(out / "results.csv", newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs=2, default=[1, 40], metavar=("FIRST", "LAST"))
    ap.add_argument("--realistic", action="store_true", help="realistic sensors (default: ideal)")
    ap.add_argument("--noise", choices=("mt19937", "philox"), default="mt19937",
                    help="the sensors' noise generator of every study (with --realistic)")
    ap.add_argument("--keep", type=Path, help="keep the study files and outputs in this folder")
    args = ap.parse_args()
    work = args.keep or Path(tempfile.mkdtemp(prefix="engine-bits-"))
    work.mkdir(parents=True, exist_ok=True)
    sensors = "realistic" if args.realistic else "ideal"
    same_files = rows = 0
    by_law: Counter = Counter()
    by_law_rows: Counter = Counter()
    columns: Counter = Counter()
    worst = 0.0
    seeds = range(args.seeds[0], args.seeds[1] + 1)
    for seed in seeds:
        f = work / f"study_{seed}.yaml"
        f.write_text(yaml.safe_dump(study_file(seed, sensors, args.noise), sort_keys=False))
        a = run(f, work / f"out_{seed}" / "scalar", "scalar")
        b = run(f, work / f"out_{seed}" / "batch", "batch")
        assert len(a) == len(b), f"seed {seed}: {len(a)} rows against {len(b)}"
        differ = 0
        for ra, rb in zip(a, b):
            label = ra["law"] + (f"+{ra['translator']}" if ra["translator"] else "")
            by_law_rows[label] += 1
            cols = [k for k in ra if ra[k] != rb[k]]
            if not cols:
                continue
            differ += 1
            by_law[(label, Path(ra["path_file"]).stem)] += 1
            columns.update(cols)
            for k in HEADLINE:
                x, y = float(ra[k]), float(rb[k])
                if x != y:
                    worst = max(worst, abs(x - y) / max(abs(x), abs(y)))
        rows += len(a)
        same_files += differ == 0
        print(f"seed {seed}: {len(a)} rows, " + ("identical" if differ == 0 else f"{differ} differ"), flush=True)
    print(f"\n{same_files} of {len(seeds)} results.csv identical; {sum(by_law.values())} of {rows} rows differ "
          f"({sensors} sensors, {args.noise} noise)")  # fmt: skip
    print("rows that differ, by condition and path (of the condition's rows in all):")
    for (label, kind), k in sorted(by_law.items()):
        print(f"  {label:28s} {kind:14s} {k:4d} (of {by_law_rows[label]})")
    print("columns that differ (rows):", ", ".join(f"{c} {k}" for c, k in columns.most_common(8)) or "none")
    print(f"largest relative difference of a headline metric: {worst:.2e}")
    if not args.keep:
        shutil.rmtree(work)


if __name__ == "__main__":
    main()
