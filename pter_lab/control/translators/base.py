"""What every torque translator is: desired 2-D joint torque → four capacity commands.

A passive actuator i (slip direction a_i, the columns of ``physics.friction.A_COLS``) that
slips, or would slip, in direction ``d_i = ±1`` can only give torques ``−d_i·t·a_i`` with
``t ∈ [0, c_max_i]``: its *torque ray*. An actuator with ``d_i = 0`` (no motion and nothing
impending) can give no torque. A translator picks capacities on those rays so that the sum
is the desired torque when that lies in the achievable set, and something sensible when not.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class Translation:
    """Result of translating one desired torque.

    Attributes:
        capacities: the four capacity commands c_i ∈ [0, c_max_i] (N·m), order brake1,
            brake2, clutch_direct, clutch_inverting.
        tau_achieved: the joint torque those capacities give on the assumed rays (N·m), (2,).
        reachable: True when the desired torque lies in the achievable set (then
            ``tau_achieved`` equals it to round-off).
        region_found: for ``geometric`` only: whether Charles' valid region existed (None
            for the other translators).
    """

    capacities: tuple[float, float, float, float]
    tau_achieved: tuple[float, float]
    reachable: bool
    region_found: bool | None = None


class Translator(Protocol):
    """``translate(tau_desired, directions, c_max) -> Translation``.

    Args:
        tau_desired: desired actuator joint torque (N·m), (2,).
        directions: per actuator the sign (+1, −1 or 0) of its slip, or of its impending
            slip when stuck, (4,).
        c_max: capacities available this step (N·m), (4,).
    """

    name: str

    def translate(
        self,
        tau_desired: tuple[float, float],
        directions: tuple[float, float, float, float],
        c_max: tuple[float, float, float, float],
    ) -> Translation: ...
