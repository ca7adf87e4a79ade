"""Simulated users: who moves the handle.

Two kinds, one protocol (``reset(path, dt, handle)`` then ``force(t, x, xdot) -> (fx, fy)``
once per step, and a ``target`` attribute for display):

- ``script``: the scripted drags of the bundled scenarios (target keyframes on the virtual
  hand's spring-damper, plus direct forces), :class:`ScriptUser`;
- ``follower``: a closed-loop person following the path (visual delay, correction, chosen
  speed, arm stiffness, signal-dependent noise, wander, off-path intent), :class:`Follower`.

A :class:`Population` draws followers' parameters per user from a seed. A scenario file may
name a follower instead of a script::

    user: {model: follower, seed: 3, params: {speed: 0.08, delay: 0.2}}
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

from pter_lab.config import MAX_SEED, Fields
from pter_lab.physics.hand import HandParams, HandScript
from pter_lab.users.follower import PARAM_BOUNDS, PARAM_NAMES, Follower, FollowerParams, min_jerk_ramp
from pter_lab.users.population import (
    DEFAULT_RANGES,
    Population,
    check_correction_step,
    check_follower_params,
    user_seed,
)

USER_MODELS: tuple[str, ...] = ("script", "follower")


class User(Protocol):
    """What the session asks of a user each step."""

    target: tuple[tuple[float, float], tuple[float, float]] | None

    def reset(self, path: Any, dt: float, handle: tuple[float, float]) -> None: ...

    def follow(self, path: Any, handle: tuple[float, float]) -> None:
        """Follow ``path`` from the handle position ``handle`` on (the session's path changed)."""

    def force(self, t: float, x: tuple[float, float], xdot: tuple[float, float]) -> tuple[float, float]: ...


class ScriptUser:
    """A scripted hand as a user: the virtual hand's spring-damper on keyframed targets, plus
    the script's direct forces (exactly what the session does with a scenario's ``hand:``)."""

    kind = "script"

    def __init__(self, hand: HandParams, script: HandScript) -> None:
        self.hand = hand
        self.script = script
        self.target: tuple[tuple[float, float], tuple[float, float]] | None = None

    def reset(self, path: Any, dt: float, handle: tuple[float, float]) -> None:
        self.target = None

    def follow(self, path: Any, handle: tuple[float, float]) -> None:
        """A script does not look at the path."""

    def force(self, t: float, x: tuple[float, float], xdot: tuple[float, float]) -> tuple[float, float]:
        tgt = self.script.target(t)
        self.target = tgt
        fx = fy = 0.0
        if tgt is not None:
            fx, fy = self.hand.force(tgt[0], tgt[1], x, xdot)
        if self.script.forces:
            gx, gy = self.script.direct_force(t, x)
            fx += gx
            fy += gy
        return fx, fy


@dataclass(frozen=True)
class UserSpec:
    """A scenario's ``user:`` entry: a model, its seed and its parameters."""

    model: str = "follower"
    seed: int = 0
    params: FollowerParams = field(default_factory=FollowerParams)

    def build(self) -> Follower:
        return Follower(self.params, self.seed)

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "seed": self.seed, "params": self.params.as_dict()}

    @classmethod
    def from_fields(cls, f: Fields) -> UserSpec:
        f.only("model", "seed", "params")
        if f.raw("model", None) == "script":  # the other user kind is a file without `user:`
            raise f.error("model", "script", "follower (a scripted drag is a scenario without `user:`, its hand "
                          "script under `hand:`)")  # fmt: skip
        model = f.string("model", choices=("follower",))
        seed = f.integer("seed", 0, minimum=0, maximum=MAX_SEED)
        params = check_follower_params(f.raw("params", {}), f.source, f.where("params"))
        f.done()
        return cls(model, seed, params)


__all__ = [
    "DEFAULT_RANGES",
    "PARAM_BOUNDS",
    "PARAM_NAMES",
    "USER_MODELS",
    "Follower",
    "FollowerParams",
    "Population",
    "ScriptUser",
    "User",
    "UserSpec",
    "check_correction_step",
    "min_jerk_ramp",
    "user_seed",
]
