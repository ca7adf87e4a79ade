"""How much of the booked human work is the step's first-order part, and where it goes (not a test).

Human work is booked as F·Δx, the hand's held force over the handle's actual displacement in the
step. A step applies its impulses at once and then moves with the end velocity, so on a handle
the hand accelerates it books ½‖u‖²_{M⁻¹} a step more than the held force would do on the exact
motion (u the hand's joint impulse); ``stopping`` takes the same amount out, the books close,
and both are O(h): they vanish as h → 0. Where friction holds the handle the net impulse is
small and so is this part; where the handle is light, free and the hand's force large, it is
not. Without friction (and m12 = 0) ``human + stopping`` is exactly the work of the held force
on the exact motion within each step, i.e. ΔKE.

This prints, for h = 1, 0.5, 0.25, 0.125 ms:

- ``grab``: a frictionless decoupled device (the bundled inertia and links, no drag, no lag,
  no limits) at rest, the bundled hand (400 N/m, 6 N·s/m) grabbing a target 5 cm away, 2 s;
- ``follower``: a simulated person (``follower``, seed 3) from (0, 0.40) m tracing the square,
  8 s, ``free`` and ``impedance`` + ``cone``, ideal sensors, the bundled device.

Columns: human work, stopping, their sum, ΔKE, and stopping as a share of human work. A closed
loop (the follower) differs at each h (its wander and motor noise draw one number a step, so
another h is another realisation of them), so its figures also change with h beyond the books'
first-order part; ``--cause`` shows it: under ``impedance`` + ``cone`` a trial's human work
changes from 1 to 0.25 ms by a ratio of 0.14–3.2 with the people's wander on, within 3 % with
it off. The README's and docs/energy.md's
figures come from here; ``--study`` adds a small study (6 users × 2 paths × 4 laws at 1, 0.5,
0.25 ms, ~2 min): mean human work and stopping per condition, and the change of the mean
human work per halving of h.

    .venv/bin/python benchmarks/bench_human_work.py            # ~1 min
    .venv/bin/python benchmarks/bench_human_work.py --study
    .venv/bin/python benchmarks/bench_human_work.py --cause    # ~4 min (2 worker processes with the dist extra)
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml

from pter_lab.scenario import Scenario
from pter_lab.session import Session

REPO = Path(__file__).resolve().parents[1]
STEPS = (0.001, 0.0005, 0.00025, 0.000125)
FRICTIONLESS = {
    "version": 1, "name": "bundled inertia, no drag, no coil lag, no stops", "links": {"l1": 0.30, "l2": 0.30},
    "inertia": {"m11": 0.060, "m22": 0.045, "m12": 0.0}, "joint_limits_deg": "none",
    "actuators": {a: {"max_torque": 6.0, "time_constant": 0, "residual": 0}
                  for a in ("brake1", "brake2", "clutch_direct", "clutch_inverting")},
}  # fmt: skip


def _cases(folder: Path) -> dict[str, dict]:
    (folder / "frictionless.yaml").write_text(yaml.safe_dump(FRICTIONLESS), encoding="utf-8")
    grab = {"version": 1, "name": "grab", "device": "frictionless.yaml", "controller": {"law": "free"},
            "duration": 2.0, "sensors": "ideal", "start": {"handle": [0.0, 0.40]},
            "hand": {"targets": [{"t": 0.0, "at": [0.05, 0.40]}]}}  # fmt: skip
    follower = {"version": 1, "name": "follower", "path": str(REPO / "paths" / "square.yaml"), "duration": 8.0,
                "sensors": "ideal", "start": {"handle": [0.0, 0.40]}, "user": {"model": "follower", "seed": 3}}
    return {"grab, free": grab,
            "follower, free": {**follower, "controller": {"law": "free"}},
            "follower, impedance+cone": {**follower, "controller": {"law": "impedance", "translator": "cone"}}}


def _run(folder: Path, case: dict, dt: float) -> tuple[float, float, float]:
    f = folder / "case.yaml"
    f.write_text(yaml.safe_dump({**case, "dt": dt}), encoding="utf-8")
    sc = Scenario.from_yaml(f)
    s = Session.from_scenario(sc)
    for _ in range(sc.steps):
        s.step()
    e = s.metrics(scenario="case", wall_time=0.0)["energy_J"]
    return e["human_work"], e["stopping"], e["kinetic_final"] - e["kinetic_initial"]


def scenarios() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for label, case in _cases(folder).items():
            print(f"{label}")
            print("   h (ms)  human (J)  stopping (J)  human+stopping (J)  ΔKE (J)  stopping / human")
            for dt in STEPS:
                human, stopping, dke = _run(folder, case, dt)
                print(f"  {dt * 1e3:7.3f}  {human:9.5f}  {stopping:12.5f}  {human + stopping:18.5f}  {dke:7.5f}"
                      f"  {-stopping / human:14.1%}")  # fmt: skip


def _study(folder: Path, dt: float, conditions: list[dict], users: int, seed: int, params: dict) -> list[dict]:
    """The rows of a study of ``users`` followers × base_arc, square at step ``dt`` (ideal sensors)."""
    name = f"s_{dt}_{users}_{seed}" + "".join(f"_{k}{v:g}" for k, v in sorted(params.items()))
    f = folder / f"{name}.yaml"
    f.write_text(yaml.safe_dump({
        "version": 1, "name": name, "paths": [str(REPO / "paths" / p) for p in ("base_arc.yaml", "square.yaml")],
        "users": users, "seed": seed, "population": {"model": "follower", "params": params}, "duration": 8.0,
        "dt": dt, "sensors": "ideal", "conditions": conditions}), encoding="utf-8")  # fmt: skip
    out = folder / f"o_{name}"
    workers = ["--workers", "2"] if importlib.util.find_spec("distributed") else []  # (the dist extra)
    subprocess.run([sys.executable, "-m", "pter_lab.cli", "study", str(f), "--engine", "batch", "--out", str(out),
                    "--quiet", *workers], check=True, stdout=subprocess.DEVNULL)  # fmt: skip
    with open(out / "results.csv", newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def study() -> None:
    conditions = [{"law": "free"}, {"law": "damping"}, {"law": "impedance", "translator": "cone"}, {"law": "active"}]
    print("small study (6 users × base_arc, square; ideal sensors): mean human work / stopping (J) per condition")
    got: dict[str, list[tuple[float, float]]] = defaultdict(list)
    with tempfile.TemporaryDirectory() as tmp:
        for dt in STEPS[:3]:
            sums: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0.0])
            for r in _study(Path(tmp), dt, conditions, 6, 2026, {}):
                a = sums[r["condition"]]
                a[0] += float(r["energy_J.human_work"])
                a[1] += float(r["energy_J.stopping"])
                a[2] += 1
            for c, (h, s, n) in sums.items():
                got[c].append((h / n, s / n))
    print("  condition        " + "".join(f"  h = {dt * 1e3:g} ms: human / stopping" for dt in STEPS[:3])
          + "   human work's change per halving of h")  # fmt: skip
    for c, vals in got.items():
        change = ", ".join(f"{b[0] / a[0] - 1:+.1%}" for a, b in zip(vals, vals[1:]))
        print(f"  {c:16s} " + "".join(f"  {h:17.5f} / {s:9.5f}" for h, s in vals) + f"   {change}")


CAUSES = (  # (label, users, population seed, fixed follower parameters)
    ("population seed 2026", 30, 2026, {}),
    ("population seed 7", 30, 7, {}),
    ("seed 2026, no motor noise", 6, 2026, {"noise": 0.0}),
    ("seed 2026, no wander", 6, 2026, {"wander": 0.0}),
    ("seed 2026, no noise, no wander", 6, 2026, {"noise": 0.0, "wander": 0.0}),
)


def cause() -> None:
    """Why the mean human work under impedance + cone moves with h: each trial's change from 1 to
    0.25 ms, with and without the person's random streams (motor noise, wander)."""
    from scipy import stats

    print("impedance + cone, human work at h = 1 / 0.5 / 0.25 ms (followers × base_arc, square; ideal sensors);")
    print("paired change from 1 to 0.25 ms per trial: mean with its 95 % bootstrap CI, Wilcoxon p, range of ratios")
    cond = [{"law": "impedance", "translator": "cone"}]
    with tempfile.TemporaryDirectory() as tmp:
        for label, users, seed, params in CAUSES:
            work = [{(r["user"], r["path"]): float(r["energy_J.human_work"])
                     for r in _study(Path(tmp), dt, cond, users, seed, params)} for dt in STEPS[:3]]  # fmt: skip
            keys = sorted(work[0])
            first, last = np.array([work[0][k] for k in keys]), np.array([work[2][k] for k in keys])
            d = last - first
            ci = stats.bootstrap((d,), np.mean, random_state=0).confidence_interval
            means = " / ".join(f"{np.mean(list(w.values())):.4f}" for w in work)
            ratio = last / first
            print(f"  {label:31s} n = {len(d):3d}: means {means} J; change {d.mean():+.4f} J "
                  f"[{ci.low:+.4f}, {ci.high:+.4f}], p = {stats.wilcoxon(d).pvalue:.3f}, "
                  f"ratios {ratio.min():.2f}–{ratio.max():.2f}")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", action="store_true", help="also a small study at three h (~2 min)")
    ap.add_argument("--cause", action="store_true", help="only why impedance + cone's human work moves with h (~4 min)")
    a = ap.parse_args(argv)
    if a.cause:
        cause()
        return 0
    scenarios()
    if a.study:
        study()
    return 0


if __name__ == "__main__":
    sys.exit(main())
