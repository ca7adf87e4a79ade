"""The browser lab (``pter-lab serve``): a viser view and hand on the one simulation loop.

- :mod:`~pter_lab.ui.app`: :class:`Lab` (server, threads, wiring) and :func:`serve`;
- :mod:`~pter_lab.ui.realtime`: the stepping thread that runs the session in real time;
- :mod:`~pter_lab.ui.scene`, :mod:`~pter_lab.ui.draw`: the scene and its geometry;
- :mod:`~pter_lab.ui.hand`: dragging the handle (and the per-browser gizmo), one hand at a time;
- :mod:`~pter_lab.ui.camera`: the planar camera (top-down, pan and zoom, fitted to the workspace);
- :mod:`~pter_lab.ui.keys`: play/pause, step and reset, with the keys space, ``.`` and ``r``;
- :mod:`~pter_lab.ui.panels`, :mod:`~pter_lab.ui.plots`: the control panel and the charts;
- :mod:`~pter_lab.ui.files`: the folders the browser may read and write;
- :mod:`~pter_lab.ui.guard`: the checks every browser message goes through;
- :mod:`~pter_lab.ui.origin`: which pages may connect at all (the lab's own, ``--allow-origin``);
- :mod:`~pter_lab.ui.serve_args`: ``serve``'s host and port, checked before viser starts.

Nothing outside this package imports it (except the command line's ``serve``).
"""

from typing import Any

__all__ = ["Lab", "serve"]


def __getattr__(name: str) -> Any:  # viser loads only when the lab is used (``serve`` checks its args first)
    if name in __all__:
        from pter_lab.ui import app

        return getattr(app, name)
    raise AttributeError(name)
