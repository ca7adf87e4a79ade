"""The browser boundary: what a browser sends is checked here before anything else sees it.

A browser (or anything that speaks its websocket protocol) can send any value: a gizmo
position of NaN, ±inf or 1e308, a slider value outside its range, a file name holding a lone
UTF-16 surrogate, a path name made of HTML, an upload of any announced size that never ends.
This module holds the checks every callback of the lab goes through:

- :func:`hand_target`: a gizmo position becomes a hand target only when both coordinates are
  finite and within :data:`MAX_TARGET_M` of the base; anything else is refused with a message.
- :func:`clean_text`: a string that may reach the page (file names, path names, messages)
  with lone surrogates and control characters replaced and its length bounded. msgpack cannot
  encode a lone surrogate: one such string in a message closes every browser's websocket.
- :func:`md`: a user-provided string escaped for viser's markdown, which renders raw HTML.
  Notifications, dropdown options and labels are plain text in viser 1.1.1 and need only
  :func:`clean_text`.
- :class:`UploadGuard`: sits in front of viser's upload handlers. viser 1.1.1 receives an
  upload as a start message announcing ``size_bytes`` and ``part_count``, then the parts
  (512 KB each from the browser), buffers every part and hands the whole file to
  ``on_upload`` only at the end. The guard refuses an upload whose announced size is above
  the limit at its start message (its parts are then dropped as they arrive, never
  buffered), drops a transfer whose parts add up to more than it announced, bounds the
  number of uploads in flight, and drops a transfer that has not completed within
  :data:`UPLOAD_TIMEOUT_S`. The browser that sent a refused or dropped upload is sent the
  acknowledgement viser's page waits for, and its "Uploading…" notice is removed: without
  them its upload button would stay disabled (the page thinks the upload is still running).
- :class:`MessageGuard`: sits in front of viser's handlers of GUI updates and scene clicks
  (values viser would choke on, or store and relay to every page before the lab's callbacks
  run), and reads each connection through :func:`read_message`: a frame viser cannot make a
  message of, or a camera message that is no camera (:func:`camera_problem`), is one server
  line and a note to its page, and the connection reads on.
"""

from __future__ import annotations

import html
import math
import re
import sys
import threading
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass

from pter_lab.errors import InputError

MAX_TARGET_M = 5.0
"""Largest |x| or |y| of a hand target from the browser (m). P-TER reaches 0.6 m; the hand
spring saturates at its ``max_force``, so a target farther away than this adds nothing but
the risk of overflow (400 N/m × 1e308 m is inf)."""
MAX_TEXT = 200
"""Longest user-provided string shown in the page (characters)."""
MAX_CAMERA_M = 1e6
"""Largest coordinate of a camera a page reports (m): the workspace is a metre across, and
within this bound differences and norms of camera points stay finite."""
FOV_RANGE = (math.radians(1.0), math.radians(179.0))
"""A page's vertical field of view (rad): viser's page keeps the one it starts with (~75°). One
of 1e-300 rad was taken, and the view fitted to it put the camera ~10³⁰⁰ m above the plane."""
MAX_IMAGE_PX = 1 << 16
"""Largest canvas side a page reports (pixels; browsers stop at 65 535)."""
_CLAMPED: set[str] = set()
"""uuids of inputs whose out-of-range numbers are put into range, not refused
(:func:`clamp_to_range`)."""


class _Quiet(str):
    """A refusal the sender's page is not told of (its input is only put back): viser 1.1.1's
    own page sends it, e.g. a disabled slider's number box, which stays editable."""


def clamp_to_range(handle) -> None:
    """Have the guard put a number of ``handle`` beyond its range at the nearer end, instead of
    refusing it: for an input where the end is what a user asks for (a replay time past the
    run is its end), and where viser's page sends every value typed in its number box."""
    _CLAMPED.add(handle._impl.uuid)


NOTICES_PER_WINDOW, NOTICE_WINDOW_S = 10, 10.0
"""A page is told of at most this many refused GUI updates every this many seconds (the rest
are put back without a note: a flood of them must not bury the page in notifications)."""
UPLOAD_TIMEOUT_S = 30.0
"""An upload not complete this long after its start message is dropped with its parts."""
MAX_UPLOADS_IN_FLIGHT = 4
"""Uploads buffered at once, all browsers together (each at most the size limit)."""

_SURROGATES_AND_CONTROLS = r"\ud800-\udfff\x00-\x08\x0b\x0c\x0e-\x1f\x7f"
# the invisible format characters that reorder or hide what text shows (bidirectional
# overrides and isolates, zero-width characters): shown text loses them too, so that a name
# cannot pose as another
_HIDDEN_FORMAT = r"\u061c\u200b-\u200f\u202a-\u202e\u2060-\u2064\u2066-\u2069\ufeff"
_NOT_PLAIN = re.compile(f"[{_SURROGATES_AND_CONTROLS}\r{_HIDDEN_FORMAT}]")  # (is_clean)
_LINE_BREAK = re.compile(r"\r\n?")
PLAIN = "valid UTF-8, no control character but tab, no invisible format character such as U+202E"
"""What :func:`is_clean` asks of a name, in words."""
_NOT_SHOWN = re.compile(f"[{_SURROGATES_AND_CONTROLS}{_HIDDEN_FORMAT}]")
_MD_SPECIAL = re.compile(r"([\\`*_{}\[\]()#+\-.!|~>])")
_AUTOLINK = re.compile(r"@|(?i:www)(?=\\\.)|(?i:https?)(?=:)")
"""Where GitHub markdown makes a link of plain text (an e-mail address, ``www.``, ``http://``;
escapes do not stop it, it reads the text they stand for): a word joiner after each breaks it."""


def hand_target(position: object, source: str = "browser", field: str = "hand gizmo") -> tuple[float, float]:
    """The (x, y) of a gizmo position, checked: two finite numbers within ±:data:`MAX_TARGET_M`.

    Raises:
        InputError: anything else (NaN, ±inf, 1e308, a short or non-numeric position).
    """
    try:
        x, y = float(position[0]), float(position[1])  # type: ignore[index]
    except (TypeError, ValueError, IndexError, OverflowError):
        raise InputError(source, field, clean_text(repr(position), 60), "a position of two numbers") from None
    for v in (x, y):
        if not math.isfinite(v) or abs(v) > MAX_TARGET_M:
            raise InputError(source, field, f"({x:.6g}, {y:.6g}) m",
                             f"finite coordinates within ±{MAX_TARGET_M:g} m of the base")  # fmt: skip
    return x, y


def clean_text(text: object, limit: int = MAX_TEXT) -> str:
    """``text`` made safe to send to a browser: a line break is ``\n`` (``\r\n`` and a lone
    ``\r`` too: markdown ends a line at each, so ``\r\r`` would end a code span), lone
    surrogates, other control characters (tab aside) and bidirectional or zero-width format
    characters become U+FFFD, and it is cut to ``limit`` characters (``…`` marks a cut)."""
    s = text if isinstance(text, str) else str(text)
    if len(s) > 4 * limit:  # bound the work before the regex
        s = s[: 4 * limit]
    s = _NOT_SHOWN.sub("\ufffd", _LINE_BREAK.sub("\n", s))  # (markdown ends a line at \r too)
    return s if len(s) <= limit else s[: limit - 1] + "…"


def is_clean(text: str) -> bool:
    """Whether ``text`` encodes as UTF-8 (no lone surrogates) and holds no control characters
    other than tab and ``\n`` (a ``\r`` neither) and no invisible format character (a file
    named ``square\u202elmay.txt.yaml`` shows as another name): what :func:`clean_text`
    gives is clean."""
    return _NOT_PLAIN.search(text) is None


def md(text: object, limit: int = MAX_TEXT) -> str:
    """A user-provided string for viser markdown: cleaned (:func:`clean_text`), HTML escaped
    (``<b>`` shows as ``<b>``, no element is made), markdown punctuation backslash-escaped and
    a word joiner put in every e-mail address and web address (:data:`_AUTOLINK`), so it reads
    literally and makes no link."""
    s = clean_text(text, limit).replace("\n", " ")
    s = html.escape(s, quote=True)
    return _AUTOLINK.sub("\\g<0>\u2060", _MD_SPECIAL.sub(r"\\\1", s))


def md_code(text: object, limit: int = MAX_TEXT) -> str:
    """A user-provided string (a file path, a command) for viser markdown as a code span: shown
    literally and copied as it is — no element, no link, no joiner (:func:`md`) — cleaned
    (:func:`clean_text`); a fence longer than any run of backticks in it."""
    s = clean_text(text, limit).replace("\n", " ")
    fence = "`" * (max(map(len, re.findall(r"`+", s)), default=0) + 1)
    pad = " " if s[:1] in ("`", " ") or s[-1:] in ("`", " ") else ""
    return f"{fence}{pad}{s}{pad}{fence}"


@dataclass
class _Transfer:
    client_id: int
    name: str
    announced: int
    started: float
    component: str
    received: int = 0


class UploadGuard:
    """Wraps viser's upload handlers so an upload is bounded before it is buffered.

    Args:
        server: the viser server (its ``gui`` receives the uploads).
        max_bytes: largest upload accepted (bytes).
        on_reject: ``(client_id, message)`` called when an upload is refused or dropped.
        timeout: seconds an upload may take from its start message to its last part.
        max_in_flight: uploads buffered at once, all browsers together.
    """

    def __init__(
        self,
        server,
        max_bytes: int,
        on_reject: Callable[[int, str], None] | None = None,
        *,
        timeout: float = UPLOAD_TIMEOUT_S,
        max_in_flight: int = MAX_UPLOADS_IN_FLIGHT,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        from viser import _messages

        self.max_bytes = int(max_bytes)
        self.timeout = float(timeout)
        self.max_in_flight = int(max_in_flight)
        self._clock = clock
        self._on_reject = on_reject
        self._gui = server.gui
        self._ws = server.gui._websock_interface
        self._server = server
        self._msgs = _messages
        self._start_msg = _messages.FileTransferStartUpload
        self._part_msg = _messages.FileTransferPart
        self._orig_start = self._gui._handle_file_transfer_start
        self._orig_part = self._gui._handle_file_transfer_part
        self._lock = threading.Lock()
        self._transfers: dict[str, _Transfer] = {}
        self.refused = 0
        """Uploads refused at their start message (too big, too many at once, a bad name)."""
        self.dropped = 0
        """Transfers dropped after they started (more bytes than announced, timed out)."""
        self.parts_dropped = 0
        """Parts thrown away unbuffered (of refused or dropped transfers)."""
        self._ws.unregister_handler(self._start_msg, self._orig_start)
        self._ws.unregister_handler(self._part_msg, self._orig_part)
        self._ws.register_handler(self._start_msg, self._on_start)
        self._ws.register_handler(self._part_msg, self._on_part)

    # -- what viser buffers -----------------------------------------------------------------------------
    def buffered_bytes(self) -> int:
        """Bytes viser holds for uploads in progress (the quantity this guard bounds)."""
        states = self._gui._current_file_upload_states
        return sum(len(p) for st in list(states.values()) for p in list(st["parts"].values()))

    @property
    def in_flight(self) -> int:
        with self._lock:
            return len(self._transfers)

    # -- handlers (viser's event loop) ------------------------------------------------------------------
    def _release_page(self, client_id: int, component: object, uid: object, size: object) -> None:
        """Tell the browser's page its upload is over (see the module doc); best effort."""
        try:
            client = self._server.get_clients().get(client_id)
            if client is None or not isinstance(uid, str):
                return
            n = size if isinstance(size, int) and 0 <= size < 1 << 53 else 0
            conn = client._websock_connection
            conn.queue_message(self._msgs.FileTransferPartAck(component if isinstance(component, str) else None,
                                                              uid, n, n))  # fmt: skip
            conn.queue_message(self._msgs.RemoveNotificationMessage("upload-" + uid))
        except Exception:
            pass

    def _reject(self, client_id: int, text: str) -> None:
        _tell(self._on_reject, client_id, text)

    def _on_start(self, client_id, message) -> None:
        self.sweep()
        raw = message.filename if isinstance(message.filename, str) else ""
        name = clean_text(raw, 80) or "upload"
        size, parts = message.size_bytes, message.part_count
        problem = None
        if not isinstance(size, int) or not isinstance(parts, int) or size < 0 or parts < 0:
            problem = f"upload {name}: found size {clean_text(repr(size), 30)} in {clean_text(repr(parts), 30)} " \
                      f"parts, expected a file"  # fmt: skip
        elif size > self.max_bytes:
            problem = (f"upload {name}: found {size} bytes, expected a path file of at most "
                       f"{self.max_bytes // 1024} KB")  # fmt: skip
        elif parts > max(1, size):
            problem = f"upload {name}: found {parts} parts for {size} bytes, expected at most one part per byte"
        elif not is_clean(raw):
            problem = f"upload {name}: found a file name that is not plain text, expected a plain file name ({PLAIN})"
        with self._lock:
            if problem is None and len(self._transfers) >= self.max_in_flight:
                problem = (f"upload {name}: found {len(self._transfers)} uploads in progress, expected at most "
                           f"{self.max_in_flight} at once (wait and retry)")  # fmt: skip
            if problem is None:
                self._transfers[message.transfer_uuid] = _Transfer(client_id, name, size, self._clock(),
                                                                   message.source_component_uuid)  # fmt: skip
        if problem is not None:
            self.refused += 1
            self._release_page(client_id, message.source_component_uuid, message.transfer_uuid, size)
            self._reject(client_id, problem)
            return
        self._orig_start(client_id, message)
        self._forget_if_done(message.transfer_uuid)

    def _on_part(self, client_id, message) -> None:
        uid = message.transfer_uuid
        with self._lock:
            tr = self._transfers.get(uid)
            if tr is None or tr.client_id != client_id:
                self.parts_dropped += 1
                return
            tr.received += len(message.content) if isinstance(message.content, (bytes, bytearray)) else 0
            over = tr.received > tr.announced
            if over:
                del self._transfers[uid]
        if over:
            self._drop(uid)
            self.parts_dropped += 1
            self._release_page(client_id, tr.component, uid, tr.announced)
            self._reject(client_id, f"upload {tr.name}: found more than the {tr.announced} bytes it announced, "
                                    f"expected a file of its announced size; dropped")  # fmt: skip
            return
        self._orig_part(client_id, message)
        self._forget_if_done(uid)

    def _forget_if_done(self, uid: str) -> None:
        if uid not in self._gui._current_file_upload_states:
            with self._lock:
                self._transfers.pop(uid, None)

    def _drop(self, uid: str) -> None:
        self.dropped += 1
        self._gui._current_file_upload_states.pop(uid, None)

    def sweep_soon(self) -> None:
        """Run :meth:`sweep` on viser's event loop (where the upload handlers run, so a transfer
        is never dropped between two lines of viser's part handler); callable from any thread."""
        loop = getattr(self._gui, "_event_loop", None)
        if loop is None or loop.is_closed():
            return
        try:
            loop.call_soon_threadsafe(self.sweep)
        except RuntimeError:  # the loop is closing
            pass

    def sweep(self) -> int:
        """Drop the uploads that did not complete within the timeout, and forget those viser
        finished or dropped itself (a client that left); returns how many timed out."""
        now = self._clock()
        states = self._gui._current_file_upload_states
        late = []
        with self._lock:
            for uid, tr in list(self._transfers.items()):
                if uid not in states:
                    del self._transfers[uid]
                elif now - tr.started > self.timeout:
                    del self._transfers[uid]
                    late.append((uid, tr))
                    self._drop(uid)
        for uid, tr in late:
            self._release_page(tr.client_id, tr.component, uid, tr.announced)
            self._reject(tr.client_id, f"upload {tr.name}: found {tr.received} of {tr.announced} bytes after "
                                       f"{self.timeout:g} s, expected a complete upload; dropped")  # fmt: skip
        return len(late)


def _tell(on_reject: Callable[[int, str], None] | None, client_id: int, text: str) -> None:
    """Say why a browser's input was refused, best effort (the client may have left)."""
    if on_reject is not None:
        try:
            on_reject(client_id, text)
        except Exception:
            pass


def _is_number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _fits(value: object, current: object) -> bool:
    """Whether viser can take ``value`` for an input whose value is ``current`` (its own cast,
    ``type(current)(value)``, raises on a string for a number, or casts a number to a string)."""
    if isinstance(current, bool):
        return isinstance(value, bool)
    if _is_number(current):
        return _is_number(value)
    if isinstance(current, str):
        return isinstance(value, str)
    if isinstance(current, tuple):
        return (isinstance(value, (list, tuple)) and len(value) == len(current)
                and all(_fits(v, c) for v, c in zip(value, current)))  # fmt: skip
    return False  # an upload button's file (it takes files through uploads only) and what viser cannot cast


def _finite(value: object) -> bool:
    """Whether every number in ``value`` (a number, or a tuple of them) is finite."""
    if isinstance(value, (list, tuple)):
        return all(_finite(v) for v in value)
    return not isinstance(value, float) or math.isfinite(value)


def _vector(x: object, n: int) -> bool:
    return isinstance(x, (list, tuple)) and len(x) == n and all(_is_number(v) for v in x)


class MessageGuard:
    """Sits in front of viser's handlers of GUI updates and scene clicks, whose own casts and
    asserts (viser 1.1.1) would raise on a hostile message — a string for a slider's number, a
    property other than ``value``, a click ray of strings — and print a traceback on the
    server's stderr (a click's closes that browser's connection). Such a message is refused
    here with a note to its sender, and so is a value viser would store and relay to every
    other page (and to every page that connects later) before any callback of the lab could
    put it back: a number that is not finite or outside its slider's or number box's range, a
    dropdown value the dropdown does not offer, a value for an input the page shows disabled
    or does not show at all (see :func:`_gui_problem`). The sender's input is put back to the
    value the server holds. Everything else goes on to viser unchanged; the lab's own callbacks
    then check the values themselves (the law's parameter checks).

    Messages viser cannot even build (see :func:`read_message`) are refused one step earlier,
    in each connection's reader, which this guard installs.

    Args:
        server: the viser server.
        on_reject: ``(client_id, message)`` called when a message is refused.
    """

    def __init__(self, server, on_reject: Callable[[int, str], None] | None = None) -> None:
        from viser import _messages

        self._on_reject = on_reject
        self._server = server
        self._gui = server.gui
        self.refused = 0
        """Messages refused (tests read it)."""
        self._notices: dict[int, Refusals] = {}  # client id → its refused GUI updates
        # the lab offers no share link (no button): a page's request must not open a public tunnel
        ws = server._websock_server
        for cls in (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect):
            if cls in ws._incoming_handlers:
                ws.unregister_handler(cls)
        self._guard_gui(server.gui)
        self._wrap(server.scene._websock_interface, _messages.ScenePointerMessage,
                   server.scene._handle_scene_pointer_updates, self._pointer_problem)  # fmt: skip
        _install_reader()
        _READER_LISTENERS.add(self)

    def guard_client(self, client) -> None:
        """Also guard the GUI updates of one browser's own elements (``client.gui``: viser
        dispatches those to that client's handler, not the server's)."""
        self._guard_gui(client.gui)

    def _guard_gui(self, gui) -> None:
        from viser import _messages

        # every GUI update reaches both the server's GUI and its connection's own: a malformed
        # one is said once, by the server's (a connection's own stops it without a word)
        own = gui is not self._gui
        self._wrap(gui._websock_interface, _messages.GuiUpdateMessage, gui._handle_gui_updates,
                   lambda m: _gui_problem(m, gui, shared=not own), lambda cid, m: self._put_back(cid, m, gui),
                   silent=_gui_shape_problem if own else None)  # fmt: skip

    def _wrap(self, ws, message_cls, original, problem: Callable[[object], str | None],
              on_refused: Callable[[int, object], None] | None = None,
              silent: Callable[[object], str | None] | None = None) -> None:  # fmt: skip
        async def guarded(client_id, message) -> None:
            if silent is not None and silent(message) is not None:
                return
            why = problem(message)
            if why is not None:
                self.refused += 1
                if not isinstance(why, _Quiet) and self._may_tell(client_id):
                    _tell(self._on_reject, client_id, why)
                if on_refused is not None:
                    on_refused(client_id, message)
                return
            await original(client_id, message)

        ws.unregister_handler(message_cls, original)
        ws.register_handler(message_cls, guarded)

    def _may_tell(self, client_id: int) -> bool:
        """Whether a page may be told of one more refusal (:data:`NOTICES_PER_WINDOW`)."""
        if len(self._notices) > 10_000:  # (clients that left)
            self._notices.clear()
        if client_id not in self._notices:
            self._notices[client_id] = Refusals(NOTICES_PER_WINDOW, NOTICE_WINDOW_S)
        return self._notices[client_id].take()

    def _put_back(self, client_id: int, message, gui) -> None:
        """Send the sender of a refused update the value the server holds (its own page may
        show what it sent); best effort."""
        from viser import _messages

        handle = gui._gui_input_handle_from_uuid.get(message.uuid) if isinstance(message.uuid, str) else None
        client = self._server.get_clients().get(client_id)
        if handle is None or handle._impl.is_button or client is None:
            return
        try:
            client._websock_connection.queue_message(_messages.GuiUpdateMessage(handle._impl.uuid,
                                                                                {"value": handle._impl.value}))
        except Exception:  # the client left
            pass

    def _unreadable(self, websocket, why: str) -> None:
        """A message of ``websocket`` that viser could not build was refused: tell its page."""
        live = getattr(getattr(self._server, "_websock_server", None), "_live_connections", {})
        for client_id, conn in list(live.items()):
            if conn is websocket:
                _tell(self._on_reject, client_id, f"browser: {why}")

    @staticmethod
    def _pointer_problem(message) -> str | None:
        rays = (message.ray_origin, message.ray_direction)
        ok = (message.event_type in ("click", "rect-select")
              and all(r is None or _vector(r, 3) for r in rays)
              and (message.event_type != "click" or None not in rays)
              and isinstance(message.screen_pos, (list, tuple)) and 1 <= len(message.screen_pos) <= 2
              and all(_vector(p, 2) for p in message.screen_pos)
              and (message.modifier is None or isinstance(message.modifier, str)))  # fmt: skip
        return None if ok else "browser: scene click: found a malformed pointer message, expected a click ray"


def input_label(handle) -> str:
    """The label a page shows for an input (viser 1.1.1 keeps it in the handle's props)."""
    label = getattr(getattr(handle._impl, "props", None), "label", None)
    if not isinstance(label, str) or not label.strip():
        return "an input with no label"
    return clean_text(_NOT_SHOWN.sub("", label), 60)  # the lab's own text: its word joiners dropped, not shown


def _gui_shape_problem(message) -> str | None:
    """Why a GUI update is not one at all, whatever its uuid (viser looks the uuid up and
    iterates the updates: an int for either raises in its handler)."""
    if isinstance(message.uuid, str) and isinstance(message.updates, dict):
        return None
    return (f"browser: GUI update: found uuid {_shown(message.uuid)} and updates {_shown(message.updates)}, "
            "expected an input's uuid (text) and a map of its new values")  # fmt: skip


def _gui_problem(message, gui, shared: bool = True) -> str | None:
    """Why viser must not take a GUI update (None: it may). A text box's new value is cleaned
    here (:func:`clean_text`), before viser stores it and relays it to every other browser: it
    relays an update before any callback runs, so a callback that cleaned it would come after a
    bidi override, a NUL or 2 MB of text reached the other pages.

    An input's range, ``disabled`` and ``visible`` are read from its handle as the message
    arrives (the lab changes them at run time: the replay slider's range is the loaded run's).
    A disabled input is refused only in the shared GUI (``shared``): the lab's own page script
    writes each page's disabled frame-rate box (``client.gui``, a value no other page sees)."""
    shape = _gui_shape_problem(message)
    if shape is not None:
        return shape
    updates = message.updates
    handle = gui._gui_input_handle_from_uuid.get(message.uuid, None)
    if handle is None:
        return None  # viser ignores an update of no input
    label = input_label(handle)
    if set(updates) != {"value"}:
        return f"browser: {label}: found an update of {_shown(sorted(map(str, updates)), 80)}, expected a new value"
    state, props = handle._impl, handle._impl.props
    value, current = updates["value"], state.value
    if not _fits(value, current):
        return f"browser: {label}: found {_shown(value)}, expected a {type(current).__name__} value"
    if not _finite(value):
        return f"browser: {label}: found {_shown(value)}, expected finite numbers"
    options = getattr(props, "options", None)
    if options is not None and value not in options:
        shown = ", ".join(map(str, options[:6])) + (", …" if len(options) > 6 else "")
        return f"browser: {label}: found {_shown(value)}, expected one of the dropdown's options ({shown})"
    # viser's page renders no control for a hidden input: only a crafted page sends it a value.
    # A disabled slider's number box stays editable in viser 1.1.1's page: put back, no note.
    what = "a click" if state.is_button else f"the value {_shown(value)}"
    if getattr(props, "visible", True) is False:
        return f"browser: {label}: found {what} while the input is hidden, expected none until it is shown"
    if shared and getattr(props, "disabled", False) is True:
        return _Quiet(f"browser: {label}: found {what} while the input is disabled")
    lo, hi = getattr(props, "min", None), getattr(props, "max", None)
    beyond = _overshoot(value, lo, hi)
    if beyond > 0.0:
        step = getattr(props, "step", None)
        slack = step if _is_number(step) and step > 0 else 0.0
        if state.uuid in _CLAMPED or beyond <= slack:
            # the page's arrow keys round to the slider's precision past an end that has more
            # digits, and its number box sends each value typed (0 on the way to 0.2)
            updates["value"] = _clamped(value, lo, hi)
            return None
        return f"browser: {label}: found {_shown(value)}, expected {_range_words(lo, hi)}"
    if options is None and isinstance(value, str):
        updates["value"] = clean_text(value)
    return None


def _bound(bound: object, i: int) -> object:
    """Component ``i`` of a vector input's bound (a number bounds every component alike)."""
    return bound[i] if isinstance(bound, (list, tuple)) and i < len(bound) else bound


def _overshoot(value: object, lo: object, hi: object) -> float:
    """How far a number of ``value`` (the farthest of its components) lies outside [``lo``,
    ``hi``]: 0 inside; a bound that is no number (None: a number box's open side) bounds nothing."""
    if isinstance(value, (list, tuple)):
        return max((_overshoot(v, _bound(lo, i), _bound(hi, i)) for i, v in enumerate(value)), default=0.0)
    if not _is_number(value):
        return 0.0
    below = lo - value if _is_number(lo) else 0.0  # type: ignore[operator]
    above = value - hi if _is_number(hi) else 0.0  # type: ignore[operator]
    return max(below, above, 0.0)


def _clamped(value: object, lo: object, hi: object) -> object:
    """``value`` (a number or a vector of them) put within [``lo``, ``hi``], per component."""
    if isinstance(value, (list, tuple)):
        return type(value)(_clamped(v, _bound(lo, i), _bound(hi, i)) for i, v in enumerate(value))
    if not _is_number(value):
        return value
    if _is_number(lo) and value < lo:  # type: ignore[operator]
        return lo
    return hi if _is_number(hi) and value > hi else value  # type: ignore[operator]


def _number_words(x: object) -> str:
    """A bound as short as it can be and still be itself (6, 0.3, 0.30088999999999994)."""
    text = repr(float(x))  # type: ignore[arg-type]
    return text[:-2] if text.endswith(".0") else text


def _range_words(lo: object, hi: object) -> str:
    """The range [``lo``, ``hi``] said as the lab's own checks say it."""
    if _is_number(lo) and _is_number(hi):
        return f"a value from {_number_words(lo)} to {_number_words(hi)}"
    if _is_number(lo):
        return f"a value of at least {_number_words(lo)}"
    if _is_number(hi):
        return f"a value of at most {_number_words(hi)}"
    return f"values from {_shown(lo)} to {_shown(hi)}"


def _shown(x: object, limit: int = 40) -> str:
    return clean_text(repr(x), limit)


# -- messages viser cannot build ------------------------------------------------------------------------
class UnreadableMessage(ValueError):
    """A websocket frame viser cannot make a message of; ``str()`` says what was wrong."""


def read_message(raw: object, message_class):
    """viser's own decoding of one websocket frame (``message_class.deserialize``), with what
    was wrong said in one line when it cannot.

    viser 1.1.1 asserts a frame is binary, then decodes msgpack, looks its ``type`` up, casts
    the fields and builds the message; each step raises on a crafted frame (AssertionError,
    DecodeError, KeyError, TypeError, ValueError), and its reader lets that end the connection
    with a traceback on the server's stderr.

    Raises:
        UnreadableMessage: naming the message type and field when it can.
    """
    if not isinstance(raw, bytes):
        raise UnreadableMessage("found a text frame, expected a binary (msgpack) message")
    try:
        return message_class.deserialize(raw)
    except Exception as exc:  # whatever viser raised, said in one line
        try:
            why = _why_unreadable(raw, message_class)
        except Exception:
            why = None
        raise UnreadableMessage(why or f"found a message viser could not build ({type(exc).__name__}: "
                                       f"{clean_text(str(exc), 80)})") from None  # fmt: skip


def _why_unreadable(raw: bytes, message_class) -> str | None:
    """What makes ``raw`` no message: the first thing viser's decoding would trip on."""
    import dataclasses

    import msgspec
    from viser.infra._messages import _prepare_for_deserialization, get_type_hints_cached

    try:
        mapping = msgspec.msgpack.decode(raw)
    except msgspec.DecodeError as err:  # a lone surrogate is not UTF-8: the whole frame is refused
        return f"found bytes that do not decode ({clean_text(str(err), 80)}), expected a msgpack message"
    if not isinstance(mapping, dict):
        return f"found a msgpack {type(mapping).__name__}, expected a message (a map with a type)"
    kind = mapping.get("type")
    cls = message_class._subclass_from_type_string().get(kind) if isinstance(kind, str) else None
    if cls is None:
        return f"type: found {_shown(kind)}, expected a viser message type"
    hints = get_type_hints_cached(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for key, value in mapping.items():
        if key == "type":
            continue
        if key not in fields:
            return f"{kind}: found a field {_shown(key)}, expected only its own fields"
        try:
            _prepare_for_deserialization(value, hints[key])
        except Exception:
            want = str(hints[key]).replace("typing.", "") if not isinstance(hints[key], type) else hints[key].__name__
            return f"{kind}.{key}: found {_shown(value)}, expected {clean_text(want, 60)}"
    missing = [name for name, f in fields.items() if name not in mapping
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]  # fmt: skip
    if missing:
        return f"{kind}: found no {', '.join(missing)}, expected every field of the message"
    return None


REFUSALS_SAID = 10
"""Refused frames of one connection said (on the server's stderr and to its page) per
:data:`REFUSALS_WINDOW_S`; the rest are counted, and the count said with the next one."""
REFUSALS_WINDOW_S = 10.0

_READER_LISTENERS: weakref.WeakSet[MessageGuard] = weakref.WeakSet()
"""The guards told of a refused frame (each finds its own server's connection)."""


class Refusals:
    """One sender's refusals: the first ``limit`` of every ``window_s`` seconds are said, the
    rest counted, so a client sending a stream of them cannot flood the console or its page.
    A connection's refused frames (:meth:`say`: :data:`REFUSALS_SAID` a
    :data:`REFUSALS_WINDOW_S`), a page's refused GUI updates (:data:`NOTICES_PER_WINDOW`), the
    refused origins the console names (:mod:`pter_lab.ui.origin`)."""

    def __init__(self, limit: int = REFUSALS_SAID, window_s: float = REFUSALS_WINDOW_S) -> None:
        self.limit, self.window_s = limit, window_s
        self.window_start = -math.inf
        self.said = 0
        self.unsaid = 0

    def take(self) -> bool:
        """Whether one more refusal is said (False: it is counted in ``unsaid``)."""
        now = time.monotonic()
        if now - self.window_start >= self.window_s:
            self.window_start, self.said = now, 0
        if self.said >= self.limit:
            self.unsaid += 1
            return False
        self.said += 1
        return True

    def say(self, websocket, why: str) -> None:
        """A refused frame of ``websocket``: one server line and a note to its page, if said."""
        if not self.take():
            return
        more = f" ({self.unsaid} more refused before it, not said)" if self.unsaid else ""
        self.unsaid = 0
        try:
            print(f"pter-lab serve: a browser's message was refused: {why}{more}; its connection stays open",
                  file=sys.stderr, flush=True)  # fmt: skip
        except (OSError, ValueError):  # no console left (a closed pipe): the page is still told
            pass
        for guard in list(_READER_LISTENERS):
            guard._unreadable(websocket, why)


def camera_problem(message) -> str | None:
    """Why a ``ViewerCameraMessage`` is no camera a page could have (None: it may be one).

    viser stores a page's camera as it comes, for the lab's callbacks (the planar camera, the
    ray of a handle drag) to compute with: NaN, a rotation that is no unit quaternion, a field
    of view outside 1°–179° (beyond π the fit's tan(fov/2) goes negative: a view from under the
    plane; near 0 the fitted camera goes out of all bounds), a
    near or far plane that is not positive. A canvas of 0 × 0 is taken (the planar camera waits
    for a size): a page whose canvas has none yet may report it, and viser takes a connection
    for a client only at its first camera message."""
    kind = "ViewerCameraMessage"
    for name, n in (("wxyz", 4), ("position", 3), ("look_at", 3), ("up_direction", 3)):
        v = getattr(message, name)
        if not (_vector(v, n) and all(math.isfinite(x) and abs(x) <= MAX_CAMERA_M for x in v)):
            return f"{kind}.{name}: found {_shown(v)}, expected {n} finite numbers within ±{MAX_CAMERA_M:g}"
    if abs(math.hypot(*message.wxyz) - 1.0) > 0.01:  # (a page's is unit to ~1e-15)
        return f"{kind}.wxyz: found {_shown(message.wxyz)}, expected a unit quaternion"
    if not math.hypot(*message.up_direction) > 0.0:
        return f"{kind}.up_direction: found {_shown(message.up_direction)}, expected a direction"
    fov, near, far = message.fov, message.near, message.far
    lo, hi = FOV_RANGE
    if not (_is_number(fov) and lo <= fov <= hi):
        return (f"{kind}.fov: found {_shown(fov)}, expected an angle from {math.degrees(lo):g}° to "
                f"{math.degrees(hi):g}° ({lo:.4f} to {hi:.4f} rad)")  # fmt: skip
    if not (_is_number(near) and 0.0 < near < math.inf):
        return f"{kind}.near: found {_shown(near)}, expected a finite distance above 0"
    if not (_is_number(far) and near < far < math.inf):
        return f"{kind}.far: found {_shown(far)}, expected a finite distance beyond near ({near:g})"
    for name in ("image_width", "image_height"):
        px = getattr(message, name)
        if not (_is_number(px) and 0 <= px <= MAX_IMAGE_PX):
            return f"{kind}.{name}: found {_shown(px)}, expected a canvas size from 0 to {MAX_IMAGE_PX} pixels"
    return None


async def _guarded_consumer(websocket, handle_message, message_class) -> None:
    """viser's per-connection reader (``viser.infra._infra._message_consumer``), except that a
    frame it cannot make a message of, or a camera that is no camera (:func:`camera_problem`;
    a page sends one at every move, so it is said at the same bounded rate), is refused in one
    line and the connection reads on."""
    from viser._messages import ViewerCameraMessage

    refusals = Refusals()
    while True:
        raw = await websocket.recv()
        try:
            message = read_message(raw, message_class)
        except UnreadableMessage as err:
            refusals.say(websocket, str(err))
            continue
        why = camera_problem(message) if isinstance(message, ViewerCameraMessage) else None
        if why is not None:
            refusals.say(websocket, why)
            continue
        handle_message(message)


def _install_reader() -> None:
    """Put :func:`_guarded_consumer` in place of viser's reader (once per process; viser looks
    the reader up as each connection opens, so every later connection reads through it)."""
    from viser.infra import _infra

    _infra._message_consumer = _guarded_consumer


__all__ = ["MAX_CAMERA_M", "MAX_IMAGE_PX", "MAX_TARGET_M", "MessageGuard", "Refusals", "UnreadableMessage",
           "UploadGuard",
           "camera_problem", "clamp_to_range", "clean_text", "hand_target", "input_label", "is_clean", "md", "md_code",
           "read_message"]
