"""One batch, several translators: each member translates with its own.

A batch of a law's members under ``cone``, ``geometric`` and ``naive`` together must give each
member what a batch of its translator's members alone gives, to the bit (==): the trajectory at
every step and the metrics dictionary (``translator`` and ``region_found_fraction`` included).
The members are the bundled study's simulated users with realistic sensors, on both engines.
"""

from __future__ import annotations

import numpy as np
import pytest

from pter_lab.batch.control import make_batch_law
from pter_lab.batch.control.translators import MixedTranslator, batch_translator_for
from pter_lab.batch.session import BatchSession
from pter_lab.study.runner import make_trials
from pter_lab.study.spec import StudySpec

STEPS = 150
SPEC = StudySpec.from_yaml("studies/passive_laws.yaml").with_overrides(users=3, duration=STEPS * 0.001)
TRANSLATORS = ("cone", "geometric", "naive")


def _run(trials) -> tuple[np.ndarray, list[dict]]:
    scs = [t.scenario() for t in trials]
    b = BatchSession.from_scenarios(scs)
    traj = np.empty((STEPS, len(scs), 4))
    for k in range(STEPS):
        b.step()
        traj[k] = np.stack((b.theta1, b.theta2, b.omega1, b.omega2), axis=1)
    return traj, [b.metrics(i, scenario="m") for i in range(len(scs))]


@pytest.mark.parametrize("law", ["force", "velocity_field", "impedance", "predictive"])
def test_a_mixed_batch_gives_each_member_its_translators_batch(law, engine):
    from dataclasses import replace

    conds = [c for c in SPEC.conditions if c.law == law]
    if law == "predictive":  # the bundled study runs it with cone alone
        conds = [replace(conds[0], name=f"predictive+{tr}", translator=tr) for tr in TRANSLATORS]
    assert sorted(c.translator for c in conds) == sorted(TRANSLATORS)
    trials = make_trials(SPEC, "main", conds, range(3))  # 3 users × 3 paths × 3 translators
    rng = np.random.default_rng(1)
    order = [trials[i] for i in rng.permutation(len(trials))]  # the translators interleaved
    mixed, m_mixed = _run(order)
    assert isinstance(BatchSession.from_scenarios([t.scenario() for t in order]).law.translator, MixedTranslator)
    for tr in TRANSLATORS:
        idx = [i for i, t in enumerate(order) if t.translator == tr]
        alone, m_alone = _run([order[i] for i in idx])
        assert np.array_equal(mixed[:, idx], alone), tr
        assert [m_mixed[i] for i in idx] == m_alone, tr
        assert all(m["translator"] == tr for m in m_alone)
    if law != "predictive":  # (its metrics have no torque tracking: it wants no torque)
        region = [(t.translator, m["torque_tracking"]["region_found_fraction"]) for t, m in zip(order, m_mixed)]
        assert all((f is not None) == (tr == "geometric") for tr, f in region)
    assert np.ptp(mixed[:, :, 0]) > 0.0  # they moved


def test_predictive_members_looped_as_scalar_laws_get_their_own_translator():
    """``plan_every`` ≠ 1 runs a member as the scalar law: with its own translator."""
    from pter_lab.physics.device import Device

    dev = Device()
    law = make_batch_law("predictive", dev, None, {"plan_every": np.array([2.0, 2.0, 1.0])},
                         ["geometric", "naive", "cone"], n=3)  # fmt: skip
    assert [law.translator_of(i) for i in range(3)] == ["geometric", "naive", "cone"]
    assert [law.members[i].translator.name for i in (0, 1)] == ["geometric", "naive"]


def test_translator_names_are_checked():
    from pter_lab.errors import InputError

    assert batch_translator_for(["cone", "cone"]).name == "cone"
    with pytest.raises(InputError, match="nope"):
        batch_translator_for(["cone", "nope"])
    with pytest.raises(ValueError, match="2 translator names for 3 members"):
        make_batch_law("impedance", None, None, None, ["cone", "naive"], n=3)
    with pytest.raises(ValueError, match="at least two different"):
        MixedTranslator([batch_translator_for(["cone"])] * 2)
