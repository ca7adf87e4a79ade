"""Cho, Kim & Song's direct control: the normal component of the resultant force vanishes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from pter_lab.control import make_law
from pter_lab.control.base import Observation
from pter_lab.control.common import kinematics, slip_directions
from pter_lab.control.direct import least_norm_nonnegative
from pter_lab.paths import load_path
from pter_lab.physics.device import Device
from pter_lab.physics.friction import A_COLS
from pter_lab.scenario import Scenario
from pter_lab.session import Session

REPO = Path(__file__).resolve().parent.parent
PATHS = ("base_arc", "radial_line", "figure_eight", "square", "s_curve", "offset_circle", "straight_line")
A = np.array(A_COLS).T  # (2, 4): joint torque A·t


@st.composite
def situations(draw):
    dev = Device.default()
    path = load_path(REPO / "paths" / f"{draw(st.sampled_from(PATHS))}.yaml")
    s = draw(st.floats(0.0, path.length))
    px, py = path.point_at(s)
    nx, ny = path.normal_at(s)
    off = draw(st.floats(-0.0004, 0.0004))  # within the band: the law acts whichever way the push is
    x, y = px + off * nx, py + off * ny
    if dev.reach_problem(x, y) is not None:
        x, y = px, py
    th = dev.inverse_kinematics(x, y)
    w = (draw(st.floats(-3.0, 3.0)), draw(st.floats(-3.0, 3.0)))
    f = (draw(st.floats(-20.0, 20.0)), draw(st.floats(-20.0, 20.0)))
    return dev, path, Observation(0.0, th, w, f)


def torques(law, obs, caps):
    """Each actuator's torque t_i = −c_i σ_i on the sensed slip (or impending slip) sign."""
    dirs = slip_directions(obs, kinematics(law.device, obs), law.p["slip_deadband"])
    return np.array([-c * d for c, d in zip(caps, dirs)]), dirs


@settings(max_examples=150, deadline=None)
@given(situations(), st.sampled_from([0, 1]))
def test_static_normal_resultant_vanishes(sit, clutches):
    """Brakes (and clutches, when allowed) set so that n·(F + J⁻ᵀ·A·t) = 0, where t opposes
    each actuator's slip; with the capacities saturated, every helping actuator is at c_max.
    Actuators in use all oppose the normal push; the clutches stay off in the paper's law."""
    dev, path, obs = sit
    law = make_law("direct", dev, path, {"normal_damping": 0.0, "clutches": clutches})
    caps = law.control(obs).capacities
    assert all(math.isfinite(c) and 0.0 <= c <= m for c, m in zip(caps, law.c_max))
    if not clutches:
        assert caps[2] == caps[3] == 0.0
    n = np.array(path.nearest(*dev.handle(*obs.theta)).normal)
    jac = np.array(dev.jacobian(*obs.theta))
    t, dirs = torques(law, obs, caps)
    f_act = np.linalg.solve(jac.T, A @ t)  # the actuators' static handle force J⁻ᵀ A t
    fn = float(n @ np.array(obs.force))
    resultant = fn + float(n @ f_act)
    scale = 1.0 + abs(fn)
    g = np.array([float(n @ np.linalg.solve(jac.T, A[:, i])) for i in range(4)])
    g[np.abs(g) <= 1e-9 * np.abs(g).max()] = 0.0  # an actuator whose force is tangent (round-off)
    if abs(resultant) > 1e-9 * scale:
        # not reachable: every actuator whose force could oppose the push is at full capacity
        use = 4 if clutches else 2
        for i in range(use):
            can = np.sign(g[i]) * -dirs[i] * np.sign(fn) < 0.0  # slipping with sign σ_i its torque is −c σ_i
            assert not can or caps[i] == law.c_max[i], (i, caps)
        assert abs(resultant) <= abs(fn)
    for i in range(4):
        if caps[i] > 0.0 and g[i] != 0.0:
            assert np.sign(t[i]) * np.sign(g[i]) * np.sign(fn) < 0.0  # its normal force opposes the push


@settings(max_examples=60, deadline=None)
@given(situations())
def test_dynamic_variant_cancels_the_normal_acceleration(sit):
    """dynamic = 1: n·ẍ = −v_n/T for ẍ = J M⁻¹(JᵀF − V + A t) + J̇θ̇ (the device's own formulas)."""
    dev, path, obs = sit
    law = make_law("direct", dev, path, {"dynamic": 1, "clutches": 1, "band": 0.05})
    caps = law.control(obs).capacities
    t, _ = torques(law, obs, caps)
    th, w = obs.theta, np.array(obs.omega)
    m11, mc, m22 = dev.mass_matrix(*th)
    m = np.array([[m11, mc], [mc, m22]])
    jac = np.array(dev.jacobian(*th))
    jd = np.array(dev.jacobian_dot(*th, *w))
    v = np.array(dev.centrifugal(*th, *w))
    n = np.array(path.nearest(*dev.handle(*th)).normal)
    acc = jac @ np.linalg.solve(m, jac.T @ np.array(obs.force) - v + A @ t) + jd @ w
    acc_off = jac @ np.linalg.solve(m, jac.T @ np.array(obs.force) - v) + jd @ w
    target = -float(n @ (jac @ w)) / law.p["settle_time"]
    got = float(n @ acc)
    full = all(caps[i] == law.c_max[i] for i in range(4) if caps[i] > 0.0)
    if abs(got - target) > 1e-7 * (1.0 + abs(target) + abs(float(n @ acc_off))):
        assert full and abs(got - target) <= abs(float(n @ acc_off) - target) * (1 + 1e-12)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.one_of(st.just(0.0), st.floats(0.05, 3.0), st.floats(-3.0, -0.05)), min_size=4, max_size=4),
    st.one_of(st.floats(0.1, 40.0), st.floats(-40.0, -0.1)),
    st.lists(st.floats(0.5, 6.0), min_size=4, max_size=4),
)
def test_least_norm_against_scipy(k, f, cmax):
    """The water-filling answer is scipy's constrained least-norm solution (SLSQP), or, where
    the demand exceeds the caps, every helping actuator at its cap."""
    c = np.array(least_norm_nonnegative(k, f, cmax))
    kk = np.array(k)
    assert np.all(c >= 0.0) and np.all(c <= np.array(cmax))
    assert np.all(c[kk * f <= 0.0] == 0.0)
    reach = sum(abs(ki) * m for ki, m in zip(k, cmax) if ki * f > 0.0)
    if reach < abs(f):
        assert np.allclose(c[kk * f > 0.0], np.array(cmax)[kk * f > 0.0])
        return
    assert abs(kk @ c - f) <= 1e-9 * (1.0 + abs(f))
    ref = minimize(lambda x: x @ x, np.array(cmax) / 2, jac=lambda x: 2 * x, method="SLSQP",
                   bounds=[(0.0, m) for m in cmax], constraints=[{"type": "eq", "fun": lambda x: kk @ x - f}],
                   options={"ftol": 1e-14, "maxiter": 500})  # fmt: skip
    eq = [{"type": "eq", "fun": lambda x: kk @ x - f}]
    if not ref.success:  # SLSQP gives up at some edges (a cap exactly met): the interior-point method
        ref = minimize(lambda x: x @ x, np.array(cmax) / 2, jac=lambda x: 2 * x, method="trust-constr",
                       bounds=[(0.0, m) for m in cmax], constraints=eq)  # fmt: skip
    if not ref.success:  # both can stall from the middle of the box (one helping column, e.g.
        # k = (0, 0, 0, 1.96)): SLSQP again from the clipped unconstrained least-norm point
        x0 = np.clip(kk * f / (kk @ kk), 0.0, np.array(cmax))
        ref = minimize(lambda x: x @ x, x0, jac=lambda x: 2 * x, method="SLSQP", bounds=[(0.0, m) for m in cmax],
                       constraints=eq, options={"ftol": 1e-14, "maxiter": 500})  # fmt: skip
    assert ref.success and abs(kk @ ref.x - f) < 1e-6
    assert c @ c <= ref.x @ ref.x + 1e-6


def test_passive_on_a_drag():
    """The guided drag with realistic sensors: no actuator ever does positive work."""
    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_square.yaml")
    s = Session.from_scenario(sc, law="direct")
    s.run(2000)
    assert s.ledger.violations == 0 and s.ledger.max_actuator_power <= 1e-9
