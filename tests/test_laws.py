"""Conformance of every registered law (and translator), and the laws' own closed forms."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import nnls

from pter_lab.control import LAWS, Observation, make_law
from pter_lab.control.damping import _FIT, fit_coefficients
from pter_lab.control.translators import TRANSLATORS
from pter_lab.errors import InputError
from pter_lab.paths import load_path
from pter_lab.physics.device import Device
from pter_lab.scenario import Scenario
from pter_lab.session import Session

REPO = Path(__file__).resolve().parent.parent
COMBOS = [(law, tr) for law, cls in LAWS.items() for tr in (TRANSLATORS if cls.uses_translator else [None])]


@pytest.fixture(scope="module")
def dev():
    return Device.default()


@pytest.fixture(scope="module")
def path():
    return load_path(REPO / "paths" / "figure_eight.yaml")


def random_observations(dev, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        x = rng.uniform(-0.5, 0.5, 2)
        if dev.reach_problem(*x) is not None:
            continue
        th = dev.inverse_kinematics(*x)
        w = tuple(rng.normal(0, 2, 2) * (rng.random() > 0.2))
        f = tuple(rng.normal(0, 10, 2))
        out.append(Observation(float(rng.uniform(0, 5)), th, w, f))
    # singular and limit poses too: links almost aligned, elbow at both limits, at rest
    for delta in (1e-9, math.radians(25.0), math.radians(155.0), math.pi - 1e-9):
        out.append(Observation(0.0, (0.3, 0.3 + delta), (0.0, 0.0), (5.0, -3.0)))
        out.append(Observation(0.0, (0.3, 0.3 + delta), (1.0, 1.0), (0.0, 0.0)))
    return out


@pytest.mark.parametrize("law, tr", COMBOS, ids=[f"{a}-{b}" if b else a for a, b in COMBOS])
def test_conformance(dev, path, law, tr):
    """Deterministic, finite, capacities in [0, c_max], torque fields consistent."""
    obs = random_observations(dev, 300, seed=5)
    a = make_law(law, dev, path, None, tr)
    b = make_law(law, dev, path, None, tr)
    cmax = [x.max_torque for x in dev.actuators]
    for o in obs:
        ra, rb = a.control(o), b.control(o)
        assert ra.capacities == rb.capacities and ra.tau_desired == rb.tau_desired
        assert all(math.isfinite(c) and 0.0 <= c <= m for c, m in zip(ra.capacities, cmax)), ra
        if ra.tau_desired is not None:
            assert all(map(math.isfinite, ra.tau_desired + ra.tau_achieved))
        if LAWS[law].passive:
            assert ra.motor_torque == (0.0, 0.0)


@pytest.mark.parametrize("law, tr", COMBOS, ids=[f"{a}-{b}" if b else a for a, b in COMBOS])
def test_never_makes_a_passive_actuator_do_positive_work(law, tr):
    """A short guided drag under each law: the physics may refuse a wrong torque sign, but
    no step ever shows positive actuator power, and only ``active`` has motor work."""
    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_square.yaml")
    s = Session.from_scenario(sc, law=law, translator=tr)
    s.run(2500)
    assert s.ledger.violations == 0 and s.ledger.max_actuator_power <= 1e-9
    assert (s.ledger.motor_work != 0.0) == (law == "active")


def test_every_param_is_documented_with_a_unit(dev):
    for cls in LAWS.values():
        assert cls.doc and cls.name
        for p in cls.params:
            assert p.doc and p.unit and p.minimum <= p.default <= p.maximum, (cls.name, p)


def test_unknown_or_bad_params_are_rejected(dev, path):
    with pytest.raises(InputError, match="stifness"):
        make_law("impedance", dev, path, {"stifness": 1.0})
    with pytest.raises(InputError, match="a number"):
        make_law("impedance", dev, path, {"stiffness": "hard"})
    with pytest.raises(InputError, match="one of"):
        make_law("impedence", dev, path)


def test_damping_fit_is_exact_when_diagonally_dominant_and_nnls_otherwise():
    rng = np.random.default_rng(0)
    for _ in range(500):
        c11, c22 = rng.uniform(0, 2, 2)
        c12 = rng.uniform(-2, 2)
        c, res = fit_coefficients(c11, c12, c22)
        assert min(c) >= 0
        got = _FIT @ np.array(c)
        w = np.array([1, math.sqrt(2), 1])
        if abs(c12) <= min(c11, c22):
            assert res == 0.0
            np.testing.assert_allclose(got, [c11, c12, c22], atol=1e-12)
        else:
            ref, rres = nnls(_FIT * w[:, None], np.array([c11, c12, c22]) * w)
            assert res == pytest.approx(rres, rel=1e-9, abs=1e-12) and res > 0


def test_impedance_wants_the_spring_and_damper_it_declares(dev):
    """Handle at rest 1 cm off a straight path: τ = Jᵀ(−k·e·n); moving along it: no torque."""
    line = load_path(REPO / "paths" / "straight_line.yaml")
    law = make_law("impedance", dev, line, {"stiffness": 2000, "damping": 30}, "cone")
    near = line.nearest(0.0, 0.35)
    n = near.normal
    x = (near.point[0] + 0.01 * n[0], near.point[1] + 0.01 * n[1])
    th = dev.inverse_kinematics(*x)
    out = law.control(Observation(0.0, th, (0.0, 0.0), (0.0, 0.0)))
    (j11, j12), (j21, j22) = dev.jacobian(*th)
    f = (-2000 * 0.01 * n[0], -2000 * 0.01 * n[1])
    assert out.tau_desired == pytest.approx((j11 * f[0] + j21 * f[1], j12 * f[0] + j22 * f[1]), rel=1e-9)
    # at rest with no hand force nothing can push it back: a passive device has no torque to give
    assert out.reachable is False and out.tau_achieved == (0.0, 0.0)
    # the active twin applies exactly that torque with its motors
    act = make_law("active", dev, line, {"stiffness": 2000, "damping": 30})
    o2 = act.control(Observation(0.0, th, (0.0, 0.0), (0.0, 0.0)))
    assert o2.motor_torque == pytest.approx(out.tau_desired, rel=1e-12)


def test_velocity_field_desired_torque_never_asks_for_energy(dev, path):
    law = make_law("velocity_field", dev, path, None, "cone")
    for o in random_observations(dev, 300, seed=9):
        out = law.control(o)
        p = out.tau_desired[0] * o.omega[0] + out.tau_desired[1] * o.omega[1]
        assert p <= 1e-9 * (1 + abs(o.omega[0]) + abs(o.omega[1])) ** 2


def test_sensed_kinematics_agree_with_the_device_model(dev):
    from pter_lab.control.common import kinematics

    for o in random_observations(dev, 50, seed=2):
        k = kinematics(dev, o)
        (j11, j12), (j21, j22) = jac = dev.jacobian(*o.theta)
        (d11, d12), (d21, d22) = dev.jacobian_dot(*o.theta, *o.omega)
        w1, w2 = o.omega
        assert k.x == pytest.approx(dev.handle(*o.theta), abs=1e-15)
        assert k.jac == jac
        assert k.jdot_omega == pytest.approx((d11 * w1 + d12 * w2, d21 * w1 + d22 * w2), abs=1e-14)
        assert k.mass == pytest.approx(dev.mass_matrix(*o.theta), abs=1e-16)
        assert k.centrifugal == pytest.approx(dev.centrifugal(*o.theta, *o.omega), abs=1e-14)
