"""Files a command writes: checked before the work, written beside, renamed when complete.

One rule for every output (``run``/``compare``'s ``--json``/``--trace``/``--plot``, a study's
results, ``study export``'s scenario, ``capability``'s figure): the target is a new file or an
existing regular file — not a folder, a device, a FIFO or a socket (renaming onto ``/dev/null``
would replace it) — and never one of the command's inputs (the scenario, the path and device
files it names, a study's results file). What is written goes to a temporary file beside the
target first and is renamed onto it only when complete, so an interrupted, failed or refused
write leaves an existing file as it was. An existing file keeps its permissions, as a plain
``open(..., "w")`` would, and one that ``open`` could not write (read-only) is refused; a new
one gets what ``open`` would give it.
"""

from __future__ import annotations

import os
import signal
import stat
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

from pter_lab.errors import InputError


def entry_kind(p: str | Path) -> str:
    """"file", "nothing" (no entry, or a link to nothing), "a folder", "a special file" (a device,
    FIFO or socket) or "unreadable (why)"."""
    try:
        st = os.stat(p)
    except FileNotFoundError:
        return "nothing"
    except (OSError, ValueError) as exc:  # ValueError: a name with a NUL character
        return f"unreadable ({getattr(exc, 'strerror', None) or exc})"
    if stat.S_ISREG(st.st_mode):
        return "file"
    return "a folder" if stat.S_ISDIR(st.st_mode) else "a special file"


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether ``a`` and ``b`` name one file: the same absolute or resolved path (existing or
    not), or, both existing, the same inode (a hard link, another spelling)."""
    try:
        if os.path.abspath(a) == os.path.abspath(b) or os.path.realpath(a) == os.path.realpath(b):
            return True
        return os.path.samefile(a, b)
    except (OSError, ValueError):  # a missing file; a name with a NUL character
        return False


def check_target(flag: str, file: str | Path, inputs: Mapping[str, str] = {}) -> os.stat_result | None:  # noqa: B006
    """Check that ``file`` (given by ``flag``) may be written; returns its stat if it exists.

    Args:
        inputs: input file → what it is ("an input of the run", "the results file r.csv"):
            ``file`` may not be one of them.

    Raises:
        InputError: a folder, a special file, an unreadable entry, an input, an existing file
            ``open(..., "w")`` could not write (read-only), or a file in a folder that does not
            exist.
    """
    shown = repr(str(file))
    kind = entry_kind(file)
    if kind == "a folder":
        raise InputError("command line", flag, f"{shown} (a folder)", "a file name, not a folder")
    if kind == "a special file":
        raise InputError("command line", flag, f"{shown} (not a regular file)",
                         "a regular file (not a device, FIFO or socket)")  # fmt: skip
    if kind not in ("file", "nothing"):
        raise InputError("command line", flag, f"{shown} ({kind})", "a file that can be written")
    for i, what in inputs.items():
        if same_file(i, file):
            raise InputError("command line", flag, shown, f"a file other than {what}")
    if kind == "file" and not os.access(file, os.W_OK):
        raise InputError("command line", flag, f"{shown} (read-only)", "a file that can be written")
    folder = Path(file).parent
    if not folder.is_dir():
        raise InputError("command line", flag, f"{shown} (no folder {str(folder)!r})", "a file in an existing folder")
    return os.stat(file) if kind == "file" else None


def _plain_mode() -> int:
    """The permissions ``open(..., "w")`` gives a new file (0o666 less the umask)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


class Outputs:
    """The files a command writes, checked and reserved before the work starts.

    :meth:`reserve` checks a target (:func:`check_target`) and creates its temporary file
    beside it (so an unwritable folder is found at once); the command writes the temporary
    files (:meth:`write`), may check them, then :meth:`commit` renames them all onto their
    names with SIGINT/SIGTERM held off meanwhile; :meth:`discard` (also on leaving a ``with``
    block uncommitted) removes them, leaving existing files alone.

    Args:
        inputs: the command's input files, as file names ("an input of the run" each) or as a
            mapping file → what it is; no output may be one of them.
    """

    def __init__(self, inputs: Mapping[str, str] | tuple[str, ...] | list[str] = ()) -> None:
        self.inputs = dict(inputs) if isinstance(inputs, Mapping) else {str(i): "an input of the run" for i in inputs}
        self.items: dict[str, tuple[str, Path, Path]] = {}
        """key → (flag, file asked for, temporary file)."""
        self.modes: dict[str, int] = {}
        """key → the permissions its file gets when renamed into place."""
        self.committed = False

    def reserve(self, flag: str, file: str | Path | None, key: str | None = None) -> Path | None:
        """Check ``file`` for ``flag`` and create its temporary file; returns it (None without a
        file). The temporary file ends in the target's suffix (a plot's format stays readable).
        ``key`` (default: ``flag``) names the output in :meth:`write`, for a flag with several."""
        if file is None:
            return None
        target = Path(file)
        taken = {str(t): f"the one {f} writes" for f, t, _ in self.items.values()}
        old = check_target(flag, target, {**self.inputs, **taken})  # as typed: /dev/stdout on a pipe is named so
        if target.is_symlink():  # written through, as a plain overwrite would: the link stays a link
            target = Path(os.path.realpath(target))
            old = check_target(flag, target, {**self.inputs, **taken})  # (a link into no folder is named so)
        try:
            fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".part" + target.suffix)
        except OSError as exc:
            raise InputError("command line", flag, repr(str(target)), f"a writable file ({exc.strerror})") from None
        os.close(fd)
        key = flag if key is None else key
        self.items[key] = (flag, target, Path(tmp))
        self.modes[key] = stat.S_IMODE(old.st_mode) if old is not None else _plain_mode()
        return Path(tmp)

    def write(self, key: str, writer: Callable[[Path], object]) -> None:
        """Call ``writer(temporary_file)`` for output ``key``; an OSError becomes an
        :class:`InputError` for its flag."""
        flag, target, tmp = self.items[key]
        try:
            writer(tmp)
        except OSError as exc:
            raise InputError("command line", flag, repr(str(target)), f"a writable file ({exc.strerror})") from None

    def release(self, key: str) -> None:
        """Give up output ``key`` (nothing was written for it): its temporary file goes, and an
        existing file of that name stays as it was."""
        _, _, tmp = self.items.pop(key)
        self.modes.pop(key, None)
        tmp.unlink(missing_ok=True)

    def commit(self) -> None:
        """Rename every temporary file onto its name, with SIGINT and SIGTERM held off."""
        held = {signal.SIGINT, signal.SIGTERM}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, held) if hasattr(signal, "pthread_sigmask") else None
        try:
            for key, (flag, target, tmp) in self.items.items():
                try:
                    os.chmod(tmp, self.modes[key])  # now: the writer wrote its temporary file as its own
                    os.replace(tmp, target)
                except OSError as exc:
                    raise InputError("command line", flag, repr(str(target)),
                                     f"a writable file ({exc.strerror})") from None  # fmt: skip
            self.committed = True
        finally:
            if old is not None:
                signal.pthread_sigmask(signal.SIG_SETMASK, old)

    def discard(self) -> None:
        """Remove the temporary files not yet renamed."""
        for _, _, tmp in self.items.values():
            try:
                tmp.unlink()
            except FileNotFoundError:
                pass

    def __enter__(self) -> Outputs:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        if not self.committed:
            self.discard()
