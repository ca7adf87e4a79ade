"""Passive force control (paper Eq. 1): v = A·f + v0.

The wanted handle velocity is the sensed hand force through an accommodation matrix A,
given in the path frame (large along the tangent, small across it), plus a nominal velocity
v0 along the tangent, plus a small return term toward the path (without it, errors that
the velocity law lets through are never undone).

By default v0 is Eq. 1's as written: a fixed velocity of magnitude ``speed`` along the path
tangent, in the path's own direction (increasing arc length), whatever the hand does; at
zero force the law wants v = v0. ``nominal_follows_push = 1`` is a variant that is not in the
paper: v0 = speed·tanh(f_t / 2 N)·t, which vanishes at zero tangential force f_t and points
the way the hand pushes along the path (so a path can be walked both ways); values between 0
and 1 blend the two. Without a path there is no tangent and v0 = 0. The velocity error is removed with a
joint-space time constant: τ = −M (θ̇ − J⁻¹ v) / T, handed to a torque translator. A passive
device can only slow the hand down or turn its motion, so v is reached only where that is
enough.
"""

from __future__ import annotations

import math

from pter_lab.control.base import ControlOutput, Observation, Param
from pter_lab.control.common import SLIP_DEADBAND, PathLaw, kinematics, solve2, translate


class ForceControl(PathLaw):
    name = "force"
    doc = "Passive force control v = A f + v0 (Eq. 1: accommodation in the path frame, v0 along it), then a translator."
    uses_translator = True
    params = (
        Param("tangent_accommodation", 0.05, "m/(N·s)", "A along the path tangent", 0.0, 1.0, 0.005),
        Param("normal_accommodation", 0.0, "m/(N·s)", "A across the path", 0.0, 1.0, 0.005),
        Param(
            "speed",
            -1.0,
            "m/s",
            "nominal speed |v0| along the tangent (−1: the path file's speed, else 0.10)",
            -1.0,
            1.0,
            0.01,
            flag="the path file's speed",
        ),  # fmt: skip
        Param(
            "nominal_follows_push",
            0.0,
            "0–1",
            "0: Eq. 1, fixed v0 along the path's direction; 1: v0 = speed·tanh(f_t/2 N), the push's way",
            0.0,
            1.0,
            1.0,
        ),  # fmt: skip
        Param("return_gain", 40.0, "1/s", "velocity back toward the path per metre of error", 0.0, 100.0, 0.5),
        Param("time_constant", 0.003, "s", "time constant of the velocity error", 0.001, 1.0, 0.001),
        SLIP_DEADBAND,
    )

    def nominal_speed(self) -> float:
        v = self.p["speed"]
        if v >= 0.0:  # (else −1: no other negative value is taken)
            return v
        return getattr(self.path, "speed", None) or 0.10

    def control(self, obs: Observation) -> ControlOutput:
        kin = kinematics(self.device, obs)
        p = self.p
        fx, fy = obs.force
        if self.path is not None:
            near = self.frame.at(self.path, kin.x)
            (tx, ty), (nx, ny), e = near.tangent, near.normal, near.signed_offset
            speed = self.nominal_speed()
        else:
            tx, ty, nx, ny, e, speed = 1.0, 0.0, 0.0, 1.0, 0.0, 0.0
        ft = fx * tx + fy * ty
        fn = fx * nx + fy * ny
        # Eq. 1: v0 fixed along the path's direction; the variant: the way the hand pushes (tanh over ~2 N)
        beta = p["nominal_follows_push"]
        v0 = speed * ((1.0 - beta) + beta * math.tanh(ft / 2.0))
        vt = p["tangent_accommodation"] * ft + v0
        vn = p["normal_accommodation"] * fn - p["return_gain"] * e
        v = (vt * tx + vn * nx, vt * ty + vn * ny)
        wd = solve2(kin.jac, v)
        m11, mc, m22 = kin.mass
        e1, e2 = obs.omega[0] - wd[0], obs.omega[1] - wd[1]
        k = 1.0 / p["time_constant"]
        tau = (-k * (m11 * e1 + mc * e2), -k * (mc * e1 + m22 * e2))
        return translate(self, obs, kin, tau)
