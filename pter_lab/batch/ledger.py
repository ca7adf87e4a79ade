"""The energy ledger and passivity monitor of N members (:mod:`pter_lab.physics.ledger` on arrays)."""

from __future__ import annotations

import numpy as np

from pter_lab.batch.dynamics import BatchStepInfo
from pter_lab.physics.device import ACTUATORS
from pter_lab.physics.ledger import PASSIVITY_TOLERANCE_W


class BatchLedger:
    """Cumulative energy books since the start of a run, per member (J; signs as ``EnergyLedger``)."""

    def __init__(self, kinetic: np.ndarray) -> None:
        n = len(kinetic)
        self.kinetic_initial = kinetic.copy()
        self.kinetic = kinetic.copy()
        self.human_work = np.zeros(n)
        self.motor_work = np.zeros(n)
        self.dissipated = np.zeros((n, 4))
        self.stopping = np.zeros(n)
        self.joint_stops = np.zeros(n)
        self.transfer = np.zeros((n, 2))
        self.residual = np.zeros(n)
        self.created_total = np.zeros(n)
        """(N,) sum over steps of the positive step residuals (J): energy the integrator created."""
        self.created_max_step = np.zeros(n)
        """(N,) largest positive step residual (J)."""
        self.impact_correction = np.zeros(n)
        """(N,) energy taken out after stop impacts of a coupled device (J, ≥ 0; already in ΔKE)."""
        self.max_actuator_power = np.full(n, -np.inf)
        """(N,) largest power any passive actuator had in any step (W)."""
        self.violations = np.zeros(n, dtype=np.int64)
        """(N,) steps in which some actuator's power exceeded PASSIVITY_TOLERANCE_W."""
        self.steps = 0

    def add(self, info: BatchStepInfo) -> None:
        """Book one step of every member."""
        self.kinetic = info.kinetic_after
        self.human_work += info.human_work
        self.motor_work += info.motor_work
        self.dissipated += info.slip_work
        self.stopping += info.stopping
        self.joint_stops += info.joint_stops
        self.transfer += info.transfer
        r = info.residual
        self.residual += r
        self.created_total += np.where(r > 0.0, r, 0.0)
        # the scalar's comparisons exactly (ties keep the value held, the row's first maximum
        # wins): np.maximum may return −0.0 for 0.0, and the metrics keep the sign of a zero
        self.created_max_step = np.where((r > 0.0) & (r > self.created_max_step), r, self.created_max_step)
        self.impact_correction += info.impact_fix
        p = info.power
        pmax = p[:, 0]
        for j in range(1, p.shape[1]):
            pmax = np.where(p[:, j] > pmax, p[:, j], pmax)
        self.max_actuator_power = np.where(pmax > self.max_actuator_power, pmax, self.max_actuator_power)
        self.violations += pmax > PASSIVITY_TOLERANCE_W
        self.steps += 1

    def as_dict(self, i: int) -> dict:
        """Member i's ``energy_J`` block, the scalar ``EnergyLedger.as_dict()``."""
        d = self.dissipated[i]
        return {
            "kinetic_initial": float(self.kinetic_initial[i]),
            "kinetic_final": float(self.kinetic[i]),
            "human_work": float(self.human_work[i]),
            "stopping": float(self.stopping[i]),
            "joint_stops": float(self.joint_stops[i]),
            "motor_work": float(self.motor_work[i]),
            "residual": float(self.residual[i]),
            "dissipated": dict(zip(ACTUATORS, (float(x) for x in d))),
            "clutch_transfer": {
                "clutch_direct": float(self.transfer[i, 0]),
                "clutch_inverting": float(self.transfer[i, 1]),
            },
        }

    def nbytes(self) -> int:
        return sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray))
