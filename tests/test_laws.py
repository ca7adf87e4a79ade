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
from pter_lab.physics.device import Bodies, Body, Device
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


def test_manual_sends_what_the_device_runs_with_or_without_lag_compensation(dev):
    """brake1 = 50 N·m on a 6 N·m brake: the command is 6 (the device's saturation), as lag
    compensation (which saturates) already sent; values within c_max are sent as given."""
    obs = Observation(0.0, dev.inverse_kinematics(0.0, 0.4), (0.0, 0.0), (0.0, 0.0))
    params = {"brake1": 50.0, "brake2": 2.5, "clutch_direct": 6.0, "clutch_inverting": 0.0}
    for lag in (0.0, 1.0):
        law = make_law("manual", dev, None, {**params, "lag_compensation": lag})
        caps = law.step(obs).capacities
        assert caps[0] == dev.actuators[0].max_torque == 6.0 and caps[2] == 6.0 and caps[3] == 0.0
        if not lag:
            assert caps[1] == 2.5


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
            # the same coefficients as scipy's nnls (the fit tries every support itself)
            np.testing.assert_allclose(c, ref, rtol=1e-9, atol=1e-12)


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


def _random_bodies(rng) -> Bodies:
    def body() -> Body:
        return Body(float(rng.uniform(0.0, 0.5)), float(rng.uniform(-0.1, 0.3)), float(rng.uniform(0.0, 2e-3)))

    return Bodies(body(), body(), float(rng.uniform(0.03, 0.1)), body(), body(), float(rng.uniform(0.0, 0.3)),
                  float(rng.uniform(0.0, 1e-3)), float(rng.uniform(0.0, 1e-3)))  # fmt: skip


def _body_kinetic_energy(b: Bodies, l1: float, l2: float, th, w) -> float:
    """½Σ m|v|² + ½Σ I φ̇² of the parallelogram's bodies, each centre-of-mass velocity summed
    from its points' rotations (r·u(a) moves at r·ȧ·u'(a)); no use of M."""

    def du(a: float, rate: float) -> np.ndarray:  # d/dt u(a)
        return rate * np.array([-math.sin(a), math.cos(a)])

    t1, t2 = th
    w1, w2 = w
    vels = [
        b.link1.com * du(t1, w1),  # link 1 about the base
        b.link2.com * du(t2, w2),  # link 2 about the base
        l1 * du(t1, w1) + b.forearm.com * du(t2, w2),  # forearm: pivot at the elbow, parallel to link 2
        b.link2_length * du(t2, w2) + b.coupler.com * du(t1, w1),  # coupler: pivot on link 2, parallel to link 1
        l1 * du(t1, w1) + l2 * du(t2, w2),  # the handle
    ]
    masses = (b.link1.mass, b.link2.mass, b.forearm.mass, b.coupler.mass, b.handle_mass)
    t = sum(0.5 * m * float(v @ v) for m, v in zip(masses, vels))
    # rotations: link 1 and the coupler turn with θ1, link 2 and the forearm with θ2; the rotors
    i1 = b.link1.inertia + b.coupler.inertia + b.rotor1
    i2 = b.link2.inertia + b.forearm.inertia + b.rotor2
    return t + 0.5 * (i1 * w1**2 + i2 * w2**2)


def test_inertia_and_velocity_terms_follow_from_the_lagrangian():
    """For random parallelogram bodies: ½θ̇ᵀMθ̇ is the bodies' kinetic energy T, and V is the
    Euler–Lagrange term d/dt(∂T/∂θ̇)|θ̈=0 − ∂T/∂θ, by finite differences of T alone. Checked for
    the device model and for the laws' sensed kinematics (J̇θ̇ too, against a difference of J)."""
    from pter_lab.control.common import kinematics

    rng = np.random.default_rng(11)
    for _ in range(40):
        bodies = _random_bodies(rng)
        l1, l2 = (float(x) for x in rng.uniform(0.15, 0.4, 2))
        m11, m22, m12 = bodies.constants(l1, l2)
        dev = Device(l1=l1, l2=l2, m11=m11, m22=m22, m12=m12, limits=None)
        th = tuple(float(x) for x in rng.uniform(-math.pi, math.pi, 2))
        w = tuple(float(x) for x in rng.normal(0.0, 3.0, 2))

        def T(t, v, bodies=bodies, l1=l1, l2=l2):
            return _body_kinetic_energy(bodies, l1, l2, t, v)

        scale = T(th, w) + 1e-12
        assert dev.kinetic_energy(*th, *w) == pytest.approx(T(th, w), rel=1e-8, abs=1e-14)

        def p(t, w=w):  # ∂T/∂θ̇ at θ = t: T is quadratic in θ̇, so a unit-step central difference is exact
            return np.array([(T(t, (w[0] + 1, w[1])) - T(t, (w[0] - 1, w[1]))) / 2,
                             (T(t, (w[0], w[1] + 1)) - T(t, (w[0], w[1] - 1))) / 2])  # fmt: skip

        h = 1e-5
        pdot = (p((th[0] + h * w[0], th[1] + h * w[1])) - p((th[0] - h * w[0], th[1] - h * w[1]))) / (2 * h)
        dT = np.array([(T((th[0] + h, th[1]), w) - T((th[0] - h, th[1]), w)) / (2 * h),
                       (T((th[0], th[1] + h), w) - T((th[0], th[1] - h), w)) / (2 * h)])  # fmt: skip
        v_ref = pdot - dT
        tol = 1e-8 * (scale + float(np.abs(v_ref).max()))
        np.testing.assert_allclose(dev.centrifugal(*th, *w), v_ref, atol=tol)
        k = kinematics(dev, Observation(0.0, th, w, (0.0, 0.0)))
        np.testing.assert_allclose(k.centrifugal, v_ref, atol=tol)
        mass = np.array([[k.mass[0], k.mass[1]], [k.mass[1], k.mass[2]]])
        assert 0.5 * np.array(w) @ mass @ np.array(w) == pytest.approx(T(th, w), rel=1e-8, abs=1e-14)
        # J̇θ̇ = d/dt (J) θ̇ along the motion, and x, J of the handle
        jp, jm = (np.array(dev.jacobian(th[0] + s * h * w[0], th[1] + s * h * w[1])) for s in (1, -1))
        jdot = (jp - jm) / (2 * h)
        np.testing.assert_allclose(k.jdot_omega, jdot @ np.array(w), atol=1e-7 * (1 + w[0] ** 2 + w[1] ** 2))
        xp, xm = (np.array(dev.handle(th[0] + s * h, th[1])) for s in (1, -1))
        np.testing.assert_allclose(np.array(k.jac)[:, 0], (xp - xm) / (2 * h), atol=1e-8)
        assert k.x == pytest.approx(dev.handle(*th), abs=1e-15)


def _device_acceleration(dev, th, w, tau, force) -> np.ndarray:
    """ẍ of the handle through the device's own dynamics M θ̈ + V = τ + Jᵀ F."""
    m11, mc, m22 = dev.mass_matrix(*th)
    J = np.array(dev.jacobian(*th))
    rhs = np.array(tau) + J.T @ np.array(force) - np.array(dev.centrifugal(*th, *w))
    thdd = np.linalg.solve(np.array([[m11, mc], [mc, m22]]), rhs)
    return J @ thdd + np.array(dev.jacobian_dot(*th, *w)) @ np.array(w)


def _impedance_force(path, x, xdot, k, b, bt) -> np.ndarray:
    near = path.nearest(*x)
    n, t = np.array(near.normal), np.array(near.tangent)
    v = np.array(xdot)
    return (-k * near.signed_offset - b * (v @ n)) * n - bt * (v @ t) * t


@pytest.mark.parametrize("mass", [0.2, 1.5])
def test_impedance_with_mass_renders_eq10_through_the_device_dynamics(dev, path, mass):
    """The joint torque of Eq. 11–13, applied to the device's true dynamics (M, V), gives the
    handle the acceleration of the target impedance: M_x ẍ = F + f (Eq. 10), on random states
    in the workspace (not at the singular poses outside the elbow limits, where J⁻¹ does not
    exist and the law regularises it)."""
    prm = {"stiffness": 1800.0, "damping": 25.0, "tangent_damping": 4.0, "mass": mass}
    law = make_law("impedance", dev, path, prm, "cone")
    for o in random_observations(dev, 200, seed=21)[:200]:
        law.reset()
        tau = law.control(o).tau_desired
        x = dev.handle(*o.theta)
        xdot = np.array(dev.jacobian(*o.theta)) @ np.array(o.omega)
        f = _impedance_force(path, x, xdot, 1800.0, 25.0, 4.0)
        want = np.array(o.force) + f
        got = mass * _device_acceleration(dev, o.theta, o.omega, tau, o.force)
        np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-7 * (1 + np.abs(want).max()))


def test_impedance_with_mass_zero_is_jt_f_on_the_devices_own_dynamics(dev, path):
    """``mass = 0``: τ = Jᵀ f, and then Λ ẍ = F + f + Λ J̇ θ̇ − J⁻ᵀ V with Λ = J⁻ᵀ M J⁻¹: the
    velocity-product terms are not compensated (they vanish at rest, not in motion)."""
    law = make_law("impedance", dev, path, {"stiffness": 1800.0, "damping": 25.0}, "cone")
    worst = 0.0
    for o in random_observations(dev, 200, seed=22)[:200]:  # the workspace, not the singular poses
        law.reset()
        tau = np.array(law.control(o).tau_desired)
        J = np.array(dev.jacobian(*o.theta))
        f = _impedance_force(path, dev.handle(*o.theta), J @ np.array(o.omega), 1800.0, 25.0, 0.0)
        np.testing.assert_allclose(tau, J.T @ f, rtol=1e-9, atol=1e-12)
        m11, mc, m22 = dev.mass_matrix(*o.theta)
        Ji = np.linalg.inv(J)
        lam = Ji.T @ np.array([[m11, mc], [mc, m22]]) @ Ji
        w = np.array(o.omega)
        jdot = np.array(dev.jacobian_dot(*o.theta, *o.omega))
        mu = lam @ jdot @ w - Ji.T @ np.array(dev.centrifugal(*o.theta, *o.omega))
        acc = _device_acceleration(dev, o.theta, o.omega, tau, o.force)
        np.testing.assert_allclose(lam @ acc, np.array(o.force) + f + mu, rtol=1e-7, atol=1e-7)
        if not w.any():
            assert np.abs(mu).max() < 1e-12
        worst = max(worst, float(np.abs(mu).max()))
    assert worst > 0.05  # in motion it is not Eq. 10 (N)


def _target_velocity(dev, law, o) -> np.ndarray:
    """The handle velocity the ``force`` law asks for, recovered from its torque
    τ = −M (θ̇ − J⁻¹ v) / T:  v = J (θ̇ + T M⁻¹ τ)."""
    tau = law.control(o).tau_desired
    m11, mc, m22 = dev.mass_matrix(*o.theta)
    wd = np.array(o.omega) + law.p["time_constant"] * np.linalg.solve(np.array([[m11, mc], [mc, m22]]), tau)
    return np.array(dev.jacobian(*o.theta)) @ wd


def test_force_law_is_eq1_with_a_fixed_nominal_velocity(dev):
    """Eq. 1, v = A f + v0: at zero force on the path the law wants v0 = speed·t (the path's own
    direction); a push adds A f, and v0 does not flip with it. The variant (``nominal_follows_push``
    = 1) wants nothing at zero force and follows the push."""
    line = load_path(REPO / "paths" / "straight_line.yaml")
    for s_frac in (0.2, 0.5, 0.8):
        near = line.nearest(*line.point_at(s_frac * line.length))
        t = np.array(near.tangent)
        th = dev.inverse_kinematics(*near.point)
        for omega in ((0.0, 0.0), (0.4, -0.3)):
            law = make_law("force", dev, line, {"speed": 0.07, "tangent_accommodation": 0.02}, "cone")
            v = _target_velocity(dev, law, Observation(0.0, th, omega, (0.0, 0.0)))
            np.testing.assert_allclose(v, 0.07 * t, atol=1e-9)
            for push in (-5.0, 5.0):
                law.reset()
                v = _target_velocity(dev, law, Observation(0.0, th, omega, tuple(push * t)))
                np.testing.assert_allclose(v, (0.07 + 0.02 * push) * t, atol=1e-9)
            var = make_law("force", dev, line, {"speed": 0.07, "tangent_accommodation": 0.02,
                                                "nominal_follows_push": 1.0}, "cone")  # fmt: skip
            v = _target_velocity(dev, var, Observation(0.0, th, omega, (0.0, 0.0)))
            np.testing.assert_allclose(v, 0.0, atol=1e-9)
            var.reset()
            v = _target_velocity(dev, var, Observation(0.0, th, omega, tuple(-5.0 * t)))
            np.testing.assert_allclose(v, (0.07 * math.tanh(-2.5) - 0.1) * t, atol=1e-9)
    # the path file's speed is the default |v0|
    law = make_law("force", dev, line, None, "cone")
    near = line.nearest(0.0, 0.35)
    v = _target_velocity(dev, law, Observation(0.0, dev.inverse_kinematics(*near.point), (0.0, 0.0), (0.0, 0.0)))
    np.testing.assert_allclose(v, line.speed * np.array(near.tangent), atol=1e-9)


def test_velocity_field_damps_only_the_velocity_off_the_field(dev, path):
    """τ = −M (θ̇ − α w_θ)/T: no work along the field (w_θᵀτ = 0), the power is exactly
    −(θ̇ᵀMθ̇ − (θ̇ᵀMw_θ)²/w_θᵀMw_θ)/T ≤ 0, so the kinetic energy it keeps is that of the
    M-projection of θ̇ on the field, not the hand's speed."""
    kappa, T = 40.0, 0.003
    law = make_law("velocity_field", dev, path, {"convergence": kappa, "time_constant": T}, "cone")
    lost = 0
    for o in random_observations(dev, 300, seed=9)[:300]:  # the workspace (J⁻¹ exists)
        law.reset()
        tau = np.array(law.control(o).tau_desired)
        near = path.nearest(*dev.handle(*o.theta))
        wx = np.array(near.tangent) - kappa * near.signed_offset * np.array(near.normal)
        wth = np.linalg.solve(np.array(dev.jacobian(*o.theta)), wx)
        m11, mc, m22 = dev.mass_matrix(*o.theta)
        M = np.array([[m11, mc], [mc, m22]])
        om = np.array(o.omega)
        scale = 1.0 + float(om @ M @ om) / T
        assert abs(wth @ tau) <= 1e-9 * scale * (1 + np.abs(wth).max())
        power = -(om @ M @ om - (om @ M @ wth) ** 2 / (wth @ M @ wth)) / T
        assert om @ tau == pytest.approx(power, abs=1e-9 * scale)
        assert om @ tau <= 1e-9 * scale
        lost += power < -1e-6
    assert lost > 100  # off the field it does take energy out: it does not keep the speed
