"""``pter-lab paths check``: validate path files and check that each curve lies in the workspace.

The curve is sampled every ``step`` (default 2 mm) of arc length (at most
:data:`MAX_SAMPLES` samples), plus its vertices, and
each sample is asked of ``device.reach_problem``; the edges of every run of bad samples are
then located by bisection to a few micrometres. This is the one part of ``pter_lab.paths``
that knows about the device (the geometry modules do not import it).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

from pter_lab.errors import InputError
from pter_lab.paths.base import Path
from pter_lab.paths.files import load_path

DEFAULT_STEP = 0.002
"""Arc-length spacing of the workspace samples (m)."""
MAX_SAMPLES = 100_000
"""Most evenly spaced samples per path: a path longer than ``MAX_SAMPLES · step`` (200 m at
the default step) is sampled every ``length / MAX_SAMPLES`` instead (plus its vertices)."""


class Reach(Protocol):
    """What the check needs of a device: why a handle point is unreachable, or None."""

    def reach_problem(self, x: float, y: float) -> str | None: ...


@dataclass(frozen=True)
class OutsideRange:
    """A stretch of a path outside the workspace."""

    s_from: float
    """Arc length where the stretch starts (m)."""
    s_to: float
    """Arc length where it ends (m); less than ``s_from`` when it runs through s = 0 of a closed path."""
    reason: str
    """``device.reach_problem`` in the middle of the stretch."""

    def describe(self) -> str:
        through = " (through s = 0)" if self.s_to < self.s_from else ""
        return f"s = {self.s_from:.3f}..{self.s_to:.3f} m{through} outside the workspace: {self.reason}"


def _kind(reason: str | None) -> str | None:
    return None if reason is None else reason.split(" ", 1)[0]


def workspace_problems(path: Path, device: Reach, *, step: float = DEFAULT_STEP) -> list[OutsideRange]:
    """The stretches of ``path`` the device's handle cannot reach, in order of ``s``.

    A run is split where the reason changes kind (reach radius, theta1, theta2, elbow).
    """
    if not step > 0.0:
        raise ValueError(f"step must be > 0, got {step!r}")
    length = path.length
    n = min(max(2, math.ceil(length / step)), MAX_SAMPLES)
    s_values = {length * i / n for i in range(n + 1)}
    s_values.update(getattr(path, "vertex_s", ()))
    if path.closed:
        s_values.discard(length)
    ss = sorted(s_values)

    def problem(s: float) -> str | None:
        return device.reach_problem(*path.point_at(s))

    kinds = [_kind(problem(s)) for s in ss]
    m = len(ss)
    if all(k is None for k in kinds):
        return []
    if path.closed:
        # start the scan where the kind changes, so that no run is cut by s = 0
        i0 = next((i for i in range(m) if kinds[i] != kinds[i - 1]), None)
        if i0 is None:
            return [OutsideRange(0.0, length, problem(ss[m // 2]) or "")]
        su = [ss[i] for i in range(i0, m)] + [ss[i] + length for i in range(i0)]  # unwrapped, increasing
        ku = kinds[i0:] + kinds[:i0]
    else:
        su, ku = ss, kinds

    def edge(s_in: float, s_out: float, kind: str) -> float:
        """Bisect between a sample of ``kind`` (s_in) and one that is not (s_out)."""
        while abs(s_out - s_in) > 1e-6:
            mid = 0.5 * (s_in + s_out)
            if _kind(problem(mid)) == kind:
                s_in = mid
            else:
                s_out = mid
        return s_in

    out: list[OutsideRange] = []
    a = 0
    while a < m:
        kind = ku[a]
        b = a
        while b + 1 < m and ku[b + 1] == kind:
            b += 1
        if kind is not None:
            if a > 0:
                s_from = edge(su[a], su[a - 1], kind)
            else:
                s_from = edge(su[0], su[-1] - length, kind) if path.closed else 0.0
            if b < m - 1:
                s_to = edge(su[b], su[b + 1], kind)
            else:
                s_to = edge(su[b], su[0] + length, kind) if path.closed else length
            if path.closed:
                s_from %= length
                s_to = s_to % length or length
            out.append(OutsideRange(s_from, s_to, problem(su[(a + b) // 2]) or ""))
        a = b + 1
    out.sort(key=lambda r: r.s_from)
    return out


def workspace_lines(path: Path, device: Reach, label: str, *, step: float = DEFAULT_STEP) -> list[str]:
    """One report line per stretch of ``path`` outside the device's workspace (``LABEL: s = a..b
    m outside the workspace: why``); empty when it all lies inside."""
    return [f"{label}: {p.describe()}" for p in workspace_problems(path, device, step=step)]


def check_path_files(
    files: Iterable[str | os.PathLike[str]], device: Reach | None = None, *, step: float = DEFAULT_STEP
) -> tuple[int, list[str]]:
    """Validate path files and check them against the device's workspace.

    Args:
        files: path files to check.
        device: the device (anything with ``reach_problem``); None means ``Device.default()``.
        step: arc-length spacing of the workspace samples (m).

    Returns:
        ``(exit_code, report_lines)``: 0 when every file is valid and inside the workspace,
        else 2; one line per good file (``FILE: ok (shape, length L m)``), one per bad
        stretch (``FILE: s = a..b m outside the workspace: reason``) and one per invalid
        file (the :class:`InputError` message, which names the file).
    """
    if device is None:
        from pter_lab.physics.device import Device

        device = Device.default()
    files = list(files)
    if not files:
        return 2, ["paths check: no path files given"]
    code = 0
    lines: list[str] = []
    for file in files:
        label = str(file)
        try:
            path = load_path(file)
        except InputError as err:
            lines.append(str(err))
            code = 2
            continue
        problems = workspace_lines(path, device, label, step=step)
        if not problems:
            lines.append(f"{label}: ok ({path.kind}, length {path.length:.3f} m)")
            continue
        code = 2
        lines.extend(problems)
    return code, lines
