"""What the default sensors tell a law: velocity noise at rest and moving, slip-sign errors.

Prints, for the bundled device's default sensors (12-bit potentiometers over 340°, 0.02° angle
noise, backward difference at 1 kHz, 40 Hz first-order low-pass):

1. the velocity noise at rest predicted by the sensor model (:func:`pter_lab.physics.sensors.
   rest_velocity_sigma`: depends on where the angle sits inside a quantisation step), next to
   the simulated one at three poses, per joint and per actuator slip s_i = a_iᵀθ̇;
2. on every bundled guided drag (the scenario's own law, realistic sensors): the RMS error of
   the sensed joint velocities and slips against the truth, and how often the sign of the
   sensed slip is wrong, binned by |true slip|;
3. per candidate deadband d: how often an actuator at rest reads |s| > d (taken for slipping,
   with a random sign), how often the direction rule gives an actuator a torque ray opposite
   to the torque it really gave, and the RMS path error of every guided drag under ``impedance``.

4. what ``impedance`` with ``mass = 0`` leaves out of Eq. 10 (the device's velocity-product
   force at 1 rad/s), the figure its documentation quotes.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_sensing.py [--quick] [--seeds N] [--only-mass] [--estimator E]

``--quick`` runs 2 s of each drag instead of the whole drag (for a look, not for the README);
``--seeds N`` averages the path errors of part 3 over N sensor-noise seeds (default 1);
``--estimator kalman`` runs parts 2 and 3 with the laws' default state estimate instead of
the sensors' own (``filter``, what docs/physics.md's figures are).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from pter_lab.control import law_class
from pter_lab.control.base import ESTIMATOR_NAMES, Observation
from pter_lab.control.common import SLIP_DEADBAND, kinematics, slip_directions
from pter_lab.physics.device import Device
from pter_lab.physics.friction import A_COLS
from pter_lab.physics.sensors import Sensors, rest_velocity_sigma, velocity_noise_gain
from pter_lab.scenario import Scenario
from pter_lab.session import Session

REPO = Path(__file__).resolve().parent.parent
NAMES = ("brake1", "brake2", "clutch_direct", "clutch_inverting")
A = np.array(A_COLS)  # rows a_i


def at_rest(dev: Device, theta: tuple[float, float], n: int, seed: int) -> np.ndarray:
    """Sensed joint velocities (n, 2) of the device held still at ``theta``."""
    s = Sensors(dev.sensors, 0.001, seed=seed)
    s.reset(theta, (0.0, 0.0))
    return np.array([s.read(theta, (0.0, 0.0), (0.0, 0.0)).omega for _ in range(n)])


def section_rest(dev: Device, n: int) -> None:
    spec = dev.sensors
    sens = Sensors(spec, 0.001)
    q = sens.quantum
    print(f"1. At rest: quantum q = {math.degrees(q):.5f}° = {q:.4e} rad, angle noise σ_n = {sens.angle_noise:.4e} rad")
    print(f"   velocity noise = σ_e · G with G = α·√(2/(2−α))/dt = {velocity_noise_gain(sens.alpha, 0.001):.1f} 1/s")
    lo, hi = rest_velocity_sigma(spec, 0.001, 0.0), rest_velocity_sigma(spec, 0.001, 0.5)
    us = np.linspace(-0.5, 0.5, 2001)
    rms = math.sqrt(np.mean([rest_velocity_sigma(spec, 0.001, u) ** 2 for u in us]))
    print(f"   per joint, model: {lo:.4f} (angle on a level) … {hi:.4f} rad/s (half-way), RMS over poses {rms:.4f}")
    print(f"   per clutch slip (two independent joints): {lo * math.sqrt(2):.4f} … {hi * math.sqrt(2):.4f} rad/s")
    print("   pose (deg)          joint σ model / sim (rad/s)              slip σ sim (rad/s): " + " ".join(NAMES))
    for k, th in enumerate([dev.inverse_kinematics(0.0, 0.40), (0.5, 2.0), (0.3, 1.2)]):
        w = at_rest(dev, th, n, seed=k)
        model = [rest_velocity_sigma(spec, 0.001, t / q - round(t / q)) for t in th]
        slips = w @ A.T
        pose = f"({math.degrees(th[0]):6.2f}, {math.degrees(th[1]):6.2f})"
        print(f"   {pose:18s}  {model[0]:.4f}/{w[:, 0].std():.4f}  {model[1]:.4f}/{w[:, 1].std():.4f}"
              f"             " + "  ".join(f"{x:.4f}" for x in slips.std(axis=0)))  # fmt: skip


def load(file: Path, estimator: str) -> Scenario:
    """A bundled drag whose law (and ``impedance``, part 3's) reads the state through
    ``estimator`` (``filter``: the sensors' own estimate, the figures of docs/physics.md; the
    laws' default is ``kalman``)."""
    sc = Scenario.from_yaml(file)
    c = sc.controller
    if "estimator" in {p.name for p in law_class(c.law).params}:
        c = dataclasses.replace(c, params={**c.params, "estimator": float(ESTIMATOR_NAMES.index(estimator))})
    return dataclasses.replace(sc, controller=c)


def trace(sc: Scenario, steps: int, law: str | None = None, deadband: float | None = None):
    """(true ω, sensed ω, impending slip signs) per step ((steps, 2), (steps, 2), (steps, 4))
    and the session after the run. The impending signs are those the translators fall back on
    inside the deadband: of a_iᵀ M⁻¹ (Jᵀ F − V) from the sensed state and force."""
    s = Session.from_scenario(sc, law=law)
    if deadband is not None:
        s.law.p["slip_deadband"] = deadband
    true, sensed, imp, torque = [], [], [], []
    for _ in range(steps):
        true.append(s.state.omega)
        fr = s.step()
        r = fr.reading
        sensed.append(r.omega)
        torque.append(fr.info.torque)
        obs = Observation(0.0, r.theta, r.omega, r.force)
        imp.append(slip_directions(obs, kinematics(s.device, obs), math.inf))
    s.torques = np.array(torque)  # type: ignore[attr-defined]
    return np.array(true), np.array(sensed), np.array(imp), s


BINS = (1e-6, 0.02, 0.05, 0.1, 0.2, 0.5, math.inf)
"""Bins of |true slip| (rad/s); below 1e-6 the actuator is stuck (its own column)."""


def section_moving(files: list[Path], quick: bool, estimator: str) -> None:
    print("\n2. Guided drags, scenario law, realistic sensors: sensed − true velocity (RMS, rad/s)")
    print(f"   {'scenario':22s} {'joint1':>7s} {'joint2':>7s} " + " ".join(f"{n:>16s}" for n in NAMES))
    all_true, all_sensed, all_imp, all_t = [], [], [], []
    for f in files:
        sc = load(f, estimator)
        steps = min(sc.steps, 2000) if quick else sc.steps
        wt, ws, wi, sess = trace(sc, steps)
        all_t.append(sess.torques)
        all_true.append(wt)
        all_sensed.append(ws)
        all_imp.append(wi)
        e = ws - wt
        se = e @ A.T
        rms = lambda x: math.sqrt(float(np.mean(x * x)))  # noqa: E731
        print(f"   {f.stem:22s} {rms(e[:, 0]):7.4f} {rms(e[:, 1]):7.4f} "
              + " ".join(f"{rms(se[:, i]):16.4f}" for i in range(4)))  # fmt: skip
    wt, ws, si = np.concatenate(all_true), np.concatenate(all_sensed), np.concatenate(all_imp)
    st, ss = wt @ A.T, ws @ A.T
    e = ss - st
    print(f"   {'all':22s} {'':7s} {'':7s} " + " ".join(f"{math.sqrt(np.mean(e[:, i] ** 2)):16.4f}" for i in range(4)))
    tq = np.concatenate(all_t)
    section_rule(st, ss, si, tq)
    print(f"\n   sensed slip sign ≠ true slip sign, by |true slip| (rad/s); {len(st)} steps × 4 actuators")
    d = SLIP_DEADBAND.default
    head = " ".join(f"[{a:g},{b:g})".rjust(11) for a, b in zip(BINS, BINS[1:]))
    print(f"   {'actuator':17s} {'stuck: >d':>11s} {head}")
    for i, name in enumerate(NAMES):
        stuck = np.abs(st[:, i]) < BINS[0]
        cells = [f"{np.mean(np.abs(ss[stuck, i]) > d):5.1%} {stuck.mean():4.0%}".rjust(11)]
        for a, b in zip(BINS, BINS[1:]):
            m = (np.abs(st[:, i]) >= a) & (np.abs(st[:, i]) < b)
            wrong = np.sign(ss[m, i]) != np.sign(st[m, i])
            cells.append(f"{wrong.mean():5.1%} {m.mean():4.0%}".rjust(11) if m.any() else "—".rjust(11))
        print(f"   {name:17s} {' '.join(cells)}")
        cells = [" " * 11]
        for a, b in zip(BINS, BINS[1:]):
            m = (np.abs(st[:, i]) >= a) & (np.abs(st[:, i]) < b)
            cells.append(f"{np.mean(si[m, i] != np.sign(st[m, i])):5.1%}".rjust(11) if m.any() else "—".rjust(11))
        print(f"   {'  impending':17s} {' '.join(cells)}")
    print("   (each cell: wrong-sign rate of the sensed slip, then the share of steps in that bin;\n"
          "   'impending': wrong-sign rate of the fallback inside the deadband, the slip the sensed hand torque\n"
          "   would start; 'stuck': how often a stuck actuator's sensed |slip| exceeds the default deadband\n"
          f"   d = {d:g} rad/s, i.e. it is taken for slipping)")  # fmt: skip
    for i, name in enumerate(NAMES):
        moving = np.abs(st[:, i]) >= BINS[0]
        below = moving & (np.abs(st[:, i]) < d)
        above = np.abs(st[:, i]) >= d
        print(f"   {name:17s} 0 < |true| < {d:g}: wrong {np.mean(np.sign(ss[below, i]) != np.sign(st[below, i])):5.1%}"
              f"   |true| ≥ {d:g}: wrong {np.mean(np.sign(ss[above, i]) != np.sign(st[above, i])):5.1%}")  # fmt: skip


CANDIDATES = (0.0, 0.02, 0.05, 0.075, 0.1, 0.125, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5)


def section_rule(st: np.ndarray, ss: np.ndarray, si: np.ndarray, tq: np.ndarray) -> None:
    """How often the direction rule with deadband d gives an actuator the wrong torque ray.

    The truth is the direction of the torque the actuator really gave in the step (the physics
    decides it: −sign(s) while slipping, against the impending slip while stuck); the rule
    takes the sensed slip sign when |sensed s| > d, else the impending slip of the sensed hand
    torque. Evaluated offline on the same steps for every d, counted per step and weighted
    by |t_i| (a wrong ray with a large torque costs more)."""
    truth = -np.sign(tq)
    ok = np.abs(tq) > 1e-9
    print("\n   direction rule vs the torque each actuator really gave (wrong share; |t|-weighted in brackets)")
    print(f"   {'d (rad/s)':>10s} " + " ".join(f"{n:>22s}" for n in NAMES))
    for d in CANDIDATES:
        cells = []
        for i in range(4):
            rule = np.where(np.abs(ss[:, i]) > d, np.sign(ss[:, i]), si[:, i])
            wrong = (rule != truth[:, i]) & ok[:, i]
            w = np.abs(tq[:, i])
            cells.append(f"{wrong.sum() / ok[:, i].sum():7.1%} [{(w * wrong).sum() / w.sum():6.1%}]")
        print(f"   {d:10.3f} " + " ".join(f"{c:>22s}" for c in cells))


def section_deadband(dev: Device, files: list[Path], quick: bool, n: int, seeds: int, estimator: str) -> None:
    print("\n3. Candidate deadbands d (rad/s)")
    w = np.concatenate([at_rest(dev, th, n, seed=10 + k) for k, th in
                        enumerate([dev.inverse_kinematics(0.0, 0.40), (0.5, 2.0), (0.3, 1.2)])])  # fmt: skip
    slips = np.abs(w @ A.T)
    cands = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5)
    print("   at rest, share of steps read as slipping (|sensed s| > d): " + " ".join(NAMES))
    for d in cands:
        print(f"   d = {d:4.2f}  " + "  ".join(f"{np.mean(slips[:, i] > d):6.2%}" for i in range(4)))
    print(f"\n   impedance + cone, RMS path error (mm) per guided drag, mean over {seeds} sensor seed(s)")
    print(f"   {'d':>6s} " + " ".join(f"{f.stem.replace('guided_', ''):>13s}" for f in files) + "   geo-mean ratio")
    first = None
    for d in cands:
        row = []
        for f in files:
            sc = load(f, estimator)
            steps = min(sc.steps, 2000) if quick else sc.steps
            errs = []
            for k in range(seeds):
                s = Session.from_scenario(dataclasses.replace(sc, seed=sc.seed + k), law="impedance")
                s.law.p["slip_deadband"] = d
                s.run(steps)
                errs.append(s.metrics(scenario=sc.name, wall_time=0.0)["path_error_m"]["rms"] * 1e3)
            row.append(sum(errs) / seeds)
        first = first or row
        ratio = math.exp(sum(math.log(x / y) for x, y in zip(row, first)) / len(row))
        print(f"   {d:6.2f} " + " ".join(f"{x:13.2f}" for x in row) + f"   {ratio:8.3f}")
    print(f"   (geo-mean ratio: geometric mean over the drags of the RMS error relative to d = {cands[0]:g})")


def section_mass_zero(dev: Device) -> None:
    """What ``impedance`` with ``mass = 0`` leaves out of Eq. 10: Λ J̇ θ̇ − J⁻ᵀ V at |θ̇| = 1 rad/s."""
    rng = np.random.default_rng(0)
    vals = []
    while len(vals) < 10_000:
        x = rng.uniform(-0.6, 0.6, 2)
        if dev.reach_problem(*x) is not None:
            continue
        th = dev.inverse_kinematics(*x)
        phi = rng.uniform(0.0, 2.0 * math.pi)
        w = np.array([math.cos(phi), math.sin(phi)])
        m11, mc, m22 = dev.mass_matrix(*th)
        ji = np.linalg.inv(np.array(dev.jacobian(*th)))
        lam = ji.T @ np.array([[m11, mc], [mc, m22]]) @ ji
        mu = lam @ np.array(dev.jacobian_dot(*th, *w)) @ w - ji.T @ np.array(dev.centrifugal(*th, *w))
        vals.append(float(np.hypot(*mu)))
    v = np.array(vals)
    p5, p50, p95 = np.percentile(v, [5, 50, 95])
    print("\n4. impedance with mass = 0 (τ = Jᵀ f): the velocity-product force left out of Eq. 10,")
    print(f"   |Λ J̇ θ̇ − J⁻ᵀ V| at |θ̇| = 1 rad/s over {len(v)} random poses and directions in the workspace:")
    print(f"   5 % {p5:.3f} N, median {p50:.3f} N, 95 % {p95:.3f} N, max {v.max():.3f} N (scales with |θ̇|²)")


def main(quick: bool = False, seeds: int = 1, only_mass: bool = False, estimator: str = "filter") -> None:
    dev = Device.default()
    n = 5000 if quick else 40000
    files = sorted((REPO / "scenarios").glob("guided_*.yaml"))
    if only_mass:
        section_mass_zero(dev)
        return
    section_rest(dev, n)
    section_moving(files, quick, estimator)
    section_deadband(dev, files, quick, n, seeds, estimator)
    section_mass_zero(dev)


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer poses and shorter drags")
    ap.add_argument("--seeds", type=int, default=1, help="sensor seeds per guided drag (docs/physics.md used 2)")
    ap.add_argument("--only-mass", action="store_true", help="only the zero-mass section")
    ap.add_argument("--estimator", choices=ESTIMATOR_NAMES, default="filter",
                    help="the laws' state estimate in parts 2 and 3 (docs/physics.md: filter, the sensors' own)")
    a = ap.parse_args()
    main(a.quick, a.seeds, a.only_mass, a.estimator)
