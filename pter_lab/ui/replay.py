"""The replay player of the browser lab: scrub a recorded run with a time slider.

A replay (:mod:`pter_lab.replay`: a trace CSV, a recording, a study trial, any scenario) is
shown instead of the live session: the live physics is paused while it plays, the scene
draws the recorded linkage, handle and hand force at the slider's time, and the charts show
the 30 s before it. Controls: the time slider, Play/Pause, the speed, a step back and forward
of one frame (:data:`FRAME_S`), and *Close replay*. ``pter-lab serve --replay FILE`` opens
the lab on a replay; the *Replay* folder also replays the scenario or recording selected in
the *Scenario* folder.

Every value the browser sends is checked: a slider time that is not a finite number is
refused before viser takes it (:mod:`pter_lab.ui.guard`; the slider goes back), one outside
the run is put at its nearer end (:func:`~pter_lab.ui.guard.clamp_to_range`), as
:meth:`seek` does for the lab's own calls.
"""

from __future__ import annotations

import math
import threading
import time
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np
import viser

from pter_lab.errors import InputError
from pter_lab.physics.capability import A
from pter_lab.physics.dynamics import State
from pter_lab.replay import Replay, load_replay
from pter_lab.session import Frame
from pter_lab.ui.guard import clamp_to_range, md_code

if TYPE_CHECKING:
    from pter_lab.ui.app import Lab

SPEEDS = ("0.1×", "0.25×", "0.5×", "1×", "2×", "4×")
FRAME_S = 0.02
"""One press of *Step* moves the replay by this much (s)."""
SLIDER_UPDATE_S = 0.1
"""While playing, the time slider is moved at most this often (s)."""


class ReplayPlayer:
    """The *Replay* folder of the control panel and the state of the replay shown."""

    def __init__(self, lab: Lab, gui: viser.GuiApi) -> None:
        self.lab = lab
        self.gui = gui
        self._lock = threading.RLock()
        self.replay: Replay | None = None
        self.active = False
        self.playing = False
        self.t = 0.0
        self.speed = 1.0
        self.frames = 0
        """Scene frames drawn from the replay (for tests)."""
        self._generation = 10**9
        self._last_wall = time.perf_counter()
        self._slider_sent = 0.0
        self._quiet = False
        self._was_paused = True
        self._loading = threading.Lock()  # one load at a time (each is a headless run of the file)
        self._closed = 0  # Close replay's count: a load begun before the last close does not open
        self._drawn: tuple[int, int] | None = None
        self.folder = gui.add_folder("Replay")
        with self.folder:
            self.info = gui.add_markdown("Replay a run: the scenario or recording selected in *Scenario*, or "
                                         "`pter-lab serve --replay FILE` (a trace .csv or a scenario .yaml).")
            self.btn_load = gui.add_button("Replay selected scenario", icon=viser.Icon.PLAYER_PLAY,
                                           hint="run it headless once, then scrub it")  # fmt: skip
            self.slider = gui.add_slider("replay time (s)", 0.0, 1.0, 0.001, 0.0, disabled=True)
            clamp_to_range(self.slider)  # a time typed past the run's end is its end
            self.btn_play = gui.add_button("Play replay", icon=viser.Icon.PLAYER_PLAY, disabled=True)
            self.speed_dd = gui.add_dropdown("replay speed", SPEEDS, initial_value="1×", disabled=True)
            self.btn_back = gui.add_button("Step back", icon=viser.Icon.PLAYER_TRACK_PREV, disabled=True)
            self.btn_fwd = gui.add_button("Step forward", icon=viser.Icon.PLAYER_TRACK_NEXT, disabled=True)
            self.btn_live = gui.add_button("Close replay", disabled=True, hint="back to the live session")
            self.readout = gui.add_markdown("")
        self.btn_load.on_click(self._on_load)
        self.slider.on_update(self._on_slider_in_order)
        self.btn_play.on_click(lambda e: self.toggle())
        self.speed_dd.on_update(self._on_speed)
        self.btn_back.on_click(lambda e: self.step(-1))
        self.btn_fwd.on_click(lambda e: self.step(+1))
        self.btn_live.on_click(lambda e: self.stop())

    # -- loading ----------------------------------------------------------------------------------
    def _on_load(self, event) -> None:
        from pter_lab.ui.panels import notify_error

        if not self._loading.acquire(blocking=False):  # (viser runs each click in its thread pool)
            notify_error(event.client, "Replay not loaded", "a replay is being loaded: wait for it")
            return
        shown, loading = self.info.content, None
        try:
            closed = self._closed
            panel = self.lab.panel
            try:
                file = panel._scenario_file(panel.scenario.value)
                # a scenario is run headless first (a minute of recording: seconds): say so meanwhile
                loading = f"*loading* {md_code(str(file), 200)}: a scenario is run headless first…"
                self.info.content = loading
                rep = load_replay(file)
            except InputError as err:
                notify_error(event.client, "Replay not loaded", str(err))
                return
            if self._closed != closed:
                notify_error(event.client, "Replay not opened", "Close replay was pressed while it loaded")
                return
            self.start(rep)
        finally:
            # what the folder said before, unless something said more since (the replay opened,
            # or Close replay's "replay closed")
            if loading is not None and self.info.content == loading:
                self.info.content = shown
            self._loading.release()

    def start(self, replay: Replay) -> None:
        """Show ``replay`` (the live session is paused until *Close replay*)."""
        with self._lock:
            if not self.active:  # (a replay over a replay: the live session's state is the first's)
                self._was_paused = self.lab.runner.snapshot.paused
        self.lab.runner.pause()
        self.lab.hand.release_all()
        with self._lock:
            self.replay = replay
            self.t = replay.start
            self.playing = False
            self.active = True
            self._generation += 1
        step = max(replay.dt, 0.001)
        self._quiet = True
        try:
            self.slider.min = replay.start
            self.slider.max = replay.duration
            self.slider.step = step
            self.slider.value = replay.start
        finally:
            self._quiet = False
        for h in (self.slider, self.btn_play, self.speed_dd, self.btn_back, self.btn_fwd, self.btn_live):
            h.disabled = False
        self.info.content = (f"**replaying** {md_code(replay.source, 200)} ({replay.kind}, {replay.n} rows, "
                             f"{replay.duration:.2f} s)")  # fmt: skip
        self.lab.scene.set_path(replay.path)

    def stop(self) -> None:
        """Back to the live session (playing again if it was playing)."""
        with self._lock:
            self.active = False
            self.playing = False
            self._closed += 1
        for h in (self.slider, self.btn_play, self.speed_dd, self.btn_back, self.btn_fwd, self.btn_live):
            h.disabled = True
        self.btn_play.label = "Play replay"
        self.info.content = "replay closed: the live session is shown"
        self.lab.scene.set_path(self.lab.runner.snapshot.session.path)
        if not self._was_paused:
            self.lab.runner.play()

    # -- controls -----------------------------------------------------------------------------------
    async def _on_slider_in_order(self, event) -> None:
        """Slider moves run one after the other on viser's event loop (plain callbacks run in a
        thread pool, in any order: a refused value putting the slider back could then hide the
        next, good one behind the ``_quiet`` flag)."""
        self._on_slider(event)

    def _on_slider(self, event) -> None:
        if self._quiet or self.replay is None:
            return
        v = self.slider.value
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self._set_slider()
            return
        self.seek(float(v))
        if self.t != float(v):  # clamped to the run: the box shows the time shown
            self._set_slider()

    def _on_speed(self, event) -> None:
        v = self.speed_dd.value
        if v in SPEEDS:
            self.speed = float(v.rstrip("×"))

    def seek(self, t: float) -> None:
        """Show time ``t`` (clamped to the run)."""
        rep = self.replay
        if rep is None:
            return
        t = min(max(t, rep.start), rep.duration)
        with self._lock:
            if t < self.t:
                self._generation += 1  # the scene's trail restarts when going back
            self.t = t

    def toggle(self) -> None:
        if self.replay is None:
            return
        with self._lock:
            if not self.playing and self.t >= self.replay.duration:
                self.t = self.replay.start
                self._generation += 1
            self.playing = not self.playing
            self._last_wall = time.perf_counter()
        self.btn_play.label = "Pause replay" if self.playing else "Play replay"

    def step(self, direction: int) -> None:
        with self._lock:
            self.playing = False
        self.btn_play.label = "Play replay"
        self.seek(self.t + direction * FRAME_S)
        self._set_slider()

    def _set_slider(self) -> None:
        self._quiet = True
        try:
            self.slider.value = self.t
        finally:
            self._quiet = False
        self._slider_sent = time.perf_counter()

    # -- drawing (the lab's view thread) --------------------------------------------------------------
    def advance(self) -> None:
        """Move the time on while playing (called by the view loop every frame)."""
        now = time.perf_counter()
        with self._lock:
            wall = now - self._last_wall
            self._last_wall = now
            if not self.playing or self.replay is None:
                return
            self.t = min(self.t + self.speed * wall, self.replay.duration)
            ended = self.t >= self.replay.duration
            if ended:
                self.playing = False
        if ended:
            self.btn_play.label = "Play replay"
        if ended or now - self._slider_sent >= SLIDER_UPDATE_S:
            self._set_slider()

    def snapshot(self) -> SimpleNamespace:
        """What the scene draws at the current time (the shape of a live snapshot's fields)."""
        rep = self.replay
        i = rep.index_at(self.t)
        c = rep.columns
        theta = (float(c["theta1"][i]), float(c["theta2"][i]))
        omega = (float(c["omega1"][i]), float(c["omega2"][i]))
        state = State(theta, omega)
        hx, hy = float(c["hand_x"][i]), float(c["hand_y"][i])
        target = (hx, hy) if math.isfinite(hx) and math.isfinite(hy) else None  # NaN: the hand held no target
        frame = Frame(i + 1, state, recorded_step(c, i), None, None, (float(c["fx"][i]), float(c["fy"][i])), target,
                      float(c["path_error"][i]))  # fmt: skip
        return SimpleNamespace(session=SimpleNamespace(device=rep.device, path=rep.path), generation=self._generation,
                               frame=frame, t=float(c["t"][i]), row=i)  # fmt: skip

    def draw(self) -> SimpleNamespace | None:
        """Draw the scene at the current time (nothing when it did not change)."""
        key = (self._generation, self.replay.index_at(self.t))
        if key == self._drawn:
            return None
        self._drawn = key
        snap = self.snapshot()
        with self.lab.server.atomic():
            self.lab.scene.update(snap)
            self.lab.hand.follow(snap.session.device.handle(*snap.frame.state.theta))
        self.frames += 1
        return snap

    def readouts(self) -> None:
        """Charts (the 30 s before the current time) and the replay's readout line."""
        rep = self.replay
        if rep is None:
            return
        snap = self.snapshot()
        err = rep.columns["path_error"] * 1e3
        motors = bool(np.nanmax(np.abs(rep.columns["motor_work"])) > 0) if rep.kind == "scenario" else False
        self.lab.plots.show_replay(rep.t, rep.power(), rep.energy(), err, snap.t, motors)
        x, y = rep.columns["x"][snap.row], rep.columns["y"][snap.row]
        text = (f"t = {snap.t:.3f} s of {rep.duration:.3f} · row {snap.row + 1} of {rep.n} · handle "
                f"({x:+.4f}, {y:+.4f}) m · {'playing' if self.playing else 'paused'} at {self.speed:g}×")  # fmt: skip
        if text != self.readout.content:
            self.readout.content = text


def recorded_step(c: dict, i: int) -> SimpleNamespace:
    """What the scene draws of a step, from row ``i`` of a run's columns: capacities, torques,
    slips s = Aᵀω of the row's step velocity, and stuck = zero power with a capacity (a
    slipping actuator with a capacity does work ≠ 0; a stuck one does none, and its slip is
    then taken as 0) or a slip of exactly 0."""
    cap = tuple(float(c[f"cap_{a}"][i]) for a in _ACTS)
    torque = tuple(float(c[f"torque_{a}"][i]) for a in _ACTS)
    power = tuple(float(c[f"power_{a}"][i]) for a in _ACTS)
    omega = np.array([c["omega1"][i], c["omega2"][i]], dtype=float)
    slip = A.T @ omega
    stuck = tuple((p == 0.0 and k > 0.0) or s == 0.0 for p, k, s in zip(power, cap, slip, strict=True))
    slip = tuple(0.0 if st else float(s) for s, st in zip(slip, stuck, strict=True))
    return SimpleNamespace(capacity=cap, torque=torque, power=power, slip=slip, stuck=stuck,
                           velocity=(float(omega[0]), float(omega[1])))  # fmt: skip


_ACTS = ("brake1", "brake2", "clutch_direct", "clutch_inverting")

__all__ = ["ReplayPlayer", "SPEEDS", "recorded_step"]
