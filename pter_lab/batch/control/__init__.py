"""Batched control laws and torque translators: one object steers N sessions.

Keyed by the same names as :data:`pter_lab.control.LAWS` and
:data:`pter_lab.control.translators.TRANSLATORS`; each batched law mirrors its scalar class
(``BatchLaw.scalar``), whose parameter declarations, defaults and limits it uses. The laws in
:data:`VECTORISED` are written on arrays; any other registered law runs as N scalar laws in a
loop (:class:`pter_lab.batch.control.loop.BatchScalarLoop`), exact but not fast. Member i
of a batch gets what the scalar law gives for the same observation sequence, to round-off.

Interface (N the batch size; arrays have the batch axis first)::

    law = make_batch_law("impedance", device, path, {"stiffness": k_array}, "cone", dt, n)
    out = law.control(t, theta, omega, force)   # sensed (N, 2) angles, velocities, forces
    out.capacities      # (N, 4) commands (N·m)
    out.tau_desired     # (N, 2) or None;  out.tau_achieved (N, 2) or None
    out.reachable       # (N,) bool or None
    out.motor_torque    # (N, 2) for ``active``, else None (zero)
    out.extra           # {name: (N,) float}: ``fit_residual`` (damping), ``region_found`` (geometric)
    law.reset(mask)     # forget the path hint of the members where mask (N,) is True (None: all)

``device`` is one ``Device``, N of them or a ``pter_lab.batch.device.BatchDevice``; ``path``
is one scalar path, N of them (None for members without one) or None; each parameter a
number or (N,) numbers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from pter_lab.batch.control.base import BatchControlOutput, BatchLaw
from pter_lab.batch.control.basic import BatchFree, BatchLock, BatchManual
from pter_lab.batch.control.damping import BatchDamping
from pter_lab.batch.control.direct import BatchDirect
from pter_lab.batch.control.force import BatchForceControl
from pter_lab.batch.control.impedance import BatchActive, BatchImpedance
from pter_lab.batch.control.loop import BatchScalarLoop
from pter_lab.batch.control.predictive import BatchPredictive
from pter_lab.batch.control.translators import BATCH_TRANSLATORS, batch_translator_for
from pter_lab.batch.control.velocity_field import BatchVelocityField
from pter_lab.control import LAWS, law_class

VECTORISED: dict[str, type[BatchLaw]] = {
    cls.scalar.name: cls
    for cls in (
        BatchFree,
        BatchLock,
        BatchManual,
        BatchForceControl,
        BatchDamping,
        BatchImpedance,
        BatchVelocityField,
        BatchActive,
        BatchDirect,
        BatchPredictive,
    )
}
"""The laws written on arrays."""

BATCH_LAWS: dict[str, type[BatchLaw]] = {
    name: VECTORISED.get(name) or type(f"BatchLoop{cls.__name__}", (BatchScalarLoop,), {"scalar": cls})
    for name, cls in LAWS.items()
}
"""Every law of ``pter_lab.control.LAWS``: the vectorised ones, and for the others (today
none) N scalar laws stepped in a loop (:mod:`pter_lab.batch.control.loop`)."""


def make_batch_law(
    name: str,
    device: Any,
    path: Any,
    params: Mapping[str, Any] | None = None,
    translator: str | Sequence[str] | None = None,
    dt: float = 0.001,
    n: int = 1,
    *,
    source: str = "Python call",
    field: str = "controller",
) -> BatchLaw:
    """Build a batched law by its scalar name (unknown names: the scalar registry's
    ``InputError``), per-member params checked against the scalar declarations, and a
    batched translator for the laws that use one (ignored for the others): one name for every
    member, or N names, one a member (a :class:`MixedTranslator` where they differ); None, for
    all or for a member, is ``cone``."""
    law_class(name, source, f"{field}.law")
    cls = BATCH_LAWS[name]
    tr = None
    if cls.scalar.uses_translator:
        names = [translator] * n if translator is None or isinstance(translator, str) else list(translator)
        if len(names) != n:
            raise ValueError(f"{len(names)} translator names for {n} members")
        tr = batch_translator_for([nm or "cone" for nm in names])
    return cls(device, path, params, tr, dt, n, source=source, field=f"{field}.params")


__all__ = ["BATCH_LAWS", "BATCH_TRANSLATORS", "VECTORISED", "BatchControlOutput", "BatchLaw", "make_batch_law"]
