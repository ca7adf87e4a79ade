"""Input hardening: how long the hardened YAML loader takes on the largest files it accepts,
and how fast it refuses the hostile ones. Prints figures; asserts nothing.

    .venv/bin/python benchmarks/bench_inputs.py          # the loader in use (libyaml's parser when present)
    .venv/bin/python benchmarks/bench_inputs.py --all    # also the pure-Python fallback (about 3x slower)
    .venv/bin/python benchmarks/bench_inputs.py --trace-rows 1000000   # replay-trace memory at the row limit
"""

from __future__ import annotations

import os
import time
import tracemalloc

import yaml

from pter_lab import config
from pter_lab.errors import InputError


def timed(fn, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(every_loader: bool = False) -> None:
    n = 0
    lines = ["version: 1\nname: recorded\nduration: 600\nhand:\n  targets:\n"]
    while sum(map(len, lines)) < config.MAX_FILE_BYTES - 60:
        lines.append(f"  - t: {n * 0.02:.2f}\n    at: [0.01234, 0.35678]\n")
        n += 1
    block = "".join(lines)
    flow = "points: [" + ", ".join(["[0.1234, 0.3456]"] * ((config.MAX_FILE_BYTES - 20) // 18)) + "]\n"
    laughs = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 9)}]\n" for i in range(8)
    )
    deep = "[" * 100_000 + "]" * 100_000
    print(f"largest accepted file: {config.MAX_FILE_BYTES} bytes; limits: depth {config.MAX_DEPTH}, "
          f"values {config.MAX_NODES}")  # fmt: skip
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for loader in config.LOADERS if every_loader else config.LOADERS[:1]:
        for label, text in ((f"block list, {n} targets", block), ("flow list of points", flow)):
            try:
                secs = timed(lambda t=text, ld=loader: config.parse_yaml(t, "bench", loader=ld), repeat=1)
                verdict = "read"
            except InputError as err:
                verdict = f"refused ({err.found})"
                secs = timed(lambda t=text, ld=loader: _refused(t, ld), repeat=1)
            print(f"  {loader.__name__:9s} {label:32s} {len(text) / 1e6:5.2f} MB: {verdict:40s} {secs:6.2f} s")
            if loader is config.LOADERS[0] and hasattr(yaml, "CSafeLoader"):
                base = timed(lambda t=text: yaml.load(t, Loader=yaml.CSafeLoader), repeat=1)
                print(f"  {'':9s} {'  (plain yaml.CSafeLoader)':32s} {'':8s}  {'':40s} {base:6.2f} s")
        for label, text in (("billion laughs (624 B)", laughs), ("100,000-deep nesting", deep)):
            tracemalloc.start()
            secs = timed(lambda t=text, ld=loader: _refused(t, ld))
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            print(f"  {loader.__name__:9s} {label:32s} refused in {secs * 1e3:7.2f} ms, peak {peak / 1e6:.2f} MB")


def recorded_row_bytes() -> float:
    """Memory one recorded row takes (what bounds ``--trace``/``--plot`` runs)."""
    from pathlib import Path

    from pter_lab.scenario import Scenario
    from pter_lab.session import Session

    sc = Scenario.from_yaml(Path(__file__).resolve().parent.parent / "scenarios" / "guided_straight_line.yaml")
    session = Session.from_scenario(sc, record=True)
    session.run(200)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    session.run(5000)
    after = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    return (after - before) / 5000


def traced_load(file):
    """``load_replay(file)`` under ``tracemalloc``: (the replay, bytes held after, peak bytes)."""
    from pter_lab.replay import load_replay

    tracemalloc.start()
    try:
        rep = load_replay(file)
        held, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return rep, held, peak


def replay_trace_memory(rows: int) -> str:
    """Load time and memory (held, peak; tracemalloc) of a replay trace of ``rows`` rows."""
    import tempfile

    from pter_lab.replay import load_replay
    from pter_lab.session import TRACE_COLUMNS

    with tempfile.TemporaryDirectory() as tmp:
        f = os.path.join(tmp, "trace.csv")
        cells = ",".join(["0.123456789012345"] * (len(TRACE_COLUMNS) - 1))  # a number as --trace writes it
        with open(f, "w", encoding="utf-8") as fh:
            fh.write(",".join(TRACE_COLUMNS) + "\n")
            fh.writelines(f"{k * 0.001:.6f},{cells}\n" for k in range(rows))
        size = os.path.getsize(f)
        secs = timed(lambda: load_replay(f), repeat=1)
        rep, held, peak = traced_load(f)
    return (f"replay trace: {rep.n} rows, {size / 1e6:.1f} MB file: read in {secs:.2f} s, "
            f"holds {held / 1e6:.1f} MB, peak {peak / 1e6:.1f} MB while read")  # fmt: skip


def _refused(text: str, loader: type) -> None:
    try:
        config.parse_yaml(text, "bench", loader=loader)
    except InputError:
        return
    raise AssertionError("accepted")


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--all", action="store_true", help="every YAML loader (the C one and the pure-Python one)")
    ap.add_argument("--trace-rows", type=int, default=100_000, metavar="N",
                    help="rows of the replay trace whose memory is measured (default 100000)")  # fmt: skip
    args = ap.parse_args()
    main(args.all)
    row = recorded_row_bytes()
    print(f"recorded run: {row:.0f} bytes per row; {config.MAX_RECORDED_STEPS} rows (the limit) = "
          f"{row * config.MAX_RECORDED_STEPS / 1e9:.2f} GB")  # fmt: skip
    print(replay_trace_memory(args.trace_rows))
