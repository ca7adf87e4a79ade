"""What the controller sees (docs/physics.md): quantised, noisy angles; velocities by numerical
differentiation and a first-order low-pass (as on P-TER); a noisy tip-force sensor.

The velocity estimate is the backward difference of the measured angles,
r_k = (m_k − m_{k−1})/dt, through the low-pass ω̂_k = ω̂_{k−1} + α (r_k − ω̂_{k−1}),
α = 1 − exp(−2π f_c dt). With m_k = θ_k + e_k (e_k the quantisation-plus-noise error of the
reading) and the e_k independent, the estimate's noise is

    σ_ω = σ_e · α·√(2/(2−α)) / dt                        (:func:`velocity_noise_gain`)

(the filter's impulse response on e has Σh² = 2α²/(2−α)). With the default sensors (12 bits over
340°: q = 0.0830° = 1.449e-3 rad; noise 0.02° = 0.24 q; 1 kHz; 40 Hz) the gain is 236 1/s, so:

- at rest the angle sits at one place inside a quantisation step and σ_e depends on where
  (:func:`rest_velocity_sigma`): 0.066 rad/s per joint when it sits on a level (the 0.02° noise
  flips the reading one count in 4 % of the samples) up to 0.171 rad/s half-way between two
  levels (the reading flips between them at random); 0.13 rad/s RMS over all poses;
- moving, the angle sweeps through the steps and σ_e² → q²/12 + σ_n²: σ_ω ≈ 0.128 rad/s, plus
  the filter's lag (about 4 ms of delay: 0.04 rad/s at 10 rad/s²);
- a clutch slip θ̇1 ∓ θ̇2 adds two independent joint errors: √2 times the joint figure
  (0.09–0.24 rad/s at rest, ≈ 0.18 moving).

That is not "a few 0.01 rad/s": slips below ~0.2 rad/s are not resolved, and the laws'
``slip_deadband`` (0.3 rad/s) is chosen from these figures (``benchmarks/bench_sensing.py``
measures them, against the model and on the guided drags).

Noise comes from the generator the scenario names (:mod:`pter_lab.physics.noise`: Python's
``random.Random``, the default, or numpy's ``Philox``) seeded by the scenario, so the same seed
gives the same run bit for bit.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from pter_lab.physics.device import SensorSpec
from pter_lab.physics.noise import DEFAULT_NOISE, make_noise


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
        noise: the noise generator (:data:`pter_lab.physics.noise.NOISE_GENERATORS`).
    """

    def __init__(self, spec: SensorSpec, dt: float, *, ideal: bool = False, seed: int = 0,
                 noise: str = DEFAULT_NOISE) -> None:  # fmt: skip
        self.spec = spec
        self.dt = dt
        self.ideal = ideal
        self.noise = make_noise(noise, seed)
        self.quantum = math.radians(spec.angle_range_deg) / (2**spec.angle_bits)
        """Angle resolution (rad per count)."""
        self.angle_noise = math.radians(spec.angle_noise_deg)
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * spec.velocity_cutoff_hz * dt)
        self._last: tuple[float, float] | None = None
        self._omega = (0.0, 0.0)

    def _angle(self, a: float, g: float) -> float:
        q = self.quantum
        return round((a + (0.0 + g * self.angle_noise)) / q) * q

    def reset(self, theta: tuple[float, float], omega: tuple[float, float]) -> None:
        """Start the estimator at a known state (a run starts with the filter settled)."""
        self._last = None
        self._omega = omega

    def read(self, theta: tuple[float, float], omega: tuple[float, float], force: tuple[float, float]) -> Reading:
        if self.ideal:
            return Reading(theta, omega, force)
        g = self.noise.next4()
        m = (self._angle(theta[0], g[0]), self._angle(theta[1], g[1]))
        if self._last is None:
            self._last = (m[0] - omega[0] * self.dt, m[1] - omega[1] * self.dt)
        raw1 = (m[0] - self._last[0]) / self.dt
        raw2 = (m[1] - self._last[1]) / self.dt
        a = self.alpha
        w = (self._omega[0] + a * (raw1 - self._omega[0]), self._omega[1] + a * (raw2 - self._omega[1]))
        self._last = m
        self._omega = w
        sd = self.spec.force_noise_N
        f = (force[0] + (0.0 + g[2] * sd), force[1] + (0.0 + g[3] * sd))
        return Reading(m, w, f)


def velocity_noise_gain(alpha: float, dt: float) -> float:
    """σ_ω / σ_e (1/s): how independent angle errors of σ_e (rad) come out of the backward
    difference and the first-order low-pass of coefficient ``alpha``."""
    return alpha * math.sqrt(2.0 / (2.0 - alpha)) / dt


def rest_velocity_sigma(spec: SensorSpec, dt: float, u: float) -> float:
    """Standard deviation (rad/s) of one joint's sensed velocity while the joint is still, from
    the sensor model alone: the angle at ``u`` quanta from the nearest level (u ∈ [−½, ½]),
    Gaussian angle noise, rounding to the nearest level, then :func:`velocity_noise_gain`."""
    q = math.radians(spec.angle_range_deg) / (2**spec.angle_bits)
    sd = math.radians(spec.angle_noise_deg) / q  # noise in quanta
    if sd == 0.0:
        return 0.0
    cdf = lambda x: 0.5 * (1.0 + math.erf(x / (sd * math.sqrt(2.0))))  # noqa: E731
    k_max = int(math.ceil(8.0 * sd)) + 1
    m1 = m2 = 0.0
    for k in range(-k_max, k_max + 1):
        p = cdf(k + 0.5 - u) - cdf(k - 0.5 - u)
        m1 += p * (k - u)
        m2 += p * (k - u) ** 2
    sigma_e = q * math.sqrt(max(m2 - m1 * m1, 0.0))
    alpha = 1.0 - math.exp(-2.0 * math.pi * spec.velocity_cutoff_hz * dt)
    return sigma_e * velocity_noise_gain(alpha, dt)
