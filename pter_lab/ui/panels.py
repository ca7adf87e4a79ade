"""The control panel of the browser lab (shared by every browser).

Folders: simulation (play, pause, step, reset, status), control law (law and translator
dropdowns; one slider per parameter the law declares in its ``params``, rebuilt when the law
changes), path (dropdown over the paths folder, upload, download), draw a path (click points
on the plane, undo, use, save), scenario (play a scenario as a scripted drag, back to the live
hand, record the live drag as a scenario file) and readouts.

GUI callbacks never touch the session: they build new objects (a law, a path, a session)
and hand them to the physics process as plain data (``runner.set_law``, ``runner.set_path``,
``runner.swap``). Bad input (an
invalid upload, a path outside the workspace, a failed save) becomes a notification to the
browser that caused it; the simulation keeps running.

Every value a browser sends is checked before use (:mod:`pter_lab.ui.guard`): slider values
go through the law's own parameter checks (a refused value puts the sliders back to the
running law's values), clicked points must be finite, typed names are cleaned. Every
user-provided string shown in a markdown element (path and file names, error messages) is
escaped with :func:`~pter_lab.ui.guard.md`: viser's markdown renders raw HTML.
"""

from __future__ import annotations

import math
import re
import shlex
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import viser
import yaml

from pter_lab.config import MAX_POINTS, parse_yaml
from pter_lab.control import LAWS, make_law
from pter_lab.control.translators import TRANSLATORS
from pter_lab.errors import InputError
from pter_lab.paths import path_from_dict, spline_through, workspace_problems
from pter_lab.ui import files
from pter_lab.ui.files import DEFAULT_PATH_NAME, DEFAULT_RECORDING_NAME
from pter_lab.ui.guard import PLAIN, clean_text, hand_target, is_clean, md, md_code
from pter_lab.ui.keys import Transport
from pter_lab.ui.plots import ACT_LABELS, Plots
from pter_lab.ui.realtime import recording_limit_s
from pter_lab.ui.scene import actuator_state, torque_words

if TYPE_CHECKING:
    from pter_lab.ui.app import Lab

LIVE_PANEL_WIDTH = 330
"""Width of the panel of readouts and charts, docked left (CSS px)."""
CONTROL_PANEL_WIDTH = 320
"""Width of the control panel, docked right (CSS px): the scene is what lies between."""
CURRENT_PATH = "(current path: not a file of the folder)"
"""Path dropdown entry for a path drawn but not saved, or given on the command line from elsewhere."""
SLIDER_LIMIT = 1e5
"""Parameters whose range reaches beyond ±this get a number box instead of a slider."""
MAX_NAME_CHARS = 80

LAB_DEFAULTS: dict[str, dict[str, float]] = {"predictive": {"plan_every": 2}}
"""Where the lab's defaults differ from a headless run's: ``predictive`` plans every 2 steps
(its every-step default costs ~1 ms of CPU per 1 ms step here, not real time; a spread plan
keeps the rate at about 0.96–1.09× the RMS path error on the guided drags)."""

LAB_NOTES = {"predictive": "In the lab it plans every 2 steps by default (real time at 1 kHz); a headless run "
                           "plans every step. Set *plan every* to 1 for the headless law."}  # fmt: skip


def lab_params(law: str, params: dict | None) -> dict | None:
    """``params`` over the lab's own defaults for ``law`` (None stays None without any)."""
    extra = LAB_DEFAULTS.get(law)
    if not extra:
        return params
    return {**extra, **(params or {})}
"""Longest path or recording name taken from a text box (characters)."""


def path_yaml(path: Any, comment: str | None = None) -> str:
    """The text of a path file for ``path`` (as :func:`pter_lab.paths.save_path` writes it)."""
    text = yaml.safe_dump(path.to_dict(), sort_keys=False, default_flow_style=None, allow_unicode=True)
    if comment:
        text = "".join(f"# {line}\n" for line in comment.splitlines()) + text
    return text


def same_geometry(a: Any, b: Any) -> bool:
    """Two paths of the same shape and numbers (their names aside)."""
    try:
        da, db = a.to_dict(), b.to_dict()
    except AttributeError:
        return False
    da.pop("name", None)
    db.pop("name", None)
    return da == db


def notify_error(client: viser.ClientHandle | None, title: str, body: str) -> None:
    """A red notification to ``client`` (plain text; cleaned and bounded: it may quote input)."""
    if client is None:
        return
    try:
        client.add_notification(clean_text(title, 80), clean_text(body, 600), color="red", with_close_button=True,
                                auto_close_seconds=15.0)
    except Exception:  # the client left
        pass


def notify_ok(client: viser.ClientHandle | None, title: str, body: str) -> None:
    if client is None:
        return
    try:
        client.add_notification(clean_text(title, 80), clean_text(body, 600), color="green", with_close_button=True,
                                auto_close_seconds=6.0)
    except Exception:
        pass


def _in_order(callback):
    """An ``async`` wrapper: viser runs async callbacks one after the other on its event loop
    (plain ones run in a thread pool, in any order)."""

    async def run(event) -> None:
        callback(event)

    return run


class Panel:
    """Builds the GUI on ``lab.server.gui`` and wires its callbacks."""

    def __init__(self, lab: Lab) -> None:
        self.lab = lab
        self.gui = gui = lab.server.gui
        self._lock = threading.RLock()
        self._quiet = threading.local()
        self._quiet_lock = threading.Lock()
        self._quiet_sets: dict[int, int] = {}
        """id of each handle with an ``_in_order`` callback → its quiet sets whose callback is to come."""
        self.draft: list[tuple[float, float]] = []
        self._draw_lock = threading.Lock()
        """One redraw of the draft at a time: viser runs click callbacks in a thread pool, and two
        redraws at once replaced each other's scene nodes mid-update (tracebacks, a stale count)."""
        self._drawn: tuple | None = None
        """(points, closed) the scene shows (a queued redraw of what is shown is skipped)."""
        self.param_handles: dict[str, Any] = {}
        self.flag_handles: dict[str, tuple[Any, float]] = {}
        """A flagged parameter's checkbox and flag value (force's speed −1, "the path file's
        speed"): its slider holds the scale from 0, so no value between the two can be sent."""
        self.pending_recording = None
        self.tuned: dict[str, dict[str, float]] = {}
        """Each law's last accepted parameters in this session (law switches keep them)."""
        self._upload_uid: dict[int, str] = {}
        self.hand_views: dict[int, Any] = {}
        self._rate_mark = (time.monotonic(), 0)
        self.page_fps: dict[int, tuple[float, float]] = {}
        """Per browser: (frames per second its page reported, when)."""
        self._scene_hz = 0.0
        """Per browser: the markdown saying who holds the hand."""
        session = lab.runner.snapshot.session
        self.tuned[session.law.name] = dict(session.law.p)

        # live readouts and charts: a panel of their own, docked left
        self.live_panel = gui.add_panel()
        with self.live_panel.add_tab("Live", viser.Icon.CHART_LINE):
            self.status = gui.add_markdown("")
            self.passivity = gui.add_markdown("")
            self.plots = Plots(gui)
        self.live_panel.dock_left()
        self.live_panel.set_width(LIVE_PANEL_WIDTH)
        main = gui.main_panel
        main.dock_right()
        main.set_width(CONTROL_PANEL_WIDTH)

        with gui.add_folder("Simulation"):
            self.transport = Transport(gui, lab.runner)  # play/pause toggle, step, reset; keys space . r

        with gui.add_folder("Control law"):
            self.law = gui.add_dropdown("Law", tuple(LAWS), initial_value=session.law.name)
            self.btn_defaults = gui.add_button("Defaults", icon=viser.Icon.ARROW_BACK_UP,
                                               hint="this law's default parameters (the tuning of every law is kept "
                                                    "for the session until then)")  # fmt: skip
            tr = getattr(session.law.translator, "name", None) or "cone"
            self.translator = gui.add_dropdown("Translator", tuple(TRANSLATORS), initial_value=tr,
                                               disabled=not type(session.law).uses_translator)  # fmt: skip
            self._translator = tr
            """The translator the dropdown last showed by the lab's choice (a refused value goes back to it)."""
            self.law_doc = gui.add_markdown("")
            self.params_folder = gui.add_folder("Parameters")
            with self.params_folder:  # above the sliders (rebuilt below it as the law changes)
                self.params_running = gui.add_markdown("")
                """The running law's parameters, as the physics has them (:func:`running_words`)."""
        # law changes run in order on viser's event loop (async), so the last slider value wins
        self._on_update_in_order(self.law, self._on_law)
        self._on_update_in_order(self.translator, self._on_translator)
        self.btn_defaults.on_click(_in_order(self._on_defaults))

        with gui.add_folder("Path"):
            self.path = gui.add_dropdown("Path file", self._path_options(), initial_value=self._path_initial())
            self.path_info = gui.add_markdown("")
            self.btn_refresh = gui.add_button("Refresh list")
            self.btn_download = gui.add_button("Download path", icon=viser.Icon.DOWNLOAD)
            self.upload = gui.add_upload_button("Upload path", icon=viser.Icon.UPLOAD, mime_type=".yaml,.yml")
        self.path.on_update(self._on_path)
        self.btn_refresh.on_click(lambda e: self.refresh_lists())
        self.btn_download.on_click(self._on_download)
        self.upload.on_upload(self._on_upload)
        from viser import _messages

        # remember each browser's last upload id: a refused upload's "uploaded successfully"
        # notice (shown by viser's page) is then removed, so only the refusal shows
        lab.server.gui._websock_interface.register_handler(_messages.FileTransferStartUpload, self._note_upload)

        with gui.add_folder("Draw a path", expand_by_default=True):
            self.draw_mode = gui.add_checkbox("Draw mode", False, hint="click points on the plane")
            self.draw_closed = gui.add_checkbox("Closed loop", False)
            self.draw_name = gui.add_text("Path name", DEFAULT_PATH_NAME)
            self.draw_info = gui.add_markdown("Tick *Draw mode*, then click points on the plane.")
            self.btn_undo = gui.add_button("Undo point")
            self.btn_clear = gui.add_button("Clear points")
            self.btn_use = gui.add_button("Use drawn path", hint="follow it now, without saving")
            self.btn_save = gui.add_button("Save drawn path", icon=viser.Icon.DEVICE_FLOPPY)
        self.btn_undo.on_click(self._on_undo)
        self.btn_clear.on_click(self._on_clear)
        self.btn_use.on_click(self._on_use)
        self.btn_save.on_click(self._on_save)
        self.draw_closed.on_update(lambda e: self._redraw_draft())

        with gui.add_folder("Scenario"):
            self.scenario = gui.add_dropdown("Scenario", self._scenario_options() or ("(none)",))
            self.btn_scenario = gui.add_button("Play scenario", icon=viser.Icon.PLAYER_PLAY)
            self.btn_live = gui.add_button("Back to live hand")
            self.rec_name = gui.add_text("Recording name", DEFAULT_RECORDING_NAME)
            self.btn_rec = gui.add_button("Start recording", icon=viser.Icon.PLAYER_RECORD)
            self.btn_rec_stop = gui.add_button("Stop and save recording", icon=viser.Icon.DEVICE_FLOPPY)
            self.btn_rec_retry = gui.add_button("Retry saving recording", visible=False)
            self.rec_info = gui.add_markdown("")
        self.btn_scenario.on_click(self._on_play_scenario)
        self.btn_live.on_click(self._on_live)
        self.btn_rec.on_click(self._on_record)
        self.btn_rec_stop.on_click(self._on_record_stop)
        self.btn_rec_retry.on_click(self._on_record_retry)

        self.sync_from_session(session)

    # -- helpers --------------------------------------------------------------------------------------
    def _is_quiet(self, event=None) -> bool:
        """Whether a callback comes from a value the server set quietly: a plain callback runs
        within the setter (this thread's flag); an ``_in_order`` one runs later on viser's event
        loop, so each quiet set of its handle is counted and its event (no client) takes one."""
        if getattr(self._quiet, "on", False):
            return True
        if event is None or event.client is not None:
            return False
        key = id(event.target)
        with self._quiet_lock:
            n = self._quiet_sets.get(key, 0)
            if n:
                self._quiet_sets[key] = n - 1
            return n > 0

    def _set_quietly(self, handle, value) -> None:
        """Set ``handle``'s value without its callback reacting (as a page's change would)."""
        key, stamp = id(handle), handle.update_timestamp
        later = key in self._quiet_sets  # its callback runs on the event loop, after this set
        if later:
            with self._quiet_lock:  # before the set: the loop may run the callback at once
                self._quiet_sets[key] += 1
        self._quiet.on = True
        try:
            handle.value = value
        finally:
            self._quiet.on = False
            if later and handle.update_timestamp == stamp:  # the value did not change: no callback
                with self._quiet_lock:
                    self._quiet_sets[key] -= 1

    def _on_update_in_order(self, handle, callback) -> None:
        """``handle.on_update(_in_order(callback))``, its quiet sets counted (:meth:`_is_quiet`)."""
        self._quiet_sets[id(handle)] = 0
        handle.on_update(_in_order(callback))

    def _session(self):
        return self.lab.runner.snapshot.session

    # -- law and parameters ----------------------------------------------------------------------------
    def sync_from_session(self, session) -> None:
        """Make the panel show ``session``'s law, translator, parameters and path."""
        with self._lock:
            law = session.law
            self._set_quietly(self.law, law.name)
            cls = type(law)
            if law.translator is not None:
                self._set_quietly(self.translator, law.translator.name)
                self._translator = law.translator.name
            self.translator.disabled = not cls.uses_translator
            self.tuned[law.name] = dict(law.p)
            self._build_params(cls, law.p)
            self.show_path_info(session.path)
            name = self.lab.file_name_of(session.path)
            if session.path is not None and name is None:
                name = CURRENT_PATH
            if name is not None:
                self.refresh_lists(select=name)

    def _build_params(self, cls, values: dict[str, float]) -> None:
        for h in [*self.param_handles.values(), *(box for box, _ in self.flag_handles.values())]:
            h.remove()
        self.param_handles, self.flag_handles = {}, {}
        doc = cls.doc or ""
        if not cls.params:
            doc += "\n\n*(no parameters)*"
        if cls.name in LAB_NOTES:
            doc += "\n\n*" + LAB_NOTES[cls.name] + "*"
        self.law_doc.content = doc
        device = self._session().device
        with self.params_folder:
            for q in cls.params:
                v = float(values.get(q.name, q.default))
                label = param_label(cls.name, q.name, q.unit)
                hint = q.doc
                lo, hi = float(q.minimum), param_maximum(cls.name, q.name, float(q.maximum), device)
                if q.flag:  # a checkbox for the flag, the slider for the scale from 0
                    box = self.gui.add_checkbox(f"{param_label(cls.name, q.name, None)}: {q.flag}", v == lo,
                                                hint=f"{q.name} = {lo:g}: {q.flag}")  # fmt: skip
                    self._on_update_in_order(box, self._on_param)
                    self.flag_handles[q.name] = (box, lo)
                    lo = 0.0
                if abs(lo) > SLIDER_LIMIT or abs(hi) > SLIDER_LIMIT:
                    h = self.gui.add_number(label, v, min=lo, max=hi, step=q.step, hint=hint)
                else:
                    h = self.gui.add_slider(label, lo, hi, float(q.step), min(max(v, lo), hi), hint=hint)
                self._on_update_in_order(h, self._on_param)
                self.param_handles[q.name] = h
        self._show_flags()

    def _current_params(self) -> dict[str, Any]:
        """The parameter boxes' values as the browser set them (checked by the law's ``validate``)."""
        out: dict[str, Any] = {}
        for name, h in self.param_handles.items():
            v = h.value
            out[name] = v if isinstance(v, (int, float)) and not isinstance(v, bool) else clean_text(repr(v), 40)
        for name, (box, flag) in self.flag_handles.items():
            if box.value is True:
                out[name] = flag
        return out

    def _show_flags(self) -> None:
        """A flagged parameter's slider is off while its flag is on (the slider is not used)."""
        for name, (box, _) in self.flag_handles.items():
            self.param_handles[name].disabled = box.value is True

    def _restore_params(self) -> None:
        """Put the parameter boxes back to the running law's values (after a refused value)."""
        p = self._session().law.p
        for name, h in self.param_handles.items():
            if name in p:
                flag = self.flag_handles.get(name)
                if flag is not None:
                    self._set_quietly(flag[0], p[name] == flag[1])
                if flag is None or p[name] != flag[1]:
                    self._set_quietly(h, float(p[name]))
        self._show_flags()

    def _apply_law(self, client, name: str, params: dict[str, float] | None, before=None) -> bool:
        """Build law ``name`` with ``params`` (None: defaults) and hand it to the physics; on
        success its parameters are kept in :attr:`tuned` for the session. ``before(law)`` runs
        once the law is built, before the physics gets it (the sliders are rebuilt first)."""
        session = self._session()
        translator = self.translator.value
        try:
            law = make_law(name, session.device, session.path, lab_params(name, params), translator, session.dt,
                           source="browser")  # fmt: skip
        except InputError as err:
            notify_error(client, "Law not changed", str(err))
            return False
        except Exception as err:  # a law that cannot be built for this path/device
            notify_error(client, "Law not changed", f"{type(err).__name__}: {err}")
            return False

        self.tuned[name] = dict(law.p)
        if before is not None:
            before(law)
        self._recording_cut(f"the law changed (now {name})")
        self.lab.runner.set_law(law, translator)  # the physics process builds the same law from plain data
        return True

    def _recording_cut(self, why: str) -> None:
        """Tell every browser that the recording running ends here (the physics ends it: a
        recording replays under one law, with one translator and its parameters, on one path)."""
        if self.lab.runner.snapshot.recording:
            self.lab.notify_all("Recording interrupted", f"{why}: a recording replays under one law and path, so "
                                "the drag recorded so far is kept as it ran. Press Stop and save recording to save "
                                "it, then Start recording to record under the new settings.", "yellow")  # fmt: skip

    def _on_law(self, event) -> None:
        if self._is_quiet(event):
            return
        name = self.law.value
        if name not in LAWS:  # a dropdown offers only the laws; a client could send anything
            notify_error(event.client, "Law not changed", f"no law {clean_text(str(name), 60)!r}")
            self._set_quietly(self.law, self._session().law.name)
            return
        with self._lock:
            kept = self.tuned.get(name)
            cls = LAWS[name]

            def sliders(law) -> None:
                self.translator.disabled = not cls.uses_translator
                self._build_params(cls, law.p)

            if not self._apply_law(event.client, name, dict(kept) if kept else None, sliders):
                self._set_quietly(self.law, self._session().law.name)

    def _on_defaults(self, event) -> None:
        name = self.law.value
        with self._lock:
            self._apply_law(event.client, name, None, lambda law: self._build_params(LAWS[name], law.p))

    def _on_translator(self, event) -> None:
        if self._is_quiet(event):
            return
        name = self.translator.value
        with self._lock:
            if name not in TRANSLATORS:  # a dropdown offers only the translators; a client could send anything
                notify_error(event.client, "Translator not changed", f"no translator {clean_text(str(name), 60)!r}")
                self._set_quietly(self.translator, self._translator)
            elif self._apply_law(event.client, self.law.value, self._current_params()):
                self._translator = name
            else:
                self._set_quietly(self.translator, self._translator)

    def _on_param(self, event) -> None:
        if self._is_quiet(event):
            return
        with self._lock:
            outside = self._outside_slider()
            if outside:
                notify_error(event.client, "Law not changed", outside)
                self._restore_params()
            elif not self._apply_law(event.client, self.law.value, self._current_params()):
                self._restore_params()
            else:
                self._show_flags()

    def _outside_slider(self) -> str:
        """Words for a parameter value beyond its slider's range ("" when all are inside): the
        guard refuses such a value first (:mod:`pter_lab.ui.guard`); kept for values set by the
        lab's own calls (manual capacities stop at c_max)."""
        for name, h in self.param_handles.items():
            v, lo, hi = h.value, getattr(h, "min", None), getattr(h, "max", None)
            if isinstance(v, (int, float)) and not isinstance(v, bool) and lo is not None and hi is not None:
                if not lo <= v <= hi:
                    return f"browser: {name}: found {v!r}, expected a value from {lo:g} to {hi:g}"
        return ""

    # -- paths -------------------------------------------------------------------------------------------
    def _path_options(self) -> tuple[str, ...]:
        names = files.list_yaml(self.lab.paths_dir)
        path = self._session().path
        current = self.lab.file_name_of(path)
        if current is not None and current not in names:
            names.append(current)
        if path is not None and current is None:
            names.append(CURRENT_PATH)
        return tuple(names) or ("(no path files)",)

    def _path_initial(self) -> str:
        path = self._session().path
        name = self.lab.file_name_of(path)
        if path is not None and name is None:
            return CURRENT_PATH
        opts = self._path_options()
        return name if name in opts else opts[0]

    def refresh_lists(self, select: str | None = None) -> None:
        """Re-read the paths and scenario folders into the dropdowns."""
        with self._lock:
            opts = self._path_options()
            if select is not None and select not in opts:
                opts = (*opts, select)
            cur = select if select is not None else self.path.value
            self._quiet.on = True
            try:
                self.path.options = opts
                if cur in opts:
                    self.path.value = cur
            finally:
                self._quiet.on = False
            sopts = self._scenario_options() or ("(none)",)
            scur = self.scenario.value
            self.scenario.options = sopts
            if scur in sopts:
                self._set_quietly(self.scenario, scur)

    def show_path_info(self, path) -> None:
        if path is None:
            self.path_info.content = "*no path*"
            return
        kind = getattr(path, "kind", "?")
        closed = ", closed" if path.closed else ""
        self.path_info.content = f"**{md(path.name)}** — {md(kind)}{closed}, {path.length:.3f} m"

    def _check_workspace(self, path) -> str | None:
        problems = workspace_problems(path, self._session().device)
        if not problems:
            return None
        return "; ".join(p.describe() for p in problems[:3])

    def set_path(self, path, file: Path | None) -> None:
        """Make ``path`` the session's path (and remember its file)."""
        self.lab.register_path(path, file)
        self._recording_cut("the path changed")
        self.lab.runner.set_path(path)  # the view loop redraws it when it is in
        self.show_path_info(path)
        name = self.lab.file_name_of(path)
        self.refresh_lists(select=name if name is not None else CURRENT_PATH)

    def _on_path(self, event) -> None:
        if self._is_quiet():
            return
        name = self.path.value
        if name == CURRENT_PATH:
            return  # the path being followed: nothing to load
        try:
            file = files.resolve_in(self.lab.paths_dir, name)
            from pter_lab.paths import load_path

            path = load_path(file)
            problem = self._check_workspace(path)
            if problem:
                raise InputError(name, "", "a path partly outside the workspace", f"a reachable path ({problem})")
        except InputError as err:
            notify_error(event.client, "Path not loaded", str(err))
            current = self.lab.file_name_of(self._session().path)
            if current is not None and current in self.path.options:
                self._set_quietly(self.path, current)
            return
        self.set_path(path, file)

    def _on_download(self, event) -> None:
        path = self._session().path
        if path is None:
            notify_error(event.client, "Nothing to download", "the session has no path")
            return
        stem = files.sanitize_name(self.lab.file_name_of(path) or path.name, "path")
        if event.client is not None:
            event.client.send_file_download(f"{stem}.yaml", path_yaml(path).encode("utf-8"), save_immediately=True)

    def _note_upload(self, client_id, message) -> None:
        uid = getattr(message, "transfer_uuid", None)
        if isinstance(uid, str) and len(uid) <= 100 and is_clean(uid):
            with self._lock:
                self._upload_uid[client_id] = uid
                while len(self._upload_uid) > 64:
                    self._upload_uid.pop(next(iter(self._upload_uid)))

    def _drop_upload_notice(self, client) -> None:
        """Remove viser's own "File uploaded successfully." notice of ``client``'s last upload."""
        if client is None:
            return
        with self._lock:
            uid = self._upload_uid.pop(client.client_id, None)
        if uid is None:
            return
        from viser import _messages

        try:
            client._websock_connection.queue_message(_messages.RemoveNotificationMessage("upload-" + uid))
        except Exception:
            pass

    def _on_upload(self, event) -> None:
        up = event.target.value
        client = event.client
        name = clean_text(up.name or "upload.yaml", MAX_NAME_CHARS)
        try:
            if not is_clean(up.name or ""):
                raise InputError(f"upload {name}", "", "a file name that is not plain text",
                                 f"a plain file name ({PLAIN})")  # fmt: skip
            if len(up.content) > files.MAX_UPLOAD_BYTES:
                raise InputError(f"upload {name}", "", f"{len(up.content)} bytes",
                                 f"a path file of at most {files.MAX_UPLOAD_BYTES // 1024} KB")  # fmt: skip
            try:
                text = up.content.decode("utf-8")
            except UnicodeDecodeError:
                raise InputError(f"upload {name}", "", "bytes that are not UTF-8 text", "a UTF-8 YAML file") from None
            data = parse_yaml(text, f"upload {name}")
            path = path_from_dict(data, f"upload {name}")
            if not is_clean(path.name):
                raise InputError(f"upload {name}", "name", clean_text(repr(path.name), 60),
                                 "a name of valid UTF-8 text without control characters")  # fmt: skip
            problem = self._check_workspace(path)
            if problem:
                raise InputError(f"upload {name}", "", "a path partly outside the workspace",
                                 f"a reachable path ({problem})")  # fmt: skip
        except InputError as err:
            self._drop_upload_notice(client)
            notify_error(client, "Upload rejected", str(err))
            return
        except Exception as err:  # never let a strange file take the callback down silently
            self._drop_upload_notice(client)
            notify_error(client, "Upload rejected", f"upload {name}: {type(err).__name__}: {err}")
            return
        try:
            file = files.write_new(self.lab.paths_dir, files.sanitize_name(name, "uploaded_path"),
                                   path_yaml(path, f"uploaded as {name}"))  # fmt: skip
        except OSError as err:
            notify_error(client, "Upload not saved", f"{self.lab.paths_dir}: {err}; the path is used but not saved")
            self.set_path(path, None)
            return
        self.set_path(path, file)
        notify_ok(client, "Path uploaded", f"saved as {file.name} and now followed")

    # -- drawing -------------------------------------------------------------------------------------------
    def on_scene_click(self, event) -> None:
        """``scene.on_click``: in draw mode, add the clicked point of the plane."""
        if not self.draw_mode.value:
            return
        from pter_lab.ui.draw import ray_to_plane

        try:
            xy = ray_to_plane(event.ray_origin, event.ray_direction)
            if xy is None:
                return
            xy = hand_target(xy, field="clicked point")
        except (InputError, TypeError, ValueError, IndexError, OverflowError) as err:
            notify_error(event.client, "Point not added", str(err))
            return
        problem = self._session().device.reach_problem(*xy)
        if problem is not None:
            notify_error(event.client, "Point not added", f"({xy[0]:.3f}, {xy[1]:.3f}) m is out of reach: {problem}")
            return
        with self._lock:
            full = len(self.draft) >= MAX_POINTS
            if not full:
                self.draft.append(xy)
        if full:  # the path file could not hold more (and every click redraws the draft)
            notify_error(event.client, "Point not added", f"a drawn path has at most {MAX_POINTS} points")
            return
        self._redraw_draft()

    def _draft_path(self, name: str | None = None, pts: list[tuple[float, float]] | None = None):
        """The spline through the draft's points (or ``pts``)."""
        if pts is None:
            with self._lock:
                pts = list(self.draft)
        name = name or self._typed_name(self.draw_name, DEFAULT_PATH_NAME)
        return spline_through(pts, bool(self.draw_closed.value), name, source="drawn path")

    @staticmethod
    def _typed_name(handle, default: str) -> str:
        """A name typed in a text box, cleaned (no surrogates or control characters) and bounded."""
        v = handle.value
        return clean_text(v if isinstance(v, str) else "", MAX_NAME_CHARS).strip() or default

    def _redraw_draft(self) -> None:
        """Show the draft as it is now (the last of several redraws shows every point)."""
        with self._draw_lock:
            with self._lock:
                pts = list(self.draft)
            closed = bool(self.draw_closed.value)
            if self._drawn == (pts, closed):
                return
            curve = None
            if len(pts) >= 2:
                try:
                    curve = self._draft_path(pts=pts).sample(200)
                except InputError:
                    curve = np.asarray(pts)
            self.lab.scene.set_draft(pts, curve)
            self._drawn = (pts, closed)
            n = len(pts)
            self.draw_info.content = f"{n} point{'s' if n != 1 else ''}" + ("" if n >= 2 else " (at least 2 needed)")

    def _on_undo(self, event) -> None:
        with self._lock:
            if self.draft:
                self.draft.pop()
        self._redraw_draft()

    def _on_clear(self, event) -> None:
        with self._lock:
            self.draft.clear()
        self._redraw_draft()

    def _build_drawn(self, client):
        try:
            path = self._draft_path()
        except InputError as err:
            if err.field == "name":  # the name rules are checked first: the points may well make a path
                notify_error(client, "Path name refused", f"{self.draw_name.label}: found {err.found}, expected "
                             f"{err.expected}. Type another name; the points are kept.")  # fmt: skip
            else:
                notify_error(client, "No path yet", str(err))
            return None
        problem = self._check_workspace(path)
        if problem:
            notify_error(client, "Path leaves the workspace", f"{problem}. Move or add points; nothing was lost.")
            return None
        return path

    def _on_use(self, event) -> None:
        path = self._build_drawn(event.client)
        if path is not None:
            self.set_path(path, None)

    def _on_save(self, event) -> None:
        path = self._build_drawn(event.client)
        if path is None:
            return
        raw = self._typed_name(self.draw_name, DEFAULT_PATH_NAME)
        stem = files.sanitize_name(raw, "drawn_path")
        try:
            file = files.write_new(self.lab.paths_dir, stem, path_yaml(path, "drawn in the pter-lab browser lab"))
        except OSError as err:
            notify_error(event.client, "Path not saved", f"{self.lab.paths_dir}: {err}. The points are kept.")
            return
        try:
            from pter_lab.paths import load_path

            path = load_path(file)
        except InputError as err:  # should not happen: we wrote it
            notify_error(event.client, "Saved file does not read back", str(err))
            return
        current = self._session().path
        if current is not None and self.lab.file_of(current) is None and same_geometry(current, path):
            # the drawn path being followed, saved: its file now; no path change (a recording goes on)
            self.lab.register_path(current, file)
            self.refresh_lists(select=file.name)
        else:
            self.set_path(path, file)
        with self._lock:
            self.draft.clear()
        self._redraw_draft()
        self.draw_mode.value = False
        renamed = "" if file.stem == stem else f" ({stem}.yaml was taken)"
        notify_ok(event.client, "Path saved", f"{file.name}{renamed}")

    # -- scenarios and recording ------------------------------------------------------------------------------
    def _scenario_options(self) -> tuple[str, ...]:
        out = []
        for label, folder in self.lab.scenario_folders():
            out.extend(f"{label}/{n}" for n in files.list_yaml(folder))
        return tuple(out)

    def _scenario_file(self, option: str) -> Path:
        label, _, name = option.partition("/")
        for lab_label, folder in self.lab.scenario_folders():
            if lab_label == label:
                return files.resolve_in(folder, name)
        raise InputError("browser", "scenario", repr(option), "a scenario of the list")

    def _on_play_scenario(self, event) -> None:
        try:
            file = self._scenario_file(self.scenario.value)
            self.lab.play_scenario(file)
        except InputError as err:
            notify_error(event.client, "Scenario not started", str(err))
            return
        notify_ok(event.client, "Scenario playing", f"{file.name}: the hand follows its script")

    def _on_live(self, event) -> None:
        try:
            self.lab.back_to_live(self.law.value, self._current_params(), self.translator.value)
        except InputError as err:
            notify_error(event.client, "Could not go back to live", str(err))

    def _on_record(self, event) -> None:
        snap = self.lab.runner.snapshot
        if snap.recording_full:
            notify_error(event.client, "Recording at its limit", "the last recording stopped at its limit: press "
                         "Stop and save recording to save it, then start a new one")  # fmt: skip
            return
        if snap.recording or snap.recording_interrupted:
            notify_error(event.client, "Already recording", "stop and save the current recording first")
            return
        if self.pending_recording is not None:  # a second recording would take its place: one is kept at a time
            notify_error(event.client, "Last recording not saved yet", "the last recording could not be saved and "
                         "is kept: fix the problem and press Retry saving recording first")  # fmt: skip
            return
        self.lab.runner.start_recording()
        limit = recording_limit_s(snap.session.dt) / 60
        self.rec_info.content = f"**● recording** the hand target at 50 Hz (it stops by itself after {limit:.1f} min)…"

    def _on_record_stop(self, event) -> None:
        try:
            rec = self.lab.runner.stop_recording()
        except Exception as err:  # the physics did not answer in time, or restarted meanwhile
            notify_error(event.client, "Recording not stopped", f"{type(err).__name__}: {err}")
            return
        if rec is None:
            notify_error(event.client, "Not recording", "press Start recording first")
            return
        self.pending_recording = rec
        self._save_recording(event.client)

    def _on_record_retry(self, event) -> None:
        if self.pending_recording is None:
            self.btn_rec_retry.visible = False
            return
        self._save_recording(event.client)

    def _save_recording(self, client) -> None:
        rec = self.pending_recording
        if rec.too_short:  # it can never be saved: kept, it would block recording
            self.pending_recording = None
            self.btn_rec_retry.visible = False
            n = len(rec.samples)
            held = f"{n} sample{'s' if n != 1 else ''}"
            self.rec_info.content = f"nothing saved: the recording held {held}"
            notify_error(client, "Recording too short to save", f"it held {held} of the "
                         f"hand target (a replay needs at least 2, 20 ms at 50 Hz: was the simulation paused?); "
                         "it is discarded, and a new recording can start")  # fmt: skip
            return
        name = self._typed_name(self.rec_name, DEFAULT_RECORDING_NAME)
        try:
            file = self.lab.save_recording(rec, name)
        except (InputError, OSError) as err:
            self.btn_rec_retry.visible = True
            self.rec_info.content = "**recording kept, not saved** — fix the problem and retry"
            notify_error(client, "Recording not saved", f"{err}. The recording is kept: press Retry saving "
                         "recording.")  # fmt: skip
            return
        self.pending_recording = None
        self.btn_rec_retry.visible = False
        rel = file.name if file.parent.name == "" else f"{file.parent.name}/{file.name}"
        command = md_code(f"pter-lab run {shlex.quote(str(file))}", 400)  # (a code span: copied as it is)
        self.rec_info.content = f"saved **{md(rel)}** ({rec.end_t:.1f} s) — replay: {command}"
        self.refresh_lists()
        notify_ok(client, "Recording saved", f"{rel}: replay it with pter-lab run")

    # -- readouts -------------------------------------------------------------------------------------------
    def update_status(self, snap, *, holder: int | None, mode: str, view: str = "") -> None:
        """The status block: always :data:`STATUS_LINES` lines (the charts below it do not
        jump when the law changes); ``view`` is the scene's health (frames sent, browser fps)."""
        self.transport.sync(snap.paused)
        if not view:
            view = self._scene_rate()
        lines = status_lines(snap, holder=holder, mode=mode, errors=self.lab.runner.errors, view=view)
        text = "  \n".join(lines)
        if text != self.status.content:
            self.status.content = text
        led = snap.ledger
        if led.violations:
            text = (f"### ⚠️ PASSIVITY VIOLATED\n**{led.violations} steps** in which a passive actuator did positive "
                    f"work (max actuator power {led.max_actuator_power:.2e} W). This is a bug.")  # fmt: skip
        else:
            mp = led.max_actuator_power if led.steps else 0.0
            text = f"**passivity monitor** ✓ 0 violations (max actuator power {mp:.1e} W ≤ 0)"
            if not snap.session.law.passive:  # the monitor watches the brakes and clutches only
                text += f" — of the brakes and clutches; **active law**: its motors did {led.motor_work:+.3f} J"
        if text != self.passivity.content:
            self.passivity.content = text
        running = running_words(snap.session.law)
        if running != self.params_running.content:
            self.params_running.content = running
        self.update_hand_views(holder, scripted=drives_hand(snap.session))

    def _scene_rate(self) -> str:
        """Scene updates the server sent per second over the last ~2 s, the cap it keeps to,
        and the frame rate the slowest page reports (:data:`PAGE_FPS_JS`)."""
        now = time.monotonic()
        frames = self.lab.view_frames + getattr(self.lab.replay, "frames", 0)
        t0, f0 = self._rate_mark
        if now - t0 >= 2.0:
            self._scene_hz = (frames - f0) / (now - t0)
            self._rate_mark = (now, frames)
        n = len(self.hand_views)
        fps = self.slowest_page_fps()
        page = "page draws — fps" if fps is None else f"page draws {fps:.0f} fps"
        return (f"scene {self._scene_hz:3.0f}/s sent (cap {self.lab.view_cap_hz():.0f}) · {page} · "
                f"{n} browser{'s' if n != 1 else ''}")

    # -- each page's frame rate, measured in the page ------------------------------------------------------
    def _on_page_fps(self, client_id: int, value) -> None:
        m = PAGE_FPS_RE.fullmatch(value if isinstance(value, str) else "")
        if m is None:
            return
        fps = float(m.group(1))
        if 0.0 <= fps <= 1000.0:
            with self._lock:
                self.page_fps[client_id] = (fps, time.monotonic())

    def slowest_page_fps(self) -> float | None:
        """The lowest frame rate a connected page reported in the last :data:`PAGE_FPS_FRESH_S`
        seconds (None when none did)."""
        now = time.monotonic()
        with self._lock:
            fresh = [f for cid, (f, t) in self.page_fps.items()
                     if now - t <= PAGE_FPS_FRESH_S and cid in self.hand_views]  # fmt: skip
        return min(fresh) if fresh else None

    # -- who holds the hand (one view per browser) ---------------------------------------------------------
    def add_client(self, client: viser.ClientHandle) -> None:
        """Give ``client`` its own line saying who holds the hand, and a *Take the hand* button."""
        cid = client.client_id
        with client.gui.add_folder("Hand", order=-100):
            view = client.gui.add_markdown(hand_text(cid, self.lab.hand.holder,
                                                     scripted=drives_hand(self.lab.runner.snapshot.session)))
            btn = client.gui.add_button("Take the hand", icon=viser.Icon.HAND_GRAB,
                                        hint="hold the handle where it is now (stops another browser's drag)")
            fps = client.gui.add_text("This page", "page fps —", disabled=True,
                                      hint="frames per second this page draws (requestAnimationFrame, measured in "
                                           "the page every 2 s); the scene is sent no faster than the slowest page")
        fps.on_update(lambda e, cid=cid: self._on_page_fps(cid, e.target.value))
        try:
            from viser import _messages

            client._websock_connection.queue_message(_messages.RunJavascriptMessage(source=PAGE_FPS_JS))
        except Exception:  # viser changed: no page frame rate, the rest works
            pass

        @btn.on_click
        async def _(event) -> None:
            take = getattr(self.lab.hand, "take", None)
            if take is None:
                return
            snap = self.lab.runner.snapshot
            take(cid, snap.session.device.handle(*snap.frame.state.theta))
            self.update_hand_views(self.lab.hand.holder)

        with self._lock:
            self.hand_views[cid] = view

    def remove_client(self, client_id: int) -> None:
        with self._lock:
            self.hand_views.pop(client_id, None)
            self.page_fps.pop(client_id, None)

    def update_hand_views(self, holder: int | None, scripted: bool = False) -> None:
        with self._lock:
            views = list(self.hand_views.items())
        for cid, view in views:
            text = hand_text(cid, holder, scripted=scripted)
            if text != view.content:
                try:
                    view.content = text
                except Exception:  # the client left
                    pass


SENTINELS = {
    (None, "estimator"): "0 = filter, 1 = Kalman",
    (None, "lag_compensation"): "0 = off, 1 = on",
}
"""Parameter values with a special meaning, said in the label: (law or None for any law,
parameter) → words."""
NOT_UNITS = ("choice", "switch")
WORDS = {"slip_deadband": "slip deadband", "nominal_follows_push": "nominal follows the push"}
"""Parameter names whose words are not just the name with spaces."""
MANUAL_ACTUATORS = ("brake1", "brake2", "clutch_direct", "clutch_inverting")
"""The ``manual`` law's parameters, in the order of the device's actuators."""


def running_words(law) -> str:
    """The running law's parameters in one line, each named as its slider is
    (:func:`param_label`): ``*running:* time constant (s) = 0.003 · …``. A box of viser 1.1.1's
    page can show a value its page never sent (docs/browser.md), so the panel says what the
    law runs at (the server's copy of it, which the physics builds the same law from)."""
    cls, p = type(law), law.p
    parts = [f"{param_label(cls.name, q.name, q.unit)} = {float(p[q.name]):.6g}" for q in cls.params if q.name in p]
    return "*running:* " + (" · ".join(parts) if parts else "no parameters")


def param_label(law: str, name: str, unit: str | None) -> str:
    """The label of a parameter slider: its name in words, the unit, a sentinel value's
    meaning (``estimator (0 = filter, 1 = Kalman)``)."""
    words = WORDS.get(name, name.replace("_", " "))
    if law == "manual" and name in MANUAL_ACTUATORS:
        words = name.replace("_", " ").replace("brake1", "brake 1").replace("brake2", "brake 2") + " capacity"
    note = SENTINELS.get((law, name)) or SENTINELS.get((None, name))
    extra = [u for u in (None if unit in NOT_UNITS else unit, note) if u]
    if not extra:
        return words
    # a unit does not break after its slash ("N·s/m"); the label may break before "("
    inside = "; ".join(extra).replace("/", "/\u2060")
    return f"{words} ({inside})"


def param_maximum(law: str, name: str, maximum: float, device) -> float:
    """The slider's top: the law's own maximum, but for ``manual`` the actuator's saturation
    c_max (a command above it gives the same capacity)."""
    if law == "manual" and name in MANUAL_ACTUATORS:
        cap = float(device.actuators[MANUAL_ACTUATORS.index(name)].max_torque)
        return min(maximum, cap) if cap > 0 else maximum
    return maximum


PAGE_FPS_JS = """
(() => {
  if (window.__pterPageFps) return;
  window.__pterPageFps = true;
  const setValue = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
  let n = 0, t0 = performance.now();
  function report(fps) {
    for (const el of document.querySelectorAll("input")) {
      if (el.value.startsWith("page fps")) {
        setValue.call(el, "page fps " + fps.toFixed(1));
        el.dispatchEvent(new Event("input", { bubbles: true }));
        return;
      }
    }
  }
  function tick(t) {
    n++;
    if (t - t0 >= 2000) { report((n * 1000) / (t - t0)); n = 0; t0 = t; }
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);
})();
"""
"""Runs in each page (viser's RunJavascriptMessage): counts the page's animation frames and
every 2 s writes the rate into the page's "This page" text box, which sends it to the server
like any edit of a GUI input."""
PAGE_FPS_RE = re.compile(r"page fps ([0-9]{1,4}(?:\.[0-9])?)")
PAGE_FPS_FRESH_S = 6.0
"""A page's frame rate older than this is not used (the page stopped reporting)."""

STATUS_LINES = 9
"""Lines of the status block, whatever the law, mode and state."""


def drives_hand(session) -> bool:
    """True when a script or a simulated user, not a browser, moves ``session``'s hand."""
    script = session.script
    return bool(script.targets or script.forces) or session.user is not None


def hand_text(client_id: int, holder: int | None, scripted: bool = False) -> str:
    """What browser ``client_id`` is told about the hand (``scripted``: a scenario drives it)."""
    if scripted:
        return "a **scenario's script drives the hand**: press *Back to live hand* to drag it yourself"
    if holder is None:
        return "the hand is **free**: drag the handle to take it"
    if holder == client_id:
        return "**you hold the hand**"
    return "**another browser holds the hand**: press *Take the hand* (or drag the handle) to take it back"


def status_lines(snap, *, holder: int | None, mode: str, errors=(), view: str = "") -> list[str]:
    """The status block, :data:`STATUS_LINES` lines: a line with nothing to say says so."""
    h = snap.health
    fr = snap.frame
    state = "finished" if snap.finished else ("paused" if snap.paused else "running")
    miss = 100.0 * h.missed_fraction
    law = snap.session.law
    tr = getattr(law.translator, "name", None)
    out = fr.out
    lines = [
        f"**{state}** · t = {snap.t:.3f} s · {md(mode)}",
        f"physics {h.rate_hz:4.0f} Hz of {h.target_hz:.0f} · missed {miss:.2f} % · lag {1e3 * h.lag_s:.1f} ms"
        f" · load {100 * h.busy_fraction:.0f} %",
        view or "scene: —",
        f"law **{law.name}**" + (f" ({tr} translator)" if tr else " (no translator)"),
    ]
    if out is not None and out.tau_desired is not None and fr.info is not None:
        lines.append(torque_words(out, fr.info, snap.session.device))  # reachable or not, and why, in words
    elif out is None:
        lines.append("τ desired: — (no step yet)")
    else:
        lines.append("τ desired: — (this law sets capacities, not a torque)")
    diag = law_diagnostics(out)
    if snap.recording_full:
        rec = "**recording stopped at its limit**: press *Stop and save recording*, then start a new one"
    elif snap.recording_interrupted:
        rec = ("**recording interrupted** (reset, new session, or the law or path changed): press *Stop and save "
               "recording*")
    else:
        rec = "**● recording** the live drag" if snap.recording else "not recording"
    lines.append(" · ".join(x for x in (diag, rec) if x))
    if fr.info is not None:
        info = fr.info
        specs = snap.session.device.actuators  # one word per actuator, as the scene shows it
        caps = " · ".join(f"{n} {c:.1f} {actuator_state(c, a.residual, s)}"
                          for n, c, s, a in zip(ACT_LABELS, info.capacity, info.stuck, specs, strict=True))  # fmt: skip
        lines.append(f"capacity N·m: {caps}")
    else:
        lines.append("capacity N·m: — (no step yet)")
    fmag = math.hypot(*fr.hand_force)
    err = fr.path_error
    who = "scripted" if mode.startswith("scenario") else ("free" if holder is None else "held")
    lines.append(f"hand {who} · |F| {fmag:.1f} N · path error " + (f"{1e3 * err:.1f} mm" if err == err else "—"))
    if errors:
        e = errors[-1]
        text = str(e) if type(e).__name__ == "PhysicsError" else f"{type(e).__name__}: {e}"
        lines.append(f"⚠️ {len(errors)} error(s) in the physics, last: {md(text, 200)}")
    else:
        lines.append("no errors in the physics")
    return lines


def law_diagnostics(out) -> str:
    """The status line of a law's diagnostics (``ControlOutput.extra``), or "" when it has none.

    - ``fit_residual`` (damping): ‖C(c) − C*‖ of the non-negative fit of the actuator dampers
      to the wanted joint damping (Frobenius, N·m·s/rad); 0 when C* is diagonally dominant.
    - ``region_found`` (geometric translator): whether the valid region of Charles' method
      existed; when not, the capacities are a fallback and the torque is not reached.
    """
    if out is None:
        return ""
    extra = out.extra
    parts = []
    r = extra.get("fit_residual")
    if r is not None:
        exact = " (exact)" if r == 0.0 else ""
        parts.append(f"damping fit residual ‖C(c) − C*‖ = {r:.3g} N·m·s/rad{exact}")
    found = extra.get("region_found")
    if found is not None:
        parts.append("geometric region found ✓" if found else "**no geometric region** (fallback capacities)")
    return " · ".join(parts)
