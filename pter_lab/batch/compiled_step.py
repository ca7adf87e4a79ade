"""The batched physics step (:func:`pter_lab.batch.dynamics.step`) compiled with numba.

Optional (the ``fast`` extra): when numba imports, :func:`pter_lab.batch.dynamics.step` runs
this kernel; without it, the numpy code. Both are the scalar ``dynamics.step`` member by
member and pick the same faces in the same order:

- the coil lag and capacities;
- the fixed-point passes of the implicit midpoint, each an exact friction step decided by
  optimality conditions (the home sector of v* and the two rays that bound it, then every
  face outward from v*'s sector, then the origin), never by iteration on the objective;
- the impulses (slipping: −w·sign(s); one stuck actuator: the projection clipped to its
  capacity; more: the least-norm split over the free/clipped patterns);
- the books of the step.

Why compiled: on arrays every one of these is ~150 numpy calls a pass on (N,) arrays; a loop
over members does the same arithmetic with no temporary arrays (docs/benchmarks.md has the
figures). A member the kernel does not settle — a joint stop the free optimum breaks, a split
step (on the start or the end velocity), a fixed point that does not contract, a face test that
holds nowhere (a near tie), a least-norm split no pattern settles, a non-finite number — is
flagged, and the caller steps it with the scalar ``dynamics.step`` itself, as the numpy code does.

``PTER_LAB_COMPILED=0`` in the environment (or :func:`set_enabled`) turns the kernel off, e.g.
to compare both engines; compiled functions are cached next to this file.
"""

from __future__ import annotations

import math
import os
import types

import numpy as np

from pter_lab.batch import friction as bfriction
from pter_lab.physics import friction as scalar
from pter_lab.physics.dynamics import MAX_ELBOW_TURN, MAX_PASSES, PASS_TOL
from pter_lab.signals import signals_held

try:  # the `fast` extra (a Ctrl-C within its import is held to its end, not taken for "not installed")
    with signals_held():
        import numba
except ImportError:  # pragma: no cover - exercised where numba is not installed
    numba = None

AVAILABLE = numba is not None
"""numba imported (the ``fast`` extra is installed)."""

_enabled = AVAILABLE and os.environ.get("PTER_LAB_COMPILED", "1") != "0"


def enabled() -> bool:
    """Whether :func:`pter_lab.batch.dynamics.step` uses the compiled kernel."""
    return _enabled


def set_enabled(on: bool) -> bool:
    """Turn the kernel on or off (on needs numba); returns the previous setting."""
    global _enabled
    if on and not AVAILABLE:
        raise RuntimeError("the compiled batch step needs numba: pip install 'pter-lab[fast]'")
    was, _enabled = _enabled, bool(on)
    return was


# The numpy batch solver's tables (themselves the scalar's), laid out for the kernel: numba
# freezes global arrays into the compiled code.
_A, _SS, _RD, _RS, _RL = bfriction._A, bfriction._SS, bfriction._RD, bfriction._RS, bfriction._RL
_RAY_LIN = np.array(bfriction._RAY_LIN)  # (4, 8) exact small integers
_RAY_A, _RAY_AA = bfriction._RAY_A, bfriction._RAY_AA  # (8, 2), (8,)
_NORMALS = np.array(bfriction._NORMALS)  # (4, 2)
_OFFSETS = np.array(scalar._ORDER[0])  # the scalar's face order, as offsets from v*'s sector
_PATTERNS = bfriction._PATTERNS  # free (0) / low (−1) / high (+1), at least 2 free
_EIGHTHS = scalar._EIGHTHS
_TINY_DET = 1e-12


def kernel(fn, **names):
    """Compile ``fn`` for the batch engine's kernels (numba, cached next to its module); without
    numba, ``fn`` itself (plain Python, for the tests' sake: the engine then runs numpy).
    ``names`` replace globals of ``fn``'s module in the compiled copy only (e.g. ``hypot`` by
    :func:`pter_lab.batch.pymath.hypot`, CPython's algorithm, where numba would call libm's)."""
    return _compiled(fn, "never", names)


def inlined(fn, **names):
    """:func:`kernel` for a small helper of the hot loops: numba inlines it into each compiled
    caller (in its own IR, before LLVM), so the call, the tuple it returns and its table
    lookups fold into the caller's code. The arithmetic and its order are the same, so are the
    bits; the kernel takes 16–23 % less time (docs/benchmarks.md)."""
    return _compiled(fn, "always", names)


def _compiled(fn, inline: str, names: dict):
    if numba is None:
        return fn
    if names:
        fn = types.FunctionType(fn.__code__, {**fn.__globals__, **names}, fn.__name__, fn.__defaults__, fn.__closure__)
    # error_model="numpy": a division by zero gives inf/NaN as in numpy (then flagged), not an exception
    return numba.njit(cache=True, error_model="numpy", nogil=True, inline=inline)(fn)


@inlined
def _sector(k, i11, i12, i22, vs1, vs2, w):
    s0, s1, s2, s3 = _SS[k, 0], _SS[k, 1], _SS[k, 2], _SS[k, 3]
    g1 = w[0] * s0 + w[2] * s2 + w[3] * s3
    g2 = w[1] * s1 - w[2] * s2 + w[3] * s3
    sv1 = vs1 - (i11 * g1 + i12 * g2)
    sv2 = vs2 - (i12 * g1 + i22 * g2)
    ok = s0 * sv1 > 0.0 and s1 * sv2 > 0.0 and s2 * (sv1 - sv2) > 0.0 and s3 * (sv1 + sv2) > 0.0
    return sv1, sv2, ok


@inlined
def _ray(k, m11, m12, m22, mv1, mv2, w):
    d1, d2 = _RD[k, 0], _RD[k, 1]
    lin = w[0] * _RAY_LIN[0, k] + w[1] * _RAY_LIN[1, k] + w[2] * _RAY_LIN[2, k] + w[3] * _RAY_LIN[3, k]
    dmd = m11 * (d1 * d1) + 2.0 * m12 * (d1 * d2) + m22 * (d2 * d2)
    t = (d1 * mv1 + d2 * mv2 - lin) / dmd
    rv1, rv2 = t * d1, t * d2
    k1 = m11 * rv1 + m12 * rv2 - mv1 + w[0] * _RS[k, 0] + w[2] * _RS[k, 2] + w[3] * _RS[k, 3]
    k2 = m12 * rv1 + m22 * rv2 - mv2 + w[1] * _RS[k, 1] - w[2] * _RS[k, 2] + w[3] * _RS[k, 3]
    ok = t > 0.0 and abs(_RAY_A[k, 0] * k1 + _RAY_A[k, 1] * k2) <= w[_RL[k]] * _RAY_AA[k]
    return rv1, rv2, ok


@inlined
def _face(k, m11, m12, m22, i11, i12, i22, vs1, vs2, mv1, mv2, w):
    """Sector k, then the ray at its start: (v1, v2, ok) of the first whose conditions hold."""
    v1, v2, ok = _sector(k, i11, i12, i22, vs1, vs2, w)
    if ok:
        return v1, v2, True
    return _ray(k, m11, m12, m22, mv1, mv2, w)


@inlined
def velocity(m11, m12, m22, vs1, vs2, w):
    """v⁺ of one member without stops (the batch ``friction.velocity``): (v1, v2, ok); ok is
    False where no face's conditions hold (a near tie, left to the scalar enumeration).

    Args: step inertia entries (kg·m²), v* (rad/s), w: (4,) impulse capacities (N·m·s).
    """
    det = m11 * m22 - m12 * m12
    i11, i12, i22 = m22 / det, -m12 / det, m11 / det
    mv1 = m11 * vs1 + m12 * vs2
    mv2 = m12 * vs1 + m22 * vs2
    angle = math.atan2(vs2, vs1) * _EIGHTHS
    home = int(math.floor(angle)) % 8
    v1, v2, ok = _face(home, m11, m12, m22, i11, i12, i22, vs1, vs2, mv1, mv2, w)
    if ok:
        return v1, v2, True
    v1, v2, ok = _ray((home + 1) % 8, m11, m12, m22, mv1, mv2, w)
    if ok:
        return v1, v2, True
    origin = True
    for j in range(4):
        a, b = _NORMALS[j, 0], _NORMALS[j, 1]
        cap = w[0] * abs(a) + w[1] * abs(b) + w[2] * abs(a - b) + w[3] * abs(a + b)
        origin = origin and abs(a * mv1 + b * mv2) <= cap
    if origin:
        return 0.0, 0.0, True
    # every face, outward from v*'s sector (the scalar fast path's order)
    start = int(math.trunc(angle)) % 8
    for off in _OFFSETS:
        v1, v2, ok = _face((start + off) % 8, m11, m12, m22, i11, i12, i22, vs1, vs2, mv1, mv2, w)
        if ok:
            return v1, v2, True
    return 0.0, 0.0, False


@kernel
def _solve_pattern(r1, r2, lo, hi, use, free, clip_lo, clip_hi, z, s):
    """One free/clipped pattern of the least-norm split: fills z (4,) and s = Aᵀy (4,); returns
    whether its conditions hold (free columns within bounds, clipped beyond, rank 2)."""
    q1, q2 = r1, r2  # r less the clipped columns' parts, taken off one by one (the scalar's order)
    g11 = 0.0
    g12 = 0.0
    g22 = 0.0
    for i in range(4):
        fixed = (lo[i] if clip_lo[i] else 0.0) + (hi[i] if clip_hi[i] else 0.0)
        z[i] = fixed if use[i] else 0.0  # the clipped and unused columns; free ones below
        if use[i] and (clip_lo[i] or clip_hi[i]):
            q1 -= fixed * _A[i, 0]
            q2 -= fixed * _A[i, 1]
        if free[i]:
            g11 += _A[i, 0] * _A[i, 0]
            g12 += _A[i, 0] * _A[i, 1]
            g22 += _A[i, 1] * _A[i, 1]
    det = g11 * g22 - g12 * g12
    y1 = (g22 * q1 - g12 * q2) / det
    y2 = (-g12 * q1 + g11 * q2) / det
    fits = det > _TINY_DET * (g11 + g22) ** 2
    for i in range(4):
        s[i] = _A[i, 0] * y1 + _A[i, 1] * y2
        if free[i]:
            fits = fits and lo[i] <= s[i] <= hi[i]
            z[i] = s[i]
        if clip_lo[i]:
            fits = fits and s[i] <= lo[i]
        if clip_hi[i]:
            fits = fits and s[i] >= hi[i]
    return fits


@kernel
def split4(r1, r2, w, use, z, scratch):
    """Least-norm z (4,) with Σ z_i a_i = r over the actuators in ``use``, |z_i| ≤ w_i (the
    batch ``friction.split4``: the unconstrained split, then up to 4 steps of the walk on clip
    patterns, then every pattern). Fills z; returns False when no pattern settles it.
    scratch: (4, 4) float, (3, 4) bool work arrays."""
    fs, bs = scratch
    lo, hi, s, s_new = fs[0], fs[1], fs[2], fs[3]
    free, clip_lo, clip_hi = bs[0], bs[1], bs[2]
    g11 = 0.0
    g12 = 0.0
    g22 = 0.0
    for i in range(4):
        lo[i], hi[i] = (-w[i], w[i]) if use[i] else (0.0, 0.0)
        if use[i]:
            g11 += _A[i, 0] * _A[i, 0]
            g12 += _A[i, 0] * _A[i, 1]
            g22 += _A[i, 1] * _A[i, 1]
    det = g11 * g22 - g12 * g12
    y1 = (g22 * r1 - g12 * r2) / det
    y2 = (g11 * r2 - g12 * r1) / det
    ok = det > _TINY_DET * (g11 + g22) ** 2
    for i in range(4):
        s[i] = _A[i, 0] * y1 + _A[i, 1] * y2
        z[i] = s[i] if use[i] else 0.0
        ok = ok and lo[i] <= z[i] <= hi[i]
    if ok:
        return True
    for _ in range(4):
        for i in range(4):
            free[i] = use[i] and lo[i] <= s[i] <= hi[i]
            clip_lo[i] = use[i] and s[i] < lo[i]
            clip_hi[i] = use[i] and s[i] > hi[i]
        if _solve_pattern(r1, r2, lo, hi, use, free, clip_lo, clip_hi, z, s_new):
            return True
        s[:] = s_new
    for p in range(len(_PATTERNS)):
        valid = True
        for i in range(4):
            valid = valid and not (_PATTERNS[p, i] != 0 and not use[i])
            free[i] = _PATTERNS[p, i] == 0 and use[i]
            clip_lo[i] = _PATTERNS[p, i] == -1 and use[i]
            clip_hi[i] = _PATTERNS[p, i] == 1 and use[i]
        if valid and _solve_pattern(r1, r2, lo, hi, use, free, clip_lo, clip_hi, z, s_new):
            return True
    return False


@kernel
def impulses(m11, m12, m22, vs1, vs2, w, v1, v2, lam, stuck, scratch):
    """Actuator impulses λ (4,) and stuck flags (4,) of the solved velocity (filled in place,
    the batch ``friction.impulses``); returns False where the least-norm split is not settled.
    scratch: ((6, 4) float, (4, 4) bool) work arrays."""
    fs, bs = scratch
    slips, z4, use = fs[4], fs[5], bs[3]
    d1, d2 = v1 - vs1, v2 - vs2
    r1 = m11 * d1 + m12 * d2
    r2 = m12 * d1 + m22 * d2
    slips[0], slips[1], slips[2], slips[3] = v1, v2, v1 - v2, v1 + v2
    count = 0
    col = 0
    for i in range(4):
        s = slips[i]
        stuck[i] = s == 0.0  # candidates on a slip line are built exactly on it
        has = w[i] > 0.0
        lam[i] = (-w[i] if s > 0.0 else w[i]) if (has and not stuck[i]) else 0.0
        use[i] = stuck[i] and has
        if use[i]:
            count += 1
            col = i
    for i in range(4):
        r1 = r1 - lam[i] * _A[i, 0]
        r2 = r2 - lam[i] * _A[i, 1]
    if count == 1:
        c1, c2 = _A[col, 0], _A[col, 1]
        z = (c1 * r1 + c2 * r2) / (c1 * c1 + c2 * c2)
        if z < -w[col]:
            z = -w[col]
        if z > w[col]:
            z = w[col]
        lam[col] = z
    elif count >= 2:
        if not split4(r1, r2, w, use, z4, scratch):
            return False
        for i in range(4):
            if use[i]:
                lam[i] = z4[i]
    return True


@inlined
def _sinc(x):
    return 1.0 - x * x / 6.0 if abs(x) < 1e-4 else math.sin(x) / x


@inlined
def _violates(rows, th1, th2, h, v1, v2):
    """The velocity breaks a joint stop n·v ≥ b beyond the scalar solver's allowance (rows (6, 3))."""
    e1, e2 = th1 + h * v1, th2 + h * v2
    el = e2 - e1
    clear = 1e-9
    near = (e1 - rows[0, 2] < clear) or (-rows[1, 2] - e1 < clear) or (e2 - rows[2, 2] < clear)
    near = near or (-rows[3, 2] - e2 < clear) or (el - rows[4, 2] < clear) or (-rows[5, 2] - el < clear)
    if not near:
        return False
    for r in range(6):
        n1, n2 = rows[r, 0], rows[r, 1]
        b = (rows[r, 2] - (n1 * th1 + n2 * th2)) / h
        if not b < 0.0:
            b = 0.0
        nv1, nv2 = n1 * v1, n2 * v2
        gap = nv1 + nv2 - b
        if gap < -(1e-12 * (1.0 + abs(b) + abs(nv1) + abs(nv2))):
            return True
    return False


@inlined
def _finite(x):
    return not (math.isinf(x) or math.isnan(x))


@kernel
def step_members(
    m11a, m22a, m12a, l1a, l2a, c_max, decay, residual, rows, has_stops,
    theta1, theta2, omega1, omega2, coil, command, fx_a, fy_a, tm, h,
    o_th1, o_th2, o_w1, o_w2, o_coil, o_cap, o_torque, o_slip, o_stuck, o_power, o_human, o_motor,
    o_slip_work, o_stopping, o_transfer, o_ke0, o_ke1, o_hand_torque, o_velocity, o_passes, to_scalar,
):  # fmt: skip
    """One step of every member (the batch ``dynamics.step``'s vectorised path), writing the
    new state and the step's books into the ``o_*`` arrays (shapes of ``BatchStepInfo``) and
    ``to_scalar[i] = True`` for each member the caller must step with the scalar core (its
    ``o_*`` rows are then undefined). Device arrays as :class:`~pter_lab.batch.device.BatchDevice`;
    tm: (N, 2) motor torques (N·m); has_stops: (N,) bool, already AND the step's ``stops``."""
    n = len(theta1)
    w = np.empty(4)
    lam = np.empty(4)
    stuck = np.empty(4, dtype=np.bool_)
    scratch = (np.empty((6, 4)), np.empty((4, 4), dtype=np.bool_))
    for i in range(n):
        th1, th2, w1, w2 = theta1[i], theta2[i], omega1[i], omega2[i]
        fx, fy, tm1, tm2 = fx_a[i], fy_a[i], tm[i, 0], tm[i, 1]
        m11, m22, m12, l1, l2 = m11a[i], m22a[i], m12a[i], l1a[i], l2a[i]
        for j in range(4):  # coil lag: c⁺ = u + (c − u)·exp(−h/τ), u = command saturated (NaN: off)
            u = command[i, j]
            if u != u:
                u = 0.0
            u = u if u > 0.0 else 0.0
            u = u if u < c_max[i, j] else c_max[i, j]
            c = u + (coil[i, j] - u) * decay[i, j]
            o_coil[i, j] = c
            cap = c if c > residual[i, j] else residual[i, j]
            o_cap[i, j] = cap
            w[j] = h * cap
        c0 = m12 * math.cos(th1 - th2)
        p1 = m11 * w1 + c0 * w2
        p2 = c0 * w1 + m22 * w2
        ke0 = 0.5 * (w1 * p1 + w2 * p2)
        coupled = m12 != 0.0
        hand = fx != 0.0 or fy != 0.0
        implicit = hand or coupled
        bad = coupled and h * abs(w1 - w2) > MAX_ELBOW_TURN
        bad = bad or not (_finite(th1) and _finite(th2) and _finite(w1) and _finite(w2))
        bad = bad or not (_finite(fx) and _finite(fy) and _finite(tm1) and _finite(tm2))
        to_scalar[i] = bad
        if bad:
            continue
        i11_d, i22_d = 1.0 / m11, 1.0 / m22
        vt1_d, vt2_d = p1 * i11_d, p2 * i22_d
        stops = has_stops[i]
        # the fixed-point passes: a pass's v is done when it no longer changes (the scalar's rule)
        v1, v2 = w1, w2
        change, prev = np.inf, np.inf
        passes = 0
        while True:
            passes += 1
            if not implicit or change <= PASS_TOL * (1.0 + abs(v1) + abs(v2)):
                break
            if passes >= MAX_PASSES or change > prev:
                bad = True
                break
            mc, _, _, _, _, _, _, _, _, _, vs1, vs2 = _quantities(
                th1, th2, v1, v2, p1, p2, m11, m22, m12, l1, l2, fx, fy, tm1, tm2, h,
                coupled, hand, i11_d, i22_d, vt1_d, vt2_d,
            )  # fmt: skip
            if not (_finite(vs1) and _finite(vs2)):
                bad = True
                break
            nv1, nv2, ok = velocity(m11, mc, m22, vs1, vs2, w)
            if not ok or (stops and _violates(rows[i], th1, th2, h, nv1, nv2)):
                bad = True
                break
            prev, change = change, abs(nv1 - v1) + abs(nv2 - v2)
            v1, v2 = nv1, nv2
        if bad:
            to_scalar[i] = True
            continue
        mc, g1, g2, i11, i12, i22, th_1, th_2, f1, f2, vs1, vs2 = _quantities(
            th1, th2, v1, v2, p1, p2, m11, m22, m12, l1, l2, fx, fy, tm1, tm2, h,
            coupled, hand, i11_d, i22_d, vt1_d, vt2_d,
        )  # fmt: skip
        if not (_finite(vs1) and _finite(vs2)):
            to_scalar[i] = True
            continue
        v1, v2, ok = velocity(m11, mc, m22, vs1, vs2, w)
        if not ok or (stops and _violates(rows[i], th1, th2, h, v1, v2)):
            to_scalar[i] = True
            continue
        if not impulses(m11, mc, m22, vs1, vs2, w, v1, v2, lam, stuck, scratch):
            to_scalar[i] = True
            continue
        nth1, nth2 = th1 + h * v1, th2 + h * v2
        np1 = m11 * v1 + mc * v2 + 0.5 * h * g1
        np2 = mc * v1 + m22 * v2 + 0.5 * h * g2
        dx = l1 * (math.cos(nth1) - math.cos(th1)) + l2 * (math.cos(nth2) - math.cos(th2))
        dy = l1 * (math.sin(nth1) - math.sin(th1)) + l2 * (math.sin(nth2) - math.sin(th2))
        human = fx * dx + fy * dy
        chord = human - h * (th_1 * v1 + th_2 * v2)
        al1 = f1 + lam[0] + lam[2] + lam[3]
        al2 = f2 + lam[1] - lam[2] + lam[3]
        own = -0.5 * (al1 * (i11 * al1 + i12 * al2) + al2 * (i12 * al1 + i22 * al2))
        cn = m12 * math.cos(nth1 - nth2)
        detn = m11 * m22 - cn * cn
        nw1 = (m22 * np1 - cn * np2) / detn
        nw2 = (-cn * np1 + m11 * np2) / detn
        ke1 = 0.5 * (nw1 * np1 + nw2 * np2)
        if not (_finite(nth1) and _finite(nth2) and _finite(nw1) and _finite(nw2) and _finite(ke1)):
            to_scalar[i] = True
            continue
        if coupled and h * abs(nw1 - nw2) > MAX_ELBOW_TURN:  # the scalar splits on the end velocity too
            to_scalar[i] = True
            continue
        o_th1[i], o_th2[i], o_w1[i], o_w2[i] = nth1, nth2, nw1, nw2
        slips = scratch[0][4]  # as impulses left them
        # the books as the scalar sums its one sub-step into 0.0 (so a −0.0 reads 0.0 as there)
        for j in range(4):
            sw = 0.0 + lam[j] * slips[j]
            o_torque[i, j] = (0.0 + lam[j]) / h
            o_slip[i, j] = slips[j]
            o_stuck[i, j] = stuck[j]
            o_slip_work[i, j] = sw
            o_power[i, j] = sw / h
        o_human[i] = 0.0 + human
        o_motor[i] = 0.0 + h * (tm1 * v1 + tm2 * v2)
        o_stopping[i] = 0.0 + (own - chord)
        o_transfer[i, 0] = 0.0 - lam[2] * v2
        o_transfer[i, 1] = 0.0 + lam[3] * v2
        o_ke0[i], o_ke1[i] = ke0, ke1
        o_hand_torque[i, 0], o_hand_torque[i, 1] = th_1, th_2
        o_velocity[i, 0], o_velocity[i, 1] = v1, v2
        o_passes[i] = passes


@inlined
def _quantities(th1, th2, v1, v2, p1, p2, m11, m22, m12, l1, l2, fx, fy, tm1, tm2, h,
                coupled, hand, i11_d, i22_d, vt1_d, vt2_d):  # fmt: skip
    """The pass quantities at the velocity guess v (the scalar pass's arithmetic)."""
    q1 = th1 + 0.5 * h * v1
    q2 = th2 + 0.5 * h * v2
    if coupled:
        mc = m12 * math.cos(q1 - q2)
        gs = -m12 * math.sin(q1 - q2) * v1 * v2
        det = m11 * m22 - mc * mc
        i11, i12, i22 = m22 / det, -mc / det, m11 / det
        pp1 = p1 + 0.5 * h * gs
        pp2 = p2 + 0.5 * h * -gs
        vt1 = i11 * pp1 + i12 * pp2
        vt2 = i12 * pp1 + i22 * pp2
    else:
        mc, gs = 0.0, 0.0
        i11, i12, i22 = i11_d, 0.0, i22_d
        vt1, vt2 = vt1_d, vt2_d
    if hand:
        d1, d2 = 0.5 * h * v1, 0.5 * h * v2
        a1, a2 = th1 + d1, th2 + d2
        th_1 = l1 * (-math.sin(a1) * fx + math.cos(a1) * fy) * _sinc(d1)
        th_2 = l2 * (-math.sin(a2) * fx + math.cos(a2) * fy) * _sinc(d2)
    else:
        th_1, th_2 = 0.0, 0.0
    f1, f2 = h * (th_1 + tm1), h * (th_2 + tm2)
    vs1 = vt1 + i11 * f1 + i12 * f2
    vs2 = vt2 + i12 * f1 + i22 * f2
    return mc, gs, -gs, i11, i12, i22, th_1, th_2, f1, f2, vs1, vs2
