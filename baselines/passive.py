"""The passive counterweight system: no feedback, the motor only trims the counterweight."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from .base import BatchController

__all__ = ["PassiveController"]


class PassiveController(BatchController):
    """A constant torque holding the nominal mass imbalance ``R g (m1 - m2)``: a perfectly trimmed counterweight.

    The payload then feels the counterweight's inertia, the pulley's inertia and damping and all the friction: the
    paper's baseline ("passive" in figures 17-22).
    """

    def __init__(self, env: gym.Env | Any) -> None:
        super().__init__(env)
        self.torque = float(self.params.imbalance_torque)

    def _torque(self, obs: np.ndarray) -> np.ndarray:
        return np.full(obs.shape[0], self.torque)
