"""Benchmark of ``pter-lab serve``: real-time physics and scene rate with one browser watching.

Runs the browser lab in a child process exactly as ``pter-lab serve`` does (priority raised
when allowed, then ``Lab(...).start()`` on a free loopback port) playing a scripted drag (a
back-and-forth along the base arc under the impedance law), connects one headless Chromium
page, restarts the drag and measures for ``--seconds`` (20 by default):

- achieved physics rate (steps per wall-clock second) and the fraction of missed deadlines
  (steps completed later than their 1 ms slot plus the 10 ms batching budget, or dropped);
- the largest lag of the simulation behind the wall clock;
- scene updates: sent by the server's view loop, and message batches delivered to the page
  (one per websocket message, counted inside the page), and the page's animation frames;
- the page's own frame rate as the lab shows it (the page measures it and reports it back) and
  the scene update cap the server derived from it;
- CPU: the server process (``time.process_time`` in the child), the physics process (Linux
  /proc: CPU, and schedstat of its threads: running, runnable but waiting for a core), all
  chromium processes;
- the machine's load average (this benchmark itself keeps 2 cores busy), and how often the
  machine itself stalled: a bare 1 ms sleep loop in a process of its own (SCHED_FIFO where
  permitted) runs alongside and counts its wake-ups later than the lab's 11 ms budget. Those
  stalls are not the lab's: on a virtual machine whose host caps its CPU they hit every
  process, real-time class or not.

Usage::

    PYTHONPATH=. .venv/bin/python benchmarks/bench_serve.py [--seconds 20] [--law impedance]
    PYTHONPATH=. .venv/bin/python benchmarks/bench_serve.py --no-browser     # the baseline

    PYTHONPATH=. .venv/bin/python benchmarks/bench_serve.py --inputs         # hostile input
    PYTHONPATH=. .venv/bin/python benchmarks/bench_serve.py --readouts       # charts/status build cost

``--inputs`` measures the browser boundary instead, in this process with nobody watching: the
resident memory taken by a 200 MB upload fed part by part (512 KB, as the browser sends it)
through viser's own message dispatch, with the lab's upload guard and with viser's handlers
alone; how long ``pter-lab serve`` takes to refuse a bad ``--port`` / ``--host``.

Experiments: BENCH_NO_PRIORITY=1 leaves the server's priority alone; BENCH_VIEW_HZ=30 sets
the most scene updates a second; BENCH_RT=0 keeps the physics loop out of the real-time class
(SCHED_FIFO, used where permitted); ``--physics thread`` runs the physics in a thread of the server
process as before (the default is its own process); ``--ws-events`` also counts websocket
frames through Playwright.

Aim: physics at the control rate with < 0.5 % missed deadlines with one browser, scene >= 30 Hz.
The figures depend on what else the machine runs: the load average is printed with them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip

# Counted inside the page: animation frames, and the message batches viser's websocket worker
# hands to the page (one per websocket message received).
PAGE_COUNTERS = """
window.__raf = 0; window.__batches = 0;
(function f() { window.__raf++; requestAnimationFrame(f); })();
(() => {
  const W = window.Worker;
  window.Worker = class extends W {
    constructor(...args) {
      super(...args);
      this.addEventListener("message", (e) => {
        if (e.data && e.data.type === "message_batch") window.__batches++;
      });
    }
  };
})();
"""


STALL_PROBE = """
import os, sys, time
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
except (OSError, AttributeError):
    pass
t_end = time.perf_counter() + float(sys.argv[1])
last = time.perf_counter()
n = late = 0
worst = 0.0
while last < t_end:
    time.sleep(0.001)
    now = time.perf_counter()
    gap = now - last
    last = now
    n += 1
    late += gap > 0.011
    worst = max(worst, gap)
print(n, late, worst, flush=True)
"""


def start_stall_probe(seconds: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", STALL_PROBE, str(seconds)], stdout=subprocess.PIPE, text=True)


def stall_report(probe: subprocess.Popen) -> str:
    try:
        out, _ = probe.communicate(timeout=30)
        n, late, worst = out.split()
    except (subprocess.TimeoutExpired, ValueError):
        probe.kill()
        return "n/a"
    return f"{late} of {n} wake-ups of a bare 1 ms sleep loop later than 11 ms, worst {1e3 * float(worst):.1f} ms"


def write_scenario(folder: Path, law: str, duration: float = 30.0) -> Path:
    """A scripted drag: the hand goes back and forth along the base arc, wandering off it."""
    import yaml

    from pter_lab.ui.panels import lab_params

    keys = []
    for i in range(int(duration * 20) + 1):
        t = i / 20.0
        phase = 0.5 - 0.5 * math.cos(2 * math.pi * t / 10.0)  # 0 → 1 → 0 every 10 s
        ang = math.radians(30 + 120 * phase)
        r = 0.40 + 0.03 * math.sin(2 * math.pi * t / 3.7)
        keys.append({"t": round(t, 3), "at": [round(r * math.cos(ang), 5), round(r * math.sin(ang), 5)]})
    sc = {
        "version": 1,
        "name": "benchmark drag along the base arc",
        "device": "default",
        "path": str(REPO / "paths" / "base_arc.yaml"),
        # the law as the lab runs it (predictive: plan_every 2, the lab's default, not the headless 1)
        "controller": {"law": law, "translator": "cone", "params": lab_params(law, None) or {}},
        "duration": duration,
        "dt": 0.001,
        "sensors": "realistic",
        "seed": 0,
        "start": {"handle": list(keys[0]["at"])},  # a copy: a shared list would be written as a YAML anchor
        "hand": {"stiffness": 400, "damping": 6, "max_force": 40, "targets": keys},
    }
    file = folder / "bench_drag.yaml"
    file.write_text(yaml.safe_dump(sc, sort_keys=False), encoding="utf-8")
    return file


def chromium_cpu_seconds() -> float:
    """CPU time used so far by every running chromium process (Linux /proc; 0 elsewhere)."""
    if not os.path.isdir("/proc"):
        return 0.0
    total = 0.0
    tick = os.sysconf("SC_CLK_TCK")
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/stat") as fh:
                raw = fh.read()
        except OSError:
            continue
        if "chrom" not in raw[raw.find("(") + 1 : raw.rfind(")")]:
            continue
        fields = raw[raw.rfind(")") + 2 :].split()
        total += (int(fields[11]) + int(fields[12])) / tick
    return total


# -- child: the server -----------------------------------------------------------------------------------
def process_cpu_seconds(pid: int | None) -> float:
    """CPU time used so far by process ``pid`` (Linux /proc; 0 elsewhere)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            raw = fh.read()
    except (OSError, TypeError):
        return 0.0
    fields = raw[raw.rfind(")") + 2 :].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def sched_seconds(pid: int | None) -> tuple[float, float]:
    """(running, runnable-but-waiting) seconds so far, summed over the threads of process ``pid``
    (Linux schedstat)."""
    run = wait = 0.0
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except (OSError, TypeError):
        return 0.0, 0.0
    for tid in tasks:
        try:
            with open(f"/proc/{pid}/task/{tid}/schedstat") as fh:
                a, b, _ = fh.read().split()
            run, wait = run + int(a) / 1e9, wait + int(b) / 1e9
        except (OSError, ValueError):
            pass
    return run, wait


def child(scenario: str, law: str, physics: str) -> None:
    from pter_lab.ui.app import PROCESS_PRIORITY_BOOST, Lab
    from pter_lab.ui.realtime import raise_thread_priority

    # what `pter-lab serve` does (pter_lab.ui.app.serve), minus its Ctrl-C loop
    nice = raise_thread_priority(0 if os.environ.get("BENCH_NO_PRIORITY") else PROCESS_PRIORITY_BOOST)
    kw = {"view_hz": float(os.environ["BENCH_VIEW_HZ"])} if os.environ.get("BENCH_VIEW_HZ") else {}
    if os.environ.get("BENCH_RT"):
        kw["realtime_priority"] = int(os.environ["BENCH_RT"])
    lab = Lab(scenario=scenario, law=law, port=0, physics=physics, **kw).start()
    print(json.dumps({"url": lab.url, "physics_start_s": lab.runner.start_s}), flush=True)
    stop = threading.Event()

    def publish() -> None:
        while not stop.is_set():
            snap = lab.runner.snapshot
            h = snap.health
            pid = lab.runner.pid if lab.runner.mode == "process" else None
            run, wait = sched_seconds(pid)
            fps = lab.panel.slowest_page_fps()
            print(json.dumps({
                "wall": time.perf_counter(), "cpu": time.process_time(), "steps": h.steps, "missed": h.missed,
                "dropped": h.dropped, "rate": h.rate_hz, "max_lag": h.max_lag_s, "view_frames": lab.view_frames,
                "t": snap.t, "priority": lab.runner.priority, "nice": nice, "physics_cpu": process_cpu_seconds(pid),
                "physics_run": run, "physics_runq": wait, "page_fps": fps, "view_cap": lab.view_cap_hz(),
                "restarts": lab.runner.restarts, "realtime": lab.runner.realtime,
            }), flush=True)  # fmt: skip
            stop.wait(0.5)

    threading.Thread(target=publish, daemon=True).start()
    try:
        for line in sys.stdin:  # the parent says "lag-reset", or closes stdin to stop
            if line.strip() == "lag-reset":
                lab.runner.reset_max_lag()
    finally:
        stop.set()
        lab.stop()


# -- parent: the browser and the numbers ---------------------------------------------------------------------
class Server:
    """The child process and the latest statistics it published."""

    def __init__(self, scenario: Path, law: str, physics: str = "process") -> None:
        env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        self.proc = subprocess.Popen([sys.executable, __file__, "--child", str(scenario), law, physics], cwd=REPO,
                                     env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)  # fmt: skip
        self.physics_start_s: float | None = None
        self.latest: dict = {}
        self.url: str | None = None
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            if line.startswith("{"):
                d = json.loads(line)
                if "url" in d:
                    self.url = d["url"]
                    self.physics_start_s = d.get("physics_start_s")
                else:
                    self.latest = d

    def wait_url(self, timeout: float = 30.0) -> str | None:
        t_end = time.monotonic() + timeout
        while self.url is None and time.monotonic() < t_end and self.proc.poll() is None:
            time.sleep(0.05)
        return self.url

    def reset_lag(self) -> None:
        self.proc.stdin.write("lag-reset\n")
        self.proc.stdin.flush()

    def stop(self) -> None:
        self.proc.stdin.close()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def measure_without_browser(server: Server, seconds: float) -> dict:
    time.sleep(1.0)
    server.reset_lag()
    time.sleep(0.6)
    out = {"s0": dict(server.latest), "b0": chromium_cpu_seconds(), "w0": time.perf_counter()}
    time.sleep(seconds)
    out.update(s1=dict(server.latest), b1=chromium_cpu_seconds(), w1=time.perf_counter())
    return out


def measure_with_browser(server: Server, args, tmp: Path, start_probe=None) -> dict:
    from playwright.sync_api import sync_playwright

    frames: list[float] = []  # websocket frames seen by Playwright (--ws-events)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": args.width, "height": args.height})
        if args.ws_events:  # Playwright relays every frame: accurate, but costs CPU of its own
            page.on("websocket", lambda ws: ws.on("framereceived", lambda _p: frames.append(time.perf_counter())))
        page.add_init_script(PAGE_COUNTERS)
        page.goto(server.url)
        page.wait_for_selector("canvas[data-engine]", timeout=30_000)
        page.get_by_label("Law", exact=True).wait_for(timeout=30_000)
        page.wait_for_timeout(2000)  # let the first full scene settle
        page.get_by_role("button", name="Reset", exact=True).click()  # the drag starts again now
        play = page.get_by_role("button", name="Play", exact=True)  # one toggle: it says Play only while paused
        if play.count():
            play.click()
        page.wait_for_timeout(1000)
        server.reset_lag()
        page.wait_for_timeout(600)
        # (Playwright delivers events only while it is called: wait with it, never with time.sleep)
        out = {"s0": dict(server.latest), "b0": chromium_cpu_seconds(), "f0": len(frames)}
        out["r0"], out["m0"] = page.evaluate("[window.__raf, window.__batches]")
        out["w0"] = time.perf_counter()
        if start_probe is not None:
            out["probe"] = start_probe()
        page.wait_for_timeout(1000 * args.seconds)
        out["s1"] = dict(server.latest)
        out["r1"], out["m1"] = page.evaluate("[window.__raf, window.__batches]")
        out.update(f1=len(frames), w1=time.perf_counter(), b1=chromium_cpu_seconds())
        page.screenshot(path=str(tmp / "bench.png"))
        browser.close()
    return out


def report(args, m: dict, tmp: Path, server: Server) -> None:
    s0, s1 = m["s0"], m["s1"]
    wall = s1["wall"] - s0["wall"]
    span = m["w1"] - m["w0"]
    steps = s1["steps"] - s0["steps"]
    missed = s1["missed"] - s0["missed"]
    dropped = s1["dropped"] - s0["dropped"]
    cpu = (s1["cpu"] - s0["cpu"]) / wall
    pcpu = (s1["physics_cpu"] - s0["physics_cpu"]) / wall
    prun = (s1["physics_run"] - s0["physics_run"]) / wall
    pwait = (s1["physics_runq"] - s0["physics_runq"]) / wall
    load = os.getloadavg()
    who = "no browser" if args.no_browser else f"one headless Chromium page {args.width}x{args.height}"
    print(f"bench_serve: {args.seconds:g} s window, law {args.law}, {who}, physics in "
          f"{'its own process' if args.physics == 'process' else 'a thread of the server'}")  # fmt: skip
    print(f"  physics rate         {steps / wall:8.1f} steps/s (target 1000); simulated {s1['t'] - s0['t']:.2f} s "
          f"in {wall:.2f} s")  # fmt: skip
    print(f"  missed deadlines     {100 * (missed + dropped) / max(1, steps + dropped):8.3f} %  ({missed} late + "
          f"{dropped} dropped of {steps + dropped}; budget: 1 ms slot + 10 ms batching)")  # fmt: skip
    print(f"  max lag behind wall  {1e3 * s1['max_lag']:8.1f} ms")
    print(f"  scene updates sent   {(s1['view_frames'] - s0['view_frames']) / wall:8.1f} /s (server view loop; cap "
          f"at the end {s1.get('view_cap', math.nan):.0f} /s)")  # fmt: skip
    if not args.no_browser:
        print(f"  message batches      {(m['m1'] - m['m0']) / span:8.1f} /s delivered to the page "
              f"(one per websocket message)")  # fmt: skip
        if args.ws_events:
            print(f"  websocket messages   {(m['f1'] - m['f0']) / span:8.1f} /s seen by Playwright")
        print(f"  browser frames       {(m['r1'] - m['r0']) / span:8.1f} /s (requestAnimationFrame, software WebGL)")
        fps = s1.get("page_fps")
        print(f"  page fps in the lab  {fps if fps is not None else math.nan:8.1f} /s (reported by the page, last 2 s)")
    print(f"  server CPU           {100 * cpu:8.1f} % of one core (nice: process {s1.get('nice')}, "
          f"stepping thread {s1.get('priority')})")  # fmt: skip
    if args.physics == "process":
        print(f"  physics process CPU  {100 * pcpu:8.1f} % of one core (its threads: running {100 * prun:.1f} %, "
              f"runnable but waiting for a core {100 * pwait:.1f} % of the time); started in "
              f"{server.physics_start_s:.2f} s, restarts {s1.get('restarts')}; loop "
              f"{'SCHED_FIFO' if s1.get('realtime') else 'not real-time (nice only)'})")  # fmt: skip
    else:
        print("  physics              in the server process (its CPU is in the server's)")
    if not args.no_browser:
        print(f"  browser CPU          {100 * (m['b1'] - m['b0']) / span:8.1f} % of one core (all chromium processes)")
    print(f"  load average         {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    print(f"  machine stalls       {m.get('stalls', 'n/a')} (same window, about)")
    if not args.no_browser:
        print(f"  screenshot           {tmp / 'bench.png'}")


def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return math.nan


def _feed_upload(lab, uid: str, size: int, part: int = 512 * 1024) -> float:
    """Send a ``size``-byte upload of distinct parts through viser's dispatch; returns the peak
    number of bytes viser held for it (MB)."""
    from viser import _messages

    from tests.ui_helpers import dispatch

    up = lab.panel.upload._impl.uuid
    n = math.ceil(size / part)
    dispatch(lab, _messages.FileTransferStartUpload(up, uid, "big.yaml", "application/x-yaml", n, size), client_id=7)
    peak = 0
    for i in range(n - 1):  # never the last part: an upload that does not complete
        dispatch(lab, _messages.FileTransferPart(up, uid, i, os.urandom(16) + bytes(part - 16)), client_id=7)
        if i % 20 == 0:
            st = lab.server.gui._current_file_upload_states.get(uid)
            peak = max(peak, sum(len(p) for p in st["parts"].values()) if st else 0)
    return peak / 2**20


def measure_inputs() -> None:
    import gc

    from pter_lab.ui.app import Lab

    tmp = Path(tempfile.mkdtemp(prefix="pter_bench_inputs_"))
    (tmp / "paths").mkdir()
    for f in (REPO / "paths").glob("*.yaml"):
        (tmp / "paths" / f.name).write_bytes(f.read_bytes())
    size = 200 * 2**20
    lab = Lab(host="127.0.0.1", port=0, paths_dir=tmp / "paths", law="free").start()
    try:
        gc.collect()
        r0 = _rss_mb()
        peak = _feed_upload(lab, "guarded", size)
        gc.collect()
        r1 = _rss_mb()
        g = lab.uploads
        print("pter-lab serve: hostile input (this process, nobody watching)")
        print(f"  200 MB upload, guarded     held at most {peak:6.1f} MB, RSS {r0:6.1f} -> {r1:6.1f} MB "
              f"(refused at its start message: {g.refused}, parts dropped unbuffered: {g.parts_dropped})")  # fmt: skip
        ws = lab.server.gui._websock_interface  # viser's own handlers alone, for comparison
        ws.unregister_handler(g._start_msg, g._on_start)
        ws.unregister_handler(g._part_msg, g._on_part)
        ws.register_handler(g._start_msg, g._orig_start)
        ws.register_handler(g._part_msg, g._orig_part)
        peak = _feed_upload(lab, "unguarded", size)
        gc.collect()
        r2 = _rss_mb()
        print(f"  200 MB upload, viser alone held at most {peak:6.1f} MB, RSS {r1:6.1f} -> {r2:6.1f} MB "
              f"(kept until the browser disconnects; it never completes)")  # fmt: skip
    finally:
        lab.stop()
    from pter_lab.errors import InputError
    from pter_lab.ui.serve_args import check_address

    for host, port in (("127.0.0.1", 99999), ("203.0.113.7", 8080), ("no-such-host.invalid", 8080)):
        t0 = time.perf_counter()
        try:
            check_address(host, port)
        except InputError:
            pass
        print(f"  check_address({host!r}, {port}) refused in {1e3 * (time.perf_counter() - t0):6.1f} ms")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    print("  the whole command (Python start, imports, argument parsing, the check):")
    for bad in (["--port", "99999"], ["--port", "-1"], ["--host", "203.0.113.7"]):
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "pter_lab.cli", "serve", *bad], env=env, capture_output=True,
                           text=True, timeout=60)  # fmt: skip
        el = time.perf_counter() - t0
        print(f"  serve {' '.join(bad):20s} exit {r.returncode} after {el:5.2f} s: {r.stderr.strip()[:90]}")


def measure_readouts(samples: int = 400) -> None:
    """CPU (this process, nobody watching) to build one chart sample and one status block, the
    work the view thread does ten times a second with the GIL held (the websocket encoding for
    each browser comes on top)."""
    from pter_lab.ui.app import Lab
    from pter_lab.ui.realtime import RealtimeRunner

    lab = Lab(port=0, law="impedance")  # not started: the server's copy of the session is stepped here
    try:
        s = lab.runner.session
        r = RealtimeRunner(s)  # not started either: it only makes the snapshots
        s.set_live_target((0.12, 0.36))
        snaps = []
        for _ in range(samples):
            for _ in range(10):
                s.step()
            snaps.append(r._make_snapshot())
        t0 = time.process_time()
        for sn in snaps:
            lab.plots.sample(sn)
        t1 = time.process_time()
        for sn in snaps:
            lab.panel.update_status(sn, holder=None, mode="live hand")
        t2 = time.process_time()
    finally:
        lab.server.stop()
        lab.runner.block.close()
    print(f"pter-lab serve readouts ({samples} samples, full 300-sample chart buffers after the first 300):")
    print(f"  charts: one sample + resend     {1e3 * (t1 - t0) / samples:6.2f} ms CPU")
    print(f"  status block + hand views       {1e3 * (t2 - t1) / samples:6.2f} ms CPU")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--law", default="impedance")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=800)
    ap.add_argument("--no-browser", action="store_true", help="baseline: the same server with nobody watching")
    ap.add_argument("--ws-events", action="store_true",
                    help="also count websocket frames through Playwright (adds load of its own)")  # fmt: skip
    ap.add_argument("--inputs", action="store_true", help="hostile input: upload memory, refused serve arguments")
    ap.add_argument("--readouts", action="store_true", help="CPU to build the charts and the status (no browser)")
    ap.add_argument("--physics", choices=("process", "thread"), default="process",
                    help="where the physics runs (default: its own process, as pter-lab serve)")  # fmt: skip
    ap.add_argument("--child", nargs=3, metavar=("SCENARIO", "LAW", "PHYSICS"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.inputs:
        measure_inputs()
        return 0
    if args.readouts:
        measure_readouts()
        return 0
    if args.child:
        child(*args.child)
        return 0
    if not args.no_browser and not Path(CHROMIUM).exists():
        print("bench_serve: /usr/bin/chromium is missing (apt-get install chromium)", file=sys.stderr)
        return 2
    tmp = Path(tempfile.mkdtemp(prefix="pter_bench_"))
    server = Server(write_scenario(tmp, args.law, duration=max(30.0, args.seconds + 8.0)), args.law, args.physics)
    if server.wait_url() is None:
        print("bench_serve: the server did not start", file=sys.stderr)
        server.proc.kill()
        return 1
    probe = None
    try:
        if args.no_browser:
            probe = start_stall_probe(args.seconds + 1.6)
            m = measure_without_browser(server, args.seconds)
        else:
            m = measure_with_browser(server, args, tmp, lambda: start_stall_probe(args.seconds))
            probe = m.pop("probe", None)
    finally:
        server.stop()
    if probe is not None:
        m["stalls"] = stall_report(probe)
    report(args, m, tmp, server)
    return 0


if __name__ == "__main__":
    sys.exit(main())
