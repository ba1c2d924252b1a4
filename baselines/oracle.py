"""An oracle: the paper's ideal torque (section III) fed with the true force, parameters and friction.

It reads the true state of the simulated rig (``env.unwrapped.plant``), which no real controller can, and is
limited only by the one-sample delay and the torque limit: a reference of what is achievable, for the comparisons
of learned agents.  In the sign convention of Table 1 (this project's), the torque that makes the payload move as
the ideal weightless body under the external force ``F`` is

    Gamma = ((R^2 m2 + J) / (R m1)) F + (D / R) v + f(v) + R (T_ref - m2 g)

with ``v`` the pulley surface speed, ``f`` the Tustin friction at the true pulley velocity (at rest: the breakaway
torque in the direction of the required acceleration), and ``R (T_ref - m2 g)`` the static torque: the mass
imbalance ``R g (m1 - m2)`` less the support force's share when a truss carries part of the weight.  (The paper
writes ``(D / (R m1)) int F dt`` for the damping term: the same for a body that moves ideally.)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from gc_env import dynamics as dyn

from .base import BatchController

__all__ = ["OracleController"]


class OracleController(BatchController):
    """The ideal torque with the true external force, parameters and friction, read from ``env.unwrapped.plant``.

    Works for the single env (a batch of one) and the native vector env (observation row ``b`` = rig ``b``).
    ``friction`` turns the friction term off (an inertia-only oracle).
    """

    def __init__(self, env: gym.Env | Any, *, friction: bool = True) -> None:
        super().__init__(env)
        plant = getattr(getattr(env, "unwrapped", env), "plant", None)
        if plant is None:
            raise ValueError(f"{env!r} has no .unwrapped.plant: the oracle needs the simulated rig")
        self.plant = plant
        self.friction = bool(friction)

    def _torque(self, obs: np.ndarray) -> np.ndarray:
        plant = self.plant
        if obs.shape[0] != plant.num:
            raise ValueError(f"the oracle got {obs.shape[0]} observations for {plant.num} simulated rigs")
        s = plant.state
        pars = plant.params
        m1, m2, j, d, r, g = (pars[:, k] for k in (dyn.P_M1, dyn.P_M2, dyn.P_J, dyn.P_D, dyn.P_R, dyn.P_G))
        ts, tc, ws = pars[:, dyn.P_TS], pars[:, dyn.P_TC], pars[:, dyn.P_WS]
        force = s[:, dyn.S_F]
        w = s[:, dyn.S_W]
        torque = (r * r * m2 + j) / (r * m1) * force + d * w + r * (s[:, dyn.S_TREF] - m2 * g)
        if self.friction:
            sliding = np.sign(w) * (tc + (ts - tc) * np.exp(-np.abs(w) / ws))
            # at rest: the breakaway torque in the direction the ideal body accelerates (1e-3 above it to break free)
            breakaway = np.sign(force) * ts * 1.001
            torque = torque + np.where(w != 0.0, sliding, breakaway)
        return torque - pars[:, dyn.P_OFFSET]
