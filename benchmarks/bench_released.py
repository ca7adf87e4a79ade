"""What the active twin does on ``scenarios/released_off_path.yaml``, over sensor seeds (not a test).

The hand lets go 1 cm off the line y = 0.35 m (x from −0.25 to 0.25 m) under a stiff,
undamped impedance (20,000 N/m). For each estimator (the file's ``filter`` and the default
``kalman``) and each seed this runs the ``active`` twin for the file's 3 s and prints the
motors' work, the kinetic energy at the end, how often the handle crossed the line, how far
off the line it went, how far along it it was pushed, and the path error's maximum (which
includes the distance past the line's end), then the range of each over the seeds. The
README's and docs/laws.md's figures for this scenario come from it.

    .venv/bin/python benchmarks/bench_released.py             # 12 seeds per estimator (~15 s)
    .venv/bin/python benchmarks/bench_released.py --seeds 4
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from pter_lab.scenario import Scenario
from pter_lab.session import Session

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "released_off_path.yaml"
LINE_Y = 0.35  # m: the file's path, paths/straight_line.yaml
COLUMNS = ("motor J", "KE end J", "crossings", "off max mm", "along max mm", "path err max mm")


def run(seed: int, estimator: str) -> tuple[float, ...]:
    """One run of the twin: the figures of COLUMNS."""
    sc = Scenario.from_yaml(SCENARIO)
    c = sc.controller
    ctrl = dataclasses.replace(c, params={**c.params, "estimator": estimator})
    sc = dataclasses.replace(sc, seed=seed, controller=ctrl)
    s = Session.from_scenario(sc, law="active")
    x, off = [], []
    for _ in range(sc.steps):
        hx, hy = sc.device.handle(*s.step().state.theta)
        x.append(hx)
        off.append(hy - LINE_Y)
    off_a = np.array(off)
    crossings = int(np.sum(np.sign(off_a[1:]) * np.sign(off_a[:-1]) < 0))
    m = s.metrics(scenario=sc.name, wall_time=0.0)
    e = m["energy_J"]
    return (e["motor_work"], e["kinetic_final"], crossings, 1e3 * float(np.abs(off_a).max()), 1e3 * max(x),
            1e3 * m["path_error_m"]["max"])  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=12, help="sensor seeds 0 … N−1 per estimator (default 12)")
    args = ap.parse_args()
    if args.seeds < 1:
        ap.error(f"--seeds: {args.seeds} found, expected at least 1")
    print(f"active twin on {SCENARIO.name}, 3 s, seeds 0–{args.seeds - 1}")
    for est in ("filter", "kalman"):
        rows = []
        print(f"\nestimator {est}: seed, " + ", ".join(COLUMNS))
        for seed in range(args.seeds):
            rows.append(run(seed, est))
            print(f"  {seed:3d}  " + "  ".join(f"{v:.4g}" for v in rows[-1]), flush=True)
        a = np.array(rows)
        past = int(np.sum(a[:, 4] > 250.0))
        print("  range: " + ", ".join(f"{k} {lo:.4g}–{hi:.4g}" for k, lo, hi in zip(COLUMNS, a.min(0), a.max(0))))
        print(f"  past the line's end (x > 0.25 m): {past} of {len(rows)} seeds")


if __name__ == "__main__":
    main()
