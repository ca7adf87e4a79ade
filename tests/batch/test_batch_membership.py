"""A batch member's numbers do not depend on who else is in the batch.

Every law's batched arithmetic is elementwise on the member alone (no matrix product over
the stacked members, whose BLAS summation order depends on the shape; no sum across
members), and every random stream belongs to the member. So a member's trajectory and books
must be the same to the bit (==) whether it runs alone, with 3 others, or with 50 others
from every bundled study path: this is what lets a study cut its trials into any chunks.
The members are the bundled study's simulated users with realistic sensors.
"""

from __future__ import annotations

import numpy as np
import pytest

from pter_lab.batch.session import BatchSession
from pter_lab.study.runner import make_trials
from pter_lab.study.spec import StudySpec

STEPS = 200  # 0.2 s: the users start moving, the realistic sensors' quantisation is crossed
SPEC = StudySpec.from_yaml("studies/passive_laws.yaml").with_overrides(users=51, duration=STEPS * 0.001)
CONDITIONS = {(c.law, c.translator): c for c in SPEC.conditions}


def _run(trials, watch: int) -> tuple[np.ndarray, dict]:
    scs = [t.scenario() for t in trials]
    b = BatchSession.from_scenarios(scs)
    traj = np.empty((STEPS, 4))
    for k in range(STEPS):
        b.step()
        traj[k] = (b.theta1[watch], b.theta2[watch], b.omega1[watch], b.omega2[watch])
    return traj, b.metrics(watch, scenario="m")


@pytest.mark.parametrize("key", sorted(CONDITIONS, key=str), ids=lambda k: f"{k[0]}+{k[1]}" if k[1] else k[0])
def test_member_is_the_same_alone_or_in_any_batch(key):
    cond = CONDITIONS[key]
    everyone = make_trials(SPEC, "main", [cond], range(51))  # 51 users on each of the 3 paths
    me = next(t for t in everyone if t.user == 7 and t.path_index == 1)
    others = [t for t in everyone if t is not me]
    rng = np.random.default_rng(0)
    pick = rng.choice(len(others), 50, replace=False)
    alone, m_alone = _run([me], 0)
    few, m_few = _run([others[0], others[1], me, others[2]], 2)
    many_list = [others[i] for i in pick]
    many_list.insert(31, me)
    many, m_many = _run(many_list, 31)
    assert len({t.path_index for t in many_list}) == 3
    assert np.array_equal(alone, few) and np.array_equal(alone, many)
    assert m_alone == m_few == m_many
    assert np.ptp(alone[:, 0]) > 0.0  # it did move


def _other_params(law: str) -> list[tuple[tuple[str, float], ...]]:
    """For each parameter of ``law``, its default moved by one slider step (down if up is out of
    range; from a flag, the scale's first step), checked by the scalar law's own ``validate``:
    one parameter set per variant."""
    from pter_lab.control import law_class
    from pter_lab.errors import InputError

    cls = law_class(law)
    out = []
    for q in cls.params:
        v = q.default + q.step if q.default + q.step <= q.maximum else q.default - q.step
        if q.flag and q.default == q.minimum:  # off a flag (force's speed −1) is the scale's first step
            v = q.step
        try:
            cls.validate({q.name: v}, "test", "params")
        except InputError:  # a value the law refuses (e.g. a combination): not a variant
            continue
        out.append(((q.name, float(v)),))
    return out


@pytest.mark.parametrize("key", sorted(CONDITIONS, key=str), ids=lambda k: f"{k[0]}+{k[1]}" if k[1] else k[0])
def test_member_is_the_same_among_members_with_other_parameters(key):
    """A study's batch holds every condition of one law and translator (a sweep's candidates):
    a member's numbers must not depend on the parameters of the others, each parameter of the
    law moved in turn on some of them."""
    from dataclasses import replace

    cond = CONDITIONS[key]
    variants = _other_params(cond.law)
    if not variants:
        pytest.skip(f"{cond.law} has no parameters")
    everyone = make_trials(SPEC, "main", [cond], range(51))
    me = next(t for t in everyone if t.user == 7 and t.path_index == 1)
    others = [t for t in everyone if t is not me]
    mixed = [replace(others[3 * k + j], params=p, condition=f"variant {k}")
             for k, p in enumerate(variants) for j in range(3)]  # fmt: skip
    mixed.insert(len(mixed) // 2, me)
    alone, m_alone = _run([me], 0)
    among, m_among = _run(mixed, mixed.index(me))
    assert np.array_equal(alone, among)
    assert m_alone == m_among
