"""Where the bundled example folders (``paths/``, ``scenarios/``, ``studies/``) are.

In a source checkout they sit next to the package. An installed wheel carries copies under
``<sys.prefix>/share/pter-lab/`` in the same layout, so the files' relative references (a
scenario's ``path: ../paths/base_arc.yaml``) hold there too.
"""

from __future__ import annotations

import sys
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parent.parent
"""The folder holding the package: a source checkout's root (site-packages when installed)."""
SHARE = Path(sys.prefix) / "share" / "pter-lab"
"""Where a wheel installs the bundled folders."""


def bundled(name: str) -> Path:
    """The folder ``name`` (``"paths"``, ``"scenarios"``, ``"studies"``): the source checkout's;
    else ``./name`` in the folder the command runs in; else the installed copy; else ``./name``
    (which does not exist: the caller says so)."""
    for d in (CHECKOUT / name, Path(name), SHARE / name):
        if d.is_dir():
            return d
    return Path(name)
