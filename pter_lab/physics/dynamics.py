"""One physics step of P-TER: coil lag, hand and motor impulses, friction and joint stops.

The integrator is the midpoint-rule *variational* integrator in momentum form; with
m12 = 0 it is the semi-implicit Euler step v⁺ = friction(v + h·M⁻¹τ), θ⁺ = θ + h·v⁺:

    p_k        = M(θ_k) ω_k                                      (node momentum)
    q̄          = θ_k + h·v/2,  M̄ = M(q̄),  g = ∂L/∂θ(q̄, v)        (v: the step velocity)
    ṽ          = M̄⁻¹ (p_k + h/2·g)                              (inertial drift, no forces)
    v*         = ṽ + h·M̄⁻¹ (τ_hand + τ_motor)                   (τ_hand = J(θ_k)ᵀ F)
    v          = friction step with M̄ from v*  (exact stick/slip, stops; friction.solve)
    θ_{k+1}    = θ_k + h·v,   p_{k+1} = M̄ v + h/2·g,   ω_{k+1} = M(θ_{k+1})⁻¹ p_{k+1}

The dependence of q̄ and g on v (only when m12 ≠ 0) is resolved by a fixed-point iteration
run to convergence (at most MAX_PASSES passes, each an exact friction solve). A step whose
iteration does not converge, or in which the elbow angle would turn by more than
MAX_ELBOW_TURN at its start or at its end velocity, is split into 2, 4, … MAX_SPLIT equal
sub-steps under the same hand force, motor torque and capacities (never at 1 kHz below 50 rad/s
of elbow rate; the end is checked too so that the step run backwards splits alike); a step that
cannot be computed even so, or whose input or result is not finite, raises
:class:`StepError`. The position update θ += h·v uses
the very velocity the friction step constrained: that is what makes a locked clutch hold its
circle exactly. The scheme is second order and symmetric for a free coast, so its energy
error there is bounded (no drift).

Every joint stop the step can reach is passed to the friction step, as n·v ≥ b with
b = min(0, (c − n·θ)/h), by a reach bound that holds whatever the other stops do
(:func:`_reachable`); the friction solver's outer active set imposes any its answer
violates, so no joint ends a step beyond a limit it was within (never a push-out either).

The hand's joint impulse is the discrete gradient of its potential −F·x(θ) along the step,
u_j = h·l_j·(−sin(θ_j + δ_j/2)·F_x + cos(θ_j + δ_j/2)·F_y)·sinc(δ_j/2) with δ_j = h·v_j
(J(θ_k)ᵀF to first order), so that the hand's impulse does on the step velocity exactly the
work F·Δx of its force over the handle's actual displacement. Because it depends on v, it
joins M̄ and g in the fixed point (one pass when m12 = 0 and no hand force).

Energy books of one step (all J). With Δx = x(θ_{k+1}) − x(θ_k) and u = u_hand + h·τ_motor,
a = Aλ, n = Nμ the impulses of the step:

    human     = F·Δx  (= u_handᵀ v)          (the hand's force over the handle's displacement)
    motor     = h τ_motorᵀ v                (the motors' torque over the joints' displacement)
    slip_i    = λ_i s_i,  s_i = a_iᵀ v  ≤ 0   (work of each actuator's friction)
    stops     = nᵀv + share of the jump loss  ≤ 0
    stopping  = the rest of the jump loss  ≤ 0
    transfer_i = λ_i a_i,2 v_2              (work of each clutch on link 2)

The jump loss −½‖v − ṽ‖²_M̄ = −½‖u + a + n‖²_{M̄⁻¹} ≤ 0 is what a step that applies its
impulses at once and then moves with the end velocity loses: with a = n = 0 it is the
semi-implicit step's own loss; when friction brings a slip to rest it is the kinetic energy
friction takes out within the step. The stops take the share ‖n‖²/(‖u + a‖² + ‖n‖²) of it,
``stopping`` the rest (plus F·Δx − u_handᵀv, round-off at the fixed point). Per step it is
O(h²) except at a stop impact, so ``stopping`` is O(h) in total and → 0 as h → 0, while the
human, motor, slip and stop works converge to their physical values. These books close to
round-off when m12 = 0 (ΔKE = Σ works exactly). When m12 ≠ 0, ``residual`` is the
integrator's own error, of either sign: the node metrics M(θ_k), M(θ_{k+1}) against the
midpoint metric M̄ the impulses act in, O(h·|Δv|·|ω|·m12) in a step whose velocity changes by
Δv, so O(h) in total. In a step with a stop impact (Δv not small) any positive excess of the
node kinetic energy over the works is taken out of the node velocity, or, where it exceeds
the node energy (the impact brought the device to rest), off the stops' booked loss
(``impact_fix``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from pter_lab.physics import friction
from pter_lab.physics.device import Device

# Fixed-point passes per (sub-)step for the implicit midpoint of a coupled device, and their
# convergence tolerance on the step velocity (rad/s, relative to 1 + |v|₁).
MAX_PASSES = 16
PASS_TOL = 1e-10
# A step that does not converge is split into 2, 4, … up to this many sub-steps.
MAX_SPLIT = 64
# A coupled device's step is split so that the elbow angle θ2 − θ1 (on which M depends)
# turns by at most this much per sub-step at the start velocity and at the end one (rad).
MAX_ELBOW_TURN = 0.05


class StepError(ValueError):
    """A physics step that cannot be computed; the message says why."""


class State(NamedTuple):
    """The true state of the device."""

    theta: tuple[float, float]
    """Joint angles θ1, θ2 (rad)."""
    omega: tuple[float, float]
    """Joint velocities θ̇1, θ̇2 at the node (rad/s): M(θ)⁻¹ p, the integrator's state."""
    coil: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """Lagged coil capacities (N·m), before the residual drag floor, actuator order."""
    t: float = 0.0
    """Time (s)."""


class StepInfo(NamedTuple):
    """What happened during one step (all (4,) tuples in actuator order)."""

    capacity: tuple[float, ...]
    """Capacity in effect during the step (N·m)."""
    torque: tuple[float, ...]
    """Actuator torques t_i (N·m), adding A·t to the joint torques (mean over sub-steps)."""
    slip: tuple[float, ...]
    """Slip velocities s_i = a_iᵀ v of the step velocity (rad/s)."""
    stuck: tuple[bool, ...]
    """Whether each actuator was stuck (zero slip) throughout the step."""
    power: tuple[float, ...]
    """Actuator power: slip work / h (W), ≤ 0 for a passive actuator (t_i·s_i in one step)."""
    stop_torque: tuple[float, float]
    """Joint torque of the joint stops (N·m)."""
    human_work: float
    """Work of the hand force this step, F·Δx (J)."""
    motor_work: float
    """Work of ideal motors (the active twin) this step, h·τ_motorᵀ v (J)."""
    slip_work: tuple[float, ...]
    """Slip work t_i·s_i·h per actuator (J, ≤ 0)."""
    stopping: float
    """The step's jump loss −½‖v − ṽ‖²_M̄ not taken by the stops (J, ≤ 0; O(h) in total)."""
    joint_stops: float
    """Work of the joint stops (J, ≤ 0)."""
    transfer: tuple[float, float]
    """Work each clutch (direct, inverting) did on link 2 (J): energy moved from link 1 to 2."""
    kinetic_before: float
    kinetic_after: float
    hand_torque: tuple[float, float]
    """Joint torque of the hand force, u_hand/h: J(θ)ᵀF at the step's mid-angles, times sinc (N·m)."""
    velocity: tuple[float, float] = (0.0, 0.0)
    """Step velocity v = (θ_{k+1} − θ_k)/h (rad/s): the velocity that moved the angles."""
    substeps: int = 1
    """Sub-steps the step was split into (1 unless the fixed point needed more)."""
    passes: int = 1
    """Fixed-point passes used in total (each an exact friction solve)."""
    impact_fix: float = 0.0
    """Excess of the node energy over the works in a stop impact of a coupled device, removed (J,
    ≥ 0): taken out of the node velocity, and, beyond the node energy, off the stops' loss."""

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


class _NotConverged(Exception):
    pass


def _finite(*xs: float) -> bool:
    return all(map(math.isfinite, xs))


def _reachable(bounds, vs1, vs2, m11, mc, m22, i11, i12, i22):
    """The stops n·v ≥ b the optimum can violate, as friction.Stop constraints.

    v = 0 satisfies every stop (b ≤ 0) and the friction problem's objective there is
    ½‖v*‖²_M, so the optimum, with any set of stops, has ‖v − v*‖_M ≤ ‖v*‖_M, hence
    n·v ≥ n·v* − ‖n‖_{M⁻¹}‖v*‖_M. A stop for which that bound exceeds b is never violated
    and adding it changes nothing; every other stop is passed.
    """
    vmv = m11 * vs1 * vs1 + 2.0 * mc * vs1 * vs2 + m22 * vs2 * vs2
    out = []
    for n1, n2, b in bounds:
        nv = n1 * vs1 + n2 * vs2
        if nv - math.sqrt((n1 * n1 * i11 + 2.0 * n1 * n2 * i12 + n2 * n2 * i22) * vmv) > b:
            continue
        out.append(friction.Stop(n1, n2, b))
    return tuple(out)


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

    Raises:
        StepError: a non-finite input or result, or an implicit step that does not converge
            even split into MAX_SPLIT sub-steps.
    """
    h = dt
    th1, th2 = state.theta
    w1, w2 = state.omega
    fx, fy = hand_force
    tm1, tm2 = motor_torque
    if not (_finite(h, th1, th2, w1, w2, fx, fy, tm1, tm2) and h > 0.0):
        raise StepError(
            f"non-finite physics input: dt={h}, theta=({th1}, {th2}), omega=({w1}, {w2}), "
            f"hand force=({fx}, {fy}), motor torque=({tm1}, {tm2})"
        )
    coil, cap = effective_capacity(device, state.coil, command, h)
    m11, m22, m12 = device.m11, device.m22, device.m12
    c0 = m12 * math.cos(th1 - th2)
    p1 = m11 * w1 + c0 * w2
    p2 = c0 * w1 + m22 * w2
    ke0 = 0.5 * (w1 * p1 + w2 * p2)
    rows = device.stop_rows if stops else ()
    n = _split(h, m12, w1, w2, 1)
    while True:
        try:
            out = _advance(device, th1, th2, p1, p2, w1, w2, cap, fx, fy, tm1, tm2, h, n, rows)
        except _NotConverged:
            n *= 2
            if n > MAX_SPLIT:
                raise StepError(
                    f"the implicit midpoint step did not converge in {MAX_PASSES} passes even split into "
                    f"{MAX_SPLIT} sub-steps (dt={h} s, omega=({w1:.6g}, {w2:.6g}) rad/s, "
                    f"m12={m12} kg·m²): use a smaller dt"
                ) from None
            continue
        nth1, nth2, np1, np2, info = out
        cn = m12 * math.cos(nth1 - nth2)
        detn = m11 * m22 - cn * cn
        nw1 = (m22 * np1 - cn * np2) / detn
        nw2 = (-cn * np1 + m11 * np2) / detn
        # the split holds at the end velocity too: the rule is then the same for the step
        # run backwards, so a free coast's energy error stays bounded where the elbow rate
        # crosses the threshold (split on the start alone, the step map switched between
        # 1 and 2 sub-steps unsymmetrically and the energy drifted: 4.8e-4 in 60 s at 1 ms from
        # (24, −24) rad/s, growing; tools/coast.py)
        more = _split(h, m12, nw1, nw2, n)
        if more == n or not math.isfinite(nw1 - nw2):
            break
        n = more
    ke1 = 0.5 * (nw1 * np1 + nw2 * np2)
    if not _finite(nth1, nth2, nw1, nw2, ke1, *info[1]):
        raise StepError(
            f"the step produced a non-finite state: theta=({nth1}, {nth2}), omega=({nw1}, {nw2}) "
            f"from omega=({w1:.6g}, {w2:.6g}) rad/s, dt={h} s"
        )
    fields = info[0]
    fix = 0.0
    if m12 != 0.0 and fields["stop_torque"] != (0.0, 0.0):
        # A stop impact makes the velocity jump within the step; the midpoint metric M̄ the
        # impulses act in then no longer matches the node metrics M(θ_k), M(θ_{k+1}), and the
        # node kinetic energy can come out above every booked work by O(h·|Δv|·|ω|·m12).
        # The impact is inelastic: that excess is taken out by scaling the node velocity; what
        # exceeds the node energy (the impact stopped the device) comes off the stops' loss.
        works = (fields["human_work"] + fields["motor_work"] + sum(fields["slip_work"]) + fields["stopping"]
                 + fields["joint_stops"])  # fmt: skip
        excess = ke1 - ke0 - works
        if excess > 0.0:
            take = min(excess, ke1)
            k = math.sqrt((ke1 - take) / ke1) if ke1 > 0.0 else 0.0
            np1, np2, nw1, nw2 = k * np1, k * np2, k * nw1, k * nw2
            ke1 = 0.5 * (nw1 * np1 + nw2 * np2)
            # what the node energy cannot give (the impact stopped the device): the stops'
            # booked loss was larger than the energy there was, by that much
            rest = min(ke1 - ke0 - works, -fields["joint_stops"])
            if rest > 0.0:
                fields["joint_stops"] += rest
            fix = excess
    info = StepInfo(capacity=cap, kinetic_before=ke0, kinetic_after=ke1, impact_fix=fix, **fields)
    return State((nth1, nth2), (nw1, nw2), coil, state.t + h), info


def _split(h: float, m12: float, w1: float, w2: float, n: int) -> int:
    """Sub-steps (n or more, a power of 2 up to MAX_SPLIT) that keep the elbow's turn per
    sub-step within MAX_ELBOW_TURN at the joint velocity (w1, w2) (rad/s); 1 when m12 = 0."""
    if m12 != 0.0:
        turn = h * abs(w1 - w2)
        while turn > MAX_ELBOW_TURN * n and n < MAX_SPLIT:
            n *= 2
    return n


def _advance(device, th1, th2, p1, p2, w1, w2, cap, fx, fy, tm1, tm2, h, n, rows):
    """n equal sub-steps of h/n; returns (θ⁺, p⁺, (StepInfo fields but capacity and KE, torques))."""
    hs = h / n
    wcap = (hs * cap[0], hs * cap[1], hs * cap[2], hs * cap[3])
    guess = (w1, w2)
    lam_t = [0.0, 0.0, 0.0, 0.0]
    sw_t = [0.0, 0.0, 0.0, 0.0]
    stuck_t = [True, True, True, True]
    st_t1 = st_t2 = human_t = motor_t = stopping_t = stops_t = tr_t1 = tr_t2 = 0.0
    v_t1 = v_t2 = 0.0
    passes_t = 0
    hand0 = None
    for _ in range(n):
        r = _substep(device, th1, th2, p1, p2, guess, wcap, fx, fy, tm1, tm2, hs, rows)
        th1, th2, p1, p2, v1, v2, lam, stuck, st1, st2, human, motor, stopping, joint_stops, passes, ht = r
        if hand0 is None:
            hand0 = ht
        guess = (v1, v2)
        slips = (v1, v2, v1 - v2, v1 + v2)
        for i in range(4):
            lam_t[i] += lam[i]
            sw_t[i] += lam[i] * slips[i]
            stuck_t[i] = stuck_t[i] and stuck[i]
        st_t1 += st1
        st_t2 += st2
        human_t += human
        motor_t += motor
        stopping_t += stopping
        stops_t += joint_stops
        tr_t1 -= lam[2] * v2
        tr_t2 += lam[3] * v2
        v_t1 += v1
        v_t2 += v2
        passes_t += passes
    if n == 1:
        vm1, vm2 = v1, v2
    else:
        vm1, vm2 = v_t1 / n, v_t2 / n
    fields = dict(
        torque=(lam_t[0] / h, lam_t[1] / h, lam_t[2] / h, lam_t[3] / h),
        slip=(vm1, vm2, vm1 - vm2, vm1 + vm2),
        stuck=tuple(stuck_t),
        power=(sw_t[0] / h, sw_t[1] / h, sw_t[2] / h, sw_t[3] / h),
        stop_torque=(st_t1 / h, st_t2 / h),
        human_work=human_t,
        motor_work=motor_t,
        slip_work=tuple(sw_t),
        stopping=stopping_t,
        joint_stops=stops_t,
        transfer=(tr_t1, tr_t2),
        hand_torque=hand0,
        velocity=(vm1, vm2),
        substeps=n,
        passes=passes_t,
    )
    return th1, th2, p1, p2, (fields, (vm1, vm2, human_t, stopping_t, *lam_t))


def _sinc(x: float) -> float:
    return 1.0 - x * x / 6.0 if abs(x) < 1e-4 else math.sin(x) / x


def _substep(device, th1, th2, p1, p2, guess, wcap, fx, fy, tm1, tm2, h, rows):
    """One step of length h from node momentum p; see the module docstring."""
    m11, m22, m12 = device.m11, device.m22, device.m12
    l1, l2 = device.l1, device.l2
    s1, k1, s2, k2 = math.sin(th1), math.cos(th1), math.sin(th2), math.cos(th2)
    # every stop n·θ⁺ ≥ c as n·v ≥ b; the solver's outer active set imposes the ones its answer violates
    bounds = [(n1, n2, min(0.0, (c - (n1 * th1 + n2 * th2)) / h)) for n1, n2, c in rows]
    hand = fx != 0.0 or fy != 0.0
    # the hand's joint impulse is the discrete gradient of −F·x(θ) along the step:
    # u_j = h·l_j(−sin(θ_j + δ_j/2)·fx + cos(θ_j + δ_j/2)·fy)·sinc(δ_j/2), δ_j = h·v_j, so
    # that uᵀv = F·(x(θ + h·v) − x(θ)) exactly; it depends on v, like M̄ and g do
    implicit = hand or m12 != 0.0
    mc = g1 = g2 = 0.0
    i11, i12, i22 = 1.0 / m11, 0.0, 1.0 / m22
    vt1, vt2 = p1 * i11, p2 * i22
    th_1 = th_2 = 0.0
    v1, v2 = guess
    change = prev = math.inf
    passes = 0
    while True:
        passes += 1
        if m12 != 0.0:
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
        if hand:
            d1, d2 = 0.5 * h * v1, 0.5 * h * v2
            a1, a2 = th1 + d1, th2 + d2
            th_1 = l1 * (-math.sin(a1) * fx + math.cos(a1) * fy) * _sinc(d1)
            th_2 = l2 * (-math.sin(a2) * fx + math.cos(a2) * fy) * _sinc(d2)
        f1, f2 = h * (th_1 + tm1), h * (th_2 + tm2)
        vs1 = vt1 + i11 * f1 + i12 * f2
        vs2 = vt2 + i12 * f1 + i22 * f2
        if not math.isfinite(vs1 + vs2):
            raise _NotConverged
        active = _reachable(bounds, vs1, vs2, m11, mc, m22, i11, i12, i22) if bounds else ()
        if not implicit or change <= PASS_TOL * (1.0 + abs(v1) + abs(v2)):  # v is the fixed point
            res = friction.solve(m11, mc, m22, vs1, vs2, wcap, active)
            break
        if passes >= MAX_PASSES or change > prev:  # not contracting
            raise _NotConverged
        n1, n2 = friction.step_velocity(m11, mc, m22, vs1, vs2, wcap, active)
        prev, change = change, abs(n1 - v1) + abs(n2 - v2)
        v1, v2 = n1, n2
    v1, v2 = res.v
    lam = res.impulse
    nth1, nth2 = th1 + h * v1, th2 + h * v2
    np1 = m11 * v1 + mc * v2 + 0.5 * h * g1  # p⁺ = M̄ v + h/2·g
    np2 = mc * v1 + m22 * v2 + 0.5 * h * g2
    # books
    dx = l1 * (math.cos(nth1) - k1) + l2 * (math.cos(nth2) - k2)
    dy = l1 * (math.sin(nth1) - s1) + l2 * (math.sin(nth2) - s2)
    human = fx * dx + fy * dy
    chord = human - h * (th_1 * v1 + th_2 * v2)  # F·Δx − uᵀv: round-off, v being the fixed point
    motor = h * (tm1 * v1 + tm2 * v2)
    al1 = f1 + lam[0] + lam[2] + lam[3]  # u + Aλ
    al2 = f2 + lam[1] - lam[2] + lam[3]
    own = -0.5 * (al1 * (i11 * al1 + i12 * al2) + al2 * (i12 * al1 + i22 * al2))  # −½‖u + Aλ‖²_{M̄⁻¹}
    st1 = st2 = 0.0
    for stp, mu in zip(active, res.stop_impulse):
        st1 += mu * stp.n1
        st2 += mu * stp.n2
    joint_stops = 0.0
    if st1 != 0.0 or st2 != 0.0:
        # the jump loss −½‖v − ṽ‖²_M̄ shared in proportion to the impulses' own ones
        stop_own = -0.5 * (st1 * (i11 * st1 + i12 * st2) + st2 * (i12 * st1 + i22 * st2))
        d1, d2 = v1 - vt1, v2 - vt2
        loss = -0.5 * (d1 * (m11 * d1 + mc * d2) + d2 * (mc * d1 + m22 * d2))
        rho = loss / (own + stop_own) if own + stop_own < 0.0 else 0.0
        own *= rho
        joint_stops = st1 * v1 + st2 * v2 + rho * stop_own
    stopping = own - chord
    return (
        nth1, nth2, np1, np2, v1, v2, lam, res.stuck, st1, st2,
        human, motor, stopping, joint_stops, passes, (th_1, th_2),
    )  # fmt: skip
