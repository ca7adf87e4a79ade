"""What the controller sees (DESIGN.md §4): quantised, noisy angles; velocities by numerical
differentiation and a first-order low-pass (as on P-TER); a noisy tip-force sensor.

Noise comes from a ``random.Random`` seeded by the scenario, so the same seed gives the same
run bit for bit.
"""

from __future__ import annotations

import math
import random
from typing import NamedTuple

from pter_lab.physics.device import SensorSpec


class Reading(NamedTuple):
    """One sensor reading."""

    theta: tuple[float, float]
    """Measured joint angles (rad)."""
    omega: tuple[float, float]
    """Estimated joint velocities (rad/s)."""
    force: tuple[float, float]
    """Measured tip force of the hand on the handle (N), world frame."""


class Sensors:
    """Potentiometers, velocity estimator and force sensor.

    Args:
        spec: sensor parameters of the device.
        dt: sample period (s).
        ideal: True reads the truth (no quantisation, noise or filter lag).
        seed: seed of the noise generator.
    """

    def __init__(self, spec: SensorSpec, dt: float, *, ideal: bool = False, seed: int = 0) -> None:
        self.spec = spec
        self.dt = dt
        self.ideal = ideal
        self.rng = random.Random(seed)
        self.quantum = math.radians(spec.angle_range_deg) / (2**spec.angle_bits)
        """Angle resolution (rad per count)."""
        self.angle_noise = math.radians(spec.angle_noise_deg)
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * spec.velocity_cutoff_hz * dt)
        self._last: tuple[float, float] | None = None
        self._omega = (0.0, 0.0)

    def _angle(self, a: float) -> float:
        q = self.quantum
        return round((a + self.rng.gauss(0.0, self.angle_noise)) / q) * q

    def reset(self, theta: tuple[float, float], omega: tuple[float, float]) -> None:
        """Start the estimator at a known state (a run starts with the filter settled)."""
        self._last = None
        self._omega = omega

    def read(self, theta: tuple[float, float], omega: tuple[float, float], force: tuple[float, float]) -> Reading:
        if self.ideal:
            return Reading(theta, omega, force)
        m = (self._angle(theta[0]), self._angle(theta[1]))
        if self._last is None:
            self._last = (m[0] - omega[0] * self.dt, m[1] - omega[1] * self.dt)
        raw1 = (m[0] - self._last[0]) / self.dt
        raw2 = (m[1] - self._last[1]) / self.dt
        a = self.alpha
        w = (self._omega[0] + a * (raw1 - self._omega[0]), self._omega[1] + a * (raw2 - self._omega[1]))
        self._last = m
        self._omega = w
        sd = self.spec.force_noise_N
        f = (force[0] + self.rng.gauss(0.0, sd), force[1] + self.rng.gauss(0.0, sd))
        return Reading(m, w, f)
