"""Passive impedance control (paper Eq. 10–13) and its active twin, batched: the scalar
:mod:`pter_lab.control.impedance` for N members (each its own stiffness, damping, mass…)."""

from __future__ import annotations

import numpy as np

from pter_lab.batch.control.base import BatchControlOutput
from pter_lab.batch.control.common import BatchPathLaw, Kinematics, Pair, jt, kinematics, solve2, translate
from pter_lab.control.impedance import Active, Impedance


class BatchImpedance(BatchPathLaw):
    scalar = Impedance

    def desired_torque(self, force: np.ndarray, kin: Kinematics) -> Pair:
        """The joint torque of Eq. 13 (N·m) of every member."""
        p = self.p
        vx, vy = kin.xdot
        if self.frame.any:
            tx, ty, nx, ny, e = self.path_frame(kin)
            vn = vx * nx + vy * ny
            vt = vx * tx + vy * ty
            fn = -p["stiffness"] * e - p["damping"] * vn
            ft = -p["tangent_damping"] * vt
            f0, f1 = fn * nx + ft * tx, fn * ny + ft * ty
            h = self.frame.has
            if not h.all():
                f0 = np.where(h, f0, -p["damping"] * vx)
                f1 = np.where(h, f1, -p["damping"] * vy)
        else:
            f0, f1 = -p["damping"] * vx, -p["damping"] * vy
        tau = jt(kin.jac, (f0, f1))
        mass = p["mass"]
        heavy = mass > 0.0
        if heavy.any():
            ms = np.where(heavy, mass, 1.0)  # members with mass 0 keep Jᵀf (their values here unused)
            acc = ((force[:, 0] + f0) / ms, (force[:, 1] + f1) / ms)
            thdd = solve2(kin.jac, (acc[0] - kin.jdot_omega[0], acc[1] - kin.jdot_omega[1]))
            m11, mc, m22 = kin.mass
            ht = kin.hand_torque
            tau = (
                np.where(heavy, m11 * thdd[0] + mc * thdd[1] + kin.centrifugal[0] - ht[0], tau[0]),
                np.where(heavy, mc * thdd[0] + m22 * thdd[1] + kin.centrifugal[1] - ht[1], tau[1]),
            )
        return tau

    def control(self, t, theta, omega, force) -> BatchControlOutput:
        kin = kinematics(self.device, theta, omega, force)
        return translate(self, omega, kin, self.desired_torque(force, kin))


def motor_torque(t0: np.ndarray, t1: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ideal motor torques (N, 2) (N·m) for the wanted joint torques t0, t1, scaled together so
    that the larger stays within ``limit`` (N,); and (N,) whether they were within it already."""
    peak = np.maximum(np.abs(t0), np.abs(t1))
    ok = peak <= limit
    with np.errstate(divide="ignore", invalid="ignore"):
        motor = np.stack((np.where(ok, t0, t0 * limit / peak), np.where(ok, t1, t1 * limit / peak)), axis=1)
    return motor, ok


class BatchActive(BatchImpedance):
    scalar = Active

    def control(self, t, theta, omega, force) -> BatchControlOutput:
        kin = kinematics(self.device, theta, omega, force)
        t0, t1 = self.desired_torque(force, kin)
        motor, ok = motor_torque(t0, t1, self.p["motor_limit"])
        return BatchControlOutput(np.zeros((self.n, 4)), np.stack((t0, t1), axis=1), motor, ok, motor_torque=motor)
