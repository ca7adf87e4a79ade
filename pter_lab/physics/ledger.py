"""The energy ledger and the passivity monitor (docs/energy.md), updated every step."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from pter_lab.physics.device import ACTUATORS
from pter_lab.physics.dynamics import StepInfo

# A passive actuator whose power exceeds this is a violation (W): round-off allowance.
PASSIVITY_TOLERANCE_W = 1e-9


@dataclass
class EnergyLedger:
    """Cumulative energy books since the start of a run (all J).

    Signs: ``human_work`` and ``motor_work`` are work done *on* the device; every
    ``dissipated`` entry, ``stopping`` and ``joint_stops`` are ≤ 0 (energy taken out);
    ``transfer`` is the work each clutch did on link 2 (energy it moved from link 1 to 2);
    ``residual`` is ΔKE minus the sum of all works, the integrator's own error (round-off
    when m12 = 0); ``created_total`` sums, and ``created_max_step`` is the largest of, the
    steps' positive residuals: energy the integrator created beyond every booked work.
    """

    kinetic_initial: float = 0.0
    kinetic: float = 0.0
    human_work: float = 0.0
    motor_work: float = 0.0
    dissipated: list[float] = field(default_factory=lambda: [0.0] * 4)
    stopping: float = 0.0
    joint_stops: float = 0.0
    transfer: list[float] = field(default_factory=lambda: [0.0, 0.0])
    residual: float = 0.0
    created_total: float = 0.0
    """Sum over steps of max(0, residual of the step) (J)."""
    created_max_step: float = 0.0
    """Largest residual of any one step, if positive (J)."""
    impact_correction: float = 0.0
    """Excess of the node energy over the works in stop impacts of a coupled device, removed so
    that they create none (J, ≥ 0; StepInfo.impact_fix): already in ΔKE, not a work."""
    max_actuator_power: float = float("-inf")
    """Largest power any passive actuator had in any step (W); ≤ 0 for a passive device."""
    violations: int = 0
    """Steps in which some passive actuator's power exceeded PASSIVITY_TOLERANCE_W."""
    steps: int = 0

    @classmethod
    def starting_at(cls, kinetic: float) -> EnergyLedger:
        return cls(kinetic_initial=kinetic, kinetic=kinetic)

    def add(self, info: StepInfo) -> None:
        """Book one step."""
        self.kinetic = info.kinetic_after
        self.human_work += info.human_work
        self.motor_work += info.motor_work
        d = self.dissipated
        for i, w in enumerate(info.slip_work):
            d[i] += w
        self.stopping += info.stopping
        self.joint_stops += info.joint_stops
        self.transfer[0] += info.transfer[0]
        self.transfer[1] += info.transfer[1]
        r = info.residual
        self.residual += r
        if r > 0.0:
            self.created_total += r
            if r > self.created_max_step:
                self.created_max_step = r
        self.impact_correction += info.impact_fix
        pmax = max(info.power)
        if pmax > self.max_actuator_power:
            self.max_actuator_power = pmax
        if pmax > PASSIVITY_TOLERANCE_W:
            self.violations += 1
        self.steps += 1

    def snapshot(self) -> EnergyLedger:
        """A copy that later steps do not change (for viewers in other threads)."""
        return replace(self, dissipated=list(self.dissipated), transfer=list(self.transfer))

    def as_dict(self) -> dict:
        """The ``energy_J`` block of the metrics JSON (docs/cli.md)."""
        return {
            "kinetic_initial": self.kinetic_initial,  # so ΔKE, and the books' closure, can be read off
            "kinetic_final": self.kinetic,
            "human_work": self.human_work,
            "stopping": self.stopping,
            "joint_stops": self.joint_stops,
            "motor_work": self.motor_work,
            "residual": self.residual,
            "created_total": self.created_total,
            "created_max_step": self.created_max_step,
            "impact_correction": self.impact_correction,
            "dissipated": dict(zip(ACTUATORS, self.dissipated)),
            "clutch_transfer": {"clutch_direct": self.transfer[0], "clutch_inverting": self.transfer[1]},
        }
