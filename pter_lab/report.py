"""What a headless run shows and writes: progress, the summary, the trace CSV and the figure."""

from __future__ import annotations

import csv
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

from pter_lab.control import law_class
from pter_lab.errors import InputError
from pter_lab.physics.device import ACTUATORS
from pter_lab.plotting import pyplot
from pter_lab.session import HAND_COLUMNS, RECORD_EXTRA, TRACE_COLUMNS, Session

CHUNK = 500
"""Steps between two looks at the clock in :func:`advance`."""
TTY_EVERY = 0.2
"""Seconds between redraws of the progress bar on a terminal."""
TTY_FIRST = 0.5
"""Seconds a run must have taken before the bar appears (short runs show none)."""
LOG_EVERY = 5.0
"""Seconds between progress lines when stderr is not a terminal (a log, a pipe, CI)."""
PLOT_FORMATS: tuple[str, ...] = (".png", ".pdf", ".svg")
"""File name endings ``--plot`` accepts; the ending picks the format."""


class Progress:
    """Progress of a long run on a stream (default stderr), updated by time, never by percent.

    On a terminal: a bar with the percentage and the time left, redrawn every
    :data:`TTY_EVERY` s once the run has taken :data:`TTY_FIRST` s. Elsewhere: one line every
    :data:`LOG_EVERY` s (``label: done/total steps (p %), e s elapsed, about r s left``).

    Args:
        label: what is running (shown first).
        total: steps of the run.
        stream: where to write (default ``sys.stderr``).
        tty: draw a bar (default: whether ``stream`` is a terminal).
        every: seconds between updates (default by ``tty``); the first update comes after
            ``every`` too, or :data:`TTY_FIRST` on a terminal.
        clock: a monotonic clock (s).
    """

    def __init__(self, label: str, total: int, *, stream: IO[str] | None = None, tty: bool | None = None,
                 every: float | None = None, clock: Callable[[], float] = time.monotonic) -> None:  # fmt: skip
        self.label = label
        self.total = max(1, int(total))
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(self.stream.isatty()) if tty is None else tty
        self.every = every if every is not None else (TTY_EVERY if self.tty else LOG_EVERY)
        first = every if every is not None else (TTY_FIRST if self.tty else LOG_EVERY)
        self.clock = clock
        self.t0 = clock()
        self._next = self.t0 + first
        self.lines = 0
        """Updates written so far."""

    def __call__(self, done: int) -> None:
        now = self.clock()
        if now < self._next:
            return
        self._next = now + self.every
        elapsed = now - self.t0
        frac = min(1.0, done / self.total)
        left = elapsed / frac - elapsed if frac > 0.0 else float("nan")
        if self.tty:
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f} % {left:6.1f} s left ")
        else:
            self.stream.write(f"{self.label}: {done}/{self.total} steps ({100 * frac:.1f} %), "
                              f"{elapsed:.0f} s elapsed, about {left:.0f} s left\n")  # fmt: skip
        self.stream.flush()
        self.lines += 1

    def close(self) -> None:
        """End the bar's line (call once, when the run ends or stops)."""
        if self.tty and self.lines:
            self.stream.write("\n")
            self.stream.flush()


def advance(session: Session, steps: int, progress: Callable[[int], None] | None = None) -> None:
    """Run ``steps`` steps of ``session``, calling ``progress(done)`` every :data:`CHUNK` steps
    (it decides by the clock whether to show anything)."""
    done = 0
    while done < steps:
        n = min(CHUNK, steps - done)
        session.run(n)
        done += n
        if progress is not None:
            progress(done)


def title(m: dict) -> str:
    """The figure's title: scenario, law and translator."""
    tr = m["translator"]
    return f"{m['scenario']} — law {m['law']}" + (f" + translator {tr}" if tr else " (no translator)")


def check_plot_file(file: str | Path, flag: str = "--plot") -> str:
    """The format (``png``, ``pdf``, ``svg``) of a figure file given by ``flag``, checked before
    a run: the ending must be one of :data:`PLOT_FORMATS` and matplotlib must be installed."""
    from pter_lab import plotting

    suffix = Path(file).suffix.lower()
    if suffix not in PLOT_FORMATS:
        raise InputError("command line", flag, repr(str(file)), "a file name ending in " + ", ".join(PLOT_FORMATS))
    if not plotting.installed():  # (imports it: a broken install is refused here, not after the run)
        raise InputError("command line", flag, str(file), "matplotlib installed (pip install 'pter-lab[plot]')")
    return suffix[1:]


def summary(m: dict) -> str:
    """A few lines for people who read the terminal."""
    e = m["energy_J"]
    lines = [
        f"{m['scenario']}: law {m['law']}"
        + (f" + {m['translator']}" if m["translator"] else "")
        + f", {m['steps']} steps ({m['sim_time_s']:.3f} s simulated in {m['wall_time_s']:.2f} s)",
    ]
    pe = m["path_error_m"]
    if pe["rms"] is not None:
        lines.append(
            f"  path error   rms {pe['rms'] * 1e3:.2f} mm, max {pe['max'] * 1e3:.2f} mm; "
            f"progress {m['progress_m']:.3f} m"
        )
    diss = sum(e["dissipated"].values())
    # a run that starts moving: its initial kinetic energy is in the balance (residual = ΔKE − works)
    kinetic = (f"kinetic {e['kinetic_final']:.4f} J" if not e["kinetic_initial"]
               else f"kinetic {e['kinetic_initial']:.4f} → {e['kinetic_final']:.4f} J")  # fmt: skip
    impact = f", impact correction {e['impact_correction']:.2e} J" if e["impact_correction"] else ""
    lines.append(
        f"  energy       human {e['human_work']:+.4f} J, motors {e['motor_work']:+.4f} J, dissipated {diss:+.4f} J "
        f"(+ stopping {e['stopping']:+.4f}, stops {e['joint_stops']:+.4f}), {kinetic}, "
        f"residual {e['residual']:+.2e} J{impact}"
    )
    p = m["passivity"]
    passivity = f"  passivity    {p['violations']} violations, max actuator power {p['max_actuator_power_W']:+.2e} W"
    if not law_class(m["law"]).passive:  # the monitor watches the brakes and clutches: not what makes this law active
        passivity += f" (of the brakes and clutches; an active law: its motors did {e['motor_work']:+.4f} J)"
    lines.append(passivity)
    if m["torque_tracking"] is not None:
        t = m["torque_tracking"]
        lines.append(
            f"  torque       rms error {t['rms_error_Nm']:.3f} N·m, "
            f"reachable {100 * t['exact_fraction']:.1f} % of steps"
        )
    f = m["final"]
    lines.append(f"  final handle ({f['handle'][0]:.4f}, {f['handle'][1]:.4f}) m")
    return "\n".join(lines)


def write_trace(session: Session, file: str | Path) -> None:
    """One row per step with the columns of :data:`~pter_lab.session.TRACE_COLUMNS`, then
    :data:`~pter_lab.session.HAND_COLUMNS`.

    Raises:
        OSError: the file cannot be written.
    """
    n, h = len(TRACE_COLUMNS), len(HAND_COLUMNS)
    with open(file, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(TRACE_COLUMNS + HAND_COLUMNS)
        for row in session.rows:
            w.writerow([repr(float(v)) for v in (*row[:n], *row[-h:])])


def write_plot(session: Session, file: str | Path, title: str, fmt: str | None = None) -> None:
    """Handle path over the target path; energy ledger; capacities and torques over time.

    Args:
        fmt: ``png``, ``pdf`` or ``svg`` (default: from the file name's ending).

    Raises:
        OSError: the file cannot be written.
    """
    import numpy as np

    plt = pyplot()
    cols = {c: i for i, c in enumerate(TRACE_COLUMNS + RECORD_EXTRA)}
    data = np.array(session.rows) if session.rows else np.zeros((0, len(cols)))
    t = data[:, cols["t"]] if len(data) else np.zeros(0)
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    ax = axes[0, 0]
    if session.path is not None:
        pts = session.path.sample(400)
        ax.plot(pts[:, 0], pts[:, 1], color="0.6", lw=3, label="target path")
    if len(data):
        ax.plot(data[:, cols["x"]], data[:, cols["y"]], color="C0", lw=1.2, label="handle")
        ax.plot(data[0, cols["x"]], data[0, cols["y"]], "o", color="C0")
    ax.plot([0], [0], "k+", ms=12, label="base axis")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("handle path")
    ax.legend(loc="best", fontsize=8)
    ax = axes[0, 1]
    if len(data):
        ax.plot(t, data[:, cols["human_work"]], label="human work", color="k")
        for i, a in enumerate(ACTUATORS):
            ax.plot(t, data[:, cols[f"diss_{a}"]], label=f"dissipated {a}", color=f"C{i}")
        ax.plot(t, data[:, cols["stopping"]], label="stopping loss", color="C5")
        ax.plot(t, data[:, cols["transfer_direct"]], ":", label="transfer direct", color="C2")
        ax.plot(t, data[:, cols["transfer_inverting"]], ":", label="transfer inverting", color="C3")
        ax.plot(t, data[:, cols["kinetic"]], "--", label="kinetic", color="C6")
        if np.any(data[:, cols["motor_work"]] != 0):
            ax.plot(t, data[:, cols["motor_work"]], label="motor work", color="C8")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("J")
    ax.set_title("energy ledger (cumulative)")
    ax.legend(loc="best", fontsize=7)
    for ax, key, unit, heading in (
        (axes[1, 0], "cap", "capacity (N·m)", "actuator capacities"),
        (axes[1, 1], "torque", "torque (N·m)", "actuator torques"),
    ):
        if len(data):
            for i, a in enumerate(ACTUATORS):
                ax.plot(t, data[:, cols[f"{key}_{a}"]], label=a, color=f"C{i}", lw=1)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(unit)
        ax.set_title(heading)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    try:
        fig.savefig(file, dpi=110, format=fmt or Path(file).suffix.lower().lstrip(".") or "png")
    finally:
        plt.close(fig)
