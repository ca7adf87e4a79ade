"""What a headless run writes: the summary, the trace CSV and the PNG figure."""

from __future__ import annotations

import csv
from pathlib import Path

from pter_lab.errors import InputError
from pter_lab.physics.device import ACTUATORS
from pter_lab.session import RECORD_EXTRA, TRACE_COLUMNS, Session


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
    lines.append(
        f"  energy       human {e['human_work']:+.4f} J, motors {e['motor_work']:+.4f} J, dissipated {diss:+.4f} J "
        f"(+ stopping {e['stopping']:+.4f}, stops {e['joint_stops']:+.4f}), kinetic {e['kinetic_final']:.4f} J, "
        f"residual {e['residual']:+.2e} J"
    )
    p = m["passivity"]
    lines.append(f"  passivity    {p['violations']} violations, max actuator power {p['max_actuator_power_W']:+.2e} W")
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
    """One row per step with the columns of DESIGN.md §7."""
    n = len(TRACE_COLUMNS)
    try:
        with open(file, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(TRACE_COLUMNS)
            for row in session.rows:
                w.writerow([repr(float(v)) for v in row[:n]])
    except OSError as exc:
        raise InputError("command line", "--trace", str(file), f"a writable file ({exc.strerror})") from None


def write_plot(session: Session, file: str | Path, title: str) -> None:
    """Handle path over the target path; energy ledger; capacities and torques over time."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("command line", "--plot", str(file),
                         "matplotlib installed (pip install 'pter-lab[plot]')") from None  # fmt: skip
    import numpy as np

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
    for ax, key, unit in ((axes[1, 0], "cap", "capacity (N·m)"), (axes[1, 1], "torque", "torque (N·m)")):
        if len(data):
            for i, a in enumerate(ACTUATORS):
                ax.plot(t, data[:, cols[f"{key}_{a}"]], label=a, color=f"C{i}", lw=1)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(unit)
        ax.set_title("actuator " + unit.split(" ")[0] + "s")
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    try:
        fig.savefig(file, dpi=110)
    except OSError as exc:
        raise InputError("command line", "--plot", str(file), f"a writable file ({exc.strerror})") from None
    finally:
        plt.close(fig)
