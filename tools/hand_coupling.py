"""The hand's sampled spring-damper against the step: human work of a pull, as a share of the
most a spring can give (docs/physics.md, "The hand"; tests/test_hand_coupling.py checks them).

A hand pulls the resting handle of the free bundled device toward a target 1 cm away for 2 s
(ideal sensors); a spring of stiffness k can give at most ½·k·(1 cm)². The couplings the files
accept (damping ≥ stiffness·dt, and stiffness·dt² + 2·damping·dt at most twice the device's
least handle mass over its poses: half the stability limit) give less; the ones they refuse give more. The
hands are set past the file's checks (the Python API does not check them). ``--scan`` prints
the share along damping = c·stiffness·dt/2 for c = 1, 1.5, 2, 3 over a grid of stiffness and dt,
marking the cells the files refuse.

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
from pter_lab.scenario import Scenario, checked_inputs  # noqa: E402
from pter_lab.session import Session  # noqa: E402

ACCEPTED = [(400.0, 6.0, 0.001), (1e5, 100.0, 0.001), (2.4e5, 240.0, 0.001), (1000.0, 10.0, 0.01), (600.0, 4.0, 0.005),
            (600.0, 12.0, 0.02)]  # fmt: skip
"""(stiffness N/m, damping N·s/m, dt s) the files accept: the bundled hand; damping = stiffness·dt
(three), the second at half the stability limit on the device's least handle mass; a stiff
person's arm of little damping at 5 ms; a realistic arm at 20 ms, at both edges."""
REFUSED = [(1e5, 50.0, 0.001), (1e5, 0.0, 0.001), (400.0, 0.0, 0.001), (400.0, 2000.0, 0.001), (1e6, 1000.0, 0.001)]
"""... and ones they refuse: damping below stiffness·dt (three; the first at Colgate and
Schenkel's k·dt/2), and beyond the stability limit itself on the bundled device's least handle
mass within its limits, 0.361 kg (two)."""


def pull(stiffness: float, damping: float, dt: float, reach: float = 0.01, seconds: float = 2.0) -> float:
    """Human work (J) of the pull over ``seconds``, as a share of ½·k·reach²."""
    return pull_books(stiffness, damping, dt, reach, seconds)[0]


def pull_books(stiffness: float, damping: float, dt: float, reach: float = 0.01,
               seconds: float = 2.0) -> tuple[float, float]:  # fmt: skip
    """(human work, human work + stopping) of the pull over ``seconds``, each as a share of
    ½·k·reach² (the second: what the device kept or its friction took, the step's jump loss
    on the hand's impulses given back)."""
    text = {"version": 1, "duration": seconds, "dt": dt, "controller": {"law": "free"}, "sensors": "ideal",
            "start": {"handle": [0.0, 0.4]},  # a weak hand any dt accepts, replaced below
            "hand": {"stiffness": 1.0, "damping": 1.0, "targets": [{"t": 0.0, "at": [reach, 0.4]}]}}  # fmt: skip
    sc = Scenario.from_fields(Fields(text, "pull.yaml"))
    with checked_inputs():  # past the file's (and the Python API's) checks: the refused couplings too
        sc = dataclasses.replace(sc, hand=HandParams(stiffness, damping, 1e4))
    s = Session.from_scenario(sc)
    for _ in range(sc.steps):
        s.step()
    e = s.metrics(scenario="pull", wall_time=0.0)["energy_J"]
    spring = 0.5 * stiffness * reach * reach
    return e["human_work"] / spring, (e["human_work"] + e["stopping"]) / spring


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scan", action="store_true", help="also the share along damping = c·stiffness·dt/2")
    a = ap.parse_args(argv)
    for label, cases in (("accepted", ACCEPTED), ("refused", REFUSED)):
        for k, b, dt in cases:
            human, kept = pull_books(k, b, dt)
            print(f"{label:8s} stiffness {k:>9g} N/m, damping {b:>6g} N·s/m, dt {dt:g} s: "
                  f"human work / (½·k·(1 cm)²) = {human:.4g}, (human work + stopping) / (½·k·(1 cm)²) = "
                  f"{kept:.4g}")  # fmt: skip
    if a.scan:
        from pter_lab.errors import InputError
        from pter_lab.physics.device import Device
        from pter_lab.physics.hand import check_coupling_step

        m = Device.default().least_handle_mass()

        def cell(k: float, c: float, dt: float) -> str:
            b = c * k * dt / 2
            try:
                check_coupling_step((k, k), (b, b), m, dt, "scan", "hand")
                mark = ""
            except InputError:
                mark = " (refused)"
            return f"c = {c:g}: {pull(k, b, dt):.3f}{mark}"

        for dt in (0.001, 0.003, 0.01):
            for share in (0.01, 0.1, 0.3, 0.5, 2 / 3):  # stiffness·dt²/m; 2/3: the files' edge at c = 2
                k = share * m / dt**2
                cells = [cell(k, c, dt) for c in (1.0, 1.5, 2.0, 3.0)]
                print(f"dt {dt:g} s, stiffness {k:.4g} N/m (stiffness·dt²/m = {share:.3g}): " + ", ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
