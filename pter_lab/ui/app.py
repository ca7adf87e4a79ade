"""``pter-lab serve``: the browser lab (docs/browser.md).

:class:`Lab` puts the pieces together: the session stepping in real time in a process of its
own (:class:`~pter_lab.ui.physics_process.PhysicsProcess`, fed plain-data commands and read
through a snapshot in shared memory), the viser server (bound to 127.0.0.1 unless
told otherwise), the scene, the per-browser hand gizmos, the panel and the charts, and a view
thread that reads the physics snapshot 45 times a second and updates the scene (charts and
readouts at 10 Hz). :func:`serve` runs a lab until Ctrl-C or SIGTERM; a recording in
progress then is saved (and the console says where).

Every message a browser sends passes :mod:`pter_lab.ui.guard` first: gizmo positions must be
finite and near the device, uploads are bounded before they are buffered
(:class:`~pter_lab.ui.guard.UploadGuard`), strings shown in the page are cleaned and escaped.

Typical use in a test::

    lab = Lab(path="paths/base_arc.yaml", law="manual", port=0).start()
    print(lab.url)
    ...
    lab.stop()
"""

from __future__ import annotations

import signal
import sys
import tempfile
import threading
import time
import traceback
import warnings
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import viser
import yaml

from pter_lab.bundled import bundled
from pter_lab.control import law_class
from pter_lab.control.translators import TRANSLATORS
from pter_lab.errors import InputError
from pter_lab.paths import load_path, workspace_problems
from pter_lab.physics.device import BUILT_IN_DEVICES, Device
from pter_lab.physics.hand import HandParams, HandScript, TargetKey, check_arm_step
from pter_lab.physics.noise import DEFAULT_NOISE
from pter_lab.scenario import Controller, Scenario, Start, checked_inputs
from pter_lab.session import Session
from pter_lab.ui import files
from pter_lab.ui.camera import PlanarCamera
from pter_lab.ui.files import DEFAULT_PATH_NAME, DEFAULT_RECORDING_NAME
from pter_lab.ui.guard import MessageGuard, UploadGuard, clean_text, is_clean
from pter_lab.ui.hand import Hand
from pter_lab.ui.origin import OriginPolicy
from pter_lab.ui.origin import checked as origin_checked
from pter_lab.ui.panels import Panel, lab_params, notify_error, path_yaml, same_geometry
from pter_lab.ui.physics_process import PhysicsError, PhysicsProcess, build_session, live_spec, scenario_spec
from pter_lab.ui.realtime import MAX_RECORDING_SAMPLES, Recording, raise_thread_priority, recording_limit_s
from pter_lab.ui.replay import ReplayPlayer
from pter_lab.ui.scene import SceneView
from pter_lab.ui.serve_args import check_address

DEFAULT_PATHS_DIR = bundled("paths")
DEFAULT_SCENARIOS_DIR = bundled("scenarios")
DEFAULT_PATH_FILE = "base_arc.yaml"
DEFAULT_LAW = "impedance"

VIEW_HZ = 45.0
"""Most scene updates per second (viser sends at most ~60 a second)."""
MIN_VIEW_HZ = 10.0
"""Fewest scene updates per second, however slowly a page draws."""
READOUT_HZ = 10.0
"""Chart samples and readout updates per second."""
REFUSAL_NOTICE_S = 5.0
"""At most one "hand target ignored" notification per browser in this many seconds."""
PROCESS_PRIORITY_BOOST = 15
"""``serve`` lowers its nice value by this much when allowed (root or CAP_SYS_NICE): on a busy
machine the threads that hold the GIL are then preempted less, and the physics waits less."""
REALTIME_PRIORITY = 10
"""The physics loop's SCHED_FIFO priority where the OS allows it (root or CAP_SYS_NICE): nice
values only weigh within a scheduling group (Linux autogroups: one per terminal session), so
on a shared machine only the real-time class keeps other users' work from delaying a step.
0 turns it off."""


@dataclass(frozen=True)
class LiveConfig:
    """How a live (hand-driven) session is built: device, timing, hand, sensors, start."""

    device: Device
    device_spec: str
    """"default", "decoupled" or an absolute device file."""
    dt: float = 0.001
    hand: HandParams = HandParams()
    sensors_ideal: bool = False
    seed: int = 0
    start: Start | None = None
    noise: str = DEFAULT_NOISE
    """The sensor-noise generator (a scenario's ``noise:``)."""


def _clamp_start(device: Device, theta: tuple[float, float]) -> tuple[float, float]:
    """A recorded pose nudged inside the joint limits (a stop may leave it 1e-12 rad out)."""
    lim = device.limits
    if lim is None:
        return theta
    a = min(max(theta[0], lim.theta1[0]), lim.theta1[1])
    b = min(max(theta[1], lim.theta2[0]), lim.theta2[1])
    b = min(max(b, a + lim.elbow[0]), a + lim.elbow[1])
    return a, min(max(b, lim.theta2[0]), lim.theta2[1])


class Lab:
    """The browser lab: a session stepping in real time, viewed and driven from browsers.

    Args:
        path: path file to start on (default: ``base_arc.yaml`` of the paths folder, if any).
        law: control law (default: the scenario's, else ``impedance``).
        translator: torque translator (default: the scenario's, else ``cone``).
        scenario: a scenario file to load (its device, path, law, start and script).
        host: interface to bind; 127.0.0.1 (this machine only) unless told otherwise.
        port: TCP port; 0 lets the OS choose. A taken port is replaced by the next free one:
            read :attr:`port` / :attr:`url`.
        paths_dir: the only folder the browser may list, load and save paths in.
        scenarios_dir: bundled scenarios offered in the panel (default: ``scenarios/`` next to
            the paths folder, else the repository's).
        recordings_dir: where recorded drags are saved (default: ``recordings/`` next to the
            paths folder).
        view_hz: scene update rate.
        batch: the physics loop's batch period (s).
        physics: ``"process"`` (default: the physics runs in a process of its own) or
            ``"thread"`` (in a thread of the server process, as before; for comparison).
        realtime_priority: SCHED_FIFO priority of the physics loop where allowed (0: none).
        allow_origins: origins (``http(s)://host[:port]``) whose pages may connect besides the
            lab's own (see :mod:`pter_lab.ui.origin`; e.g. a reverse proxy's).
    """

    def __init__(
        self,
        *,
        path: str | Path | None = None,
        law: str | None = None,
        translator: str | None = None,
        scenario: str | Path | None = None,
        host: str = "127.0.0.1",
        port: int = 8080,
        paths_dir: str | Path | None = None,
        scenarios_dir: str | Path | None = None,
        recordings_dir: str | Path | None = None,
        view_hz: float = VIEW_HZ,
        batch: float = 0.005,
        replay: str | Path | None = None,
        physics: str = "process",
        realtime_priority: int = REALTIME_PRIORITY,
        allow_origins: Sequence[str] = (),
    ) -> None:
        from pter_lab.replay import load_replay

        self.origins = OriginPolicy(allow_origins, host=host)
        """Which pages may connect (the lab's own, ``allow_origins``); counts the refused."""

        replay_run = load_replay(replay) if replay is not None else None  # bad files fail before the server starts
        self.paths_dir = Path(paths_dir) if paths_dir is not None else DEFAULT_PATHS_DIR
        if not self.paths_dir.is_dir():
            raise InputError("command line", "--paths-dir", str(self.paths_dir),
                             "an existing folder of path files (give one with --paths-dir DIR)")  # fmt: skip
        self.paths_dir = self.paths_dir.resolve()
        sd = Path(scenarios_dir) if scenarios_dir is not None else self.paths_dir.parent / "scenarios"
        self.scenarios_dir = sd if sd.is_dir() else DEFAULT_SCENARIOS_DIR
        rd = Path(recordings_dir) if recordings_dir is not None else self.paths_dir.parent / "recordings"
        self.recordings_dir = rd
        self.view_hz = view_hz
        if translator is not None and translator not in TRANSLATORS:
            raise InputError("command line", "--translator", repr(translator), "one of: " + ", ".join(TRANSLATORS))
        if law is not None:
            law_class(law, "command line", "--law")
        self._path_files: list[tuple[object, Path | None]] = []
        self.mode = "live hand"
        stop_at = None
        if scenario is not None:
            sc = Scenario.from_yaml(scenario)
            if path is not None:
                raise InputError("command line", "--path", str(path), "no --path with --scenario (it names its path)")
            spec = scenario_spec(sc.source, law, translator)
            session = build_session(spec, scenario=sc)
            self.live = self._live_from_scenario(sc)
            if sc.path is not None and sc.path_spec is not None:
                self.register_path(sc.path, Path(sc.source).resolve().parent / sc.path_spec)
            stop_at = sc.steps if sc.script.targets or sc.script.forces or sc.user is not None else None
            self.mode = f"scenario {Path(sc.source).name}"
        else:
            device = Device.default()
            self.live = LiveConfig(device, "default")
            p = None
            if path is not None:
                pfile = Path(path)
                p = load_path(pfile)
                self._require_reachable(p, device, str(pfile), "--path")
                self.register_path(p, pfile.resolve())
            elif (self.paths_dir / DEFAULT_PATH_FILE).is_file():
                pfile = self.paths_dir / DEFAULT_PATH_FILE
                p = load_path(pfile)
                self.register_path(p, pfile)
            spec, session = self.new_live_session(law or DEFAULT_LAW, None, translator or "cone", p)
        if physics not in ("process", "thread"):
            raise InputError("command line", "--physics", repr(physics), "process or thread")
        self.runner = PhysicsProcess(spec, session, batch=batch, stop_at=stop_at, mode=physics,
                                     realtime_priority=realtime_priority,
                                     on_restart=self._on_physics_restart)  # fmt: skip
        """The physics (its own process by default): plain-data commands, a snapshot to read."""

        # a browser that just left may still get a gizmo update: viser warns, it is harmless
        warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection", category=UserWarning)
        with origin_checked(self.origins):  # the check goes in as viser starts its server
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        if not self.origins.installed:  # a viser that starts its server otherwise: refuse to run unguarded
            self.server.stop()
            self.runner.stop()
            raise RuntimeError("pter-lab: viser's server did not take the page-origin check (pter_lab.ui.origin); "
                               "this viser is not the 1.1.1 the lab was built for")  # fmt: skip
        self.host = host
        self.server.gui.configure_theme(control_width="medium", show_share_button=False)
        cam = self.server.initial_camera
        cam.position = (0.0, 0.22, 1.05)  # top-down over the workspace's middle
        cam.look_at = (0.0, 0.22, 0.0)
        cam.up = (0.0, 1.0, 0.0)
        self.scene = SceneView(self.server, session.device)
        self.scene.set_path(session.path)
        self.camera = PlanarCamera(self.scene.bounds)
        """Keeps every browser's view top-down and fits the workspace on load and resize."""
        self._refusal_notified: dict[int, float] = {}
        self.hand = Hand(self.runner.set_target, on_event=self._on_hand_event, on_reject=self._on_hand_refused)
        self.hand.attach_handle(self.scene.handle)
        self.panel = Panel(self)
        self.uploads = UploadGuard(self.server, files.MAX_UPLOAD_BYTES, self._on_upload_refused)
        """Bounds every upload before viser buffers it (see :mod:`pter_lab.ui.guard`)."""
        self.messages = MessageGuard(self.server, self._on_message_refused)
        """Refuses GUI updates and scene clicks viser itself could not take (see :mod:`pter_lab.ui.guard`)."""
        self.plots = self.panel.plots
        self.replay = ReplayPlayer(self, self.server.gui)
        """The replay player (a recorded run shown instead of the live session)."""
        if replay_run is not None:
            self.replay.start(replay_run)
        self.scene.add_gui(self.server.gui)
        self.server.scene.on_click()(self.panel.on_scene_click)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self._stop = threading.Event()
        self._view_thread: threading.Thread | None = None
        self.view_frames = 0
        """Scene updates sent (for tests and the benchmark)."""
        self._shown_session = session
        self._shown_path = session.path
        self._violations_seen = 0
        self._violation_notified = -1e9
        self._finished_seen = False
        self._full_seen = False
        self.notices: deque[tuple[str, str]] = deque(maxlen=20)
        """The latest notifications shown to every browser, (title, body) (tests read them)."""

    # -- construction helpers --------------------------------------------------------------------------
    def _live_from_scenario(self, sc: Scenario) -> LiveConfig:
        """The live session after the scenario: its device, dt, hand, sensors and start (the
        hand checked against the step: :meth:`_check_live_hand`)."""
        spec = sc.device_spec
        if spec not in BUILT_IN_DEVICES:
            spec = str((Path(sc.source).resolve().parent / spec).resolve())
        self._check_live_hand(sc)
        return LiveConfig(sc.device, spec, sc.dt, sc.hand, sc.sensors_ideal, sc.seed, sc.start, sc.noise)

    @staticmethod
    def _check_live_hand(sc: Scenario) -> None:
        """The mouse drags with the scenario's hand where its script has no targets, and after a
        simulated user's run (whose scenario has no hand of its own: the default one). The file
        did not check that hand against the step (it held nothing there); the lab must (else a
        recording of the drag would be a file that does not load)."""
        if sc.user is None and sc.script.targets:
            return
        h = sc.hand
        try:
            check_arm_step(h, sc.device.least_handle_mass(), sc.dt, sc.source, "hand")
        except InputError as exc:
            after = " after the simulated user's run" if sc.user is not None else ""
            raise InputError(sc.source, "dt", f"{sc.dt:g} s", f"a step at which the lab's live hand "
                             f"({h.stiffness:g} N/m, {h.damping:g} N·s/m, the one you drag with{after}) "
                             f"meets the step: {exc.expected}") from None  # fmt: skip

    @staticmethod
    def _require_reachable(path, device, source: str, field: str) -> None:
        problems = workspace_problems(path, device)
        if problems:
            raise InputError(source, field, "a path partly outside the workspace", "a reachable path (" +
                             "; ".join(p.describe() for p in problems[:3]) + ")")  # fmt: skip

    def new_live_session(self, law: str, params: dict | None, translator: str | None, path) -> tuple[dict, Session]:
        """The plain description of a live session and the server's copy of it (which the
        panels read: device, path, law; the physics process builds its own from the description)."""
        cfg = self.live
        spec = live_spec(cfg.device_spec, cfg.dt, cfg.hand, cfg.sensors_ideal, cfg.seed, cfg.start, law,
                         lab_params(law, params), translator, path, cfg.noise)  # fmt: skip
        return spec, build_session(spec, path=path, device=cfg.device)

    def register_path(self, path, file: Path | None) -> None:
        """Remember which file a path object came from (None: drawn, not saved)."""
        self._path_files.append((path, None if file is None else Path(file).resolve()))
        del self._path_files[:-64]

    def file_of(self, path) -> Path | None:
        for p, f in reversed(self._path_files):
            if p is path:
                return f
        return None

    def file_name_of(self, path) -> str | None:
        """The file name of ``path`` if it is a file of the paths folder."""
        f = self.file_of(path)
        if f is not None and f.parent == self.paths_dir and is_clean(f.name):  # a browser can be sent it
            return f.name
        return None

    def scenario_folders(self) -> list[tuple[str, Path]]:
        return [("scenarios", self.scenarios_dir), ("recordings", self.recordings_dir)]

    # -- lifecycle ------------------------------------------------------------------------------------
    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = {"0.0.0.0": "127.0.0.1", "": "127.0.0.1", "::": "::1"}.get(self.host, self.host)  # ("::": IPv6 only)
        return f"http://{f'[{host}]' if ':' in host else host}:{self.port}/"

    def start(self) -> Lab:
        self.runner.start()
        self._view_thread = threading.Thread(target=self._view_loop, name="pter-lab view", daemon=True)
        self._view_thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self.runner.stop()
        if self._view_thread is not None:
            self._view_thread.join(2.0)
        self.server.stop()

    # -- browsers ---------------------------------------------------------------------------------------
    def _on_connect(self, client: viser.ClientHandle) -> None:
        snap = self.runner.snapshot
        xy = snap.session.device.handle(*snap.frame.state.theta)
        self.messages.guard_client(client)  # its own elements (the Hand folder) too
        self.hand.add_client(client, xy)
        self.panel.add_client(client)
        self.camera.add_client(client)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self.hand.remove_client(client.client_id)
        self.panel.remove_client(client.client_id)
        self.camera.remove_client(client.client_id)

    def _on_hand_event(self, kind: str, client_id) -> None:
        if kind == "grab" and self.runner.snapshot.session.script.targets:
            client = self.server.get_clients().get(client_id)
            notify_error(client, "A scenario drives the hand",
                         "its script moves the hand target; press Back to live hand to drag it yourself")  # fmt: skip

    def _on_hand_refused(self, client_id: int, message: str) -> None:
        now = time.monotonic()  # gizmo updates come at 20 Hz: one notice per browser every few seconds
        if now - self._refusal_notified.get(client_id, -1e9) < REFUSAL_NOTICE_S:
            return
        self._refusal_notified[client_id] = now
        notify_error(self.server.get_clients().get(client_id), "Hand target ignored",
                     f"{message}; the hand keeps its last target")  # fmt: skip

    def _on_physics_restart(self, note: str) -> None:
        """The physics process died (killed, or stuck) and a fresh one took over."""
        print(f"pter-lab serve: {note}", file=sys.stderr, flush=True)
        try:
            self.hand.release_all()
        except Exception:
            pass
        self.notify_all("Physics restarted", note)

    def _on_upload_refused(self, client_id: int, message: str) -> None:
        notify_error(self.server.get_clients().get(client_id), "Upload rejected", message)

    def _on_message_refused(self, client_id: int, message: str) -> None:
        notify_error(self.server.get_clients().get(client_id), "Input ignored", message)

    def notify_all(self, title: str, body: str, color: str = "red") -> None:
        title, body = clean_text(title, 80), clean_text(body, 600)
        self.notices.append((title, body))
        for c in list(self.server.get_clients().values()):
            try:
                c.add_notification(title, body, color=color, with_close_button=True, auto_close_seconds=20.0)
            except Exception:
                pass

    # -- scenarios -------------------------------------------------------------------------------------
    def play_scenario(self, file: Path) -> None:
        sc = Scenario.from_yaml(file)
        self._check_live_hand(sc)
        spec = scenario_spec(file)
        session = build_session(spec, scenario=sc)
        if sc.path is not None and sc.path_spec is not None:
            self.register_path(sc.path, Path(sc.source).resolve().parent / sc.path_spec)
        self.hand.release_all()
        self.mode = f"scenario {file.name}"
        self.runner.swap(spec, session, stop_at=sc.steps, paused=False)
        self.panel.sync_from_session(session)

    def back_to_live(self, law: str, params: dict, translator: str) -> None:
        cur = self.runner.snapshot.session
        spec, session = self.new_live_session(law, params, translator, cur.path)
        self.hand.release_all()
        self.mode = "live hand"
        self.runner.swap(spec, session, stop_at=None, paused=False)
        self.panel.sync_from_session(session)

    def save_recording(self, rec: Recording, name: str, folder: Path | None = None) -> Path:
        """Write ``rec`` as a scenario file in ``folder`` (default: the recordings folder), never
        overwriting; returns it.

        A written file that does not read back is removed again (only that file: it was just
        created under a free name), so no unloadable recording is left in the folder.

        Raises:
            InputError: the recording is too short or too long, or the written file does not
                read back.
            OSError: the folder cannot be written.
        """
        if rec.too_short:
            raise InputError("recording", "", f"{len(rec.samples)} samples", "a recording of at least 2 samples")
        if len(rec.samples) > MAX_RECORDING_SAMPLES:  # (the runner stops there: not from the lab)
            raise InputError("recording", "", f"{len(rec.samples)} samples",
                             f"a recording of at most {MAX_RECORDING_SAMPLES} samples (so that its file loads)")
        s = rec.session
        folder = self.recordings_dir if folder is None else Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        path_spec = None
        if rec.path is not None:
            pfile = self.file_of(rec.path)
            if pfile is None:  # drawn but never saved: save it now, so the recording can name it
                pfile = files.write_new(self.paths_dir, files.sanitize_name(f"{name} path", "recorded_path"),
                                        path_yaml(rec.path, "the path of a recorded drag"))  # fmt: skip
                self.register_path(rec.path, pfile)
                self.panel.refresh_lists()
            path_spec = files.relative_to_file(pfile, folder / "x.yaml")
        spec = self.live.device_spec if s.device is self.live.device else "default"
        if spec not in BUILT_IN_DEVICES:
            spec = files.relative_to_file(Path(spec), folder / "x.yaml")
        uses_tr = law_class(rec.law).uses_translator
        with checked_inputs():  # checked as the file it writes, read back below (an error names that file)
            sc = Scenario(
                name=name, device=s.device, path=rec.path,
                controller=Controller(rec.law, rec.translator if uses_tr else None, dict(rec.params)),
                duration=rec.end_t, dt=s.dt, sensors_ideal=s.sensors_ideal, seed=s.seed, noise=s.noise,
                start=Start(_clamp_start(s.device, rec.start_theta), rec.start_omega), hand=s.hand,
                script=HandScript(tuple(TargetKey(t, at) for t, at in rec.samples)),
                device_spec=spec, path_spec=path_spec,
            )  # fmt: skip
        header = (f"Recorded in the pter-lab browser lab ({time.strftime('%Y-%m-%d %H:%M:%S')}): a live drag, "
                  f"hand targets sampled at 50 Hz.\nReplay: pter-lab run <this file>\n")  # fmt: skip
        text = "".join(f"# {line}\n" for line in header.splitlines()) + yaml.safe_dump(sc.to_dict(), sort_keys=False)
        file = files.write_new(folder, files.sanitize_name(name, "recording"), text)
        try:
            Scenario.from_yaml(file)  # reads back
        except Exception as err:  # a file nothing can load: not left behind
            file.unlink(missing_ok=True)
            # (an InputError's source is the file itself)
            why = err.reason() if isinstance(err, InputError) else f"{type(err).__name__}: {err}"
            raise InputError(file.name, "", f"a file that does not read back ({why})",
                             "a scenario file that loads again, so it was removed") from err  # fmt: skip
        return file

    def save_unsaved_recordings(self) -> list[str]:
        """On shutdown: save the recording in progress (or cut short, or whose save failed);
        returns one console line per recording saying where it went.

        A recording that cannot be written to the recordings folder goes to the system's
        temporary folder instead; one too short to replay (under 2 samples) is reported and
        dropped.
        """
        recs: list[Recording] = []
        lines = []
        cut_short: list[Recording] = []
        # a recording kept over a physics restart comes first, then one started after it
        for _ in range(3):
            try:
                rec = self.runner.stop_recording() if self.runner.alive else None
            except (TimeoutError, PhysicsError) as err:
                # the physics does not answer (or was just killed for it): what the server holds
                while True:
                    rec, lost = self.runner.take_recording_copy()
                    if rec is None:
                        break
                    cut_short.append(rec)
                if lost is not None:
                    lines.append(f"the recording in progress was lost: the physics did not answer ({err}) and "
                                 f"{lost}")  # fmt: skip
                recs += cut_short
                break
            if rec is None:
                break
            recs.append(rec)
        if self.panel.pending_recording is not None and self.panel.pending_recording not in recs:
            recs.append(self.panel.pending_recording)
        name = self.panel._typed_name(self.panel.rec_name, DEFAULT_RECORDING_NAME)
        for rec in recs:
            try:
                file = self.save_recording(rec, name)
            except InputError as err:
                if name == DEFAULT_RECORDING_NAME:
                    lines.append(f"the recording in progress was not saved: {err}")
                    continue
                try:  # a typed name the files refuse (`-x`, blank): the drag is kept under the default
                    file = self.save_recording(rec, DEFAULT_RECORDING_NAME)
                except (InputError, OSError) as err2:
                    lines.append(f"the recording in progress was not saved: {err}; {err2}")
                    continue
                lines.append(f"the typed name {name!r} was refused ({err.expected}): saved as "
                             f"{DEFAULT_RECORDING_NAME!r}")  # fmt: skip
            except OSError as err:
                try:
                    file = self.save_recording(rec, name, Path(tempfile.gettempdir()) / "pter-lab-recordings")
                except (InputError, OSError) as err2:
                    lines.append(f"the recording in progress could not be saved ({err}; {err2})")
                    continue
                lines.append(f"{self.recordings_dir} is not writable ({err.strerror or err})")
            self.panel.pending_recording = None
            how = ", cut short: the physics did not answer" if any(rec is r for r in cut_short) else ""
            lines.append(f"the recording in progress ({rec.end_t:.1f} s{how}) was saved to {file} "
                         f"(replay: pter-lab run {file})")  # fmt: skip
        return lines

    def save_unsaved_paths(self) -> list[str]:
        """On shutdown (after the recordings, which save the path they ran on): save the drawn
        path being followed if it has no file yet, and the draft if it holds points, to the
        paths folder (the system's temporary folder if that cannot be written); returns one
        console line for each. A draft that is no path (under 2 points, points too close) is
        reported with its points."""
        lines = []
        session = self.runner.snapshot.session
        current = session.path if session is not None else None
        if current is not None and self.file_of(current) is None:
            what = "the path being followed (drawn or uploaded, with no file yet)"
            lines.append(self._save_path_at_exit(current, what, current.name))
        with self.panel._lock:
            pts = list(self.panel.draft)
        if pts:
            try:
                draft, what = self._draft_at_exit(pts)
            except InputError as err:  # every point printed: the console is all that is left of them
                shown = ", ".join(f"({x:.4f}, {y:.4f})" for x, y in pts)
                n = f"{len(pts)} point{'s' if len(pts) != 1 else ''}"
                lines.append(f"the draft ({n}) was not saved: {err.expected}; its points: {shown}")
            else:
                if current is None or not same_geometry(draft, current):
                    lines.append(self._save_path_at_exit(draft, what, draft.name))
        return lines

    def _draft_at_exit(self, pts: list[tuple[float, float]]):
        """The draft's path and how the console names it: under the typed name, or under
        :data:`DEFAULT_PATH_NAME` when the name rules refuse the typed one (``-my loop``: a
        formula to a spreadsheet), as a recording is, so no drawing is lost for its name.

        Raises:
            InputError: the points make no path (too few).
        """
        try:
            return self.panel._draft_path(pts=pts), "the draft"
        except InputError as err:
            if err.field != "name":
                raise
            draft = self.panel._draft_path(name=DEFAULT_PATH_NAME, pts=pts)
            return draft, (f"the draft (its typed name {err.found} was refused: {err.expected}; named "
                           f"{DEFAULT_PATH_NAME!r})")  # fmt: skip

    def _save_path_at_exit(self, path, what: str, name: str) -> str:
        when = time.strftime("%Y-%m-%d %H:%M:%S")
        text = path_yaml(path, f"drawn in the pter-lab browser lab, saved when it closed ({when})")
        stem = files.sanitize_name(name, "drawn_path")
        try:
            file = files.write_new(self.paths_dir, stem, text)
        except OSError as err:
            try:
                file = files.write_new(Path(tempfile.gettempdir()) / "pter-lab-paths", stem, text)
            except OSError as err2:
                return f"{what} could not be saved ({err}; {err2})"
            return f"{self.paths_dir} is not writable ({err.strerror or err}): {what} was saved to {file}"
        self.register_path(path, file)
        return f"{what} was saved to {file}"

    # -- the view loop ------------------------------------------------------------------------------------
    def view_cap_hz(self) -> float:
        """The scene update rate now: no faster than the slowest page draws (its own frame rate,
        reported by the page), between :data:`MIN_VIEW_HZ` and :attr:`view_hz`."""
        fps = self.panel.slowest_page_fps()
        if fps is None:
            return self.view_hz
        return max(min(MIN_VIEW_HZ, self.view_hz), min(self.view_hz, fps))

    def _view_loop(self) -> None:
        last_seq: tuple | None = None
        next_t = time.perf_counter()
        next_readout = next_t
        while not self._stop.is_set():
            period = 1.0 / self.view_cap_hz()
            try:
                snap = self.runner.snapshot
                readout = time.perf_counter() >= next_readout
                if readout:
                    next_readout = max(next_readout + 1.0 / READOUT_HZ, time.perf_counter() - 0.5)
                if self.replay.active:  # a recorded run is shown: the live session waits, paused
                    last_seq = None  # the live scene is redrawn when the replay closes
                    self.replay.advance()
                    self.replay.draw()
                    if readout:
                        self.replay.readouts()
                        self.uploads.sweep_soon()
                        name = Path(self.replay.replay.source).name if self.replay.replay is not None else "a run"
                        self.panel.update_status(snap, holder=self.hand.holder,
                                                 mode=f"replaying {name} (the live session below is paused)")
                else:
                    shown = (id(snap.session), id(snap.session.path), snap.generation, snap.frame.k)
                    if shown != last_seq:  # only what changed: a paused session is not redrawn
                        last_seq = shown
                        self._view_frame(snap)
                    if readout:
                        self._readouts(snap)
            except Exception:  # keep viewing; report once a second at most
                print("pter-lab: view update failed:", traceback.format_exc(limit=4), file=sys.stderr)
                time.sleep(1.0)
            next_t += period
            wait = next_t - time.perf_counter()
            if wait > 0:
                self._stop.wait(wait)
            else:
                next_t = time.perf_counter()

    def _view_frame(self, snap) -> None:
        session = snap.session
        with self.server.atomic():
            if session is not self._shown_session:
                self._shown_session = session
                self.hand.release_all()
            if session.path is not self._shown_path:
                self._shown_path = session.path
                self.scene.set_path(session.path)
            self.scene.update(snap)
            self.hand.follow(session.device.handle(*snap.frame.state.theta))
        self.view_frames += 1

    def _readouts(self, snap) -> None:
        self.uploads.sweep_soon()
        self.plots.sample(snap)
        self.panel.update_status(snap, holder=self.hand.holder, mode=self.mode)
        v = snap.ledger.violations
        now = time.monotonic()
        if v > self._violations_seen and now - self._violation_notified > 5.0:
            self._violation_notified = now
            self.notify_all("PASSIVITY VIOLATED",
                            f"{v} steps in which a passive actuator did positive work "
                            f"(max power {snap.ledger.max_actuator_power:.3e} W): this is a bug")  # fmt: skip
            self._violations_seen = v
        elif v < self._violations_seen:  # books were reset
            self._violations_seen = v
        if snap.finished and not self._finished_seen:
            self.notify_all("Scenario finished", f"{self.mode} ended at t = {snap.t:.2f} s (Play replays it)", "blue")
        self._finished_seen = snap.finished
        if snap.recording_full and not self._full_seen:
            title, body = recording_full_notice(snap.session.dt)
            self.notify_all(title, body, "yellow")
            self.panel.rec_info.content = "**recording stopped at its limit** — press *Stop and save recording*"
        self._full_seen = snap.recording_full


def recording_full_notice(dt: float) -> tuple[str, str]:
    """The notification of a recording that stopped on its own at its limit (session step ``dt``)."""
    limit = recording_limit_s(dt)
    return ("Recording stopped at its limit",
            f"A recording holds at most {MAX_RECORDING_SAMPLES} samples ({limit / 60:.1f} min at this rate), so "
            f"that its file stays loadable. Everything up to t = {limit:.1f} s is kept: press Stop and save "
            "recording to save it, then Start recording to go on in a new one.")  # fmt: skip


def serve(
    path: str | None = None,
    law: str | None = None,
    translator: str | None = None,
    scenario: str | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    paths_dir: str | None = None,
    replay: str | None = None,
    physics: str = "process",
    allow_origins: Sequence[str] = (),
) -> int:
    """Run the browser lab until Ctrl-C or SIGTERM; returns the exit code (0; 1 if the
    physics thread died).

    ``host`` and ``port`` are checked before the server starts
    (:func:`~pter_lab.ui.serve_args.check_address`); a busy port is replaced by the next free
    one, and the console says so. On Ctrl-C or SIGTERM a recording in progress is saved into
    the recordings folder (or the temporary folder if that cannot be written) and the console
    names the file.

    Raises:
        InputError: bad arguments or files (the command line exits 2).
    """
    addr = check_address(host, port)
    nice = raise_thread_priority(PROCESS_PRIORITY_BOOST)  # before any thread exists: they all inherit it
    lab = Lab(path=path, law=law, translator=translator, scenario=scenario, host=host, port=port, paths_dir=paths_dir,
              replay=replay, physics=physics, allow_origins=allow_origins)
    previous = {}
    if threading.current_thread() is threading.main_thread():
        previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, _interrupt)
    code = 0
    try:
        lab.start()
        s = lab.runner.snapshot.session
        print(f"pter-lab serve: {lab.url}", flush=True)
        if port != 0 and lab.port != port:
            print(f"  port {port} is busy{'' if addr.busy else ' (taken while starting)'}: serving on port {lab.port} "
                  f"instead", flush=True)  # fmt: skip
        tr = getattr(s.law.translator, "name", None)
        if lab.replay.active and lab.replay.replay is not None:
            r = lab.replay.replay
            print(f"  replaying {r.source} ({r.kind}, {r.n} rows, {r.duration - r.start:.2f} s); the live session "
                  "below waits, paused, until Close replay", flush=True)  # fmt: skip
        print(f"  {'live session: ' if lab.replay.active else ''}law {s.law.name}" + (f" ({tr})" if tr else "")
              + f", path {getattr(s.path, 'name', None)!r}, physics {1.0 / s.dt:.0f} Hz, paths folder {lab.paths_dir}",
              flush=True)  # fmt: skip
        if host not in ("127.0.0.1", "localhost", "::1"):
            print(f"  listening on {host}: reachable from other machines", flush=True)
        prio = f"raised (nice {nice}, physics {lab.runner.priority})" if nice is not None else "unchanged"
        if lab.runner.realtime:
            prio += f"; physics loop in the real-time class (SCHED_FIFO {REALTIME_PRIORITY})"
        where = (f"in process {lab.runner.pid} (started in {lab.runner.start_s:.2f} s)" if lab.runner.mode == "process"
                 else "in a thread of the server")  # fmt: skip
        print(f"  physics {where}; process priority {prio}; Ctrl-C stops.", flush=True)
        while True:
            time.sleep(0.5)
            if not lab.runner.alive:
                print("pter-lab: the physics stopped", file=sys.stderr)
                code = 1
                break
    except KeyboardInterrupt:
        h = lab.runner.snapshot.health
        print(f"\npter-lab serve: stopping after {h.steps} real-time steps ({100 * h.missed_fraction:.2f} % "
              f"missed deadlines, max lag {1e3 * h.max_lag_s:.1f} ms)", flush=True)  # fmt: skip
    finally:
        if previous:  # a second signal must not cut the save short
            previous[signal.SIGINT] = signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            for line in lab.save_unsaved_recordings() + lab.save_unsaved_paths():
                print(f"pter-lab serve: {line}", flush=True)
        finally:
            lab.stop()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    return code


def _interrupt(signum, frame) -> None:
    """SIGTERM stops the lab like Ctrl-C."""
    raise KeyboardInterrupt


__all__ = ["Lab", "LiveConfig", "serve"]
