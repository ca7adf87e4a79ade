"""A Kalman filter on the device model: predict with the physics step, correct with the angles.

State x = (θ1, θ2, ω1, ω2) (rad, rad/s; ω the integrator's node velocity). Each step:

1. **Predict** with :func:`pter_lab.physics.dynamics.step` (the simulator's own model: exact
   friction with sticking, the coil lag, joint stops) from the previous estimate, driven by
   the capacity commands the law actually sent and the sensed tip force of that step (and,
   for the active twin, the motor torque it asked for). The
   estimator tracks the coil state from its own commands (the lag is deterministic), so the
   capacities it predicts with are the ones the device had when it starts at rest with the
   coils off.
2. **Propagate the covariance** with the constant-velocity linearisation
   F = [[I, h·I], [0, I]] and the process noise of what the model does not know:

       Q_vv = h²·M⁻¹ Jᵀ (σ_F² I) J M⁻¹ + h·σ_a² I        Q_θv = h·Q_vv,  Q_θθ = h²·Q_vv

   σ_F the tip-force sensor noise (N, from the device's sensor specification), σ_a the
   model-error floor (rad/s per √s, :data:`MODEL_NOISE`: what a wrongly predicted stick or
   slip costs).
3. **Correct** with the measured angles, H = [I 0], R = (q²/12 + σ_n²)·I (q the angle
   quantum, σ_n the angle noise): K = P Hᵀ (H P Hᵀ + R)⁻¹, x += K (z − θ̂), P = (I − K H) P.

With exact measurements the innovation is exactly zero and the estimate is the truth, bit
for bit (same model, same numbers). An innovation beyond :data:`RESET_INNOVATION` quanta on a
joint (the model lost track: an impact it did not see, a law switched in mid-run with the
coils on) restarts the estimate from the measurement and the sensors' velocity.

A run starts from the sensed angles and the sensors' velocity, which at t = 0 is the start
velocity (the sensors start settled): :data:`START_VELOCITY_SIGMA`. An estimate started
later (a law switched in mid-run, a restart) takes the sensors' σ, :data:`RESTART_VELOCITY_SIGMA`,
and the coil state it starts from is its own (off, or what it had): until the coils settle
(≈ 5τ) its prediction uses capacities that may differ from the device's.
"""

from __future__ import annotations

import math

from pter_lab.control.base import Observation
from pter_lab.control.estimators.base import Estimator
from pter_lab.physics import dynamics
from pter_lab.physics.device import Device
from pter_lab.physics.dynamics import State

MODEL_NOISE = 0.03
"""Model-error floor σ_a of the process noise (rad/s per √s): a velocity random walk of
σ_a·√h per step (9.5e-4 rad/s per step at 1 kHz), on top of the force sensor's noise (about
6e-4 rad/s per step). Chosen on the 7 guided drags (``benchmarks/bench_estimators.py
--sweep``): the velocity error σ is 0.0028 rad/s at σ_a = 0 and 0.01, 0.0032 at 0.03, 0.0059
at 0.1, 0.0136 at 0.3; 0.03 keeps a floor under the model's word for 14 % more noise."""
RESET_INNOVATION = 40.0
"""Innovation (angle quanta) beyond which the estimate restarts from the measurement."""
START_VELOCITY_SIGMA = 0.02
"""Standard deviation (rad/s) of the first velocity of a run (t = 0): the sensors start
settled on the start state, so their first reading is the start velocity. Larger values let
the first quantised angle differences in: the worst error over the first 50 ms of the drags
is 0.21 rad/s at 0.2, 0.13 at 0.13, 0.04 at 0.05, 0.017 at 0.02."""
RESTART_VELOCITY_SIGMA = 0.13
"""Standard deviation (rad/s) of the velocity when the estimate starts later in a run (a law
switched in, a restart): the sensors' filtered velocity σ while moving."""


class ModelKalman(Estimator):
    """Model-based Kalman filter (see the module docstring).

    Args:
        device: the device model; its ``sensors`` give σ_F, q and σ_n.
        dt: control period (s).
        model_noise: σ_a (rad/s per √s); None takes :data:`MODEL_NOISE`.
        angle_sigma: measurement noise per joint (rad); None takes √(q²/12 + σ_n²).
        force_sigma: tip-force noise (N); None takes the sensor specification's.
    """

    name = "kalman"

    def __init__(
        self,
        device: Device,
        dt: float,
        *,
        model_noise: float | None = None,
        angle_sigma: float | None = None,
        force_sigma: float | None = None,
    ) -> None:
        super().__init__(device, dt)
        spec = device.sensors
        q = math.radians(spec.angle_range_deg) / (2**spec.angle_bits)
        self.quantum = q
        if angle_sigma is None:
            angle_sigma = math.sqrt(q * q / 12.0 + math.radians(spec.angle_noise_deg) ** 2)
        self.r = angle_sigma * angle_sigma
        self.force_var = (spec.force_noise_N if force_sigma is None else force_sigma) ** 2
        sa = MODEL_NOISE if model_noise is None else model_noise
        self.model_var = sa * sa * dt
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.state: State | None = None
        """The current estimate as a physics state (angles, node velocity, coil, time)."""
        # covariance blocks: A = P_θθ (a11, a12, a22), B = P_θω (B[i][j] = cov(θ_i, ω_j)),
        # C = P_ωω (c11, c12, c22)
        self._cov = (0.0,) * 10
        self._pending: tuple[tuple[float, ...], tuple[float, float], tuple[float, float]] | None = None
        self.resets = 0
        """How often the estimate restarted from a measurement (the first start not counted)."""

    @property
    def P(self) -> list[list[float]]:
        """The covariance of (θ1, θ2, ω1, ω2), 4×4 (rad, rad/s)."""
        a11, a12, a22, b11, b12, b21, b22, c11, c12, c22 = self._cov
        return [[a11, a12, b11, b12], [a12, a22, b21, b22], [b11, b21, c11, c12], [b12, b22, c12, c22]]

    def _start(self, obs: Observation, coil: tuple[float, ...]) -> None:
        r = self.r
        w = (START_VELOCITY_SIGMA if obs.t == 0.0 else RESTART_VELOCITY_SIGMA) ** 2
        self.state = State(obs.theta, obs.omega, coil, obs.t)
        self._cov = (r, 0.0, r, 0.0, 0.0, 0.0, 0.0, w, 0.0, w)

    def commanded(
        self,
        capacities: tuple[float, float, float, float],
        force: tuple[float, float],
        motor_torque: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        self._pending = (tuple(capacities), force, motor_torque)

    def update(self, obs: Observation) -> Observation:
        if self.state is None:
            self._start(obs, (0.0, 0.0, 0.0, 0.0))
        elif self._pending is not None:
            self._predict(*self._pending)
            self._correct(obs)
        self._pending = None
        st = self.state
        out = Observation(obs.t, st.theta, st.omega, obs.force)
        self.last = out
        return out

    # -- the two halves ---------------------------------------------------------------------
    def _predict(self, command: tuple[float, ...], force: tuple[float, float], motor: tuple[float, float]) -> None:
        dev, h, st = self.device, self.dt, self.state
        try:
            self.state, _ = dynamics.step(dev, st, command, force, h, motor_torque=motor)
        except dynamics.StepError:  # the estimate left what the model can step: keep it, coast
            th, w = st.theta, st.omega
            self.state = State((th[0] + h * w[0], th[1] + h * w[1]), w, st.coil, st.t + h)
        th1, th2 = st.theta
        # process noise: the force noise as a velocity impulse h·M⁻¹Jᵀ·δF, plus the model floor
        (j11, j12), (j21, j22) = dev.jacobian(th1, th2)
        m11, m22 = dev.m11, dev.m22
        mc = dev.m12 * math.cos(th1 - th2)
        self._cov = predicted_cov(self._cov, (j11, j12, j21, j22), mc, m11, m22, h, self.force_var, self.model_var)

    def _correct(self, obs: Observation) -> None:
        st = self.state
        y1 = obs.theta[0] - st.theta[0]
        y2 = obs.theta[1] - st.theta[1]
        if max(abs(y1), abs(y2)) > RESET_INNOVATION * self.quantum:
            self.resets += 1
            self._start(obs, st.coil)
            return
        est, self._cov = corrected((*st.theta, *st.omega), self._cov, self.r, y1, y2)
        self.state = State(est[:2], est[2:], st.coil, st.t)


def predicted_cov(cov, jac, mc, m11, m22, h, fv, mv):
    """The prediction's covariance arithmetic, for one estimate (floats) or many ((M,) arrays:
    the batched filter; compiled: its member loop), so that all three are the same numbers.

    ``cov``: the 10 blocks a11 a12 a22 b11 b12 b21 b22 c11 c12 c22; returns them after
    F = [[I, hI], [0, I]] with process noise Q = σ_F² G Gᵀ + mv·I, G = h·M⁻¹Jᵀ, at the previous
    estimate's Jacobian ``jac`` (j11, j12, j21, j22) (m) and coupling mc = m12·cos(θ1 − θ2)
    (kg·m²); fv = σ_F² (N²), h (s)."""
    j11, j12, j21, j22 = jac
    det = m11 * m22 - mc * mc
    i11, i12, i22 = h * m22 / det, -h * mc / det, h * m11 / det
    g11, g12 = i11 * j11 + i12 * j12, i11 * j21 + i12 * j22
    g21, g22 = i12 * j11 + i22 * j12, i12 * j21 + i22 * j22
    q11 = fv * (g11 * g11 + g12 * g12) + mv
    q12 = fv * (g11 * g21 + g12 * g22)
    q22 = fv * (g21 * g21 + g22 * g22) + mv
    a11, a12, a22, b11, b12, b21, b22, c11, c12, c22 = cov
    c11, c12, c22 = c11 + q11, c12 + q12, c22 + q22
    hh = h * h
    return (
        a11 + 2.0 * h * b11 + hh * (c11 - q11) + hh * q11,
        a12 + h * (b12 + b21) + hh * c12,
        a22 + 2.0 * h * b22 + hh * c22,
        b11 + h * c11, b12 + h * c12, b21 + h * c12, b22 + h * c22,
        c11, c12, c22,
    )  # fmt: skip


def corrected(est, cov, r, y1, y2):
    """The correction's arithmetic (no restart), for one estimate (floats) or many ((M,) arrays:
    the batched filter; compiled: its member loop): the
    estimate ``est`` (θ1, θ2, ω1, ω2) and covariance blocks ``cov`` (10 values) after the gain
    update with the innovations y1, y2 (rad) and angle noise variance r (rad²)."""
    th1, th2, w1, w2 = est
    a11, a12, a22, b11, b12, b21, b22, c11, c12, c22 = cov
    s11, s22 = a11 + r, a22 + r
    det = s11 * s22 - a12 * a12
    n11, n12, n22 = s22 / det, -a12 / det, s11 / det  # S⁻¹, S = A + R
    # gains K_θ = A S⁻¹, K_ω = Bᵀ S⁻¹
    ka11, ka12 = a11 * n11 + a12 * n12, a11 * n12 + a12 * n22
    ka21, ka22 = a12 * n11 + a22 * n12, a12 * n12 + a22 * n22
    kb11, kb12 = b11 * n11 + b21 * n12, b11 * n12 + b21 * n22
    kb21, kb22 = b12 * n11 + b22 * n12, b12 * n12 + b22 * n22
    est = (th1 + ka11 * y1 + ka12 * y2, th2 + ka21 * y1 + ka22 * y2,
           w1 + kb11 * y1 + kb12 * y2, w2 + kb21 * y1 + kb22 * y2)  # fmt: skip
    # P ← P − K (H P): A −= K_θ A, B −= K_θ B, C −= K_ω B
    return est, (
        a11 - (ka11 * a11 + ka12 * a12), a12 - (ka11 * a12 + ka12 * a22), a22 - (ka21 * a12 + ka22 * a22),
        b11 - (ka11 * b11 + ka12 * b21), b12 - (ka11 * b12 + ka12 * b22),
        b21 - (ka21 * b11 + ka22 * b21), b22 - (ka21 * b12 + ka22 * b22),
        c11 - (kb11 * b11 + kb12 * b21), c12 - (kb11 * b12 + kb12 * b22), c22 - (kb21 * b12 + kb22 * b22),
    )  # fmt: skip
