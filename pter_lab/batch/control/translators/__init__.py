"""Batched torque translators, keyed by the names of ``pter_lab.control.translators.TRANSLATORS``.

Each maps (N, 2) desired torques, (N, 4) slip directions and (N, 4) capacity limits to a
:class:`BatchTranslation`; member i gets what the scalar translator of the same name gives
for row i.
"""

from __future__ import annotations

from collections.abc import Sequence

from pter_lab.batch.control.translators.base import BatchTranslation, BatchTranslator
from pter_lab.batch.control.translators.cone import BatchConeTranslator
from pter_lab.batch.control.translators.geometric import BatchGeometricTranslator
from pter_lab.batch.control.translators.mixed import MixedTranslator, translator_name_of
from pter_lab.batch.control.translators.naive import BatchNaiveTranslator
from pter_lab.control.translators import get_translator

BATCH_TRANSLATORS: dict[str, BatchTranslator] = {
    t.name: t for t in (BatchConeTranslator(), BatchGeometricTranslator(), BatchNaiveTranslator())
}


def get_batch_translator(name: str) -> BatchTranslator:
    """The batched translator called ``name``; an unknown name raises the scalar registry's
    :class:`pter_lab.errors.InputError`."""
    get_translator(name)  # the scalar registry decides which names exist
    return BATCH_TRANSLATORS[name]


def batch_translator_for(names: Sequence[str]) -> BatchTranslator | MixedTranslator:
    """The translator of N members named ``names`` (N,): the batched translator itself when
    they all name one, else a :class:`MixedTranslator` of theirs."""
    trs = [get_batch_translator(nm) for nm in names]
    return trs[0] if len(set(names)) == 1 else MixedTranslator(trs)


__all__ = [
    "BATCH_TRANSLATORS",
    "BatchConeTranslator",
    "BatchGeometricTranslator",
    "BatchNaiveTranslator",
    "BatchTranslation",
    "BatchTranslator",
    "MixedTranslator",
    "batch_translator_for",
    "get_batch_translator",
    "translator_name_of",
]
