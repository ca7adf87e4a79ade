"""One physics step of P-TER: coil lag, hand and motor impulses, friction and joint stops.

The integrator is the midpoint-rule *variational* integrator in momentum form, which
reduces to the design's scheme (DESIGN.md §3) exactly when m12 = 0:

    p_k        = M(θ_k) ω_k                                      (node momentum)
    q̄          = θ_k + h·v/2,  M̄ = M(q̄),  g = ∂L/∂θ(q̄, v)        (v: the step velocity)
    ṽ          = M̄⁻¹ (p_k + h/2·g)                              (inertial drift, no forces)
    v*         = ṽ + h·M̄⁻¹ (τ_hand + τ_motor)
    v          = friction step with M̄ from v*  (exact stick/slip, stops; friction.solve)
    θ_{k+1}    = θ_k + h·v,   p_{k+1} = M̄ v + h/2·g,   ω_{k+1} = M(θ_{k+1})⁻¹ p_{k+1}

The dependence of q̄ and g on v is resolved by a fixed-point iteration of MAX_PASSES (each pass
solves the friction step exactly, so a stuck actuator has exactly zero slip whatever the
number of passes). The position update θ += h·v uses the very velocity the friction step
constrained: that is what makes a locked clutch hold its circle exactly. The scheme is
second order and symmetric, so the energy error of a free coast is bounded (no drift).

Energy books of one step (DESIGN.md §5), all in the metric M̄ of the friction step, close
exactly for m12 = 0; with m12 ≠ 0 the residual is the integrator's own O(h²) error:
    human     = h τ_handᵀ (ṽ + v*)/2            motor = h τ_motorᵀ (ṽ + v*)/2
    slip_i    = λ_i s_i,  s_i = a_iᵀ v  (≤ 0)   stopping = −½‖M̄⁻¹Aλ‖²_M̄ = (Aλ)ᵀ(v* − v)/2  (≤ 0)
    stops     = (Nμ)ᵀ v  (≤ 0)                 transfer_i = λ_i a_i,2 v_2 (work on link 2)
When a stop and friction act in the same step, their joint impact loss −½‖v − v*‖²_M̄ is
shared in proportion to their own ones (−½‖M̄⁻¹Aλ‖², −½‖M̄⁻¹Nμ‖²): both stay ≤ 0.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from pter_lab.physics import friction
from pter_lab.physics.device import Device

# Fixed-point passes for the implicit midpoint of a coupled device (each an exact friction
# solve). Measured: 2 passes give the same 60 s free-coast energy error as 6 (2.2e-7 at 1 ms).
MAX_PASSES = 2


class State(NamedTuple):
    """The true state of the device."""

    theta: tuple[float, float]
    """Joint angles θ1, θ2 (rad)."""
    omega: tuple[float, float]
    """Joint velocities θ̇1, θ̇2 (rad/s)."""
    coil: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """Lagged coil capacities (N·m), before the residual drag floor, actuator order."""
    t: float = 0.0
    """Time (s)."""


class StepInfo(NamedTuple):
    """What happened during one step (all (4,) tuples in actuator order)."""

    capacity: tuple[float, ...]
    """Capacity in effect during the step (N·m)."""
    torque: tuple[float, ...]
    """Actuator torques t_i (N·m), adding A·t to the joint torques."""
    slip: tuple[float, ...]
    """Slip velocities s_i = a_iᵀ v of the step (rad/s)."""
    stuck: tuple[bool, ...]
    """Whether each actuator was stuck (zero slip)."""
    power: tuple[float, ...]
    """Actuator power t_i·s_i (W), ≤ 0 for a passive actuator."""
    stop_torque: tuple[float, float]
    """Joint torque of the joint stops (N·m)."""
    human_work: float
    """Work of the hand force this step (J)."""
    motor_work: float
    """Work of ideal motors (the active twin) this step (J)."""
    slip_work: tuple[float, ...]
    """Slip work t_i·s_i·h per actuator (J, ≤ 0)."""
    stopping: float
    """Energy friction impulses removed beyond slip work (J)."""
    joint_stops: float
    """Work of the joint stops (J)."""
    transfer: tuple[float, float]
    """Work each clutch (direct, inverting) did on link 2 (J): energy moved from link 1 to 2."""
    kinetic_before: float
    kinetic_after: float
    hand_torque: tuple[float, float]
    """Jᵀ F of the hand force (N·m)."""

    @property
    def residual(self) -> float:
        """ΔKE minus every work of the step (J): the integrator's own error."""
        works = self.human_work + self.motor_work + sum(self.slip_work) + self.stopping + self.joint_stops
        return (self.kinetic_after - self.kinetic_before) - works


def effective_capacity(
    device: Device, coil: tuple[float, ...], command: tuple[float, ...], dt: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Advance the coils over one step; returns (new coil state, capacity in effect).

    The command is saturated to [0, c_max]; the coil follows it with the exact
    discretisation of a first-order lag, c⁺ = u + (c − u)·exp(−h/τ); the capacity in effect
    is the coil's value after the step, floored by the residual drag.
    """
    new_coil = []
    cap = []
    for (cmax, decay, residual), c, u in zip(device.coil_table(dt), coil, command):
        u = min(max(float(u), 0.0), cmax) if u == u else 0.0  # NaN command → off
        c = u + (c - u) * decay
        new_coil.append(c)
        cap.append(c if c > residual else residual)
    return tuple(new_coil), tuple(cap)


def step(
    device: Device,
    state: State,
    command: tuple[float, ...],
    hand_force: tuple[float, float],
    dt: float,
    *,
    motor_torque: tuple[float, float] = (0.0, 0.0),
    stops: bool = True,
) -> tuple[State, StepInfo]:
    """Advance the device by one step of ``dt`` seconds.

    Args:
        device: the device.
        state: the state at the start of the step.
        command: four capacity commands (N·m); saturated to [0, c_max].
        hand_force: force of the hand on the handle (N), world frame, held over the step.
        dt: step length h (s).
        motor_torque: joint torque of ideal motors (N·m); zero for every passive law.
        stops: False disables the joint stops (free-coast tests).

    Returns:
        The state at the end of the step and what happened during it.
    """
    h = dt
    th1, th2 = state.theta
    w1, w2 = state.omega
    coil, cap = effective_capacity(device, state.coil, command, h)
    wcap = (h * cap[0], h * cap[1], h * cap[2], h * cap[3])
    m11, m22, m12 = device.m11, device.m22, device.m12
    c0 = m12 * math.cos(th1 - th2)
    p1 = m11 * w1 + c0 * w2
    p2 = c0 * w1 + m22 * w2
    ke0 = 0.5 * (w1 * p1 + w2 * p2)
    # hand torque Jᵀ F at the start of the step
    fx, fy = hand_force
    l1, l2 = device.l1, device.l2
    s1, k1, s2, k2 = math.sin(th1), math.cos(th1), math.sin(th2), math.cos(th2)
    th_1 = l1 * (-s1 * fx + k1 * fy)
    th_2 = l2 * (-s2 * fx + k2 * fy)
    tm1, tm2 = motor_torque
    rows = device.stop_rows if stops else ()
    v1, v2 = w1, w2  # first guess of the step velocity
    passes = 1 if m12 == 0.0 else MAX_PASSES
    for it in range(passes):
        if m12 == 0.0:
            mc, g1, g2 = 0.0, 0.0, 0.0
        else:
            q1 = th1 + 0.5 * h * v1
            q2 = th2 + 0.5 * h * v2
            mc = m12 * math.cos(q1 - q2)
            gs = -m12 * math.sin(q1 - q2) * v1 * v2  # ∂L/∂θ1 = −∂L/∂θ2
            g1, g2 = gs, -gs
        det = m11 * m22 - mc * mc
        i11, i12, i22 = m22 / det, -mc / det, m11 / det
        pp1 = p1 + 0.5 * h * g1
        pp2 = p2 + 0.5 * h * g2
        vt1 = i11 * pp1 + i12 * pp2
        vt2 = i12 * pp1 + i22 * pp2
        f1, f2 = h * (th_1 + tm1), h * (th_2 + tm2)
        vs1 = vt1 + i11 * f1 + i12 * f2
        vs2 = vt2 + i12 * f1 + i22 * f2
        active = _near_stops(rows, th1, th2, h, vs1, vs2, wcap, i11, i12, i22)
        if it + 1 < passes:
            v1, v2 = friction.step_velocity(m11, mc, m22, vs1, vs2, wcap, active)
            continue
        res = friction.solve(m11, mc, m22, vs1, vs2, wcap, active)
        v1, v2 = res.v
    lam = res.impulse
    nth1, nth2 = th1 + h * v1, th2 + h * v2
    np1 = m11 * v1 + mc * v2 + 0.5 * h * g1  # p⁺ = M̄ v + h/2·g
    np2 = mc * v1 + m22 * v2 + 0.5 * h * g2
    cn = m12 * math.cos(nth1 - nth2)
    detn = m11 * m22 - cn * cn
    nw1 = (m22 * np1 - cn * np2) / detn
    nw2 = (-cn * np1 + m11 * np2) / detn
    ke1 = 0.5 * (nw1 * np1 + nw2 * np2)
    # energy books
    a1, a2 = vt1 + vs1, vt2 + vs2  # ṽ + v*
    human = 0.5 * h * (th_1 * a1 + th_2 * a2)
    motor = 0.5 * h * (tm1 * a1 + tm2 * a2)
    slips = (v1, v2, v1 - v2, v1 + v2)
    slip_work = tuple(l * s for l, s in zip(lam, slips))
    al1 = lam[0] + lam[2] + lam[3]
    al2 = lam[1] - lam[2] + lam[3]
    stopping = -0.5 * (al1 * (i11 * al1 + i12 * al2) + al2 * (i12 * al1 + i22 * al2))  # −½‖M̄⁻¹Aλ‖²_M̄
    st1 = st2 = 0.0
    for (n_1, n_2, _b), mu in zip(active, res.stop_impulse):
        st1 += mu * n_1
        st2 += mu * n_2
    joint_stops = 0.0
    if st1 != 0.0 or st2 != 0.0:
        # The impact loss −½‖v − v*‖²_M̄ is shared between friction and stops in proportion
        # to −½‖M̄⁻¹Aλ‖² and −½‖M̄⁻¹Nμ‖², so that each share stays ≤ 0 and the two add up.
        stop_own = -0.5 * (st1 * (i11 * st1 + i12 * st2) + st2 * (i12 * st1 + i22 * st2))
        d1, d2 = v1 - vs1, v2 - vs2
        loss = -0.5 * (d1 * (m11 * d1 + mc * d2) + d2 * (mc * d1 + m22 * d2))
        rho = loss / (stopping + stop_own) if stopping + stop_own < 0.0 else 0.0
        stopping *= rho
        joint_stops = st1 * v1 + st2 * v2 + rho * stop_own
    torque = (lam[0] / h, lam[1] / h, lam[2] / h, lam[3] / h)
    info = StepInfo(
        capacity=cap,
        torque=torque,
        slip=slips,
        stuck=res.stuck,
        power=tuple(t * s for t, s in zip(torque, slips)),
        stop_torque=(st1 / h, st2 / h),
        human_work=human,
        motor_work=motor,
        slip_work=slip_work,
        stopping=stopping,
        joint_stops=joint_stops,
        transfer=(-lam[2] * v2, lam[3] * v2),
        kinetic_before=ke0,
        kinetic_after=ke1,
        hand_torque=(th_1, th_2),
    )
    return State((nth1, nth2), (nw1, nw2), coil, state.t + h), info


def _near_stops(rows, th1, th2, h, vs1, vs2, w, i11, i12, i22):
    """The joint stops the step could reach, as friction.Stop constraints on v.

    A stop n·θ⁺ ≥ c becomes n·v ≥ b with b = min(0, (c − n·θ)/h) (never a push-out). It is
    passed to the solver only if reachable: the friction step moves v from v* by at most
    ‖v − v*‖_M ≤ sqrt(2 Σ w_i |a_iᵀ v*|), so |n·(v − v*)| ≤ ‖n‖_{M⁻¹} times that.
    """
    if not rows:
        return ()
    budget = 2.0 * (w[0] * abs(vs1) + w[1] * abs(vs2) + w[2] * abs(vs1 - vs2) + w[3] * abs(vs1 + vs2))
    # one bound for all six normals first (‖n‖²_{M⁻¹} ≤ i11 + i22 + 2|i12| for each of them)
    reach = math.sqrt((i11 + i22 + 2.0 * abs(i12)) * budget)
    out = []
    for n1, n2, c in rows:
        b = (c - (n1 * th1 + n2 * th2)) / h
        if b > 0.0:
            b = 0.0
        nv = n1 * vs1 + n2 * vs2
        if nv - reach > b:
            continue
        if nv >= b:
            nmn = n1 * n1 * i11 + 2.0 * n1 * n2 * i12 + n2 * n2 * i22
            if nv - math.sqrt(nmn * budget) > b:
                continue
        out.append(friction.Stop(n1, n2, b))
    return tuple(out)
