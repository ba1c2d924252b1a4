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

That torque is the rigid model's: on the elastic cable it rings the 18-28 Hz modes it does not see, and it is not
the best a controller can do (the paper's own controller, slower, rings less after some downward steps).  With
``cable_damping = c`` (N s/m) the oracle also acts as a viscous damper of strength ``c`` between the pulley rim and
the payload, on the true rate at which they separate (the payload cable's stretch rate):

    Gamma_c = -c R (R theta' - z')

which the sampled loop can apply because the modes are slow against 230 Hz.  ``c = 20`` N s/m (half of the gain at
which the default rig's 1.03 N step gets worse again, 3.4x at 40) takes the 1.03 N step's RMS acceleration error from 76%
to 87% below passive: what a controller that damps the cable modes (the paper's closing suggestion) could reach.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from gc_env.sim import dynamics as dyn

from .base import BatchController

__all__ = ["OracleController"]


class OracleController(BatchController):
    """The ideal torque with the true external force, parameters and friction, read from ``env.unwrapped.plant``.

    Works for the single env (a batch of one) and the native vector env (observation row ``b`` = rig ``b``).
    ``friction`` turns the friction term off (an inertia-only oracle); ``cable_damping`` (N s/m, default 0: the
    paper's equation alone) adds the damper of the module docstring on the cable modes.
    """

    def __init__(self, env: gym.Env | Any, *, friction: bool = True, cable_damping: float = 0.0) -> None:
        super().__init__(env)
        plant = getattr(getattr(env, "unwrapped", env), "plant", None)
        if plant is None:
            raise ValueError(f"{env!r} has no .unwrapped.plant: the oracle needs the simulated rig")
        if not (isinstance(cable_damping, (int, float)) and 0.0 <= cable_damping < 1e4):
            raise ValueError(f"cable_damping={cable_damping!r} must be a number in [0, 1e4) N s/m")
        self.plant = plant
        self.friction = bool(friction)
        self.cable_damping = float(cable_damping)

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
        if self.cable_damping:
            torque = torque - self.cable_damping * r * (r * w - s[:, dyn.S_VZ])
        return torque - pars[:, dyn.P_OFFSET]
