"""The batch engine member by member against the scalar ``Session``, to the bit, on a trial
whose closed loop amplifies round-off: a last-bit difference anywhere (a ``hypot``, a sine, the
physics step's arithmetic, a −0.0) would grow past 1e-6 rad within the trial.

Found by random study files run on both engines (ideal sensors): before, this trial's batch row
differed from the scalar one by 2.6e-3 relative in human work. The bit-for-bit agreement holds
where every function the engines call is the C library's (numba's, CPython's ``math``) or
CPython's own (``hypot``, :mod:`pter_lab.batch.pymath`); numpy's SIMD functions are kept out
of the batch loop with the kernels on.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from pter_lab.batch import compiled_step
from pter_lab.batch.session import BatchSession
from pter_lab.physics.dynamics import State
from pter_lab.scenario import Scenario
from pter_lab.session import Session

ROOT = Path(__file__).resolve().parents[2]

# `pter-lab study export` of a random study's row: the active twin with a tiny apparent mass
# on the decoupled device, a simulated user on the base arc
CHAOTIC = f"""
version: 1
name: round-off amplifier
device: {ROOT / "pter_lab/data/pter_decoupled.yaml"}
path: {ROOT / "paths/base_arc.yaml"}
controller:
  law: active
  params: {{damping: 111.0193, mass: 0.0008, motor_limit: 11.7621}}
duration: 0.4
dt: 0.001
sensors: ideal
seed: 3965337085
start: {{handle: [0.38637033051562736, 0.1035276180410083]}}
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


@pytest.fixture(scope="module")
def scenario(tmp_path_factory) -> Scenario:
    f = tmp_path_factory.mktemp("bits") / "chaotic.yaml"
    f.write_text(CHAOTIC)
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


@pytest.mark.skipif(not compiled_step.enabled(), reason="bit for bit with the compiled kernels (the fast extra)")
def test_batch_member_is_the_scalar_session_to_the_bit(scenario):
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
