"""The paper's controller with a breakaway kick: not in the paper, a two-line rule for static friction.

The paper's fuzzy compensator (section V) adds its breakaway torque only once the applied torque has grown into its
membership functions, so a payload stuck by static friction under a slow push waits for the PI's integral to build
up (0.037 N of push on average over the comparison suite).  This rule kicks at once: while the encoder reads no
motion (``obs[3] == 0``, no count in the last period) and the raw tension error ``T_ref - T_measured`` exceeds
``threshold`` in size, it adds the *nominal* breakaway torque ``params.static_friction`` (times ``gain``) in the
error's direction to the paper's command.  It reads the same sensors as the paper's controller and the nominal
parameters only.  The threshold sits above the tension reading's noise and quantisation (2 mN std, 4.6 mN per
A/D step at the default gauge) and below the paper's break-free force.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from .cable_damping import CableDampingController
from .paper import PaperController

__all__ = ["BreakawayKickController", "CableDampingKickController"]


class BreakawayKickController(PaperController):
    """:class:`PaperController` plus the breakaway kick of the module docstring.

    Args:
        env: the env (its nominal ``params`` are read).
        threshold: tension error (N) beyond which a stuck pulley gets the kick; default 0.0125.
        gain: the kick as a multiple of the nominal static friction torque; default 1.
        **kwargs: :class:`PaperController`'s.
    """

    def __init__(self, env: gym.Env | Any, *, threshold: float = 0.0125, gain: float = 1.0, **kwargs: Any) -> None:
        if not (isinstance(threshold, (int, float)) and 0.0 < threshold < 10.0):
            raise ValueError(f"threshold={threshold!r} must be a tension error in (0, 10) N")
        if not (isinstance(gain, (int, float)) and 0.0 <= gain <= 10.0):
            raise ValueError(f"gain={gain!r} must be a multiple of the static friction torque in [0, 10]")
        super().__init__(env, **kwargs)
        self.threshold = float(threshold)
        self.gain = float(gain)

    def kick(self, obs: np.ndarray) -> np.ndarray:
        """The kick (n,) N m for observations (n, 5): ``gain * static_friction`` toward the tension error while the
        encoder reads no motion and the error exceeds the threshold, else 0."""
        error = obs[:, 1] - obs[:, 0]
        stuck = (obs[:, 3] == 0.0) & (np.abs(error) > self.threshold)
        return np.where(stuck, np.sign(error) * self.gain * self.params.static_friction, 0.0)

    def _torque(self, obs: np.ndarray) -> np.ndarray:
        return super()._torque(obs) + self.kick(obs)


class CableDampingKickController(BreakawayKickController, CableDampingController):
    """:class:`CableDampingController` plus the breakaway kick: the paper's controller, the cable damping and the kick
    (``torque = paper + u_d + kick``).  Arguments: :class:`BreakawayKickController`'s ``threshold`` and ``gain``, then
    :class:`CableDampingController`'s ``damping`` and ``gains``."""
