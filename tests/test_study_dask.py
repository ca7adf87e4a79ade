"""pter-lab study on Dask: a real LocalCluster of 2 worker processes (and the same cluster
reached by its scheduler address) gives a results CSV identical to the in-process run's; an
address where no Dask scheduler answers (nothing listening, a server that never replies, one that
sends garbage) is bad input: one line, exit 2, in bounded time, nothing left running."""

from __future__ import annotations

import contextlib
import functools
import http.server
import os
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from pter_lab.cli import main

distributed = pytest.importorskip("distributed")

REPO = Path(__file__).resolve().parent.parent


def test_local_cluster_and_scheduler_address_give_the_in_process_results(tmp_path):
    study = {
        "version": 1,
        "name": "dask",
        "paths": [str(REPO / "paths" / "offset_circle.yaml"), str(REPO / "paths" / "base_arc.yaml")],
        "users": 3,
        "duration": 0.2,
        "chunk": 2,
        "conditions": [{"law": "free"}, {"law": "impedance"}],
        "baseline": "free",
        "sweep": {"law": "impedance", "grid": {"stiffness": [1000, 3000]}, "train_fraction": 0.34},
    }
    f = tmp_path / "dask.yaml"
    f.write_text(yaml.safe_dump(study), encoding="utf-8")
    assert main(["study", str(f), "--out", str(tmp_path / "here"), "--quiet"]) == 0
    assert main(["study", str(f), "--out", str(tmp_path / "local"), "--workers", "2", "--quiet"]) == 0
    here = (tmp_path / "here" / "results.csv").read_bytes()
    assert (tmp_path / "local" / "results.csv").read_bytes() == here
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        assert main(["study", str(f), "--out", str(tmp_path / "remote"), "--scheduler", c.scheduler_address,
                     "--quiet"]) == 0  # fmt: skip
        with distributed.Client(c) as client:
            assert len(client.scheduler_info()["workers"]) == 2
    assert (tmp_path / "remote" / "results.csv").read_bytes() == here



def test_two_studies_at_once_say_nothing_about_ports(tmp_path):
    """The scheduler's HTTP server of a local cluster binds a free port: with 8787 taken (as by a
    second study's cluster), a study on local workers still writes nothing to stderr."""
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"version": 1, "paths": [str(REPO / "paths" / "base_arc.yaml")], "users": 1,
                                 "duration": 0.01, "conditions": [{"law": "free"}]}), encoding="utf-8")  # fmt: skip
    with contextlib.ExitStack() as stack:
        holder = stack.enter_context(socket.socket())
        with contextlib.suppress(OSError):  # if 8787 is taken already, it is taken
            holder.bind(("", 8787))
            holder.listen()
        cmd = [sys.executable, "-m", "pter_lab.cli", "study", str(f), "--out", str(tmp_path / "o"), "--workers", "1",
               "--quiet"]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == "", proc.stderr

def test_unreachable_scheduler_is_bad_input(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"version": 1, "paths": [str(REPO / "paths" / "base_arc.yaml")], "users": 1,
                                 "duration": 0.01, "conditions": [{"law": "free"}]}), encoding="utf-8")  # fmt: skip
    assert main(["study", str(f), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9", "--quiet"]) == 2
    # refused: said at once (one TCP connect), not after the Dask Client's 10 s of retries
    assert "--scheduler: found 'tcp://127.0.0.1:9' (connection refused: nothing listens at 127.0.0.1:9)" in (
        capsys.readouterr().err)  # fmt: skip
    assert sorted(os.listdir(tmp_path)) == ["s.yaml"]  # bad input, before any work: no empty output folder left
    (tmp_path / "o" / "chunks").mkdir(parents=True)
    (tmp_path / "o" / "chunks" / "keep.json").write_text("{}", encoding="utf-8")
    assert main(["study", str(f), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9", "--quiet"]) == 2
    assert os.listdir(tmp_path / "o" / "chunks") == ["keep.json"]  # an existing folder is the user's: kept


@pytest.mark.parametrize(("address", "reason"), [
    ("127.0.0.1:9", "connection refused: nothing listens at 127.0.0.1:9"),
    ("tcp://no-such-host.invalid:8786", "unknown host 'no-such-host.invalid'"),
    ("tls://127.0.0.1:9", None),  # another scheme: the Client decides
    ("tcp://127.0.0.1", None),  # no port (Dask's default): the Client decides
    ("tcp://127.0.0.1:99999", "not an address: Port out of range"),  # said at once (the Client waited 10 s)
    # not host names (idna refuses them: they raised UnicodeError, a traceback and exit 1)
    ("tcp://a..b:8786", "not a host name: 'a..b'"),
    ("tcp://" + "a" * 64 + ".example:8786", "not a host name: 'aaaa"),
    ("tcp://\udcff:8786", "not a host name: '\\udcff'"),  # a byte not UTF-8 on the command line
])  # fmt: skip
def test_unreachable_tells_refused_ports_and_unknown_hosts(address, reason):
    from pter_lab.study.runner import _unreachable

    got = _unreachable(address)
    assert (got is None) if reason is None else (got is not None and got.startswith(reason)), got


def test_unreachable_is_none_for_a_listening_port():
    from pter_lab.study.runner import _unreachable

    with contextlib.closing(socket.socket()) as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        assert _unreachable(f"tcp://127.0.0.1:{s.getsockname()[1]}") is None


# -- a server that is not a Dask scheduler ---------------------------------------------------------
BOUND_S = 30.0
"""Longest a refused connection may take, start to exit (the timeout is 10 s; a loaded machine)."""

JUNK = struct.pack("Q", 1) + struct.pack("Q", 2**40) + b"x" * 1000
"""What the garbage server sends: a frame count, an absurd frame length, filler."""


def _study(tmp_path: Path) -> Path:
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"version": 1, "paths": [str(REPO / "paths" / "base_arc.yaml")], "users": 1,
                                 "duration": 0.01, "conditions": [{"law": "free"}]}), encoding="utf-8")  # fmt: skip
    return f


@contextlib.contextmanager
def _tcp_server(greeting: bytes):
    """A TCP server on 127.0.0.1 that accepts every connection, sends ``greeting`` (maybe
    nothing) and then keeps it open, never answering; yields its port."""
    lsock = socket.socket()
    lsock.bind(("127.0.0.1", 0))
    lsock.listen()
    lsock.settimeout(0.1)
    conns: list[socket.socket] = []
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            try:
                conn, _ = lsock.accept()
            except OSError:  # the accept timeout: look at stop again
                continue
            conns.append(conn)
            with contextlib.suppress(OSError):
                conn.sendall(greeting)

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        yield lsock.getsockname()[1]
    finally:
        stop.set()
        t.join(5)
        for c in [*conns, lsock]:
            c.close()


@contextlib.contextmanager
def _http_server(root: Path):
    """``python -m http.server`` in a thread: it reads Dask's handshake as an unfinished request."""
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(root))
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    try:
        yield srv.server_address[1]
    finally:
        srv.shutdown()
        srv.server_close()
        t.join(5)


def _server(kind: str, tmp_path: Path):
    if kind == "http":
        return _http_server(tmp_path)
    return _tcp_server(JUNK if kind == "garbage" else b"")


def _one_scheduler_error(err: str, address: str) -> str:
    lines = err.strip().splitlines()
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith(f"pter-lab: error: command line: --scheduler: found {address!r} ("), line
    assert line.endswith("expected the address of a running Dask scheduler (tcp://host:port)"), line
    return line


@pytest.mark.parametrize("kind", ["silent", "http", "garbage"])
def test_a_server_that_is_not_a_dask_scheduler_is_bad_input_in_bounded_time(tmp_path, kind):
    """In a child process, to check it exits (a hung connection kept it alive forever) and
    within the bound: the handshake read after the TCP connect had no timeout of its own."""
    f = _study(tmp_path)
    with _server(kind, tmp_path) as port:
        address = f"tcp://127.0.0.1:{port}"
        cmd = [sys.executable, "-m", "pter_lab.cli", "study", str(f), "--out", str(tmp_path / "o"),
               "--scheduler", address, "--quiet"]  # fmt: skip
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=BOUND_S, cwd=REPO)
        except subprocess.TimeoutExpired as exc:
            pytest.fail(f"no exit within {BOUND_S:g} s; stderr so far: {exc.stderr!r}")
    assert proc.returncode == 2, proc.stderr
    line = _one_scheduler_error(proc.stderr, address)
    if kind == "garbage":
        assert "(struct.error: " in line, line
    else:
        assert "(no Dask scheduler answered within 10 s)" in line, line
    assert not (tmp_path / "o" / "results.csv").exists()


@pytest.mark.parametrize("kind", ["silent", "garbage"])
def test_a_connection_given_up_on_leaves_nothing_running(tmp_path, capsys, monkeypatch, kind):
    """In process, with a 1 s timeout: no thread of the attempt (its own, the Client's IO loop)
    outlives the error."""
    from pter_lab.study.runner import Executor

    monkeypatch.setattr(Executor, "CONNECT_TIMEOUT_S", 1.0)
    f = _study(tmp_path)
    with _server(kind, tmp_path) as port:
        before = set(threading.enumerate())
        address = f"tcp://127.0.0.1:{port}"
        assert main(["study", str(f), "--out", str(tmp_path / "o"), "--scheduler", address, "--quiet"]) == 2
        line = _one_scheduler_error(capsys.readouterr().err, address)
        assert ("within 1 s" in line) == (kind == "silent"), line
        deadline = time.monotonic() + 10
        while (left := [t for t in threading.enumerate() if t not in before and t.is_alive()]) and \
                time.monotonic() < deadline:  # fmt: skip
            time.sleep(0.05)
        assert not left, left


def test_an_address_with_a_newline_is_shown_quoted_on_one_line(tmp_path, capsys):
    address = "tcp://127.0.0.1:1\nX"
    f = _study(tmp_path)
    assert main(["study", str(f), "--out", str(tmp_path / "o"), "--scheduler", address, "--quiet"]) == 2
    line = _one_scheduler_error(capsys.readouterr().err, address)
    assert "'tcp://127.0.0.1:1\\nX'" in line, line


def test_work_given_up_on_a_cluster_is_not_logged_and_the_loggers_come_back():
    """A Ctrl-C cancels the tasks still out; the scheduler then logs "Couldn't gather keys ...
    forgotten" at ERROR (seen on a loaded machine, a second stderr line after the study's own).
    Dask's loggers are silent from the interruption until the cluster is closed, then restored."""
    import logging

    from pter_lab.config import Fields
    from pter_lab.study.runner import Executor, make_trials
    from pter_lab.study.spec import StudySpec
    from tests.test_study_hardening import tiny

    spec = StudySpec.from_fields(Fields(tiny(users=4), "s.yaml"))
    work = [[t] for t in make_trials(spec, "main", spec.conditions, range(4))]
    watched = [logging.getLogger(n) for n in Executor._DASK_LOGGERS]
    before = [lg.level for lg in watched]
    ex = Executor(workers=1)
    try:
        results = ex.map(work, lambda n: None)
        next(results)
        results.close()  # the consumer stops, as on Ctrl-C: the rest is cancelled
        assert all(lg.level == logging.CRITICAL for lg in watched)
    finally:
        ex.close()
    assert [lg.level for lg in watched] == before


def test_tornados_record_of_distributeds_sync_cancel_is_dropped_while_a_client_is_open():
    """Ctrl-C during distributed's ``sync`` wait, before its coroutine made the future, makes
    the ``cancel`` it schedules raise NameError on the IO loop; tornado logs that at ERROR from
    the loop's thread (seen once in CI as a 10-line traceback under the study's one line). The
    record is dropped while a client is open, other tornado records pass, and closing removes
    the filter."""
    import logging

    from pter_lab.study.runner import _SYNC_CANCEL, Executor

    tornado = logging.getLogger("tornado.application")

    def record(msg: str) -> logging.LogRecord:
        return logging.LogRecord("tornado.application", logging.ERROR, "ioloop.py", 756, msg, None, None)

    ex = Executor(workers=1)
    try:
        assert _SYNC_CANCEL in tornado.filters
        cancel = "Exception in callback functools.partial(<function sync.<locals>.cancel at 0x7fd77c477600>)"
        assert not tornado.filter(record(cancel))
        assert tornado.filter(record("Exception in callback functools.partial(<function other at 0x1>)"))
    finally:
        ex.close()
    assert _SYNC_CANCEL not in tornado.filters
    assert tornado.filter(record(cancel))


def test_a_refused_scheduler_leaves_no_filter_behind():
    """An Executor whose scheduler does not answer is bad input, and closes what it began: the
    tornado filter it installed for the client's lifetime is taken off again."""
    import logging

    from pter_lab.errors import InputError
    from pter_lab.study.runner import _SYNC_CANCEL, Executor

    with contextlib.closing(socket.socket()) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # bound, not listening: refused
        with pytest.raises(InputError):
            Executor(scheduler=f"tcp://127.0.0.1:{port}")
    assert _SYNC_CANCEL not in logging.getLogger("tornado.application").filters


def test_worker_preload_drops_the_closing_schedulers_heartbeat_error_only():
    """A LocalCluster worker whose heartbeat meets the closing scheduler (after a Ctrl-C) logs
    a 40-line traceback at ERROR, seen once in CI under the study's one line: the workers'
    preload drops that record and no other of ``distributed.worker``."""
    from pter_lab.study.runner import WORKER_PRELOAD

    check = WORKER_PRELOAD + """
lg = logging.getLogger("distributed.worker")
rec = lambda m: logging.LogRecord("distributed.worker", logging.ERROR, "worker.py", 1, m, None, None)
assert not lg.filter(rec("Failed to communicate with scheduler during heartbeat."))
assert lg.filter(rec("Compute Failed"))
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


_BAD_TRIAL = """
import sys
from pter_lab.errors import InputError
from pter_lab.study.runner import Executor, make_trials
from pter_lab.study.spec import Condition, StudySpec
spec = StudySpec.from_yaml(sys.argv[1])
# a trial the study file could not give (its spec refuses a fraction): bad input met in a task
bad = Condition("bad", "predictive", "cone", (("horizon_steps", 2.5),))
ex = Executor(1, None, "scalar")
try:
    list(ex.map([make_trials(spec, "main", [bad], [0])], lambda n: None))
except InputError as err:
    print(err)
finally:
    ex.close()
"""


def test_a_tasks_bad_input_comes_back_in_one_line(tmp_path):
    """An InputError raised in a worker reaches the study as itself; the worker does not log
    Dask's "Compute Failed" traceback of it."""
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"version": 1, "paths": [str(REPO / "paths" / "base_arc.yaml")], "users": 1,
                                 "duration": 0.01, "conditions": [{"law": "free"}]}), encoding="utf-8")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", _BAD_TRIAL, str(f)], capture_output=True, text=True, timeout=120,
                          cwd=REPO)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "horizon_steps: found 2.5, expected an integer" in proc.stdout, proc.stdout
    assert proc.stderr.strip() == "", proc.stderr


# -- a real `dask scheduler` and `dask worker`s, as on a cluster -------------------------------------------
_DASK = Path(sys.executable).parent / "dask"
_BLOCKER = '''"""A worker preload: this worker cannot import pter_lab (a machine where it is not installed)."""
import sys


class _Block:
    def find_spec(self, name, path=None, target=None):
        if name == "pter_lab" or name.startswith("pter_lab."):
            raise ModuleNotFoundError(f"No module named {name!r}")


sys.meta_path.insert(0, _Block())
'''


@contextlib.contextmanager
def _cluster(tmp_path: Path, workers: list[dict]):
    """A `dask scheduler` and one `dask worker` per entry of ``workers`` (extra env, args), each a
    process group of its own; yields the scheduler's address; everything is killed after."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(subprocess.Popen([str(_DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      start_new_session=True))  # fmt: skip
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=1):
                break
            time.sleep(0.2)
        for w in workers:
            env = {**os.environ, **w.get("env", {})}
            procs.append(subprocess.Popen([str(_DASK), "worker", addr, "--nthreads", "1", *w.get("args", [])],
                                          env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                          start_new_session=True))  # fmt: skip
        if workers:
            with distributed.Client(addr, timeout="20s") as c:
                c.wait_for_workers(len(workers), timeout=60)
        yield addr, procs
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, 9)
            p.wait(10)


def _tiny_study(tmp_path: Path, users: int = 1, duration: float = 0.01) -> Path:
    f = tmp_path / "s.yaml"
    study = {"version": 1, "paths": [str(REPO / "paths" / "base_arc.yaml")], "users": users, "duration": duration,
             "chunk": 1, "conditions": [{"law": "free"}, {"law": "damping"}]}  # fmt: skip
    f.write_text(yaml.safe_dump(study), encoding="utf-8")
    return f


@pytest.mark.skipif(not _DASK.exists(), reason="no `dask` command next to this Python")
def test_a_scheduler_with_no_worker_is_bad_input(tmp_path, capsys, monkeypatch):
    from pter_lab.study.runner import Executor

    monkeypatch.setattr(Executor, "WORKERS_WAIT_S", 2.0)
    with _cluster(tmp_path, []) as (addr, _):
        assert main(["study", str(_tiny_study(tmp_path)), "--out", str(tmp_path / "o"), "--scheduler", addr,
                     "--quiet"]) == 2  # fmt: skip  (before: it waited for ever, saying nothing)
    assert f"--scheduler: found '{addr}' (no worker joined within 2 s), expected a cluster whose workers run the " \
           "pter-lab this command runs" in capsys.readouterr().err


def _other_pter_lab(tmp_path: Path) -> Path:
    """A folder holding a copy of pter_lab whose bundled device differs (m11 0.061, not 0.060)."""
    import shutil

    other = tmp_path / "other"
    shutil.copytree(REPO / "pter_lab", other / "pter_lab", ignore=shutil.ignore_patterns("__pycache__", "*.nb[ic]"))
    dev = other / "pter_lab" / "data" / "pter.yaml"
    dev.write_text(dev.read_text().replace("m11: 0.060", "m11: 0.061"), encoding="utf-8")
    return other


@pytest.mark.skipif(not _DASK.exists(), reason="no `dask` command next to this Python")
def test_a_worker_without_pter_lab_or_with_other_code_is_bad_input(tmp_path, capsys):
    # without pter-lab a worker failed its first task and left: the study waited for ever
    blocker = tmp_path / "blocker.py"
    blocker.write_text(_BLOCKER, encoding="utf-8")
    with _cluster(tmp_path, [{"args": ["--preload", str(blocker)]}]) as (addr, _):
        assert main(["study", str(_tiny_study(tmp_path)), "--out", str(tmp_path / "o"), "--scheduler", addr,
                     "--quiet"]) == 2  # fmt: skip
    assert "(a worker cannot run pter-lab: ModuleNotFoundError(\"No module named 'pter_lab'\"))" in (
        capsys.readouterr().err)  # fmt: skip
    # another pter-lab (here a copy whose device file differs: rows of another model, kept as chunks)
    other = _other_pter_lab(tmp_path)
    with _cluster(tmp_path, [{"env": {"PYTHONPATH": str(other)}}]) as (addr, _):
        assert main(["study", str(_tiny_study(tmp_path)), "--out", str(tmp_path / "o"), "--scheduler", addr,
                     "--quiet"]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "runs pter-lab 0.1.0 with code" in err and "; this command 0.1.0 with code" in err
    assert not (tmp_path / "o" / "chunks").exists() or not os.listdir(tmp_path / "o" / "chunks")


@pytest.mark.skipif(not _DASK.exists(), reason="no `dask` command next to this Python")
@pytest.mark.parametrize(("killed", "said"), [
    (0, "pter-lab study: lost the Dask scheduler ("),  # (before: a 25-line traceback, exit 1)
    # a chunk's result held by the dead worker was waited for, for ever, saying nothing
    (1, "pter-lab study: the Dask cluster has had no worker for 3 s (they left or died)"),
], ids=["scheduler", "every worker"])  # fmt: skip
def test_a_cluster_lost_mid_study_is_one_line_and_keeps_the_chunks(tmp_path, killed, said):
    f = _tiny_study(tmp_path, users=6, duration=0.3)
    out = tmp_path / "o"
    with _cluster(tmp_path, [{}]) as (addr, procs):
        cmd = [sys.executable, "-m", "pter_lab.cli", "study", str(f), "--out", str(out), "--scheduler", addr]
        run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "PTER_LAB_WORKERS_WAIT_S": "3"})  # fmt: skip
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not ((out / "chunks").is_dir() and os.listdir(out / "chunks")):
            time.sleep(0.05)  # the first chunk is in
        os.killpg(procs[killed].pid, 9)  # the scheduler, or the worker and its nanny
        _, err = run.communicate(timeout=120)
    assert run.returncode == 1 and "Traceback" not in err, err
    assert said in err and "finished chunks are kept in" in err, err
    assert os.listdir(out / "chunks")


@pytest.mark.skipif(not _DASK.exists(), reason="no `dask` command next to this Python")
def test_a_worker_with_other_code_that_joins_mid_study_is_caught_by_its_first_chunk(tmp_path):
    f = _tiny_study(tmp_path, users=10, duration=8.0)  # ~12 s of chunks: the late worker gets some
    out = tmp_path / "o"
    other = _other_pter_lab(tmp_path)
    with _cluster(tmp_path, [{}]) as (addr, procs):
        cmd = [sys.executable, "-m", "pter_lab.cli", "study", str(f), "--out", str(out), "--scheduler", addr]
        run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not ((out / "chunks").is_dir() and os.listdir(out / "chunks")):
            time.sleep(0.05)  # past the check: the study runs
        late = subprocess.Popen([str(_DASK), "worker", addr, "--nthreads", "1"], env={**os.environ, "PYTHONPATH":
                                str(other)}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)  # fmt: skip
        procs.append(late)
        with distributed.Client(addr, timeout="20s") as c:
            c.wait_for_workers(2, timeout=60)
        os.killpg(procs[1].pid, 9)  # the good worker: what is left runs on the late one
        _, err = run.communicate(timeout=120)
    assert run.returncode == 2 and "Traceback" not in err, err
    assert "--scheduler: found a worker running pter-lab 0.1.0 with code" in err and "(its chunk is not kept)" in err
