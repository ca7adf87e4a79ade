"""Programmable damping (paper Eq. 2–9), batched: the scalar :mod:`pter_lab.control.damping`
for N members.

The non-negative fit of C(c) = Σ c_i a_i a_iᵀ to C* takes the scalar's closed form where C*
is diagonally dominant. Elsewhere C* lies outside the cone {C(c) : c ≥ 0}, so its (weighted)
projection lies on a face of that cone spanned by at most two of the four columns (any three
are independent, so every face is spanned by exactly two); the batch solves the least-squares
problem on each of the ten supports of size ≤ 2 (and the empty one) and keeps the feasible
one of least residual. That is the scalar law's own fit (:func:`pter_lab.control.damping.fit_on_supports`,
compiled here), so the batch's coefficients are the scalar's to the bit; the unique optimum
``scipy.optimize.nnls`` finds, to round-off (tested).
"""

from __future__ import annotations

import numpy as np

from pter_lab.batch import compiled_step
from pter_lab.batch.compiled_step import kernel
from pter_lab.batch.control.base import BatchControlOutput
from pter_lab.batch.control.common import BatchPathLaw, kinematics
from pter_lab.batch.pymath import hypot_array
from pter_lab.control.damping import (
    FIT_WEIGHTS,
    SUPPORT_COLS,
    SUPPORT_F,
    SUPPORT_G,
    SUPPORT_K,
    Damping,
    fit_into,
    fit_on_supports,
    joint_damping,
)

# the scalar fit's supports (pter_lab.control.damping), as Python floats for the numpy path: the
# products with them are written out term by term (below), in a fixed order, so that a member's
# fit never depends on how many members share the batch (a matrix product on stacked rows may go
# through BLAS, whose summation order depends on the shape)
_W = np.array(FIT_WEIGHTS)
_SUPPORT_DATA = tuple(
    (tuple(int(c) for c in SUPPORT_COLS[j] if c >= 0), SUPPORT_F[j, :, : SUPPORT_K[j]].tolist(),
     SUPPORT_G[j, : SUPPORT_K[j], : SUPPORT_K[j]].tolist())
    for j in range(len(SUPPORT_K))
)  # fmt: skip
_fit_into = kernel(fit_into, fit_on_supports=kernel(fit_on_supports))


@kernel
def _fit_members(c11, c12, c22, w, cols, ks, fs, gs, c, res):
    """The scalar ``fit_coefficients`` member by member: its own :func:`fit_into`, compiled."""
    for m in range(len(c11)):
        res[m] = _fit_into(c11[m], c12[m], c22[m], w, cols, ks, fs, gs, c[m])


def fit_coefficients(c11: np.ndarray, c12: np.ndarray, c22: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The scalar ``fit_coefficients`` for every member: ((N, 4) c, (N,) residual).

    Every member's numbers are elementwise arithmetic on that member alone (no matrix product
    over the batch), so they are the same to the bit whatever else is in the batch; with numba
    a compiled loop over members does the same operations."""
    n = c11.shape[0]
    if compiled_step.enabled():
        c, res = np.empty((n, 4)), np.empty(n)
        _fit_members(*(np.ascontiguousarray(v, dtype=float) for v in (c11, c12, c22)), _W, SUPPORT_COLS, SUPPORT_K,
                     SUPPORT_F, SUPPORT_G, c, res)  # fmt: skip
        return c, res
    a = np.abs(c12)
    dom = (a <= c11) & (a <= c22)
    c = np.zeros((n, 4))
    c[:, 0] = c11 - a
    c[:, 1] = c22 - a
    c[:, 2] = np.where(c12 < 0, a, 0.0)
    c[:, 3] = np.where(c12 < 0, 0.0, a)
    res = np.zeros(n)
    idx = np.flatnonzero(~dom)
    if idx.size:
        b = (c11[idx] * _W[0], c12[idx] * _W[1], c22[idx] * _W[2])
        best_r = np.sqrt((b[0] * b[0] + b[1] * b[1]) + b[2] * b[2])  # the empty support: c = 0
        best_c = np.zeros((idx.size, 4))
        for sup, f, ginv_t in _SUPPORT_DATA:
            k = len(sup)
            # least squares on the support: x = (bᵀ F_s)(F_sᵀF_s)⁻ᵀ, (M,) per column
            bf = [(b[0] * f[0][j] + b[1] * f[1][j]) + b[2] * f[2][j] for j in range(k)]
            x = [bf[0] * ginv_t[0][j] if k == 1 else bf[0] * ginv_t[0][j] + bf[1] * ginv_t[1][j] for j in range(k)]
            rr = None
            for i in range(3):
                ri = (x[0] * f[i][0] if k == 1 else x[0] * f[i][0] + x[1] * f[i][1]) - b[i]
                rr = ri * ri if rr is None else rr + ri * ri
            r = np.sqrt(rr)
            better = (x[0] >= 0.0) & (r < best_r) if k == 1 else (x[0] >= 0.0) & (x[1] >= 0.0) & (r < best_r)
            best_r = np.where(better, r, best_r)
            for col in range(4):
                new = x[sup.index(col)] if col in sup else 0.0
                best_c[:, col] = np.where(better, new, best_c[:, col])
        c[idx] = best_c
        res[idx] = best_r
    return c, res


class BatchDamping(BatchPathLaw):
    scalar = Damping

    def control(self, t, theta, omega, force) -> BatchControlOutput:
        kin = kinematics(self.device, theta, omega, force)
        bn, bt = self.p["normal_damping"], self.p["tangent_damping"]
        tx, ty, nx, ny, _e = self.path_frame(kin)
        c11, c12, c22 = joint_damping(bn, bt, tx, ty, nx, ny, kin.jac)
        c, residual = fit_coefficients(c11, c12, c22)
        w1, w2 = omega[:, 0], omega[:, 1]
        slips = np.stack((w1, w2, w1 - w2, w1 + w2), axis=1)
        caps = np.minimum(c * np.abs(slips), self.c_max)
        sg = np.sign(slips)
        tau_d = np.stack((-(c11 * w1 + c12 * w2), -(c12 * w1 + c22 * w2)), axis=1)
        tau_a = np.stack(
            (
                -(caps[:, 0] * sg[:, 0] + caps[:, 2] * sg[:, 2] + caps[:, 3] * sg[:, 3]),
                -(caps[:, 1] * sg[:, 1] - caps[:, 2] * sg[:, 2] + caps[:, 3] * sg[:, 3]),
            ),
            axis=1,
        )
        err = hypot_array(tau_a[:, 0] - tau_d[:, 0], tau_a[:, 1] - tau_d[:, 1])
        reachable = err <= 1e-9 * (1.0 + hypot_array(tau_d[:, 0], tau_d[:, 1]))
        return BatchControlOutput(caps, tau_d, tau_a, reachable, extra={"fit_residual": residual})
