"""The laws without a model, batched: all off, both brakes at capacity, fixed capacities."""

from __future__ import annotations

import numpy as np

from pter_lab.batch.control.base import BatchControlOutput, BatchLaw
from pter_lab.control.basic import Free, Lock, Manual
from pter_lab.physics.device import ACTUATORS


class BatchFree(BatchLaw):
    scalar = Free

    def control(self, t, theta, omega, force) -> BatchControlOutput:
        return BatchControlOutput(np.zeros((self.n, 4)))


class BatchLock(BatchLaw):
    scalar = Lock

    def control(self, t, theta, omega, force) -> BatchControlOutput:
        caps = np.zeros((self.n, 4))
        caps[:, :2] = self.c_max[:, :2]
        return BatchControlOutput(caps)


class BatchManual(BatchLaw):
    scalar = Manual

    def control(self, t, theta, omega, force) -> BatchControlOutput:
        return BatchControlOutput(np.minimum(np.stack([self.p[a] for a in ACTUATORS], axis=1), self.c_max))
