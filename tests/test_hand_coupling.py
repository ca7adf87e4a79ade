"""The hand's spring-damper is held over each step (the force of the step's start): a sampled
spring, its impulse applied at once, books more human work than any spring could give unless
damping ≥ stiffness·dt, and the held force is stable only below (k·dt² + 2·b·dt)/m = 4
(files may use half of that, m the handle's least effective mass over the poses the device
allows). Files that ask for more are refused; run anyway (through the Python API, which does
not check), such a hand books work no spring could give, or is unstable."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.cli import main
from pter_lab.errors import InputError
from pter_lab.physics.device import Device
from pter_lab.physics.hand import check_coupling_step
from tools.hand_coupling import ACCEPTED, REFUSED, pull, pull_books


def _true_least_mass(dev: Device, n: int = 121) -> float:
    """min over a grid of the poses its limits allow of λmin(Λ), Λ = J⁻ᵀ M J⁻¹ (kg), numpy's own
    algebra."""
    best = math.inf
    for t1 in np.linspace(-math.pi, math.pi, n):
        for d in np.linspace(-math.pi, math.pi, n)[1:-1]:
            if abs(math.sin(d)) < 1e-9 or (dev.limits is not None and dev.limits.problem(t1, t1 + d) is not None):
                continue
            m11, m12, m22 = dev.mass_matrix(t1, t1 + d)
            jac = np.array(dev.jacobian(t1, t1 + d))
            lam = np.linalg.inv(jac @ np.linalg.inv(np.array([[m11, m12], [m12, m22]])) @ jac.T)
            best = min(best, np.linalg.eigvalsh(lam)[0])
    return best


@settings(max_examples=25, deadline=None)
@given(l1=st.floats(0.1, 0.5), l2=st.floats(0.1, 0.5), m11=st.floats(0.005, 0.2), m22=st.floats(0.005, 0.2),
       rho=st.floats(-0.95, 0.95), limited=st.booleans())  # fmt: skip
def test_least_handle_mass_is_a_lower_bound_over_every_pose(l1, l2, m11, m22, rho, limited):
    """No pose of a grid gives less (the grid's own algebra may differ from the closed form by
    round-off where the least mass does not depend on the pose: hence 1e-9)."""
    dev = dataclasses.replace(Device.default(), l1=l1, l2=l2, m11=m11, m22=m22, m12=rho * math.sqrt(m11 * m22))
    if not limited:
        dev = dataclasses.replace(dev, limits=None)
    bound = dev.least_handle_mass()
    assert 0.0 < bound <= _true_least_mass(dev, 61) * (1 + 1e-9)


def test_least_handle_mass_of_the_bundled_device():
    """Within its elbow limits (25°–155°) the least mass is at |cos δ| = cos 25°; without limits
    at |cos δ| = 1. It is the least over the poses, not a bound below it: a fine grid comes
    within 0.2 % of it from above. A strongly coupled device (|m12| = 0.999·√(m11·m22)), whose
    joint inertia is nearly singular, still has a handle of finite least mass."""
    dev = Device.default()
    assert dev.least_handle_mass() == pytest.approx(0.360894, abs=1e-6)
    assert dev.least_handle_mass() <= _true_least_mass(dev, 241) <= dev.least_handle_mass() * 1.002
    free = dataclasses.replace(dev, limits=None)
    assert free.least_handle_mass() == pytest.approx(0.350617, abs=1e-6)
    assert free.least_handle_mass() <= _true_least_mass(free, 241) <= free.least_handle_mass() * 1.002
    # decoupled (m12 = 0): λ solves (m11 − λl1²)(m22 − λl2²) = c²·λ²l1²l2², c = cos 25°
    dec = Device.load("decoupled")
    lam = dec.least_handle_mass()
    c = math.cos(math.radians(25))
    assert (dec.m11 - lam * dec.l1**2) * (dec.m22 - lam * dec.l2**2) == pytest.approx((c * lam * dec.l1 * dec.l2) ** 2)
    assert lam < min(dec.m11 / dec.l1**2, dec.m22 / dec.l2**2)  # the smaller root
    coupled = dataclasses.replace(dev, m12=0.0519)
    assert coupled.least_handle_mass() <= _true_least_mass(coupled, 241) <= coupled.least_handle_mass() * 1.01
    loose = dataclasses.replace(coupled, limits=None)
    assert 0.05 < loose.least_handle_mass() <= _true_least_mass(loose, 61)


@pytest.mark.parametrize("stiffness, damping, dt", ACCEPTED)  # the bundled hand, then near each edge
def test_an_accepted_coupling_gives_no_more_than_a_spring_can(stiffness, damping, dt):
    check_coupling_step((stiffness,) * 2, (damping,) * 2, Device.default().least_handle_mass(), dt, "t", "hand")
    assert pull(stiffness, damping, dt) < 1.0


@pytest.mark.parametrize("stiffness, damping, dt", REFUSED)
def test_a_refused_coupling_books_work_no_spring_could(stiffness, damping, dt, tmp_path, capsys):
    booked, kept = pull_books(stiffness, damping, dt)
    assert booked > 1.05
    if (stiffness * dt**2 + 2 * damping * dt) / Device.default().least_handle_mass() < 4.0:
        assert kept < 1.0  # stable: the device kept less than a spring gives; the excess is the steps'
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"version": 1, "duration": 1.0, "dt": dt, "start": {"handle": [0.0, 0.4]},
                                 "hand": {"stiffness": stiffness, "damping": damping,
                                          "targets": [{"t": 0.0, "at": [0.01, 0.4]}]}}), encoding="utf-8")  # fmt: skip
    assert main(["run", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "s.yaml: hand.damping: found" in err and "Traceback" not in err


def test_the_stability_limit_is_named_by_the_damping_the_larger_term():
    """Given damping ≥ stiffness·dt, 2·damping·dt is the larger term of the limit."""
    m = Device.default().least_handle_mass()
    with pytest.raises(InputError, match=r"hand.damping: found 400 N·s/m with stiffness 300000 N/m at dt = 0.001 s, "
                                         r"expected stiffness·dt² \+ 2·damping·dt <= 0.722 kg"):  # fmt: skip
        check_coupling_step((3e5, 3e5), (400.0, 400.0), m, 0.001, "s.yaml", "hand")
    check_coupling_step((1e5, 1e5), (100.0, 310.0), m, 0.001, "s.yaml", "hand")  # 0.1 + 0.62 <= 0.722


def test_the_stability_limit_is_where_a_held_force_on_a_mass_diverges():
    """(k·dt² + 2·b·dt)/m < 4: the held force on a free mass m is a symplectic Euler step with
    an explicit damper, u' = (1 − B)·u − K·x, x' = x + u' (u = v·dt; K = k·dt²/m, B = b·dt/m),
    whose eigenvalues leave the unit circle where K + 2B crosses 4."""
    for kk, bb in ((0.5, 1.7), (2.0, 0.99), (3.9, 0.0), (0.1, 1.9)):
        for margin, stable in ((-1e-3, True), (1e-3, False)):
            scale = (4.0 + margin) / (kk + 2 * bb)
            k, b = kk * scale, bb * scale
            rho = max(abs(np.linalg.eigvals(np.array([[1 - k, 1 - b], [-k, 1 - b]]))))
            assert (rho < 1.0) == stable, (kk, bb, margin, rho)


def test_a_user_s_arm_and_a_population_are_checked_too(tmp_path, capsys):
    """A scenario's follower and a study's population (its stiffest arm against its least
    damped one) meet the same conditions, named by their fields."""
    f = tmp_path / "u.yaml"
    f.write_text(yaml.safe_dump({"version": 1, "duration": 1.0, "dt": 0.05, "path": str(_PATH),
                                 "start": {"handle": [-0.1, 0.4]}, "user": {"model": "follower"}}),
                 encoding="utf-8")  # fmt: skip
    assert main(["run", str(f)]) == 2
    assert "u.yaml: user.params.damping: found 8 N·s/m with stiffness 350 N/m at dt = 0.05 s" in capsys.readouterr().err
    # the default population: its least damping (4 N·s/m) against its largest stiffness (600 N/m)
    study = tmp_path / "st.yaml"
    study.write_text(yaml.safe_dump({"version": 1, "paths": [str(_PATH)], "users": 2, "duration": 1.0, "dt": 0.01,
                                     "conditions": [{"law": "free"}]}), encoding="utf-8")  # fmt: skip
    assert main(["study", str(study), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "st.yaml: population.params.damping: found 4 N·s/m with stiffness 600 N/m at dt = 0.01 s" in err


_PATH = __import__("pathlib").Path(__file__).resolve().parent.parent / "paths" / "straight_line.yaml"


def test_the_lab_refuses_a_simulated_user_s_scenario_whose_step_its_live_hand_cannot_meet(tmp_path):
    """`serve --scenario` on a simulated user's scenario: after the user's run the lab's live
    hand (the default 400 N/m, 6 N·s/m) drags at the scenario's dt, and its recordings are
    scenarios with that hand: at 18 ms none would load. Refused at start, naming the dt."""
    import subprocess
    import sys

    f = tmp_path / "u.yaml"
    f.write_text(yaml.safe_dump({"version": 1, "duration": 0.5, "dt": 0.018, "path": str(_PATH),
                                 "start": {"handle": [-0.1, 0.4]}, "user": {"model": "follower"}}),
                 encoding="utf-8")  # fmt: skip
    assert main(["run", str(f)]) == 0  # the user's own arm (350 N/m, 8 N·s/m) meets 18 ms
    done = subprocess.run([sys.executable, "-m", "pter_lab.cli", "serve", "--scenario", str(f), "--port", "0"],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "u.yaml: dt: found 0.018 s, expected a step at which the lab's live hand (400 N/m, 6 N·s/m" in done.stderr


def test_a_hand_without_targets_is_not_checked_in_a_run_but_is_in_the_lab(tmp_path):
    """A hand with no targets holds nothing (its spring never acts): a coast at dt = 20 ms runs
    with the default hand, which that step would refuse once it has a target; the lab, where
    the same hand is the one the mouse drags, refuses the scenario at start, naming the dt."""
    import subprocess
    import sys

    coast = {"version": 1, "duration": 0.5, "dt": 0.02, "controller": {"law": "free"},
             "start": {"handle": [0.0, 0.4], "joint_velocity_deg_s": [20.0, -10.0]}}  # fmt: skip
    f = tmp_path / "coast.yaml"
    f.write_text(yaml.safe_dump(coast), encoding="utf-8")
    assert main(["run", str(f)]) == 0
    held = tmp_path / "held.yaml"
    held.write_text(yaml.safe_dump({**coast, "hand": {"targets": [{"t": 0.0, "at": [0.0, 0.4]}]}}), encoding="utf-8")
    with pytest.raises(InputError, match="held.yaml: hand.damping: found 6 N·s/m with stiffness 400 N/m at dt = 0.02"):
        from pter_lab.scenario import Scenario

        Scenario.from_yaml(held)
    done = subprocess.run([sys.executable, "-m", "pter_lab.cli", "serve", "--scenario", str(f), "--port", "0"],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "coast.yaml: dt: found 0.02 s, expected a step at which the lab's live hand (400 N/m, 6 N·s/m, the " \
           "one you drag with) meets the step" in done.stderr


def test_the_lab_s_play_scenario_checks_the_hand_the_mouse_drags_with(make_lab, tmp_path):
    """*Play scenario* on a scenario whose hand has no targets: the mouse drags with that hand,
    which the file did not check; at dt = 20 ms a recording of the drag would not load. Refused
    (the panel says "Scenario not started"), as `serve --scenario` refuses it at start."""
    lab = make_lab(law="free")
    f = tmp_path / "coast.yaml"
    f.write_text(yaml.safe_dump({"version": 1, "duration": 0.5, "dt": 0.02, "controller": {"law": "free"},
                                 "start": {"handle": [0.0, 0.4]}}), encoding="utf-8")  # fmt: skip
    with pytest.raises(InputError, match="coast.yaml: dt: found 0.02 s, expected a step at which the lab's live hand"):
        lab.play_scenario(f)
    assert lab.runner.snapshot.session.dt == 0.001  # the live session goes on
