"""A batched law that is N scalar laws stepped one after the other (not vectorised).

For a law of ``pter_lab.control.LAWS`` that has no vectorised twin (none today; a law added
later runs here until it gets one), the batch holds one
scalar law per member and calls it in a Python loop over the members. The outputs are exactly
the scalar ones; the cost is the scalar law's times N. It keeps every registered law usable in
a batch, and is the loop-of-scalar-laws reference the vectorised laws are tested against.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pter_lab.batch.control.base import BatchControlOutput, BatchLaw
from pter_lab.control.base import Observation
from pter_lab.physics.device import Device


class BatchScalarLoop(BatchLaw):
    """N scalar laws of class ``scalar``, one per member (module docstring)."""

    vectorised = False

    def __init__(self, device, path, params, translator, dt, n, **kwargs) -> None:
        super().__init__(device, path, params, translator, dt, n, **kwargs)
        devs = (device,) * self.n if isinstance(device, Device) else tuple(getattr(device, "devices", device))
        paths = list(path) if isinstance(path, (list, tuple)) else [path] * self.n
        self.members = [
            self.scalar(devs[i], paths[i], {k: float(v[i]) for k, v in self.p.items()}, self._scalar_translator(i), dt)
            for i in range(self.n)
        ]

    def reset(self, mask: np.ndarray | None = None) -> None:
        for i in range(self.n) if mask is None else np.flatnonzero(mask).tolist():
            self.members[i].reset()

    def control(self, t: Any, theta: np.ndarray, omega: np.ndarray, force: np.ndarray) -> BatchControlOutput:
        return self._each("control", t, theta, omega, force)

    def step(self, t: Any, theta: np.ndarray, omega: np.ndarray, force: np.ndarray) -> BatchControlOutput:
        """Each member's scalar ``step`` (its estimator and lag compensation included)."""
        return self._each("step" if hasattr(self.members[0], "step") else "control", t, theta, omega, force)

    def _each(self, method: str, t, theta, omega, force) -> BatchControlOutput:
        ts = np.broadcast_to(np.asarray(t, dtype=float), (self.n,))
        outs = [
            getattr(law, method)(Observation(float(ts[i]), tuple(theta[i].tolist()), tuple(omega[i].tolist()),
                                             tuple(force[i].tolist())))
            for i, law in enumerate(self.members)
        ]  # fmt: skip

        def stack(field: str, dtype=float):
            vals = [getattr(o, field) for o in outs]
            return None if vals[0] is None else np.array(vals, dtype=dtype)

        motor = stack("motor_torque")
        keys = list(dict.fromkeys(k for o in outs for k in o.extra))  # a member without one: NaN
        return BatchControlOutput(
            stack("capacities"),
            stack("tau_desired"),
            stack("tau_achieved"),
            stack("reachable", bool),
            None if motor is None or not motor.any() else motor,
            {k: np.array([o.extra.get(k, np.nan) for o in outs], dtype=float) for k in keys},
        )
