"""The reward: the negative weighted state deviation from the ideal body plus a small effort term, bounded.

    c = w_a (e_a / s_a)^2 + w_v (e_v / s_v)^2 + w_p (e_p / s_p)^2 + w_u u^2
    r = -c / (1 + c)                                  in (-1, 0]

with ``e_a, e_v, e_p`` the payload's acceleration, velocity and position error against the ideal body at the end of
the step and ``u`` the command in [-1, 1].  ``c / (1 + c)`` is the weighted squared deviation for small errors and
saturates at 1 for large ones, so one large error (a slipped start, a drifted position) does not swamp the return.
A terminated step (slack cable, end stop) also costs the worst reward, -1, for every step left of an
``episode_seconds`` episode: crashing early never pays.  The kernel evaluates it (``gc_env.sim.dynamics._reward``);
this module holds the weights.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import astuple, dataclass, fields

import numpy as np

__all__ = ["RewardWeights", "reward"]


@dataclass(frozen=True)
class RewardWeights:
    """Weights and scales of the reward (scales in SI units)."""

    acceleration: float = 1.0
    velocity: float = 1.0
    position: float = 1.0
    effort: float = 0.01
    acceleration_scale: float = 1.0
    """m/s^2"""
    velocity_scale: float = 0.1
    """m/s"""
    position_scale: float = 0.05
    """m"""
    episode_seconds: float = 5.0
    """s: a terminated step costs -1 for every control step left of an episode this long"""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            scale = f.name.endswith("_scale")
            if not (isinstance(v, (int, float)) and math.isfinite(v) and (v > 0 if scale else v >= 0)):
                raise ValueError(f"RewardWeights.{f.name}={v!r} must be a finite number {'> 0' if scale else '>= 0'}")

    @classmethod
    def coerce(cls, value: RewardWeights | Mapping[str, float] | None) -> RewardWeights:
        """``value`` itself, the defaults for None, or the weights with the fields of a mapping changed (the
        form JSON env kwargs give: ``{"velocity": 0.2}``)."""
        if value is None:
            return cls()
        if isinstance(value, Mapping):
            unknown = sorted(set(value) - set(cls.__dataclass_fields__))
            if unknown:
                raise ValueError(f"reward_weights has unknown field(s) {unknown}; known: {list(cls.__dataclass_fields__)}")
            return cls(**value)
        if not isinstance(value, cls):
            raise ValueError(f"reward_weights={value!r} must be a gc_env.RewardWeights, a mapping of its fields or None")
        return value

    def as_array(self) -> np.ndarray:
        """The kernel's weight row (order of the fields)."""
        return np.asarray(astuple(self), dtype=np.float64)


ArrayLike = float | np.ndarray


def reward(
    acc_error: ArrayLike, vel_error: ArrayLike, pos_error: ArrayLike, command: ArrayLike, weights: RewardWeights | None = None
) -> ArrayLike:
    """The per-step reward of the module docstring on numbers or arrays (a reference for tests and analysis)."""
    w = RewardWeights() if weights is None else weights
    cost = (
        w.acceleration * (np.asarray(acc_error) / w.acceleration_scale) ** 2
        + w.velocity * (np.asarray(vel_error) / w.velocity_scale) ** 2
        + w.position * (np.asarray(pos_error) / w.position_scale) ** 2
        + w.effort * np.asarray(command) ** 2
    )
    return -cost / (1.0 + cost)
