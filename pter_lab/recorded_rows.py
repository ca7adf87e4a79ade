"""The rows a recording session keeps, one a step, packed as doubles.

A row of the session's record is 35 numbers. Kept as a list of tuples of floats it took ~1.1
KB (a float object each, a tuple, a list slot); packed here it takes 280 B, so the longest run
that keeps every row (10⁶ steps, ``pter-lab run --trace``, a scenario's replay) holds ~280 MB,
not ~1.1 GB. :class:`Rows` reads like the list it replaces: ``len``, iteration and indexing
give tuples of floats, ``==`` compares rows, ``numpy.array(rows)`` is the (n, width) table
(a copy; :meth:`Rows.table` is the same numbers without one).
"""

from __future__ import annotations

from array import array
from collections.abc import Iterator, Sequence

import numpy as np


class Rows:
    """Rows of ``width`` floats, 8 bytes a number."""

    def __init__(self, width: int) -> None:
        self.width = width
        self._data = array("d")

    def append(self, row: Sequence[float]) -> None:
        """Add one row (``width`` numbers)."""
        if len(row) != self.width:
            raise ValueError(f"a row of {len(row)} numbers, expected {self.width}")
        end = len(self._data)
        try:
            self._data.extend(row)
        except BaseException:  # whole or not at all: a bad number must not leave part of a row behind
            del self._data[end:]
            raise

    def __len__(self) -> int:
        return len(self._data) // self.width

    def __bool__(self) -> bool:
        return len(self._data) > 0

    def __getitem__(self, i: int) -> tuple[float, ...]:
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"row {i} of {n}")
        j = (i % n) * self.width
        return tuple(self._data[j : j + self.width])

    def __iter__(self) -> Iterator[tuple[float, ...]]:
        w = self.width
        for j in range(0, len(self._data), w):
            yield tuple(self._data[j : j + w])

    def __eq__(self, other: object) -> bool:
        """The same rows, number for number (NaN equal to NaN: a row with no path or no hand
        target holds NaN, and two runs that agree hold it in the same places)."""
        if isinstance(other, Rows):
            return self.width == other.width and np.array_equal(self.table(), other.table(), equal_nan=True)
        if isinstance(other, list):
            return len(other) == len(self) and all(len(r) == self.width for r in other) and (
                not other or np.array_equal(self.table(), np.asarray(other, dtype=float), equal_nan=True))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]  # (mutable, like the list it replaces)

    def table(self) -> np.ndarray:
        """The rows as an (n, width) array sharing their memory, read-only. While it lives no row
        can be added (the buffer is exported: ``append`` raises BufferError), so it never changes."""
        out = np.frombuffer(self._data, dtype=float) if self._data else np.zeros(0)
        out = out.reshape(-1, self.width)
        out.flags.writeable = False
        return out

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        return np.array(self.table(), dtype=dtype)


__all__ = ["Rows"]
