"""The one simulation loop, shared by ``pter-lab run`` and ``pter-lab serve``.

Each :meth:`Session.step` is: drain queued commands → hand force → sense → control →
actuators and physics → energy ledger → metrics and record. The headless runner calls it
as fast as it can; the browser lab's real-time thread calls it at the control rate and
talks to it only through :meth:`Session.post` (a thread-safe queue) and by reading the
immutable :attr:`Session.frame` it publishes after every step.
"""

from __future__ import annotations

import math
import queue
from collections.abc import Callable
from typing import Any, NamedTuple

from pter_lab.config import show
from pter_lab.control import Law, Observation, make_law
from pter_lab.control.base import ControlOutput
from pter_lab.paths.base import Nearest, progress_step
from pter_lab.physics import dynamics
from pter_lab.physics.device import Device
from pter_lab.physics.dynamics import State, StepInfo
from pter_lab.physics.hand import HandParams, HandScript, TargetSmoother
from pter_lab.physics.ledger import EnergyLedger
from pter_lab.physics.noise import DEFAULT_NOISE
from pter_lab.physics.sensors import Reading, Sensors
from pter_lab.recorded_rows import Rows
from pter_lab.scenario import Scenario, Start, check_session_inputs, checked_inputs
from pter_lab.users.follower import Follower

# One row per step, after the step. omega1/omega2 are the step velocity (θ_{k+1} − θ_k)/h, the
# velocity that moved the angles (exactly 0 for a stuck brake), not the integrator's node
# velocity M(θ)⁻¹p (they differ by O(h) when m12 ≠ 0); human_work is cumulative ΣF·Δx.
TRACE_COLUMNS: tuple[str, ...] = (
    "t", "theta1", "theta2", "omega1", "omega2", "x", "y", "fx", "fy",
    "cap_brake1", "cap_brake2", "cap_clutch_direct", "cap_clutch_inverting",
    "torque_brake1", "torque_brake2", "torque_clutch_direct", "torque_clutch_inverting",
    "power_brake1", "power_brake2", "power_clutch_direct", "power_clutch_inverting",
    "kinetic", "human_work", "path_error",
)  # fmt: skip
# What a recorded row holds after the trace columns (cumulative J), for the figure.
RECORD_EXTRA: tuple[str, ...] = (
    "diss_brake1", "diss_brake2", "diss_clutch_direct", "diss_clutch_inverting",
    "stopping", "joint_stops", "transfer_direct", "transfer_inverting", "motor_work",
)  # fmt: skip

HAND_COLUMNS: tuple[str, ...] = ("hand_x", "hand_y")
"""The point the hand pulls the handle toward in a step (m): the scripted or live target, a
simulated person's arm equilibrium point; NaN when the hand holds no target (a released live
hand, a script of forces only). Written in the trace after :data:`TRACE_COLUMNS`; a trace
without them still replays (then no hand is drawn)."""


_NO_TARGET = (math.nan, math.nan)


class Frame(NamedTuple):
    """What one step produced, published for viewers (immutable)."""

    k: int
    """Steps done."""
    state: State
    info: StepInfo | None
    out: ControlOutput | None
    reading: Reading | None
    hand_force: tuple[float, float]
    """Force of the hand on the handle during the step (N)."""
    target: tuple[float, float] | None
    """The hand's (smoothed) target point, if any (m)."""
    path_error: float
    """Distance of the handle to the path after the step (m); nan without a path."""


class Tracker:
    """Running path-error, progress and torque-tracking statistics."""

    def __init__(self) -> None:
        self.n = 0
        self.err_sq = 0.0
        self.err_max = 0.0
        self.progress = 0.0
        self._near: Nearest | None = None
        self._xy = (0.0, 0.0)
        self.torque_n = 0
        self.torque_sq = 0.0
        self.torque_exact = 0
        self.fit_n = 0
        self.fit_sq = 0.0
        self.fit_max = 0.0
        self.region_n = 0
        self.region_found = 0

    def path(self, path: Any, x: float, y: float) -> float:
        if path is None:
            return math.nan
        last = self._near
        near = path.nearest(x, y, hint_s=None if last is None else last.s)
        if last is not None:
            chord = math.hypot(near.point[0] - last.point[0], near.point[1] - last.point[1])
            self.progress += progress_step(path.arc_delta(last.s, near.s), chord, last.tangent,
                                           x - self._xy[0], y - self._xy[1])  # fmt: skip
        self._near, self._xy = near, (x, y)
        d = near.distance
        self.n += 1
        self.err_sq += d * d
        if d > self.err_max:
            self.err_max = d
        return d

    def torque(self, out: ControlOutput, info: StepInfo) -> None:
        extra = out.extra
        if extra:
            r = extra.get("fit_residual")
            if r is not None:
                self.fit_n += 1
                self.fit_sq += r * r
                if r > self.fit_max:
                    self.fit_max = r
            f = extra.get("region_found")
            if f is not None:
                self.region_n += 1
                self.region_found += f >= 0.5
        if out.tau_desired is None:
            return
        t = info.torque
        # what the device actually produced: passive actuators A·t plus any motor torque
        e1 = t[0] + t[2] + t[3] + out.motor_torque[0] - out.tau_desired[0]
        e2 = t[1] - t[2] + t[3] + out.motor_torque[1] - out.tau_desired[1]
        self.torque_n += 1
        self.torque_sq += e1 * e1 + e2 * e2
        if out.reachable:
            self.torque_exact += 1

    def reset_path(self) -> None:
        """A new path: progress goes on from the next step's nearest point."""
        self._near = None


class Session:
    """One simulated P-TER with a law, a hand and its books.

    Args:
        device: the simulated device (the law is given the same model).
        path: target path or None.
        law: the control law.
        dt: control and physics step (s).
        hand: the virtual hand's coupling.
        script: scripted hand targets and forces (empty for a live hand).
        sensors_ideal: read the truth instead of the realistic sensors.
        seed: seed of the sensor noise.
        noise: the sensor-noise generator (:data:`pter_lab.physics.noise.NOISE_GENERATORS`).
        start: initial pose.
        stops: joint stops active.
        record: keep one row per step (for ``--trace`` and ``--plot``) in :attr:`rows`
            (:class:`~pter_lab.recorded_rows.Rows`, 8 bytes a number): :data:`TRACE_COLUMNS`,
            :data:`RECORD_EXTRA`, :data:`HAND_COLUMNS`.
        user: a simulated user (``pter_lab.users``) whose force replaces the script's.
    """

    def __init__(
        self,
        device: Device,
        path: Any,
        law: Law,
        *,
        dt: float = 0.001,
        hand: HandParams | None = None,
        script: HandScript | None = None,
        sensors_ideal: bool = False,
        seed: int = 0,
        noise: str = DEFAULT_NOISE,
        start: Start | None = None,
        stops: bool = True,
        record: bool = False,
        name: str = "session",
        user: Any = None,
    ) -> None:
        name, dt, seed, noise, sensors_ideal, start, hand, script = check_session_inputs(
            f"Session {show(name, 60)}", device, name=name, dt=dt, seed=seed, noise=noise,
            sensors_ideal=sensors_ideal, start=start, hand=hand, script=script,
            follower=(user.params, user.seed) if isinstance(user, Follower) else None)  # as read
        self.device = device
        self.path = path
        self.law = law
        self.dt = dt
        self.hand = hand
        self.script = script
        self.sensors_ideal = sensors_ideal
        self.seed = seed
        self.noise = noise
        self.start = start
        self.stops = stops
        self.record = record
        self.name = name
        self.user = user
        self.live = TargetSmoother()
        self._commands: queue.SimpleQueue[Callable[[Session], None]] = queue.SimpleQueue()
        self.reset()

    @classmethod
    def from_scenario(
        cls, sc: Scenario, *, law: str | None = None, translator: str | None = None, record: bool = False
    ) -> Session:
        sc = sc.with_controller(law, translator)
        c = sc.controller
        lw = make_law(c.law, sc.device, sc.path, c.params, c.translator, sc.dt, source=sc.source)
        with checked_inputs():  # a Scenario's values are checked when it is built
            return cls(sc.device, sc.path, lw, dt=sc.dt, hand=sc.hand, script=sc.script,
                       sensors_ideal=sc.sensors_ideal, seed=sc.seed, noise=sc.noise, start=sc.start, record=record,
                       name=sc.name, user=sc.user.build() if sc.user is not None else None)  # fmt: skip

    # -- state ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the start pose, books cleared, time 0 (law and path kept)."""
        self.state = State(self.start.theta, self.start.omega)
        self.k = 0
        self.sensors = Sensors(self.device.sensors, self.dt, ideal=self.sensors_ideal, seed=self.seed,
                               noise=self.noise)  # fmt: skip
        self.sensors.reset(self.start.theta, self.start.omega)
        self.ledger = EnergyLedger.starting_at(self.device.kinetic_energy(*self.start.theta, *self.start.omega))
        self.tracker = Tracker()
        self.rows = Rows(len(TRACE_COLUMNS) + len(RECORD_EXTRA) + len(HAND_COLUMNS))
        self.law.reset()
        x, y = self.device.handle(*self.state.theta)
        err = self.path.nearest(x, y).distance if self.path is not None else math.nan
        if self.user is not None:
            self.user.reset(self.path, self.dt, (x, y))
        self.frame = Frame(0, self.state, None, None, None, (0.0, 0.0), None, err)

    @property
    def t(self) -> float:
        return self.k * self.dt

    def post(self, command: Callable[[Session], None]) -> None:
        """Queue a change (thread-safe); it runs at the start of the next step."""
        self._commands.put(command)

    def drain(self) -> None:
        """Run every queued command now (the stepping thread calls this)."""
        while True:
            try:
                cmd = self._commands.get_nowait()
            except queue.Empty:
                return
            cmd(self)

    # -- changes (call from the stepping thread, or through post) --------------------------
    def set_law(self, law: Law) -> None:
        self.law = law
        law.reset()

    def set_path(self, path: Any) -> None:
        """Guide onto ``path`` from here on (the law restarts on it; a simulated user follows
        it from where the handle is)."""
        if self.user is not None:
            self.user.follow(path, self.device.handle(*self.state.theta))
        self.path = path
        self.law.path = path
        self.law.reset()
        self.tracker.reset_path()

    def set_live_target(self, point: tuple[float, float] | None) -> None:
        """Move (or release, with None) the live hand target; smoothed into the loop."""
        self.live.set(point, start=self.frame.target or self.device.handle(*self.state.theta))

    # -- the loop ---------------------------------------------------------------------------
    def step(self) -> Frame:
        """One control and physics step."""
        self.drain()
        dev = self.device
        st = self.state
        t = self.k * self.dt
        th1, th2 = st.theta
        w1, w2 = st.omega
        x = dev.handle(th1, th2)
        (j11, j12), (j21, j22) = dev.jacobian(th1, th2)
        xd = (j11 * w1 + j12 * w2, j21 * w1 + j22 * w2)
        if self.user is not None:  # a simulated user (pter_lab.users) moves the handle
            fx, fy = self.user.force(t, x, xd)
            tgt = self.user.target
        else:
            tgt = self.script.target(t)
            if tgt is None:
                tgt = self.live.advance(self.dt)
            if tgt is not None:
                fx, fy = self.hand.force(tgt[0], tgt[1], x, xd)
            else:
                fx = fy = 0.0
            if self.script.forces:
                gx, gy = self.script.direct_force(t, x)
                fx += gx
                fy += gy
        force = (fx, fy)
        reading = self.sensors.read(st.theta, st.omega, force)
        out = self.law.step(Observation(t, reading.theta, reading.omega, reading.force))
        if self.law.passive and out.motor_torque != (0.0, 0.0):
            out = out._replace(motor_torque=(0.0, 0.0))  # a passive law drives no motor, whatever it returns
        st, info = dynamics.step(
            dev, st, out.capacities, force, self.dt, motor_torque=out.motor_torque, stops=self.stops
        )
        self.state = st
        self.ledger.add(info)
        nx, ny = dev.handle(*st.theta)
        err = self.tracker.path(self.path, nx, ny)
        self.tracker.torque(out, info)
        self.k += 1
        if self.record:
            self.rows.append(
                (
                    self.k * self.dt,  # the step's end, (k+1)·dt as counted (the state's t is a running sum)
                    st.theta[0],
                    st.theta[1],
                    info.velocity[0],
                    info.velocity[1],
                    nx,
                    ny,
                    fx,
                    fy,
                    *info.capacity,
                    *info.torque,
                    *info.power,
                    info.kinetic_after,
                    self.ledger.human_work,
                    err,
                    *self.ledger.dissipated,
                    self.ledger.stopping,
                    self.ledger.joint_stops,
                    *self.ledger.transfer,
                    self.ledger.motor_work,
                    *(tgt[0] if tgt is not None else _NO_TARGET),
                )  # fmt: skip
            )
        self.frame = Frame(self.k, st, info, out, reading, force, tgt[0] if tgt else None, err)
        return self.frame

    def run(self, steps: int, progress: Callable[[int, int], None] | None = None) -> None:
        """Advance ``steps`` steps; ``progress(done, total)`` is called now and then."""
        every = max(1, steps // 100)
        for i in range(steps):
            self.step()
            if progress is not None and (i + 1) % every == 0:
                progress(i + 1, steps)

    # -- results ----------------------------------------------------------------------------
    def metrics(self, *, scenario: str, wall_time: float) -> dict:
        """The metrics JSON of `pter-lab run --json` (keys fixed; docs/cli.md)."""
        tr, led, st = self.tracker, self.ledger, self.state
        n = max(tr.n, 1)
        torque = None
        if tr.torque_n:
            torque = {
                "rms_error_Nm": math.sqrt(tr.torque_sq / tr.torque_n),
                "exact_fraction": tr.torque_exact / tr.torque_n,
                # law diagnostics (ControlOutput.extra), None for laws that do not give them
                "fit_residual_rms": math.sqrt(tr.fit_sq / tr.fit_n) if tr.fit_n else None,
                "fit_residual_max": tr.fit_max if tr.fit_n else None,
                "region_found_fraction": tr.region_found / tr.region_n if tr.region_n else None,
            }
        has_path = self.path is not None
        info = self.frame.info
        velocity = info.velocity if info is not None else st.omega  # what moved the angles last
        return {
            "scenario": scenario,
            "law": self.law.name,
            "translator": getattr(self.law.translator, "name", None),
            "steps": self.k,
            "sim_time_s": self.k * self.dt,
            "wall_time_s": wall_time,
            "path_error_m": {
                "rms": math.sqrt(tr.err_sq / n) if has_path else None,
                "max": tr.err_max if has_path else None,
            },
            "progress_m": tr.progress if has_path else None,
            "energy_J": led.as_dict(),
            "passivity": {
                "max_actuator_power_W": led.max_actuator_power if led.steps else 0.0,
                "violations": led.violations,
            },
            "torque_tracking": torque,
            "final": {
                "joints_deg": [math.degrees(a) for a in st.theta],
                "joint_velocity_deg_s": [math.degrees(w) for w in velocity],
                "joint_velocity_node_deg_s": [math.degrees(w) for w in st.omega],
                "handle": list(self.device.handle(*st.theta)),
            },
        }
