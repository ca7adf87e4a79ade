"""A predictive passive law: choose the four capacities by predicting the device's motion.

Every step the law takes a small, structured set of candidate capacity commands, predicts
for each what the device will do with the very physics step the simulator runs
(:func:`pter_lab.physics.dynamics.step`: the exact friction step, the joint stops and the
first-order coil lag, started from the coil state its own sent commands give,
:attr:`Law.coil_model`), and commands the candidate of least predicted cost. The prediction
starts from the angles and velocities the law sees (the ``estimator`` option: the sensors'
filtered velocity, or the model-based Kalman filter) and holds the sensed hand force over
the horizon.

Horizon: ``horizon_steps`` = H (default 10). With H = 1 the prediction *is* the simulator's
next step (same model, same numbers: with ideal sensors it equals the session's next state to
round-off, tests/test_predictive.py). With H > 1 the law predicts the state H·dt ahead by one
physics step of length H·dt (the coil's exact discretisation over H·dt, but the integrator's
and the friction step's coarser step: an approximation of the H steps of dt, at the cost of
one); ``chained = 1`` chains H exact steps of dt with the command held instead (H times the
cost). At 1 kHz a command changes the capacity by only 1 − exp(−h/τ) = 6.5 % of the change
within one step (τ = 15 ms), so H = 1 sees little of what a command does; H = 10 sees 49 %.

Cost of a predicted end state x⁺, ẋ⁺ (handle position and velocity), in the frame of the
path point nearest to the present handle position (tangent t, normal n, signed offset e; the
offset is carried to x⁺ to first order, e⁺ = e + n·(x⁺ − x), an error of O(κ·|x⁺ − x|²),
under 1 µm for a 1 mm move on a 5 cm radius):

    J = (e⁺ + T·n·ẋ⁺)²  +  w_t·(T·(v_ref − u·ẋ⁺))₊²  +  ρ·(1 mm)²·Σ (u_i / c_max,i)²

The first term is the offset the handle would have T = ``lookahead`` seconds later at the
predicted normal velocity; the second charges slowing the person down (weight w_t =
``tangent_weight``): with ``reference = 0`` along the path, u = ±t in the direction of the
all-off prediction, v_ref its speed; with ``reference = 1`` along the motion the active twin
(the same impedance torque on ideal motors, one more physics step) is predicted to have,
v_ref its speed. The third is the effort of the command u (ρ = ``effort``).

Candidates (``candidates`` = 2, the full set): the translator's (cone by default) answer for
the passive impedance law's torque (``pter_lab.control.impedance``, with this law's
``stiffness`` and ``damping``); all off; the previous command held; the translator's answer
at half and at double capacity (clipped to c_max); each actuator alone at full capacity (a
locked direct clutch holds θ1 − θ2, a circle of the handle about the base; a locked inverting
clutch holds θ1 + θ2, a radial line; a brake alone holds one link); all four at full (a lock).
``candidates = 1`` keeps the first five; ``candidates = 0`` is the translator's answer alone
(the predictive choice off: impedance + cone). With ``lag_compensation = 1`` every candidate
but the held one is taken as the capacity wanted within the step and sent through the lag
inverse (:meth:`Law.compensate`) *before* it is predicted, so the prediction is of what is
sent. Every candidate is a capacity command in [0, c_max]: the law is passive by construction
whatever it chooses.

The law is greedy over its horizon: a person pulling the handle away from the path is held
(a passive device cannot push back; holding is what keeps the offset), which shows as a low
path error bought with the person's force. The compare table gives the person's work next to
the error.

Cost per step: one physics step (≈ 60 µs) per distinct candidate, plus the impedance torque
and its translation; ``benchmarks/bench_predictive.py --only modes`` measures it (mean, p99 and
max CPU time of whole session steps on the guided drags).

Real time (``plan_every`` = k, default 1): a plan is the evaluation of the candidate set from
one state. With k = 1 it is made, run and chosen within the step (the law above). With k > 1
its predictions (the distinct candidates, then the twin's with ``reference = 1``) are spread
over up to k steps, at most ⌈predictions / k⌉ a step, all from the state, coil state, path
frame and candidates of the step it started on; the next plan starts the step after it
completes. Meanwhile the law sends the candidate the last completed plan chose *by kind*,
rebuilt from each step's own state (the cone answer of this step, or a brake at full, or the
previous command held), so the plan it acts on is 0 … 2k − 2 steps old; until the first plan
completes it sends the cone answer. The worst step is bounded by the prediction count (each
prediction's own cost still varies with the fixed point's passes). The choice of a plan equals,
to the bit, what the law planning every step would choose from the plan's start
(tests/test_predictive.py); every command is still a capacity in [0, c_max].
"""

from __future__ import annotations

import math

from pter_lab.control.base import OFF, ControlOutput, Law, Observation, Param
from pter_lab.control.common import SLIP_DEADBAND, PathFrame
from pter_lab.control.impedance import Impedance
from pter_lab.physics import dynamics
from pter_lab.physics.dynamics import State, StepError

# names of the candidates of the full set, in evaluation order (ties go to the first)
CANDIDATES: tuple[str, ...] = (
    "cone", "off", "held", "cone_half", "cone_double",
    "brake1", "brake2", "clutch_direct", "clutch_inverting", "lock",
)  # fmt: skip
# how many of CANDIDATES each value of the ``candidates`` parameter evaluates
SET_SIZE = (1, 5, len(CANDIDATES))
SAME_COMMAND = 1e-12
"""Two candidates whose capacities differ by at most this fraction of c_max on every actuator
are one command, predicted once: round-off (~1e-15 N·m, e.g. a translator's 0 computed as
3e-15) must not make them two, nor make the count of predictions depend on the engine."""


class Predictive(Law):
    name = "predictive"
    doc = "Choose the capacities by predicting the next state with the simulator's own physics step."
    uses_translator = True
    step_cost = 5.0  # its own physics steps ahead: ~3× the others on the batch engine, ~7× on the scalar one
    params = (
        Param("lookahead", 0.04, "s", "time T over which the predicted normal velocity is carried into the offset",
              0.0, 1.0, 0.005),  # fmt: skip
        Param("tangent_weight", 0.25, "1", "weight of the predicted slowing along the path (vs all off)",
              0.0, 100.0, 0.05),  # fmt: skip
        Param("effort", 0.05, "1", "weight of Σ(u_i/c_max)², in units of (1 mm)²", 0.0, 100.0, 0.01),
        Param("horizon_steps", 10.0, "steps", "prediction horizon H (1: the simulator's exact next step)",
              1.0, 50.0, 1.0, whole=True),  # fmt: skip
        Param("chained", 0.0, "0/1", "1: chain H exact steps of dt; 0: one physics step of H·dt", 0.0, 1.0, 1.0,
              whole=True),
        Param("reference", 0.0, "0/1", "speed reference of the slowing term: 0 all actuators off, 1 the active twin",
              0.0, 1.0, 1.0, whole=True),  # fmt: skip
        Param("candidates", 2.0, "0/1/2", "candidate set: 0 cone only, 1 cone family, 2 full structured set",
              0.0, 2.0, 1.0, whole=True),  # fmt: skip
        Param("plan_every", 1.0, "steps", "real-time option: spread each plan's predictions over at most this many "
              "steps (⌈predictions / plan_every⌉ a step), the last plan's choice held meanwhile; 1: plan every step",
              1.0, 10.0, 1.0, whole=True),  # fmt: skip
        Param("stiffness", 3000.0, "N/m", "spring along the path normal of the cone candidate's impedance",
              0.0, 20000.0, 50.0),  # fmt: skip
        Param("damping", 60.0, "N·s/m", "damper along the path normal of the cone candidate's impedance",
              0.0, 500.0, 1.0),  # fmt: skip
        SLIP_DEADBAND,
    )

    def __init__(self, device, path, params, translator, dt) -> None:
        super().__init__(device, path, params, translator, dt)
        imp = {"stiffness": self.p["stiffness"], "damping": self.p["damping"],
               "slip_deadband": self.p["slip_deadband"]}  # fmt: skip
        self.impedance = Impedance(device, path, imp, translator, dt)
        # lag compensation is applied here to each candidate (as wanted capacities) before it
        # is predicted, not by the base after the choice (the prediction already has the lag)
        self.compensate_candidates = self.lag_compensation
        self.lag_compensation = False
        self.reset()

    def _restart(self) -> None:
        super()._restart()
        self.plan = None
        self.index, self.cost = 0, math.nan

    def reset(self) -> None:
        super().reset()
        self.impedance.path = self.path
        self.impedance.reset()
        self.frame = PathFrame()
        self.command: tuple[float, float, float, float] = OFF
        self.last_prediction: State | None = None
        """Predicted state at the horizon for the chosen command, on the step a plan completes
        (None on the others; for tests and diagnostics)."""
        self.plan: _Plan | None = None
        """The plan under way (``plan_every`` > 1), or None."""
        self.index = 0
        """Index in :data:`CANDIDATES` of the candidate the last completed plan chose."""
        self.cost = math.nan
        """Its predicted cost."""
        self.passes = 0
        """Fixed-point passes (each an exact friction solve) of this step's predictions."""

    def candidates(self, cone: tuple[float, float, float, float]) -> list[tuple[float, float, float, float]]:
        """The candidate commands, in :data:`CANDIDATES` order, for the set the params choose."""
        c = self.c_max
        n = SET_SIZE[int(round(self.p["candidates"]))]
        half = tuple(0.5 * u for u in cone)
        double = tuple(min(2.0 * u, m) for u, m in zip(cone, c))
        out = [cone, OFF, self.command, half, double]
        for i in range(4):
            out.append(tuple(c[j] if j == i else 0.0 for j in range(4)))
        out.append(tuple(c))
        out = out[:n]
        if self.compensate_candidates:  # each (but the held command) as a capacity wanted within the step
            out = [u if k == 2 else self.compensate(u) for k, u in enumerate(out)]
        return out  # type: ignore[return-value]

    def predict(self, obs: Observation, command: tuple[float, ...], coil: tuple[float, ...] | None = None) -> State:
        """The state the law predicts at the horizon for ``command`` held (raises StepError),
        from the coil state ``coil`` (default: :attr:`coil_model`, the coils now)."""
        dev = self.device
        h = int(round(self.p["horizon_steps"]))
        st = State(obs.theta, obs.omega, self.coil_model if coil is None else coil, obs.t)
        if h == 1 or self.p["chained"] < 0.5:
            st, info = dynamics.step(dev, st, command, obs.force, h * self.dt)
            self.passes += info.passes
            return st
        for _ in range(h):
            st, info = dynamics.step(dev, st, command, obs.force, self.dt)
            self.passes += info.passes
        return st

    def twin_velocity(self, obs: Observation, tau: tuple[float, float]) -> tuple[float, float]:
        """ẋ at the horizon of the active twin: ``tau`` on ideal motors (scaled to the motor
        limit c_max like ``active``), the actuators off, the same physics step."""
        dev = self.device
        limit = min(self.c_max)
        peak = max(abs(tau[0]), abs(tau[1]))
        motor = tau if peak <= limit else (tau[0] * limit / peak, tau[1] * limit / peak)
        h = int(round(self.p["horizon_steps"]))
        try:
            s, info = dynamics.step(dev, State(obs.theta, obs.omega), OFF, obs.force, h * self.dt, motor_torque=motor)
        except StepError:
            return (0.0, 0.0)
        self.passes += info.passes
        (j11, j12), (j21, j22) = dev.jacobian(*s.theta)
        w1, w2 = s.omega
        return (j11 * w1 + j12 * w2, j21 * w1 + j22 * w2)

    def control(self, obs: Observation) -> ControlOutput:
        imp = self.impedance.control(obs)
        cone = imp.capacities
        cands = self.candidates(cone)
        done = 0
        self.passes = 0
        if self.path is None or len(cands) == 1:
            self.plan = None
            self.index, self.cost, pred = 0, math.nan, None
        else:
            if self.plan is None:  # a new plan from this step's state and candidates
                self.plan = _Plan(self, obs, cands, imp.tau_desired)
            plan = self.plan
            done = plan.run(self)
            pred = None
            if plan.complete:
                self.index, pred, self.cost = plan.choose(self)
                self.plan = None
        # the candidate of the last completed plan, by kind, built from this step's state
        chosen = cands[self.index]
        self.command = (float(chosen[0]), float(chosen[1]), float(chosen[2]), float(chosen[3]))
        self.last_prediction = pred
        extra = {"candidate": float(self.index), "predicted_cost": self.cost, "predictions": float(done),
                 "prediction_passes": float(self.passes)}  # fmt: skip
        return ControlOutput(self.command, extra=extra)


class _Plan:
    """One evaluation of the candidate set from one state, run over one or more steps.

    The jobs are the distinct candidate commands in order (a command given twice, to
    :data:`SAME_COMMAND`, is predicted once), then the active twin's prediction with
    ``reference = 1``; :meth:`run` does at most ``quota`` = ⌈jobs / plan_every⌉ of them per call.
    With ``plan_every = 1`` a plan is made, run and chosen within one step."""

    def __init__(self, law: Predictive, obs: Observation, cands, tau) -> None:
        dev = law.device
        self.obs = obs
        self.coil = law.coil_model
        self.cands = cands
        x = dev.handle(*obs.theta)
        self.x = x
        near = law.frame.at(law.path, x)
        self.tangent, self.normal, self.offset = near.tangent, near.normal, near.signed_offset
        self.tau = tau if law.p["reference"] >= 0.5 else None
        # a command given twice (to SAME_COMMAND) is predicted once, as the first of them
        tol = [SAME_COMMAND * m for m in law.c_max]
        self.slot: list[int] = []  # for each candidate, the index of its prediction
        jobs: list[int] = []
        for u in cands:
            for j, k in enumerate(jobs):
                if all(abs(a - b) <= t for a, b, t in zip(u, cands[k], tol)):
                    self.slot.append(j)
                    break
            else:
                self.slot.append(len(jobs))
                jobs.append(len(self.slot) - 1)
        self.jobs = jobs
        self.preds: list[tuple[float, State | None, tuple[float, float], float]] = []
        self.twin: tuple[float, float] | None = None
        total = len(jobs) + (self.tau is not None)
        every = int(round(law.p["plan_every"]))
        self.quota = -(-total // every)
        self.total = total
        self.done = 0

    @property
    def complete(self) -> bool:
        return self.done >= self.total

    def run(self, law: Predictive) -> int:
        """Do the next ``quota`` jobs; returns how many physics-step predictions that took."""
        dev = law.device
        obs = self.obs
        (nx, ny), e, x = self.normal, self.offset, self.x
        big_t = law.p["lookahead"]
        cmax = law.c_max
        n = 0
        while n < self.quota and not self.complete:
            if self.done < len(self.jobs):
                u = self.cands[self.jobs[self.done]]
                try:
                    s = law.predict(obs, u, self.coil)
                except StepError:
                    s = None
                if s is None:
                    self.preds.append((math.inf, None, (0.0, 0.0), 0.0))
                else:
                    hx, hy = dev.handle(*s.theta)
                    (j11, j12), (j21, j22) = dev.jacobian(*s.theta)
                    w1, w2 = s.omega
                    vx, vy = j11 * w1 + j12 * w2, j21 * w1 + j22 * w2
                    ep = e + nx * (hx - x[0]) + ny * (hy - x[1])
                    vn = nx * vx + ny * vy
                    effort = sum((ui / m) ** 2 for ui, m in zip(u, cmax))
                    self.preds.append((ep + big_t * vn, s, (vx, vy), effort))
            else:
                self.twin = law.twin_velocity(obs, self.tau)
            self.done += 1
            n += 1
        return n

    def choose(self, law: Predictive) -> tuple[int, State | None, float]:
        """(candidate index, its predicted state, its cost) of the least predicted cost; the
        cone answer (index 0, no state, cost inf) when no prediction could be computed."""
        p = law.p
        big_t, wt, rho = p["lookahead"], p["tangent_weight"], p["effort"] * 1e-6
        # slowing the person: along the path against the all-off prediction (reference 0),
        # or along the active twin's predicted motion against the twin (reference 1)
        if self.twin is not None:
            ux, uy = self.twin
            speed = math.hypot(ux, uy)
            ux, uy = (ux / speed, uy / speed) if speed > 0.0 else (0.0, 0.0)
            ref = speed
        else:
            tx, ty = self.tangent
            vo = self.preds[self.slot[1]][2]
            vt_off = tx * vo[0] + ty * vo[1]
            ux, uy = (tx, ty) if vt_off >= 0.0 else (-tx, -ty)
            ref = abs(vt_off)
        best = math.inf
        index, pred = 0, None
        for k in range(len(self.cands)):
            g, s, vel, effort = self.preds[self.slot[k]]
            if s is None:
                continue
            slow = max(ref - (ux * vel[0] + uy * vel[1]), 0.0)
            j = g * g + wt * (big_t * slow) ** 2 + rho * effort
            if j < best:
                best, index, pred = j, k, s
        return index, pred, best
