"""The hand's sampled spring-damper against the step: human work of a pull, as a share of the
most a spring can give (docs/physics.md, "The hand"; tests/test_hand_coupling.py checks them).

A hand pulls the resting handle of the free bundled device toward a target 1 cm away for 2 s
(ideal sensors); a spring of stiffness k can give at most ½·k·(1 cm)². The couplings the files
accept (damping ≥ stiffness·dt/2, damping·dt and stiffness·dt² at most the device's least
handle mass) give at most that; the ones they refuse give more, some without end. The
hands are set past the file's checks (the Python API does not check them).

    .venv/bin/python tools/hand_coupling.py
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pter_lab.config import Fields  # noqa: E402
from pter_lab.physics.hand import HandParams  # noqa: E402
from pter_lab.scenario import Scenario  # noqa: E402
from pter_lab.session import Session  # noqa: E402

ACCEPTED = [(400.0, 6.0, 0.001), (1e5, 55.0, 0.001), (2e5, 150.0, 0.001), (1571.0, 9.5, 0.01)]
"""(stiffness N/m, damping N·s/m, dt s) the files accept: the bundled hand, then near each edge."""
REFUSED = [(1e5, 45.0, 0.001), (1e5, 0.0, 0.001), (400.0, 0.0, 0.001), (400.0, 2000.0, 0.001), (1e6, 550.0, 0.001)]
"""... and ones they refuse: below stiffness·dt/2 (three), damping·dt above the least mass (two)."""


def pull(stiffness: float, damping: float, dt: float, reach: float = 0.01, seconds: float = 2.0) -> float:
    """Human work (J) of the pull over ``seconds``, as a share of ½·k·reach²."""
    text = {"version": 1, "duration": seconds, "dt": dt, "controller": {"law": "free"}, "sensors": "ideal",
            "start": {"handle": [0.0, 0.4]}, "hand": {"targets": [{"t": 0.0, "at": [reach, 0.4]}]}}  # fmt: skip
    sc = Scenario.from_fields(Fields(text, "pull.yaml"))
    sc = dataclasses.replace(sc, hand=HandParams(stiffness, damping, 1e4))  # past the file's checks
    s = Session.from_scenario(sc)
    for _ in range(sc.steps):
        s.step()
    return s.metrics(scenario="pull", wall_time=0.0)["energy_J"]["human_work"] / (0.5 * stiffness * reach * reach)


def main(argv: list[str] | None = None) -> int:
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args(argv)
    for label, cases in (("accepted", ACCEPTED), ("refused", REFUSED)):
        for k, b, dt in cases:
            print(f"{label:8s} stiffness {k:>9g} N/m, damping {b:>6g} N·s/m, dt {dt:g} s: "
                  f"human work / (½·k·(1 cm)²) = {pull(k, b, dt):.4g}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
