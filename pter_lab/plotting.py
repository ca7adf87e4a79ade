"""matplotlib for pter-lab's figures (the ``plot`` extra), set up once."""

from __future__ import annotations

from typing import Any


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (no display needed) with math text off.

    Titles and labels carry names the user wrote (a scenario's, a study's, a condition's): they
    are shown literally. With math text on, ``$\\\\frac{ $`` in a name crashed the figure (after
    a whole study had run) and ``$\\\\alpha$`` drew a Greek letter. pter-lab's own labels use
    Unicode (Δ, ², ⁻ᵀ), not math text.

    Raises:
        ImportError: matplotlib is not installed.
    """
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["text.parse_math"] = False
    import matplotlib.pyplot as plt

    return plt
