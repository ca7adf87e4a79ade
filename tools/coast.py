"""Energy of free coasts of a coupled device: the figures of docs/physics.md (the integrator).

    .venv/bin/python tools/coast.py            # every case (~1 min on one core)
    .venv/bin/python tools/coast.py --quick    # shorter coasts

A free coast (all actuators off, no drag, no hand, stops disabled) keeps its kinetic energy
exactly in continuous time; the midpoint variational integrator keeps it to a bounded error
with no drift. Each line: the device's inertia (ρ = m12/√(m11·m22)), the start joint velocity,
the step, how many steps were split into sub-steps (the elbow turning more than 0.05 rad a
sub-step at the start or at the end velocity, or a fixed point that does not contract), the
largest |ΔE/E| over the coast, and the largest |ΔE/E| in its first and in its last sixth: a
drift shows as a last sixth well above the first.

Then the large-step example: ρ = 0.61, h = 10 ms, 3 s, the bundled device's residual drag on,
from four start velocities: the largest rise of the kinetic energy above its start (the drag
only takes energy out), the energy the drag took, and the books' ``residual`` (the
integrator's own error); and the same coasts without drag over 4 s, the largest |ΔE/E|.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pter_lab.physics.device import ActuatorSpec, Device  # noqa: E402
from pter_lab.physics.dynamics import State, step  # noqa: E402

OFF = (0.0, 0.0, 0.0, 0.0)


def device(m11: float, m22: float, m12: float, drag: bool = False) -> Device:
    """The bundled device with this inertia, no stops; no coil lag and no drag unless ``drag``
    (then the bundled actuators)."""
    base = Device.default()
    acts = base.actuators if drag else (ActuatorSpec(6.0, 0.0, 0.0),) * 4
    return dataclasses.replace(base, m11=m11, m22=m22, m12=m12, limits=None, actuators=acts)


def coast(dev: Device, w0: tuple[float, float], h: float, seconds: float) -> dict:
    """Free coast from the pose above (0, 0.40) m: ΔE/E over it, split steps, the books."""
    s = State(dev.inverse_kinematics(0.0, 0.40), w0)
    e0 = dev.kinetic_energy(*s.theta, *s.omega)
    n = int(round(seconds / h))
    rel, split, residual, slip = [], 0, 0.0, 0.0
    for _ in range(n):
        s, info = step(dev, s, OFF, (0.0, 0.0), h, stops=False)
        rel.append(dev.kinetic_energy(*s.theta, *s.omega) / e0 - 1.0)
        split += info.substeps > 1
        residual += info.residual
        slip += sum(info.slip_work)
    sixth = max(1, n // 6)
    return {
        "e0": e0, "split": split, "steps": n, "max": max(map(abs, rel)), "first": max(map(abs, rel[:sixth])),
        "last": max(map(abs, rel[-sixth:])), "rise": max(0.0, *rel), "residual": residual, "slip": slip,
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="coasts of 10 s instead of 60 s (30 s at ρ = 0.99)")
    a = ap.parse_args(argv)
    long = 10.0 if a.quick else 60.0
    base = Device.default()
    m11, m22, m12 = base.m11, base.m22, base.m12
    cases = [
        (m11, m22, m12, (2.0, -1.5), 1e-3, long),
        (m11, m22, m12, (24.0, -24.0), 1e-3, long),
        (m11, m22, m12, (26.0, -26.0), 1e-3, long),
        (m11, m22, m12, (30.0, -30.0), 1e-3, long),
        (0.05, 0.05, 0.0495, (5.0, -3.0), 1e-3, 10.0 if a.quick else 30.0),
        (0.05, 0.05, 0.0495, (5.0, -3.0), 5e-4, 10.0),
        (0.05, 0.05, 0.0495, (5.0, -3.0), 2e-3, 10.0),
    ]
    print("free coasts, no drag, stops off (ΔE/E: kinetic energy against its start)")
    print(f"{'rho':>5} {'start omega rad/s':>18} {'h ms':>5} {'s':>4} {'split steps':>16} {'max |dE/E|':>11} "
          f"{'first 1/6':>10} {'last 1/6':>10}")  # fmt: skip
    for m11_, m22_, m12_, w0, h, secs in cases:
        r = coast(device(m11_, m22_, m12_), w0, h, secs)
        rho = m12_ / math.sqrt(m11_ * m22_)
        print(f"{rho:5.2f} {str(w0):>18} {h * 1e3:5.1f} {secs:4g} {r['split']:>7} of {r['steps']:<6} "
              f"{r['max']:11.2e} {r['first']:10.2e} {r['last']:10.2e}")  # fmt: skip
    print("\nlarge steps: rho = 0.61, h = 10 ms (the bundled device's drag on, 3 s; without drag, 4 s)")
    big = 0.61 * math.sqrt(m11 * m22)
    print(f"{'start omega rad/s':>18} {'E0 J':>7} {'max rise':>9} {'drag took J':>11} {'residual J':>11} "
          f"{'residual/E0':>11} {'no drag: max |dE/E|':>20}")  # fmt: skip
    for w0 in ((30.0, -30.0), (30.0, 30.0), (30.0, 0.0), (0.0, 30.0)):
        r = coast(device(m11, m22, big, drag=True), w0, 1e-2, 3.0)
        free = coast(device(m11, m22, big), w0, 1e-2, 4.0)
        print(f"{str(w0):>18} {r['e0']:7.2f} {r['rise']:9.2e} {-r['slip']:11.3f} {r['residual']:11.3f} "
              f"{r['residual'] / r['e0']:+11.2%} {free['max']:20.2%}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
