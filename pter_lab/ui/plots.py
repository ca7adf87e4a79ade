"""Live charts of the browser lab (uPlot): actuator power, energy books, path error.

Each chart keeps a ring buffer of :data:`SAMPLES` samples taken at ~10 Hz (30 s of history)
and is resent whole at every sample (uPlot handles take new data by assignment). Power is the
mean slip power of each actuator over the sample interval, Δ(slip work)/Δt from the ledger,
so no step's power is missed between samples (it is ≤ 0: actuators only take energy out).
"""

from __future__ import annotations

import numpy as np
import viser
import viser.uplot as up

SAMPLES = 300

ACT_COLORS = ("#1f4fb0", "#1e8c5a", "#d9822b", "#b8336a")
ACT_LABELS = ("brake 1", "brake 2", "clutch direct", "clutch inverting")


class _Buffer:
    def __init__(self, columns: int, size: int = SAMPLES) -> None:
        self.data = np.zeros((columns, size))
        self.size = size
        self.n = 0

    def clear(self) -> None:
        self.n = 0

    def push(self, row) -> None:
        if self.n < self.size:
            self.data[:, self.n] = row
            self.n += 1
        else:
            self.data[:, :-1] = self.data[:, 1:]
            self.data[:, -1] = row

    def arrays(self) -> tuple[np.ndarray, ...]:
        return tuple(self.data[i, : self.n].copy() for i in range(self.data.shape[0]))


def _series(label: str, color: str, dash: tuple[float, ...] | None = None) -> up.Series:
    s = up.Series(label=label, stroke=color, width=1.5)
    if dash:
        s["dash"] = dash
    return s


class Plots:
    """The three charts, added to the current GUI container of ``gui``."""

    def __init__(self, gui: viser.GuiApi) -> None:
        x = up.Series(label="t (s)")
        scales = {"x": up.Scale(time=False)}
        axes = (up.Axis(), up.Axis(size=58))  # room for signed values on the y axis
        self.power_buf = _Buffer(5)
        self.power = gui.add_uplot(
            data=tuple(np.zeros(1) for _ in range(5)),
            series=(x, *(_series(lab, c) for lab, c in zip(ACT_LABELS, ACT_COLORS, strict=True))),
            title="Actuator power (W), mean per sample", scales=scales, axes=axes, aspect=1.5,
        )  # fmt: skip
        self.energy_buf = _Buffer(10)
        self.energy = gui.add_uplot(
            data=tuple(np.zeros(1) for _ in range(10)),
            series=(
                x,
                _series("human work", "#000000"),
                _series("kinetic", "#888888"),
                *(_series(f"diss. {lab}", c) for lab, c in zip(ACT_LABELS, ACT_COLORS, strict=True)),
                _series("stopping", "#7a4fb0"),
                _series("transfer C=", ACT_COLORS[2], (4.0, 3.0)),
                _series("transfer C×", ACT_COLORS[3], (4.0, 3.0)),
            ),
            title="Energy (J): human in, kinetic, dissipated, clutch transfer", scales=scales, axes=axes, aspect=1.2,
        )  # fmt: skip
        self.error_buf = _Buffer(2)
        self.error = gui.add_uplot(
            data=(np.zeros(1), np.zeros(1)),
            series=(x, _series("path error (mm)", "#1f4fb0")),
            title="Path error (mm)", scales=scales, axes=axes, aspect=2.0,
        )  # fmt: skip
        self._generation = -1
        self._last_t = None
        self._last_diss = None
        self.samples = 0
        """Samples pushed since the start (for tests)."""

    def sample(self, snap) -> bool:
        """Append one sample from ``snap`` and resend the charts; False when nothing changed."""
        if snap.generation != self._generation:
            self._generation = snap.generation
            for b in (self.power_buf, self.energy_buf, self.error_buf):
                b.clear()
            self._last_t = None
        t = snap.t
        if self._last_t is not None and t <= self._last_t:
            return False
        led = snap.ledger
        if self._last_t is None:
            power = (0.0, 0.0, 0.0, 0.0)
        else:
            dt = t - self._last_t
            power = tuple((a - b) / dt for a, b in zip(led.dissipated, self._last_diss, strict=True))
        self._last_t = t
        self._last_diss = led.dissipated
        self.power_buf.push((t, *power))
        self.energy_buf.push((t, led.human_work, led.kinetic, *led.dissipated, led.stopping, *led.transfer))
        err = snap.frame.path_error
        self.error_buf.push((t, err * 1e3 if err == err else np.nan))
        self.power.data = self.power_buf.arrays()
        self.energy.data = self.energy_buf.arrays()
        self.error.data = self.error_buf.arrays()
        self.samples += 1
        return True
