"""The browser lab's physics in a process of its own.

The web server (viser: its asyncio thread, its thread pool, message encoding) and the 1 ms
physics loop used to share one Python process, hence one GIL: with a browser connected the
loop missed its deadlines. Here a child process owns the :class:`~pter_lab.session.Session`
and runs it in real time with :class:`~pter_lab.ui.realtime.RealtimeRunner`, the same
``Session.step`` as ``pter-lab run``. The server talks to it only through plain data:

- **commands** (server → child, a pipe): tuples of builtins (str, int, float, bool, None,
  tuple, list, dict), e.g. ``("target", 0.1, 0.4)``, ``("law", "impedance", {...}, "cone")``,
  ``("swap", key, spec, path_key, stop_at, paused)``; :func:`is_plain` checks them. A session
  is described by a *spec* (:func:`live_spec`, :func:`scenario_spec`) that
  :func:`build_session` turns into a Session, in the child and, for the panels' static
  information (device, path, law and its parameters, script), in the server;
- **replies** (child → server, a second pipe): ``("ready", pid)``, ``("reply", id, ok, value)``
  for the few requests that need an answer (stop recording, ping), and ``("rec", ...)``: the
  samples of a recording in progress, copied every :data:`RECORDING_STREAM_S`;
- **the snapshot** (child → server, shared memory): after every batch the child pickles the
  plain part of its :class:`~pter_lab.ui.realtime.Snapshot` (frame, ledger, health, flags)
  into a shared-memory block guarded by a sequence lock; readers never block the child.

On the server side :class:`PhysicsProcess` looks like the runner (``snapshot``, ``play``,
``pause``, ``single_step``, ``reset``, ``swap``, ``start_recording``, ...): a snapshot read
from shared memory comes back with ``session`` set to the server's own copy of the session
(built from the same spec, never stepped: only its static parts are read). If the child
dies (killed, or stuck for :data:`WATCHDOG_S`) it is restarted on a fresh session (t = 0) of
the same description and ``on_restart`` is told why; every request has a timeout. The
description follows what the user changed (law, translator, parameters, path: also in a
scenario's session), the new process starts paused or running as last asked, commands issued
while it starts are delivered to it in order (see ``_send_loop`` for those issued before), and
a recording in progress is kept, cut short, for :meth:`PhysicsProcess.stop_recording`.

``mode="thread"`` runs the same child code in a thread of the server process (for comparison:
``pter-lab serve --physics thread``).
"""

from __future__ import annotations

import copy
import dataclasses
import multiprocessing
import os
import pickle
import queue
import signal
import struct
import threading
import time
import traceback
from collections.abc import Callable
from multiprocessing import shared_memory
from pathlib import Path
from typing import Any

from pter_lab.physics.noise import DEFAULT_NOISE
from pter_lab.ui.realtime import (
    Health,
    RealtimeRunner,
    Recording,
    Snapshot,
    raise_thread_priority,
    use_realtime_scheduling,
)

SHM_BYTES = 1 << 17
"""Size of the snapshot block (a snapshot pickles to ~1.3 KB)."""
_HEADER = struct.Struct("<QQ")  # sequence (odd while written), payload length
START_TIMEOUT_S = 30.0
"""How long the server waits for a new physics process to be ready."""
REQUEST_TIMEOUT_S = 5.0
"""How long a request (stop recording, ping) waits for its reply."""
WATCHDOG_S = 5.0
"""A child whose snapshot has not changed for this long is stuck: it is killed and restarted."""
RECORDING_STREAM_S = 0.2
"""How often the child copies a recording in progress to the server (a restart keeps it)."""
PLAIN = (str, int, float, bool, type(None))


def is_plain(value: Any) -> bool:
    """True when ``value`` is made only of builtins (a command or a spec crossing the pipe)."""
    if isinstance(value, PLAIN):
        return True
    if isinstance(value, (tuple, list)):
        return all(is_plain(v) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, str) and is_plain(v) for k, v in value.items())
    return False


# -- session descriptions -------------------------------------------------------------------------------
def live_spec(device_spec: str, dt: float, hand, sensors_ideal: bool, seed: int, start, law: str,
              params: dict | None, translator: str | None, path, noise: str = DEFAULT_NOISE) -> dict:  # fmt: skip
    """The plain description of a live (hand-driven) session."""
    return {
        "kind": "live", "device": str(device_spec), "dt": float(dt), "hand": dataclasses.asdict(hand),
        "sensors_ideal": bool(sensors_ideal), "seed": int(seed), "noise": str(noise),
        "start": None if start is None else [list(map(float, start.theta)), list(map(float, start.omega))],
        "law": law, "params": None if params is None else {k: float(v) for k, v in params.items()},
        "translator": translator, "path": None if path is None else path.to_dict(),
    }  # fmt: skip


def scenario_spec(file: str | Path, law: str | None = None, translator: str | None = None) -> dict:
    """The plain description of a session read from a scenario file. What the user changes in
    the browser afterwards is added to it (:meth:`PhysicsProcess.set_law` and ``set_path``):
    ``"params"`` (the law's parameters, with ``"law"`` and ``"translator"``) and ``"path"``
    (the path as data, or None), so a restarted physics process runs what the user set up."""
    return {"kind": "scenario", "file": str(Path(file).resolve()), "law": law, "translator": translator}


def build_session(spec: dict, *, path: Any = None, scenario: Any = None, device: Any = None):
    """The :class:`~pter_lab.session.Session` that ``spec`` describes (built the way ``pter-lab
    run`` builds it). ``path`` / ``scenario``: objects the server already holds, used instead of
    reading them again from the spec (the child always builds from the spec alone); ``device``
    likewise, for a live session."""
    from pter_lab.control import make_law
    from pter_lab.paths import path_from_dict
    from pter_lab.physics.device import Device
    from pter_lab.physics.hand import HandParams
    from pter_lab.scenario import Scenario, Start
    from pter_lab.session import Session

    if spec["kind"] == "scenario":
        sc = scenario if scenario is not None else Scenario.from_yaml(spec["file"])
        s = Session.from_scenario(sc, law=spec["law"], translator=spec["translator"])
        if "path" not in spec and spec.get("params") is None:
            return s
        # changed in the browser: the same changes, then a reset (the user's session at t = 0)
        if "path" in spec:
            if path is None and spec["path"] is not None:
                path = path_from_dict(spec["path"], "browser")
            s.set_path(path)
        if spec.get("params") is not None:
            s.set_law(make_law(spec["law"], s.device, s.path, spec["params"], spec["translator"], s.dt,
                               source="browser"))  # fmt: skip
        s.reset()
        return s
    if device is None:
        device = Device.load(spec["device"])
    if path is None and spec["path"] is not None:
        path = path_from_dict(spec["path"], "browser")
    dt = spec["dt"]
    law = make_law(spec["law"], device, path, spec["params"], spec["translator"], dt)
    st = spec["start"]
    start = None if st is None else Start(tuple(st[0]), tuple(st[1]))
    return Session(device, path, law, dt=dt, hand=HandParams(**spec["hand"]), sensors_ideal=spec["sensors_ideal"],
                   seed=spec["seed"], noise=spec["noise"], start=start, name="live")  # fmt: skip


# -- the snapshot in shared memory ------------------------------------------------------------------------
class SnapshotBlock:
    """A shared-memory block holding the latest pickled snapshot, guarded by a sequence lock:
    the writer makes the sequence odd, writes, makes it even; a reader copies the payload and
    keeps it only if the sequence was even and unchanged around the copy."""

    def __init__(self, name: str | None = None, size: int = SHM_BYTES) -> None:
        self.owner = name is None  # the owner (the server) unlinks it; children share its resource tracker
        self.shm = shared_memory.SharedMemory(name=name, create=self.owner, size=size if self.owner else 0)
        if self.owner:
            _HEADER.pack_into(self.shm.buf, 0, 0, 0)
        self.name = self.shm.name
        self._seq = 0
        self.too_large = 0

    def write(self, payload: bytes) -> None:
        buf = self.shm.buf
        if len(payload) > len(buf) - _HEADER.size:
            self.too_large += 1
            return
        seq = self._seq + 1
        _HEADER.pack_into(buf, 0, seq, 0)  # odd: being written
        buf[_HEADER.size : _HEADER.size + len(payload)] = payload
        self._seq = seq + 1
        _HEADER.pack_into(buf, 0, self._seq, len(payload))

    def read(self, last_seq: int, tries: int = 50) -> tuple[int, bytes | None]:
        """(sequence, payload) if a snapshot newer than ``last_seq`` is there, else (last_seq, None)."""
        buf = self.shm.buf
        for _ in range(tries):
            seq, n = _HEADER.unpack_from(buf, 0)
            if seq == last_seq:
                return last_seq, None
            if seq & 1 or n == 0:
                time.sleep(0)
                continue
            data = bytes(buf[_HEADER.size : _HEADER.size + n])
            if _HEADER.unpack_from(buf, 0)[0] == seq:
                return seq, data
        return last_seq, None

    def close(self) -> None:
        try:
            self.shm.close()
            if self.owner:
                self.shm.unlink()
        except (FileNotFoundError, BufferError, OSError):
            pass


def plain_snapshot(snap: Snapshot, key: int, errors: list[BaseException], pid: int) -> tuple:
    """The part of a snapshot that crosses to the server (everything but the session)."""
    last = f"{type(errors[-1]).__name__}: {errors[-1]}" if errors else ""
    frame = snap.frame
    if frame.out is not None and type(frame.out.extra) is not dict:  # e.g. a mappingproxy: not picklable
        frame = frame._replace(out=frame.out._replace(extra=dict(frame.out.extra)))
    return (snap.seq, key, snap.generation, frame, snap.ledger, dataclasses.astuple(snap.health), snap.paused,
            snap.finished, snap.recording, snap.recording_interrupted, snap.t, len(errors), last, pid,
            snap.recording_full)  # fmt: skip


def plain_recording(rec: Recording, key_of_session: int, path_key: int | None, first: int = 0) -> dict:
    """A recording as plain data; ``first``: only its samples from this index on (the stream)."""
    samples = rec.samples[first:]  # one slice: the stepping thread may be appending meanwhile
    return {
        "session_key": key_of_session, "start_k": rec.start_k, "start_theta": list(rec.start_theta),
        "start_omega": list(rec.start_omega), "every": rec.every, "law": rec.law, "translator": rec.translator,
        "params": dict(rec.params), "path_key": path_key, "samples": [[t, list(xy)] for t, xy in samples],
        "end_t": samples[-1][0] if samples else rec.end_t, "first": first, "full": rec.full,
    }  # fmt: skip


# -- the child ---------------------------------------------------------------------------------------------
class _Child:
    """Runs in the physics process: the runner, the command reader, the snapshot writer."""

    def __init__(self, commands, replies, shm_name: str, first: tuple, options: dict) -> None:
        self.commands = commands
        self.replies = replies
        self.block = SnapshotBlock(shm_name)
        self.pid = os.getpid()
        self.options = options
        self._reply_lock = threading.Lock()
        key, spec, path_key, stop_at, paused, generation = first
        self.key = key
        self.session_keys: dict[int, int] = {}
        self.path_keys: dict[int, int] = {}
        self._keep: list = []  # objects whose ids are keys above stay alive
        self._rec_lock = threading.Lock()
        self._rec: Recording | None = None  # the recording being streamed to the server
        self._rec_serial = 0
        self._rec_sent = 0
        self._streamed: list[tuple[Recording, int]] = []  # the last ones streamed, with their numbers
        session = self._build(key, spec, path_key)
        self.runner = RealtimeRunner(session, batch=options["batch"], stop_at=stop_at, paused=paused,
                                     nice_boost=options["nice_boost"], on_publish=self._publish,
                                     realtime_priority=options.get("realtime_priority", 0))  # fmt: skip
        self.runner._generation = generation

    def _build(self, key: int, spec: dict, path_key: int | None):
        s = build_session(spec)
        self._remember(s, key, path_key)
        return s

    def _remember(self, s, key: int, path_key: int | None) -> None:
        self.session_keys[id(s)] = key
        if s.path is not None and path_key is not None:
            self.path_keys[id(s.path)] = path_key
        self._keep.append(s)
        del self._keep[:-32]

    def _publish(self, snap: Snapshot) -> None:
        key = self.session_keys.get(id(snap.session), -1)
        self.block.write(pickle.dumps(plain_snapshot(snap, key, self.runner.errors, self.pid), protocol=5))

    def reply(self, msg: tuple) -> None:
        with self._reply_lock:
            self.replies.send(msg)

    def run(self) -> None:
        if self.options.get("process"):
            # this thread takes the GIL for every command: in the real-time class too, or another
            # process could preempt it while it holds the GIL and the stepping thread would wait
            use_realtime_scheduling(self.options.get("realtime_priority", 0))
        self.runner.start()
        self.reply(("ready", self.pid, self.runner.priority, self.runner.realtime))
        done = threading.Event()
        streamer = threading.Thread(target=self._stream_loop, args=(done,), name="pter-lab recording", daemon=True)
        streamer.start()
        try:
            while True:
                try:
                    msg = self.commands.recv()
                except (EOFError, OSError):
                    break  # the server is gone
                if msg[0] == "stop":
                    break
                try:
                    self.handle(msg)
                except Exception as exc:  # a bad command must not stop the physics
                    self.runner._error(exc)
        finally:
            done.set()
            self.runner.stop()
            self.block.close()

    def _stream_loop(self, done: threading.Event) -> None:
        """Copies the samples of a recording in progress to the server every
        :data:`RECORDING_STREAM_S`, so a drag being recorded outlives this process."""
        while not done.wait(RECORDING_STREAM_S):
            try:
                self.stream_recording()
            except (OSError, ValueError):
                return  # the server is gone

    def stream_recording(self) -> None:
        r = self.runner
        rec = r._recording or r._interrupted  # attribute reads: the stepping thread swaps them
        with self._rec_lock:
            if rec is not self._rec:
                self._rec = rec
                self._rec_sent = 0
                if rec is not None:
                    self._rec_serial += 1
                    self._streamed = [*self._streamed[-3:], (rec, self._rec_serial)]
            if rec is None or len(rec.samples) <= self._rec_sent:
                return
            d = plain_recording(rec, self.session_keys.get(id(rec.session), -1),
                                self.path_keys.get(id(rec.path)) if rec.path is not None else None,
                                self._rec_sent)  # fmt: skip
            d["serial"] = self._rec_serial
            self._rec_sent += len(d["samples"])
            self.reply(("rec", self.options.get("child", 0), d))

    def recording_serial(self, rec: Recording) -> int | None:
        """The stream's number of ``rec`` (None: not streamed yet)."""
        with self._rec_lock:
            return next((n for r, n in self._streamed if r is rec), None)

    def handle(self, msg: tuple) -> None:
        r = self.runner
        op = msg[0]
        if op == "play":
            r.play()
        elif op == "pause":
            r.pause()
        elif op == "step":
            r.single_step()
        elif op == "reset":
            r.reset()
        elif op == "target":
            xy = None if msg[1] is None else (float(msg[1]), float(msg[2]))
            r.post(lambda s, xy=xy: s.set_live_target(xy))
        elif op == "law":
            _, name, params, translator = msg
            from pter_lab.control import make_law

            def set_law(s) -> None:
                s.set_law(make_law(name, s.device, s.path, params, translator, s.dt, source="browser"))

            # a recording replays under one law and path: the drag so far is kept, to be saved
            r.control(lambda r: r._interrupt_recording())
            r.post(set_law)
        elif op == "path":
            _, path_key, data = msg
            from pter_lab.paths import path_from_dict

            path = None if data is None else path_from_dict(data, "browser")
            if path is not None:
                self.path_keys[id(path)] = path_key
                self._keep.append(path)
            r.control(lambda r: r._interrupt_recording())
            r.post(lambda s, p=path: s.set_path(p))
        elif op == "swap":
            _, key, spec, path_key, stop_at, paused = msg
            session = self._build(key, spec, path_key)
            r.swap(session, stop_at=stop_at, paused=paused)
        elif op == "rec_start":
            r.start_recording()
        elif op == "rec_stop":
            req = msg[1]
            try:
                rec = r.stop_recording()
                out = None
                if rec is not None:
                    pk = self.path_keys.get(id(rec.path)) if rec.path is not None else None
                    out = plain_recording(rec, self.session_keys.get(id(rec.session), -1), pk)
                    out["serial"] = self.recording_serial(rec)
                self.reply(("reply", req, True, out))
            except Exception as exc:
                self.reply(("reply", req, False, f"{type(exc).__name__}: {exc}"))
        elif op == "lag_reset":  # benchmarks: measure the largest lag from now on
            r.control(lambda r: setattr(r, "_max_lag", 0.0))
        elif op == "ping":
            self.reply(("reply", msg[1], True, {"pid": self.pid, "k": r.session.k}))
        elif op == "raise":  # tests: an exception in a posted command is reported, the loop goes on
            text = str(msg[1])

            def fail(s) -> None:
                raise RuntimeError(text)

            r.post(fail)
        else:
            raise ValueError(f"unknown physics command {op!r}")


def child_main(commands, replies, shm_name: str, first: tuple, options: dict) -> None:
    """Entry point of the physics process (and of the physics thread in ``mode="thread"``)."""
    try:
        if options.get("process"):
            # Ctrl-C and SIGTERM reach the whole process group (a terminal, `timeout`, systemd,
            # docker): the server alone decides, and stops this process with "stop" after it
            # saved what it must; a child dying of the group's signal first was restarted by the
            # watcher while the server shut down. A server that dies closes the pipe: we stop.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            raise_thread_priority(options["nice_boost"])  # the process: its threads inherit it
        child = _Child(commands, replies, shm_name, first, options)
    except BaseException as exc:
        try:
            replies.send(("failed", f"{type(exc).__name__}: {exc}", traceback.format_exc(limit=6)))
        except Exception:
            pass
        return
    child.run()


_CTX = None


def process_context():
    """The multiprocessing context of the physics process: ``forkserver`` (children fork from a
    clean server process that has the physics modules loaded, not from the viser process with
    its threads), else ``spawn``."""
    global _CTX
    if _CTX is None:
        if "forkserver" in multiprocessing.get_all_start_methods():
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(["pter_lab.ui.physics_process", "pter_lab.session", "pter_lab.control"])
        else:
            ctx = multiprocessing.get_context("spawn")
        _CTX = ctx
    return _CTX


def start_forkserver() -> None:
    """Start the forkserver, if it is the context's and not running, with SIGTERM blocked.

    The physics process ignores the process group's signals (see :func:`child_main`); its
    forkserver ignores SIGINT but not SIGTERM, and a SIGTERM to the group (`timeout`, systemd,
    docker) killed it. With it went the physics process's exit status, which then read as a
    death (exit code 255), and the watcher restarted the physics while the server shut down.
    The calling thread's signal mask is inherited through the forkserver's fork and exec, so it
    never receives SIGTERM; this process's SIGTERM goes to its other threads meanwhile (a
    restart runs on the watcher thread), none is lost. The forkserver still ends when the
    server does (its pipe to the server closes)."""
    if process_context().get_start_method() != "forkserver":
        return
    from multiprocessing import forkserver

    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - forkserver platforms have it
        forkserver.ensure_running()
        return
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    try:
        forkserver.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


# -- the server side ---------------------------------------------------------------------------------------
class PhysicsError(Exception):
    """An error reported by the physics process (its text; the exception stayed there)."""


class PhysicsProcess:
    """The server's handle on the physics process (same surface as the runner it replaces).

    Args:
        spec: the first session's plain description.
        session: the server's copy of that session (built by :func:`build_session` from
            ``spec``; never stepped).
        batch, stop_at, paused, nice_boost, realtime_priority: as for
            :class:`~pter_lab.ui.realtime.RealtimeRunner`.
        mode: ``"process"`` (default) or ``"thread"`` (the same code in a thread of this process).
        on_restart: called with a sentence when the physics process died and was restarted.
    """

    def __init__(self, spec: dict, session, *, batch: float = 0.005, stop_at: int | None = None,
                 paused: bool = False, nice_boost: int = 10, realtime_priority: int = 0, mode: str = "process",
                 on_restart: Callable[[str], None] | None = None) -> None:  # fmt: skip
        if mode not in ("process", "thread"):
            raise ValueError(f"mode: {mode!r}, expected 'process' or 'thread'")
        self.mode = mode
        self.batch = batch
        self.nice_boost = nice_boost
        self.realtime_priority = realtime_priority
        self.realtime = False
        """True when the physics loop runs in Linux's real-time class (SCHED_FIFO)."""
        self.on_restart = on_restart
        self._key = 0
        self._sessions: dict[int, Any] = {}
        self._specs: dict[int, dict] = {}
        self._paths: dict[int, Any] = {}
        self._path_key: dict[int, int] = {}
        self._lock = threading.RLock()
        self._snap_lock = threading.Lock()
        self._stop = threading.Event()
        self._pending: dict[int, tuple[threading.Event, list]] = {}
        self._req = 0
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        self._errors: list[BaseException] = []
        self._remote_errors = 0
        self.restarts = 0
        self._failed = 0
        self.log: list[tuple] | None = None
        """When a list, every command sent is appended to it (tests)."""
        self.start_s = 0.0
        """Seconds the last physics process took to become ready."""
        self.pid: int | None = None
        self.priority: int | None = None
        key = self._register(spec, session)
        self._current = key
        self._stop_at = stop_at
        self._paused0 = paused
        self._generation = 0
        self._want_paused = paused
        """Paused or running, as the user last asked (a restarted process starts so)."""
        self._was_finished = False
        self._issued = 0  # commands numbered in the order they are issued
        self._covered = 0  # commands up to this number are folded into the last restart (see _send_loop)
        self._epoch = 0  # restarts begun
        self._ready = threading.Event()  # set while a physics process is ready to take commands
        self._rec_copy: dict | None = None  # the recording in progress, as the child streams it
        self._child = 0  # the number of the current physics process (its restarts begun before it)
        self._rec_done: set[tuple[int, int]] = set()  # (process number, recording number) of those returned
        self._salvaged: list[Recording] = []  # cut short by a restart, or stopped late: for stop_recording
        self._late: set[int] = set()  # stop-recording requests that timed out (their reply may still come)
        self._rec_asked = False  # a recording was started and not stopped since (as far as the server knows)
        self.block = SnapshotBlock()
        self._last_seq = 0
        self._snapshot: Snapshot | None = None
        self._proc = None
        self._seen_t = time.monotonic()
        self._watch_seq = -1
        self._first = (key, spec, self._path_key_of(session.path), stop_at, paused, 0)

    # -- bookkeeping ----------------------------------------------------------------------------------
    def _register(self, spec: dict, session) -> int:
        with self._lock:
            self._key += 1
            key = self._key
            self._sessions[key] = session
            self._specs[key] = copy.deepcopy(spec)  # kept up to date with the user's changes (set_law, set_path)
            for k in sorted(self._sessions)[:-32]:
                self._sessions.pop(k, None)
                self._specs.pop(k, None)
            return key

    def _path_key_of(self, path) -> int | None:
        if path is None:
            return None
        with self._lock:
            for k, p in self._paths.items():
                if p is path:
                    return k
            self._key += 1
            self._paths[self._key] = path
            for k in sorted(self._paths)[:-64]:
                self._paths.pop(k, None)
            return self._key

    @property
    def session(self):
        """The server's copy of the current session (static parts only)."""
        return self._sessions[self._current]

    # -- life ---------------------------------------------------------------------------------------
    def start(self) -> PhysicsProcess:
        self._launch(self._first)
        self._sender = threading.Thread(target=self._send_loop, name="pter-lab physics commands", daemon=True)
        self._sender.start()
        self._watch = threading.Thread(target=self._watch_loop, name="pter-lab physics watch", daemon=True)
        self._watch.start()
        return self

    def _launch(self, first: tuple) -> None:
        t0 = time.perf_counter()
        in_process = self.mode == "process"
        ctx = process_context() if in_process else multiprocessing
        cmd_r, cmd_w = ctx.Pipe(duplex=False)
        rep_r, rep_w = ctx.Pipe(duplex=False)
        opts = {"batch": self.batch, "nice_boost": self.nice_boost, "process": in_process,
                "realtime_priority": self.realtime_priority, "child": self._epoch}  # fmt: skip
        if in_process:
            start_forkserver()
        runner = ctx.Process if in_process else threading.Thread
        proc = runner(target=child_main, args=(cmd_r, rep_w, self.block.name, first, opts), name="pter-lab physics",
                      daemon=True)  # fmt: skip
        proc.start()
        if in_process:  # the child holds its own ends now
            cmd_r.close()
            rep_w.close()
        if not rep_r.poll(START_TIMEOUT_S):
            self._kill(proc)
            raise RuntimeError(f"the physics process did not start within {START_TIMEOUT_S:g} s")
        msg = rep_r.recv()
        if msg[0] != "ready":
            self._kill(proc)
            raise RuntimeError(f"the physics process failed to start: {msg[1]}\n{msg[2] if len(msg) > 2 else ''}")
        self.pid, self.priority, self.realtime = msg[1], msg[2], msg[3]
        self.start_s = time.perf_counter() - t0
        with self._lock:
            self._proc, self._cmd, self._rep = proc, cmd_w, rep_r
            self._child = opts["child"]
            self._remote_errors = 0
        self._seen_t = time.monotonic()
        self._ready.set()  # the commands held meanwhile go now (see _send_loop)
        if self._stop.is_set():  # stopped while this process started (a restart): it stops too
            try:
                cmd_w.send(("stop",))
            except (OSError, ValueError):
                pass

    @staticmethod
    def _kill(proc) -> None:
        if isinstance(proc, threading.Thread):
            return
        try:
            proc.kill()
            proc.join(2.0)
        except Exception:
            pass

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        self._outbox.put((0, ("stop",)))
        self._ready.set()  # a sender holding commands for a restart lets them go
        proc = self._proc
        if proc is not None:
            proc.join(timeout)
            if not isinstance(proc, threading.Thread) and proc.is_alive():
                self._kill(proc)
        self.block.close()

    @property
    def alive(self) -> bool:
        """True until :meth:`stop` (a dead child is restarted meanwhile by the watcher)."""
        w = getattr(self, "_watch", None)
        return w is not None and w.is_alive() and not self._stop.is_set()

    def _send_loop(self) -> None:
        """Commands leave in order from this thread: a GUI callback never blocks on the pipe.

        Around a restart no command is dropped unseen. While a new process is starting, the
        commands wait here and then go to it in the order they were issued. The commands
        issued before the restart began (numbers up to ``_covered``; those the old process
        may never have read, in the pipe of a dead or stuck process) are not sent again,
        because the restart already carries them or the notification says why they do not apply:

        - law, path, swap: the new process is built from the session's description, which
          :meth:`set_law`, :meth:`set_path` and :meth:`swap` updated when they were called;
        - play, pause, step: the new process starts paused or running as last asked;
        - reset, step, hand target: made for the old session's state; the new session starts
          at t = 0 with the hand released (the notification says so). A stale hand position
          would pull the handle, at the start pose, toward where the pointer was seconds ago;
        - start recording: what the old process recorded up to its last copy to the server is
          kept (see :meth:`_restart`); a recording with nothing copied yet is said lost;
        - requests (stop recording, ping): their callers got an error at once (:meth:`_restart`).
        """
        while True:
            n, msg = self._outbox.get()
            if msg[0] == "stop":
                with self._lock:
                    conn = self._cmd
                try:
                    conn.send(msg)
                except (OSError, ValueError):
                    pass
                return
            while not self._stop.is_set():
                self._ready.wait()
                with self._lock:
                    conn, epoch = self._cmd, self._epoch
                    if n <= self._covered:
                        break  # folded into the restart (above)
                    if msg[0] in ("ping", "rec_stop") and msg[1] not in self._pending:
                        self._late.discard(msg[1])
                        break  # its caller was answered (a restart, or its timeout)
                try:
                    conn.send(msg)
                    break
                except (OSError, ValueError):  # the process is gone: the watcher restarts it
                    while not self._stop.is_set() and self._epoch == epoch:
                        self._stop.wait(0.02)

    def _send(self, *msg) -> None:
        with self._lock:
            if self.log is not None:
                self.log.append(msg)
            self._issued += 1
            self._outbox.put((self._issued, msg))

    def _watch_loop(self) -> None:
        """Reads replies; notices a dead or stuck child and restarts it."""
        while not self._stop.is_set():
            with self._lock:
                conn, proc = self._rep, self._proc
            try:
                if conn.poll(0.2):
                    msg = conn.recv()
                    if msg[0] == "reply":
                        self._answer(msg)
                    elif msg[0] == "rec":
                        self._copy_recording(msg[1], msg[2])
                    continue
            except (EOFError, OSError):
                if self._stop.is_set():
                    return
                self._restart(self._why_dead(proc))
                continue
            if self._stop.is_set():
                return
            if not proc.is_alive():
                self._restart(self._why_dead(proc))
                continue
            seq = _HEADER.unpack_from(self.block.shm.buf, 0)[0]
            now = time.monotonic()
            if seq != self._watch_seq:
                self._watch_seq, self._seen_t = seq, now
            elif now - self._seen_t > WATCHDOG_S:
                self._kill(proc)
                self._restart(f"the physics process stopped answering for {WATCHDOG_S:g} s and was killed")

    def _answer(self, msg: tuple) -> None:
        """A reply: to its waiting request; a recording stopped after its request timed out is
        kept for the next :meth:`stop_recording` (the status shows it waiting)."""
        with self._lock:
            box = self._pending.pop(msg[1], None)
            if box is not None:
                box[1].append(msg)
                box[0].set()
            elif msg[1] in self._late:
                self._late.discard(msg[1])
                d = msg[3]
                taken = d is not None and d["serial"] is not None and (self._child, d["serial"]) in self._rec_done
                if msg[2] and d is not None and not taken:  # (taken: by take_recording_copy meanwhile)
                    self._salvaged.append(self._returned(d, self._child))

    def _returned(self, d: dict, child: int) -> Recording:
        """The recording process ``child`` returned (it holds it no more, nor does the server's copy)."""
        with self._lock:
            if d["serial"] is not None:
                ident = (child, d["serial"])
                self._rec_done.add(ident)
                if self._rec_copy is not None and self._rec_copy["ident"] == ident:
                    self._rec_copy = None
        return self._recording(d)

    def _copy_recording(self, child: int, d: dict) -> None:
        """Add streamed samples to the server's copy of the recording in progress."""
        with self._lock:
            ident = (child, d["serial"])
            if ident in self._rec_done:
                return  # returned by stop_recording meanwhile
            c = self._rec_copy
            if c is None or c["ident"] != ident:
                if d["first"] != 0:
                    return  # (the stream starts with sample 0)
                self._rec_copy = dict(d, ident=ident)
            elif d["first"] == len(c["samples"]):
                c["samples"].extend(d["samples"])
                c["end_t"] = d["end_t"]
                c["full"] = d["full"]

    def _recording(self, d: dict) -> Recording:
        """A :class:`Recording` from its plain data, on the server's copies of session and path."""
        with self._lock:
            session = self._sessions.get(d["session_key"]) or self.session
            path = self._paths.get(d["path_key"]) if d["path_key"] is not None else None
        return Recording(session=session, start_k=d["start_k"], start_theta=tuple(d["start_theta"]),
                         start_omega=tuple(d["start_omega"]), every=d["every"], law=d["law"],
                         translator=d["translator"], params=d["params"], path=path,
                         samples=[(t, tuple(xy)) for t, xy in d["samples"]], end_t=d["end_t"],
                         full=bool(d.get("full", False)))  # fmt: skip

    def _salvage_recording(self, was_recording: bool) -> str:
        """Keep the server's copy of a recording the dead process held (lock held); the words
        for the notification."""
        c, self._rec_copy = self._rec_copy, None
        if c is not None and c["ident"][0] == self._child and len(c["samples"]) >= 2:
            self._salvaged.append(self._recording(c))
            return (f"; the recording in progress is kept up to t = {c['end_t']:.2f} s (cut short): "
                    "stop recording to save it")  # fmt: skip
        if was_recording:
            return "; a recording started just before (not yet copied to the server) was lost: start it again"
        return ""

    @staticmethod
    def _why_dead(proc) -> str:
        if isinstance(proc, threading.Thread):
            return "the physics thread stopped"
        proc.join(2.0)  # its pipe closes a moment before its exit status is known
        code = proc.exitcode
        if code is not None and code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = str(-code)
            return f"the physics process was killed ({name})"
        return f"the physics process exited (exit code {code})"

    def _restart(self, why: str) -> None:
        """A fresh session of the current description, in a new physics process."""
        if self._stop.is_set():
            return
        self.snapshot  # noqa: B018 (the dead process's last snapshot: generation, recording, errors)
        with self._lock:
            self._ready.clear()  # commands issued from now on wait for the new process
            self._epoch += 1
            self._covered = self._issued
            key = self._current
            spec, session = copy.deepcopy(self._specs[key]), self._sessions[key]
            self._errors.append(PhysicsError(why))
            del self._errors[:-100]
            for box in self._pending.values():
                box[1].append(("reply", None, False, why))
                box[0].set()
            self._pending.clear()
            self._late.clear()  # (their process is gone: its copy of a recording is salvaged below)
            self._generation = self._snapshot.generation + 1 if self._snapshot is not None else 1
            paused = self._want_paused
            first = (key, spec, self._path_key_of(session.path), self._stop_at, paused, self._generation)
            snap = self._snapshot
            recording = self._rec_asked or (snap is not None and (snap.recording or snap.recording_interrupted))
            salvage = self._salvage_recording(recording)
            self._rec_asked = False  # (the new process records only if asked again)
        self.restarts += 1
        try:
            self._launch(first)
            kept = ("scenario, law, parameters and path" if spec["kind"] == "scenario" else
                    "law, parameters and path, the hand released")  # fmt: skip
            state = "paused" if paused else "running"
            note = f"{why}; restarted on a fresh session (t = 0) with the same {kept}, {state}{salvage}"
            self._failed = 0
        except Exception as exc:
            note = f"{why}; restarting failed: {exc}"
            self._errors.append(PhysicsError(note))
            self._failed += 1
            time.sleep(min(30.0, 2.0 ** self._failed))  # a session that cannot start: retry ever more slowly
            if self._failed > 1:
                return  # told once
        if self.on_restart is not None:
            try:
                self.on_restart(note)
            except Exception:
                pass

    # -- requests ------------------------------------------------------------------------------------
    def request(self, op: str, timeout: float = REQUEST_TIMEOUT_S):
        """Send ``(op, id)`` and wait for the reply's value (TimeoutError if none comes)."""
        with self._lock:
            self._req += 1
            req = self._req
            box: tuple[threading.Event, list] = (threading.Event(), [])
            self._pending[req] = box
            self._send(op, req)
        if not box[0].wait(timeout):
            with self._lock:
                if self._pending.pop(req, None) is not None:  # (else answered just now: box[1] has it)
                    if op == "rec_stop":
                        self._late.add(req)  # a reply coming later holds a recording: kept then
                    raise TimeoutError(f"the physics process did not answer {op!r} within {timeout:g} s")
        _, _, ok, value = box[1][0]
        if not ok:
            raise PhysicsError(value)
        return value

    def ping(self, timeout: float = REQUEST_TIMEOUT_S) -> dict:
        return self.request("ping", timeout)

    # -- the snapshot ----------------------------------------------------------------------------------
    @property
    def snapshot(self) -> Snapshot:
        """The latest snapshot of the physics, its ``session`` the server's copy."""
        with self._snap_lock:
            try:
                seq, data = self.block.read(self._last_seq)
            except (TypeError, ValueError):  # stopped: the block is closed
                seq, data = self._last_seq, None
            if data is not None:
                try:
                    self._snapshot = self._unpack(pickle.loads(data))
                    self._last_seq = seq
                except Exception:
                    pass
            if self._snapshot is None:
                self._snapshot = self._initial()
            return self._snapshot

    def _unpack(self, p: tuple) -> Snapshot:
        (seq, key, generation, frame, ledger, health, paused, finished, recording, interrupted, t, n_err, last,
         pid, full) = p  # fmt: skip
        with self._lock:
            session = self._sessions.get(key) or self._sessions[self._current]
            if n_err < self._remote_errors:
                self._remote_errors = 0
            if n_err > self._remote_errors:
                self._errors.extend(PhysicsError(last) for _ in range(min(100, n_err - self._remote_errors)))
                del self._errors[:-100]
                self._remote_errors = n_err
            if finished and not self._was_finished:
                self._want_paused = True  # the script ended and the runner paused: a restart waits for Play too
            self._was_finished = finished
            interrupted = interrupted or bool(self._salvaged)  # a recording a restart cut short waits too
            if self._salvaged:  # the one the next stop returns
                full = self._salvaged[0].full
        return Snapshot(seq=seq, session=session, generation=generation, frame=frame, ledger=ledger,
                        health=Health(*health), paused=paused, finished=finished, recording=recording,
                        recording_interrupted=interrupted, t=t, recording_full=full)  # fmt: skip

    def _initial(self) -> Snapshot:
        s = self.session
        h = Health(1.0 / s.dt, 0.0, 0, 0, 0, 0.0, 0.0, 2.0 * self.batch, 0.0)
        return Snapshot(seq=0, session=s, generation=0, frame=s.frame, ledger=s.ledger.snapshot(), health=h,
                        paused=self._paused0, finished=False, recording=False, recording_interrupted=False, t=0.0)

    @property
    def paused(self) -> bool:
        return self.snapshot.paused

    @property
    def errors(self) -> list[BaseException]:
        """Errors of the physics (raised by the law or a command, in the child) and restarts."""
        self.snapshot  # noqa: B018 (reads new error counts)
        with self._lock:
            return list(self._errors)

    # -- commands (plain data) ----------------------------------------------------------------------------
    def play(self) -> None:
        with self._lock:
            self._want_paused = False
            self._send("play")

    def pause(self) -> None:
        with self._lock:
            self._want_paused = True
            self._send("pause")

    def single_step(self) -> None:
        with self._lock:
            self._want_paused = True  # a step pauses
            self._send("step")

    def reset(self) -> None:
        self._send("reset")

    def set_target(self, xy: tuple[float, float] | None) -> None:
        """Move (or, with None, release) the live hand target."""
        if xy is None:
            self._send("target", None, None)
        else:
            self._send("target", float(xy[0]), float(xy[1]))

    def set_law(self, law, translator: str | None) -> None:
        """Run ``law`` (built by the server with ``make_law``, which checked its parameters):
        the physics builds the same law from its name, parameters and ``translator``."""
        with self._lock:
            s = self.session
            law.path = s.path
            s.set_law(law)
            params = {k: float(v) for k, v in law.p.items()}
            self._specs[self._current].update(law=law.name, params=params, translator=translator)  # for a restart
            self._send("law", law.name, params, translator)

    def set_path(self, path) -> None:
        with self._lock:
            self.session.set_path(path)
            key = self._path_key_of(path)
            data = None if path is None else path.to_dict()
            self._specs[self._current]["path"] = data  # for a restart (a scenario's file keeps its own path)
            self._send("path", key, data)

    def swap(self, spec: dict, session, *, stop_at: int | None = None, paused: bool | None = None) -> None:
        """Run a new session described by ``spec`` (``session``: the server's copy of it)."""
        with self._lock:
            key = self._register(spec, session)
            self._current = key
            self._stop_at = stop_at
            if paused is not None:
                self._want_paused = paused
            self._send("swap", key, spec, self._path_key_of(session.path), stop_at, paused)

    def start_recording(self) -> None:
        with self._lock:
            self._rec_asked = True
            self._send("rec_start")

    def stop_recording(self) -> Recording | None:
        """Stop recording; what was recorded (also a recording cut short), or None."""
        with self._lock:
            asked, self._rec_asked = self._rec_asked, False
            if self._salvaged:  # cut short by a restart, or stopped after its request timed out: first
                return self._salvaged.pop(0)
            child = self._child
        try:
            d = self.request("rec_stop")
        except (TimeoutError, PhysicsError):
            with self._lock:  # not stopped: still asked for (a restart, or take_recording_copy, says it lost)
                self._rec_asked = self._rec_asked or asked
            raise
        return None if d is None else self._returned(d, child)

    def take_recording_copy(self) -> tuple[Recording | None, str | None]:
        """What the server holds of a recording, taken (shutdown, when the physics does not
        answer a stop): one kept over a restart first, then its copy of the one in progress,
        ``(recording cut short, None)``; ``(None, what was lost)`` when a recording was asked
        for and the copy holds under 2 samples of it (too short to replay) or none yet (the
        stream comes every 0.2 s); ``(None, None)`` when there is none (call until then)."""
        with self._lock:
            asked, self._rec_asked = self._rec_asked, False  # stopped: a restart does not start it again
            if self._salvaged:
                return self._salvaged.pop(0), None
            c, self._rec_copy = self._rec_copy, None
            if c is None or c["ident"] in self._rec_done:
                return None, ("none of it had been copied to the server yet" if asked and c is None else None)
            self._rec_done.add(c["ident"])  # a late answer to the stop brings it again: dropped then
            if len(c["samples"]) < 2:
                return None, f"the server holds under 2 samples of it (to t = {float(c['end_t']):.2f} s)"
            return self._recording(c), None

    def reset_max_lag(self) -> None:
        """Forget the largest lag so far (benchmarks measure it over a window)."""
        self._send("lag_reset")

    def inject_error(self, text: str) -> None:
        """Make a command raise in the physics (tests: the error must be reported)."""
        self._send("raise", text)


__all__ = ["PhysicsError", "PhysicsProcess", "build_session", "is_plain", "live_spec", "scenario_spec"]
