"""Device model: kinematics, inverse kinematics, inertia from bodies, device files."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.errors import InputError
from pter_lab.physics.device import Bodies, Body, Device


@pytest.fixture(scope="module")
def dev() -> Device:
    return Device.default()


def test_bundled_devices_load(dev):
    assert (dev.l1, dev.l2, dev.m11, dev.m22, dev.m12) == (0.30, 0.30, 0.060, 0.045, 0.012)
    assert Device.load("decoupled").m12 == 0.0
    assert dev.handle(*dev.inverse_kinematics(0.0, 0.40)) == pytest.approx((0.0, 0.40), abs=1e-15)


@settings(max_examples=200, deadline=None)
@given(st.floats(0.14, 0.58), st.floats(0.0, 2 * math.pi))
def test_inverse_kinematics_round_trip(dev, r, phi):
    x, y = r * math.cos(phi), r * math.sin(phi)
    if dev.reach_problem(x, y) is not None:
        with pytest.raises(InputError):
            dev.inverse_kinematics(x, y)
        return
    th = dev.inverse_kinematics(x, y)
    assert dev.handle(*th) == pytest.approx((x, y), abs=1e-12)
    assert dev.limits.problem(*th) is None
    # l1 = l2: r = 2L cos(δ/2), polar angle (θ1 + θ2)/2
    assert r == pytest.approx(2 * 0.3 * math.cos((th[1] - th[0]) / 2), abs=1e-12)


def test_jacobians_match_finite_differences(dev):
    rng = np.random.default_rng(0)
    for _ in range(50):
        th = rng.uniform(-1, 3, 2)
        w = rng.normal(0, 2, 2)
        J = np.array(dev.jacobian(*th))
        eps = 1e-7
        for j in range(2):
            d = np.zeros(2)
            d[j] = eps
            fd = (np.array(dev.handle(*(th + d))) - np.array(dev.handle(*(th - d)))) / (2 * eps)
            np.testing.assert_allclose(J[:, j], fd, atol=1e-8)
        Jd = np.array(dev.jacobian_dot(*th, *w))
        fd = (np.array(dev.jacobian(*(th + eps * w))) - np.array(dev.jacobian(*(th - eps * w)))) / (2 * eps)
        np.testing.assert_allclose(Jd, fd, atol=1e-7)


def test_outside_the_workspace_is_a_clear_error(dev):
    with pytest.raises(InputError, match="outside the reach"):
        dev.inverse_kinematics(0.7, 0.0)
    with pytest.raises(InputError, match="elbow"):
        dev.inverse_kinematics(0.0, 0.59)  # reachable only with the elbow straighter than 25°


def _numeric_kinetic_energy(b: Bodies, l1: float, l2: float, th, w) -> float:
    """Kinetic energy by differentiating body positions numerically (an independent route)."""

    def poses(t):
        a1, a2 = th[0] + w[0] * t, th[1] + w[1] * t
        u = lambda a: np.array([math.cos(a), math.sin(a)])  # noqa: E731
        elbow = l1 * u(a1)
        tip2 = b.link2_length * u(a2)
        return [
            (b.link1, b.link1.com * u(a1), a1),
            (b.link2, b.link2.com * u(a2), a2),
            (b.forearm, elbow + b.forearm.com * u(a2), a2),
            (b.coupler, tip2 + b.coupler.com * u(a1), a1),
            (Body(b.handle_mass, 0.0, 0.0), elbow + l2 * u(a2), a2),
        ]

    eps = 1e-6
    ke = 0.5 * (b.rotor1 * w[0] ** 2 + b.rotor2 * w[1] ** 2)
    for (body, p1, a1), (_, p0, a0) in zip(poses(eps), poses(-eps)):
        v = (p1 - p0) / (2 * eps)
        om = (a1 - a0) / (2 * eps)
        ke += 0.5 * body.mass * v @ v + 0.5 * body.inertia * om**2
    return ke


def test_inertia_constants_from_bodies_match_a_numerically_assembled_kinetic_energy():
    b = Bodies(
        link1=Body(0.40, 0.12, 0.004),
        link2=Body(0.25, 0.03, 0.0008),
        link2_length=0.08,
        forearm=Body(0.30, 0.10, 0.003),
        coupler=Body(0.15, 0.15, 0.0012),
        handle_mass=0.2,
        rotor1=0.002,
        rotor2=0.0015,
    )
    m11, m22, m12 = b.constants(0.30, 0.30)
    rng = np.random.default_rng(1)
    for _ in range(20):
        th = rng.uniform(-1, 3, 2)
        w = rng.normal(0, 3, 2)
        c = m12 * math.cos(th[0] - th[1])
        ke = 0.5 * (m11 * w[0] ** 2 + 2 * c * w[0] * w[1] + m22 * w[1] ** 2)
        assert ke == pytest.approx(_numeric_kinetic_energy(b, 0.30, 0.30, th, w), rel=1e-8)


@pytest.mark.parametrize(
    "old, new, field",
    [
        ("brake1:           {max_torque: 6.0,", "brake1:           {max_torque: -6.0,", "actuators.brake1.max_torque"),
        (
            "time_constant: 0.015, residual: 0.01}\n  brake2",
            "time_constant: -1, residual: 0.01}\n  brake2",
            "actuators.brake1.time_constant",
        ),
        (
            "  clutch_inverting: {max_torque: 6.0, time_constant: 0.015, residual: 0.01}\n",
            "",
            "actuators.clutch_inverting",
        ),
        ("  brake2:           {max_torque: 6.0,", "  brake_2:          {max_torque: 6.0,", "actuators.brake_2"),
    ],
)
def test_bad_actuators_name_the_field(tmp_path, old, new, field):
    text = open(Device.default().source).read()
    assert old in text
    f = tmp_path / "bad.yaml"
    f.write_text(text.replace(old, new, 1))
    with pytest.raises(InputError) as e:
        Device.from_yaml(f)
    assert str(f) in str(e.value) and field in str(e.value)


def test_negative_body_mass_is_rejected(tmp_path):
    f = tmp_path / "dev.yaml"
    text = (
        open(Device.default().source)
        .read()
        .replace(
            "inertia: {m11: 0.060, m22: 0.045, m12: 0.012}    # kg m^2",
            "bodies: {link1: {mass: -0.4, com: 0.1, inertia: 0.01}}",
        )
    )
    f.write_text(text)
    with pytest.raises(InputError, match=r"bodies\.link1\.mass.*>= 0"):
        Device.from_yaml(f)


def test_a_device_file_with_bodies(tmp_path):
    f = tmp_path / "dev.yaml"
    f.write_text(
        """version: 1
name: bodies
links: {l1: 0.3, l2: 0.3}
bodies:
  link1: {mass: 0.4, com: 0.12, inertia: 0.004}
  link2: {mass: 0.25, com: 0.03, inertia: 0.0008, length: 0.08}
  forearm: {mass: 0.3, com: 0.1, inertia: 0.003}
  coupler: {mass: 0.15, com: 0.15, inertia: 0.0012}
  handle_mass: 0.2
  rotor_inertia: {theta1: 0.002, theta2: 0.0015}
joint_limits_deg: none
actuators:
  brake1: {max_torque: 5}
  brake2: {max_torque: 5}
  clutch_direct: {max_torque: 5}
  clutch_inverting: {max_torque: 5}
"""
    )
    d = Device.from_yaml(f)
    assert d.limits is None and d.m12 == pytest.approx(0.3 * 0.3 * 0.1 + 0.15 * 0.08 * 0.15 + 0.2 * 0.09)


@pytest.mark.parametrize(
    "patch, field",
    [
        ("links: {l1: -0.3, l2: 0.3}", "links.l1"),
        ("links: {l1: 0.3, l2: 0.3, l3: 1}", "links.l3"),
        ("inertia: {m11: 0.06, m22: 0.045, m12: 0.2}", "inertia"),
        ("inertia: {m11: zero, m22: 0.045, m12: 0.0}", "inertia.m11"),
        ("colour: red", "colour"),
        ("joint_limits_deg: {theta1: [10, -10], theta2: [30, 240], elbow: [25, 155]}", "joint_limits_deg.theta1"),
        # the open ranges the message names: an elbow stop at 0 or 180 deg is a pose with aligned links
        ("joint_limits_deg: {theta1: [-60, 150], theta2: [30, 240], elbow: [0, 155]}", "joint_limits_deg.elbow"),
        ("joint_limits_deg: {theta1: [-60, 150], theta2: [30, 240], elbow: [25, 180]}", "joint_limits_deg.elbow"),
        ("joint_limits_deg: {theta1: [-60, 150], theta2: [30, 240], elbow: [-180, -20]}", "joint_limits_deg.elbow"),
    ],
)
def test_bad_device_files_name_the_field(tmp_path, patch, field):
    base = Device.default().source and open(Device.default().source).read()
    key = patch.split(":")[0]
    lines = [ln for ln in base.splitlines() if not ln.startswith(key + ":")]
    f = tmp_path / "bad.yaml"
    f.write_text("\n".join(lines + [patch]) + "\n")
    with pytest.raises(InputError) as e:
        Device.from_yaml(f)
    assert str(f) in str(e.value) and field in str(e.value)


@pytest.mark.parametrize(("m11", "m22", "m12", "ok"), [
    ("1.0e-6", "1.0e-6", "-0.999e-6", True),  # exactly at the bound, written as a decimal: accepted
    ("100", "100", "99.9", True),
    ("0.06", "0.045", "0.0519", True),
    ("1.0e-6", "1.0e-6", "0.99901e-6", False),  # above it
    ("100", "100", "99.91", False),
])  # fmt: skip
def test_the_coupling_bound_holds_at_its_written_value(tmp_path, m11, m22, m12, ok):
    text = open(Device.default().source).read()
    old = next(line for line in text.splitlines() if line.startswith("inertia:"))
    f = tmp_path / "dev.yaml"
    f.write_text(text.replace(old, f"inertia: {{m11: {m11}, m22: {m22}, m12: {m12}}}", 1))
    if ok:
        Device.from_yaml(f)
    else:
        with pytest.raises(InputError, match=r"inertia.m12: .*expected \|m12\| <= 0.999"):
            Device.from_yaml(f)
