"""Strict reading of the YAML files (device, path, scenario).

Files are read by :func:`load_yaml` (a regular file of bounded size) and :func:`parse_yaml`
(a hardened safe loader), then walked with a :class:`Fields` reader that knows the file and
the dotted field it is at, so every error names the file, the field, the value found and
what was expected. Each reader must be closed with :meth:`Fields.done`, which rejects any
key nobody asked for: a typo never passes silently.

What the loader refuses, before it builds any Python object from the document:

=============================  ===============================================================
input                          limit
=============================  ===============================================================
file                           a regular file (no folder, device, FIFO) of at most
                               :data:`MAX_FILE_BYTES`, UTF-8 text
anchors ``&a`` / aliases ``*a``  refused (no "billion laughs")
nesting                        at most :data:`MAX_DEPTH` nested lists/mappings
values                         at most :data:`MAX_NODES` scalars, lists and mappings in a file
duplicate keys                 an error naming both lines
strings                        valid Unicode only (no lone surrogates such as ``"\\ud800"``)
=============================  ===============================================================

Numbers and booleans follow YAML 1.2's core schema: ``1e9``, ``1e-3`` and ``-.5`` are numbers
(YAML 1.1 reads the first two as strings), ``010`` is 10, and ``1:30``, ``1_000``, ``yes``,
``on`` are strings (YAML 1.1 reads 90, 1000, true, true); booleans are ``true`` and ``false``.
Every number a file gives is checked against a physical range
(:data:`BOUNDS`), so nothing non-finite or absurd reaches the physics. A number a float does not
hold (``1e-400`` reads as 0, ``1e999`` as inf) is a :class:`WrittenFloat`: a field's own check
shows it as written (checks across fields, such as a key's time against the one before, show the
number read; :func:`check_number` returns it as a plain float).
"""

from __future__ import annotations

import codecs
import math
import numbers
import os
import re
import reprlib
import stat
import unicodedata
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.events import AliasEvent
from yaml.nodes import MappingNode
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import Resolver
from yaml.scanner import Scanner

from pter_lab.errors import InputError

_MISSING = object()

MAX_FILE_BYTES = 2_000_000
"""Largest YAML file or text read (bytes)."""
MAX_DEPTH = 32
"""Deepest nesting of lists and mappings in a file."""
MAX_NODES = 400_000
"""Most values (scalars, lists, mappings) in one file."""
MAX_NAME_CHARS = 200
"""Longest ``name:`` (characters)."""
MAX_SEED = 2**63 - 1
"""Largest seed of a population, a sweep or a simulated user (`seed:`; a user's own seed,
drawn from a population's, is a 32-bit integer)."""
MAX_STRING_CHARS = 4096
"""Longest other string value (file names, law names, ...)."""
MAX_CSV_LINE = 65_536
"""Longest line of a CSV pter-lab reads (bytes): a trace's row is ~400, a study's results row
~3 K with a long path file name; one line of 150 MB of commas had taken 1.45 GB before it was
refused."""


# -- physical ranges ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Bound:
    """A closed (or, with ``low_open``, half-open) range a number must lie in."""

    low: float
    high: float
    unit: str = ""
    low_open: bool = False
    """True for ``low < x <= high``."""

    def contains(self, x: float) -> bool:
        return (self.low < x if self.low_open else self.low <= x) and x <= self.high

    def describe(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"{'(' if self.low_open else '['}{_num(self.low)}, {_num(self.high)}]{unit}"

    def broken(self, x: float) -> str:
        """The side of the range ``x`` breaks, e.g. ``">= 0.001 (in [0.001, 10] m)"``."""
        if x > self.high:
            side = f"<= {_num(self.high)}"
        else:
            side = f"> {_num(self.low)}" if self.low_open else f">= {_num(self.low)}"
        return f"{side} (in {self.describe()})"


def _num(x: float) -> str:
    """A bound as people write it: 10000, 4294967295, 0.05, 1e-05."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e16 else f"{x:g}"


BOUNDS: dict[str, tuple[Bound, str]] = {
    "length": (Bound(1e-3, 10.0, "m"), "link lengths, radii"),
    "coordinate": (Bound(-10.0, 10.0, "m"), "x and y of every point (path points, centres, targets, start)"),
    "angle": (Bound(-720.0, 720.0, "deg"), "joint limits, start angles, arc angles"),
    "angular_velocity": (Bound(-36000.0, 36000.0, "deg/s"), "start joint velocity"),
    "inertia": (Bound(1e-6, 100.0, "kg·m²"), "m11, m22"),
    "coupling": (Bound(-100.0, 100.0, "kg·m²"), "m12 (and |m12| ≤ 0.999·√(m11·m22))"),
    "body_inertia": (Bound(0.0, 100.0, "kg·m²"), "body and rotor inertias"),
    "mass": (Bound(0.0, 100.0, "kg"), "body and handle masses"),
    "offset": (Bound(-10.0, 10.0, "m"), "centres of mass along a body"),
    "max_torque": (Bound(0.0, 1e4, "N·m", low_open=True), "actuator max_torque"),
    "residual": (Bound(0.0, 1e4, "N·m"), "actuator residual drag (and ≤ max_torque)"),
    "time_constant": (Bound(0.0, 10.0, "s"), "actuator coil lag"),
    "angle_bits": (Bound(1, 32, "bits"), "potentiometer resolution"),
    "angle_range": (Bound(1.0, 3600.0, "deg"), "potentiometer range"),
    "angle_noise": (Bound(0.0, 10.0, "deg"), "angle noise"),
    "cutoff": (Bound(0.1, 1e5, "Hz"), "velocity filter cut-off"),
    "force_noise": (Bound(0.0, 1e3, "N"), "force sensor noise"),
    "duration": (Bound(0.0, 3600.0, "s", low_open=True), "scenario duration"),
    "dt": (Bound(1e-5, 0.05, "s"), "control and physics step"),
    "time": (Bound(0.0, 3600.0, "s"), "target times, force windows"),
    "seed": (Bound(0, 2**32 - 1), "sensor noise seed"),
    "stiffness": (Bound(0.0, 1e6, "N/m"), "hand stiffness"),
    "damping": (Bound(0.0, 1e4, "N·s/m"), "hand damping"),
    "force": (Bound(0.0, 1e4, "N"), "hand max_force, push magnitude"),
    "force_component": (Bound(-1e4, 1e4, "N"), "each component of a constant force"),
    "speed": (Bound(0.0, 10.0, "m/s", low_open=True), "nominal path speed"),
}
"""Every number in the files, by kind: ``(range, what it applies to)``."""


def bound(kind: str) -> Bound:
    """The range of a kind of number in :data:`BOUNDS`."""
    return BOUNDS[kind][0]


MAX_STEPS = 10_000_000
"""Most steps in one run (round(duration / dt))."""
MAX_RECORDED_STEPS = 1_000_000
"""Most steps in a run that keeps every row (``--trace``, ``--plot``: about 300 B a row)."""
MAX_POINTS = 10_000
"""Most points of a polyline or spline path."""
MAX_PATH_LENGTH = 50.0
"""Longest path (m) along its points: P-TER's workspace is under 1 m across, and a spline's
look-up table grows with its length (a 12 KB zig-zag file had asked for gigabytes)."""
MAX_TARGETS = 50_000
"""Most hand targets in a scenario (a 50 Hz recording of 16 minutes)."""
MAX_FORCES = 1_000
"""Most scripted forces in a scenario."""


# -- showing values in messages ------------------------------------------------------------------
_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxstring = 50
_repr.maxother = 50
_repr.maxlong = 40
for _attr in ("maxlist", "maxtuple", "maxdict", "maxset", "maxfrozenset", "maxdeque", "maxarray"):
    setattr(_repr, _attr, 4)


def show(value: Any, limit: int = 80) -> str:
    """A short ``repr`` of ``value`` for messages: never the whole of a huge value (the repr
    is built from the first few items and characters only)."""
    try:
        text = _repr.repr(value)
    except Exception:  # a repr that fails must not hide the real error
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


# -- reading files ---------------------------------------------------------------------------------
def _kind_of(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device file"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_file(path: str | os.PathLike[str], source: str, field: str = "", *, shown: str | None = None) -> Path:
    """``path`` as a :class:`~pathlib.Path` if it is an existing regular file of at most
    :data:`MAX_FILE_BYTES`; else an :class:`InputError` located at ``source: field``.

    ``shown`` is how the path was written (default: ``path`` itself)."""
    written = show(str(path) if shown is None else shown)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(source, field, f"{written} (no such file)", "an existing file") from None
    except OSError as exc:
        raise InputError(source, field, f"{written} ({exc.strerror})", "a readable file") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(source, field, f"{written} ({_kind_of(st.st_mode)})", "a regular file")
    if st.st_size > MAX_FILE_BYTES:
        raise InputError(source, field, f"{written} ({st.st_size} bytes)", f"a file of at most {MAX_FILE_BYTES} bytes")
    return Path(path)


@contextmanager
def open_regular(path: str | os.PathLike[str], source: str, expected: str, limit: int) -> Iterator[BinaryIO]:
    """Open ``path`` to read (binary) if it is a regular file of at most ``limit`` bytes.

    The file is checked with ``os.stat`` before it is opened (a FIFO or ``/dev/zero`` is
    refused, never read), opened non-blocking, and checked again once open (a file replaced
    between the two). ``expected`` says what the file should be ("a YAML file").

    Raises:
        InputError: ``source``: missing, unreadable, not a regular file or larger than ``limit``.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(source, "", "no such file", expected) from None
    except (OSError, ValueError) as exc:
        raise InputError(source, "", f"a file that cannot be read ({getattr(exc, 'strerror', None) or exc})",
                         expected) from None  # fmt: skip
    if not stat.S_ISREG(st.st_mode):
        raise InputError(source, "", _kind_of(st.st_mode), f"a regular file ({expected})")
    if st.st_size > limit:
        raise InputError(source, "", f"a file of {st.st_size} bytes", f"{expected} of at most {limit} bytes")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise InputError(source, "", f"a file that cannot be read ({exc.strerror})", expected) from None
    with os.fdopen(fd, "rb") as fh:
        mode = os.fstat(fh.fileno()).st_mode
        if not stat.S_ISREG(mode):
            raise InputError(source, "", _kind_of(mode), f"a regular file ({expected})")
        yield fh


def text_lines(fh: BinaryIO, source: str, expected: str, limit: int, max_line: int | None = None) -> Iterator[str]:
    """The UTF-8 lines of a binary file (a BOM before the first one dropped), read with a
    bound on the whole (``limit`` bytes, for a file that grows while read) and on each line
    (``max_line`` bytes), so a huge line or file is refused, never held.

    Raises:
        InputError: ``source`` and the line: too long, past ``limit``, unreadable or not UTF-8.
    """
    total = 0
    n = 0
    cap = limit if max_line is None else min(limit, max_line)
    while True:
        try:
            raw = fh.readline(min(cap, limit - total) + 1)
        except OSError as exc:
            raise InputError(source, f"line {n + 1}", f"a file that cannot be read ({exc.strerror})", expected
                             ) from None  # fmt: skip
        if not raw:
            return
        n += 1
        total += len(raw)
        if total > limit:
            raise InputError(source, "", f"a file of more than {limit} bytes", f"{expected} of at most {limit} bytes")
        if max_line is not None and len(raw) > max_line:
            raise InputError(source, f"line {n}", f"a line of more than {max_line} bytes",
                             f"{expected}, lines of at most {max_line} bytes")  # fmt: skip
        if n == 1 and raw.startswith(codecs.BOM_UTF8):
            raw = raw[len(codecs.BOM_UTF8) :]
        try:
            yield raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(source, f"line {n}, byte {exc.start + 1}", "bytes that are not UTF-8 text",
                             f"UTF-8 text ({expected})") from None  # fmt: skip


def read_text(path: str | os.PathLike[str], source: str | None = None) -> str:
    """The UTF-8 text of a regular YAML file of at most :data:`MAX_FILE_BYTES` (see
    :func:`open_regular`); at most one byte past the limit is read.

    Raises:
        InputError: missing, not a regular file, too large, unreadable or not UTF-8.
    """
    source = str(path) if source is None else source
    with open_regular(path, source, "a YAML file", MAX_FILE_BYTES) as fh:
        try:
            data = fh.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise InputError(source, "", f"a file that cannot be read ({exc.strerror})", "a readable file") from None
    if len(data) > MAX_FILE_BYTES:
        raise InputError(source, "", f"a file of more than {MAX_FILE_BYTES} bytes", f"at most {MAX_FILE_BYTES} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(source, f"byte {exc.start}", "bytes that are not UTF-8 text", "a UTF-8 text file") from None


def load_yaml(path: str | os.PathLike[str]) -> tuple[Any, str]:
    """Read a YAML file; returns ``(data, source)`` with ``source`` the file's name for errors.

    Raises:
        InputError: the file is missing, not a regular file, too large, unreadable or not
            valid YAML (with line and column), or breaks a limit of :func:`parse_yaml`.
    """
    source = str(path)
    return parse_yaml(read_text(path, source), source), source


def parse_yaml(text: str | bytes, source: str, *, loader: type | None = None) -> Any:
    """Parse YAML text with the hardened loader (see the module docstring).

    Raises:
        InputError: too large, not UTF-8, a YAML syntax error (with its line and column), an
            anchor or alias, nesting or element counts over the limits, a duplicate key or a
            string that is not valid Unicode.
    """
    if isinstance(text, bytes):
        if len(text) > MAX_FILE_BYTES:
            raise InputError(source, "", f"{len(text)} bytes", f"at most {MAX_FILE_BYTES} bytes")
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(source, f"byte {exc.start}", "bytes that are not UTF-8", "UTF-8 text") from None
    if len(text) > MAX_FILE_BYTES:
        raise InputError(source, "", f"{len(text)} characters", f"at most {MAX_FILE_BYTES} bytes of YAML")
    try:
        size = len(text.encode("utf-8"))
    except UnicodeEncodeError as exc:
        raise InputError(source, f"character {exc.start}", "text that is not valid Unicode (a lone surrogate)",
                         "UTF-8 text") from None  # fmt: skip
    if size > MAX_FILE_BYTES:
        raise InputError(source, "", f"{size} bytes", f"at most {MAX_FILE_BYTES} bytes of YAML")
    ld = (loader or LOADERS[0])(text, source)
    try:
        return ld.get_single_data()
    except InputError:
        raise
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        raise InputError(source, _at(mark), f"a YAML syntax error ({_cut(exc.problem, 120)})", "valid YAML") from None
    except yaml.YAMLError as exc:
        raise InputError(source, "", f"invalid YAML ({_cut(str(exc), 160)})", "valid YAML") from None
    except (ValueError, OverflowError) as exc:  # e.g. an integer of more than 4300 digits
        raise InputError(source, "", f"a value that cannot be read ({_cut(str(exc), 120)})", "valid YAML") from None
    finally:
        ld.dispose()


def _cut(text: Any, limit: int) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _at(mark: Any) -> str:
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "unknown position"


# YAML 1.2's core schema for booleans, integers and floats (PyYAML implements YAML 1.1, which
# also reads `yes`/`on` as true, `010` as 8, `1:30` as 90 and `1_000` as 1000, and `1e9` as a
# string, and `2001-12-14` as a date): anything else is a string, which the field's check then
# refuses by name.
_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_INT = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT = re.compile(
    r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)
_BOOL_TAG, _INT_TAG, _FLOAT_TAG, _TIME_TAG, _MERGE_TAG = (
    f"tag:yaml.org,2002:{t}" for t in ("bool", "int", "float", "timestamp", "merge")
)  # (YAML 1.1's merge key `<<` is not in 1.2's core schema: it is a key like any other, refused)
_MAX_INT_DIGITS = 4000
"""Longest integer read (digits; Python refuses to convert more than 4300)."""
_EXPONENT = re.compile(r"[eE]")


class WrittenFloat(float):
    """A number of a YAML file that a float does not hold: ``1e-400`` reads as 0.0, ``1e999``
    as inf. It is that float (arithmetic, comparisons and ``float()`` give plain floats), and its
    repr is the text as written, so that a message says what the file holds ("duration: found
    1e-400, expected a number > 0", not "found 0.0")."""

    __slots__ = ("text",)
    text: str

    def __new__(cls, value: float, text: str) -> WrittenFloat:
        self = super().__new__(cls, value)
        self.text = text
        return self

    def __repr__(self) -> str:
        return self.text

    __str__ = __repr__

    def __reduce__(self) -> tuple:
        return WrittenFloat, (float(self), self.text)


def as_written(value: float, text: str) -> float:
    """``value`` read from ``text``; a :class:`WrittenFloat` if the float does not hold it (a
    number with a nonzero digit that underflowed to ±0, or a finite one that overflowed to ±inf)."""
    if (value == 0.0 and any(c in "123456789" for c in _EXPONENT.split(text)[0])) or (
        math.isinf(value) and "inf" not in text.lower()
    ):
        return WrittenFloat(value, text)
    return value


for _dumper in (yaml.SafeDumper, getattr(yaml, "CSafeDumper", None)):  # written as the float it is
    if _dumper is not None:
        _dumper.add_representer(WrittenFloat, yaml.SafeDumper.represent_float)


class _Checks:
    """The limits of the module docstring, checked while composing (before any Python object
    is built) and while constructing; mixed into a loader next to a parser."""

    yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers
                if tag not in (_BOOL_TAG, _INT_TAG, _FLOAT_TAG, _TIME_TAG, _MERGE_TAG)]
        for first, resolvers in Resolver.yaml_implicit_resolvers.items()
    }
    source = "YAML"

    def _start_checks(self, source: str) -> None:
        self.source = source
        self._depth = 0
        self._nodes = 0

    def _refuse(self, mark: Any, found: str, expected: str) -> InputError:
        return InputError(self.source, _at(mark), found, expected)

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()  # type: ignore[attr-defined]
        if isinstance(event, AliasEvent) or getattr(event, "anchor", None) is not None:
            what = "an alias (*" if isinstance(event, AliasEvent) else "an anchor (&"
            raise self._refuse(event.start_mark, f"{what}{_cut(event.anchor, 40)})",
                               "plain YAML: anchors (&) and aliases (*) are not accepted")  # fmt: skip
        if getattr(event, "tag", None) is not None:  # `!!bool x`, `!!float ''`: PyYAML's 1.1 constructors
            tag = event.tag.replace("tag:yaml.org,2002:", "!!", 1)
            raise self._refuse(event.start_mark, f"an explicit tag ({_cut(tag, 40)})",
                               "plain YAML: values without tags (!!int, !...) are read by the field")  # fmt: skip
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise self._refuse(event.start_mark, f"more than {MAX_NODES} values", f"at most {MAX_NODES} in a file")
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise self._refuse(event.start_mark, f"lists or mappings nested more than {MAX_DEPTH} deep",
                                   f"at most {MAX_DEPTH} levels of nesting")  # fmt: skip
            return Composer.compose_node(self, parent, index)  # type: ignore[arg-type]
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, MappingNode):
            self.flatten_mapping(node)  # type: ignore[attr-defined]
            first_line: dict[Any, int] = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)  # type: ignore[attr-defined]
                try:
                    seen = first_line.get(key)
                except TypeError:
                    continue  # unhashable: the constructor reports it
                if seen is not None:
                    found = f"the key {show(key, 60)} a second time (first at line {seen})"
                    raise self._refuse(key_node.start_mark, found, "each key once in a mapping")
                first_line[key] = key_node.start_mark.line + 1
        return SafeConstructor.construct_mapping(self, node, deep=deep)  # type: ignore[arg-type]

    def construct_yaml_int(self, node: Any) -> int:
        """YAML 1.2 integers: decimal (leading zeros too: ``010`` is 10), ``0o``, ``0x``."""
        value = self.construct_scalar(node)  # type: ignore[attr-defined]
        if len(value) > _MAX_INT_DIGITS:
            raise self._refuse(node.start_mark, f"an integer of {len(value)} digits",
                               f"at most {_MAX_INT_DIGITS} digits")  # fmt: skip
        if value[:2] in ("0o", "0x"):
            return int(value[2:], 8 if value[1] == "o" else 16)
        return int(value, 10)

    def construct_yaml_float(self, node: Any) -> float:
        """YAML 1.2 floats; one that underflows to 0 or overflows to inf as a :class:`WrittenFloat`."""
        return as_written(SafeConstructor.construct_yaml_float(self, node), node.value)  # type: ignore[arg-type]

    def construct_yaml_str(self, node: Any) -> str:
        value = self.construct_scalar(node)  # type: ignore[attr-defined]
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            raise self._refuse(node.start_mark, f"a string that is not valid Unicode ({show(value, 60)})",
                               "UTF-8 text (no lone surrogates such as \\ud800)") from None  # fmt: skip
        return value


class _PyLoader(_Checks, Composer, Reader, Scanner, Parser, SafeConstructor, Resolver):
    """The hardened loader on PyYAML's pure-Python parser."""

    def __init__(self, text: str, source: str) -> None:
        Reader.__init__(self, text)
        Scanner.__init__(self)
        Parser.__init__(self)
        Composer.__init__(self)
        SafeConstructor.__init__(self)
        Resolver.__init__(self)
        self._start_checks(source)


LOADERS: list[type] = [_PyLoader]
"""The hardened loaders available, fastest first (the C one when PyYAML has libyaml)."""

try:  # libyaml produces the events (about 5x faster); composing and the checks stay ours
    from yaml.cyaml import CParser

    class _CLoader(_Checks, Composer, CParser, SafeConstructor, Resolver):  # type: ignore[misc]
        """The hardened loader on libyaml's parser."""

        def __init__(self, text: str, source: str) -> None:
            CParser.__init__(self, text)
            Composer.__init__(self)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)
            self._start_checks(source)

    LOADERS.insert(0, _CLoader)
except ImportError:  # pragma: no cover - PyYAML without libyaml
    pass

for _loader in LOADERS:
    _loader.add_implicit_resolver(_BOOL_TAG, _BOOL, list("tTfF"))
    _loader.add_implicit_resolver(_INT_TAG, _INT, list("-+0123456789"))
    _loader.add_implicit_resolver(_FLOAT_TAG, _FLOAT, list("-+0123456789."))
    _loader.add_constructor(_INT_TAG, _Checks.construct_yaml_int)
    _loader.add_constructor(_FLOAT_TAG, _Checks.construct_yaml_float)
    _loader.add_constructor("tag:yaml.org,2002:str", _Checks.construct_yaml_str)


# -- strings ------------------------------------------------------------------------------------------
NOT_IN_NAMES: tuple[str, ...] = ("Cc", "Cf", "Zl", "Zp")
"""Unicode categories a name may not hold: control, format (U+202E reverses the text shown,
U+200B is not seen), line and paragraph separators. (Not "unassigned": Python's Unicode tables
lag, and an emoji newer than them would be refused on one Python and read on the next.)"""

BLANK_LETTERS = frozenset("\u115f\u1160\u2800\u3164\uffa0")
"""Letters and symbols that show nothing (the Hangul fillers, the blank Braille pattern): a
name of them, white space and combining marks alone is blank."""
FORMULA_STARTS = ("=", "+", "-", "@")
"""What a name may not begin with: a spreadsheet opening results.csv runs such a cell as a
formula (``=HYPERLINK(…)``)."""


def is_noncharacter(c: str) -> bool:
    """U+FDD0–U+FDEF and the last two code points of every plane (U+FFFE, U+FFFF, …), which
    Unicode keeps out of interchange for ever."""
    cp = ord(c)
    return 0xFDD0 <= cp <= 0xFDEF or cp & 0xFFFE == 0xFFFE


def is_blank(text: str) -> bool:
    """Nothing visible: only white space, combining marks and :data:`BLANK_LETTERS`."""
    return all(c.isspace() or c in BLANK_LETTERS or unicodedata.category(c) in ("Mn", "Me", "Mc") for c in text)


def plain_int(text: str) -> int:
    """An integer written as text (a flag's value, argparse ``type=``; a CSV cell): Python's
    ``int`` without its underscores (``--users 1_0`` was 10; YAML 1.2 numbers have none) and
    with ASCII digits only (``int`` reads ``١٢``, Arabic-Indic digits, as 12).

    Raises:
        ValueError: not an integer, or one with an underscore or a non-ASCII character.
    """
    if "_" in text or not text.isascii():
        raise ValueError(text)
    return int(text)


def plain_float(text: str) -> float:
    """A number written as text (a flag's value, a trace's or results.csv's cell): Python's
    ``float`` without underscores, in ASCII (as :func:`plain_int`); one the float does not
    hold (``1e-400``) keeps its text for messages (:func:`as_written`).

    Raises:
        ValueError: not a number, or one with an underscore or a non-ASCII character.
    """
    if "_" in text or not text.isascii():
        raise ValueError(text)
    return as_written(float(text), text.strip())


plain_int.__name__, plain_float.__name__ = "int", "float"  # argparse's message: "invalid int value: '1_0'"


def check_string(value: Any, source: str, field: str, *, max_chars: int = MAX_STRING_CHARS, name: bool = False) -> str:
    """A string that is valid Unicode and at most ``max_chars`` long; with ``name`` also one
    line without control characters (names are shown in the terminal and the browser)."""
    if not isinstance(value, str):
        raise InputError(source, field, show(value), "a string")
    value = str.__str__(value)  # the characters themselves (a str subclass, e.g. numpy's, may show others)
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise InputError(source, field, show(value), "UTF-8 text (no lone surrogates such as \\ud800)") from None
    if len(value) > max_chars:
        raise InputError(source, field, f"a string of {len(value)} characters", f"at most {max_chars} characters")
    if name:
        bad = next((c for c in value if unicodedata.category(c) in NOT_IN_NAMES or is_noncharacter(c)), None)
        if bad is not None:
            kind = "noncharacter" if is_noncharacter(bad) else "control or format character"
            found = f"{ascii(value)[:120]} ({kind} U+{ord(bad):04X})"
            raise InputError(source, field, found, "one line of visible text (no control, bidirectional or zero-width "
                             "characters)")  # fmt: skip
    elif "\x00" in value:
        raise InputError(source, field, show(value), "text without NUL characters")
    return value


def _key_text(key: Any) -> str:
    """A mapping key as YAML spells its value (``null`` for ``null:`` and ``~:``, ``true``), not as
    Python's ``None``; a long one cut at 60."""
    if key is None or isinstance(key, bool):
        return "null" if key is None else str(key).lower()
    return key[:60] if isinstance(key, str) else show(key, 60)


class Fields:
    """A strict view of one YAML mapping.

    Args:
        data: the mapping read from the file.
        source: the file name, for messages.
        prefix: dotted location of this mapping inside the file ("" at the top).
    """

    def __init__(self, data: Any, source: str, prefix: str = "") -> None:
        self.source = source
        self.prefix = prefix
        if not isinstance(data, dict):
            raise InputError(source, prefix or "(top level)", show(data), "a mapping of keys to values")
        self.data: dict[str, Any] = data
        self._used: set[str] = set()

    # -- locating ----------------------------------------------------------------------
    def where(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, found: Any, expected: str) -> InputError:
        return InputError(self.source, self.where(key), show(found), expected)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        """The raw value of ``key``; missing without a default is an error."""
        self._used.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise InputError(self.source, self.where(key), "nothing (missing key)", "this key to be present")
            return default
        return self.data[key]

    def only(self, *keys: str) -> None:
        """Reject, before reading anything, a key outside ``keys`` (so a typo is reported as
        itself rather than as the key it was meant to be, missing)."""
        for key in self.data:
            if not isinstance(key, str) or key not in keys:
                raise InputError(self.source, self.where(_key_text(key)), "an unknown key",
                                 "one of: " + ", ".join(keys))  # fmt: skip

    def done(self) -> None:
        """Reject keys that were never read."""
        unknown = sorted(_key_text(k) for k in self.data if k not in self._used)
        if unknown:
            known = ", ".join(sorted(self._used)) or "no keys"
            raise InputError(self.source, self.where(unknown[0]), "an unknown key", f"one of: {known}")

    # -- typed getters -------------------------------------------------------------------
    def number(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
        integer: bool = False,
        within: Bound | str | None = None,
    ) -> float:
        """A finite number; ``within`` a :class:`Bound` (or the name of one in :data:`BOUNDS`)."""
        value = self.raw(key, default)
        return check_number(value, self.source, self.where(key), minimum=minimum, maximum=maximum,
                            positive=positive, integer=integer, within=within)  # fmt: skip

    def integer(self, key: str, default: Any = _MISSING, *, minimum: int | None = None, maximum: int | None = None,
                within: Bound | str | None = None) -> int:  # fmt: skip
        """An integer written as one (a count, a seed, a version): see :func:`check_integer`."""
        value = self.raw(key, default)
        return check_integer(value, self.source, self.where(key), minimum=minimum, maximum=maximum, within=within)

    def vector(self, key: str, n: int = 2, default: Any = _MISSING, *, within: Bound | str | None = None
               ) -> tuple[float, ...]:  # fmt: skip
        value = self.raw(key, default)
        return check_vector(value, self.source, self.where(key), n, within=within)

    def string(self, key: str, default: Any = _MISSING, *, choices: Sequence[str] | None = None) -> str:
        value = check_string(self.raw(key, default), self.source, self.where(key))
        if choices is not None and value not in choices:
            raise self.error(key, value, "one of: " + ", ".join(choices))
        return value

    def name(self, key: str = "name", default: Any = _MISSING, *, blank: str | None = None,
             in_results: bool = False) -> str:  # fmt: skip
        """A display name: one line of at most :data:`MAX_NAME_CHARS` without control characters;
        with ``blank`` (what the error says was expected) also not only white space or marks;
        ``in_results`` (a path's or a condition's name: a column of results.csv) also not
        beginning with one of :data:`FORMULA_STARTS`."""
        written = self.has(key)
        value = check_string(self.raw(key, default), self.source, self.where(key), max_chars=MAX_NAME_CHARS, name=True)
        if blank is not None and is_blank(value):
            raise self.error(key, value, blank)
        if in_results and value.lstrip().startswith(FORMULA_STARTS):
            taken = "" if written else " (taken from the file's name, as it has no `name:`: give it one)"
            raise InputError(self.source, self.where(key), show(value) + taken, "a name that does not begin with "
                             + ", ".join(FORMULA_STARTS) + " (a spreadsheet opening results.csv would run it as a "
                             "formula)")  # fmt: skip
        return value

    def file(self, key: str) -> Path:
        """A file named by ``key``, relative to this file's folder, that exists and is a
        regular file; errors name this file and field."""
        written = self.string(key)
        return check_file(resolve(written, self.source), self.source, self.where(key), shown=written)

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, value, "true or false")
        return value

    def sub(self, key: str, default: Any = _MISSING) -> Fields:
        value = self.raw(key, default)
        return Fields(value, self.source, self.where(key))

    def items(self, key: str, default: Any = _MISSING, *, most: int | None = None) -> list[Fields]:
        """A list of mappings, each as its own reader; at most ``most`` of them."""
        value = self.raw(key, default)
        if not isinstance(value, list):
            raise self.error(key, value, "a list")
        if most is not None and len(value) > most:
            raise InputError(self.source, self.where(key), f"a list of {len(value)} items", f"at most {most} items")
        return [Fields(item, self.source, f"{self.where(key)}[{i}]") for i, item in enumerate(value)]

    def version(self, supported: int = 1) -> None:
        self.integer("version", minimum=supported, maximum=supported)


def check_number(
    value: Any,
    source: str,
    field: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    positive: bool = False,
    integer: bool = False,
    within: Bound | str | None = None,
) -> float:
    """Validate one number (bools are not numbers here); returns it as float. Any real number
    is one: numpy's scalars (``float32``, ``int64``) too, as the Python API is handed them.

    Args:
        within: a :class:`Bound` (or the name of one in :data:`BOUNDS`) the number must lie in.
    """
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(source, field, show(value), kind)
    try:
        x = float(value)
    except OverflowError:  # an int beyond the float range
        x = math.inf if value > 0 else -math.inf
    if not math.isfinite(x):
        raise InputError(source, field, show(value, 40), f"a finite {kind.split(' ', 1)[1]}")
    if integer and x != int(x):
        raise InputError(source, field, show(value), kind)
    _check_range(x, value, source, field, kind, within, minimum, maximum, positive)
    return x


def _check_range(x: float, value: Any, source: str, field: str, kind: str, within: Bound | str | None,
                 minimum: float | None, maximum: float | None, positive: bool = False) -> None:  # fmt: skip
    """``x`` (the number ``value`` as read) within ``within``, then > 0 if ``positive``, then
    ``minimum`` and ``maximum`` (ints compared and shown exactly), or :class:`InputError`
    naming the side it breaks."""
    if isinstance(within, str):
        within = bound(within)
    if within is not None and not within.contains(x):
        raise InputError(source, field, show(value), f"{kind} {within.broken(x)}")
    if positive and x <= 0.0:
        raise InputError(source, field, show(value), f"{kind} > 0")
    for limit, broken, side in ((minimum, minimum is not None and x < minimum, ">="),
                                (maximum, maximum is not None and x > maximum, "<=")):  # fmt: skip
        if broken:
            shown = str(limit) if isinstance(limit, int) else f"{limit:g}"
            raise InputError(source, field, show(value), f"{kind} {side} {shown}")


def check_integer(value: Any, source: str, field: str, *, minimum: int | None = None, maximum: int | None = None,
                  within: Bound | str | None = None) -> int:  # fmt: skip
    """Validate an integer field (a count, a seed, a version): an int as written, compared and
    returned exactly. ``7.0`` and ``1e3`` are refused, not converted (``1e-400`` would read as 0),
    and a seed beyond 2**53 stays itself (through a float, 2**53 + 1 was 2**53: another seed).
    Law parameters that take whole numbers are numbers (:func:`check_number` with ``integer``).
    numpy's integer scalars (``int64``) are integers; the result is a Python ``int``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(source, field, show(value), "an integer (digits, no point or exponent)")
    value = int(value)
    _check_range(value, value, source, field, "an integer", within, minimum, maximum)
    return value


def check_vector(value: Any, source: str, field: str, n: int = 2, *, within: Bound | str | None = None
                 ) -> tuple[float, ...]:  # fmt: skip
    """Validate a list of ``n`` finite numbers, each ``within`` a range if given."""
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise InputError(source, field, show(value), f"a list of {n} numbers")
    return tuple(check_number(v, source, f"{field}[{i}]", within=within) for i, v in enumerate(value))


def check_params(
    params: Any,
    source: str,
    field: str,
    spec: dict[str, Callable[[Any, str], Any]],
) -> dict[str, Any]:
    """Validate a free-form ``params`` mapping against ``{name: checker(value, field)}``."""
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise InputError(source, field, show(params), "a mapping of parameter names to values")
    out: dict[str, Any] = {}
    for key, value in params.items():
        if key not in spec:
            raise InputError(source, f"{field}.{show(key, 60) if not isinstance(key, str) else key[:60]}",
                             "an unknown parameter", "one of: " + (", ".join(spec) or "none"))  # fmt: skip
        out[key] = spec[key](value, f"{field}.{key}")
    return out


def resolve(relative: str, source: str) -> Path:
    """A path written inside ``source``, taken relative to that file's folder."""
    p = Path(relative)
    return p if p.is_absolute() else Path(source).resolve().parent / p
