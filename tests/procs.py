"""Helpers for tests that run pter-lab in a child process and interrupt it."""

from __future__ import annotations

import signal


def sigint_as_at_a_terminal() -> None:
    """``preexec_fn`` for a child that the test will send SIGINT: the disposition back to the
    default, so Python installs its KeyboardInterrupt handler in the child even when the test
    runner itself was started with SIGINT ignored (a background job of a shell script, where
    every child inherits the ignore and a Ctrl-C test could not pass)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def own_group_sigint_default() -> None:
    """``preexec_fn``: the child leads its own process group (so the test can signal the group,
    as a terminal's Ctrl-C does) and has SIGINT at its default (as above)."""
    import os

    os.setpgrp()
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def interrupt_study(cmd: list[str], out, chunks: int, *, group: bool = False, timeout: float = 90.0,
                    signum: int = signal.SIGINT):
    """Start ``pter-lab study`` (``cmd``), wait until ``out/chunks`` holds ``chunks`` files, send
    ``signum`` (to its whole process group with ``group``: its workers too), and return
    ``(process, stderr)`` once it has ended (killed, and the test failed, if it does not)."""
    import os
    import subprocess
    import time
    from pathlib import Path

    pre = own_group_sigint_default if group else sigint_as_at_a_terminal
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=pre)
    try:
        deadline = time.monotonic() + 120
        while len(list((Path(out) / "chunks").glob("*.json"))) < chunks and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, "the study finished before the interrupt"
        if group:
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
        _, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            if group:
                os.killpg(proc.pid, signal.SIGKILL)
            else:
                proc.kill()
            proc.wait()
    return proc, err
