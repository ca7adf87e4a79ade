"""Strict reading of the YAML files (device, path, scenario).

Files are read with ``yaml.safe_load`` and walked with a :class:`Fields` reader that knows
the file and the dotted field it is at, so every error names the file, the field, the value
found and what was expected. Each reader must be closed with :meth:`Fields.done`, which
rejects any key nobody asked for: a typo never passes silently.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import yaml

from pter_lab.errors import InputError

_MISSING = object()


def load_yaml(path: str | Path) -> tuple[Any, str]:
    """Read a YAML file; returns ``(data, source)`` with ``source`` the file's name for errors.

    Raises:
        InputError: the file is missing, unreadable or not valid YAML (with line and column).
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(source, "", "no such file", "an existing YAML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(source, "", f"an unreadable file ({exc})", "a UTF-8 YAML file") from None
    return parse_yaml(text, source), source


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML text, turning a syntax error into an :class:`InputError` with its position."""
    try:
        return yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "unknown position"
        raise InputError(source, where, f"a YAML syntax error ({exc.problem})", "valid YAML") from None
    except yaml.YAMLError as exc:
        raise InputError(source, "", f"invalid YAML ({exc})", "valid YAML") from None


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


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
            raise InputError(source, prefix or "(top level)", _show(data), "a mapping of keys to values")
        self.data: dict[str, Any] = data
        self._used: set[str] = set()

    # -- locating ----------------------------------------------------------------------
    def where(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, found: Any, expected: str) -> InputError:
        return InputError(self.source, self.where(key), _show(found), expected)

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
        for key in map(str, self.data):
            if key not in keys:
                raise InputError(self.source, self.where(key), "an unknown key", "one of: " + ", ".join(keys))

    def done(self) -> None:
        """Reject keys that were never read."""
        unknown = sorted(set(map(str, self.data)) - self._used)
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
    ) -> float:
        value = self.raw(key, default)
        return check_number(
            value, self.source, self.where(key), minimum=minimum, maximum=maximum, positive=positive, integer=integer
        )

    def vector(self, key: str, n: int = 2, default: Any = _MISSING) -> tuple[float, ...]:
        value = self.raw(key, default)
        return check_vector(value, self.source, self.where(key), n)

    def string(self, key: str, default: Any = _MISSING, *, choices: Sequence[str] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, value, "a string")
        if choices is not None and value not in choices:
            raise self.error(key, value, "one of: " + ", ".join(choices))
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, value, "true or false")
        return value

    def sub(self, key: str, default: Any = _MISSING) -> Fields:
        value = self.raw(key, default)
        return Fields(value, self.source, self.where(key))

    def items(self, key: str, default: Any = _MISSING) -> list[Fields]:
        """A list of mappings, each as its own reader."""
        value = self.raw(key, default)
        if not isinstance(value, list):
            raise self.error(key, value, "a list")
        return [Fields(item, self.source, f"{self.where(key)}[{i}]") for i, item in enumerate(value)]

    def version(self, supported: int = 1) -> None:
        self.number("version", minimum=supported, maximum=supported, integer=True)


def check_number(
    value: Any,
    source: str,
    field: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    positive: bool = False,
    integer: bool = False,
) -> float:
    """Validate one number (bools are not numbers here); returns it as float."""
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(source, field, _show(value), kind)
    if integer and float(value) != int(value):
        raise InputError(source, field, _show(value), kind)
    x = float(value)
    if not math.isfinite(x):
        raise InputError(source, field, _show(value), f"a finite {kind[2:] if kind.startswith('a ') else kind}")
    if positive and x <= 0.0:
        raise InputError(source, field, _show(value), f"{kind} > 0")
    if minimum is not None and x < minimum:
        raise InputError(source, field, _show(value), f"{kind} >= {minimum:g}")
    if maximum is not None and x > maximum:
        raise InputError(source, field, _show(value), f"{kind} <= {maximum:g}")
    return x


def check_vector(value: Any, source: str, field: str, n: int = 2) -> tuple[float, ...]:
    """Validate a list of ``n`` finite numbers."""
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise InputError(source, field, _show(value), f"a list of {n} numbers")
    return tuple(check_number(v, source, f"{field}[{i}]") for i, v in enumerate(value))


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
        raise InputError(source, field, _show(params), "a mapping of parameter names to values")
    out: dict[str, Any] = {}
    for key, value in params.items():
        if key not in spec:
            raise InputError(source, f"{field}.{key}", "an unknown parameter", "one of: " + (", ".join(spec) or "none"))
        out[key] = spec[key](value, f"{field}.{key}")
    return out


def resolve(relative: str, source: str) -> Path:
    """A path written inside ``source``, taken relative to that file's folder."""
    p = Path(relative)
    return p if p.is_absolute() else Path(source).resolve().parent / p
