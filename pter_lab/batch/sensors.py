"""The sensors of :mod:`pter_lab.physics.sensors` for N members, each its own noise stream
(:mod:`pter_lab.batch.noise`: the scalar generators', member by member)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pter_lab.batch.noise import batch_noise
from pter_lab.physics.device import SensorSpec
from pter_lab.physics.noise import DEFAULT_NOISE


class BatchSensors:
    """Potentiometers, velocity estimator and force sensor of N members (the scalar ``Sensors``).

    Args:
        specs: sensor parameters of each member's device.
        dt: sample period (s), the same for all members.
        ideal: True reads the truth.
        seeds: seed of each member's noise.
        noise: each member's noise generator (:data:`pter_lab.physics.noise.NOISE_GENERATORS`);
            None: the default for every member.
    """

    def __init__(self, specs: Sequence[SensorSpec], dt: float, *, ideal: bool, seeds: Sequence[int],
                 noise: Sequence[str] | None = None) -> None:  # fmt: skip
        self.dt = dt
        self.ideal = ideal
        self.quantum = np.array([math.radians(s.angle_range_deg) / (2**s.angle_bits) for s in specs])
        """(N,) angle resolution (rad per count)."""
        self.angle_noise = np.array([math.radians(s.angle_noise_deg) for s in specs])
        self.force_noise = np.array([s.force_noise_N for s in specs])
        self.alpha = np.array([1.0 - math.exp(-2.0 * math.pi * s.velocity_cutoff_hz * dt) for s in specs])
        kinds = [DEFAULT_NOISE] * len(seeds) if noise is None else list(noise)
        self.noise = None if ideal else batch_noise(kinds, seeds)
        self._last1 = self._last2 = None
        self._om1 = self._om2 = None

    def reset(self, omega1: np.ndarray, omega2: np.ndarray) -> None:
        """Start the estimator settled at the given velocities (N,) (rad/s)."""
        self._last1 = self._last2 = None
        self._om1, self._om2 = omega1.copy(), omega2.copy()

    def read(self, theta1, theta2, omega1, omega2, fx, fy):
        """The reading of every member: (θ1, θ2, ω1, ω2, fx, fy), each (N,)."""
        if self.ideal:
            return theta1, theta2, omega1, omega2, fx, fy
        assert self.noise is not None
        g = self.noise.next4()
        q = self.quantum
        m1 = np.round((theta1 + (0.0 + g[:, 0] * self.angle_noise)) / q) * q
        m2 = np.round((theta2 + (0.0 + g[:, 1] * self.angle_noise)) / q) * q
        dt = self.dt
        if self._last1 is None:
            self._last1 = m1 - omega1 * dt
            self._last2 = m2 - omega2 * dt
        raw1 = (m1 - self._last1) / dt
        raw2 = (m2 - self._last2) / dt
        a = self.alpha
        o1 = self._om1 + a * (raw1 - self._om1)
        o2 = self._om2 + a * (raw2 - self._om2)
        self._last1, self._last2 = m1, m2
        self._om1, self._om2 = o1, o2
        sd = self.force_noise
        return m1, m2, o1, o2, fx + (0.0 + g[:, 2] * sd), fy + (0.0 + g[:, 3] * sd)

    def nbytes(self) -> int:
        arrays = [self.quantum, self.angle_noise, self.force_noise, self.alpha,
                  self._last1, self._last2, self._om1, self._om2]  # fmt: skip
        return sum(a.nbytes for a in arrays if a is not None) + (self.noise.nbytes() if self.noise else 0)
