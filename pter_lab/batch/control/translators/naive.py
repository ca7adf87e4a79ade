"""``naive`` for N members: pseudo-inverse and clip, the scalar
:mod:`pter_lab.control.translators.naive` on arrays (same arithmetic, same ``TOL``)."""

from __future__ import annotations

import numpy as np

from pter_lab.batch.control.translators.base import BatchTranslation, batch_inputs
from pter_lab.control.translators.cone import TINY
from pter_lab.control.translators.naive import _THIRD, TOL
from pter_lab.physics.friction import A_COLS


class BatchNaiveTranslator:
    """The scalar ``NaiveTranslator`` for N members; stateless."""

    name = "naive"

    def translate(self, tau_desired: np.ndarray, directions: np.ndarray, c_max: np.ndarray) -> BatchTranslation:
        """Capacities (N·m, (N, 4)) from A⁺·``tau_desired`` (N·m, (N, 2)) kept where the sign
        agrees with ``directions`` ((N, 4) signs), clipped to ``c_max`` (N·m, (N, 4) or (4,))."""
        n, d, cm, T1, T2, finite = batch_inputs(tau_desired, directions, c_max)
        a1, a2 = np.abs(T1), np.abs(T2)  # a non-finite member reads 0 here; its reach is False below
        zero = (a1 < TINY) & (a2 < TINY)
        live = finite & ~zero
        pinv = (T1 * _THIRD, T2 * _THIRD, (T1 - T2) * _THIRD, (T1 + T2) * _THIRD)
        caps = np.zeros((n, 4))
        x = np.zeros(n)
        y = np.zeros(n)
        for i in range(4):
            di, ci, t = d[:, i], cm[:, i], pinv[i]
            keep = live & (ci > 0.0) & (((di > 0.0) & (t < 0.0)) | ((di < 0.0) & (t > 0.0)))
            mag = np.where(t < 0.0, -t, t)
            mag = np.where(mag > ci, ci, mag)
            caps[:, i] = np.where(keep, mag, 0.0)
            s = np.where(t > 0.0, mag, -mag)
            x = x + np.where(keep, s * A_COLS[i][0], 0.0)
            y = y + np.where(keep, s * A_COLS[i][1], 0.0)
        scale = np.where(a1 > a2, a1, a2)
        reach = np.maximum(np.abs(x - T1), np.abs(y - T2)) <= TOL * scale
        reach = np.where(finite, np.where(zero, True, reach), False)
        return BatchTranslation(caps, np.stack((x, y), axis=1), reach)
