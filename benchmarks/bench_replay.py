"""What *Replay selected scenario* (and ``serve --replay FILE.yaml``) costs: loading a scenario
for replay runs it headless, every row kept (not a test).

Prints, for the bundled guided base-arc drag lengthened to ``--seconds`` (1 kHz: that many
thousand rows): the wall time of the first load (the run), of the second load of the same
file (the kept run: the file read and checked, no run), the bytes a row the replay holds, and
the peak memory of a load (``tracemalloc`` on a run of ``--memory-seconds``: it slows Python
several times, so it is kept apart from the timing).

    .venv/bin/python benchmarks/bench_replay.py [--seconds 100] [--memory-seconds 30]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from bench_inputs import traced_load

from pter_lab import replay as replay_module
from pter_lab.replay import load_replay

ROOT = Path(__file__).resolve().parents[1]


def scenario_file(folder: Path, seconds: float) -> Path:
    text = (ROOT / "scenarios" / "guided_base_arc.yaml").read_text(encoding="utf-8")
    text = text.replace("duration: 8.0", f"duration: {seconds!r}").replace("path: ../paths/", f"path: {ROOT}/paths/")
    out = folder / f"arc_{seconds:g}s.yaml"
    out.write_text(text, encoding="utf-8")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=100.0, help="length of the timed run (s)")
    ap.add_argument("--memory-seconds", type=float, default=30.0, help="length of the run under tracemalloc (s)")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        f = scenario_file(Path(tmp), args.seconds)
        t0 = time.perf_counter()
        rep = load_replay(f)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        again = load_replay(f)
        second = time.perf_counter() - t0
        held = sum(c.nbytes for c in rep.columns.values())
        print(f"{rep.n:,} rows ({args.seconds:g} s at 1 kHz): first load {first:.2f} s "
              f"({rep.n / first:,.0f} rows/s), second load {1e3 * second:.1f} ms (kept: {again is rep}); "
              f"held {held / rep.n:.0f} B a row, {held / 1e6:.1f} MB")  # fmt: skip
        replay_module._last_run = None  # drop the kept run before measuring another
        del rep, again
        g = scenario_file(Path(tmp), args.memory_seconds)
        rep, now, peak = traced_load(g)
        print(f"{rep.n:,} rows under tracemalloc: peak {peak / rep.n:.0f} B a row while loading "
              f"({peak / 1e6:.1f} MB), {now / rep.n:.0f} B a row after")  # fmt: skip


if __name__ == "__main__":
    main()
