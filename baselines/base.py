"""The controller interface shared by every classical controller: ``Controller(env)``, ``reset()`` and the
Stable-Baselines3 ``predict`` on one observation (5,) or a batch (n, 5), with per-env state.

Subclasses implement :meth:`BatchController._allocate` (state for ``n`` envs), :meth:`BatchController._start`
(initialise the envs in a mask from their first observation) and :meth:`BatchController._torque` (one control
step: observations (n, 5) -> total motor torque (n,) in N m).  The base class handles the shapes, episode starts,
non-finite sensor values (the last finite reading is held) and the saturation of the output.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from gc_env import PlantParams
from gc_env._jit import nan_max, nan_min, njit
from gc_env.sim.dynamics import OBS_SIZE

__all__ = ["BatchController", "nominal_params"]


def nominal_params(env: gym.Env | Any) -> PlantParams:
    """The nominal plant parameters a controller may read: ``env.unwrapped.params`` (single or native vector env),
    ``env.get_attr("params")`` (a Stable-Baselines3 ``VecEnv`` of gc_env envs, all with the same parameters), or a
    :class:`gc_env.PlantParams` itself."""
    if isinstance(env, PlantParams):
        return env
    params = getattr(getattr(env, "unwrapped", env), "params", None)
    if not isinstance(params, PlantParams) and callable(getattr(env, "get_attr", None)):  # an SB3 VecEnv
        try:
            found = list(env.get_attr("params"))
        except AttributeError:
            found = []
        if found and all(isinstance(x, PlantParams) for x in found):
            if any(x != found[0] for x in found):
                raise ValueError(
                    f"the {len(found)} envs of {env!r} have different nominal params: one controller reads one plant's "
                    "parameters; build a controller per env, or pass the PlantParams to use"
                )
            params = found[0]
    if not isinstance(params, PlantParams):
        raise ValueError(
            f"{env!r} has no gc_env.PlantParams (at .unwrapped.params, or get_attr('params') of a VecEnv): pass a gc_env "
            "env (gym.make / gym.make_vec of a gc_env id), a Stable-Baselines3 VecEnv of them, or a gc_env.PlantParams"
        )
    return params


class BatchController:
    """Base of the classical controllers (see the module docstring)."""

    def __init__(self, env: gym.Env | Any) -> None:
        self.params = nominal_params(env)
        self.max_torque = self.params.max_torque
        self.num = 0
        self._last_obs = np.zeros((0, OBS_SIZE))
        self._torque_out = np.zeros(0)

    # --- to implement ---
    def _allocate(self, n: int) -> None:
        """Allocate the state for ``n`` envs."""

    def _start(self, obs: np.ndarray, mask: np.ndarray) -> None:
        """Initialise the envs in ``mask`` from their first observation."""

    def _torque(self, obs: np.ndarray) -> np.ndarray:
        """One control step: observations (n, 5) -> total motor torque (n,), N m (saturated by the caller)."""
        raise NotImplementedError

    # --- the interface ---
    def reset(self) -> None:
        """Forget every env's state: the next ``predict`` starts new episodes."""
        self.num = 0

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Stable-Baselines3 policy method: observation (5,) -> action (1,), or (n, 5) -> (n, 1), in [-1, 1]."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        obs = obs.reshape(-1, OBS_SIZE)
        n = obs.shape[0]
        starts = None
        if n != self.num:
            self.num = n
            self._allocate(n)
            self._last_obs = np.zeros((n, OBS_SIZE))
            starts = np.ones(n, dtype=bool)
        elif episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(n)
        finite = np.isfinite(obs)
        if not finite.all():  # a broken reading: hold the last finite one (zero if there was none)
            obs = np.where(finite, obs, self._last_obs)
        self._last_obs = obs.copy()
        if starts is not None and starts.any():
            self._start(obs, starts)
        self._torque_out = torque = np.empty(n)
        action = np.empty((n, 1), dtype=np.float32)
        saturate(self._torque(obs), self.max_torque, torque, action[:, 0])
        return (action[0] if single else action), state

    def predict_rows(self, observation: np.ndarray, rows: np.ndarray, episode_start: np.ndarray | None = None) -> np.ndarray:
        """``predict`` for the envs in the mask ``rows`` only: every other env's state stays as it was (their
        actions in the result are meaningless).  For a vector env that starts some episodes between steps."""
        keep = ~np.asarray(rows, dtype=bool)
        saved = [(owner, name, getattr(owner, name)[keep].copy()) for owner, name in self._state_arrays()]
        action, _ = self.predict(observation, episode_start=episode_start)
        for owner, name, old in saved:
            getattr(owner, name)[keep] = old
        return action

    def _state_arrays(self) -> list[tuple[Any, str]]:
        """``(owner, attribute)`` of every per-env state array (first axis: env); subclasses add theirs."""
        return [(self, "_last_obs"), (self, "_torque_out")]

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """``predict`` without episode bookkeeping (a plain obs -> action function)."""
        return self.predict(observation)[0]


@njit()
def saturate(torque: np.ndarray, max_torque: float, out: np.ndarray, action: np.ndarray) -> None:
    """The controllers' output stage: a NaN torque becomes 0 and the torque saturates at ``+/- max_torque`` (an
    infinite one at the limit) into ``out``; the commands ``out / max_torque`` into ``action`` (float32)."""
    for i in range(torque.shape[0]):
        t = torque[i]
        if t != t:
            t = 0.0
        t = nan_min(nan_max(t, -max_torque), max_torque)
        out[i] = t
        action[i] = t / max_torque
