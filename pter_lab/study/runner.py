"""Running a study: trials in chunks, kept on disk as they finish, in process or on Dask.

The work is cut into chunks. On the scalar engine a chunk is one condition on one path for up
to ``chunk`` consecutive users. On the batch engine a chunk is one condition on *every* path
for :data:`BATCH_MIN_USERS` (or ``chunk``, if larger) consecutive users, or, where that is
fewer than :data:`BATCH_MIN_MEMBERS` trials (a sweep's training users, a study on one path),
several conditions of one law until the chunk holds that many, so one ``BatchSession`` steps
them all, each member with its condition's parameters and translator (its cost per step is
mostly fixed numpy overhead below a few hundred members). Rows never depend on the chunking:
every seed belongs to a user, and a batch member's numbers do not depend on the other members
(``tests/batch/test_batch_membership.py``, ``tests/batch/test_batch_mixed.py``).

Each finished chunk is written to ``OUT/chunks/<hash>.json`` (the hash is of the chunk's
trials, on a device file of its contents too, and for an engine other than the scalar one of
the engine's name too, so a changed study never reuses a stale chunk and the scalar chunk ids of
existing studies stay as they were); the file records the engine, and a chunk written by
another engine is never reused. A chunk file whose rows are not those its trials give (a key
missing or extra, an identity column that is not the trial's, a metric of the wrong type or not
finite: :func:`~pter_lab.study.trials.row_problem`) is run again, and stderr says so. A
rerun skips every chunk already there (on the batch engine also the chunks of its earlier
chunkings, where they cover a chunk), and Ctrl-C loses only the chunks still running.

Executors: in this process (default); ``workers=N`` starts a ``dask.distributed.LocalCluster``
of N single-threaded worker processes; ``scheduler=ADDRESS`` uses an existing Dask cluster.
Dask is imported only then (``pip install 'pter-lab[dist]'``).
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import math
import os
import re
import stat
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any, TextIO

from pter_lab.config import plain_float, show
from pter_lab.errors import InputError
from pter_lab.output_files import entry_kind
from pter_lab.physics.noise import DEFAULT_NOISE
from pter_lab.study.outputs import counted
from pter_lab.study.spec import Condition, StudySpec
from pter_lab.study.trials import DeviceFileTrial, Trial, row_problem, run_chunk

MAX_CHUNK_ROW_BYTES = 100_000
"""Largest chunk file read back: this many bytes a row (a row is about 4 KB), plus 1 MB."""
WORKER_PRELOAD = """
import logging, signal
signal.signal(signal.SIGINT, signal.SIG_IGN)
logging.getLogger("distributed.worker.state_machine").addFilter(lambda r: "CancelledError" not in r.getMessage())
logging.getLogger("distributed.worker").addFilter(lambda r: "during heartbeat" not in r.getMessage())
logging.getLogger("distributed.worker").addFilter(
    lambda r: not (str(r.msg).startswith("Compute Failed") and "InputError(" in r.getMessage()))
"""
"""Run by each worker of a ``LocalCluster`` as it starts (a Dask preload given as code): the
workers ignore SIGINT, so Ctrl-C (sent to the whole process group) reaches only this process,
which cancels the work and closes the cluster; and they do not warn of the tasks so cancelled,
nor of a heartbeat the closing scheduler no longer answers (a 40-line traceback seen once in
CI; a LocalCluster's scheduler lives in this process, so it only stops answering when this
process closes it), nor log a traceback of a task's bad input (:class:`InputError`: this process
gets it back from the task and says it in one line, as in process)."""


def make_trials(spec: StudySpec, phase: str, conditions: Sequence[Condition], users: Iterable[int]) -> list[Trial]:
    """Every (condition, path, user) trial of a phase, in that order."""
    users = list(users)
    people = {i: spec.population.user(i) for i in users}
    path_data = spec.path_data
    extra: tuple = () if spec.device_data is None else (spec.device_data,)
    make: Any = Trial if spec.device_data is None else DeviceFileTrial
    out = []
    for c in conditions:
        for pi, pfile in enumerate(spec.paths):
            for i in users:
                seed, params = people[i]
                out.append(make(phase, i, seed, params, pi, pfile, path_data[pi], c.name, c.law, c.translator,
                                c.params, spec.device_spec, spec.duration, spec.dt, spec.sensors_ideal,
                                *extra, noise=spec.noise))  # fmt: skip
    return out


BATCH_MIN_USERS = 200
"""Fewest users per chunk of one condition on the batch engine (each on every path)."""
BATCH_MIN_MEMBERS = 600
"""Fewest members per batch the chunking aims at (a condition's 200 users on 3 paths): below a
few hundred members a batch's step is mostly fixed numpy overhead (``BatchSession``)."""


def chunks(trials: Sequence[Trial], size: int, engine: str = "scalar") -> list[list[Trial]]:
    """The chunks of ``trials`` (in their order within each chunk).

    Scalar engine: consecutive users of one (phase, condition, path), at most ``size`` per
    chunk. Batch engine: consecutive users of one (phase, condition), ``max(size,
    BATCH_MIN_USERS)`` per chunk, each on every path they have trials on; blocks of one law
    with fewer than :data:`BATCH_MIN_MEMBERS` trials (a sweep's candidates on its few
    training users, the translators of a one-path study) merged until a chunk holds that many:
    the members of one batch, each with its own parameters and translator.
    """
    if engine == "batch":
        return _batch_chunks(trials, max(size, BATCH_MIN_USERS), lambda t: (t.phase, t.law),
                             lambda pairs, members: members >= BATCH_MIN_MEMBERS)  # fmt: skip
    out: list[list[Trial]] = []
    for t in trials:
        if out and len(out[-1]) < size and (out[-1][0].phase, out[-1][0].condition, out[-1][0].path_index) == (
            t.phase, t.condition, t.path_index,
        ):  # fmt: skip
            out[-1].append(t)
        else:
            out.append([t])
    return out


def _batch_chunks(trials: Sequence[Trial], users: int, key: Callable[[Trial], tuple],
                  full: Callable[[int, int], bool]) -> list[list[Trial]]:  # fmt: skip
    """Blocks of ``users`` consecutive users of one (phase, condition) on every path, the blocks
    of one ``key(trial)`` merged in order until ``full(user-conditions, trials)`` (a sweep's 9
    candidates × 40 training users on 3 paths: two batches of 5 and 4 candidates, not 9 of 120
    members nor one that leaves a second worker idle)."""
    groups: dict[tuple, dict[str, dict[int, list[Trial]]]] = {}
    cond_order: dict[str, int] = {}
    for t in trials:
        cond_order.setdefault(t.condition, len(cond_order))
        groups.setdefault(key(t), {}).setdefault(t.condition, {}).setdefault(t.user, []).append(t)
    out: list[list[Trial]] = []
    for per_cond in groups.values():
        merged: list[Trial] = []
        pairs = 0  # user-conditions in ``merged``
        for per_user in per_cond.values():
            order = list(per_user)
            for k in range(0, len(order), users):
                block = order[k : k + users]
                merged += [t for u in block for t in per_user[u]]
                pairs += len(block)
                if full(pairs, len(merged)):
                    out.append(merged)
                    merged, pairs = [], 0
        if merged:
            out.append(merged)
    return [sorted(c, key=lambda t: (cond_order[t.condition], t.path_index, t.user)) for c in out]


def chunk_id(trials: Sequence[Trial], engine: str = "scalar") -> str:
    """The chunk's file name: a hash of its trials (and of the engine, but for the scalar
    engine, whose ids are those of studies run before the engines were told apart; and of the
    noise generator, but for the default one, whose trials hash as before the field existed)."""
    data: Any = [_hashed(t) for t in trials]
    if engine != "scalar":
        data = {"engine": engine, "trials": data}
    text = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _hashed(t: Trial) -> dict:
    d = asdict(t)
    if d["noise"] == DEFAULT_NOISE:
        del d["noise"]
    return d


class Progress:
    """Progress with an ETA on stderr: a bar on a terminal, else a line every ``every`` s."""

    def __init__(self, total: int, label: str, stream: TextIO | None = None, every: float = 5.0,
                 enabled: bool = True) -> None:  # fmt: skip
        self.total = max(total, 1)
        self.label = label
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every = every
        self.enabled = enabled
        self.done = 0
        self.skipped = 0
        self.t0 = time.perf_counter()
        self._last = -1e9

    def skip(self, n: int) -> None:
        """Trials found finished on disk (they do not count toward the rate)."""
        self.skipped += n
        self.done += n

    def __call__(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        if not self.enabled or (not self.tty and now - self._last < self.every and self.done < self.total):
            return
        self._last = now
        el = now - self.t0
        run = self.done - self.skipped
        left = self.total - self.done
        eta = el / run * left if run > 0 else float("nan")
        frac = self.done / self.total
        if self.tty:
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r{self.label} [{bar:<30}] {self.done}/{self.total} trials, eta {_hms(eta)}   ")
            if self.done >= self.total:
                self.stream.write("\n")
        else:
            self.stream.write(f"{self.label}: {self.done}/{self.total} trials ({100 * frac:.0f} %), "
                              f"{el:.0f} s elapsed, eta {_hms(eta)}\n")  # fmt: skip
        self.stream.flush()


def _hms(s: float) -> str:
    if s != s:
        return "?"
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class ChunkStore:
    """Finished chunks in ``OUT/chunks``: one JSON file each, written atomically.

    A chunk file records the :func:`code_fingerprint` of the pter-lab that computed its rows and
    a checksum of them (:func:`rows_digest`). :meth:`load` takes rows of this code only: a file
    of other code (another version, an edited checkout, one written before files recorded it) is
    noted in :attr:`stale` and run again, so a folder never mixes two models' rows; a file
    whose rows do not match their checksum is damaged.

    With ``verify`` (what :func:`pter_lab.study.run.run_study` uses), :meth:`load` given the
    chunk's trials returns its rows only if each is what its trial gives
    (:func:`~pter_lab.study.trials.row_problem`); a chunk that is not is noted in
    :attr:`damaged` and run again. Without, any list of the right length is taken (a store of
    rows that are not results rows).

    Every ``*.json`` entry of the folder must be a regular file (else an :class:`InputError`
    naming it, before any work: a folder there could not be replaced by the chunk's rows).
    """

    def __init__(self, out: Path, verify: bool = False) -> None:
        self.dir = Path(out) / "chunks"
        self.verify = verify
        self.damaged: list[tuple[str, str]] = []
        """``(file name, problem)`` of each chunk file found damaged (and run again)."""
        self.stale: list[tuple[str, str]] = []
        """``(file name, the code it names)`` of each chunk file computed by other code (run again)."""
        self._created = [d for d in (*reversed(self.dir.parents), self.dir) if not d.exists()]
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            names = sorted(os.listdir(self.dir))
        except OSError as exc:
            where = exc.filename or self.dir  # the folder, or its chunks folder (a file of that name: File exists)
            raise InputError("command line", "--out", f"{out} ({where}: {exc.strerror})",
                             "a writable folder whose `chunks` is a folder") from None  # fmt: skip
        for name in names:
            if name.endswith(".json"):
                kind = entry_kind(self.dir / name)
                if kind not in ("file", "nothing"):
                    raise InputError("command line", "--out", f"{self.dir / name} ({kind})",
                                     "an output folder whose chunks/*.json are chunk files (move that away; the "
                                     "study runs its chunk again)")  # fmt: skip

    def file(self, cid: str) -> Path:
        return self.dir / f"{cid}.json"

    def remove_if_unused(self) -> None:
        """Remove the folders this store created if they are still empty (the study stopped
        before its first chunk: e.g. no scheduler at ``--scheduler``)."""
        for d in reversed(self._created):
            try:
                d.rmdir()
            except OSError:  # not empty (or not ours to remove): keep it
                return

    def load(self, cid: str, engine: str = "scalar", trials: Sequence[Trial] | None = None) -> list[dict] | None:
        """The rows of chunk ``cid`` if it was written by ``engine`` (else None: run it again);
        given its ``trials``, only if there is a row for each (and, with :attr:`verify`, each
        is what its trial gives)."""
        f = self.file(cid)
        try:
            st = os.stat(f)
        except OSError:
            return None
        if not stat.S_ISREG(st.st_mode):
            return self._damaged(f, "not a regular file")
        if trials is not None and st.st_size > 1_000_000 + MAX_CHUNK_ROW_BYTES * len(trials):
            return self._damaged(f, f"{st.st_size} bytes for {len(trials)} rows")
        try:
            data = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError) as exc:  # RecursionError: nesting too deep
            return self._damaged(f, f"not JSON ({str(exc)[:80]})")
        if not isinstance(data, dict) or not isinstance(data.get("rows"), list):
            return self._damaged(f, "not a chunk file (no list of rows)")
        if data.get("engine", "scalar") != engine:
            return None  # another engine's rows (the same bits only with the compiled kernels)
        code = data.get("code")
        if code != list(code_fingerprint()):  # rows of another model (or of code before chunks said theirs)
            self.stale.append((f.name, _code_text(code)))
            return None
        rows = data["rows"]
        if data.get("rows_sha256") != rows_digest(rows):
            return self._damaged(f, "its rows are not the ones it was written with (their checksum differs)")
        if trials is not None:
            if len(rows) != len(trials):
                return self._damaged(f, f"{len(rows)} rows for {len(trials)} trials")
            if self.verify:
                for k, (t, r) in enumerate(zip(trials, rows)):
                    problem = row_problem(t, r)
                    if problem is not None:
                        return self._damaged(f, f"row {k}: {problem}")
        return rows

    def _damaged(self, f: Path, problem: str) -> None:
        self.damaged.append((f.name, problem))
        return None

    def save(self, cid: str, rows: list[dict], wall: float, engine: str) -> None:
        f = self.file(cid)
        tmp = f.with_suffix(f".tmp{os.getpid()}")
        try:
            data = {"engine": engine, "code": list(code_fingerprint()), "wall_s": wall,
                    "rows_sha256": rows_digest(rows), "rows": rows}  # fmt: skip
            tmp.write_text(json.dumps(data), encoding="utf-8")
            os.replace(tmp, f)
        except OSError as exc:
            raise InputError("command line", "--out", str(f), f"a writable chunk file ({exc.strerror})") from None


MAX_WORKERS_WAIT_S = 86_400.0
"""Longest ``PTER_LAB_WORKERS_WAIT_S`` (s): a day."""


def workers_wait_s() -> float:
    """``PTER_LAB_WORKERS_WAIT_S`` from the environment (s; 30 where it is not set), or an
    :class:`InputError` naming the variable: a number in (0, 86400] written in ASCII."""
    text = os.environ.get("PTER_LAB_WORKERS_WAIT_S")
    if text is None:
        return 30.0
    try:
        value = plain_float(text.strip())
    except ValueError:
        value = math.nan
    if not 0.0 < value <= MAX_WORKERS_WAIT_S:  # nan too: a watchdog that never fires
        raise InputError("environment", "PTER_LAB_WORKERS_WAIT_S", show(text, 40),
                         f"a number of seconds in (0, {MAX_WORKERS_WAIT_S:g}]")  # fmt: skip
    return value


class ClusterLost(RuntimeError):
    """The Dask cluster went away mid-study (its scheduler, or every worker); the chunks that
    finished are kept, and a rerun resumes."""


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> tuple[str, str]:
    """``(version, digest)`` of the pter-lab this process runs: a SHA-256 over every module and
    bundled data file of the package (names and contents). A worker with another pter-lab (a
    changed device file, another checkout) gives rows of another model, which its chunk files
    would keep: the study compares each worker's with its own before any work."""
    import pter_lab

    root = Path(pter_lab.__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted([*root.rglob("*.py"), *root.glob("data/*.yaml")]):
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return pter_lab.__version__, h.hexdigest()[:16]


def _code_text(code: Any) -> str:
    """A :func:`code_fingerprint` as messages say it (what a chunk file holds: shown, not trusted)."""
    if code is None:
        return "no code recorded: written by a pter-lab before chunk files named theirs"
    if (isinstance(code, (list, tuple)) and len(code) == 2 and all(isinstance(c, str) for c in code)
            and re.fullmatch(r"[\w.+-]{1,40}", code[0], re.ASCII)
            and re.fullmatch(r"[0-9a-f]{1,64}", code[1])):  # fmt: skip
        return f"pter-lab {code[0]} with code {code[1]}"
    return "an unreadable code record"


def rows_digest(rows: Any) -> str:
    """SHA-256 of a chunk's rows as canonical JSON: a chunk file records it, and a file whose
    rows were changed since (an edit, a disk error that still parses) is run again."""
    return hashlib.sha256(json.dumps(rows, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _other_code(theirs: Sequence[str], mine: tuple[str, str]) -> str:
    """A worker's :func:`code_fingerprint` against this process's, as messages say it."""
    return f"{_code_text(theirs)}; this command {mine[0]} with code {mine[1]}"


def _timed_chunk(trials: list[Trial], engine: str) -> tuple[list[dict], float, tuple[str, str]]:
    """A chunk's rows, its wall time, and the :func:`code_fingerprint` of the worker that ran it
    (a worker that joined after the study's check is checked by its first result)."""
    t0 = time.perf_counter()
    rows = run_chunk(trials, engine)
    return rows, time.perf_counter() - t0, code_fingerprint()


class _SyncCancelFilter(logging.Filter):
    """Drops tornado's ERROR record of distributed's ``sync.<locals>.cancel``. When Ctrl-C
    interrupts ``sync``'s wait before its coroutine has made the future, the ``cancel`` it then
    schedules on the IO loop raises ``NameError`` (a distributed bug; nothing had started) and
    tornado logs it with a traceback, from the loop's thread, before this thread can hush
    anything. Installed on ``tornado.application`` while a Dask client is open."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "sync.<locals>.cancel" not in record.getMessage()


_SYNC_CANCEL = _SyncCancelFilter()


class _AllExitFilter(logging.Filter):
    """Drops asyncio's "Task exception was never retrieved" record of distributed's ``AllExit``:
    a chunk's result waited for with a timeout (:meth:`Executor._result`) leaves, when the study
    gives up on a dead cluster, a gather task that ends in ``AllExit`` and is reported with a
    traceback when it is collected, at any time up to the process's exit. The study has said why
    it stopped. Installed on ``asyncio`` for the rest of the process once a Dask client opened."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        return not (exc is not None and type(exc).__name__ == "AllExit")


_ALL_EXIT = _AllExitFilter()


def _unreachable(address: str) -> str | None:
    """Why a plain-TCP scheduler address (``tcp://host:port``, or ``host:port``) cannot be
    reached at all, found by one TCP connect: a refused port or an unknown host (or no address:
    a port out of range, a host that is not a name). None when a
    connection opens, or when the address is something else (another scheme, no port, a host
    that does not answer at once): the Dask Client then decides, within its timeout."""
    import socket
    from urllib.parse import urlsplit

    text = address.strip()
    try:
        u = urlsplit(text if "://" in text else "tcp://" + text)
        host, port = u.hostname, u.port
    except ValueError as exc:  # e.g. a port out of range (the Client waited out its timeout on it)
        return f"not an address: {exc}"
    if u.scheme != "tcp" or not host or port is None:
        return None
    try:
        with socket.create_connection((host, port), timeout=2.0):
            return None
    except ConnectionRefusedError:
        return f"connection refused: nothing listens at {host}:{port}"
    except socket.gaierror as exc:
        return f"unknown host {host!r}: {exc.strerror}"
    except UnicodeError:  # not a host name (an empty or 64-letter label, a byte not UTF-8: idna refuses it)
        return f"not a host name: {host!r}"
    except OSError:  # unreachable or slow: left to the Client's timeout
        return None


class Executor:
    """Where chunks run. ``map`` yields ``(index, rows, wall_s)`` as chunks finish."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None, engine: str = "scalar") -> None:
        self.engine = engine
        self._saved_levels: dict[str, int] = {}
        """Dask logger → its level before :meth:`_hush` (restored by :meth:`close`)."""
        self.workers = workers
        self.scheduler = scheduler
        self.client: Any = None
        self.cluster: Any = None
        if workers is not None or scheduler is not None:
            import importlib.util

            if self.WORKERS_WAIT_S is None:
                self.WORKERS_WAIT_S = workers_wait_s()

            if importlib.util.find_spec("distributed") is None:  # not imported yet: see _start_cluster
                raise InputError("command line", "--scheduler" if scheduler else "--workers", scheduler or workers,
                                 "dask.distributed installed (pip install 'pter-lab[dist]')")  # fmt: skip
            logging.getLogger("tornado.application").addFilter(_SYNC_CANCEL)
            logging.getLogger("asyncio").addFilter(_ALL_EXIT)  # (idempotent: a filter is added once)
            try:
                if scheduler is not None:
                    self.client = self._connect(scheduler)
                    self._check_workers(scheduler)
                else:
                    self._start_cluster(int(workers))
                    from dask.distributed import Client

                    self.client = Client(self.cluster)
            except BaseException:  # no scheduler, or Ctrl-C while the workers start: close what was
                self.close()  # started (and take the filter off again)
                raise

    CONNECT_TIMEOUT_S = 10.0
    """Longest wait for a scheduler (s): TCP connect, the Dask handshake and its first reply."""
    WORKERS_WAIT_S: float | None = None
    """How long a cluster with no worker is waited on (s), before any work and mid-study:
    ``PTER_LAB_WORKERS_WAIT_S`` in the environment (:func:`workers_wait_s`), default 30 (longer
    where workers start slowly, e.g. from a batch queue); None: read it when a cluster is used."""

    def _check_workers(self, scheduler: str) -> None:
        """Every worker of the cluster imports pter-lab and runs the same code as this process
        (:func:`code_fingerprint`); a scheduler with no worker gets :data:`WORKERS_WAIT_S` to
        see one join. Otherwise :class:`InputError` (before: a worker without pter-lab failed its
        first task and left, and the study waited for ever; one with a changed device file gave
        rows of another model, kept as chunks)."""
        expected = ("a cluster whose workers run the pter-lab this command runs (the same checkout or "
                    "wheel, with the dist extra: docs/studies.md)")  # fmt: skip
        try:
            self.client.wait_for_workers(1, timeout=self.WORKERS_WAIT_S)
        except Exception:  # TimeoutError (its class moved between Dask releases)
            raise InputError("command line", "--scheduler", f"{scheduler!r} (no worker joined within "
                             f"{self.WORKERS_WAIT_S:g} s)", expected) from None  # fmt: skip
        mine = code_fingerprint()
        try:
            theirs = self.client.run(code_fingerprint)
        except Exception as exc:  # e.g. ModuleNotFoundError: No module named 'pter_lab' (Dask wraps it)
            reason = " ".join((str(exc) if type(exc) is Exception else f"{type(exc).__name__}: {exc}").split())[:200]
            raise InputError("command line", "--scheduler", f"{scheduler!r} (a worker cannot run pter-lab: "
                             f"{reason})", expected) from None  # fmt: skip
        for addr, got in sorted(theirs.items()):
            if tuple(got) != mine:
                raise InputError("command line", "--scheduler", f"{scheduler!r} (worker {addr} runs "
                                 f"{_other_code(got, mine)})", expected) from None  # fmt: skip

    def _connect(self, scheduler: object) -> Any:
        """A Client of the Dask scheduler at ``scheduler``, or :class:`InputError` (the address
        shown with ``repr``, the cause on the same line) for anything that is not one: no answer
        (refused, or a server that accepts and never speaks Dask: an HTTP server) within
        :data:`CONNECT_TIMEOUT_S`, or any error on the way (garbage instead of the Dask protocol
        raises ``struct.error``, ``CommClosedError``, ...). Distributed bounds the TCP connect
        but not the handshake read after it, so the Client is made in a daemon thread that this
        one waits for; one given up on is closed (which ends its IO loop), and a Client made
        after all once given up on is closed by its thread: nothing keeps the process alive."""
        import threading

        expected = "the address of a running Dask scheduler (tcp://host:port)"

        def bad(reason: str) -> InputError:
            reason = " ".join(reason.split())  # one line, whatever the address or the error holds
            reason = reason if len(reason) <= 200 else reason[:197] + "..."
            return InputError("command line", "--scheduler", f"{scheduler!r} ({reason})", expected)

        if not isinstance(scheduler, str) or not scheduler.strip():
            raise InputError("command line", "--scheduler", repr(scheduler), expected)
        unreachable = _unreachable(scheduler)
        if unreachable is not None:  # at once, not after the Client's CONNECT_TIMEOUT_S of retries
            raise bad(unreachable)
        from dask.distributed import Client

        made: list = []  # the Client being made, once its __init__ starts connecting
        outcome: dict = {}
        lock = threading.Lock()

        class _Client(Client):  # records itself, to be closed if it is given up on
            def start(self, **kwargs: Any) -> None:
                made.append(self)
                super().start(**kwargs)

        def attempt() -> None:
            try:
                client = _Client(scheduler, timeout=f"{self.CONNECT_TIMEOUT_S:g}s")
            except BaseException as exc:  # every failure is reported by the caller
                with lock:
                    outcome["error"] = exc
                return
            with lock:
                if "gave up" not in outcome:
                    outcome["client"] = client
                    return
            close_made()  # too late: given up on

        def close_made() -> None:
            for c in made:
                try:
                    c.close(timeout=2)
                except BaseException:  # a half-made client: nothing to save
                    pass

        thread = threading.Thread(target=attempt, name="pter-lab: connect to the scheduler", daemon=True)
        thread.start()
        client = exc = None
        try:
            # a little beyond the Client's own timeout, so that its error (e.g. a refused
            # port's "Timed out trying to connect") is the one shown when it has one
            thread.join(self.CONNECT_TIMEOUT_S + 1.0)
        finally:
            with lock:
                client = outcome.get("client")
                if client is None:
                    outcome["gave up"] = True
                    exc = outcome.get("error")  # None: still connecting (or Ctrl-C); closing ends it
            if client is None:  # failed, timed out or Ctrl-C: close what was made, bounded too
                closer = threading.Thread(target=close_made, name="pter-lab: close the client", daemon=True)
                closer.start()
                closer.join(5.0)
        if client is not None:
            return client
        if exc is None:
            raise bad(f"no Dask scheduler answered within {self.CONNECT_TIMEOUT_S:g} s") from None
        name = type(exc).__qualname__
        module = type(exc).__module__
        name = name if module == "builtins" else f"{module}.{name}"
        raise bad(f"{name}: {exc}" if str(exc) else name) from None

    def _start_cluster(self, workers: int) -> None:
        """A LocalCluster of single-threaded worker processes that never see SIGINT: it is
        blocked in this thread from before Dask is imported until the workers are up (Dask's
        threads, started meanwhile, and the worker processes they start inherit the block; a
        Ctrl-C pressed meanwhile is delivered to this thread once they are up), and each worker
        ignores it from its preload on (:data:`WORKER_PRELOAD`; for the case Dask was imported
        before, with its threads unblocked)."""
        import signal
        import threading

        block = hasattr(signal, "pthread_sigmask") and threading.current_thread() is threading.main_thread()
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if block else None
        try:
            if block:
                # multiprocessing starts its resource tracker with SIGINT blocked, then unblocks it
                # in the thread that started it: start it here, then block again
                from multiprocessing import resource_tracker

                resource_tracker.ensure_running()
                signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            from dask.distributed import LocalCluster

            # no dashboard; the scheduler's HTTP server (health routes) on a free port, not on
            # 8787, where another cluster (a second study) would make it warn on stderr
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, scheduler_kwargs={"dashboard_address": ":0"},
                                        preload=[WORKER_PRELOAD])  # fmt: skip
        finally:
            if old is not None:
                signal.pthread_sigmask(signal.SIG_SETMASK, old)

    @property
    def where(self) -> str:
        if self.scheduler:
            return f"on the Dask cluster at {self.scheduler}"
        if self.workers:
            return f"on a Dask LocalCluster of {self.workers} worker processes"
        return "in this process"

    def map(self, work: list[list[Trial]], progress: Callable[[int], None]):
        if self.client is None:
            from pter_lab.study.trials import ENGINES

            eng = ENGINES[self.engine]()
            for i, trials in enumerate(work):
                t0 = time.perf_counter()
                rows = eng.run_chunk(trials, progress)
                yield i, rows, time.perf_counter() - t0
            return
        from dask.distributed import as_completed

        submit = self.client.submit
        futures = {submit(_timed_chunk, trials, self.engine, pure=False): i for i, trials in enumerate(work)}
        try:
            pending = as_completed(list(futures))
            self._checked = self._no_workers_since = time.monotonic()
            while not pending.is_empty():
                batch = pending.next_batch(block=False)
                if not batch:  # nothing finished: say so now and then, and watch the cluster
                    time.sleep(0.2)
                    self._watch(progress)
                    continue
                for fut in batch:
                    rows, wall, code = self._result(fut, progress)
                    mine = code_fingerprint()
                    if tuple(code) != mine:  # a worker that joined after _check_workers
                        found = f"a worker running {_other_code(code, mine)} (its chunk is not kept)"
                        raise InputError("command line", self._flag, found, "workers that run the pter-lab this "
                                         "command runs")  # fmt: skip
                    i = futures[fut]
                    progress(len(work[i]))
                    self._no_workers_since = time.monotonic()
                    yield i, rows, wall
        except BaseException:  # Ctrl-C, SIGTERM or the caller stopping: the tasks are given up
            self._hush()
            raise
        finally:  # cancel what still runs and release what finished (nothing is left on the workers)
            for fut in futures:
                fut.cancel()

    @property
    def _flag(self) -> str:
        return "--scheduler" if self.scheduler else "--workers"

    def _watch(self, progress: Callable[[int], None]) -> None:
        """While nothing finishes: a progress line now and then, and :class:`ClusterLost` once
        the cluster has had no worker for :data:`WORKERS_WAIT_S` (or its scheduler is gone)."""
        progress(0)
        now = time.monotonic()
        if now - self._checked < 2.0:
            return
        self._checked = now
        try:
            workers = len(self.client.scheduler_info().get("workers", {}))
        except Exception as exc:  # the scheduler went away
            raise ClusterLost(f"lost the Dask scheduler ({type(exc).__name__})") from None
        if workers:
            self._no_workers_since = now
        elif now - self._no_workers_since > self.WORKERS_WAIT_S:
            raise ClusterLost(f"the Dask cluster has had no worker for {self.WORKERS_WAIT_S:g} s (they left or died)")

    def _result(self, fut: Any, progress: Callable[[int], None]) -> Any:
        """A finished chunk's result, watched (a result held by a worker that died is computed
        again, which waits for a worker); its task's own error as it is (an InputError, a bug),
        but a cancelled future or a closed connection (the scheduler gone) as :class:`ClusterLost`."""
        from distributed.comm.core import CommClosedError

        while True:
            try:
                return fut.result(timeout=1.0)
            except (CommClosedError, ConnectionError) as exc:
                raise ClusterLost(f"lost the Dask scheduler ({type(exc).__name__})") from None
            except Exception as exc:
                name = type(exc).__name__
                if "Timeout" in name:  # not yet: the result is being computed again
                    self._watch(progress)
                    continue
                if isinstance(exc, ImportError):  # a worker that joined late, without pter-lab
                    raise InputError("command line", self._flag, f"a worker that cannot run pter-lab ({name}: {exc})",
                                     "workers that run the pter-lab this command runs") from None  # fmt: skip
                if "Cancelled" in name:  # FutureCancelledError: "... cancelled for reason: X. ..."
                    text = str(exc)
                    why = text.split("reason: ", 1)[1].split(".")[0].split()[0] if "reason: " in text else name
                    raise ClusterLost(f"lost the Dask scheduler ({why})") from None
                raise

    # what Dask logs of work given up or of closing (a Ctrl-C's cancelled tasks: "Couldn't gather
    # keys ... forgotten" at ERROR; on a busy machine a worker that took > 4 s to exit; a closing
    # worker that held a result): the work is done or given up, and the study says which itself
    _DASK_LOGGERS = ("distributed.scheduler", "distributed.nanny", "distributed.client", "distributed.worker",
                     "distributed.core")  # fmt: skip

    def _hush(self) -> None:
        """Silence :data:`_DASK_LOGGERS` until :meth:`close` has closed the cluster."""
        for name in self._DASK_LOGGERS:
            lg = logging.getLogger(name)
            self._saved_levels.setdefault(name, lg.level)
            lg.setLevel(logging.CRITICAL)

    def close(self) -> None:
        self._hush()
        try:
            if self.client is not None:
                self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            for name, level in self._saved_levels.items():
                logging.getLogger(name).setLevel(level)
            self._saved_levels.clear()
            logging.getLogger("tornado.application").removeFilter(_SYNC_CANCEL)


def _cost(trials: Sequence[Trial]) -> float:
    """Expected CPU time of a chunk, in session-steps of an ordinary law."""
    from pter_lab.control import LAWS

    return sum(round(t.duration / t.dt) * LAWS[t.law].step_cost for t in trials)


def run_trials(trials: list[Trial], store: ChunkStore, executor: Executor, chunk: int, label: str,
               show_progress: bool = True) -> tuple[list[dict], dict]:  # fmt: skip
    """Run (or load) every chunk; returns (rows in trial order, timing figures)."""
    engine = executor.engine
    work = chunks(trials, chunk, engine)
    ids = [chunk_id(c, engine) for c in work]
    done: dict[int, list[dict]] = {}
    for i, cid in enumerate(ids):
        rows = store.load(cid, engine, work[i])
        if rows is not None:
            done[i] = rows
    # the costliest chunks first (steps × the law's relative step cost), so that two workers do
    # not end on one slow chunk; the rows do not depend on the order
    todo = sorted((i for i in range(len(work)) if i not in done), key=lambda i: -_cost(work[i]))
    # the main phase's label is the command's own name ("pter-lab study: study: …" said it twice)
    who = "pter-lab study" if label == "study" else f"pter-lab study: {label}"
    if store.damaged:
        name, problem = store.damaged[0]
        more = f" (and {len(store.damaged) - 1} more)" if len(store.damaged) > 1 else ""
        print(f"{who}: damaged chunk file {store.dir / name}{more}: {problem}; running "
              f"{'it' if not more else 'them'} again", file=sys.stderr)  # fmt: skip
        store.damaged.clear()
    if store.stale:
        n = len(store.stale)
        print(f"{who}: {counted(n, 'chunk file')} in {store.dir} computed by other code "
              f"({store.stale[0][1]}; this is {_code_text(code_fingerprint())}): running "
              f"{'it' if n == 1 else 'them'} again", file=sys.stderr)  # fmt: skip
        store.stale.clear()
    prog = Progress(len(trials), label, enabled=show_progress)
    prog.skip(sum(len(work[i]) for i in done))
    wall_chunks = 0.0
    t0 = time.perf_counter()
    for j, rows, wall in executor.map([work[i] for i in todo], prog):
        i = todo[j]
        store.save(ids[i], rows, wall, executor.engine)
        done[i] = rows
        wall_chunks += wall
    where = {id(t): k for k, t in enumerate(trials)}
    out: list[dict] = [{}] * len(trials)
    for i, c in enumerate(work):
        for t, r in zip(c, done[i], strict=True):
            out[where[id(t)]] = r
    steps = sum(round(t.duration / t.dt) for i in todo for t in work[i])
    timing = {"chunks": len(work), "chunks_run": len(todo), "chunks_reused": len(work) - len(todo),
              "trials_run": sum(len(work[i]) for i in todo), "wall_s": time.perf_counter() - t0,
              "chunk_wall_s": wall_chunks, "session_steps": steps}  # fmt: skip
    return out, timing
