"""The sensors' noise generators of :mod:`pter_lab.physics.noise` for N members, each its own
stream: the scalar streams, bit for bit with the compiled kernel.

``mt19937``. The scalar draws ``random.Random(seed).gauss`` four times a reading (θ1, θ2 angle
noise, then fx, fy force noise): two Box–Muller pairs, four doubles, eight 32-bit words, so one
twist of the generator (624 words) serves exactly 78 readings. Here every member keeps its own
MT19937 state, seeded by ``random.Random(seed)`` itself (its state copied, so the seeding is
Python's); the twist and the tempering run on all members at once ((N, 624) uint32), and each
reading turns the next eight words of every member into its four Gaussians with Python's
formulas. 2,496 bytes a member: most of a realistic member's memory.

``philox``. Reading k is numpy's ``Philox(seed)`` block k + 1, a pure function of the member's
key (two 64-bit words, ``SeedSequence(seed)``'s) and the counter: the whole generator is the
keys (16 bytes a member) and one reading counter for all.

The words are the scalar's bit for bit. On numpy the Gaussians are so to the last bit of
numpy's log, sin and cos against the C library's (a few in 10⁴ differ by one unit in the last
place). With the compiled kernel on (:mod:`pter_lab.batch.compiled_step`, numba) the twist, the
tempering, the Philox rounds and the Box–Muller run member by member in compiled code with the
C library's log, sin and cos, as Python's ``math`` and ``random.gauss``: the Gaussians are then
the scalar's bit for bit.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence

import numpy as np

from pter_lab.batch import compiled_step
from pter_lab.physics.noise import NOISE_GENERATORS, check_generator, philox_key

_TWOPI = 2.0 * math.pi
_TO_DOUBLE = 1.0 / 9007199254740992.0  # 2⁻⁵³


# -- mt19937 ---------------------------------------------------------------------------------------------
_N, _M = 624, 397
_UPPER, _LOWER, _MATRIX = np.uint32(0x80000000), np.uint32(0x7FFFFFFF), np.uint32(0x9908B0DF)
_WORDS_PER_READ = 8
_READS_PER_TWIST = _N // _WORDS_PER_READ  # 78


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
    return box_muller((a * 67108864.0 + b) * _TO_DOUBLE)  # random(), (N, 4)


def box_muller(u: np.ndarray) -> np.ndarray:
    """(N, 4) Gaussians from (N, 4) uniform doubles: ``random.gauss``'s formulas on the pairs
    (u0, u1), (u2, u3), the cosine first."""
    x2pi = u[:, 0::2] * _TWOPI
    g2rad = np.sqrt(-2.0 * np.log(1.0 - u[:, 1::2]))
    out = np.empty((len(u), 4))
    out[:, 0::2] = np.cos(x2pi) * g2rad
    out[:, 1::2] = np.sin(x2pi) * g2rad
    return out


@compiled_step.kernel
def _gauss_pair(u_angle, u_radius):
    """Two Gaussians from two uniform doubles, ``random.gauss``'s Box–Muller (the cosine first):
    the compiled :func:`box_muller` of one pair."""
    x2pi = u_angle * _TWOPI
    g2rad = math.sqrt(-2.0 * math.log(1.0 - u_radius))
    return math.cos(x2pi) * g2rad, math.sin(x2pi) * g2rad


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
    return (a * 67108864.0 + b) * _TO_DOUBLE


@compiled_step.kernel
def _next4_compiled(mt, k, twist_first, out):
    """The compiled :meth:`MersenneBatchNoise.next4`: per member, the twist (when ``twist_first``), then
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
            out[i, 2 * p], out[i, 2 * p + 1] = _gauss_pair(_double(row, j), _double(row, j + 2))


class MersenneBatchNoise:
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


# -- philox ----------------------------------------------------------------------------------------------
_M0, _M1 = np.uint64(0xD2E7470EE14C6C93), np.uint64(0xCA5A826395121157)  # Philox4x64 multipliers
_W0, _W1 = np.uint64(0x9E3779B97F4A7C15), np.uint64(0xBB67AE8584CAA73B)  # and key increments
_LOW32 = np.uint64(0xFFFFFFFF)
_ROUNDS = 10


def philox_keys(seeds: Sequence[int]) -> np.ndarray:
    """(N, 2) uint64: the Philox key of each seed (the scalar generator's key)."""
    return np.array([philox_key(s) for s in seeds], dtype=np.uint64).reshape(len(seeds), 2)


def _mulhilo(a, b):
    """(high, low) 64-bit words of the 128-bit product a·b (uint64 scalars or arrays)."""
    s32 = np.uint64(32)
    a_lo, a_hi = a & _LOW32, a >> s32
    b_lo, b_hi = b & _LOW32, b >> s32
    lo_lo, lo_hi, hi_lo = a_lo * b_lo, a_lo * b_hi, a_hi * b_lo
    mid = (lo_lo >> s32) + (lo_hi & _LOW32) + (hi_lo & _LOW32)
    hi = a_hi * b_hi + (lo_hi >> s32) + (hi_lo >> s32) + (mid >> s32)
    return hi, a * b


_mulhilo_compiled = compiled_step.kernel(_mulhilo)


def philox_blocks(keys: np.ndarray, counter: int) -> np.ndarray:
    """(N, 4) uint64: the Philox4x64-10 block of each key (N, 2) at counter (counter, 0, 0, 0)."""
    k0, k1 = keys[:, 0].copy(), keys[:, 1].copy()
    c0 = np.full(len(keys), counter, dtype=np.uint64)
    c1 = np.zeros(len(keys), dtype=np.uint64)
    c2, c3 = c1.copy(), c1.copy()
    with np.errstate(over="ignore"):  # the products and key increments wrap mod 2⁶⁴, as they must
        for _ in range(_ROUNDS):
            hi0, lo0 = _mulhilo(_M0, c0)
            hi1, lo1 = _mulhilo(_M1, c2)
            c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
            k0, k1 = k0 + _W0, k1 + _W1
    return np.stack((c0, c1, c2, c3), axis=1)


def philox_gauss4(words: np.ndarray) -> np.ndarray:
    """(N, 4) standard Gaussians from (N, 4) uint64 Philox words: four uniform doubles as numpy
    makes them, then :func:`box_muller`."""
    return box_muller((words >> np.uint64(11)).astype(np.float64) * _TO_DOUBLE)


@compiled_step.kernel
def _philox_next4_compiled(keys, counter, out):
    """The compiled :meth:`PhiloxBatchNoise.next4`: per member, the Philox block at ``counter``
    and its four Gaussians, into out (N, 4)."""
    s11 = np.uint64(11)
    for i in range(keys.shape[0]):
        k0, k1 = keys[i, 0], keys[i, 1]
        c0, c1, c2, c3 = np.uint64(counter), np.uint64(0), np.uint64(0), np.uint64(0)
        for _ in range(_ROUNDS):
            hi0, lo0 = _mulhilo_compiled(_M0, c0)
            hi1, lo1 = _mulhilo_compiled(_M1, c2)
            c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
            k0, k1 = k0 + _W0, k1 + _W1
        out[i, 0], out[i, 1] = _gauss_pair(float(c0 >> s11) * _TO_DOUBLE, float(c1 >> s11) * _TO_DOUBLE)
        out[i, 2], out[i, 3] = _gauss_pair(float(c2 >> s11) * _TO_DOUBLE, float(c3 >> s11) * _TO_DOUBLE)


class PhiloxBatchNoise:
    """N independent ``Philox(seed)`` Gaussian streams, four values per reading; the state is
    the keys (N, 2) and one reading counter for all."""

    def __init__(self, seeds: Sequence[int]) -> None:
        self.keys = philox_keys(seeds)
        self.reads = 0

    def next4(self) -> np.ndarray:
        """(N, 4) the next four Gaussians of every stream (θ1, θ2, fx, fy noise order)."""
        self.reads += 1  # numpy's Philox steps its counter before a block: reading k is block k + 1
        if compiled_step.enabled():
            out = np.empty((len(self.keys), 4))
            _philox_next4_compiled(self.keys, self.reads, out)
            return out
        return philox_gauss4(philox_blocks(self.keys, self.reads))

    def nbytes(self) -> int:
        return self.keys.nbytes


# -- a batch whose members name different generators --------------------------------------------------
class MixedBatchNoise:
    """Each member's stream from its own generator: one batch generator per kind, on its rows."""

    def __init__(self, parts: Sequence[tuple[np.ndarray, MersenneBatchNoise | PhiloxBatchNoise]], n: int) -> None:
        self.parts = tuple(parts)
        self.n = n

    def next4(self) -> np.ndarray:
        out = np.empty((self.n, 4))
        for rows, noise in self.parts:
            out[rows] = noise.next4()
        return out

    def nbytes(self) -> int:
        return sum(rows.nbytes + noise.nbytes() for rows, noise in self.parts)


_KINDS = {"mt19937": MersenneBatchNoise, "philox": PhiloxBatchNoise}


def batch_noise(kinds: Sequence[str], seeds: Sequence[int]) -> MersenneBatchNoise | PhiloxBatchNoise | MixedBatchNoise:
    """The noise of N members: member i from generator ``kinds[i]`` seeded with ``seeds[i]``."""
    if len(kinds) != len(seeds):
        raise ValueError(f"{len(kinds)} noise generators for {len(seeds)} seeds")
    for kind in sorted(set(kinds)):
        check_generator(kind)
    if len(set(kinds)) == 1:
        return _KINDS[kinds[0]](seeds)
    kinds_a = np.asarray(kinds)
    parts = []
    for kind in NOISE_GENERATORS:
        rows = np.flatnonzero(kinds_a == kind)
        if len(rows):
            parts.append((rows, _KINDS[kind]([seeds[i] for i in rows])))
    return MixedBatchNoise(parts, len(seeds))
