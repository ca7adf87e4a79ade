"""The hand: the only energy source (docs/physics.md).

A virtual hand couples a target point (the mouse, or a script) to the handle with a
saturated spring-damper, F = sat(k·(x_t − x) + b·(ẋ_t − ẋ)), |F| ≤ F_max. A script may add
forces directly: constant ones, or a push of given magnitude toward a point (intent).
Scripted values are evaluated at the start of each step; force windows are [from, to).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from functools import cached_property
from math import hypot

from pter_lab.errors import InputError


@dataclass(frozen=True)
class HandParams:
    """The virtual hand's coupling."""

    stiffness: float = 400.0
    """Spring k between target and handle (N/m)."""
    damping: float = 6.0
    """Damper b (N·s/m)."""
    max_force: float = 40.0
    """Saturation of |F| (N)."""

    def force(
        self,
        target: tuple[float, float],
        target_velocity: tuple[float, float],
        x: tuple[float, float],
        xdot: tuple[float, float],
    ) -> tuple[float, float]:
        """The coupling force on the handle (N), world frame."""
        fx = self.stiffness * (target[0] - x[0]) + self.damping * (target_velocity[0] - xdot[0])
        fy = self.stiffness * (target[1] - x[1]) + self.damping * (target_velocity[1] - xdot[1])
        return saturate(fx, fy, self.max_force)


STABILITY_SHARE = 0.5
"""Share of the stability limit a coupling may use: (k·dt² + 2·b·dt)/m ≤ 4·this."""


def check_coupling_step(stiffness: tuple[float, float], damping: tuple[float, float], mass: float, dt: float,
                        source: str, field: str) -> None:  # fmt: skip
    """A spring-damper coupling (the virtual hand, a simulated person's arm) whose force is the
    step's start's, held over the step, on a handle of effective mass at least ``mass`` (kg,
    :meth:`Device.least_handle_mass`, the least over its poses), stepped every ``dt`` (s); ``stiffness``
    (N/m) and ``damping`` (N·s/m) as (least, largest) over the users it is for. Else an
    :class:`InputError` naming ``field``.damping or ``field``.stiffness:

    - damping ≥ stiffness·dt: a spring sampled once a step does ½·k·Δx² a step more work than
      the potential it loses, and the step's impulse books ½‖u‖²_{M⁻¹} more human work than the
      held force does within the step (taken back by ``stopping``): the booked human work then
      exceeds what a spring could give. At
      Colgate & Schenkel's b = k·dt/2 (their passivity bound for a sampled spring over a
      physical damper) the human work of a pull reached 0.98–1.24× the most a spring can give
      (``tools/hand_coupling.py --scan``); where the files accept it 0.36–0.91×;
    - (k·dt² + 2·b·dt)/m ≤ 2, half the stability limit 4 of the held force on a mass m (the
      step is then a symplectic Euler step with an explicit damper; beyond 4 the oscillation
      grows without bound).
    """
    (_, k_hi), (b_lo, b_hi) = stiffness, damping
    if b_lo < k_hi * dt:
        found = f"{b_lo:g} N·s/m with stiffness {k_hi:g} N/m at dt = {dt:g} s"
        raise InputError(source, f"{field}.damping", found, f"damping >= stiffness·dt = {k_hi * dt:.4g} N·s/m "
                         "(else a spring sampled once a step books more human work than any spring could give: "
                         "raise the damping or shorten dt)")  # fmt: skip
    limit = 4.0 * STABILITY_SHARE * mass
    if k_hi * dt * dt + 2.0 * b_hi * dt > limit:
        found = f"{b_hi:g} N·s/m with stiffness {k_hi:g} N/m at dt = {dt:g} s"  # (the larger term, given the first)
        raise InputError(source, f"{field}.damping", found,
                         f"stiffness·dt² + 2·damping·dt <= {limit:.3g} kg, half the stability limit on a handle of "
                         f"{mass:.3g} kg (no pose of this device gives its handle less mass): lower them or "
                         "shorten dt")  # fmt: skip


def check_arm_step(arm, mass: float, dt: float, source: str, field: str) -> None:
    """:func:`check_coupling_step` for one arm: anything with ``stiffness`` (N/m) and ``damping``
    (N·s/m), a :class:`HandParams` or a simulated person's parameters."""
    check_coupling_step((arm.stiffness,) * 2, (arm.damping,) * 2, mass, dt, source, field)


def saturate(fx: float, fy: float, limit: float) -> tuple[float, float]:
    """Scale (fx, fy) down to magnitude ``limit`` if it is larger (plain floats: the batch
    engine compiles this function, with CPython's ``hypot`` for the module name ``hypot``)."""
    n = hypot(fx, fy)
    if n > limit:
        return fx * limit / n, fy * limit / n
    return fx, fy


@dataclass(frozen=True)
class TargetKey:
    t: float
    """Time (s)."""
    at: tuple[float, float]
    """Target point (m)."""


@dataclass(frozen=True)
class ScriptedForce:
    """A direct force on the handle during [start, stop)."""

    start: float
    stop: float
    constant: tuple[float, float] | None = None
    """A constant force (N)."""
    push_toward: tuple[float, float] | None = None
    """Point (m) pushed toward with ``magnitude`` (N)."""
    magnitude: float = 0.0

    def at(self, t: float, x: tuple[float, float]) -> tuple[float, float]:
        if not self.start <= t < self.stop:
            return (0.0, 0.0)
        if self.constant is not None:
            return self.constant
        assert self.push_toward is not None
        dx, dy = self.push_toward[0] - x[0], self.push_toward[1] - x[1]
        n = math.hypot(dx, dy)
        return (0.0, 0.0) if n < 1e-12 else (self.magnitude * dx / n, self.magnitude * dy / n)


@dataclass(frozen=True)
class HandScript:
    """A scripted hand: target keyframes (linearly interpolated) and direct forces."""

    targets: tuple[TargetKey, ...] = ()
    forces: tuple[ScriptedForce, ...] = ()

    @cached_property
    def _times(self) -> list[float]:
        return [k.t for k in self.targets]

    def target(self, t: float) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """(target point, target velocity) at time t, or None when the script has no targets.

        Before the first key the target rests at it; after the last, at the last.
        """
        keys = self.targets
        if not keys:
            return None
        if t <= keys[0].t:
            return keys[0].at, (0.0, 0.0)
        if t >= keys[-1].t:
            return keys[-1].at, (0.0, 0.0)
        i = bisect_right(self._times, t) - 1
        a, b = keys[i], keys[i + 1]
        u = (t - a.t) / (b.t - a.t)
        vx = (b.at[0] - a.at[0]) / (b.t - a.t)
        vy = (b.at[1] - a.at[1]) / (b.t - a.t)
        return (a.at[0] + u * (b.at[0] - a.at[0]), a.at[1] + u * (b.at[1] - a.at[1])), (vx, vy)

    def direct_force(self, t: float, x: tuple[float, float]) -> tuple[float, float]:
        """Sum of the direct forces active at t (N)."""
        fx = fy = 0.0
        for f in self.forces:
            gx, gy = f.at(t, x)
            fx += gx
            fy += gy
        return fx, fy


class TargetSmoother:
    """Turns a target that jumps at ≤ 20 Hz (browser drags) into a smooth one at the control
    rate: a critically damped second-order filter, x'' = ω²(x_raw − x) − 2ω x'.

    Its output velocity feeds the hand's damper, so a jump of the raw target never makes a
    force spike. ``omega`` (rad/s) sets the lag: ≈ 4.7/ω to settle within 5 %.
    """

    def __init__(self, omega: float = 40.0) -> None:
        self.omega = omega
        self.x: tuple[float, float] | None = None
        self.v = (0.0, 0.0)
        self.raw: tuple[float, float] | None = None

    def set(self, raw: tuple[float, float] | None, start: tuple[float, float] | None = None) -> None:
        """New raw target (None releases); ``start`` seeds the filter on a new grab."""
        if raw is not None and self.raw is None:
            self.x = start if start is not None else raw
            self.v = (0.0, 0.0)
        self.raw = raw

    def advance(self, dt: float) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """Step the filter by dt (semi-implicit Euler); returns (target, target velocity)."""
        if self.raw is None or self.x is None:
            return None
        w = self.omega
        ax = w * w * (self.raw[0] - self.x[0]) - 2.0 * w * self.v[0]
        ay = w * w * (self.raw[1] - self.x[1]) - 2.0 * w * self.v[1]
        self.v = (self.v[0] + dt * ax, self.v[1] + dt * ay)
        self.x = (self.x[0] + dt * self.v[0], self.x[1] + dt * self.v[1])
        return self.x, self.v
