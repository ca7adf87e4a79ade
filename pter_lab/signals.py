"""SIGTERM as an exception, so a command stopped by a batch scheduler or `kill` ends as Ctrl-C
does: its own one line, exit 143, what finished kept (a study's chunks) and nothing half-written;
and both signals held back over work that must not be cut half-way."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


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
    swallowed. The handlers are swapped with both signals blocked, so none is lost or leaves a
    handler behind in between. Outside the main thread (where handlers cannot be set), and for
    a signal whose handler was not set from Python, nothing is held."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []

    def hold(signum, frame):
        came.append(signum)

    both = {signal.SIGINT, signal.SIGTERM}
    previous: dict[int, Any] = {}
    with _blocked(both):
        for sig in both:
            if signal.getsignal(sig) is not None:  # (None: set from C, which Python cannot put back)
                previous[sig] = signal.signal(sig, hold)
    try:
        yield
    finally:
        with _blocked(both):  # a signal now waits for its own handler, put back
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        if came:
            signal.raise_signal(came[0])


@contextmanager
def _blocked(signals: set[int]) -> Iterator[None]:
    """``signals`` blocked in this thread while inside (where the platform can block them)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
