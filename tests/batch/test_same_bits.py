"""The batch engine member by member against the scalar ``Session``, to the bit, on a trial
whose closed loop amplifies round-off: a last-bit difference anywhere (a ``hypot``, a sine, the
physics step's arithmetic, a −0.0) would grow past 1e-6 rad within the trial.

Found by random study files run on both engines (ideal sensors): before, this trial's batch row
differed from the scalar one by 2.6e-3 relative in human work. The same trial on the
figure-eight (a spline: the batched Newton projection) amplifies a 1e-15 rad change to ~2e-3
rad. The bit-for-bit agreement holds
where every function the engines call is the C library's (numba's, CPython's ``math``) or
CPython's own (``hypot``, :mod:`pter_lab.batch.pymath`); numpy's SIMD functions are kept out
of the batch loop with the kernels on. The numpy engine (no numba) calls numpy's ``sin``,
``cos`` and ``log``, and is the scalar's to the bit where those are the C library's (checked
first; on this project's machine they are).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pter_lab.batch import compiled_step, pymath
from pter_lab.batch.session import BatchSession
from pter_lab.paths import load_path
from pter_lab.physics.dynamics import State
from pter_lab.scenario import Scenario
from pter_lab.session import Session

ROOT = Path(__file__).resolve().parents[2]

# `pter-lab study export` of a random study's row: the active twin with a tiny apparent mass
# on the decoupled device, a simulated user on the base arc (or another path, from its start)
CHAOTIC = """
version: 1
name: round-off amplifier
device: {device}
path: {path}
controller:
  law: active
  params: {{damping: 111.0193, mass: 0.0008, motor_limit: 11.7621}}
duration: 0.4
dt: 0.001
sensors: ideal
seed: 3965337085
start: {{handle: [{x!r}, {y!r}]}}
user:
  model: follower
  seed: 3817280302
  params: {{speed: 0.09042940140934017, onset: 0.5297449321952896, delay: 0.12889016833236863,
    gain: 0.6407327593660872, correction_tau: 0.08775497258941331, lead: 0.04064820314525339,
    stiffness: 462.3853759918504, damping: 6.4062652726776586, max_force: 40.0,
    noise: 0.076253077783809, noise_tau: 0.030687567550074447, wander: 0.010472976017822298,
    wander_tau: 1.3383527487405593, intent_rate: 0.15922071584837993,
    intent_duration: 1.4665639661764682, intent_force: 4.919299487860488,
    intent_offset: 0.09061796674018431}}
"""


@pytest.fixture(scope="module", params=["base_arc", "figure_eight"])
def scenario(request, tmp_path_factory) -> Scenario:
    path = ROOT / "paths" / f"{request.param}.yaml"
    x, y = load_path(path).point_at(0.0)
    f = tmp_path_factory.mktemp("bits") / "chaotic.yaml"
    f.write_text(CHAOTIC.format(device=ROOT / "pter_lab/data/pter_decoupled.yaml", path=path, x=x, y=y))
    return Scenario.from_yaml(f)


def test_the_trial_amplifies_round_off(scenario):
    """The scalar session alone: a 1e-15 rad change of the start grows past 1e-6 rad."""
    a, b = Session.from_scenario(scenario), Session.from_scenario(scenario)
    st = b.state
    b.state = State((st.theta[0] + 1e-15, st.theta[1]), st.omega, st.coil, st.t)
    worst = 0.0
    for _ in range(scenario.steps):
        a.step()
        b.step()
        worst = max(worst, abs(a.state.theta[0] - b.state.theta[0]), abs(a.state.theta[1] - b.state.theta[1]))
    assert worst > 1e-6


def _numpy_is_libm() -> bool:
    """Whether numpy's sin, cos and log give the C library's bits here (on some CPUs numpy
    dispatches its own SIMD versions, which may differ in the last bit): the numpy engine
    calls them, so it is the scalar's to the bit only where they do."""
    x = np.random.default_rng(0).uniform(-8.0, 8.0, 20_000)
    u = np.random.default_rng(1).uniform(1e-12, 1.0, 20_000)
    return all(
        np.array_equal(np_fn(v), [fn(t) for t in v.tolist()])
        for np_fn, fn, v in ((np.sin, math.sin, x), (np.cos, math.cos, x), (np.log, math.log, u))
    )


@pytest.mark.parametrize("kind", ["numpy", "compiled"])
def test_pymath_functions_are_pythons(kind):
    """tanh and atan2 are Python's on both engines, sin and cos with the kernels (numpy's own
    otherwise): random arguments, the axes, signed zeros."""
    if kind == "compiled" and not compiled_step.AVAILABLE:
        pytest.skip("numba is not installed")
    was = compiled_step.set_enabled(kind == "compiled")
    try:
        rng = np.random.default_rng(2)
        x = np.concatenate([rng.normal(0.0, 3.0, 20_000), rng.normal(0.0, 1e-6, 1000), [0.0, -0.0, 1.0, -1.0]])
        y = np.concatenate([rng.normal(0.0, 3.0, 20_000), rng.normal(0.0, 1e-6, 1000), [0.0, 0.0, -0.0, -0.0]])
        got, want = pymath.atan2(y, x), [math.atan2(a, b) for a, b in zip(y.tolist(), x.tolist())]
        np.testing.assert_array_equal(got, want)
        assert np.array_equal(np.signbit(got), np.signbit(want))
        np.testing.assert_array_equal(pymath.tanh(x), [math.tanh(v) for v in x.tolist()])
        if kind == "compiled":
            np.testing.assert_array_equal(pymath.sin(x), [math.sin(v) for v in x.tolist()])
            np.testing.assert_array_equal(pymath.cos(x), [math.cos(v) for v in x.tolist()])
    finally:
        compiled_step.set_enabled(was)


def test_batch_member_is_the_scalar_session_to_the_bit(scenario, engine):
    if engine == "numpy" and not _numpy_is_libm():
        pytest.skip("numpy's sin/cos/log are not the C library's on this CPU")
    s = Session.from_scenario(scenario)
    b = BatchSession.from_scenarios([scenario])
    for k in range(scenario.steps):
        s.step()
        b.step()
        got = (float(b.theta1[0]), float(b.theta2[0]), float(b.omega1[0]), float(b.omega2[0]))
        assert got == (*s.state.theta, *s.state.omega), f"step {k + 1}: {got} != {s.state}"
    want = s.metrics(scenario="x", wall_time=0.0)
    got = b.metrics(0, scenario="x")
    assert got == want
    # and the zeros keep their sign (the passive books of an active law's run)
    for key in ("max_actuator_power_W",):
        assert math.copysign(1.0, got["passivity"][key]) == math.copysign(1.0, want["passivity"][key])
