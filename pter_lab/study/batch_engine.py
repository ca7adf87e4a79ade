"""The batch engine of a study: a chunk's trials as the members of one :class:`BatchSession`.

A chunk is a list of trials (different users; on the batch engine's chunking,
:func:`pter_lab.study.runner.chunks`, one condition, or several of one law, on every path of
the study). :class:`BatchEngine`
builds their scenarios exactly as :class:`~pter_lab.study.trials.ScalarEngine` does
(:meth:`Trial.scenario`), steps them together in :class:`pter_lab.batch.session.BatchSession`
with the simulated users batched by :class:`pter_lab.batch.users.BatchFollowers`, and returns
the same rows (:func:`~pter_lab.study.trials.trial_row` on each member's metrics, which are the
scalar ``Session.metrics`` run on the member's books)::

    rows = BatchEngine().run_chunk(trials)

Every trial of the chunk that can share a batch (the same law, dt and duration; parameters,
translators, paths, users and seeds may differ: every batched law takes one value of each
parameter and translator per member) is a member of one batch; trials that cannot are run as separate
batches. A member's row does not depend on which others share its batch, nor on their
parameters (``tests/batch/test_batch_membership.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from pter_lab.physics.dynamics import StepError
from pter_lab.study.trials import Trial, describe, trial_row


def _batch_key(t: Trial) -> tuple:
    return (t.law, t.dt, t.duration)


class BatchEngine:
    """Runs a chunk on the batch engine, one :class:`BatchSession` per law/dt/duration group."""

    name = "batch"

    def run_chunk(self, trials: Sequence[Trial], progress: Callable[[int], None] | None = None) -> list[dict]:
        """One row per trial, in order; ``progress(n)`` after each batch of n trials."""
        from pter_lab.batch.session import BatchSession

        groups: dict[tuple, list[int]] = {}
        for i, t in enumerate(trials):
            groups.setdefault(_batch_key(t), []).append(i)
        rows: list[dict | None] = [None] * len(trials)
        for idx in groups.values():
            scs = [trials[i].scenario() for i in idx]
            batch = BatchSession.from_scenarios(scs)
            try:
                batch.run(scs[0].steps)
            except StepError as exc:  # which trials: the study names them
                first, last = trials[idx[0]], trials[idx[-1]]
                raise StepError(f"a batch of {len(idx)} trials ({describe(first)} … {describe(last)}), at t = "
                                f"{batch.k * scs[0].dt:.6g} s: {exc}") from None  # fmt: skip
            for j, i in enumerate(idx):
                rows[i] = trial_row(trials[i], batch.metrics(j, scenario=scs[j].name, wall_time=0.0))
            if progress is not None:
                progress(len(idx))
        return rows  # type: ignore[return-value]
