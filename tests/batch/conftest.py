"""The batch engine's two implementations of the physics step: numpy, and the numba kernel
(:mod:`pter_lab.batch.compiled_step`, on whenever numba imports). Tests that take the
``engine`` fixture run on both; numba is in the ``test`` extra (so CI runs both), and without
it the compiled half is skipped with that message."""

from __future__ import annotations

import pytest

from pter_lab.batch import compiled_step


@pytest.fixture(params=["numpy", "compiled"])
def engine(request):
    if request.param == "compiled" and not compiled_step.AVAILABLE:
        pytest.skip("numba is not installed (the `fast` and `test` extras have it)")
    was = compiled_step.set_enabled(request.param == "compiled")
    yield request.param
    compiled_step.set_enabled(was)
