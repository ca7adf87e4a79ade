"""Torque translators: desired 2-D joint torque → four capacity commands (docs/laws.md).

``TRANSLATORS`` maps the command-line names to stateless instances:

- ``cone``: the paper's torque translation algorithm (exact; at most two actuators inside
  the achievable set when possible, the nearest achievable torque outside it);
- ``geometric``: Charles' geometric-region method (Eq. 16), reporting ``region_found``;
- ``naive``: pseudo-inverse and clip, a baseline.
"""

from __future__ import annotations

from pter_lab.control.translators.base import Translation, Translator
from pter_lab.control.translators.cone import ConeTranslator
from pter_lab.control.translators.geometric import GeometricTranslator
from pter_lab.control.translators.naive import NaiveTranslator
from pter_lab.errors import InputError

TRANSLATORS: dict[str, Translator] = {
    "cone": ConeTranslator(),
    "geometric": GeometricTranslator(),
    "naive": NaiveTranslator(),
}


def get_translator(name: str, source: str = "Python call", field: str = "translator") -> Translator:
    """The translator called ``name``; raises :class:`InputError` (at ``source: field``) for an
    unknown name."""
    try:
        return TRANSLATORS[name]
    except (KeyError, TypeError):
        raise InputError(source, field, name, "one of: " + ", ".join(TRANSLATORS)) from None


__all__ = [
    "TRANSLATORS",
    "ConeTranslator",
    "GeometricTranslator",
    "NaiveTranslator",
    "Translation",
    "Translator",
    "get_translator",
]
