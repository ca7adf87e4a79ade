"""The real-time stepping thread of the browser lab.

:class:`RealtimeRunner` owns the :class:`~pter_lab.session.Session` (no other thread calls
its methods) and runs :meth:`Session.step` at the control rate in real time. It sleeps
between *batches*: every ``batch`` seconds (5 ms by default) it wakes up and runs every step
that has become due since the last batch, so the loop does not depend on the granularity of
``time.sleep`` and a late wake-up is caught up at once.

Timing model. Step ``n`` after the last (re)start of the clock covers the slot
``[n·dt, (n+1)·dt)`` of wall time. A step is **missed** when it completes later than the end
of its slot plus ``latency`` (default: two batches, 10 ms): the batching itself delays every
step by up to one batch, so only lateness beyond that budget counts. When the simulation has
fallen more than ``max_lag`` behind (a long pause of the process), the backlog is dropped
(counted in ``dropped``) instead of run at full speed.

Other threads talk to it only through :meth:`post` (a change of the session, forwarded to
:meth:`Session.post` in order with the runner's own commands such as a session swap) and
:meth:`control` (play, pause, single step, swap, record), and read the immutable
:class:`Snapshot` published after every batch.
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from pter_lab.physics.ledger import EnergyLedger
from pter_lab.session import Frame, Session

RECORD_RATE_HZ = 50.0
"""Sampling rate of the hand target while recording (Hz)."""
RECORDING_SAMPLE_BYTES = 92
"""Most bytes one sample takes in a saved recording (``Lab.save_recording``: ``yaml.safe_dump``
of ``hand.targets``, one ``{t, at: [x, y]}`` per sample): ``"  - t: "`` + a time of at most 14
characters (rounded to 9 decimals, under 10^4 s) + newline = 22, ``"    at:"`` + newline = 8,
and twice ``"    - "`` + a coordinate of at most 24 characters (the longest ``repr`` of a
double, e.g. ``-2.2250738585072014e-308``) + newline = 31."""
RECORDING_HEADER_BYTES = 20_000
"""A generous bound on the rest of a saved recording: its comment, name (80 characters, even
escaped), device and path file names, law parameters, start pose and hand (~1 KB in practice)."""
MAX_RECORDING_SAMPLES = 18_000
"""Longest recording (samples; 6 minutes at 50 Hz): recording stops on its own there. Its
file takes at most 18,000 × :data:`RECORDING_SAMPLE_BYTES` + :data:`RECORDING_HEADER_BYTES`
= 1,676,000 bytes, within :data:`~pter_lab.config.MAX_FILE_BYTES` (2,000,000) with 16 % to
spare, so it always loads again (it is also well within the 50,000 hand targets and the
400,000 YAML values, 7 per sample, that a scenario file may hold)."""


def recording_every(dt: float) -> int:
    """Steps between two samples of a recording of a session stepping at ``dt``."""
    return max(1, round(1.0 / (RECORD_RATE_HZ * dt)))


def recording_limit_s(dt: float) -> float:
    """How long a recording can last at ``dt``: :data:`MAX_RECORDING_SAMPLES` samples, the
    first at t = 0 (359.98 s for dt = 1 ms)."""
    return (MAX_RECORDING_SAMPLES - 1) * recording_every(dt) * dt


@dataclass(frozen=True, slots=True)
class Health:
    """How well the physics keeps up with real time."""

    target_hz: float
    """The control rate 1/dt (Hz)."""
    rate_hz: float
    """Steps per wall-clock second over the last second (0 while paused)."""
    steps: int
    """Steps run in real time since the runner started (single steps excluded)."""
    missed: int
    """Steps that completed later than their slot's end plus the latency budget."""
    dropped: int
    """Steps skipped because the simulation fell more than ``max_lag`` behind."""
    lag_s: float
    """How far the simulation was behind the wall clock after the last batch (s)."""
    max_lag_s: float
    """Largest lag of the simulation behind the wall clock when a batch started (s)."""
    latency_s: float
    """The latency budget of a step beyond its slot (s)."""
    busy_fraction: float
    """Fraction of wall time spent stepping, over the last second."""

    @property
    def missed_fraction(self) -> float:
        n = self.steps + self.dropped
        return (self.missed + self.dropped) / n if n else 0.0


@dataclass(frozen=True, slots=True)
class Snapshot:
    """What the viewers read: published by the stepping thread after every batch."""

    seq: int
    """Increases with every publication."""
    session: Session
    """The session that produced it (compare by identity to see a swap; do not call it)."""
    generation: int
    """Increases when the session is swapped or reset (trace and plots restart)."""
    frame: Frame
    ledger: EnergyLedger
    health: Health
    paused: bool
    finished: bool
    """A scripted session reached its end and was paused."""
    recording: bool
    """A live drag is being recorded."""
    recording_interrupted: bool
    """A recording was cut short by a reset or a session swap, or stopped at its limit, and
    waits to be saved."""
    t: float
    """Simulation time (s)."""
    recording_full: bool = False
    """The recording waiting to be saved stopped on its own at :data:`MAX_RECORDING_SAMPLES`."""


@dataclass
class Recording:
    """A live drag being recorded: hand targets sampled at :data:`RECORD_RATE_HZ`.

    While the hand is released the handle's own position is recorded as the target, so a
    replay's spring pulls with (almost) no force there. The runner stops a recording on its
    own at :data:`MAX_RECORDING_SAMPLES` samples (``full``), so its file always loads again.
    """

    session: Session
    start_k: int
    start_theta: tuple[float, float]
    start_omega: tuple[float, float]
    every: int
    """Steps between samples."""
    law: str
    translator: str | None
    params: dict[str, float]
    path: object
    samples: list[tuple[float, tuple[float, float]]] = field(default_factory=list)
    end_t: float = 0.0
    full: bool = False
    """Recording stopped on its own at :data:`MAX_RECORDING_SAMPLES` samples."""

    @property
    def too_short(self) -> bool:
        """Fewer than 2 samples (or none after t = 0): nothing a replay could follow, so it can
        never be saved."""
        return len(self.samples) < 2 or self.end_t <= 0.0

    def sample(self, s: Session) -> None:
        f = s.frame
        at = f.target if f.target is not None else s.device.handle(*f.state.theta)
        t = (s.k - self.start_k) * s.dt
        self.samples.append((round(t, 9), (float(at[0]), float(at[1]))))
        self.end_t = t


def raise_thread_priority(boost: int) -> int | None:
    """Lower the calling thread's nice value by ``boost`` (Linux: threads created afterwards
    inherit it). Needs privileges (root or CAP_SYS_NICE); returns the new nice value, or None
    when not permitted or not supported (nothing changes then)."""
    if boost <= 0 or not hasattr(os, "setpriority") or not hasattr(threading, "get_native_id"):
        return None
    tid = threading.get_native_id()
    try:
        base = os.getpriority(os.PRIO_PROCESS, tid)
        os.setpriority(os.PRIO_PROCESS, tid, max(-20, base - boost))
        return os.getpriority(os.PRIO_PROCESS, tid)
    except OSError:
        return None


def use_realtime_scheduling(priority: int) -> bool:
    """Put the calling thread in Linux's real-time class (SCHED_FIFO at ``priority``, 1-99):
    it then runs as soon as it wakes, ahead of every ordinary process, whatever their nice
    values and scheduling groups. Needs privileges (root or CAP_SYS_NICE); returns False when
    not permitted or not supported (nothing changes then). The kernel keeps 5 % of each second
    for ordinary processes (sched_rt_runtime_us), so a runaway loop cannot take a core whole."""
    if priority <= 0 or not hasattr(os, "sched_setscheduler"):
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(min(priority, 99)))  # 0: the calling thread
        return True
    except (OSError, AttributeError):
        return False


class RealtimeRunner:
    """Runs a session at its control rate in real time in its own thread.

    Args:
        session: the session to run (the runner owns it from now on).
        batch: wake-up period (s).
        latency: how late beyond its slot a step may complete before it counts as missed (s);
            default two batches.
        max_lag: a backlog larger than this is dropped rather than caught up (s).
        paused: start paused.
        stop_at: for a scripted session, pause when it has run this many steps.
        realtime_priority: run the stepping thread under SCHED_FIFO at this priority if the OS
            allows it (0: no; see :func:`use_realtime_scheduling`).
        on_publish: called in the stepping thread with every new :class:`Snapshot` (the
            physics process copies it to shared memory, :mod:`pter_lab.ui.physics_process`).
        nice_boost: lower the stepping thread's nice value by this much if the OS allows it
            (0: leave it), so a busy machine delays it less.
    """

    def __init__(
        self,
        session: Session,
        *,
        batch: float = 0.005,
        latency: float | None = None,
        max_lag: float = 0.25,
        paused: bool = False,
        stop_at: int | None = None,
        nice_boost: int = 10,
        realtime_priority: int = 0,
        on_publish: Callable[[Snapshot], None] | None = None,
    ) -> None:
        self.session = session
        self._on_publish = on_publish
        self.nice_boost = nice_boost
        self.realtime_priority = realtime_priority
        self.realtime = False
        """True when the stepping thread runs in the real-time class (SCHED_FIFO)."""
        self.priority: int | None = None
        """The stepping thread's nice value if it could be raised (Linux, privileges), else None."""
        self.batch = batch
        self.latency = 2.0 * batch if latency is None else latency
        self.max_lag = max_lag
        self._paused = paused
        self._stop_at = stop_at
        self._finished = False
        self._single = 0
        self._queue: queue.SimpleQueue[tuple[str, Callable]] = queue.SimpleQueue()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._started = threading.Event()
        self._thread: threading.Thread | None = None
        self._generation = 0
        self._seq = 0
        self._recording: Recording | None = None
        self._interrupted: Recording | None = None
        # statistics (stepping thread only)
        self._steps = 0
        self._missed = 0
        self._dropped = 0
        self._max_lag = 0.0
        self._lag = 0.0
        self._rate = 0.0
        self._busy = 0.0
        self._win_t = time.perf_counter()
        self._win_steps = 0
        self._win_busy = 0.0
        self.errors: list[BaseException] = []
        """Exceptions raised by posted commands (the loop keeps running)."""
        self.snapshot = self._make_snapshot()

    # -- other threads --------------------------------------------------------------------------
    def post(self, command: Callable[[Session], None]) -> None:
        """Queue a change of the current session (thread-safe), in order with :meth:`control`.

        It runs through :meth:`Session.post` at the start of the session's next step; an
        exception it raises is kept in :attr:`errors` and the simulation goes on.
        """

        def guarded(s: Session) -> None:
            try:
                command(s)
            except Exception as exc:
                self._error(exc)

        self._queue.put(("session", guarded))
        self._wake.set()

    def control(self, command: Callable[[RealtimeRunner], None]) -> None:
        """Queue a runner-level command (runs in the stepping thread, between batches)."""
        self._queue.put(("runner", command))
        self._wake.set()

    def call(self, command: Callable[[RealtimeRunner], object], timeout: float = 5.0) -> object:
        """Run ``command(runner)`` in the stepping thread and wait for its result."""
        done = threading.Event()
        box: list = []

        def run(r: RealtimeRunner) -> None:
            try:
                box.append((True, command(r)))
            except BaseException as exc:  # handed back to the caller
                box.append((False, exc))
            finally:
                done.set()

        self.control(run)
        if not done.wait(timeout):
            raise TimeoutError("the physics thread did not answer")
        ok, value = box[0]
        if not ok:
            raise value
        return value

    def play(self) -> None:
        self.control(lambda r: r._set_paused(False))

    def pause(self) -> None:
        self.control(lambda r: r._set_paused(True))

    def single_step(self) -> None:
        """Pause (if running) and advance exactly one step."""

        def one(r: RealtimeRunner) -> None:
            r._set_paused(True)
            r._single += 1

        self.control(one)

    def reset(self) -> None:
        """Reset the session (start pose, books cleared); a finished script may play again."""

        def do(r: RealtimeRunner) -> None:
            r.session.drain()
            r._interrupt_recording()
            r.session.reset()
            r._finished = False
            r._generation += 1
            r._restart_clock()

        self.control(do)

    def swap(self, session: Session, *, stop_at: int | None = None, paused: bool | None = None) -> None:
        """Replace the session (e.g. by one built from a scenario)."""

        def do(r: RealtimeRunner) -> None:
            r.session.drain()
            r._interrupt_recording()
            r.session = session
            r._stop_at = stop_at
            r._finished = False
            r._generation += 1
            if paused is not None:
                r._paused = paused
            r._restart_clock()

        self.control(do)

    @property
    def paused(self) -> bool:
        return self.snapshot.paused

    def start(self) -> RealtimeRunner:
        self._thread = threading.Thread(target=self._run, name="pter-lab physics", daemon=True)
        self._thread.start()
        self._started.wait(2.0)
        return self

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # -- recording (stepping thread, through control/call) --------------------------------------
    def start_recording(self) -> None:
        def do(r: RealtimeRunner) -> None:
            if r._recording is not None or r._interrupted is not None:
                return  # finish (stop and save) the current one first
            s = r.session
            law = s.law
            r._recording = Recording(
                session=s, start_k=s.k, start_theta=s.state.theta, start_omega=s.state.omega,
                every=recording_every(s.dt), law=law.name,
                translator=getattr(law.translator, "name", None), params=dict(law.p), path=s.path,
            )  # fmt: skip
            r._recording.sample(s)

        self.control(do)

    def take_recording_copy(self) -> tuple[Recording | None, str | None]:
        """(None, None): in this process a stop always answers (the physics process keeps a copy)."""
        return None, None

    def stop_recording(self) -> Recording | None:
        """Stop recording; returns what was recorded, also a recording a reset or a swap cut
        short (None when there is none)."""

        def do(r: RealtimeRunner) -> Recording | None:
            rec = r._recording
            r._recording = None
            if rec is not None and (r.session.k - rec.start_k) % rec.every:
                rec.sample(r.session)  # the end point
            if rec is None:
                rec, r._interrupted = r._interrupted, None
            return rec

        out = self.call(do)
        return out  # type: ignore[return-value]

    # -- the stepping thread ----------------------------------------------------------------------
    def _error(self, exc: BaseException) -> None:
        self.errors.append(exc)
        del self.errors[:-100]

    def _interrupt_recording(self) -> None:
        """A reset, a swap, or a new law or path ends the recorded drag (a recording replays
        under one law on one path): keep it for :meth:`stop_recording`."""
        rec = self._recording
        if rec is not None:
            if (self.session.k - rec.start_k) % rec.every:
                rec.sample(self.session)
            self._interrupted = rec
            self._recording = None

    def _set_paused(self, paused: bool) -> None:
        if paused == self._paused:
            return
        self._paused = paused
        if not paused:
            if self._finished:  # play after the end of a script: from the start again
                self.session.reset()
                self._finished = False
                self._generation += 1
            self._restart_clock()

    def _restart_clock(self) -> None:
        self._anchor = time.perf_counter()
        self._n = 0

    def _drain_commands(self) -> None:
        while True:
            try:
                kind, cmd = self._queue.get_nowait()
            except queue.Empty:
                return
            try:
                if kind == "session":
                    self.session.post(cmd)
                else:
                    # the session's changes queued before it first (in order: a recording started
                    # after a new path or law records under them, not under the old ones)
                    self.session.drain()
                    cmd(self)
            except Exception as exc:  # a bad command must not stop the physics
                self._error(exc)
        # (the other commands posted to the session run at the start of its next step)

    def _make_snapshot(self) -> Snapshot:
        s = self.session
        health = Health(
            target_hz=1.0 / s.dt, rate_hz=self._rate, steps=self._steps, missed=self._missed, dropped=self._dropped,
            lag_s=self._lag, max_lag_s=self._max_lag, latency_s=self.latency, busy_fraction=self._busy,
        )  # fmt: skip
        self._seq += 1
        return Snapshot(
            seq=self._seq, session=s, generation=self._generation, frame=s.frame, ledger=s.ledger.snapshot(),
            health=health, paused=self._paused, finished=self._finished, recording=self._recording is not None,
            recording_interrupted=self._interrupted is not None, t=s.k * s.dt,
            recording_full=self._interrupted is not None and self._interrupted.full,
        )  # fmt: skip

    def _publish(self) -> None:
        self.snapshot = snap = self._make_snapshot()
        if self._on_publish is not None:
            try:
                self._on_publish(snap)
            except Exception as exc:
                self._error(exc)

    def _step_session(self) -> None:
        s = self.session
        s.step()
        rec = self._recording
        if rec is not None and rec.session is s and (s.k - rec.start_k) % rec.every == 0:
            rec.sample(s)
            if len(rec.samples) >= MAX_RECORDING_SAMPLES:  # its file would grow past what loads
                rec.full = True
                self._interrupted = rec  # kept, whole, for stop_recording (the status says why)
                self._recording = None
        if self._stop_at is not None and s.k >= self._stop_at:
            self._finished = True
            self._paused = True

    def _safe_drain(self) -> None:
        try:
            self.session.drain()
        except Exception as exc:
            self._error(exc)

    def _run(self) -> None:
        self.priority = raise_thread_priority(self.nice_boost)
        self.realtime = use_realtime_scheduling(self.realtime_priority)
        self._started.set()
        self._restart_clock()
        perf = time.perf_counter
        while not self._stop.is_set():
            self._drain_commands()
            if self._paused:
                self._safe_drain()  # changes made while paused show at once
                while self._single > 0:
                    self._single -= 1
                    try:
                        self._step_session()
                    except Exception as exc:
                        self._error(exc)
                self._rate = 0.0
                self._lag = 0.0
                self._win_t, self._win_steps, self._win_busy = perf(), 0, 0.0
                self._publish()
                self._wake.wait(self.batch)
                self._wake.clear()
                continue
            dt = self.session.dt
            t_wake = perf()
            due = math.floor((t_wake - self._anchor) / dt) - self._n
            behind = (t_wake - self._anchor) - self._n * dt
            self._max_lag = max(self._max_lag, behind)
            if behind > self.max_lag:
                skip = due - max(1, round(self.batch / dt))
                self._dropped += skip
                self._n += skip
                due -= skip
            late_after = self._anchor + self.latency + dt  # completion deadline of step n: this + n·dt
            busy0 = perf()
            n = self._n
            missed = 0
            done = 0
            try:
                for _ in range(due):
                    self._step_session()
                    n += 1
                    done += 1
                    if perf() > late_after + (n - 1) * dt:
                        missed += 1
                    if self._paused:  # a script ended
                        break
            except Exception as exc:  # keep the server alive; show it
                self._error(exc)
                self._paused = True
            t_end = perf()
            self._n = n
            self._steps += done
            self._missed += missed
            self._lag = max(0.0, (t_end - self._anchor) - n * dt)
            self._win_steps += done
            self._win_busy += t_end - busy0
            if t_end - self._win_t >= 1.0:
                span = t_end - self._win_t
                self._rate = self._win_steps / span
                self._busy = self._win_busy / span
                self._win_t, self._win_steps, self._win_busy = t_end, 0, 0.0
            self._publish()
            # sleep until the next batch is due (or a command arrives)
            next_t = self._anchor + (self._n * dt) + self.batch
            wait = next_t - perf()
            if wait > 0:
                self._wake.wait(wait)
                self._wake.clear()
