"""The one error type for bad user input.

Every problem with a file a user wrote (device, path, scenario) or a value typed on the
command line or in the browser is raised as :class:`InputError`. The command line turns it
into one line on stderr and exit code 2; the browser lab shows it as a notification.
"""

from __future__ import annotations

import reprlib
import unicodedata

MAX_SHOWN = 300
"""Longest ``found`` text in a message (characters); longer ones are cut."""


def _bounded(found: object) -> str:
    text = found if isinstance(found, str) else reprlib.repr(found)
    return text if len(text) <= MAX_SHOWN else text[: MAX_SHOWN - 3] + "..."


HIDDEN_CATEGORIES = ("Cc", "Cf", "Zl", "Zp", "Cs")
"""Unicode categories of characters that are not shown as themselves (a message escapes them,
``report.md`` replaces them): controls (a terminal obeys ESC sequences and
carriage returns), format characters (U+202E reverses the text shown, U+200B is not seen), line
separators, and lone surrogates."""


def printable(text: str) -> str:
    """``text`` with every character of :data:`HIDDEN_CATEGORIES` written as its escape (``\\x1b``,
    ``\\n``, ``\\u202e``): a message is one line that reads as what the file holds."""
    if text.isprintable():
        return text
    return "".join(repr(c)[1:-1] if unicodedata.category(c) in HIDDEN_CATEGORIES else c for c in text)


class InputError(ValueError):
    """Bad user input, located precisely.

    Attributes:
        source: the file (or ``"command line"``, ``"browser"``) the value came from.
        field: dotted location of the value inside the source, e.g. ``hand.targets[2].t``.
        found: what was found (formatted for display, at most :data:`MAX_SHOWN` characters).
        expected: what was expected instead.
    """

    def __init__(self, source: str, field: str, found: object, expected: str) -> None:
        self.source = str(source)
        self.field = field
        self.found = _bounded(found)
        self.expected = expected
        super().__init__(self.message())

    def message(self) -> str:
        """``source: field: found …, expected …`` as one printable line (file names and keys are
        the user's text: control and format characters in them are shown escaped)."""
        return printable(f"{self.source}: {self.reason()}")

    def reason(self) -> str:
        """The message without its source: ``field: found …, expected …``."""
        where = f"{self.field}: " if self.field else ""
        return f"{where}found {self.found}, expected {self.expected}"

