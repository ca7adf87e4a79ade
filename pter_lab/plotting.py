"""matplotlib for pter-lab's figures (the ``plot`` extra), set up once."""

from __future__ import annotations

from typing import Any

from pter_lab.signals import signals_held


def installed() -> bool:
    """Whether matplotlib imports (installed, and not broken): :func:`pyplot` works."""
    try:
        pyplot()
    except ImportError:
        return False
    return True


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (no display needed) with math text off.

    Titles and labels carry names the user wrote (a scenario's, a study's, a condition's): they
    are shown literally. With math text on, ``$\\\\frac{ $`` in a name crashed the figure (after
    a whole study had run) and ``$\\\\alpha$`` drew a Greek letter. pter-lab's own labels use
    Unicode (Δ, ², ⁻ᵀ), not math text.

    The import holds Ctrl-C until it is done (:func:`~pter_lab.signals.signals_held`).

    Raises:
        ImportError: matplotlib is not installed, or does not import.
    """
    with signals_held():
        import matplotlib

        matplotlib.use("Agg")
        matplotlib.rcParams["text.parse_math"] = False
        import matplotlib.backends.backend_agg  # noqa: F401 - its compiled part, else loaded at the first figure
        import matplotlib.pyplot as plt
        import matplotlib.tri  # noqa: F401 - the capability map's

    return plt
