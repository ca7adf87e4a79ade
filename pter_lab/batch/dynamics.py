"""One physics step of :mod:`pter_lab.physics.dynamics` for N members at once.

The same integrator, written on (N,) arrays with the scalar's operations in the scalar's
order: coil lag, node momentum, the fixed-point passes of the implicit midpoint (each an
exact friction step, :mod:`pter_lab.batch.friction`), the position and momentum update and
the energy books of the step. The rare members whose step the scalar handles otherwise (a
joint stop imposed, a split step, a fixed point that does not contract) are stepped by the
scalar ``dynamics.step`` itself on that masked subset; everything else stays vectorised.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pter_lab.batch import compiled_step
from pter_lab.batch import friction as bfriction
from pter_lab.batch.device import BatchDevice
from pter_lab.physics import dynamics
from pter_lab.physics.dynamics import MAX_ELBOW_TURN, MAX_PASSES, PASS_TOL, State


class BatchStepInfo(NamedTuple):
    """What happened during one step, per member: the fields of the scalar ``StepInfo``."""

    capacity: np.ndarray
    """(N, 4) capacity in effect during the step (N·m)."""
    torque: np.ndarray
    """(N, 4) actuator torques t_i (N·m)."""
    slip: np.ndarray
    """(N, 4) slip velocities a_iᵀ v (rad/s)."""
    stuck: np.ndarray
    """(N, 4) bool, zero slip."""
    power: np.ndarray
    """(N, 4) actuator power t_i·s_i (W)."""
    stop_torque: np.ndarray
    """(N, 2) joint torque of the joint stops (N·m)."""
    human_work: np.ndarray
    """(N,) work of the hand force this step (J)."""
    motor_work: np.ndarray
    """(N,) work of ideal motors this step (J)."""
    slip_work: np.ndarray
    """(N, 4) slip work per actuator (J, ≤ 0)."""
    stopping: np.ndarray
    """(N,) energy friction impulses removed beyond slip work (J)."""
    joint_stops: np.ndarray
    """(N,) work of the joint stops (J)."""
    transfer: np.ndarray
    """(N, 2) work each clutch did on link 2 (J)."""
    kinetic_before: np.ndarray
    kinetic_after: np.ndarray
    hand_torque: np.ndarray
    """(N, 2) Jᵀ F of the hand force (N·m)."""
    velocity: np.ndarray
    """(N, 2) step velocity v = (θ_{k+1} − θ_k)/h (rad/s): the velocity that moved the angles."""
    substeps: np.ndarray
    """(N,) sub-steps the step was split into (1 unless the scalar fallback split it)."""
    passes: np.ndarray
    """(N,) fixed-point passes used (each an exact friction solve)."""
    impact_fix: np.ndarray
    """(N,) energy taken out of the node velocity after a stop impact of a coupled device (J);
    zero but on the scalar-stepped members (stops are imposed only there)."""

    @property
    def residual(self) -> np.ndarray:
        """(N,) ΔKE minus every work of the step (J), summed in the scalar's order."""
        sw = self.slip_work
        slips = ((sw[:, 0] + sw[:, 1]) + sw[:, 2]) + sw[:, 3]
        works = self.human_work + self.motor_work + slips + self.stopping + self.joint_stops
        return (self.kinetic_after - self.kinetic_before) - works


def effective_capacity(dev: BatchDevice, coil: np.ndarray, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Advance the coils (N, 4) by one step; returns (new coil state, capacity in effect).

    The scalar ``dynamics.effective_capacity``: command saturated to [0, c_max] (NaN → off),
    c⁺ = u + (c − u)·exp(−h/τ), capacity = max(c⁺, residual).
    """
    u = np.where(command == command, np.minimum(np.maximum(command, 0.0), dev.c_max), 0.0)
    c = u + (coil - u) * dev.decay
    return c, np.where(c > dev.residual, c, dev.residual)


def _sinc(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(x) < 1e-4, 1.0 - x * x / 6.0, np.sin(x) / x)


def step(
    dev: BatchDevice,
    theta1: np.ndarray,
    theta2: np.ndarray,
    omega1: np.ndarray,
    omega2: np.ndarray,
    coil: np.ndarray,
    command: np.ndarray,
    fx: np.ndarray,
    fy: np.ndarray,
    h: float,
    *,
    motor_torque: np.ndarray | None = None,
    stops: bool = True,
):
    """Advance N devices by one step of h seconds (the scalar ``dynamics.step`` per member).

    Vectorised: the single-step path of the scalar (fixed-point passes to convergence, each an
    exact friction step, no stop imposed). A member leaves it for the scalar ``dynamics.step``
    (run on that member alone, its results copied in) when the scalar would do something
    else: a joint stop the free optimum violates, a fixed point that does not contract within
    MAX_PASSES, an elbow turning faster than one split allows, a non-finite number.

    Args:
        dev: the members' devices.
        theta1, theta2, omega1, omega2: (N,) joint angles (rad) and node velocities (rad/s).
        coil: (N, 4) lagged coil capacities (N·m).
        command: (N, 4) capacity commands (N·m).
        fx, fy: (N,) hand force on the handle (N), held over the step.
        h: step (s); the coil table of ``dev`` must be for this h.
        motor_torque: (N, 2) ideal motor torque (N·m) or None (zero).
        stops: False disables the joint stops.

    Returns:
        (theta1, theta2, omega1, omega2, coil) after the step and a :class:`BatchStepInfo`.

    Raises:
        StepError: as the scalar step, for the first member whose step cannot be computed.
    """
    if compiled_step.enabled():
        return _compiled(dev, theta1, theta2, omega1, omega2, coil, command, fx, fy, h, motor_torque, stops)
    th1, th2, w1, w2 = theta1, theta2, omega1, omega2
    n = len(th1)
    coil_in = coil
    coil, cap = effective_capacity(dev, coil, command)
    wcap = h * cap
    m11, m22, m12 = dev.m11, dev.m22, dev.m12
    l1, l2 = dev.l1, dev.l2
    c0 = m12 * np.cos(th1 - th2)
    p1 = m11 * w1 + c0 * w2
    p2 = c0 * w1 + m22 * w2
    ke0 = 0.5 * (w1 * p1 + w2 * p2)
    s1, k1, s2, k2 = np.sin(th1), np.cos(th1), np.sin(th2), np.cos(th2)
    if motor_torque is None:
        tm1 = tm2 = np.zeros(n)
    else:
        tm1, tm2 = motor_torque[:, 0], motor_torque[:, 1]
    coupled = m12 != 0.0
    hand = (fx != 0.0) | (fy != 0.0)
    implicit = hand | coupled
    # to the scalar: an elbow turning so fast the scalar splits the step (start here, end below)
    scalar_members = coupled & (h * np.abs(w1 - w2) > MAX_ELBOW_TURN)
    scalar_members |= ~(np.isfinite(th1) & np.isfinite(th2) & np.isfinite(w1) & np.isfinite(w2))
    scalar_members |= ~(np.isfinite(fx) & np.isfinite(fy) & np.isfinite(tm1) & np.isfinite(tm2))
    i11_d, i22_d = 1.0 / m11, 1.0 / m22
    vt1_d, vt2_d = p1 * i11_d, p2 * i22_d
    every_coupled, every_hand = bool(coupled.all()), bool(hand.all())

    def quantities(v1, v2):
        """The pass quantities of every member at the velocity guess v (the scalar pass's
        arithmetic; the branches for a decoupled device or no hand force by np.where, or not
        at all when every member takes the same one)."""
        q1 = th1 + 0.5 * h * v1
        q2 = th2 + 0.5 * h * v2
        mc = m12 * np.cos(q1 - q2)
        gs = -m12 * np.sin(q1 - q2) * v1 * v2
        if not every_coupled:
            mc = np.where(coupled, mc, 0.0)
            gs = np.where(coupled, gs, 0.0)
        g1, g2 = gs, -gs
        det = m11 * m22 - mc * mc
        i11, i12, i22 = m22 / det, -mc / det, m11 / det
        pp1 = p1 + 0.5 * h * g1
        pp2 = p2 + 0.5 * h * g2
        vt1 = i11 * pp1 + i12 * pp2
        vt2 = i12 * pp1 + i22 * pp2
        if not every_coupled:
            i11 = np.where(coupled, i11, i11_d)
            i12 = np.where(coupled, i12, 0.0)
            i22 = np.where(coupled, i22, i22_d)
            vt1 = np.where(coupled, vt1, vt1_d)
            vt2 = np.where(coupled, vt2, vt2_d)
        d1, d2 = 0.5 * h * v1, 0.5 * h * v2
        a1, a2 = th1 + d1, th2 + d2
        th_1 = l1 * (-np.sin(a1) * fx + np.cos(a1) * fy) * _sinc(d1)
        th_2 = l2 * (-np.sin(a2) * fx + np.cos(a2) * fy) * _sinc(d2)
        if not every_hand:
            th_1 = np.where(hand, th_1, 0.0)
            th_2 = np.where(hand, th_2, 0.0)
        f1, f2 = h * (th_1 + tm1), h * (th_2 + tm2)
        vs1 = vt1 + i11 * f1 + i12 * f2
        vs2 = vt2 + i12 * f1 + i22 * f2
        return mc, g1, g2, i11, i12, i22, th_1, th_2, f1, f2, vs1, vs2

    # The fixed-point passes. A member is done at the first pass whose guess v is the fixed
    # point (the scalar's rule: ``change <= PASS_TOL·(1 + |v1| + |v2|)``, or at once for an
    # explicit step); its v is then frozen and its final pass quantities are computed once,
    # for every member together, after the loop (the same arithmetic on the same v). Only the
    # members still iterating go through the friction solve.
    v1, v2 = w1.copy(), w2.copy()
    change = np.full(n, np.inf)
    prev = np.full(n, np.inf)
    passes = np.zeros(n, dtype=np.int64)
    live = ~scalar_members
    rows, has = dev.stop_rows, dev.has_stops & stops
    while True:
        passes += live
        live &= implicit & ~(change <= PASS_TOL * (1.0 + np.abs(v1) + np.abs(v2)))
        fail = live & ((passes >= MAX_PASSES) | (change > prev))
        if fail.any():
            scalar_members |= fail
            live &= ~fail
        if not live.any():
            break
        mc, *_, vs1, vs2 = quantities(v1, v2)
        bad = live & ~(np.isfinite(vs1) & np.isfinite(vs2))
        if bad.any():
            scalar_members |= bad
            live &= ~bad
        idx = np.flatnonzero(live)
        if not idx.size:
            break
        if idx.size == n:
            nv1, nv2 = bfriction.velocity(m11, mc, m22, vs1, vs2, wcap)
            viol = _violates(rows, has, th1, th2, h, nv1, nv2)
        else:
            nv1, nv2 = bfriction.velocity(m11[idx], mc[idx], m22[idx], vs1[idx], vs2[idx], wcap[idx])
            viol = _violates(rows[idx], has[idx], th1[idx], th2[idx], h, nv1, nv2)
        if viol.any():
            scalar_members[idx[viol]] = True
            live[idx[viol]] = False
        prev[idx], change[idx] = change[idx], np.abs(nv1 - v1[idx]) + np.abs(nv2 - v2[idx])
        v1[idx], v2[idx] = nv1, nv2
    final = quantities(v1, v2)
    scalar_members |= ~(np.isfinite(final[-2]) & np.isfinite(final[-1]))
    if scalar_members.any():  # their numbers come from the scalar step: zeros meanwhile
        final = tuple(np.where(scalar_members, 0.0, q) for q in final)
    mc, g1, g2, i11, i12, i22, th_1, th_2, f1, f2, vs1, vs2 = final
    v1, v2 = bfriction.velocity(m11, mc, m22, vs1, vs2, wcap)
    scalar_members |= _violates(rows, has, th1, th2, h, v1, v2) & ~scalar_members
    lam, stuck = bfriction.impulses(m11, mc, m22, vs1, vs2, wcap, v1, v2)
    nth1, nth2 = th1 + h * v1, th2 + h * v2
    np1 = m11 * v1 + mc * v2 + 0.5 * h * g1
    np2 = mc * v1 + m22 * v2 + 0.5 * h * g2
    # books
    dx = l1 * (np.cos(nth1) - k1) + l2 * (np.cos(nth2) - k2)
    dy = l1 * (np.sin(nth1) - s1) + l2 * (np.sin(nth2) - s2)
    human = fx * dx + fy * dy
    chord = human - h * (th_1 * v1 + th_2 * v2)
    motor = h * (tm1 * v1 + tm2 * v2)
    al1 = f1 + lam[:, 0] + lam[:, 2] + lam[:, 3]
    al2 = f2 + lam[:, 1] - lam[:, 2] + lam[:, 3]
    own = -0.5 * (al1 * (i11 * al1 + i12 * al2) + al2 * (i12 * al1 + i22 * al2))
    stopping = own - chord
    cn = m12 * np.cos(nth1 - nth2)
    detn = m11 * m22 - cn * cn
    nw1 = (m22 * np1 - cn * np2) / detn
    nw2 = (-cn * np1 + m11 * np2) / detn
    ke1 = 0.5 * (nw1 * np1 + nw2 * np2)
    slips = np.stack((v1, v2, v1 - v2, v1 + v2), axis=1)
    # the books as the scalar sums its one sub-step into 0.0 (so a −0.0 reads 0.0 as there)
    slip_work = 0.0 + lam * slips
    info = BatchStepInfo(
        capacity=cap,
        torque=(0.0 + lam) / h,
        slip=slips,
        stuck=stuck,
        power=slip_work / h,
        stop_torque=np.zeros((n, 2)),
        human_work=0.0 + human,
        motor_work=0.0 + motor,
        slip_work=slip_work,
        stopping=0.0 + stopping,
        joint_stops=np.zeros(n),
        transfer=np.stack((0.0 - lam[:, 2] * v2, 0.0 + lam[:, 3] * v2), axis=1),
        kinetic_before=ke0,
        kinetic_after=ke1,
        hand_torque=np.stack((th_1, th_2), axis=1),
        velocity=np.stack((v1, v2), axis=1),
        substeps=np.ones(n, dtype=np.int64),
        passes=passes,
        impact_fix=np.zeros(n),
    )
    scalar_members |= ~(np.isfinite(nth1) & np.isfinite(nth2) & np.isfinite(nw1) & np.isfinite(nw2))
    scalar_members |= ~np.isfinite(ke1)
    scalar_members |= coupled & (h * np.abs(nw1 - nw2) > MAX_ELBOW_TURN)  # the scalar splits on the end too
    out = [nth1, nth2, nw1, nw2, coil]
    if scalar_members.any():
        _scalar_rows(dev, np.flatnonzero(scalar_members), th1, th2, w1, w2, coil_in, command, fx, fy, h,
                     tm1, tm2, stops, out, info)  # fmt: skip
    return tuple(out), info


def _compiled(dev, th1, th2, w1, w2, coil, command, fx, fy, h, motor_torque, stops):
    """:func:`step` by the compiled kernel (:mod:`pter_lab.batch.compiled_step`), the members it
    flags stepped by the scalar core."""
    n = len(th1)
    f8 = np.float64
    th1, th2, w1, w2, fx, fy = (np.ascontiguousarray(a, dtype=f8) for a in (th1, th2, w1, w2, fx, fy))
    coil = np.ascontiguousarray(coil, dtype=f8)
    command = np.ascontiguousarray(command, dtype=f8)
    tm = np.zeros((n, 2)) if motor_torque is None else np.ascontiguousarray(motor_torque, dtype=f8)
    out = [np.empty(n) for _ in range(4)] + [np.empty((n, 4))]
    info = BatchStepInfo(
        capacity=np.empty((n, 4)), torque=np.empty((n, 4)), slip=np.empty((n, 4)),
        stuck=np.empty((n, 4), dtype=bool), power=np.empty((n, 4)), stop_torque=np.zeros((n, 2)),
        human_work=np.empty(n), motor_work=np.empty(n), slip_work=np.empty((n, 4)), stopping=np.empty(n),
        joint_stops=np.zeros(n), transfer=np.empty((n, 2)), kinetic_before=np.empty(n),
        kinetic_after=np.empty(n), hand_torque=np.empty((n, 2)), velocity=np.empty((n, 2)),
        substeps=np.ones(n, dtype=np.int64), passes=np.empty(n, dtype=np.int64), impact_fix=np.zeros(n),
    )  # fmt: skip
    to_scalar = np.empty(n, dtype=bool)
    compiled_step.step_members(
        dev.m11, dev.m22, dev.m12, dev.l1, dev.l2, dev.c_max, dev.decay, dev.residual, dev.stop_rows,
        dev.has_stops & stops, th1, th2, w1, w2, coil, command, fx, fy, tm, float(h), *out,
        info.capacity, info.torque, info.slip, info.stuck, info.power, info.human_work, info.motor_work,
        info.slip_work, info.stopping, info.transfer, info.kinetic_before, info.kinetic_after,
        info.hand_torque, info.velocity, info.passes, to_scalar,
    )  # fmt: skip
    if to_scalar.any():
        _scalar_rows(dev, np.flatnonzero(to_scalar), th1, th2, w1, w2, coil, command, fx, fy, h,
                     tm[:, 0], tm[:, 1], stops, out, info)  # fmt: skip
    return tuple(out), info


def _violates(rows, has, th1, th2, h, v1, v2) -> np.ndarray:
    """(N,) bool: the velocity breaks some joint stop n·v ≥ b beyond the scalar solver's
    round-off allowance (then the scalar outer active set would impose it)."""
    # members whose angles after the step stay clear of every limit by far more than the
    # allowance cannot break one: only the others are checked exactly
    c = rows[:, :, 2]
    e1, e2 = th1 + h * v1, th2 + h * v2
    clear = 1e-9
    near = (e1 - c[:, 0] < clear) | (-c[:, 1] - e1 < clear) | (e2 - c[:, 2] < clear) | (-c[:, 3] - e2 < clear)
    el = e2 - e1
    near |= (el - c[:, 4] < clear) | (-c[:, 5] - el < clear)
    near &= has
    out = np.zeros(len(th1), dtype=bool)
    if near.any():
        i = np.flatnonzero(near)
        out[i] = _violates_exact(rows[i], th1[i], th2[i], h, v1[i], v2[i])
    return out


def _violates_exact(rows, th1, th2, h, v1, v2) -> np.ndarray:
    n1, n2, c = rows[:, :, 0], rows[:, :, 1], rows[:, :, 2]
    b = np.minimum(0.0, (c - (n1 * th1[:, None] + n2 * th2[:, None])) / h)
    nv1, nv2 = n1 * v1[:, None], n2 * v2[:, None]
    gap = nv1 + nv2 - b
    tol = 1e-12 * (1.0 + np.abs(b) + np.abs(nv1) + np.abs(nv2))
    return (gap < -tol).any(axis=1)


def _scalar_rows(dev, idx, th1, th2, w1, w2, coil, command, fx, fy, h, tm1, tm2, stops, out, info) -> None:
    """Step members ``idx`` with the scalar ``dynamics.step`` and write their results into
    ``out`` (state arrays) and ``info`` (in place)."""
    for i in idx:
        state = State((float(th1[i]), float(th2[i])), (float(w1[i]), float(w2[i])), tuple(map(float, coil[i])))
        try:
            st, si = dynamics.step(dev.devices[i], state, tuple(map(float, command[i])), (float(fx[i]), float(fy[i])),
                                   h, motor_torque=(float(tm1[i]), float(tm2[i])), stops=stops)  # fmt: skip
        except dynamics.StepError as e:
            raise dynamics.StepError(f"batch member {i}: {e}") from None
        out[0][i], out[1][i] = st.theta
        out[2][i], out[3][i] = st.omega
        out[4][i] = st.coil
        for name in BatchStepInfo._fields:
            getattr(info, name)[i] = getattr(si, name)
