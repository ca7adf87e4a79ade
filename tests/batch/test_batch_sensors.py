"""Batched sensors and hands against the scalar ones: each member its own noise stream.

_TOLERANCE: the Mersenne Twister words and the uniform doubles are compared bit for bit;
the Gaussians go through numpy's log/sin/cos, which differ from the C library's in the last
bit for a few in 10⁴ arguments (and numpy's hypot Python's), hence 1e-15 relative for them.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from pter_lab.batch.hand import BatchHand
from pter_lab.batch.noise import MersenneBatchNoise, gauss4, mt_states, temper, twist
from pter_lab.batch.sensors import BatchSensors
from pter_lab.physics.device import SensorSpec
from pter_lab.physics.hand import HandParams, HandScript, ScriptedForce, TargetKey
from pter_lab.physics.sensors import Sensors

_TOLERANCE = 1e-15
SEEDS = [0, 1, 2, 99, 12345, 2**31 - 1, 2**40 + 3]


def test_twist_and_temper_give_pythons_words_and_doubles():
    mt = mt_states(SEEDS)
    refs = [random.Random(s) for s in SEEDS]
    for _ in range(3):  # three twists: 936 doubles per stream
        twist(mt)
        words = temper(mt)
        a = (words[:, 0::2] >> np.uint32(5)).astype(np.float64)
        b = (words[:, 1::2] >> np.uint32(6)).astype(np.float64)
        u = (a * 67108864.0 + b) * (1.0 / 9007199254740992.0)
        ref = np.array([[r.random() for _ in range(312)] for r in refs])
        assert np.array_equal(u, ref)


def test_gaussian_streams_are_pythons_gauss_per_member(engine):
    """numpy's log/sin/cos may differ from the C library's by an ulp; the compiled kernel calls
    the C library, as ``random.gauss`` does, so its streams are Python's bit for bit."""
    noise = MersenneBatchNoise(SEEDS)
    refs = [random.Random(s) for s in SEEDS]
    for _ in range(200):  # across two twists
        g = noise.next4()
        ref = np.array([[r.gauss(0.0, 1.0) for _ in range(4)] for r in refs])
        if engine == "compiled":
            assert np.array_equal(g, ref)
        else:
            assert np.all(np.abs(g - ref) <= _TOLERANCE * np.maximum(1.0, np.abs(ref)))


def test_gauss4_is_box_muller_with_the_cached_second_value():
    rng = random.Random(5)
    words = np.array([[rng.getrandbits(32) for _ in range(8)]], dtype=np.uint32)
    g = gauss4(words)[0]
    u = [((int(words[0, 2 * k]) >> 5) * 67108864.0 + (int(words[0, 2 * k + 1]) >> 6)) / 9007199254740992.0
         for k in range(4)]  # fmt: skip
    r1 = math.sqrt(-2.0 * math.log(1.0 - u[1]))
    r2 = math.sqrt(-2.0 * math.log(1.0 - u[3]))
    ref = [math.cos(2 * math.pi * u[0]) * r1, math.sin(2 * math.pi * u[0]) * r1,
           math.cos(2 * math.pi * u[2]) * r2, math.sin(2 * math.pi * u[2]) * r2]  # fmt: skip
    assert np.allclose(g, ref, rtol=1e-15, atol=0.0)


@pytest.mark.parametrize("ideal,noise", [(False, "mt19937"), (False, "philox"), (False, "mixed"), (True, "mt19937")])
def test_readings_equal_the_scalar_sensors_member_by_member(ideal, noise, engine):
    """Each member reads what a scalar ``Sensors`` of its spec, seed and noise generator reads
    (``mixed``: members of both generators in one batch)."""
    kinds = [("mt19937", "philox")[i % 2] if noise == "mixed" else noise for i in range(len(SEEDS))]
    specs = [SensorSpec(), SensorSpec(angle_bits=10, angle_noise_deg=0.05, force_noise_N=0.3, velocity_cutoff_hz=20.0)]
    specs = [specs[i % 2] for i in range(len(SEEDS))]
    dt = 0.001
    rng = np.random.default_rng(0)
    om0 = rng.normal(0.0, 1.0, (len(SEEDS), 2))
    batch = BatchSensors(specs, dt, ideal=ideal, seeds=SEEDS, noise=kinds)
    batch.reset(om0[:, 0], om0[:, 1])
    refs = [Sensors(sp, dt, ideal=ideal, seed=s, noise=k) for sp, s, k in zip(specs, SEEDS, kinds)]
    for r, w in zip(refs, om0):
        r.reset((0.0, 0.0), tuple(w))
    th = rng.uniform(0.2, 2.0, (len(SEEDS), 2))
    for k in range(300):
        th = th + dt * np.array([[math.sin(0.01 * k), math.cos(0.013 * k)]])
        om = rng.normal(0.0, 1.0, (len(SEEDS), 2))
        f = rng.normal(0.0, 5.0, (len(SEEDS), 2))
        got = np.stack(batch.read(th[:, 0], th[:, 1], om[:, 0], om[:, 1], f[:, 0], f[:, 1]), axis=1)
        for i, ref in enumerate(refs):
            rd = ref.read(tuple(th[i]), tuple(om[i]), tuple(f[i]))
            want = np.array([*rd.theta, *rd.omega, *rd.force])
            assert np.all(np.abs(got[i] - want) <= 1e-12 * np.maximum(1.0, np.abs(want))), (k, i)


def test_hand_forces_equal_the_scalar_hand_with_scripts_of_different_lengths():
    scripts = [
        HandScript(),
        HandScript(targets=(TargetKey(0.0, (0.0, 0.4)), TargetKey(0.5, (0.1, 0.45)), TargetKey(1.0, (0.1, 0.3)))),
        HandScript(
            targets=(TargetKey(0.2, (0.05, 0.4)), TargetKey(0.7, (-0.1, 0.35))),
            forces=(ScriptedForce(0.1, 0.6, constant=(1.0, -2.0)),
                    ScriptedForce(0.3, 0.9, push_toward=(0.0, 0.3), magnitude=4.0)),  # fmt: skip
        ),
        HandScript(forces=(ScriptedForce(0.0, 2.0, push_toward=(0.02, 0.41), magnitude=1.5),)),
    ]
    params = [HandParams(), HandParams(200.0, 3.0, 5.0), HandParams(800.0, 10.0, 40.0), HandParams()]
    hand = BatchHand(params, scripts)
    rng = np.random.default_rng(1)
    for k in range(120):
        t = k * 0.01
        x = rng.uniform(-0.1, 0.1, 4)
        y = rng.uniform(0.3, 0.45, 4)
        xd, yd = rng.normal(0.0, 0.3, 4), rng.normal(0.0, 0.3, 4)
        fx, fy = hand.force(t, x, y, xd, yd)
        for i, (p, s) in enumerate(zip(params, scripts)):
            tgt = s.target(t)
            gx = gy = 0.0
            if tgt is not None:
                gx, gy = p.force(tgt[0], tgt[1], (x[i], y[i]), (xd[i], yd[i]))
            if s.forces:
                dx, dy = s.direct_force(t, (x[i], y[i]))
                gx, gy = gx + dx, gy + dy
            # bit for bit but for numpy's hypot (the saturation) against Python's, ±1 ulp
            assert abs(fx[i] - gx) <= _TOLERANCE * max(1.0, abs(gx)), (k, i)
            assert abs(fy[i] - gy) <= _TOLERANCE * max(1.0, abs(gy)), (k, i)


def test_padded_key_arrays_give_the_grouped_targets():
    """Past MAX_GROUPS distinct scripts the targets come from padded key arrays: the same values."""
    rng = np.random.default_rng(4)
    scripts = []
    for i in range(5):
        ts = np.cumsum(rng.uniform(0.05, 0.3, 2 + i))
        scripts.append(HandScript(targets=tuple(TargetKey(float(t), tuple(rng.uniform(-0.1, 0.4, 2))) for t in ts)))
    scripts.append(HandScript())
    params = [HandParams()] * len(scripts)
    grouped = BatchHand(params, scripts)
    padded = BatchHand.__new__(BatchHand)
    padded.MAX_GROUPS = 0
    padded.__init__(params, scripts)
    assert grouped.groups is not None and padded.groups is None
    for t in np.linspace(-0.1, 2.5, 90):
        a, b = grouped.target(float(t)), padded.target(float(t))
        for x, y in zip(a, b):
            assert np.array_equal(x, y), t
