"""Members with different torque translators in one batch: each translator on its own rows.

A study compares one law under several translators (``impedance`` with ``cone``, ``geometric``
and ``naive``); everything but the translation is the same arithmetic, so one batch of all
their members does the law, the estimator, the physics and the books once, where three
batches would pay the fixed cost of each numpy call three times. Every translator maps each
row to what the scalar translator gives for it, whatever the other rows hold, so translating
the rows of one translator apart is the same, bit for bit, as a batch of those members alone
(``tests/batch/test_batch_mixed.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pter_lab.batch.control.translators.base import BatchTranslation, BatchTranslator


class MixedTranslator:
    """Per-member translators: ``translators[i]`` translates row i.

    Args:
        translators: (N,) batched translators, at least two different ones (one for all:
            use it directly).
    """

    name = None
    """No one name: :meth:`name_of` says each member's."""

    def __init__(self, translators: Sequence[BatchTranslator]) -> None:
        self.names = tuple(t.name for t in translators)
        if len(set(self.names)) < 2:
            raise ValueError("a mixed translator needs at least two different translators")
        by_name = {t.name: t for t in translators}
        self.groups = [
            (by_name[nm], np.flatnonzero(np.array(self.names) == nm)) for nm in dict.fromkeys(self.names)
        ]
        """(translator, member indices) in the order the names first appear."""

    def name_of(self, i: int) -> str:
        return self.names[i]

    def translate(self, tau_desired: np.ndarray, directions: np.ndarray, c_max: np.ndarray) -> BatchTranslation:
        """The fields of :class:`BatchTranslation` for all N rows; ``region_found`` is NaN on the
        rows of a translator that has none (``geometric`` alone has)."""
        tau = np.asarray(tau_desired, dtype=float)
        n = len(self.names)
        d = np.broadcast_to(np.asarray(directions, dtype=float), (n, 4))
        cm = np.broadcast_to(np.asarray(c_max, dtype=float), (n, 4))
        caps, achieved = np.empty((n, 4)), np.empty((n, 2))
        reachable = np.empty(n, dtype=bool)
        region: np.ndarray | None = None
        for tr, rows in self.groups:
            out = tr.translate(tau[rows], d[rows], cm[rows])
            caps[rows], achieved[rows], reachable[rows] = out.capacities, out.tau_achieved, out.reachable
            if out.region_found is not None:
                if region is None:
                    region = np.full(n, np.nan)
                region[rows] = out.region_found
        return BatchTranslation(caps, achieved, reachable, region)


def translator_name_of(translator: object, i: int) -> str | None:
    """Member i's translator name (None: no translator)."""
    if isinstance(translator, MixedTranslator):
        return translator.name_of(i)
    return getattr(translator, "name", None)
