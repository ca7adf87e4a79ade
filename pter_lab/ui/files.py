"""The folders the browser may touch: listing, safe names, writing without overwriting.

The browser never names a file system path. It picks a *file name* out of a listing of one
configured folder (only regular ``*.yaml`` files directly inside it, symlinks that lead
outside excluded), and a name it types is sanitised into ``[A-Za-z0-9_-]`` before ``.yaml``
is appended. Files are created exclusively: an existing file is never overwritten, a free
name is found by adding ``_2``, ``_3``, ...
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from pter_lab.errors import InputError
from pter_lab.ui.guard import clean_text, is_clean

MAX_UPLOAD_BYTES = 64 * 1024
"""Largest path file the browser may upload."""
MAX_NAME = 60
"""Longest file stem written (characters)."""
DEFAULT_RECORDING_NAME = "live drag"
"""A recording's name when none (or none the files take) was typed."""
DEFAULT_PATH_NAME = "drawn path"
"""A drawn path's name when none was typed (and a draft's at shutdown when the typed one is refused)."""


def sanitize_name(name: str, default: str = "untitled") -> str:
    """A safe file stem: letters, digits, ``_`` and ``-`` only (others become ``_``), no
    leading dot or dash, at most :data:`MAX_NAME` characters; ``default`` when nothing is left."""
    stem = name.strip()
    for ext in (".yaml", ".yml"):
        if stem.lower().endswith(ext):
            stem = stem[: -len(ext)]
    stem = re.sub(r"[^A-Za-z0-9_-]+", "_", stem)
    stem = stem.strip("_-.")
    stem = stem[:MAX_NAME].rstrip("_-")
    return stem or default


def list_yaml(folder: Path) -> list[str]:
    """File names of the regular ``*.yaml`` files directly inside ``folder`` (sorted); a name
    that is not valid UTF-8 (a lone surrogate once decoded) is left out: no browser could be
    sent it."""
    try:
        root = folder.resolve(strict=True)
    except OSError:
        return []
    out = []
    for p in folder.glob("*.yaml"):
        try:
            if is_clean(p.name) and p.is_file() and p.resolve().parent == root:
                out.append(p.name)
        except OSError:
            continue
    return sorted(out)


def resolve_in(folder: Path, file_name: str) -> Path:
    """The file ``file_name`` of ``folder``, only if it is one of :func:`list_yaml`'s.

    Raises:
        InputError: anything else (another folder, a missing file, a symlink leading out).
    """
    if file_name not in list_yaml(folder):
        raise InputError("browser", "file", clean_text(repr(file_name), 80), f"one of the *.yaml files in {folder}")
    return folder.resolve() / file_name


def write_new(folder: Path, stem: str, text: str) -> Path:
    """Create ``folder/stem.yaml`` (or ``stem_2.yaml``, ... if taken) exclusively; returns it.
    A write that fails removes the file it created.

    Raises:
        OSError: the folder cannot be created or written.
    """
    folder.mkdir(parents=True, exist_ok=True)
    stem = sanitize_name(stem)
    for i in range(1, 1000):
        name = f"{stem}.yaml" if i == 1 else f"{stem}_{i}.yaml"
        target = folder / name
        try:
            fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            continue
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
        except BaseException:  # (a full disk): no half-written file is left, only the one just created
            target.unlink(missing_ok=True)
            raise
        return target
    raise FileExistsError(f"no free name for {stem}.yaml in {folder}")


def relative_to_file(target: Path, file_in: Path) -> str:
    """``target`` written relative to the folder of ``file_in`` (as scenario files do)."""
    return Path(os.path.relpath(target.resolve(), file_in.resolve().parent)).as_posix()
