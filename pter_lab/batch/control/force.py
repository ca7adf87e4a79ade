"""Passive force control (paper Eq. 1), batched: the scalar :mod:`pter_lab.control.force`
for N members."""

from __future__ import annotations

import numpy as np

from pter_lab.batch import pymath
from pter_lab.batch.control.base import BatchControlOutput
from pter_lab.batch.control.common import BatchPathLaw, kinematics, solve2, translate
from pter_lab.control.force import ForceControl


class BatchForceControl(BatchPathLaw):
    scalar = ForceControl

    def nominal_speed(self) -> np.ndarray:
        """|v0| of every member (m/s): its ``speed``, or (−1) its path file's speed, else the
        scalar law's fallback (``ForceControl.nominal_speed`` decides, member by member)."""
        v = self.p["speed"]
        paths = self.path if isinstance(self.path, (list, tuple)) else [self.path] * self.n
        fallback = np.array([self.scalar.nominal_speed(_Probe(-1.0, q)) for q in paths])
        return np.where(v >= 0.0, v, fallback)

    def control(self, t, theta, omega, force) -> BatchControlOutput:
        kin = kinematics(self.device, theta, omega, force)
        p = self.p
        fx, fy = force[:, 0], force[:, 1]
        tx, ty, nx, ny, e = self.path_frame(kin)
        ft = fx * tx + fy * ty
        fn = fx * nx + fy * ny
        # members without a path have no tangent: v0 = 0
        speed = np.where(self.frame.has, self.nominal_speed(), 0.0)
        beta = p["nominal_follows_push"]
        v0 = speed * ((1.0 - beta) + beta * pymath.tanh(ft / 2.0))
        vt = p["tangent_accommodation"] * ft + v0
        vn = p["normal_accommodation"] * fn - p["return_gain"] * e
        wd = solve2(kin.jac, (vt * tx + vn * nx, vt * ty + vn * ny))
        m11, mc, m22 = kin.mass
        e1, e2 = omega[:, 0] - wd[0], omega[:, 1] - wd[1]
        k = 1.0 / p["time_constant"]
        tau = (-k * (m11 * e1 + mc * e2), -k * (mc * e1 + m22 * e2))
        return translate(self, omega, kin, tau)


class _Probe:
    """Just enough of a scalar ``ForceControl`` for its ``nominal_speed`` to answer."""

    def __init__(self, speed: float, path) -> None:
        self.p = {"speed": speed}
        self.path = path
