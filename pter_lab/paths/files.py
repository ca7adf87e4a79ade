"""The path file format: reading, validating, writing.

```yaml
version: 1
name: Arc about the base, r = 0.40 m
shape: arc              # line | arc | circle | polyline | spline
center: [0.0, 0.0]      # arc, circle (m)
radius: 0.40            # arc, circle (m)
start_deg: 15           # arc: polar angles about the centre (deg), counter-clockwise
end_deg: 165            #      from start_deg to end_deg
# start: [x, y]  end: [x, y]                 line (m)
# points: [[x, y], ...]  closed: false       polyline, spline (the spline passes through them)
speed: 0.10             # optional: nominal speed along the path (m/s)
```

Every error is an :class:`~pter_lab.errors.InputError` naming the file, the field, the value
found and what was expected; keys that belong to another shape and unknown keys are errors.
Coordinates lie in [-10, 10] m, radii in [0.001, 10] m, angles in [-720, 720] deg, speeds
in (0, 10] m/s, and a polyline or spline has at most :data:`~pter_lab.config.MAX_POINTS`
points and is at most :data:`~pter_lab.config.MAX_PATH_LENGTH` (50 m) long along them.
"""

from __future__ import annotations

import math
import os
import pathlib
from collections.abc import Sequence
from typing import Any

import yaml

from pter_lab.config import MAX_PATH_LENGTH, MAX_POINTS, Fields, check_vector, load_yaml, show
from pter_lab.errors import InputError
from pter_lab.paths.base import Path
from pter_lab.paths.shapes import Arc, Circle, Line, Polyline
from pter_lab.paths.spline import MIN_SPACING, Spline

COMMON_KEYS: tuple[str, ...] = ("version", "name", "shape", "speed")
SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "line": ("start", "end"),
    "arc": ("center", "radius", "start_deg", "end_deg"),
    "circle": ("center", "radius"),
    "polyline": ("points", "closed"),
    "spline": ("points", "closed"),
}
SHAPES: tuple[str, ...] = tuple(SHAPE_KEYS)


def load_path(file: str | os.PathLike[str]) -> Path:
    """Read and validate a path file.

    Raises:
        InputError: the file is missing, not YAML (with line and column), or not a valid path.
    """
    data, source = load_yaml(file)
    return path_from_fields(Fields(data, source))


def path_from_dict(data: Any, source: str = "path") -> Path:
    """Validate a path mapping that did not come from a file (``source`` names it in errors)."""
    return path_from_fields(Fields(data, source))


def path_from_fields(f: Fields) -> Path:
    """Validate a path mapping (read strictly, see :class:`~pter_lab.config.Fields`) into a path."""
    f.only(*COMMON_KEYS, *dict.fromkeys(k for keys in SHAPE_KEYS.values() for k in keys))
    f.version()
    shape = f.string("shape", choices=SHAPES)
    default_name = pathlib.Path(f.source).stem if f.source.endswith((".yaml", ".yml")) else "unnamed path"
    name = f.name("name", default_name[:100], blank="a name with visible text (or no `name:`: the file's)",
                  in_results=True)  # fmt: skip
    speed = f.number("speed", within="speed") if f.has("speed") else f.raw("speed", None)
    own = SHAPE_KEYS[shape]
    for key in f.data:
        if key in COMMON_KEYS or key in own:
            continue
        owners = [s for s, keys in SHAPE_KEYS.items() if key in keys]
        if owners:
            raise InputError(
                f.source,
                f.where(str(key)),
                f"{show(f.data[key])} (a key of {' / '.join(owners)}, not of {shape})",
                f"only the keys of a {shape}: {', '.join(own)} (and {', '.join(COMMON_KEYS)})",
            )
    path = _BUILDERS[shape](f, name, speed)
    f.done()
    return path


def save_path(path: Path, file: str | os.PathLike[str], *, comment: str | None = None) -> None:
    """Write ``path`` as a path file that :func:`load_path` reads back to an equal path.

    Args:
        path: the path to write.
        file: destination (overwritten).
        comment: optional first-line comment (what the path is for).
    """
    text = yaml.safe_dump(path.to_dict(), sort_keys=False, default_flow_style=None, allow_unicode=True)
    if comment:
        text = "".join(f"# {line}\n" for line in comment.splitlines()) + text
    pathlib.Path(file).write_text(text, encoding="utf-8")


def spline_through(
    points: Sequence[Sequence[float]],
    closed: bool = False,
    name: str = "drawn path",
    *,
    speed: float | None = 0.10,
    min_spacing: float = 1e-3,
    source: str = "drawn path",
) -> Spline:
    """A spline path through clicked points (the draw-a-path mode of the browser lab).

    Points closer than ``min_spacing`` (m) to the previous kept point are dropped (double
    clicks), and so is a last point that repeats the first of a closed path.

    Raises:
        InputError: too few (distinct) points, or a point is not two finite numbers; the
            error's source is ``source``.
    """
    kept: list[tuple[float, float]] = []
    if len(points) > MAX_POINTS:
        raise InputError(source, "points", f"{len(points)} points", f"at most {MAX_POINTS} points")
    for i, p in enumerate(points):
        value = p.tolist() if hasattr(p, "tolist") else p
        x, y = check_vector(value, source, f"points[{i}]", within="coordinate")
        if kept and math.hypot(x - kept[-1][0], y - kept[-1][1]) < min_spacing:
            continue
        kept.append((x, y))
    if closed and len(kept) > 1 and math.hypot(kept[-1][0] - kept[0][0], kept[-1][1] - kept[0][1]) < min_spacing:
        kept.pop()
    data: dict[str, Any] = {"version": 1, "name": name, "shape": "spline", "points": [list(p) for p in kept]}
    data["closed"] = bool(closed)
    if speed is not None:
        data["speed"] = speed
    path = path_from_dict(data, source)
    assert isinstance(path, Spline)
    return path


# -- per-shape builders ----------------------------------------------------------------------
def _line(f: Fields, name: str, speed: float | None) -> Path:
    start = f.vector("start", within="coordinate")
    end = f.vector("end", within="coordinate")
    if math.hypot(end[0] - start[0], end[1] - start[1]) < MIN_SPACING:
        raise f.error("end", list(end), f"a point at least {MIN_SPACING:g} m from start (a line of non-zero length)")
    return Line(start, end, name=name, speed=speed)


def _circle(f: Fields, name: str, speed: float | None) -> Path:
    center = f.vector("center", within="coordinate")
    radius = f.number("radius", within="length")
    return Circle(center, radius, name=name, speed=speed)


def _arc(f: Fields, name: str, speed: float | None) -> Path:
    center = f.vector("center", within="coordinate")
    radius = f.number("radius", within="length")
    start_deg = f.number("start_deg", within="angle")
    end_deg = f.number("end_deg", within="angle")
    if (end_deg - start_deg) % 360.0 == 0.0:
        raise f.error(
            "end_deg",
            end_deg,
            f"an angle other than start_deg ({start_deg:g}) mod 360 (for a full circle use shape: circle)",
        )
    return Arc(center, radius, start_deg, end_deg, name=name, speed=speed)


def _points(f: Fields, closed: bool) -> list[tuple[float, float]]:
    raw = f.raw("points")
    need = 3 if closed else 2
    if not isinstance(raw, list) or len(raw) < need:
        raise f.error(
            "points", raw, f"a list of at least {need} [x, y] points (m){' for a closed path' if closed else ''}"
        )
    if len(raw) > MAX_POINTS:
        raise InputError(f.source, f.where("points"), f"a list of {len(raw)} points", f"at most {MAX_POINTS} points")
    pts = [check_vector(p, f.source, f.where(f"points[{i}]"), within="coordinate") for i, p in enumerate(raw)]
    for i in range(1, len(pts)):
        if math.hypot(pts[i][0] - pts[i - 1][0], pts[i][1] - pts[i - 1][1]) < MIN_SPACING:
            raise f.error(f"points[{i}]", raw[i], f"a point at least {MIN_SPACING:g} m from points[{i - 1}]")
    if closed and math.hypot(pts[-1][0] - pts[0][0], pts[-1][1] - pts[0][1]) < MIN_SPACING:
        raise f.error(
            f"points[{len(pts) - 1}]",
            raw[-1],
            "a point other than points[0]: a closed path joins its last point to its first itself",
        )
    ring = pts + pts[:1] if closed else pts
    length = math.fsum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(ring, ring[1:]))
    if length > MAX_PATH_LENGTH:
        raise InputError(f.source, f.where("points"), f"{len(pts)} points {length:.4g} m long (point to point)",
                         f"a path at most {MAX_PATH_LENGTH:g} m long")  # fmt: skip
    return pts


def _polyline(f: Fields, name: str, speed: float | None) -> Path:
    closed = f.boolean("closed", False)
    return Polyline(_points(f, closed), closed=closed, name=name, speed=speed)


def _spline(f: Fields, name: str, speed: float | None) -> Path:
    closed = f.boolean("closed", False)
    pts = _points(f, closed)
    try:
        return Spline(pts, closed=closed, name=name, speed=speed)
    except ValueError as exc:  # the curve's own length (it may swing wider than its points)
        raise InputError(f.source, f.where("points"), f"{len(pts)} points", str(exc)) from None


_BUILDERS = {"line": _line, "arc": _arc, "circle": _circle, "polyline": _polyline, "spline": _spline}
