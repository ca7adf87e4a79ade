"""The least-norm impulse split of the friction step, and the step's decision at joint stops.

When several actuators are stuck (and stops touched) the impulse M(v⁺ − v*) they share is not
unique: the step reports the least-norm split. It must reproduce the momentum balance to
round-off, respect every capacity, and be the least-norm one (checked against an independent
solver). At a stop the step velocity is decided by the optimality conditions: a stuck
actuator has a slip of exactly 0 and v⁺ is the optimum the problem was built around.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear, minimize

from pter_lab.control import make_law
from pter_lab.physics.device import Device
from pter_lab.physics.friction import A_COLS, Stop, least_norm_split, solve
from pter_lab.physics.hand import HandScript, ScriptedForce
from pter_lab.session import Session

A = np.array(A_COLS).T  # (2, 4)
# stop normals of Device.stop_rows: θ1 lower/upper, θ2 lower/upper, elbow lower/upper
NORMALS = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (-1.0, 1.0), (1.0, -1.0))
# exact points of each slip line a_iᵀv = 0 (t times these has a_iᵀv == 0.0 in floats)
LINE_DIRS = ((0.0, 1.0), (-1.0, 0.0), (1.0, 1.0), (-1.0, 1.0))
# Balance: the split solves one 2x2 system per clip pattern, so round-off (a few ε times the
# conditioning of the columns) is all that may remain.
_BALANCE_TOL = 1e-12
# Reference: BVLS on a penalised form, error ~2e-10 of |r| when its polish does not apply.
_REFERENCE_TOL = 1e-9


def inertias(rng, n):
    m11, m22 = rng.uniform(0.01, 0.1, (2, n))
    m12 = rng.uniform(-0.9, 0.9, n) * np.sqrt(m11 * m22)
    return m11, m12, m22


def held_problems(rng, n):
    """Problems whose optimum is v⁺ = 0 with 2, 3 or 4 actuators on (capacities 0.2–3 N·m at
    1 ms, the others off) and, in a third of them, one stop at its limit (b = 0): M v* =
    −(Aλ + nμ) with λ in its box and about half its components at ±w_i, so the capacities bind."""
    m11, m12, m22 = inertias(rng, n)
    n_on = rng.integers(2, 5, n)
    order = np.argsort(rng.random((n, 4)), axis=1)
    on = np.zeros((n, 4), bool)
    np.put_along_axis(on, order, np.arange(4)[None, :] < n_on[:, None], axis=1)
    w = np.where(on, rng.uniform(0.2e-3, 3e-3, (n, 4)), 0.0)
    u = rng.uniform(-1.0, 1.0, (n, 4))
    u = np.where(rng.random((n, 4)) < 0.5, np.sign(u), u)
    f = (w * u) @ A.T  # (n, 2): A λ
    has_stop = rng.random(n) < 1 / 3
    normal = np.array(NORMALS)[rng.integers(0, 6, n)]
    f += np.where(has_stop[:, None], rng.uniform(0.0, 3e-3, (n, 1)) * normal, 0.0)
    det = m11 * m22 - m12 * m12
    vs1 = -(m22 * f[:, 0] - m12 * f[:, 1]) / det
    vs2 = -(-m12 * f[:, 0] + m11 * f[:, 1]) / det
    out = []
    for k in range(n):
        stops = (Stop(float(normal[k, 0]), float(normal[k, 1]), 0.0),) if has_stop[k] else ()
        out.append((float(m11[k]), float(m12[k]), float(m22[k]), float(vs1[k]), float(vs2[k]),
                    (float(w[k, 0]), float(w[k, 1]), float(w[k, 2]), float(w[k, 3])), stops))  # fmt: skip
    return out


def random_problems(rng, n):
    """Random v* and capacities (some zero, some large enough to hold everything)."""
    m11, m12, m22 = inertias(rng, n)
    vs = rng.normal(0.0, 1.0, (n, 2)) * 10 ** rng.uniform(-3, 1, (n, 1))
    w = rng.uniform(0.0, 0.01, (n, 4)) * (rng.random((n, 4)) > 0.2) * 10 ** rng.uniform(-1, 1, (n, 1))
    return [(float(m11[k]), float(m12[k]), float(m22[k]), float(vs[k, 0]), float(vs[k, 1]),
             tuple(float(x) for x in w[k]), ()) for k in range(n)]  # fmt: skip


def balance_residuals(problems, results):
    """|Aλ + Nμ − M(v⁺ − v*)| / |M(v⁺ − v*)| per problem, in extended precision.

    v⁺ is a float, so M(v⁺ − v*) itself is known only to ~ε·|M v*|: where friction changes
    the velocity by less than 1e-3 of v* (all slipping, tiny capacities) the denominator is
    1e-3·|M v*| instead (the split plays no part there)."""
    ld = np.longdouble
    m = np.array([p[:3] for p in problems], dtype=ld)
    vs = np.array([p[3:5] for p in problems], dtype=ld)
    v = np.array([r.v for r in results], dtype=ld)
    lam = np.array([r.impulse for r in results], dtype=ld)
    nmu = np.zeros((len(problems), 2), dtype=ld)
    for k, (p, r) in enumerate(zip(problems, results)):
        for s, mu in zip(p[6], r.stop_impulse):
            nmu[k] += ld(mu) * np.array([s.n1, s.n2], dtype=ld)
    d = v - vs
    q = np.stack([m[:, 0] * d[:, 0] + m[:, 1] * d[:, 1], m[:, 1] * d[:, 0] + m[:, 2] * d[:, 1]], axis=1)
    b = lam @ A.T.astype(ld) + nmu - q
    mvs = np.hypot(m[:, 0] * vs[:, 0] + m[:, 1] * vs[:, 1], m[:, 1] * vs[:, 0] + m[:, 2] * vs[:, 1])
    return np.hypot(b[:, 0], b[:, 1]) / np.maximum(np.hypot(q[:, 0], q[:, 1]), np.maximum(1e-3 * mvs, ld(1e-300)))


def binding_splits(lam, w, stuck) -> int:
    """How many splits of ≥ 2 stuck actuators the unconstrained least-norm split Gᵀ(GGᵀ)⁻¹r
    would put beyond a capacity (the hard case), over (n, 4) arrays; one pseudo-inverse per
    stuck pattern."""
    use = stuck & (w > 0.0)
    count = 0
    for mask in {tuple(row) for row in use}:
        cols = [i for i in range(4) if mask[i]]
        if len(cols) < 2:
            continue
        rows = np.all(use == np.array(mask), axis=1)
        G = A[:, cols]
        z = (np.linalg.pinv(G) @ (G @ lam[rows][:, cols].T)).T
        count += int(np.sum(np.any(np.abs(z) > w[rows][:, cols] * (1 + 1e-9), axis=1)))
    return count


def test_balance_to_round_off_on_100000_problems_with_2_to_4_stuck_actuators():
    """The old split (a 60-step semismooth Newton) left up to ~1e-2 relative here."""
    rng = np.random.default_rng(11)
    problems = held_problems(rng, 80_000) + random_problems(rng, 20_000)
    results = [solve(*p) for p in problems]
    res = balance_residuals(problems, results)
    worst = int(np.argmax(res))
    assert res[worst] <= _BALANCE_TOL, (problems[worst], results[worst], float(res[worst]))
    lam = np.array([r.impulse for r in results])
    w = np.array([p[5] for p in problems])
    stuck = np.array([r.stuck for r in results])
    mu = np.array([r.stop_impulse[0] if r.stop_impulse else 0.0 for r in results])
    assert np.all(np.abs(lam) <= w) and np.all(mu >= 0.0)
    # the set holds the cases it claims: 2, 3 and 4 stuck actuators with capacity, binding
    # splits (among those without a stop), stops that push
    n_stuck = np.sum(stuck & (w > 0.0), axis=1)
    counts = {k: int(np.sum(n_stuck == k)) for k in (2, 3, 4)}
    assert min(counts.values()) > 15_000, counts
    no_stop = mu == 0.0
    binding = binding_splits(lam[no_stop], w[no_stop], stuck[no_stop])
    assert binding > 10_000, binding
    assert np.sum(mu > 0.0) > 10_000


def reference_split(cols, lo, hi, r, weight=1e6):
    """min ½‖z‖² s.t. Gz = r, lo ≤ z ≤ hi by scipy's BVLS on the penalised problem
    min ‖z‖² + K²‖Gz − r‖² (O(1/K²) from the answer, O(K·ε) of conditioning), then polished:
    the components BVLS put at a bound kept, the others by numpy's pseudo-inverse when that
    stays within the bounds."""
    G = np.array(cols, dtype=float).T
    lo, hi = np.array(lo), np.array(hi)
    scale = np.abs(r).max()
    if scale == 0.0:
        return np.zeros(G.shape[1])
    stacked = np.vstack([weight * G, np.eye(G.shape[1])])
    rhs = np.concatenate([weight * r / scale, np.zeros(G.shape[1])])
    z = lsq_linear(stacked, rhs, bounds=(lo / scale, hi / scale), method="bvls", tol=1e-15).x * scale
    at = (z <= lo) | (z >= hi)
    if (~at).any():
        zp = z.copy()
        zp[~at] = np.linalg.pinv(G[:, ~at]) @ (r - G[:, at] @ z[at])
        if np.all(zp >= lo - 1e-14 * scale) and np.all(zp <= hi + 1e-14 * scale):
            return zp
    return z


def random_split(rng):
    """A split problem as the friction step poses it: some actuator columns (|z| ≤ w) and
    some stop normals (z ≥ 0), r = G·z₀ with z₀ inside the bounds, often on them."""
    n_act = rng.integers(0, 5)
    acts = sorted(rng.choice(4, size=n_act, replace=False))
    n_stop = rng.integers(0 if n_act >= 2 else 2 - n_act, 3)
    normals = [NORMALS[k] for k in rng.choice(6, size=n_stop, replace=False)]
    cols = [A_COLS[i] for i in acts] + normals
    w = rng.uniform(0.1, 3.0, n_act) * 10 ** rng.uniform(-4, -2)
    lo = list(-w) + [0.0] * n_stop
    hi = list(w) + [math.inf] * n_stop
    z0 = np.concatenate([w * rng.uniform(-1, 1, n_act), rng.exponential(1e-3, n_stop)])
    on_bound = rng.random(len(z0)) < 0.4
    z0[:n_act] = np.where(on_bound[:n_act], np.sign(z0[:n_act]) * w, z0[:n_act])
    z0[n_act:] = np.where(on_bound[n_act:], 0.0, z0[n_act:])
    r = np.array(cols, dtype=float).T @ z0
    return cols, lo, hi, r


def test_split_equals_an_independent_solver_on_3000_problems():
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(3000):
        cols, lo, hi, r = random_split(rng)
        if not np.any(r):
            continue
        z = np.array(least_norm_split(cols, lo, hi, float(r[0]), float(r[1])))
        G = np.array(cols, dtype=float).T
        scale = np.abs(r).max()
        assert np.all(z >= np.array(lo)) and np.all(z <= np.array(hi))
        assert np.abs(G @ z - r).max() <= _BALANCE_TOL * scale
        ref = reference_split(cols, lo, hi, r)
        assert np.abs(z - ref).max() <= _REFERENCE_TOL * scale, (cols, lo, hi, r, z, ref)
        # least norm: no feasible split is shorter than the reference either
        assert z @ z <= ref @ ref * (1 + 1e-9)
        checked += 1
    assert checked > 2900


@settings(max_examples=200, deadline=None)
@given(
    acts=st.lists(st.integers(0, 3), min_size=1, max_size=4, unique=True),
    stops=st.lists(st.integers(0, 5), max_size=2, unique=True),
    z=st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
    w=st.lists(st.floats(1e-4, 1e-2), min_size=4, max_size=4),
)
def test_split_is_a_kkt_point_of_the_least_norm_problem(acts, stops, z, w):
    """z = clip(Gᵀy) for a y that G·z = r determines: the optimality conditions, checked
    directly (every component strictly inside its bounds is c_kᵀy; a clipped one has c_kᵀy
    beyond its bound), on any reachable r, including parallel columns (rank one)."""
    cols = [A_COLS[i] for i in acts] + [NORMALS[j] for j in stops]
    lo = [-w[i] for i in acts] + [0.0] * len(stops)
    hi = [w[i] for i in acts] + [math.inf] * len(stops)
    z0 = [zk * wk for zk, wk in zip(z, [w[i] for i in acts])] + [abs(zk) * 1e-2 for zk in z[4 : 4 + len(stops)]]
    G = np.array(cols, dtype=float).T
    r = G @ np.array(z0)
    out = np.array(least_norm_split(cols, lo, hi, float(r[0]), float(r[1])))
    scale = max(np.abs(r).max(), 1e-300)
    assert np.all(out >= np.array(lo)) and np.all(out <= np.array(hi))
    assert np.abs(G @ out - r).max() <= _BALANCE_TOL * max(scale, np.abs(z0).max())
    # y from the free components (rank of their columns permitting), then the sign conditions
    free = (out > np.array(lo)) & (out < np.array(hi))
    if free.any() and np.linalg.matrix_rank(G[:, free]) == 2:
        y = np.linalg.lstsq(G[:, free].T, out[free], rcond=None)[0]
        s = G.T @ y
        tol = 1e-9 * max(np.abs(out).max(), scale)
        np.testing.assert_allclose(s[free], out[free], atol=tol)
        at_lo, at_hi = ~free & (out <= np.array(lo)), ~free & (out >= np.array(hi))
        assert np.all(s[at_lo] <= np.array(lo)[at_lo] + tol) and np.all(s[at_hi] >= np.array(hi)[at_hi] - tol)


def test_the_pter_lab_run_reproduction_holds_the_handle_with_balanced_torques():
    """`manual` with random capacities 0.2–3 N·m on all four actuators, a constant 8 N push in
    a random direction, the default device, the handle at rest (coils already at their
    command): in every step that starts and ends at rest the reported torques balance the
    hand, |A·t + stop torque + Jᵀ·F| / |Jᵀ·F| ≤ 1e-12 (the old split missed by up to 0.11)."""
    dev = Device.default()
    rng = np.random.default_rng(1)
    held = binding = 0
    for trial in range(3000):
        caps = rng.uniform(0.2, 3.0, 4)
        params = dict(zip(("brake1", "brake2", "clutch_direct", "clutch_inverting"), caps))
        ang = rng.uniform(0, 2 * math.pi)
        push = ScriptedForce(0.0, 1.0, constant=(8.0 * math.cos(ang), 8.0 * math.sin(ang)))  # (2 steps)
        law = make_law("manual", dev, None, params, None, 0.001)
        s = Session(dev, None, law, dt=0.001, script=HandScript(forces=(push,)), sensors_ideal=True, seed=trial)
        s.state = s.state._replace(coil=tuple(float(c) for c in caps))
        for _ in range(2):
            before = s.state.omega
            info = s.step().info
            if before != (0.0, 0.0) or s.state.omega != (0.0, 0.0):
                break
            held += 1
            th = np.array(info.hand_torque)
            t = np.array(info.torque)
            res = A @ t + np.array(info.stop_torque) + th
            assert np.linalg.norm(res) <= _BALANCE_TOL * np.linalg.norm(th), (trial, params, info)
            assert np.all(np.abs(t) <= np.array(info.capacity) * (1 + 4e-16))  # t = λ/h rounds
            z = np.linalg.pinv(A) @ (-th - np.array(info.stop_torque))
            binding += bool(np.any(np.abs(z) > np.array(info.capacity)))
    assert held > 5000 and binding > 2000, (held, binding)


def crossing_problem(rng, offset):
    """A problem built around its optimum v⁺ on a stop line n·v ≥ b (b < 0), at its crossing
    with slip line i (offset 0: actuator i stuck, |λ_i| < w_i) or ``offset`` rad/s along the
    stop line from it (every actuator slipping): v* = v⁺ − M⁻¹(Aλ + nμ) with μ > 0 and the
    slipping λ_k = −w_k·sign(a_kᵀv⁺), so v⁺ meets the optimality conditions by construction."""
    m11, m22 = rng.uniform(0.01, 0.1, 2)
    m12 = rng.uniform(-0.9, 0.9) * math.sqrt(m11 * m22)
    while True:
        n1, n2 = NORMALS[rng.integers(0, 6)]
        i = int(rng.integers(0, 4))
        e1, e2 = LINE_DIRS[i]
        if n1 * e1 + n2 * e2 != 0.0:
            break
    b = -abs(rng.normal(0.0, 1.0)) - 0.01
    t = b / (n1 * e1 + n2 * e2)
    v = np.array([t * e1, t * e2]) + offset * np.array([-n2, n1])
    w = rng.uniform(1e-4, 6e-3, 4)
    lam = -w * np.sign(A.T @ v)
    if offset == 0.0:
        lam[i] = w[i] * rng.uniform(-0.9, 0.9)
    mu = rng.uniform(1e-4, 1e-2)
    M = np.array([[m11, m12], [m12, m22]])
    vs = v - np.linalg.solve(M, A @ lam + mu * np.array([n1, n2]))
    return float(m11), float(m12), float(m22), vs, tuple(map(float, w)), Stop(n1, n2, float(b)), v, i


def slsqp_velocity(m11, m12, m22, vs, w, stop):
    """The primal by SLSQP on its smooth form (|a_iᵀv| ≤ u_i): a different method entirely."""
    M = np.array([[m11, m12], [m12, m22]])
    w = np.array(w)

    def f(z):
        d = z[:2] - vs
        return 0.5 * d @ M @ d + w @ z[2:]

    cons = [{"type": "ineq", "fun": lambda z, i=i: z[2 + i] - A[:, i] @ z[:2]} for i in range(4)]
    cons += [{"type": "ineq", "fun": lambda z, i=i: z[2 + i] + A[:, i] @ z[:2]} for i in range(4)]
    cons += [{"type": "ineq", "fun": lambda z: stop.n1 * z[0] + stop.n2 * z[1] - stop.b}]
    z0 = np.concatenate([vs, np.abs(A.T @ vs)])
    return minimize(f, z0, constraints=cons, method="SLSQP", options={"ftol": 1e-15, "maxiter": 500}).x[:2]


@pytest.mark.parametrize("offset", [0.0, 1e-9, 1e-8, 1e-7])
def test_at_a_slip_line_stop_line_crossing_the_step_is_decided_by_optimality(offset):
    """At the crossing the stuck actuator's slip is exactly 0 and v⁺ is the constructed
    optimum to 1e-12; next to it (1e-9–1e-7 rad/s along the stop line, where the objective
    cannot tell the two apart) the actuator slips and v⁺ is still the optimum to 1e-12.
    The old least-objective choice missed by up to the offset and reported it stuck."""
    rng = np.random.default_rng(int(offset * 1e10) + 3)
    for _ in range(200):
        m11, m12, m22, vs, w, stop, v, i = crossing_problem(rng, offset)
        r = solve(m11, m12, m22, float(vs[0]), float(vs[1]), w, (stop,))
        scale = 1.0 + np.abs(vs).max()
        assert np.abs(np.array(r.v) - v).max() <= 1e-12 * scale, (r, v)
        slips = (r.v[0], r.v[1], r.v[0] - r.v[1], r.v[0] + r.v[1])
        if offset == 0.0:
            assert r.stuck[i] and slips[i] == 0.0
        else:
            assert not any(r.stuck)
        assert all(s == 0.0 for s, stuck in zip(slips, r.stuck) if stuck)
        assert r.stop_impulse[0] > 0.0
    # the construction itself against a general solver (to its own precision)
    ref = slsqp_velocity(m11, m12, m22, vs, w, stop)
    assert np.abs(ref - v).max() <= 1e-6 * scale


def test_an_unreachable_r_gets_the_least_norm_split_of_the_nearest_reachable_point():
    """r beyond what the bounds can produce: the split is that of the point of
    P = {Gz : lo ≤ z ≤ hi} nearest to r (scipy BVLS on min ‖Gz − r‖ gives the point), and
    among the splits of that point the least-norm one."""
    rng = np.random.default_rng(13)
    outside = 0
    for _ in range(1500):
        cols, lo, hi, r = random_split(rng)
        r = r * rng.uniform(1.5, 20.0) + rng.normal(0.0, 1e-3, 2)
        G = np.array(cols, dtype=float).T
        z = np.array(least_norm_split(cols, lo, hi, float(r[0]), float(r[1])))
        assert np.all(z >= np.array(lo)) and np.all(z <= np.array(hi))
        near = G @ lsq_linear(G, r, bounds=(lo, hi), method="bvls", tol=1e-15).x
        scale = np.abs(r).max()
        assert np.abs(G @ z - near).max() <= 1e-9 * scale, (cols, lo, hi, r, z, near)
        if np.abs(near - r).max() > 1e-9 * scale:
            outside += 1
            ref = reference_split(cols, lo, hi, G @ z)
            assert z @ z <= ref @ ref * (1 + 1e-9) + 1e-30, (cols, lo, hi, r, z, ref)
    assert outside > 700, outside


def kkt_certificate(m11, m12, m22, vs, w, stops, v):
    """Independent check of the optimality conditions at v, by scipy's BVLS: the least
    residual of M(v − v*) = Aλ + Nμ with λ_i = −w_i·sign(a_iᵀv) for a slipping actuator,
    |λ_i| ≤ w_i for a stuck one (slip exactly 0), μ_j ≥ 0 for a stop v touches (to 1e-12),
    μ_j = 0 for the others; relative to |M v*| + Σ w_i. 0 (to round-off) iff v is the optimum."""
    M = np.array([[m11, m12], [m12, m22]])
    s = A.T @ np.array(v)
    touched = [st for st in stops if abs(st.n1 * v[0] + st.n2 * v[1] - st.b) <= 1e-12 * (1 + abs(st.b) + 10)]
    B = np.hstack([A, np.array([[st.n1, st.n2] for st in touched]).T.reshape(2, -1)])
    w = np.array(w)
    slipping = np.where(s > 0, -w, w)
    lo = np.concatenate([np.where(s == 0.0, -w, slipping), np.zeros(len(touched))])
    hi = np.concatenate([np.where(s == 0.0, w, slipping), np.full(len(touched), np.inf)])
    fixed = lo == hi
    rhs = M @ (np.array(v) - vs) - B[:, fixed] @ lo[fixed]
    scale = np.abs(M @ vs).sum() + w.sum()
    if not (~fixed).any():
        return np.abs(rhs).max() / scale
    res = lsq_linear(B[:, ~fixed], rhs, bounds=(lo[~fixed], hi[~fixed]), method="bvls", tol=1e-15)
    return np.abs(B[:, ~fixed] @ res.x - rhs).max() / scale


def test_random_problems_at_one_or_two_stops_meet_the_optimality_conditions():
    """Stops at or short of their limit (b ≤ 0), one or two of them (corners), stop lines on a
    slip line (b = 0 with n ∥ a_i), random v* and capacities: v⁺ respects every stop and BVLS
    certifies the optimality conditions to round-off; the step never fell back to the least
    objective."""
    from pter_lab.physics.friction import _velocity_with_stops

    rng = np.random.default_rng(17)
    counts = {"stop": 0, "stop and stuck": 0, "corner": 0}
    for k in range(3000):
        m11, m22 = rng.uniform(0.01, 0.1, 2)
        m12 = rng.uniform(-0.9, 0.9) * math.sqrt(m11 * m22)
        vs = rng.normal(0.0, 2.0, 2)
        w = tuple(float(x) for x in rng.uniform(0.0, 0.02, 4) * (rng.random(4) > 0.2))
        stops = []
        for pair in rng.choice(3, size=1 + k % 2, replace=False):
            b = 0.0 if rng.random() < 0.4 else -abs(rng.normal(0.0, 1.0))
            stops.append(Stop(*NORMALS[2 * pair + rng.integers(0, 2)], float(b)))
        p = (float(m11), float(m12), float(m22), float(vs[0]), float(vs[1]), w, tuple(stops))
        r = solve(*p)
        assert _velocity_with_stops(*p)[3], p
        for stop in stops:
            assert stop.n1 * r.v[0] + stop.n2 * r.v[1] >= stop.b - 1e-12 * (1 + abs(stop.b)), (p, r)
        c = kkt_certificate(m11, m12, m22, vs, w, stops, r.v)
        assert c <= 1e-12, (p, r, c)
        pushed = any(mu > 0.0 for mu in r.stop_impulse)
        counts["stop"] += pushed
        counts["stop and stuck"] += pushed and any(s and wi > 0 for s, wi in zip(r.stuck, w))
        counts["corner"] += sum(mu > 0.0 for mu in r.stop_impulse) == 2
    assert counts["stop"] > 1000 and counts["stop and stuck"] > 300 and counts["corner"] > 50, counts
