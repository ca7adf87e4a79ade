"""The laws without a model: all off, all brakes locked, fixed capacities."""

from __future__ import annotations

from pter_lab.control.base import LAG_COMPENSATION, OFF, ControlOutput, Law, Observation, Param
from pter_lab.physics.device import ACTUATORS


class Free(Law):
    name = "free"
    options = ()
    doc = "All actuators off: the hand moves the bare linkage (only residual drag)."

    def control(self, obs: Observation) -> ControlOutput:
        return ControlOutput(OFF)


class Lock(Law):
    name = "lock"
    options = ()
    doc = "Both brakes at full capacity, clutches off."

    def control(self, obs: Observation) -> ControlOutput:
        a = self.device.actuators
        return ControlOutput((a[0].max_torque, a[1].max_torque, 0.0, 0.0))


class Manual(Law):
    name = "manual"
    options = (LAG_COMPENSATION,)
    doc = "Fixed capacity commands, one per actuator (sliders in the UI)."
    params = tuple(
        Param(n, 0.0, "N·m", f"capacity command of {n.replace('_', ' ')}", 0.0, 100.0, 0.05) for n in ACTUATORS
    )

    def control(self, obs: Observation) -> ControlOutput:
        # the command the device runs: a value above its c_max saturates there (the range is the
        # same for every device), so the law reports what acts, as with lag compensation
        return ControlOutput(tuple(min(self.p[n], c) for n, c in zip(ACTUATORS, self.c_max)))
