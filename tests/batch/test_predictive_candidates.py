"""Which of a member's candidate commands the batched ``predictive`` law predicts.

A command given twice (to ``SAME_COMMAND`` of c_max on every actuator) is predicted once, as
the first of them, the scalar law's loop (``_Plan``): checked against that loop, on both engines,
over random candidate sets with commands repeated exactly, within the tolerance, just beyond
it, and NaN.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.batch.control.predictive import distinct_candidates


def _scalar_rule(cands, tol, used):
    """The scalar law's loop, in candidate indices: (first (K,), slot (K,))."""
    k_all = len(cands)
    first, slot, jobs = [False] * k_all, list(range(k_all)), []
    for k in range(k_all):
        for j in jobs:
            if all(abs(a - b) <= t for a, b, t in zip(cands[k], cands[j], tol)):
                slot[k] = j
                break
        else:
            if used[k]:
                first[k] = True
                jobs.append(k)
    return first, slot


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 12))
def test_distinct_candidates_are_the_scalar_laws(seed, n):
    rng = np.random.default_rng(seed)
    k_all = 10
    c_max = rng.uniform(1.0, 8.0, (n, 4))
    tol = 1e-12 * c_max
    cands = rng.choice([0.0, 1.0, 2.5], (n, k_all, 4)) * c_max[:, None, :] / 2.5
    for m in range(n):  # repeat some commands: exactly, within the tolerance, beyond it, NaN
        for k in rng.choice(k_all, 4, replace=False).tolist():
            j = int(rng.integers(k_all))
            kind = int(rng.integers(4))
            cands[m, k] = cands[m, j] + (0.0, 0.5, 3.0, math.nan)[kind] * tol[m] * rng.choice([-1.0, 1.0], 4)
    used = rng.random((n, k_all)) < 0.8
    for engine_on in (False, True):
        from pter_lab.batch import compiled_step

        if engine_on and not compiled_step.AVAILABLE:
            continue
        was = compiled_step.set_enabled(engine_on)
        try:
            first, slot = distinct_candidates(cands, tol, used)
        finally:
            compiled_step.set_enabled(was)
        for m in range(n):
            ref_first, ref_slot = _scalar_rule(cands[m].tolist(), tol[m].tolist(), used[m].tolist())
            assert first[m].tolist() == ref_first, (engine_on, m)
            # each candidate takes the prediction of the first command it repeats (itself if none)
            assert slot[m].tolist() == ref_slot, (engine_on, m)
