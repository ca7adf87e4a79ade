"""The batched followers' arithmetic compiled with numba (the ``fast`` extra): loops over
members that do :class:`pter_lab.batch.users.BatchFollowers`'s numpy operations, each in its
order, so a member's force is the same to the bit (tested against the numpy code and the
scalar ``Follower``).

:meth:`BatchFollowers.force <pter_lab.batch.users.BatchFollowers.force>` runs these when
:func:`pter_lab.batch.compiled_step.enabled`; the path queries between them, the random
draws and the start of intent episodes stay where they are (batched per path, block draws,
one member at a time). ``hypot`` is CPython's ``math.hypot``
(:mod:`pter_lab.batch.pymath`), not the C library's.

Why compiled: at a study's batch sizes (200–600 members) the numpy version's ~150 operations
a step are mostly call overhead; its hypot alone (four a step, ~25 operations each) was ~40 %
of the users' stage.
"""

from __future__ import annotations

from pter_lab.batch.compiled_step import inlined, kernel
from pter_lab.batch.pymath import hypot
from pter_lab.physics import hand


@inlined
def _npmin(a, b):
    """``numpy.minimum`` of two floats (NaN propagates; of equal values, b)."""
    return a if (a < b or a != a) else b


@inlined
def _npmax(a, b):
    """``numpy.maximum`` of two floats (NaN propagates; of equal values, b)."""
    return a if (a > b or a != a) else b


_saturate = inlined(hand.saturate, hypot=hypot)  # the scalar hand's own saturation, compiled


@kernel
def seen(line, k, d, start, x, y, sx, sy):
    """Step 1: write the handle (x, y) into the (N, K, 2) delay line and read the one seen,
    x_{k−d}, or the start pose while the line fills, into sx, sy."""
    big_k = line.shape[1]
    for i in range(len(x)):
        line[i, k % big_k, 0] = x[i]
        line[i, k % big_k, 1] = y[i]
        if k >= d[i]:
            j = (k - d[i]) % big_k
            sx[i], sy[i] = line[i, j, 0], line[i, j, 1]
        else:
            sx[i], sy[i] = start[i, 0], start[i, 1]


@kernel
def reference(k, d, line, ref0, t, dt, onset, speed, lead, s_seen, s_ref_old, closed, length,
              s_ref, rate, ref_then):  # fmt: skip
    """Steps 2–3: the reference as it was d + 1 steps ago (read from the (N, K, 3) line of
    (s, x, y), or ref0 while it fills) into ref_then (N, 2), the speed along the path (the
    minimum-jerk ramp, slowed by the lead over the seen arc length) into rate, and the new
    reference arc length (clamped on open paths) into s_ref."""
    big_k = line.shape[1]
    for i in range(len(s_seen)):
        if k >= d[i] + 1:
            j = (k - d[i] - 1) % big_k
            s_then, rtx, rty = line[i, j, 0], line[i, j, 1], line[i, j, 2]
        else:
            s_then, rtx, rty = ref0[i, 0], ref0[i, 1], ref0[i, 2]
        ref_then[i, 0], ref_then[i, 1] = rtx, rty
        tau = t / onset[i]
        poly = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))  # min_jerk_ramp
        ramp = 0.0 if tau <= 0.0 else (1.0 if tau >= 1.0 else poly)
        v = speed[i] * ramp if onset[i] > 0.0 else speed[i]
        gap = s_then - s_seen[i]
        r = v * _npmin(1.0, _npmax(0.0, 1.0 - gap / lead[i]))
        s = s_ref_old[i] + r * dt
        if not closed[i]:
            s = _npmin(_npmax(s, 0.0), length[i])
            if s == length[i] or s == 0.0:
                r = 0.0
        s_ref[i], rate[i] = s, r


@kernel
def arm(k, line, s_ref, rx, ry, tx, ty, rate, ref_then, sx, sy, x, y, xd, yd, dt,
        a_w, b_w, s_w, w1x, w1y, w2x, w2y, n0, n1, correction_tau, gain, cx, cy,
        stiffness, damping, max_force, eq, fx, fy):  # fmt: skip
    """Steps 3 (the reference into its line), 4 (wander: an OU process, then one low-pass;
    w1*, w2* updated in place), 5 (the correction of the seen error; c* in place) and 6 (the
    arm's spring-damper to its equilibrium eq (N, 2), saturated): the arm force into fx, fy."""
    big_k = line.shape[1]
    for i in range(len(x)):
        line[i, k % big_k, 0] = s_ref[i]
        line[i, k % big_k, 1] = rx[i]
        line[i, k % big_k, 2] = ry[i]
        a, b, sw = a_w[i], b_w[i], s_w[i]
        u1x = a * w1x[i] + b * sw * n0[i]
        u1y = a * w1y[i] + b * sw * n1[i]
        u2x = a * w2x[i] + (1.0 - a) * u1x
        u2y = a * w2y[i] + (1.0 - a) * u1y
        w1x[i], w1y[i], w2x[i], w2y[i] = u1x, u1y, u2x, u2y
        ex, ey = ref_then[i, 0] - sx[i], ref_then[i, 1] - sy[i]
        kc = dt / correction_tau[i]
        cdx = (gain[i] * ex - cx[i]) * kc
        cdy = (gain[i] * ey - cy[i]) * kc
        cx[i], cy[i] = cx[i] + cdx, cy[i] + cdy
        eqx, eqy = rx[i] + u2x + cx[i], ry[i] + u2y + cy[i]
        vqx, vqy = rate[i] * tx[i] + cdx / dt, rate[i] * ty[i] + cdy / dt
        eq[i, 0], eq[i, 1] = eqx, eqy
        f1 = stiffness[i] * (eqx - x[i]) + damping[i] * (vqx - xd[i])
        f2 = stiffness[i] * (eqy - y[i]) + damping[i] * (vqy - yd[i])
        fx[i], fy[i] = _saturate(f1, f2, max_force[i])


@kernel
def finish(t, intent_end, intent_force, intent_point, x, y, a_n, b_n, eta_x, eta_y, m0, m1, noise, max_force,
           fx, fy):  # fmt: skip
    """Steps 7 (the push of an intent episode toward its point) and 8 (signal-dependent,
    coloured motor noise; eta_* in place, then the saturation): fx, fy in place."""
    for i in range(len(x)):
        f1, f2 = fx[i], fy[i]
        if t < intent_end[i] and intent_force[i] > 0.0:
            dx, dy = intent_point[i, 0] - x[i], intent_point[i, 1] - y[i]
            nrm = hypot(dx, dy)
            if nrm > 1e-12:
                f1 = f1 + intent_force[i] * dx / nrm
                f2 = f2 + intent_force[i] * dy / nrm
        e1 = a_n[i] * eta_x[i] + b_n[i] * m0[i]
        e2 = a_n[i] * eta_y[i] + b_n[i] * m1[i]
        eta_x[i], eta_y[i] = e1, e2
        sd = noise[i] * hypot(f1, f2)
        fx[i], fy[i] = _saturate(f1 + sd * e1, f2 + sd * e2, max_force[i])
