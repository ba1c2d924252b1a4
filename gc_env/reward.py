"""The reward: negative weighted state deviation from the ideal body, plus a small effort term.

    r = -( w_a * log(1 + (e_a / s_a)^2) + w_v * log(1 + (e_v / s_v)^2) + w_p * log(1 + (e_p / s_p)^2) )
        - w_u * u^2  -  w_end [episode terminated this step]

with ``e_a, e_v, e_p`` the payload's acceleration, velocity and position error against the ideal body at the
end of the step and ``u`` the command in [-1, 1].  ``log(1 + x^2)`` is quadratic for errors below the scale and
grows only logarithmically beyond it, so one large error (a slipped start, a drifted position) does not swamp the
return.  The kernel evaluates it (``gc_env.dynamics._reward``); this module holds the weights.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import numpy as np

__all__ = ["RewardWeights", "reward"]


@dataclass(frozen=True)
class RewardWeights:
    """Weights and scales of the reward (scales in SI units)."""

    acceleration: float = 1.0
    velocity: float = 0.5
    position: float = 0.2
    effort: float = 0.01
    acceleration_scale: float = 0.5
    """m/s^2"""
    velocity_scale: float = 0.02
    """m/s"""
    position_scale: float = 0.01
    """m"""
    termination: float = 500.0
    """subtracted once when the episode is terminated (slack cable, end stop): about the cost of the steps an
    early end would otherwise save, so crashing never pays"""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            scale = f.name.endswith("_scale")
            if not (isinstance(v, (int, float)) and math.isfinite(v) and (v > 0 if scale else v >= 0)):
                raise ValueError(f"RewardWeights.{f.name}={v!r} must be a finite number {'> 0' if scale else '>= 0'}")

    def as_array(self) -> np.ndarray:
        """The kernel's weight row (order of the fields)."""
        return np.asarray(astuple(self), dtype=np.float64)


def reward(acc_error, vel_error, pos_error, command, weights: RewardWeights = RewardWeights()):
    """The reward of the module docstring, on numbers or arrays (a reference for tests and analysis)."""
    w = weights
    return -(
        w.acceleration * np.log1p((np.asarray(acc_error) / w.acceleration_scale) ** 2)
        + w.velocity * np.log1p((np.asarray(vel_error) / w.velocity_scale) ** 2)
        + w.position * np.log1p((np.asarray(pos_error) / w.position_scale) ** 2)
    ) - w.effort * np.asarray(command) ** 2
