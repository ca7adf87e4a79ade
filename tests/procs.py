"""Helpers for tests that run pter-lab in a child process and interrupt it."""

from __future__ import annotations

import signal


def sigint_as_at_a_terminal() -> None:
    """``preexec_fn`` for a child that the test will send SIGINT: the disposition back to the
    default, so Python installs its KeyboardInterrupt handler in the child even when the test
    runner itself was started with SIGINT ignored (a background job of a shell script, where
    every child inherits the ignore and a Ctrl-C test could not pass)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
