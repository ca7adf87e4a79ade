"""Benchmark: median time of one ``Path.nearest`` call for every bundled path.

Two workloads per path, 5000 calls each:

- ``cold``: independent query points within about 2 cm of the path, no hint;
- ``warm``: a hand moving along the path at its nominal speed, sampled every 1 ms with a
  wandering offset of about 1 cm, each call warm-started with the previous answer's ``s``
  (what a control law does every step).

Run: ``PYTHONPATH=. .venv/bin/python benchmarks/bench_paths.py``
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path as FsPath

import numpy as np

from pter_lab.paths import load_path

PATHS = FsPath(__file__).resolve().parent.parent / "paths"
CALLS = 5000


def _queries(path, rng: np.random.Generator, *, moving: bool) -> list[tuple[float, float]]:
    if moving:
        step = (path.speed or 0.1) * 1e-3
        s = (np.arange(CALLS) * step) % path.length if path.closed else np.linspace(0, path.length, CALLS)
        offset = 0.01 * np.sin(np.arange(CALLS) * 2e-3 * np.pi)
    else:
        s = rng.uniform(0.0, path.length, CALLS)
        offset = rng.normal(0.0, 0.02, CALLS)
    out = []
    for si, oi in zip(s, offset, strict=True):
        (x, y), (nx, ny) = path.point_at(float(si)), path.normal_at(float(si))
        out.append((x + oi * nx, y + oi * ny))
    return out


def _median_us(path, queries, *, warm: bool) -> float:
    times = []
    hint = None
    clock = time.perf_counter_ns
    for x, y in queries:
        t0 = clock()
        near = path.nearest(x, y, hint) if warm else path.nearest(x, y)
        times.append(clock() - t0)
        hint = near.s
    return statistics.median(times) / 1e3


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"{'path':<22}{'shape':<10}{'cold µs':>10}{'warm µs':>10}")
    for file in sorted(PATHS.glob("*.yaml")):
        path = load_path(file)
        cold = _median_us(path, _queries(path, rng, moving=False), warm=False)
        warm = _median_us(path, _queries(path, rng, moving=True), warm=True)
        print(f"{file.stem:<22}{path.kind:<10}{cold:>10.1f}{warm:>10.1f}")


if __name__ == "__main__":
    import argparse

    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
