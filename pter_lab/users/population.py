"""A population of simulated people: a distribution per parameter, one user per seed.

Each parameter of :class:`~pter_lab.users.follower.FollowerParams` is drawn independently
and uniformly from a range (or fixed). The default ranges and where they come from:

==================  ==============  =========================================================
parameter           default range   source (figures, not quotes)
==================  ==============  =========================================================
speed               0.06–0.14 m/s   chosen: careful tracing, well below the peak speed of a
                                    quick point-to-point reach
onset               0.4–0.8 s       duration of a reach; the minimum-jerk shape (Flash & Hogan
                                    1985) applied to the speed
delay               0.10–0.25 s     corrections to a displaced target or view of the hand start
                                    ~110–160 ms after it (Brenner & Smeets 1997; Saunders &
                                    Knill 2003); using vision in a movement 135–260 ms
                                    (Carlton 1981; Keele & Posner 1968)
gain                0.4–0.9         chosen (< 1 keeps the delayed loop stable)
correction_tau      0.08–0.15 s     chosen
lead                0.03–0.06 m     chosen
stiffness           200–600 N/m     arm endpoint stiffness in held postures, a few hundred N/m
                                    (Mussa-Ivaldi, Hogan & Bizzi 1985; Burdet et al. 2001);
                                    isotropic here (measured: 2–4 times stiffer on one axis)
damping             4–12 N·s/m      hand endpoint viscosity, a few to ~20 N·s/m (Tsuji et al.
                                    1995)
max_force           40 N            the virtual hand's saturation
noise               0.02–0.10       SD of force per newton commanded; motor noise grows in
                                    proportion to the command (Harris & Wolpert 1998); force
                                    coefficients of variation of a few per cent (Jones,
                                    Hamilton & Wolpert 2002) give the lower half, the upper
                                    half is chosen
noise_tau           0.03–0.08 s     chosen (muscle twitch time scale)
wander              0.003–0.012 m   chosen
wander_tau          0.5–2.0 s       chosen
intent_rate         0–0.2 /s        chosen
intent_duration     0.5–1.5 s       chosen
intent_force        2–6 N           chosen (the bundled drags push with 4 N)
intent_offset       0.05–0.10 m     chosen
==================  ==============  =========================================================

Users are numbered 0, 1, 2, …; user ``i`` of a population with seed ``S`` has the seed
``user_seed(S, i)`` and its parameters are drawn from that seed alone, so the same user
appears in every condition (paired comparisons) whatever order the work runs in.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pter_lab.config import Fields, check_number
from pter_lab.errors import InputError
from pter_lab.users.follower import PARAM_BOUNDS, PARAM_NAMES, FollowerParams

DEFAULT_RANGES: dict[str, tuple[float, float]] = {
    "speed": (0.06, 0.14),
    "onset": (0.4, 0.8),
    "delay": (0.10, 0.25),
    "gain": (0.4, 0.9),
    "correction_tau": (0.08, 0.15),
    "lead": (0.03, 0.06),
    "stiffness": (200.0, 600.0),
    "damping": (4.0, 12.0),
    "max_force": (40.0, 40.0),
    "noise": (0.02, 0.10),
    "noise_tau": (0.03, 0.08),
    "wander": (0.003, 0.012),
    "wander_tau": (0.5, 2.0),
    "intent_rate": (0.0, 0.2),
    "intent_duration": (0.5, 1.5),
    "intent_force": (2.0, 6.0),
    "intent_offset": (0.05, 0.10),
}
assert tuple(DEFAULT_RANGES) == PARAM_NAMES


def user_seed(population_seed: int, index: int) -> int:
    """The seed of user ``index`` (a 32-bit integer, from ``SeedSequence([seed, index])``)."""
    return int(np.random.SeedSequence([int(population_seed), int(index)]).generate_state(1)[0])


@dataclass(frozen=True)
class Population:
    """Independent uniform ranges over the follower's parameters."""

    ranges: dict[str, tuple[float, float]] = field(default_factory=lambda: dict(DEFAULT_RANGES))
    """Per parameter (low, high); low == high fixes it."""
    seed: int = 0
    """Population seed: user i's seed is ``user_seed(seed, i)``."""
    model: str = "follower"

    def params_for_seed(self, seed: int) -> FollowerParams:
        """The parameters of the user with this seed (drawn in the order of PARAM_NAMES)."""
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 1]))
        u = rng.random(len(PARAM_NAMES))
        vals = {}
        for ui, name in zip(u, PARAM_NAMES):
            lo, hi = self.ranges[name]
            vals[name] = float(lo + (hi - lo) * ui) if hi > lo else float(lo)
        return FollowerParams(**vals)

    def user(self, index: int) -> tuple[int, FollowerParams]:
        """(seed, parameters) of user ``index``."""
        s = user_seed(self.seed, index)
        return s, self.params_for_seed(s)

    @classmethod
    def from_fields(cls, f: Fields, seed: int) -> Population:
        """``population: {model: follower, params: {name: [low, high] or value}}``."""
        f.only("model", "params")
        model = f.string("model", "follower", choices=("follower",))
        ranges = dict(DEFAULT_RANGES)
        params = f.raw("params", {}) or {}
        if not isinstance(params, dict):
            raise f.error("params", params, "a mapping of follower parameter names to [low, high] or a number")
        for name, value in params.items():
            where = f"{f.where('params')}.{name}"
            if name not in PARAM_BOUNDS:
                raise InputError(f.source, where, "an unknown parameter", "one of: " + ", ".join(PARAM_NAMES))
            lo_b, hi_b = PARAM_BOUNDS[name]
            if isinstance(value, list):
                if len(value) != 2:
                    raise InputError(f.source, where, repr(value), "[low, high] or a single number")
                lo = check_number(value[0], f.source, where + "[0]", minimum=lo_b, maximum=hi_b)
                hi = check_number(value[1], f.source, where + "[1]", minimum=lo_b, maximum=hi_b)
                if hi < lo:
                    raise InputError(f.source, where, repr(value), "[low, high] with low <= high")
            else:
                lo = hi = check_number(value, f.source, where, minimum=lo_b, maximum=hi_b)
            ranges[name] = (lo, hi)
        f.done()
        return cls(ranges, seed, model)


def check_correction_step(correction_tau: float, dt: float, source: str, field: str) -> None:
    """A follower's ``correction_tau`` must be at least the step ``dt`` (s): the correction's
    update c += (gain·e − c)·dt/correction_tau overshoots above dt/correction_tau = 1 and
    diverges above 2 (the force becomes NaN)."""
    if correction_tau < dt:
        raise InputError(source, field, f"{correction_tau:g} s with dt = {dt:g} s",
                         "a correction time constant of at least one step (dt)")  # fmt: skip


def check_follower_params(params: Any, source: str, field: str) -> FollowerParams:
    """A ``params`` mapping of a scenario's ``user:`` (missing names take the defaults)."""
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise InputError(source, field, repr(params), "a mapping of follower parameter names to numbers")
    vals = {}
    for name, value in params.items():
        if name not in PARAM_BOUNDS:
            raise InputError(source, f"{field}.{name}", "an unknown parameter", "one of: " + ", ".join(PARAM_NAMES))
        lo, hi = PARAM_BOUNDS[name]
        vals[name] = check_number(value, source, f"{field}.{name}", minimum=lo, maximum=hi)
    return FollowerParams(**vals)
