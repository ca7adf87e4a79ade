"""The speed aims' reference, measured here: MuJoCo on P-TER's drive beside pter-lab (not a test).

The studies-at-scale aims are written against MuJoCo on this machine: the batch engine's
``impedance`` + ``cone`` at N ≥ 10,000 on both cores should make ≥ 20× the session-steps/s of
MuJoCo driven from a Python loop (closed loop) and ≥ 4× ``mujoco.rollout`` (C, 2 threads, open
loop), and ≥ 3,000,000 session-steps/s. This script measures all of it in one run, on one
machine state:

* MuJoCo (the ``mujoco`` extra: ``pip install -e '.[mujoco]'``, the ``mujoco-core`` wheel) on
  the bundled P-TER's drive, built as a serial 2-link arm whose mass matrix, in P-TER's
  absolute angles, is the bundled device's exactly (printed: the largest difference over random
  poses); the two brakes and the two clutches as friction losses on the four slips (θ1, θ2,
  θ1 − θ2, θ1 + θ2: two joints and two fixed tendons), the joint limits as MuJoCo limits:
  - ``mj_step`` from a Python loop, nothing else;
  - a closed loop from Python: each step the handle's position from the joint angles, a hand
    spring (300 N/m, 10 N·s/m) to a target going round a circle, its force as joint torques,
    and four friction capacities set from the error (the least a law does);
  - ``mujoco.rollout``, open loop, 10,000 initial states × 300 steps of random joint torques,
    1 and 2 threads (its outputs allocated, and its thread pool started, before the clock).
* pter-lab: ``impedance`` + ``cone``, realistic sensors, on the bundled guided square
  (``bench_batch.py``'s members): the scalar ``Session``, and the batch engine at N = 10,000
  in one process and in two processes with half the batch each; and (with numba, the ``fast``
  extra) its compiled physics kernel alone on one session step's calls, replayed: physics
  steps/s on one core, like for like with ``mujoco.rollout`` on one thread.

What a step is differs, and the figures should be read with it: MuJoCo's step is one explicit
step with a soft-constraint friction solve; pter-lab's session step is two exact physics steps
(the device's implicit midpoint and the law's Kalman prediction, each with friction decided by
optimality conditions), the coil lag, sensors with noise, the law, the translator, the energy
books and the path-error tracker.

    .venv/bin/pip install -e '.[mujoco]' && .venv/bin/python benchmarks/bench_mujoco.py
    make bench-mujoco                      # the same
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

try:
    import mujoco
    import mujoco.rollout
except ImportError:
    print("bench_mujoco.py: MuJoCo is not installed; expected the `mujoco` extra "
          "(.venv/bin/pip install -e '.[mujoco]', or make bench-mujoco)", file=sys.stderr)  # fmt: skip
    raise SystemExit(2) from None

from pter_lab.physics.device import Device

AIM_RATE = 3_000_000
AIM_CLOSED = 20.0
AIM_ROLLOUT = 4.0


def model_xml(dev: Device, capacity: float = 0.5) -> str:
    """P-TER's drive as a serial arm: joint 1 is θ1, joint 2 the elbow θ2 − θ1.

    With absolute angles the serial arm's kinetic energy is ½(I1 + m2·l1²)θ1'² + ½·I2·θ2'² +
    m2·l1·c2·cos(θ1 − θ2)·θ1'θ2' (I1, I2 about the joints, c2 link 2's centre of mass from the
    elbow), P-TER's form; so m2·l1·c2 = m12, I2 = m22, I1 = m11 − m2·l1² give its mass matrix.
    Each link is a flat body (inertia about x and y half that about z: only z turns).
    """
    m2, c2 = 0.2, dev.m12 / (0.2 * dev.l1)
    i2_cm = dev.m22 - m2 * c2 * c2
    m1, c1 = 0.3, dev.l1 / 2
    i1_cm = dev.m11 - m2 * dev.l1**2 - m1 * c1 * c1
    if min(i1_cm, i2_cm) <= 0.0:
        raise ValueError(f"{dev.source}: inertia: no serial arm of these masses has it")
    lim = dev.limits  # (rad)
    t1 = f"{lim.theta1[0]:.12g} {lim.theta1[1]:.12g}" if lim else "-3.14 3.14"
    el = f"{lim.elbow[0]:.12g} {lim.elbow[1]:.12g}" if lim else "-3.14 3.14"
    t2 = f"{lim.theta2[0]:.12g} {lim.theta2[1]:.12g}" if lim else "-6.28 6.28"
    return f"""
<mujoco model="pter-drive">
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 0"/>
  <worldbody>
    <body name="link1">
      <joint name="theta1" type="hinge" axis="0 0 1" limited="true" range="{t1}" frictionloss="{capacity}"/>
      <inertial pos="{c1} 0 0" mass="{m1}" diaginertia="{i1_cm / 2:.12g} {i1_cm / 2:.12g} {i1_cm:.12g}"/>
      <body name="link2" pos="{dev.l1} 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1" limited="true" range="{el}" frictionloss="{capacity}"/>
        <inertial pos="{c2:.12g} 0 0" mass="{m2}" diaginertia="{i2_cm / 2:.12g} {i2_cm / 2:.12g} {i2_cm:.12g}"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="theta2" limited="true" range="{t2}" frictionloss="{capacity}">
      <joint joint="theta1" coef="1"/><joint joint="elbow" coef="1"/>
    </fixed>
    <fixed name="theta1_plus_theta2" frictionloss="{capacity}">
      <joint joint="theta1" coef="2"/><joint joint="elbow" coef="1"/>
    </fixed>
  </tendon>
  <actuator>
    <motor joint="theta1" gear="1"/><motor joint="elbow" gear="1"/>
  </actuator>
</mujoco>"""


def mass_matrix_gap(dev: Device, m: mujoco.MjModel, poses: int = 50) -> float:
    """Largest |M_mujoco − M_pter| (kg·m²) over random poses, in P-TER's absolute angles."""
    d = mujoco.MjData(m)
    full = np.zeros((2, 2))
    t = np.array([[1.0, 0.0], [-1.0, 1.0]])  # q = T θ (q2 = θ2 − θ1): M_θ = Tᵀ M_q T
    worst = 0.0
    for th1, elbow in np.random.default_rng(0).uniform([-1.0, 0.5], [2.5, 2.6], (poses, 2)):
        d.qpos[:] = th1, elbow
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, full)
        c = dev.m12 * math.cos(-elbow)
        want = np.array([[dev.m11, c], [c, dev.m22]])
        worst = max(worst, float(np.abs(t.T @ full @ t - want).max()))
    return worst


def limits_deg(m: mujoco.MjModel) -> str:
    """The model's joint and tendon limits as read by MuJoCo (degrees), to set beside the device's."""
    parts = [f"{m.joint(i).name} {np.degrees(m.jnt_range[i][0]):.0f}…{np.degrees(m.jnt_range[i][1]):.0f}"
             for i in range(m.njnt)]  # fmt: skip
    parts += [f"{m.tendon(i).name} {np.degrees(m.tendon_range[i][0]):.0f}…{np.degrees(m.tendon_range[i][1]):.0f}"
              for i in range(m.ntendon) if m.tendon_limited[i]]  # fmt: skip
    return ", ".join(parts)


def start(m: mujoco.MjModel) -> mujoco.MjData:
    d = mujoco.MjData(m)
    d.qpos[:] = math.radians(60.0), math.radians(70.0)
    mujoco.mj_forward(m, d)
    return d


def bare_rate(m: mujoco.MjModel, steps: int) -> float:
    d = start(m)
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(steps):
        step(m, d)
    return steps / (time.perf_counter() - t0)


def closed_loop_rate(dev: Device, m: mujoco.MjModel, steps: int) -> float:
    """A Python loop doing the least a law does each step (module docstring)."""
    d = start(m)
    qpos, qvel, qfrc = d.qpos, d.qvel, d.qfrc_applied
    dof_loss, ten_loss = m.dof_frictionloss, m.tendon_frictionloss
    l1, l2, h, step = dev.l1, dev.l2, m.opt.timestep, mujoco.mj_step
    cos, sin = math.cos, math.sin
    t0 = time.perf_counter()
    for k in range(steps):
        th1 = qpos[0]
        th2 = th1 + qpos[1]
        w1 = qvel[0]
        w2 = w1 + qvel[1]
        c1, s1, c2, s2 = cos(th1), sin(th1), cos(th2), sin(th2)
        x, y = l1 * c1 + l2 * c2, l1 * s1 + l2 * s2
        vx, vy = -l1 * s1 * w1 - l2 * s2 * w2, l1 * c1 * w1 + l2 * c2 * w2
        ph = 1.5 * k * h
        ex, ey = 0.3 + 0.1 * cos(ph) - x, 0.35 + 0.1 * sin(ph) - y
        fx, fy = 300.0 * ex - 10.0 * vx, 300.0 * ey - 10.0 * vy
        g1, g2 = -l1 * s1 * fx + l1 * c1 * fy, -l2 * s2 * fx + l2 * c2 * fy  # torques on θ1, θ2
        qfrc[0], qfrc[1] = g1 + g2, g2  # on the joints θ1 and θ2 − θ1
        cap = min(6.0, 40.0 * math.hypot(ex, ey))
        dof_loss[0], dof_loss[1] = cap, 0.5 * cap
        ten_loss[0], ten_loss[1] = cap, 0.25 * cap
        step(m, d)
    return steps / (time.perf_counter() - t0)


def rollout_rate(m: mujoco.MjModel, threads: int, n: int, steps: int) -> float:
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    d = start(m)
    s0 = np.zeros(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, d, s0, kind)
    rng = np.random.default_rng(1)
    states = np.tile(s0, (n, 1))
    states[:, 1:3] += rng.normal(0.0, 0.05, (n, 2))  # qpos follows the time in the full state
    control = rng.normal(0.0, 0.3, (n, steps, m.nu))
    datas = [mujoco.MjData(m) for _ in range(threads)]
    # outputs allocated and touched before the clock starts (pter-lab's batch keeps no
    # trajectory either), the thread pool kept from the warm-up run of the same size
    out = np.zeros((n, steps, mujoco.mj_stateSize(m, kind)))
    sensors = np.zeros((n, steps, m.nsensordata))
    run = dict(state=out, sensordata=sensors, persistent_pool=True)
    mujoco.rollout.rollout(m, datas, states, control, **run)
    t0 = time.perf_counter()
    mujoco.rollout.rollout(m, datas, states, control, **run)
    rate = n * steps / (time.perf_counter() - t0)
    mujoco.rollout.shutdown_persistent_pool()
    return rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100_000, help="steps of each Python loop (default 100,000)")
    ap.add_argument("--members", type=int, default=10_000, help="rollouts and batch members (default 10,000)")
    args = ap.parse_args()
    if not 1_000 <= args.steps <= 10_000_000 or not 100 <= args.members <= 100_000:
        ap.error(f"--steps {args.steps} --members {args.members}: expected 1,000 … 10⁷ steps and 100 … 100,000 members")
    from bench_batch import batch_rate, kernel_times, scalar_rate, two_process_rate

    from pter_lab.batch import compiled_step

    dev = Device.default()
    m = mujoco.MjModel.from_xml_string(model_xml(dev))
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start")
    gap = mass_matrix_gap(dev, m)
    print(f"MuJoCo {mujoco.__version__}, P-TER's drive as a serial arm (Euler, 1 ms): mass matrix "
          f"against the bundled device's, largest difference {gap:.1e} kg·m² over 50 poses; limits "
          f"{limits_deg(m)} (deg; the device's: {dev.source})")  # fmt: skip
    if not gap <= 1e-12:
        raise SystemExit(f"bench_mujoco.py: the MuJoCo model is not the device's drive (mass matrix off by {gap:.3g})")
    bare = max(bare_rate(m, args.steps) for _ in range(3))
    closed = max(closed_loop_rate(dev, m, args.steps) for _ in range(3))
    print(f"  mj_step from a Python loop, nothing else: {bare:>12,.0f} steps/s (best of 3 × {args.steps:,})")
    print(f"  closed loop from Python (hand spring, capacities): {closed:>12,.0f} steps/s (best of 3 × {args.steps:,})")
    roll = {}
    for threads in (1, 2):
        roll[threads] = max(rollout_rate(m, threads, args.members, 300) for _ in range(2))
        print(f"  mujoco.rollout, open loop, {args.members:,} × 300 steps, {threads} thread{'s' * (threads > 1)}: "
              f"{roll[threads]:>12,.0f} device-steps/s (best of 2)")  # fmt: skip
    scalar = scalar_rate("impedance", "cone", 2_000)
    steps = 300
    one = batch_rate(args.members, "impedance", "cone", steps)
    two = two_process_rate(args.members, "impedance", "cone", steps)
    print("pter-lab, impedance + cone, realistic sensors (the guided square, steps 300–600):")
    print(f"  scalar Session: {scalar:>12,.0f} session-steps/s")
    print(f"  batch, N = {args.members:,}, 1 process: {one:>12,.0f} session-steps/s")
    print(f"  batch, N = {args.members:,}, 2 processes: {two:>12,.0f} session-steps/s")
    if compiled_step.enabled():  # like for like with rollout: device steps alone, one core against one thread
        calls = kernel_times(args.members)
        physics = len(calls) * args.members / sum(calls)
        print(f"  its physics kernel alone, one process: {physics:>12,.0f} physics steps/s ({len(calls)} a "
              f"session step: the device's, the Kalman prediction's; one step's calls replayed, each its best "
              f"of 7), {physics / roll[1]:.2f}× mujoco.rollout on 1 thread")  # fmt: skip
    print("against the aims (batch, 2 processes):")
    print(f"  {two / closed:6.1f}× MuJoCo's closed loop from Python (aim ≥ {AIM_CLOSED:.0f}×)")
    print(f"  {two / roll[2]:6.2f}× mujoco.rollout on 2 threads, open loop (aim ≥ {AIM_ROLLOUT:.0f}×)")
    print(f"  {two / AIM_RATE:6.1%} of {AIM_RATE:,} session-steps/s")
    print(f"  the scalar Session: {scalar / closed:.2f}× MuJoCo's closed loop from Python")
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
