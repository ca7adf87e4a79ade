"""The predictive passive law, batched: :mod:`pter_lab.control.predictive` for N members.

Every member's candidate commands (up to ten, :data:`pter_lab.control.predictive.CANDIDATES`)
are predicted together: the distinct candidates of all members become the rows of one batched
physics step (:func:`pter_lab.batch.dynamics.step`, the simulator's own step on arrays, which
hands its rare members, a joint stop, a split step, to the scalar step), one call per
prediction horizon H among the members (H·dt, or H chained steps of dt with ``chained``), and
the cost of each prediction, the choice and the diagnostics are the scalar law's arithmetic on
(N, 10) arrays. A command a member gives twice (to ``SAME_COMMAND``) is predicted once, as in
the scalar law, so ``predictions`` and ``prediction_passes`` agree too.

Members planning over several steps (``plan_every`` > 1) keep a plan across steps at a phase
of their own; they run as the scalar law, one per member, on that masked subset (their coil
model is the batch's, set before each call), so every parameter value works in a batch.
"""

from __future__ import annotations

import numpy as np

from pter_lab.batch import compiled_step
from pter_lab.batch import dynamics as bdyn
from pter_lab.batch.control.base import BatchControlOutput
from pter_lab.batch.control.common import BatchPathLaw
from pter_lab.batch.control.impedance import BatchImpedance, motor_torque
from pter_lab.batch.device import BatchDevice, handle_motion
from pter_lab.batch.pymath import hypot_array
from pter_lab.control.base import Observation
from pter_lab.control.predictive import CANDIDATES, SAME_COMMAND, SET_SIZE, Predictive
from pter_lab.physics import dynamics
from pter_lab.physics.dynamics import State

_K = len(CANDIDATES)
_HELD = CANDIDATES.index("held")
_OFF = CANDIDATES.index("off")
_SIZE = np.array(SET_SIZE)


class BatchPredictive(BatchPathLaw):
    scalar = Predictive

    def __init__(self, device, path, params, translator, dt, n, **kwargs) -> None:
        super().__init__(device, path, params, translator, dt, n, **kwargs)
        p = self.p
        imp = {"stiffness": p["stiffness"], "damping": p["damping"], "slip_deadband": p["slip_deadband"]}
        self.impedance = BatchImpedance(device, path, imp, translator, dt, n, **kwargs)
        self.horizon = np.rint(p["horizon_steps"]).astype(np.int64)
        self.chained = (p["chained"] >= 0.5) & (self.horizon > 1)
        self.size = _SIZE[np.rint(p["candidates"]).astype(np.int64)]
        self.looped = np.rint(p["plan_every"]) != 1.0
        """(N,) members run as the scalar law (they plan over several steps)."""
        paths = list(path) if isinstance(path, (list, tuple)) else [path] * self.n
        self.members = {
            i: Predictive(self._devices[i], paths[i], {k: float(v[i]) for k, v in p.items()},
                          self._scalar_translator(i), dt)
            for i in np.flatnonzero(self.looped).tolist()
        }  # fmt: skip
        self.compensate_candidates = p["lag_compensation"] >= 0.5
        self._steppers: dict[float, BatchDevice] = {self.dt: self.device_stack}  # chained steps: the law's own
        self.command = np.zeros((self.n, 4))
        """(N, 4) the previous command (the ``held`` candidate)."""

    def _restart(self, mask: np.ndarray) -> None:
        super()._restart(mask)
        for i in np.flatnonzero(mask).tolist():
            if i in self.members:
                self.members[i]._restart()

    def reset(self, mask: np.ndarray | None = None) -> None:
        super().reset(mask)
        m = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        self.impedance.reset(m)
        self.command[m] = 0.0
        for i in np.flatnonzero(m).tolist():
            if i in self.members:
                self.members[i].reset()

    def compensated(self) -> None:
        """Lag compensation goes to each candidate before it is predicted, not to the choice."""
        return None

    def _device(self, h: float) -> BatchDevice:
        """Every member's device stepping h seconds (its coil table for h), built once."""
        if h not in self._steppers:
            self._steppers[h] = BatchDevice.from_devices(self._devices, h)
        return self._steppers[h]

    def candidates(self, cone: np.ndarray) -> np.ndarray:
        """(N, 10, 4) every candidate in :data:`CANDIDATES` order (the scalar ``candidates``;
        members use the first ``size`` of them)."""
        c = self.c_max
        out = np.zeros((self.n, _K, 4))
        out[:, 0] = cone
        out[:, _HELD] = self.command
        out[:, 3] = 0.5 * cone
        out[:, 4] = np.minimum(2.0 * cone, c)
        for i in range(4):
            out[:, 5 + i, i] = c[:, i]
        out[:, 9] = c
        comp = self.compensate_candidates
        if comp.any():
            for k in range(_K):
                if k != _HELD:
                    out[comp, k] = self.compensate(out[:, k])[comp]
        return out

    def control(self, t, theta, omega, force) -> BatchControlOutput:
        n = self.n
        imp = self.impedance.control(t, theta, omega, force)
        cands = self.candidates(imp.capacities)
        hint = self.frame.state.s.copy()
        planned = ~self.looped & self.frame.has & (self.size > 1)
        index = np.zeros(n, dtype=np.int64)
        cost = np.full(n, np.nan)
        done = np.zeros(n)
        passes = np.zeros(n)
        if planned.any():
            x, _ = _handle(self.device.l1, self.device.l2, theta)
            near = self.frame.at(x)
            # the scalar law queries its frame only when it plans: the others keep their hint
            self.frame.state.s[~planned] = hint[~planned]
            index, cost, done, passes = self._plan(planned, cands, theta, omega, force, x, near, imp.tau_desired)
        chosen = cands[np.arange(n), index]
        extra = {"candidate": index.astype(float), "predicted_cost": cost, "predictions": done,
                 "prediction_passes": passes}  # fmt: skip
        ts = np.broadcast_to(np.asarray(t, dtype=float), (n,))
        for i, law in self.members.items():  # the multi-step planners, as the scalar law
            law.coil_model = tuple(self.coil_model[i].tolist())
            obs = Observation(float(ts[i]), tuple(theta[i].tolist()), tuple(omega[i].tolist()),
                              tuple(force[i].tolist()))  # fmt: skip
            out = law.control(obs)
            chosen[i] = out.capacities
            for key, v in out.extra.items():
                extra[key][i] = v
            self.frame.state.s[i] = np.nan if law.frame.s is None else law.frame.s
        self.command = chosen
        return BatchControlOutput(chosen.copy(), extra=extra)

    def _plan(self, planned, cands, theta, omega, force, x, near, tau):
        """Predict the distinct candidates of the ``planned`` members and choose (the scalar
        ``_Plan`` made, run and chosen within one step); returns (index, cost, predictions,
        passes), each (N,)."""
        n, p = self.n, self.p
        dev = self.device
        ks = np.arange(_K)
        used = planned[:, None] & (ks[None, :] < self.size[:, None])
        first, slot = distinct_candidates(cands, SAME_COMMAND * self.c_max, used)
        rows_m, rows_k = np.nonzero(first)
        key = np.where(self.chained[rows_m], -self.horizon[rows_m], self.horizon[rows_m])
        new_th, new_w, ok, rpasses = self._predict(rows_m, key, theta[rows_m], omega[rows_m], self.coil_model[rows_m],
                                                   cands[rows_m, rows_k], force[rows_m])  # fmt: skip
        # cost terms of each prediction (the scalar ``_Plan.run``)
        (hx, hy), (vx, vy) = _handle(dev.l1[rows_m], dev.l2[rows_m], new_th, new_w)
        nx, ny = near.normal[rows_m, 0], near.normal[rows_m, 1]
        ep = near.signed_offset[rows_m] + nx * (hx - x[0][rows_m]) + ny * (hy - x[1][rows_m])
        big_t = p["lookahead"][rows_m]
        g = ep + big_t * (nx * vx + ny * vy)
        r = (cands[rows_m, rows_k] / self.c_max[rows_m]) ** 2
        effort = ((r[:, 0] + r[:, 1]) + r[:, 2]) + r[:, 3]
        vx, vy = np.where(ok, vx, 0.0), np.where(ok, vy, 0.0)
        grid = np.zeros((5, n, _K))  # g, vx, vy, effort, ok of each candidate's prediction
        for q, v in enumerate((g, vx, vy, effort, ok)):
            grid[q][rows_m, rows_k] = v
        grid = np.take_along_axis(grid, np.broadcast_to(slot, grid.shape), axis=2)
        g, vx, vy, effort, ok = grid[0], grid[1], grid[2], grid[3], grid[4] > 0.5
        predictions = np.bincount(rows_m, minlength=n).astype(float)
        passes = np.bincount(rows_m, weights=rpasses, minlength=n)
        # the speed reference: the active twin's predicted motion, or along the path vs all off
        twin = planned & (p["reference"] >= 0.5)
        tx, ty = near.tangent[:, 0], near.tangent[:, 1]
        vt_off = tx * vx[:, _OFF] + ty * vy[:, _OFF]
        sign = np.where(vt_off >= 0.0, 1.0, -1.0)
        ux, uy, ref = sign * tx, sign * ty, np.abs(vt_off)
        if twin.any():
            tw, tw_passes = self._twin(np.flatnonzero(twin), theta, omega, force, tau)
            speed = hypot_array(tw[:, 0], tw[:, 1])
            pos = speed > 0.0
            with np.errstate(divide="ignore", invalid="ignore"):
                ux[twin] = np.where(pos, tw[:, 0] / speed, 0.0)
                uy[twin] = np.where(pos, tw[:, 1] / speed, 0.0)
            ref[twin] = speed
            predictions[twin] += 1.0
            passes[twin] += tw_passes
        slow = np.maximum(ref[:, None] - (ux[:, None] * vx + uy[:, None] * vy), 0.0)
        wt, rho = p["tangent_weight"][:, None], (p["effort"] * 1e-6)[:, None]
        j = g * g + wt * (p["lookahead"][:, None] * slow) ** 2 + rho * effort
        j = np.where(used & ok & (j == j), j, np.inf)  # a failed prediction, or NaN, is never chosen
        index = np.argmin(j, axis=1)
        cost = np.where(planned, j[np.arange(n), index], np.nan)
        return np.where(planned, index, 0), cost, predictions, passes

    def _predict(self, m, key, th, w, coil, command, force, motor=None):
        """The state at each row's horizon for its command held (the scalar ``predict``):
        rows of members ``m`` (R,), ``key`` (R,) the horizon H in steps (−H: H chained steps
        of dt, else one step of H·dt); ``motor`` (R, 2) ideal motor torques or None. Returns
        (θ (R, 2), ω (R, 2), ok (R,), passes (R,)); a row whose step fails is not ok."""
        new_th, new_w = np.zeros_like(th), np.zeros_like(w)
        ok = np.ones(len(m), dtype=bool)
        passes = np.zeros(len(m))
        for kv in np.unique(key).tolist():
            sel = np.flatnonzero(key == kv)
            steps, h = (-kv, self.dt) if kv < 0 else (1, kv * self.dt)
            stepper = self._device(h).take(m[sel])
            state = (th[sel, 0], th[sel, 1], w[sel, 0], w[sel, 1], coil[sel])
            tm = None if motor is None else motor[sel]
            total = np.zeros(len(sel))
            try:
                with np.errstate(invalid="ignore", over="ignore"):  # a non-finite row raises StepError
                    for _ in range(steps):
                        out, info = bdyn.step(stepper, *state, command[sel], force[sel, 0], force[sel, 1], h,
                                              motor_torque=tm)  # fmt: skip
                        state = out
                        total += info.passes
            except dynamics.StepError:  # some row left what the batch steps: each row as the scalar
                self._predict_rows(m, sel, th, w, coil, command, force, motor, steps, h, new_th, new_w, ok, passes)
                continue
            new_th[sel] = np.stack(state[:2], axis=1)
            new_w[sel] = np.stack(state[2:4], axis=1)
            passes[sel] = total
        return new_th, new_w, ok, passes

    def _predict_rows(self, m, sel, th, w, coil, command, force, motor, steps, h, new_th, new_w, ok, passes) -> None:
        """Rows ``sel`` predicted one by one by the scalar step (a failed step: not ok; the
        passes of the sub-steps before it still count, as in the scalar law)."""
        for r in sel.tolist():
            st = State(tuple(th[r].tolist()), tuple(w[r].tolist()), tuple(coil[r].tolist()))
            tm = (0.0, 0.0) if motor is None else tuple(motor[r].tolist())
            try:
                for _ in range(steps):
                    st, info = dynamics.step(self._devices[m[r]], st, tuple(command[r].tolist()),
                                             tuple(force[r].tolist()), h, motor_torque=tm)  # fmt: skip
                    passes[r] += info.passes
            except dynamics.StepError:
                ok[r] = False
                continue
            new_th[r], new_w[r] = st.theta, st.omega

    def _twin(self, idx, theta, omega, force, tau_all):
        """ẋ at the horizon of the active twin of members ``idx`` (the scalar ``twin_velocity``:
        the wanted torque on ideal motors scaled to min c_max, the actuators off, one step of
        H·dt): (ẋ (M, 2), passes (M,)); (0, 0) and no passes where the step fails."""
        motor, _ = motor_torque(tau_all[idx, 0], tau_all[idx, 1], self.c_max[idx].min(axis=1))
        zeros = np.zeros((len(idx), 4))
        new_th, new_w, ok, passes = self._predict(idx, self.horizon[idx], theta[idx], omega[idx], zeros, zeros,
                                                  force[idx], motor)  # fmt: skip
        _, (vx, vy) = _handle(self.device.l1[idx], self.device.l2[idx], new_th, new_w)
        return np.stack((np.where(ok, vx, 0.0), np.where(ok, vy, 0.0)), axis=1), passes


def distinct_candidates(cands: np.ndarray, tol: np.ndarray, used: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A command given twice (to ``tol``) is predicted once, as the first of them: each used
    candidate is compared with the earlier predicted ones, in order (the scalar law's loop).

    Args: cands (N, K, 4) commands (N·m), tol (N, 4) how close two commands are the same
    (N·m), used (N, K) bool. Returns (first (N, K) bool: the candidates predicted, slot (N, K)
    int: the candidate whose prediction each one takes)."""
    n, k_all = used.shape
    first = np.zeros((n, k_all), dtype=bool)
    slot = np.zeros((n, k_all), dtype=np.int64)
    if compiled_step.enabled():  # a loop over members: no (N, K, K, 4) temporaries
        _distinct_members(np.ascontiguousarray(cands, dtype=float), np.ascontiguousarray(tol, dtype=float),
                          np.ascontiguousarray(used), first, slot)  # fmt: skip
        return first, slot
    same = (np.abs(cands[:, :, None, :] - cands[:, None, :, :]) <= tol[:, None, None, :]).all(axis=3)  # [m, k, j]
    for k in range(k_all):
        match = same[:, k, :k] & first[:, :k]
        dup = match.any(axis=1)
        first[:, k] = used[:, k] & ~dup
        slot[:, k] = np.where(dup, np.argmax(match, axis=1) if k else 0, k)
    return first, slot


@compiled_step.kernel
def _distinct_members(cands, tol, used, first, slot):
    """:func:`distinct_candidates` member by member (fills first and slot)."""
    n, k_all = used.shape
    for m in range(n):
        for k in range(k_all):
            slot[m, k] = k
            dup = False
            for j in range(k):
                if not first[m, j]:
                    continue
                same = True
                for a in range(4):
                    same = same and abs(cands[m, k, a] - cands[m, j, a]) <= tol[m, a]
                if same:
                    dup = True
                    slot[m, k] = j
                    break
            first[m, k] = used[m, k] and not dup


def _handle(l1: np.ndarray, l2: np.ndarray, theta: np.ndarray, omega: np.ndarray | None = None):
    """Handle positions (x, y) and velocities J·ω (vx, vy) (m, m/s; each (R,)) of angles
    ``theta`` and node velocities ``omega`` (R, 2) (:func:`pter_lab.batch.device.handle_motion`);
    velocities None without ``omega``."""
    w = (None, None) if omega is None else (omega[:, 0], omega[:, 1])
    x, y, vx, vy = handle_motion(l1, l2, theta[:, 0], theta[:, 1], *w)
    return (x, y), (None if omega is None else (vx, vy))
