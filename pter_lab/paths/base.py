"""What every path is: the :class:`Path` base class and the :class:`Nearest` projection result.

A path is a planar curve in the handle's workspace, parametrised by arc length ``s`` (m)
from its start. Control laws call :meth:`Path.nearest` every control step, so the
concrete shapes implement it with plain float arithmetic (no numpy on the hot path for
lines, arcs and circles).

Conventions (all shapes):

- ``tangent`` is the unit tangent in the direction of increasing ``s``; ``normal`` is the
  tangent rotated by +90° (to the left of the direction of travel).
- ``curvature`` is signed: positive when the path turns toward its normal (left, i.e.
  counter-clockwise), 0 on straight pieces.
- ``signed_offset`` has the magnitude of ``distance`` and is positive when the query point
  lies on the normal side of the path.
- Closed paths wrap ``s`` into ``[0, length)``; open paths clamp it to ``[0, length]``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar, NamedTuple

import numpy as np

BRANCH_JUMP = 4.0
"""How much farther than it moves in the plane a step's nearest point may move along the path
and still be following it. Beyond that it has changed branches: where a path crosses itself
(the figure-eight) or comes back near itself, the nearest point flips from one pass to the
other as the handle wanders, and the shorter way between the two arc lengths says nothing of
how far the handle went along the path. Such a step's progress is the handle's move along the
tangent it left (:func:`progress_step`). A corner cut moves the nearest point 1/sin(θ/2) times
as far along the path as across it, so cuts of corners sharper than 29° count as branch
changes too."""


def progress_step(arc: float, chord: float, tangent: tuple[float, float], dx: float, dy: float) -> float:
    """A step's progress along the path (m): ``arc``, the step's :meth:`Path.arc_delta` between
    the previous and the new nearest point, unless that is more than :data:`BRANCH_JUMP` times
    ``chord`` (the straight distance between the two points, m); then the handle's move
    (``dx``, ``dy``, m) along the previous nearest point's unit ``tangent``."""
    if abs(arc) > BRANCH_JUMP * chord:
        return tangent[0] * dx + tangent[1] * dy
    return arc


def wrap_s(s: float, length: float, closed: bool) -> float:
    """:meth:`Path.wrap` of a path of ``length`` (m), closed or not (plain floats: the batch
    engine compiles this function itself)."""
    if closed:
        s = s % length
        return 0.0 if s >= length else s
    return 0.0 if s < 0.0 else (length if s > length else s)


def arc_delta_s(s_from: float, s_to: float, length: float, closed: bool) -> float:
    """:meth:`Path.arc_delta` of a path of ``length`` (m), closed or not (plain floats)."""
    d = s_to - s_from
    if not closed:
        return d
    half = 0.5 * length
    d = (d + half) % length - half
    return half if d <= -half else d


class Nearest(NamedTuple):
    """The point of a path nearest to a query point (a light tuple: built every control step)."""

    point: tuple[float, float]
    """Nearest point on the path (m)."""
    distance: float
    """Exact distance from the query to the path (m), >= 0."""
    s: float
    """Arc length of ``point`` from the path's start (m)."""
    tangent: tuple[float, float]
    """Unit tangent at ``point``, direction of increasing ``s``."""
    normal: tuple[float, float]
    """Unit normal at ``point``: ``tangent`` rotated by +90°."""
    curvature: float
    """Signed curvature at ``point`` (1/m); positive when the path turns toward ``normal``."""
    signed_offset: float
    """``distance`` with the sign of the side: positive on the ``normal`` side (m)."""


class Path(ABC):
    """A planar path parametrised by arc length.

    Subclasses set ``kind`` (the ``shape:`` of the file), ``length`` and ``closed`` and
    implement the abstract methods. Paths are immutable after construction.

    Attributes:
        name: human-readable name (the file's ``name:``).
        speed: nominal speed along the path (m/s) for the ``force`` law, or None.
        length: total arc length (m).
        closed: True when the path is a loop (``s`` wraps at ``length``).
    """

    kind: ClassVar[str] = ""
    name: str
    speed: float | None
    length: float
    closed: bool

    def __init__(self, *, name: str, speed: float | None) -> None:
        if speed is not None and not (math.isfinite(speed) and speed > 0.0):
            raise ValueError(f"speed must be a finite number > 0 (m/s), got {speed!r}")
        self.name = name
        self.speed = None if speed is None else float(speed)

    # -- geometry every shape provides ------------------------------------------------------
    @abstractmethod
    def nearest(self, x: float, y: float, hint_s: float | None = None) -> Nearest:
        """The point of the path nearest to ``(x, y)`` (m).

        Args:
            x, y: query point (m).
            hint_s: arc length of a previous answer, to warm-start iterative shapes (the
                spline). The answer is the global nearest point whatever the hint.
        """

    @abstractmethod
    def point_at(self, s: float) -> tuple[float, float]:
        """Point at arc length ``s`` (m); wrapped (closed) or clamped (open)."""

    @abstractmethod
    def tangent_at(self, s: float) -> tuple[float, float]:
        """Unit tangent at arc length ``s``, direction of increasing ``s``."""

    @abstractmethod
    def curvature_at(self, s: float) -> float:
        """Signed curvature at arc length ``s`` (1/m)."""

    @abstractmethod
    def _shape_fields(self) -> dict[str, Any]:
        """The shape-specific keys of the path file, as plain YAML-safe values."""

    # -- shared behaviour ---------------------------------------------------------------------
    def normal_at(self, s: float) -> tuple[float, float]:
        """Unit normal at arc length ``s``: the tangent rotated by +90°."""
        tx, ty = self.tangent_at(s)
        return (-ty, tx)

    def wrap(self, s: float) -> float:
        """``s`` wrapped into ``[0, length)`` for a closed path, clamped to ``[0, length]`` otherwise."""
        return wrap_s(s, self.length, self.closed)

    def arc_delta(self, s_from: float, s_to: float) -> float:
        """Signed arc-length change from ``s_from`` to ``s_to`` (m).

        For a closed path the shorter way round, in ``(−length/2, length/2]``.
        """
        return arc_delta_s(s_from, s_to, self.length, self.closed)

    def sample(self, n: int) -> np.ndarray:
        """``n`` points evenly spaced in arc length from ``s = 0`` to ``s = length``, shape (n, 2) (m).

        For a closed path the last point repeats the first, so the samples draw a closed loop.
        """
        if n < 2:
            raise ValueError(f"sample needs n >= 2, got {n}")
        return np.array([self.point_at(s) for s in np.linspace(0.0, self.length, int(n))], dtype=float)

    def to_dict(self) -> dict[str, Any]:
        """The path file's mapping (YAML-safe); ``path_from_fields`` of it rebuilds this path."""
        out: dict[str, Any] = {"version": 1, "name": self.name, "shape": self.kind}
        out.update(self._shape_fields())
        if self.speed is not None:
            out["speed"] = self.speed
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Path):
            return NotImplemented
        return type(self) is type(other) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]  # mutable-looking equality by value; not hashable

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}: {self.kind}, length {self.length:.4f} m>"


def unit(x: float, y: float) -> tuple[float, float]:
    """(x, y) / |(x, y)|; raises ValueError for the zero vector."""
    n = math.hypot(x, y)
    if n == 0.0:
        raise ValueError("zero-length direction")
    return (x / n, y / n)
