"""A simulated person asked to follow a path: a closed loop, not a replayed script.

The person sees the handle late, corrects what they see, chooses a speed, and their arm is a
spring-damper whose force the device resists. Per control step of length ``dt``:

1. **Seen handle.** The true handle position enters a delay line; the person sees it
   ``delay`` seconds late (rounded to whole steps; before that, the start pose).
2. **Speed.** The commanded speed along the path rises from 0 to ``speed`` over ``onset``
   seconds with the shape 10τ³ − 15τ⁴ + 6τ⁵ (Flash & Hogan's 1985 minimum-jerk position
   profile, here applied to the speed: the acceleration and the jerk are zero at both ends of
   the ramp), then stays there.
3. **Reference.** A reference arc length ``s_ref`` advances at that speed, slowed when the
   handle is seen lagging: ṡ_ref = v·clip(1 − gap/lead, 0, 1), where ``gap`` is how far the
   seen handle's arc length trails the reference *as it was* ``delay`` ago (like with like:
   both delayed). A person waits for the handle rather than running away from it.
4. **Wander.** The intended point drifts off the path: a 2-D Ornstein–Uhlenbeck process
   (time constant ``wander_tau``), low-passed once more with the same time constant so the
   arm is not asked to follow white-noise velocity; scaled so the drift's stationary SD is
   ``wander`` per axis. It starts at 0 (on the path) and builds up over ~``wander_tau``. Two
   first-order stages in series: its autocorrelation at lag L is (1 + L/τ)·e^(−L/τ), which
   falls to 1/e at L ≈ 2.15·``wander_tau``.
5. **Correction.** The seen error e = (reference as it was ``delay`` ago) − (seen handle)
   drives a first-order correction c: ċ = (gain·e − c)/correction_tau. With gain < 1 the
   delayed loop is stable.
6. **Arm.** The equilibrium point x_eq = reference + wander + c moves with velocity
   v_eq = ṡ_ref·tangent + ċ; the arm's endpoint force on the handle is
   F = sat(K·(x_eq − x) + B·(v_eq − ẋ), max_force) (K, B: endpoint stiffness and damping).
7. **Intent.** An episode starts after an exponential gap of mean 1/``intent_rate`` that
   begins when the last episode ended (a renewal process: episodes start at
   intent_rate/(1 + intent_rate·intent_duration) per second, 0.091/s at the defaults, and never
   overlap); during one (``intent_duration`` s) the person also pushes with ``intent_force``
   toward a point ``intent_offset`` off the path, on a random side: intent that disagrees with
   the path.
8. **Motor noise.** Signal-dependent (Harris & Wolpert 1998): the commanded force gets a 2-D
   noise whose SD is ``noise``·|F_cmd|, coloured by a first-order filter (``noise_tau``, a
   muscle-twitch time scale); the sum is saturated again.

Everything random comes from ``seed`` (three independent streams: motor noise, wander,
intent), so a user is reproducible exactly, whatever else runs around it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from pter_lab.physics.hand import saturate


@dataclass(frozen=True)
class FollowerParams:
    """The parameters of one simulated person (SI units)."""

    speed: float = 0.10
    """Preferred speed along the path (m/s)."""
    onset: float = 0.6
    """Duration of the minimum-jerk speed ramp at the start (s)."""
    delay: float = 0.15
    """Visual feedback delay (s)."""
    gain: float = 0.7
    """Corrective gain on the seen error (dimensionless, < 1 for a stable delayed loop)."""
    correction_tau: float = 0.1
    """Time constant of the correction (s)."""
    lead: float = 0.05
    """Seen lag along the path (m) at which the reference stops advancing."""
    stiffness: float = 350.0
    """Arm endpoint stiffness K (N/m)."""
    damping: float = 8.0
    """Arm endpoint damping B (N·s/m)."""
    max_force: float = 40.0
    """Saturation of the arm force |F| (N)."""
    noise: float = 0.05
    """Signal-dependent motor noise: SD of the noise force per newton commanded (dimensionless)."""
    noise_tau: float = 0.05
    """Time constant of the coloured motor noise (s)."""
    wander: float = 0.006
    """Stationary SD of the drift of the intended point off the path, per axis (m)."""
    wander_tau: float = 1.0
    """Time constant of the wander (s)."""
    intent_rate: float = 0.1
    """1 / the mean gap (s) from the end of one episode of off-path intent to the start of the
    next (episodes start at intent_rate/(1 + intent_rate·intent_duration) per second); 0 for none."""
    intent_duration: float = 1.0
    """Length of an intent episode (s)."""
    intent_force: float = 4.0
    """Push toward the off-path point during an episode (N)."""
    intent_offset: float = 0.08
    """Distance of the off-path point from the path (m)."""

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


PARAM_NAMES: tuple[str, ...] = tuple(f.name for f in fields(FollowerParams))

# What each parameter must be (checked on files and populations): (minimum, maximum).
PARAM_BOUNDS: dict[str, tuple[float, float]] = {
    "speed": (1e-3, 2.0),
    "onset": (0.0, 10.0),
    "delay": (0.0, 1.0),
    "gain": (0.0, 0.99),
    "correction_tau": (1e-3, 5.0),
    "lead": (1e-3, 1.0),
    "stiffness": (1.0, 1e4),
    "damping": (0.0, 1e3),
    "max_force": (0.1, 500.0),
    "noise": (0.0, 2.0),
    "noise_tau": (1e-4, 5.0),
    "wander": (0.0, 0.2),
    "wander_tau": (1e-3, 100.0),
    "intent_rate": (0.0, 100.0),
    "intent_duration": (0.0, 100.0),
    "intent_force": (0.0, 200.0),
    "intent_offset": (0.0, 1.0),
}


def min_jerk_ramp(tau: float) -> float:
    """10τ³ − 15τ⁴ + 6τ⁵ on [0, 1], 0 before, 1 after: the minimum-jerk position profile,
    used as a speed ramp (zero slope and curvature at both ends)."""
    if tau <= 0.0:
        return 0.0
    if tau >= 1.0:
        return 1.0
    return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))


class _Normals:
    """Standard normal draws from one seeded stream, taken in blocks (fast, and the sequence
    does not depend on the block size)."""

    def __init__(self, seed_seq: np.random.SeedSequence, block: int = 4096) -> None:
        self._rng = np.random.default_rng(seed_seq)
        self._block = block
        self._buf: list[float] = []
        self._i = 0

    def next(self) -> float:
        if self._i >= len(self._buf):
            self._buf = self._rng.standard_normal(self._block).tolist()
            self._i = 0
        v = self._buf[self._i]
        self._i += 1
        return v

    def uniform(self) -> float:
        """A uniform (0, 1) draw from the same stream (Φ of a normal draw)."""
        return 0.5 * math.erfc(-self.next() / math.sqrt(2.0))


class Follower:
    """A closed-loop path follower (see the module docstring for the model).

    Args:
        params: the person's parameters.
        seed: seed of the person's random streams (motor noise, wander, intent).

    Call :meth:`reset` with the path, the step and the start handle position before the
    first :meth:`force`; the session does that.
    """

    kind = "follower"

    def __init__(self, params: FollowerParams, seed: int) -> None:
        self.params = params
        self.seed = int(seed)
        self.target: tuple[tuple[float, float], tuple[float, float]] | None = None
        """(equilibrium point, its velocity) of the arm in the last step, for display."""
        self.path: Any = None
        self.dt = 0.001

    def reset(self, path: Any, dt: float, handle: tuple[float, float]) -> None:
        p = self.params
        self.dt = dt
        motor, wander, intent = np.random.SeedSequence(self.seed).spawn(3)
        self._motor = _Normals(motor)
        self._wander = _Normals(wander)
        self._intent = _Normals(intent)
        self._d = int(round(p.delay / dt))
        self._a_noise = math.exp(-dt / p.noise_tau)
        self._b_noise = math.sqrt(1.0 - self._a_noise * self._a_noise)
        a = self._a_wander = math.exp(-dt / p.wander_tau)
        self._b_wander = math.sqrt(1.0 - a * a)
        # SD of the first stage such that the low-passed output has SD `wander` exactly: the
        # cascade's stationary variance is s²·(1 + a²)/(1 + a)² (≈ s²/2 for dt ≪ wander_tau)
        self._s_wander = p.wander * (1.0 + a) / math.sqrt(1.0 + a * a)
        # the wander's first stage starts in its stationary distribution (so does the noise);
        # the second stage (the drift itself) starts at 0 and settles within ~wander_tau
        self._w1 = (self._s_wander * self._wander.next(), self._s_wander * self._wander.next())
        self._w2 = (0.0, 0.0)
        self._eta = (self._motor.next(), self._motor.next())
        self._c = (0.0, 0.0)
        # delay lines: the seen handle d steps ago, the (arc length, point) of the reference
        # d + 1 steps ago (read before this step's reference is appended)
        self._seen_line: deque[tuple[float, float]] = deque([handle] * self._d, maxlen=self._d + 1)
        self.follow(path, handle)
        self._next_intent = self._draw_gap()
        self._intent_end = -math.inf
        self._intent_point = (0.0, 0.0)
        self.target = None

    def follow(self, path: Any, handle: tuple[float, float]) -> None:
        """Follow ``path`` from here on, the handle being at ``handle`` (m): the reference, the
        seen handle's arc length and the reference's delay line start at the point of ``path``
        nearest the handle, as at :meth:`reset`; the person goes on (parameters, the speed
        ramp's clock, what they saw of the handle, the correction, wander, noise and intent)."""
        if path is None:
            raise ValueError("a follower needs a path to follow")
        self.path = path
        near = path.nearest(*handle)
        self._s_hint = near.s
        self._s_seen = near.s  # unwrapped arc length of the seen handle
        self._s_ref = near.s  # unwrapped arc length of the reference
        self._ref_line: deque[tuple[float, tuple[float, float]]] = deque(
            [(near.s, path.point_at(near.s))] * (self._d + 1), maxlen=self._d + 1
        )

    def _draw_gap(self) -> float:
        rate = self.params.intent_rate
        if rate <= 0.0:
            return math.inf
        return -math.log(max(self._intent.uniform(), 1e-300)) / rate

    def force(self, t: float, x: tuple[float, float], xdot: tuple[float, float]) -> tuple[float, float]:
        """The arm's force on the handle (N) during the step that starts at ``t``."""
        p = self.params
        path = self.path
        dt = self.dt
        # 1. what the person sees: the handle `delay` ago
        self._seen_line.append(x)
        seen = self._seen_line[0]
        near = path.nearest(seen[0], seen[1], hint_s=self._s_hint)
        self._s_seen += path.arc_delta(self._s_hint, near.s)
        self._s_hint = near.s
        # 2.-3. speed and reference
        s_ref_then, ref_then = self._ref_line[0]
        v = p.speed * min_jerk_ramp(t / p.onset) if p.onset > 0.0 else p.speed
        gap = s_ref_then - self._s_seen
        rate = v * min(1.0, max(0.0, 1.0 - gap / p.lead))
        s_ref = self._s_ref + rate * dt
        if not path.closed:
            s_ref = min(max(s_ref, 0.0), path.length)
            if s_ref == path.length or s_ref == 0.0:
                rate = 0.0
        self._s_ref = s_ref
        rx, ry = path.point_at(s_ref)
        tx, ty = path.tangent_at(s_ref)
        self._ref_line.append((s_ref, (rx, ry)))
        # 4. wander: OU, then one low-pass with the same time constant
        a, b, sw = self._a_wander, self._b_wander, self._s_wander
        w1 = (a * self._w1[0] + b * sw * self._wander.next(), a * self._w1[1] + b * sw * self._wander.next())
        self._w1 = w1
        w2 = (a * self._w2[0] + (1.0 - a) * w1[0], a * self._w2[1] + (1.0 - a) * w1[1])
        self._w2 = w2
        # 5. correction of the seen error
        ex, ey = ref_then[0] - seen[0], ref_then[1] - seen[1]
        k = dt / p.correction_tau
        cdx = (p.gain * ex - self._c[0]) * k
        cdy = (p.gain * ey - self._c[1]) * k
        c = (self._c[0] + cdx, self._c[1] + cdy)
        self._c = c
        # 6. arm
        eq = (rx + w2[0] + c[0], ry + w2[1] + c[1])
        veq = (rate * tx + cdx / dt, rate * ty + cdy / dt)
        self.target = (eq, veq)
        fx = p.stiffness * (eq[0] - x[0]) + p.damping * (veq[0] - xdot[0])
        fy = p.stiffness * (eq[1] - x[1]) + p.damping * (veq[1] - xdot[1])
        fx, fy = saturate(fx, fy, p.max_force)
        # 7. intent episodes
        if t >= self._next_intent:
            nx, ny = -ty, tx
            side = 1.0 if self._intent.next() >= 0.0 else -1.0
            self._intent_point = (rx + side * p.intent_offset * nx, ry + side * p.intent_offset * ny)
            self._intent_end = t + p.intent_duration
            self._next_intent = t + p.intent_duration + self._draw_gap()
        if t < self._intent_end and p.intent_force > 0.0:
            dx, dy = self._intent_point[0] - x[0], self._intent_point[1] - x[1]
            n = math.hypot(dx, dy)
            if n > 1e-12:
                fx += p.intent_force * dx / n
                fy += p.intent_force * dy / n
        # 8. signal-dependent, coloured motor noise
        an, bn = self._a_noise, self._b_noise
        eta = (an * self._eta[0] + bn * self._motor.next(), an * self._eta[1] + bn * self._motor.next())
        self._eta = eta
        sd = p.noise * math.hypot(fx, fy)
        return saturate(fx + sd * eta[0], fy + sd * eta[1], p.max_force)
