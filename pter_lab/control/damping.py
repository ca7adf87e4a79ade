"""Programmable damping (paper Eq. 2–9).

Each actuator acts as a damper on its own slip, τ_i = −c_i·s_i with c_i ≥ 0, so the joint
torque is −C θ̇ with C = Σ c_i a_i a_iᵀ = [[c1+c3+c4, c4−c3], [c4−c3, c2+c3+c4]] (Eq. 5–6; the
paper's Eq. 6 writes c1 where c2 belongs). The task-space damper B_x, stiff along the path
normal and soft along its tangent, maps to C* = Jᵀ R B_x Rᵀ J (Eq. 9). The c_i are the
non-negative least-squares fit of C(c) to C* (exact: every support is tried); C* is reachable exactly only when it is
diagonally dominant (|C*12| ≤ C*11, C*22), and the fit residual is reported otherwise. Each c_i
is realised as the capacity c_i·|s_i| of a friction actuator, with s_i the sensed slip.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from pter_lab.control.base import ControlOutput, Observation, Param
from pter_lab.control.common import PathLaw, kinematics
from pter_lab.physics.friction import A_COLS

# Rows (C11, C12, C22) of C(c) = Σ c_i a_i a_iᵀ, columns c1..c4.
_FIT = np.array([[a1 * a1 for a1, a2 in A_COLS], [a1 * a2 for a1, a2 in A_COLS], [a2 * a2 for a1, a2 in A_COLS]])


# Weight of each row of C(c): the off-diagonal row counts √2, so that the residual is the
# Frobenius norm of the 2×2 error.
FIT_WEIGHTS = (1.0, math.sqrt(2.0), 1.0)
_F = _FIT * np.array(FIT_WEIGHTS)[:, None]  # (3, 4)
# The supports the fit can end on. C(c) lives in R³ and the reachable set is the cone of the 4
# columns, so the point of it nearest to a target outside lies on a face of at most 2 of them.
_SUPPORTS = tuple(s for k in (1, 2) for s in itertools.combinations(range(4), k))
SUPPORT_COLS = np.array([list(s) + [-1] * (2 - len(s)) for s in _SUPPORTS], dtype=np.int64)
"""(10, 2) the columns of each support (−1: none)."""
SUPPORT_K = np.array([len(s) for s in _SUPPORTS], dtype=np.int64)
SUPPORT_F = np.zeros((len(_SUPPORTS), 3, 2))
"""(10, 3, 2) the support's weighted columns F_s."""
SUPPORT_G = np.zeros((len(_SUPPORTS), 2, 2))
"""(10, 2, 2) (F_sᵀF_s)⁻¹ᵀ of each support."""
for _j, _s in enumerate(_SUPPORTS):
    _fs = _F[:, list(_s)]
    SUPPORT_F[_j, :, : len(_s)] = _fs
    SUPPORT_G[_j, : len(_s), : len(_s)] = np.linalg.inv(_fs.T @ _fs).T
# the same tables as Python lists, for the scalar law (indexing a list is cheaper than an array)
_TABLES = (SUPPORT_K.tolist(), SUPPORT_F.tolist(), SUPPORT_G.tolist())
_COLS = SUPPORT_COLS.tolist()


def fit_on_supports(c11, c12, c22, w, ks, fs, gs):
    """The non-negative least-squares fit of the weighted C(c) to (c11, c12, c22) by trying
    every support (a plain function on floats: the scalar law calls it, the batch engine
    compiles it; tables as lists or arrays). Returns (j, x0, x1, residual): the support j of
    the nearest reachable C (−1: c = 0), its one or two coefficients, and the residual."""
    b0, b1, b2 = c11 * w[0], c12 * w[1], c22 * w[2]
    best_r = math.sqrt((b0 * b0 + b1 * b1) + b2 * b2)  # the empty support: c = 0
    best0, best1, best_j = 0.0, 0.0, -1
    for j in range(len(ks)):
        k, f, g = ks[j], fs[j], gs[j]
        # least squares on the support: x = (bᵀ F_s)(F_sᵀF_s)⁻ᵀ
        bf0 = (b0 * f[0][0] + b1 * f[1][0]) + b2 * f[2][0]
        bf1 = (b0 * f[0][1] + b1 * f[1][1]) + b2 * f[2][1]
        if k == 1:
            x0, x1 = bf0 * g[0][0], 0.0
        else:
            x0 = bf0 * g[0][0] + bf1 * g[1][0]
            x1 = bf0 * g[0][1] + bf1 * g[1][1]
        rr = 0.0
        for i in range(3):
            bi = b0 if i == 0 else (b1 if i == 1 else b2)
            ri = (x0 * f[i][0] if k == 1 else x0 * f[i][0] + x1 * f[i][1]) - bi
            rr = ri * ri if i == 0 else rr + ri * ri
        r = math.sqrt(rr)
        if x0 >= 0.0 and (k == 1 or x1 >= 0.0) and r < best_r:
            best_r, best0, best1, best_j = r, x0, x1, j
    return best_j, best0, best1, best_r


def fit_into(c11, c12, c22, w, cols, ks, fs, gs, c):
    """:func:`fit_coefficients` into ``c`` (4 slots, a list or an array row), returning the
    residual; the support tables as lists or arrays (a plain function: the scalar law calls it,
    the batch engine compiles it)."""
    a = abs(c12)
    if a <= c11 and a <= c22:
        c[0], c[1] = c11 - a, c22 - a
        c[2], c[3] = (a, 0.0) if c12 < 0 else (0.0, a)
        return 0.0
    j, x0, x1, res = fit_on_supports(c11, c12, c22, w, ks, fs, gs)
    for col in range(4):
        c[col] = 0.0
    if j >= 0:
        c[cols[j][0]] = x0
        if ks[j] == 2:
            c[cols[j][1]] = x1
    return res


def fit_coefficients(c11: float, c12: float, c22: float) -> tuple[tuple[float, float, float, float], float]:
    """Non-negative c (N·m·s/rad) with C(c) nearest to the target; returns (c, residual).

    When the target is diagonally dominant the fit is exact; of its many exact solutions
    this takes the one using one clutch only (c3 = max(−C12, 0), c4 = max(C12, 0)). Otherwise
    the non-negative least-squares solution (:func:`fit_on_supports`: every support of one or
    two columns, the exact optimum; tested against ``scipy.optimize.nnls``), whose residual
    ‖C(c) − C*‖ (Frobenius, C12 counted twice) is > 0.
    """
    c = [0.0, 0.0, 0.0, 0.0]
    res = fit_into(c11, c12, c22, FIT_WEIGHTS, _COLS, *_TABLES, c)
    return (c[0], c[1], c[2], c[3]), res


class Damping(PathLaw):
    name = "damping"
    doc = "Programmable damping: a task-space damper stiff across the path, soft along it, fitted by NNLS."
    params = (
        Param("normal_damping", 500.0, "N·s/m", "damper across the path", 0.0, 1000.0, 1.0),
        Param("tangent_damping", 1.0, "N·s/m", "damper along the path", 0.0, 1000.0, 0.5),
    )

    def control(self, obs: Observation) -> ControlOutput:
        kin = kinematics(self.device, obs)
        bn, bt = self.p["normal_damping"], self.p["tangent_damping"]
        if self.path is not None:
            (tx, ty), (nx, ny) = self.frame.at(self.path, kin.x)[3:5]
        else:
            tx, ty, nx, ny = 1.0, 0.0, 0.0, 1.0
        c11, c12, c22 = joint_damping(bn, bt, tx, ty, nx, ny, kin.jac)
        c, residual = fit_coefficients(c11, c12, c22)
        w1, w2 = obs.omega
        slips = (w1, w2, w1 - w2, w1 + w2)
        caps = tuple(min(ci * abs(s), a.max_torque) for ci, s, a in zip(c, slips, self.device.actuators))
        # desired torque −C* θ̇ and the one the fitted dampers give, −C(c) θ̇ (on the sensed slips)
        tau_d = (-(c11 * w1 + c12 * w2), -(c12 * w1 + c22 * w2))
        tau_a = (
            -(caps[0] * _sgn(slips[0]) + caps[2] * _sgn(slips[2]) + caps[3] * _sgn(slips[3])),
            -(caps[1] * _sgn(slips[1]) - caps[2] * _sgn(slips[2]) + caps[3] * _sgn(slips[3])),
        )
        err = math.hypot(tau_a[0] - tau_d[0], tau_a[1] - tau_d[1])
        reachable = err <= 1e-9 * (1.0 + math.hypot(*tau_d))
        return ControlOutput(caps, tau_d, tau_a, reachable, extra={"fit_residual": residual})  # type: ignore[arg-type]


def _sgn(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def joint_damping(bn, bt, tx, ty, nx, ny, jac):
    """C* = Jᵀ R B_x Rᵀ J (N·m·s/rad) as (c11, c12, c22), for a damper ``bn`` across and ``bt``
    along the path (N·s/m) in the path frame (t, n); on floats or on (N,) arrays alike (the
    batched law calls it too)."""
    # world-frame damper R B_x Rᵀ
    b11 = bn * nx * nx + bt * tx * tx
    b12 = bn * nx * ny + bt * tx * ty
    b22 = bn * ny * ny + bt * ty * ty
    (j11, j12), (j21, j22) = jac
    # C* = Jᵀ B J
    p11, p12 = b11 * j11 + b12 * j21, b11 * j12 + b12 * j22
    p21, p22 = b12 * j11 + b22 * j21, b12 * j12 + b22 * j22
    return j11 * p11 + j21 * p21, j11 * p12 + j21 * p22, j12 * p12 + j22 * p22
