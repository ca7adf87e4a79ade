"""The sensors of :mod:`pter_lab.physics.sensors` for N members, each its own noise stream.

The scalar ``Sensors`` draws its noise from ``random.Random(seed)``: a Mersenne Twister
(MT19937) and ``gauss``, Box–Muller on two ``random()`` doubles with the second value cached.
One reading takes four Gaussians (θ1, θ2 angle noise, then fx, fy force noise) — two
Box–Muller pairs, four doubles, eight 32-bit words — so one twist of the generator (624
words) serves exactly 78 readings. Here every member keeps its own MT19937 state, seeded by
``random.Random(seed)`` itself (its state copied, so the seeding is Python's); the twist and
the tempering run on all members at once ((N, 624) uint32), and each reading turns the next
eight words of every member into its four Gaussians with Python's formulas. The streams are
the scalar ones: the words bit for bit, the Gaussians to the last bit of numpy's log, sin
and cos against the C library's (a few in 10⁴ differ by one unit in the last place).

With the compiled kernel on (:mod:`pter_lab.batch.compiled_step`, numba), the twist, the
tempering and the Box–Muller run member by member in compiled code with the C library's log,
sin and cos, as Python's ``random.gauss`` itself: the Gaussians are then the scalar's bit for
bit.

The state of the generator is 2,496 bytes per member (624 words): most of a realistic
member's memory.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence

import numpy as np

from pter_lab.batch import compiled_step
from pter_lab.physics.device import SensorSpec

_N, _M = 624, 397
_UPPER, _LOWER, _MATRIX = np.uint32(0x80000000), np.uint32(0x7FFFFFFF), np.uint32(0x9908B0DF)
_WORDS_PER_READ = 8
_READS_PER_TWIST = _N // _WORDS_PER_READ  # 78
_TWOPI = 2.0 * math.pi


def mt_states(seeds: Sequence[int]) -> np.ndarray:
    """(N, 624) uint32: the MT19937 state ``random.Random(seed)`` starts from, per seed."""
    out = np.empty((len(seeds), _N), dtype=np.uint32)
    for i, s in enumerate(seeds):
        st = random.Random(s).getstate()[1]
        assert st[_N] == _N  # a fresh generator twists on its first draw
        out[i] = st[:_N]
    return out


def twist(mt: np.ndarray) -> None:
    """One MT19937 twist of every row of ``mt`` (N, 624) in place (the reference's loop, in
    four vector pieces: rows 0–226 read old words only, 227–453 the new 0–226, 454–622 the
    new 227–395, 623 the new 0 and 396)."""

    def mix(y):
        return (y >> np.uint32(1)) ^ (_MATRIX * (y & np.uint32(1)))

    y = (mt[:, : _N - 1] & _UPPER) | (mt[:, 1:] & _LOWER)  # old words, rows 0..622
    old_last = mt[:, _N - 1].copy()
    k = _N - _M  # 227
    mt[:, :k] = mt[:, _M:] ^ mix(y[:, :k])
    mt[:, k : 2 * k] = mt[:, :k] ^ mix(y[:, k : 2 * k])
    mt[:, 2 * k : _N - 1] = mt[:, k : _N - 1 - k] ^ mix(y[:, 2 * k : _N - 1])
    y_last = (old_last & _UPPER) | (mt[:, 0] & _LOWER)
    mt[:, _N - 1] = mt[:, _M - 1] ^ mix(y_last)


def temper(y: np.ndarray) -> np.ndarray:
    """MT19937 tempering of words (any shape, uint32)."""
    y = y ^ (y >> np.uint32(11))
    y = y ^ ((y << np.uint32(7)) & np.uint32(0x9D2C5680))
    y = y ^ ((y << np.uint32(15)) & np.uint32(0xEFC60000))
    return y ^ (y >> np.uint32(18))


def gauss4(words: np.ndarray) -> np.ndarray:
    """(N, 4) standard Gaussians from (N, 8) tempered words: ``random.gauss`` twice per member."""
    a = (words[:, 0::2] >> np.uint32(5)).astype(np.float64)
    b = (words[:, 1::2] >> np.uint32(6)).astype(np.float64)
    u = (a * 67108864.0 + b) * (1.0 / 9007199254740992.0)  # random(), (N, 4)
    x2pi = u[:, 0::2] * _TWOPI
    g2rad = np.sqrt(-2.0 * np.log(1.0 - u[:, 1::2]))
    out = np.empty((len(words), 4))
    out[:, 0::2] = np.cos(x2pi) * g2rad
    out[:, 1::2] = np.sin(x2pi) * g2rad
    return out


@compiled_step.kernel
def _tempered(y):
    y ^= y >> np.uint32(11)
    y ^= (y << np.uint32(7)) & np.uint32(0x9D2C5680)
    y ^= (y << np.uint32(15)) & np.uint32(0xEFC60000)
    return y ^ (y >> np.uint32(18))


@compiled_step.kernel
def _double(row, j):
    """Python's ``random()`` from the words j, j + 1 of a twisted state row."""
    a = float(_tempered(row[j]) >> np.uint32(5))
    b = float(_tempered(row[j + 1]) >> np.uint32(6))
    return (a * 67108864.0 + b) * (1.0 / 9007199254740992.0)


@compiled_step.kernel
def _next4_compiled(mt, k, twist_first, out):
    """The compiled :meth:`BatchNoise.next4`: per member, the twist (when ``twist_first``), then
    Python's ``gauss`` twice from the 8 words of reading k, into out (N, 4)."""
    upper, lower, matrix = np.uint32(0x80000000), np.uint32(0x7FFFFFFF), np.uint32(0x9908B0DF)
    one = np.uint32(1)
    for i in range(mt.shape[0]):
        row = mt[i]
        if twist_first:  # the reference's refill, in place (later words read the new early ones)
            for j in range(_N - 1):
                y = (row[j] & upper) | (row[j + 1] & lower)
                src = j + _M if j < _N - _M else j + _M - _N
                row[j] = row[src] ^ (y >> one) ^ (matrix if (y & one) else np.uint32(0))
            y = (row[_N - 1] & upper) | (row[0] & lower)
            row[_N - 1] = row[_M - 1] ^ (y >> one) ^ (matrix if (y & one) else np.uint32(0))
        for p in range(2):
            j = k * _WORDS_PER_READ + 4 * p
            x2pi = _double(row, j) * _TWOPI
            g2rad = math.sqrt(-2.0 * math.log(1.0 - _double(row, j + 2)))
            out[i, 2 * p] = math.cos(x2pi) * g2rad
            out[i, 2 * p + 1] = math.sin(x2pi) * g2rad


class BatchNoise:
    """N independent ``random.Random(seed)`` Gaussian streams, four values per reading."""

    def __init__(self, seeds: Sequence[int]) -> None:
        self.mt = mt_states(seeds)
        self._k = _READS_PER_TWIST  # readings served from the current twist

    def next4(self) -> np.ndarray:
        """(N, 4) the next four Gaussians of every stream (θ1, θ2, fx, fy noise order)."""
        fresh = self._k == _READS_PER_TWIST
        if fresh:
            self._k = 0
        k = self._k
        self._k += 1
        if compiled_step.enabled():
            out = np.empty((len(self.mt), 4))
            _next4_compiled(self.mt, k, fresh, out)
            return out
        if fresh:
            twist(self.mt)
        return gauss4(temper(self.mt[:, k * _WORDS_PER_READ : (k + 1) * _WORDS_PER_READ]))

    def nbytes(self) -> int:
        return self.mt.nbytes


class BatchSensors:
    """Potentiometers, velocity estimator and force sensor of N members (the scalar ``Sensors``).

    Args:
        specs: sensor parameters of each member's device.
        dt: sample period (s), the same for all members.
        ideal: True reads the truth.
        seeds: seed of each member's noise.
    """

    def __init__(self, specs: Sequence[SensorSpec], dt: float, *, ideal: bool, seeds: Sequence[int]) -> None:
        self.dt = dt
        self.ideal = ideal
        self.quantum = np.array([math.radians(s.angle_range_deg) / (2**s.angle_bits) for s in specs])
        """(N,) angle resolution (rad per count)."""
        self.angle_noise = np.array([math.radians(s.angle_noise_deg) for s in specs])
        self.force_noise = np.array([s.force_noise_N for s in specs])
        self.alpha = np.array([1.0 - math.exp(-2.0 * math.pi * s.velocity_cutoff_hz * dt) for s in specs])
        self.noise = None if ideal else BatchNoise(seeds)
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
