"""SIGTERM as an exception, so a command stopped by a batch scheduler or `kill` ends as Ctrl-C
does: its own one line, exit 143, what finished kept (a study's chunks) and nothing half-written;
and both signals held back over work that must not be cut half-way."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager


class Terminated(BaseException):
    """SIGTERM, raised in the main thread like KeyboardInterrupt is for SIGINT."""


@contextmanager
def sigterm_raises() -> Iterator[None]:
    """While inside, SIGTERM raises :class:`Terminated` (the previous handler restored after)."""

    def on_term(signum, frame):
        raise Terminated()

    try:
        previous = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextmanager
def signals_held() -> Iterator[None]:
    """While inside, SIGINT and SIGTERM wait; the first that came is delivered (to the handler
    that was in place: KeyboardInterrupt, :class:`Terminated`, …) as the block ends.

    For imports of compiled extensions (matplotlib, numba): a Ctrl-C that lands inside one comes
    out as an ``ImportError`` ("initialization failed"), which read as "not installed" and was
    swallowed. Outside the main thread, signals are left alone."""
    came: list[int] = []

    def hold(signum, frame):
        came.append(signum)

    try:
        previous = signal.signal(signal.SIGINT, hold)
    except ValueError:  # not the main thread
        yield
        return
    previous_term = signal.signal(signal.SIGTERM, hold)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        signal.signal(signal.SIGTERM, previous_term)
        if came:
            signal.raise_signal(came[0])
