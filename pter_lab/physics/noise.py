"""The sensors' noise generators: four standard Gaussians a reading, from a seed.

A scenario names its generator with ``noise:`` (a file without the field uses ``mt19937``, so
every file written before the field existed replays with the noise it was made with):

- ``mt19937`` — Python's ``random.Random(seed)`` (a Mersenne Twister) and its ``gauss``:
  Box–Muller on two ``random()`` doubles, the second value cached. Its state is 624 32-bit
  words: 2,496 bytes a member of a batch.
- ``philox`` — numpy's ``Philox(seed)`` (Philox4x64-10, counter-based, keyed by
  ``SeedSequence(seed)``): reading k is the generator's block k + 1 (four 64-bit words), made
  into four uniform doubles as numpy makes them (``(word >> 11)·2⁻⁵³``) and into four Gaussians
  with ``random.gauss``'s Box–Muller formulas. A block is a function of the key and the counter
  alone, so a batch member's generator is its key: 16 bytes.

The two give different (equally valid) noise for one seed. The order of the four values is the
sensors': θ1 and θ2 angle noise, then the force noise fx, fy.
"""

from __future__ import annotations

import math
import random

import numpy as np

NOISE_GENERATORS = ("mt19937", "philox")
"""The generators a scenario or a study may name (``noise:``)."""
DEFAULT_NOISE = "mt19937"
"""The generator of a file that names none."""

_TWOPI = 2.0 * math.pi
_TO_DOUBLE = 1.0 / 9007199254740992.0  # 2⁻⁵³: numpy's double from the top 53 bits of a word
_BLOCKS = 64  # Philox blocks drawn from numpy at once (the same words as one at a time)


def philox_key(seed: int) -> tuple[int, int]:
    """The two 64-bit words of the Philox key of a noise seed (numpy's ``Philox(seed)``:
    ``SeedSequence(seed)``'s first two 64-bit words)."""
    k0, k1 = np.random.SeedSequence(seed).generate_state(2, np.uint64).tolist()
    return k0, k1


def gaussians(words: list[int]) -> tuple[float, float, float, float]:
    """Four standard Gaussians from a Philox block's four words: four uniform doubles in [0, 1)
    as numpy makes them, then Box–Muller on each pair with ``random.gauss``'s formulas (the
    first value the cosine, the second the sine)."""
    u0, u1, u2, u3 = ((w >> 11) * _TO_DOUBLE for w in words)
    r1 = math.sqrt(-2.0 * math.log(1.0 - u1))
    r2 = math.sqrt(-2.0 * math.log(1.0 - u3))
    a1, a2 = u0 * _TWOPI, u2 * _TWOPI
    return math.cos(a1) * r1, math.sin(a1) * r1, math.cos(a2) * r2, math.sin(a2) * r2


class MersenneNoise:
    """``random.Random(seed).gauss`` four times a reading (``noise: mt19937``)."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)

    def next4(self) -> tuple[float, float, float, float]:
        g = self.rng.gauss
        # gauss(0, 1) is 0.0 + z·1.0: the sensors' 0.0 + g·σ is then gauss(0, σ) to the bit
        return g(0.0, 1.0), g(0.0, 1.0), g(0.0, 1.0), g(0.0, 1.0)


class PhiloxNoise:
    """numpy's ``Philox(seed)``, one block a reading (``noise: philox``)."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.Philox(seed)
        self._words: list[int] = []  # blocks drawn ahead, _BLOCKS at a time (one numpy call)
        self._used = 0

    def next4(self) -> tuple[float, float, float, float]:
        if self._used == len(self._words):
            self._words, self._used = self.rng.random_raw(4 * _BLOCKS).tolist(), 0
        k = self._used
        self._used += 4
        return gaussians(self._words[k : k + 4])


def check_generator(kind: str) -> None:
    """Raise ValueError unless ``kind`` is one of :data:`NOISE_GENERATORS` (files are checked
    where they are read; this guards the constructors)."""
    if kind not in NOISE_GENERATORS:
        raise ValueError(f"noise generator {kind!r}: expected one of {', '.join(NOISE_GENERATORS)}")


def make_noise(kind: str, seed: int) -> MersenneNoise | PhiloxNoise:
    """The generator ``kind`` (one of :data:`NOISE_GENERATORS`) seeded with ``seed``."""
    check_generator(kind)
    return MersenneNoise(seed) if kind == "mt19937" else PhiloxNoise(seed)
