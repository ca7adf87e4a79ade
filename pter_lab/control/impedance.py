"""Passive impedance control (paper Eq. 10–13) and its active twin.

Toward the nearest path point x_d, the law wants the handle to behave as
M_x ẍ + B_x ẋ + K_x (x − x_d) = F_in (Eq. 10), with M_x = ``mass``·I, K_x a spring along the
path normal only (the hand is free to move along the path) and B_x a damper with separate
normal and tangent coefficients; write f = −B_x ẋ − K_x (x − x_d). Eq. 11–13 turn that into a
joint torque for the actuators:
ẍ = M_x⁻¹ (F_in + f),  θ̈ = J⁻¹ (ẍ − J̇ θ̇),  τ = M θ̈ + V − Jᵀ F_in
(Eq. 12 with the dot on J̇ that the paper drops). Through the device's dynamics
M θ̈ + V = τ + Jᵀ F_in this gives exactly M_x ẍ = F_in + f: Eq. 10 (needs the force sensor).

``mass = 0`` is not Eq. 10 with a massless handle: it is τ = Jᵀ f, the spring and damper
added to the device's own dynamics, no force sensor needed. The handle then obeys
Λ(θ) ẍ = F_in + f + Λ J̇ θ̇ − J⁻ᵀ V, with Λ = J⁻ᵀ M J⁻¹ the device's own configuration-dependent
apparent inertia, and its velocity-product terms (Λ J̇ θ̇ − J⁻ᵀ V, quadratic in θ̇) left
uncompensated: on the default device at |θ̇| = 1 rad/s they are 0.07–0.77 N (5–95 % over the
workspace and directions, median 0.17 N: ``benchmarks/bench_sensing.py --only-mass``),
growing with |θ̇|², comparable with the hand's force in a slow drag. The passive law hands τ
to a torque translator; ``active`` gives it to ideal joint motors instead (allowed positive
work: the baseline).
"""

from __future__ import annotations

from pter_lab.control.base import OFF, ControlOutput, Observation, Param
from pter_lab.control.common import SLIP_DEADBAND, PathLaw, jt, kinematics, solve2, translate


class Impedance(PathLaw):
    name = "impedance"
    doc = "Passive impedance control toward the nearest path point, then a torque translator."
    uses_translator = True
    params = (
        Param("stiffness", 3000.0, "N/m", "spring along the path normal", 0.0, 20000.0, 50.0),
        Param("damping", 60.0, "N·s/m", "damper along the path normal", 0.0, 500.0, 1.0),
        Param("tangent_damping", 0.0, "N·s/m", "damper along the path tangent", 0.0, 500.0, 1.0),
        Param("mass", 0.0, "kg", "apparent mass M_x of Eq. 10 (0: τ = Jᵀ f on the device's own dynamics; "
              "else at least 1e-4)", 0.0, 10.0, 0.05, least_nonzero=1e-4),  # fmt: skip
        SLIP_DEADBAND,
    )

    def desired_torque(self, obs: Observation, kin) -> tuple[float, float]:
        """The joint torque of Eq. 13 (N·m)."""
        p = self.p
        vx, vy = kin.xdot
        if self.path is not None:
            near = self.frame.at(self.path, kin.x)
            (tx, ty), (nx, ny), e = near.tangent, near.normal, near.signed_offset
            vn = vx * nx + vy * ny
            vt = vx * tx + vy * ty
            fn = -p["stiffness"] * e - p["damping"] * vn
            ft = -p["tangent_damping"] * vt
            f = (fn * nx + ft * tx, fn * ny + ft * ty)
        else:
            f = (-p["damping"] * vx, -p["damping"] * vy)
        if p["mass"] <= 0.0:
            return jt(kin.jac, f)
        fs = obs.force
        acc = ((fs[0] + f[0]) / p["mass"], (fs[1] + f[1]) / p["mass"])
        thdd = solve2(kin.jac, (acc[0] - kin.jdot_omega[0], acc[1] - kin.jdot_omega[1]))
        m11, mc, m22 = kin.mass
        ht = kin.hand_torque
        return (
            m11 * thdd[0] + mc * thdd[1] + kin.centrifugal[0] - ht[0],
            mc * thdd[0] + m22 * thdd[1] + kin.centrifugal[1] - ht[1],
        )

    def control(self, obs: Observation) -> ControlOutput:
        kin = kinematics(self.device, obs)
        return translate(self, obs, kin, self.desired_torque(obs, kin))


class Active(Impedance):
    name = "active"
    doc = "The impedance law on ideal joint motors: the active twin, allowed to inject energy."
    uses_translator = False
    passive = False
    params = tuple(q for q in Impedance.params if q.name != "slip_deadband") + (
        Param(
            "motor_limit", 6.0, "N·m", "torque limit of each motor (the passive actuators' capacity)", 0.0, 100.0, 0.1
        ),
    )

    def control(self, obs: Observation) -> ControlOutput:
        kin = kinematics(self.device, obs)
        tau = self.desired_torque(obs, kin)
        # a real motor saturates: scale the torque vector down (its direction kept)
        peak = max(abs(tau[0]), abs(tau[1]))
        limit = self.p["motor_limit"]
        motor = tau if peak <= limit else (tau[0] * limit / peak, tau[1] * limit / peak)
        return ControlOutput(OFF, tau, motor, peak <= limit, motor_torque=motor)
