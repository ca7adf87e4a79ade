"""Cho, Kim & Song's *direct control* for wall following, on P-TER's brakes.

The idea (C. Cho, M. Kim, J.-B. Song, "Direct control of a passive haptic device based on
passive force manipulability ellipsoid analysis", Int. J. Control, Automation and Systems
2(2), 238–246, 2004, on a brake-actuated 2-link device): rather than approximating a desired
force (which a brake can only do on its own rays, hence jerky motion along a virtual wall),
set the brakes so that the component of the *resultant* force at the handle normal to the
wall vanishes. What the person pushes into the wall is then cancelled by the brakes and the
handle slides along it.

On P-TER, with path normal n, signed offset e and hand force F (sensed): a brake (or clutch)
i slipping with sign σ_i gives the joint torque −c_i·σ_i·a_i and, statically, the handle force
J⁻ᵀ(−c_i σ_i a_i), whose normal component is −c_i·k_i with k_i = σ_i·(J⁻¹n)·a_i. The law asks
the actuators for the normal force f = F_n + b·v_n (F_n = n·F, v_n = n·ẋ: the hand's normal
push, plus a damper ``normal_damping`` on the normal velocity, this law's one addition, so
that a normal motion already under way is taken out too), and picks the least-norm
capacities that give it:

    minimise Σ c_i²   subject to   Σ_i k_i c_i = f,   0 ≤ c_i ≤ c_max,i

(only actuators with k_i·f > 0 can help: each one then opposes the normal motion). When the
capacities can give f, the normal component of F + J⁻ᵀ·(actuator torque) − b·v_n·n is exactly
0; when they cannot, every helping actuator is at full capacity. The wall is one-sided in the
paper; a path is two-sided, so the law acts only when f pushes the handle *away* from the
path (f·e > 0) or the handle is within ``band`` of it, and leaves the handle free when the
person pushes it back. σ_i is the sensed slip sign, or the impending slip of the sensed hand
torque below the slip deadband (as the torque translators use).

``clutches = 0`` is the paper's law: brakes only. ``clutches = 1`` (an extension here, not in
the paper) lets the two clutches join the same least-norm problem.
"""

from __future__ import annotations

import math

from pter_lab.control.base import ControlOutput, Observation, Param
from pter_lab.control.common import SLIP_DEADBAND, PathLaw, kinematics, slip_directions, solve2
from pter_lab.physics.friction import A_COLS


def least_norm_nonnegative(k: list[float], f: float, cmax: list[float]) -> list[float]:
    """argmin Σ c_i² s.t. Σ k_i c_i = f, 0 ≤ c_i ≤ cmax_i (or, if infeasible, every helping c_i
    at its cap). Only entries with k_i·f > 0 are non-zero. Water-filling: c_i = min(λ·|k_i|, cmax_i)
    with the one λ ≥ 0 that meets the equation (the KKT conditions of the problem)."""
    n = len(k)
    out = [0.0] * n
    target = abs(f)
    if target == 0.0:
        return out
    helping = [i for i in range(n) if k[i] * f > 0.0]
    free = list(helping)
    remaining = target
    while free:
        s2 = sum(k[i] * k[i] for i in free)
        lam = remaining / s2 if s2 > 0.0 else math.inf  # k² underflowed: λ beyond every cap
        capped = [i for i in free if lam * abs(k[i]) >= cmax[i] or s2 == 0.0]
        if not capped:
            for i in free:
                out[i] = lam * abs(k[i])
            return out
        for i in capped:
            out[i] = cmax[i]
            remaining -= cmax[i] * abs(k[i])
            free.remove(i)
        if remaining <= 0.0:  # round-off: the caps alone already meet it
            return out
    return out


class Direct(PathLaw):
    name = "direct"
    doc = "Cho, Kim & Song's direct control: brakes cancel the normal component of the resultant handle force."
    params = (
        Param("normal_damping", 60.0, "N·s/m", "damper on the normal velocity added to the cancelled normal force",
              0.0, 500.0, 1.0),  # fmt: skip
        Param("band", 0.0005, "m", "offset within which the law acts whichever side the push is to", 0.0, 0.05, 0.0001),
        Param("clutches", 0.0, "0/1", "1: let the clutches help too (an extension of the paper's brake-only law)",
              0.0, 1.0, 1.0, whole=True),  # fmt: skip
        Param("dynamic", 0.0, "0/1", "1: cancel the normal acceleration (M⁻¹ weighted) instead of the static force",
              0.0, 1.0, 1.0, whole=True),  # fmt: skip
        Param("settle_time", 0.02, "s", "dynamic variant: time over which the normal velocity is taken out",
              0.001, 1.0, 0.001),  # fmt: skip
        SLIP_DEADBAND,
    )

    def normal_demand(self, obs: Observation, kin) -> tuple[float, float, tuple[float, float]]:
        """(f, e, q): the normal demand, the signed offset (m), and q with k_i = σ_i·q·a_i.

        Static (the paper's): f = n·F + b·v_n (N), q = J⁻¹n. Dynamic: f = n·ẍ_off + v_n/T (m/s²),
        the handle's normal acceleration with the actuators off plus the normal velocity taken
        out over T = ``settle_time``, q = M⁻¹Jᵀn (the normal acceleration per unit actuator torque)."""
        near = self.frame.at(self.path, kin.x)
        nx, ny = near.normal
        vn = nx * kin.xdot[0] + ny * kin.xdot[1]
        if self.p["dynamic"] < 0.5:
            fn = nx * obs.force[0] + ny * obs.force[1]
            return fn + self.p["normal_damping"] * vn, near.signed_offset, solve2(kin.jac, (nx, ny))
        m11, mc, m22 = kin.mass
        det = m11 * m22 - mc * mc
        (j11, j12), (j21, j22) = kin.jac
        r1, r2 = j11 * nx + j21 * ny, j12 * nx + j22 * ny  # Jᵀn
        q = ((m22 * r1 - mc * r2) / det, (-mc * r1 + m11 * r2) / det)  # M⁻¹Jᵀn
        t1 = kin.hand_torque[0] - kin.centrifugal[0]
        t2 = kin.hand_torque[1] - kin.centrifugal[1]
        acc = q[0] * t1 + q[1] * t2 + nx * kin.jdot_omega[0] + ny * kin.jdot_omega[1]
        return acc + vn / self.p["settle_time"], near.signed_offset, q

    def gains(self, obs: Observation, kin, q: tuple[float, float]) -> tuple[list[float], tuple[float, ...]]:
        """k_i = σ_i·q·a_i per actuator (0 for clutches unless allowed), and the signs σ."""
        q1, q2 = q
        dirs = slip_directions(obs, kin, self.p["slip_deadband"])
        use = 4 if self.p["clutches"] >= 0.5 else 2
        tiny = 1e-12 * (abs(q1) + abs(q2))  # round-off of an actuator whose force is tangent
        k = []
        for i, (a1, a2) in enumerate(A_COLS):
            g = q1 * a1 + q2 * a2
            k.append(dirs[i] * g if i < use and abs(g) > tiny else 0.0)
        return k, dirs

    def control(self, obs: Observation) -> ControlOutput:
        if self.path is None:
            return ControlOutput((0.0, 0.0, 0.0, 0.0))
        kin = kinematics(self.device, obs)
        f, e, q = self.normal_demand(obs, kin)
        if f * e < 0.0 and abs(e) > self.p["band"]:  # the push is back toward the path: leave it free
            return ControlOutput((0.0, 0.0, 0.0, 0.0), extra={"normal_demand": f, "acting": 0.0})
        k, _ = self.gains(obs, kin, q)
        c = least_norm_nonnegative(k, f, list(self.c_max))
        residual = f - sum(ki * ci for ki, ci in zip(k, c))
        return ControlOutput(
            (c[0], c[1], c[2], c[3]), extra={"normal_demand": f, "acting": 1.0, "normal_residual": residual}
        )
