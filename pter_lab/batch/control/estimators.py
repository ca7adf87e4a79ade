"""The model-based Kalman estimator for N members at once, member by member the scalar one.

:class:`BatchKalman` is :class:`pter_lab.control.estimators.kalman.ModelKalman` written on
arrays, with the scalar's operations in the scalar's order:

1. **Predict** every member that was told its commands with the batched physics step
   (:func:`pter_lab.batch.dynamics.step`, which itself hands the rare members with a stop,
   a split step or a non-contracting fixed point to the scalar ``dynamics.step``), from the
   previous estimate, the tracked coil state, the sent capacity commands, the sensed force
   and (the active twin) the motor torque. Should a member's step raise ``StepError``, every
   member of that prediction is stepped by the scalar ``dynamics.step`` instead, and the
   failing ones coast (θ += h·ω), as the scalar estimator does.
2. **Propagate the covariance**, ten numbers per member (the 2×2 blocks P_θθ, P_θω, P_ωω),
   with the constant-velocity F and the process noise σ_F²·G Gᵀ + σ_a²·h·I, G = h·M⁻¹Jᵀ at
   the previous estimate.
3. **Correct** with the measured angles through the closed-form 2×2 gain, or restart a
   member from the measurement (and the sensors' velocity) when its innovation exceeds
   ``RESET_INNOVATION`` quanta on a joint.

With the compiled kernel on (:mod:`pter_lab.batch.compiled_step`), steps 2 and 3 run member
by member in compiled code, the same arithmetic in the same order.

The constants (σ_a, the restart threshold and velocity σs) are the scalar module's own,
imported, never re-declared; each member's q, R and σ_F are read from its device's sensor
specification exactly as the scalar constructor does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pter_lab.batch import compiled_step, pymath
from pter_lab.batch import dynamics as bdynamics
from pter_lab.batch.device import BatchDevice
from pter_lab.control.estimators import kalman
from pter_lab.physics import dynamics
from pter_lab.physics.device import Device
from pter_lab.physics.dynamics import State


class BatchKalman:
    """N :class:`~pter_lab.control.estimators.kalman.ModelKalman` filters on arrays.

    The scalar protocol with a batch axis and a member mask: :meth:`update` for the members
    where ``mask`` is True returns what each scalar ``update`` would, :meth:`commanded` stores
    each member's sent commands for its next prediction, :meth:`reset` forgets the members
    of a mask. Members outside a call's mask are left exactly as they were.

    Args:
        devices: the N nominal devices (their ``sensors`` give σ_F, q and σ_n).
        dt: control period (s).
    """

    name = "kalman"

    def __init__(self, devices: Sequence[Device], dt: float, stack: BatchDevice | None = None) -> None:
        self.devices = tuple(devices)
        self.n = n = len(self.devices)
        self.dt = dt
        self.batch_device = BatchDevice.from_devices(self.devices, dt, reuse=stack)  # the law's, if it is this
        self._sub: tuple[np.ndarray, BatchDevice] | None = None
        q, r, fv = np.empty(n), np.empty(n), np.empty(n)
        for i, d in enumerate(self.devices):  # the scalar constructor's arithmetic, per member
            spec = d.sensors
            qi = math.radians(spec.angle_range_deg) / (2**spec.angle_bits)
            sigma = math.sqrt(qi * qi / 12.0 + math.radians(spec.angle_noise_deg) ** 2)
            q[i], r[i], fv[i] = qi, sigma * sigma, spec.force_noise_N**2
        self.quantum, self.r, self.force_var = q, r, fv
        sa = kalman.MODEL_NOISE
        self.model_var = sa * sa * dt
        self.theta = np.zeros((n, 2))
        """(N, 2) estimated angles (rad)."""
        self.omega = np.zeros((n, 2))
        """(N, 2) estimated node velocities (rad/s)."""
        self.coil = np.zeros((n, 4))
        """(N, 4) the coil state the estimate predicts with (N·m)."""
        self.cov = np.zeros((n, 10))
        """(N, 10) covariance blocks a11 a12 a22 b11 b12 b21 b22 c11 c12 c22 (scalar order)."""
        self.started = np.zeros(n, dtype=bool)
        self.pending = np.zeros(n, dtype=bool)
        self._command = np.zeros((n, 4))
        self._force = np.zeros((n, 2))
        self._motor = np.zeros((n, 2))
        self.resets = np.zeros(n, dtype=np.int64)
        """(N,) how often each estimate restarted from a measurement (the first start not counted)."""

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the estimate of the members where ``mask`` is True (None: all)."""
        m = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self.started[m] = False
        self.pending[m] = False
        self.resets[m] = 0

    def P(self, i: int) -> list[list[float]]:
        """Member ``i``'s covariance of (θ1, θ2, ω1, ω2), 4×4, as the scalar ``ModelKalman.P``."""
        a11, a12, a22, b11, b12, b21, b22, c11, c12, c22 = self.cov[i].tolist()
        return [[a11, a12, b11, b12], [a12, a22, b21, b22], [b11, b21, c11, c12], [b12, b22, c12, c22]]

    def commanded(
        self, mask: np.ndarray, capacities: np.ndarray, force: np.ndarray, motor_torque: np.ndarray | None = None
    ) -> None:
        """The commands sent (N, 4), the sensed force of the step (N, 2) and the motor torque
        (N, 2; None: zero) for the members of ``mask``."""
        if np.all(mask):  # the usual case: whole arrays, not a gather per field
            self.pending[:] = True
            self._command[:] = capacities
            self._force[:] = force
            self._motor[:] = 0.0 if motor_torque is None else motor_torque
            return
        self.pending[mask] = True
        self._command[mask] = capacities[mask]
        self._force[mask] = force[mask]
        self._motor[mask] = 0.0 if motor_torque is None else motor_torque[mask]

    def update(
        self, mask: np.ndarray, t: np.ndarray, theta: np.ndarray, omega: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The estimated angles and velocities (N, 2) of the members of ``mask`` from their
        sensed time ``t`` (N,), angles and velocities (N, 2); the other rows are ``theta`` and
        ``omega`` as given. The force is the sensed one, unchanged (the scalar ``update``)."""
        mask = np.asarray(mask, dtype=bool)
        start = mask & ~self.started
        if start.any():
            self._start(start, t, theta, omega, fresh=True)
        run = mask & self.started & self.pending & ~start
        if run.any():
            idx = np.flatnonzero(run)
            self._predict(idx)
            self._correct(idx, t, theta, omega)
        if mask.all():
            self.pending[:] = False
            return self.theta.copy(), self.omega.copy()
        self.pending[mask] = False
        theta, omega = theta.copy(), omega.copy()
        theta[mask], omega[mask] = self.theta[mask], self.omega[mask]
        return theta, omega

    def _start(self, m: np.ndarray, t: np.ndarray, theta: np.ndarray, omega: np.ndarray, *, fresh: bool) -> None:
        """(Re)start the members of ``m`` (bool or indices) from the measurement; ``fresh``:
        with the coils off (a first start), else keeping the tracked coil (a restart)."""
        self.theta[m] = theta[m]
        self.omega[m] = omega[m]
        if fresh:
            self.coil[m] = 0.0
            self.started[m] = True
        r = self.r[m]
        w = np.where(t[m] == 0.0, kalman.START_VELOCITY_SIGMA, kalman.RESTART_VELOCITY_SIGMA) ** 2
        z = np.zeros_like(r)
        self.cov[m] = np.stack((r, z, r, z, z, z, z, w, z, w), axis=1)

    def _predict(self, idx: np.ndarray) -> None:
        h = self.dt
        sel = slice(None) if len(idx) == self.n else idx  # every member (the usual case): no gathers
        th1, th2 = self.theta[sel, 0].copy(), self.theta[sel, 1].copy()  # copies: read after the step
        w1, w2 = self.omega[sel, 0], self.omega[sel, 1]
        coil = self.coil[sel]
        command, force, motor = self._command[sel], self._force[sel], self._motor[sel]
        if len(idx) == self.n:
            dev = self.batch_device
        else:  # the same members step after step (a mixed batch): build their device once
            if self._sub is None or not np.array_equal(self._sub[0], idx):
                self._sub = (idx, self.batch_device.take(idx))
            dev = self._sub[1]
        try:
            with np.errstate(invalid="ignore", over="ignore"):  # a non-finite member raises StepError below
                (n1, n2, nw1, nw2, ncoil), _ = bdynamics.step(
                    dev, th1, th2, w1, w2, coil, command, force[:, 0], force[:, 1], h, motor_torque=motor
                )
            self.theta[sel, 0], self.theta[sel, 1] = n1, n2
            self.omega[sel, 0], self.omega[sel, 1] = nw1, nw2
            self.coil[sel] = ncoil
        except dynamics.StepError:  # some member left what the model can step: each as the scalar
            for i in idx.tolist():
                st = State(tuple(self.theta[i].tolist()), tuple(self.omega[i].tolist()), tuple(self.coil[i].tolist()))
                try:
                    nst, _ = dynamics.step(self.devices[i], st, tuple(self._command[i].tolist()),
                                           tuple(self._force[i].tolist()), h,
                                           motor_torque=tuple(self._motor[i].tolist()))  # fmt: skip
                except dynamics.StepError:  # coast
                    th, w = st.theta, st.omega
                    nst = State((th[0] + h * w[0], th[1] + h * w[1]), w, st.coil)
                self.theta[i], self.omega[i], self.coil[i] = nst.theta, nst.omega, nst.coil
        # process noise at the previous estimate: G = h·M⁻¹Jᵀ, Q = σ_F² G Gᵀ + floor·I
        bd = self.batch_device
        if compiled_step.enabled():
            _propagate(self.cov, idx, th1, th2, bd.l1, bd.l2, bd.m11, bd.m22, bd.m12, h, self.force_var, self.model_var)
            return
        l1, l2 = bd.l1[idx], bd.l2[idx]
        jac = (-l1 * pymath.sin(th1), -l2 * pymath.sin(th2), l1 * pymath.cos(th1), l2 * pymath.cos(th2))
        mc = bd.m12[idx] * pymath.cos(th1 - th2)
        self.cov[idx] = np.stack(kalman.predicted_cov(
            self.cov[idx].T, jac, mc, bd.m11[idx], bd.m22[idx], h, self.force_var[idx], self.model_var
        ), axis=1)  # fmt: skip

    def _correct(self, idx: np.ndarray, t: np.ndarray, theta: np.ndarray, omega: np.ndarray) -> None:
        sel = slice(None) if len(idx) == self.n else idx
        y1 = theta[sel, 0] - self.theta[sel, 0]
        y2 = theta[sel, 1] - self.theta[sel, 1]
        lost = np.maximum(np.abs(y1), np.abs(y2)) > kalman.RESET_INNOVATION * self.quantum[idx]
        if lost.any():
            self.resets[idx[lost]] += 1
            self._start(idx[lost], t, theta, omega, fresh=False)
            keep = ~lost
            idx, y1, y2 = idx[keep], y1[keep], y2[keep]
            if not len(idx):
                return
        if compiled_step.enabled():
            _gain_update(self.theta, self.omega, self.cov, idx, y1, y2, self.r)
            return
        th, w = self.theta[idx], self.omega[idx]
        est, cov = kalman.corrected((th[:, 0], th[:, 1], w[:, 0], w[:, 1]), self.cov[idx].T, self.r[idx], y1, y2)
        self.theta[idx] = np.stack(est[:2], axis=1)
        self.omega[idx] = np.stack(est[2:], axis=1)
        self.cov[idx] = np.stack(cov, axis=1)


# the same arithmetic compiled, for the member loops below
_predicted_cov_one = compiled_step.kernel(kalman.predicted_cov)
_corrected_one = compiled_step.kernel(kalman.corrected)


@compiled_step.kernel
def _propagate(cov, idx, th1, th2, l1, l2, m11, m22, m12, h, fv, mv):
    """Step 2 of the members ``idx`` in place: cov (N, 10) with the process noise at the previous
    estimate th1, th2 (len(idx),) (rad); device arrays (N,); fv (N,) σ_F² (N²), mv σ_a²·h."""
    for r in range(len(idx)):
        i = idx[r]
        jac = (-l1[i] * math.sin(th1[r]), -l2[i] * math.sin(th2[r]), l1[i] * math.cos(th1[r]), l2[i] * math.cos(th2[r]))
        mc = m12[i] * math.cos(th1[r] - th2[r])
        c = cov[i]
        new = _predicted_cov_one((c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9]), jac, mc,
                                 m11[i], m22[i], h, fv[i], mv)  # fmt: skip
        for k in range(10):
            c[k] = new[k]


@compiled_step.kernel
def _gain_update(theta, omega, cov, idx, y1, y2, rvar):
    """Step 3 (no restart) of the members ``idx`` in place: theta, omega (N, 2), cov (N, 10)
    from the innovations y1, y2 (len(idx),) (rad); rvar (N,) the angle noise variance R (rad²)."""
    for q in range(len(idx)):
        i = idx[q]
        c = cov[i]
        est, new = _corrected_one((theta[i, 0], theta[i, 1], omega[i, 0], omega[i, 1]),
                                  (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9]),
                                  rvar[i], y1[q], y2[q])  # fmt: skip
        theta[i, 0], theta[i, 1], omega[i, 0], omega[i, 1] = est
        for k in range(10):
            c[k] = new[k]
