"""Running a study: trials in chunks, kept on disk as they finish, in process or on Dask.

The work is cut into chunks. On the scalar engine a chunk is one condition on one path for up
to ``chunk`` consecutive users. On the batch engine a chunk is one condition on *every* path
for at least :data:`BATCH_MIN_USERS` (or ``chunk``, if larger) consecutive users, so one
``BatchSession`` steps them all (its cost per step is mostly fixed numpy overhead below a
few hundred members). Rows never depend on the chunking: every seed belongs to a user, and a
batch member's numbers do not depend on the other members (``tests/batch/test_batch_membership.py``).

Each finished chunk is written to ``OUT/chunks/<hash>.json`` (the hash is of the chunk's
trials, and for an engine other than the scalar one of the engine's name too, so a changed
study never reuses a stale chunk and the scalar chunk ids of existing studies stay as they
were); the file records the engine, and a chunk written by another engine is never reused. A
rerun skips every chunk already there (on the batch engine also the one-path chunks it wrote
before its chunks held every path, where they cover a chunk), and Ctrl-C loses only the chunks
still running.

Executors: in this process (default); ``workers=N`` starts a ``dask.distributed.LocalCluster``
of N single-threaded worker processes; ``scheduler=ADDRESS`` uses an existing Dask cluster.
Dask is imported only then (``pip install 'pter-lab[dist]'``).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any, TextIO

from pter_lab.errors import InputError
from pter_lab.study.spec import Condition, StudySpec
from pter_lab.study.trials import Trial, freeze, run_chunk


def make_trials(spec: StudySpec, phase: str, conditions: Sequence[Condition], users: Iterable[int]) -> list[Trial]:
    """Every (condition, path, user) trial of a phase, in that order."""
    from pter_lab.paths import load_path

    users = list(users)
    people = {i: spec.population.user(i) for i in users}
    path_data = [freeze(load_path(p).to_dict()) for p in spec.paths]
    out = []
    for c in conditions:
        for pi, pfile in enumerate(spec.paths):
            for i in users:
                seed, params = people[i]
                out.append(Trial(phase, i, seed, params, pi, pfile, path_data[pi], c.name, c.law, c.translator,
                                 c.params, spec.device_spec, spec.duration, spec.dt, spec.sensors_ideal))  # fmt: skip
    return out


BATCH_MIN_USERS = 200
"""Fewest users per chunk on the batch engine (times the number of paths: its batch size)."""


def chunks(trials: Sequence[Trial], size: int, engine: str = "scalar") -> list[list[Trial]]:
    """The chunks of ``trials`` (in their order within each chunk).

    Scalar engine: consecutive users of one (phase, condition, path), at most ``size`` per
    chunk. Batch engine: consecutive users of one (phase, condition), ``max(size,
    BATCH_MIN_USERS)`` per chunk, each on every path they have trials on.
    """
    if engine == "batch":
        return _batch_chunks(trials, max(size, BATCH_MIN_USERS))
    out: list[list[Trial]] = []
    for t in trials:
        if out and len(out[-1]) < size and (out[-1][0].phase, out[-1][0].condition, out[-1][0].path_index) == (
            t.phase, t.condition, t.path_index,
        ):  # fmt: skip
            out[-1].append(t)
        else:
            out.append([t])
    return out


def _batch_chunks(trials: Sequence[Trial], users: int) -> list[list[Trial]]:
    groups: dict[tuple, dict[int, list[Trial]]] = {}
    for t in trials:
        groups.setdefault((t.phase, t.condition), {}).setdefault(t.user, []).append(t)
    out: list[list[Trial]] = []
    for per_user in groups.values():
        order = list(per_user)
        for k in range(0, len(order), users):
            block = set(order[k : k + users])
            out.append(sorted((t for u in block for t in per_user[u]), key=lambda t: (t.path_index, t.user)))
    return out


def chunk_id(trials: Sequence[Trial], engine: str = "scalar") -> str:
    """The chunk's file name: a hash of its trials (and of the engine, but for the scalar
    engine, whose ids are those of studies run before the engines were told apart)."""
    data: Any = [asdict(t) for t in trials]
    if engine != "scalar":
        data = {"engine": engine, "trials": data}
    text = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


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
    """Finished chunks in ``OUT/chunks``: one JSON file each, written atomically."""

    def __init__(self, out: Path) -> None:
        self.dir = Path(out) / "chunks"
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError("command line", "--out", str(out), f"a writable folder ({exc.strerror})") from None

    def file(self, cid: str) -> Path:
        return self.dir / f"{cid}.json"

    def load(self, cid: str, engine: str = "scalar") -> list[dict] | None:
        """The rows of chunk ``cid`` if it was written by ``engine`` (else None: run it again)."""
        f = self.file(cid)
        if not f.exists():
            return None
        try:
            data = json.loads(f.read_text(encoding="utf-8"))
            if data.get("engine", "scalar") != engine:
                return None  # another engine's rows (equal to round-off, not to the bit)
            return data["rows"]
        except (OSError, ValueError, KeyError, AttributeError):
            return None  # a damaged chunk is run again

    def save(self, cid: str, rows: list[dict], wall: float, engine: str) -> None:
        f = self.file(cid)
        tmp = f.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(json.dumps({"engine": engine, "wall_s": wall, "rows": rows}), encoding="utf-8")
        os.replace(tmp, f)


def _timed_chunk(trials: list[Trial], engine: str) -> tuple[list[dict], float]:
    t0 = time.perf_counter()
    rows = run_chunk(trials, engine)
    return rows, time.perf_counter() - t0


class Executor:
    """Where chunks run. ``map`` yields ``(index, rows, wall_s)`` as chunks finish."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None, engine: str = "scalar") -> None:
        self.engine = engine
        self.workers = workers
        self.scheduler = scheduler
        self.client: Any = None
        self.cluster: Any = None
        if workers is not None or scheduler is not None:
            try:
                from dask.distributed import Client, LocalCluster
            except ImportError:
                raise InputError("command line", "--scheduler" if scheduler else "--workers", scheduler or workers,
                                 "dask.distributed installed (pip install 'pter-lab[dist]')") from None  # fmt: skip
            if scheduler is not None:
                try:
                    self.client = Client(scheduler, timeout="10s")
                except (OSError, TimeoutError) as exc:
                    raise InputError("command line", "--scheduler", scheduler,
                                     f"the address of a running Dask scheduler ({exc})") from None  # fmt: skip
            else:
                self.cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                            dashboard_address=None)  # fmt: skip
                self.client = Client(self.cluster)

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
            for fut in as_completed(list(futures)):
                rows, wall = fut.result()
                i = futures[fut]
                progress(len(work[i]))
                yield i, rows, wall
        finally:
            for fut in futures:
                if not fut.done():
                    fut.cancel()

    def close(self) -> None:
        import logging

        # on a busy machine the nanny warns that a worker took > 4 s to exit; the work is done
        nanny = logging.getLogger("distributed.nanny")
        level = nanny.level
        nanny.setLevel(logging.ERROR)
        try:
            if self.client is not None:
                self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            nanny.setLevel(level)


def run_trials(trials: list[Trial], store: ChunkStore, executor: Executor, chunk: int, label: str,
               show_progress: bool = True) -> tuple[list[dict], dict]:  # fmt: skip
    """Run (or load) every chunk; returns (rows in trial order, timing figures)."""
    engine = executor.engine
    work = chunks(trials, chunk, engine)
    ids = [chunk_id(c, engine) for c in work]
    done: dict[int, list[dict]] = {}
    for i, cid in enumerate(ids):
        rows = store.load(cid, engine)
        if rows is not None and len(rows) == len(work[i]):
            done[i] = rows
    if engine == "batch" and len(done) < len(work):
        # chunks the batch engine wrote when its chunks were the scalar engine's (one path,
        # at most ``chunk`` users, ids without the engine): reused where they cover a chunk
        legacy: dict[int, dict] = {}
        for c in chunks(trials, chunk):
            rows = store.load(chunk_id(c), "batch")
            if rows is not None and len(rows) == len(c):
                legacy.update(zip(map(id, c), rows))
        for i, c in enumerate(work):
            if i not in done and all(id(t) in legacy for t in c):
                done[i] = [legacy[id(t)] for t in c]
                store.save(ids[i], done[i], 0.0, engine)
    todo = [i for i in range(len(work)) if i not in done]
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
