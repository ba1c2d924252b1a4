"""Stable-Baselines3 on the native vector envs: one batched env instead of ``n_envs`` Python envs.

SB3's ``VecEnv`` resets a finished env within the same step (the step returns the new episode's first observation
and the final one as ``info["terminal_observation"]``); Gymnasium's native vector envs here reset on the next step
(``NEXT_STEP``).  :class:`NativeVecEnv` bridges the two with the envs' ``reset(options={"reset_mask": done})``,
which starts new episodes of the finished rigs only, so rig ``i`` runs exactly the episodes of a
``DummyVecEnv``'s env ``i`` (``make_vec_env(..., seed=s)`` seeds env ``i`` with ``s + i``, as
``reset(seed=s)`` does here).  ``agents.train`` uses it for every algorithm with ``n_envs > 1`` (PPO).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor

__all__ = ["CapTerminalPenalty", "EpisodeRecorder", "NativeVecEnv", "SameEpisodes", "make_native_vec_env"]


class NativeVecEnv(VecEnv):
    """An SB3 ``VecEnv`` over a native Gymnasium vector env of gc_env (``gym.make_vec(..., num_envs=n)``)."""

    def __init__(self, venv: gym.vector.VectorEnv) -> None:
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._seed: int | None = None
        self.last_info: dict[str, Any] = {}

    # --- VecEnv ---
    def reset(self) -> np.ndarray:
        obs, _ = self.venv.reset(seed=self._seed)
        self._seed = None  # as SB3: a seed applies to the next reset only
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        assert self._actions is not None, "step_async() first"
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        self.last_info = info  # the native env's info arrays of this step (before any reset): read by evaluations
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            reasons = info.get("termination_reason")
            for i in np.flatnonzero(done):
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                if reasons is not None and reasons[i] is not None:
                    infos[i]["termination_reason"] = reasons[i]
            first, _ = self.venv.reset(options={"reset_mask": done})
            obs = np.where(done[:, None], first, obs)
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        out = getattr(self.venv, method_name)(*args, **kwargs)
        return [out] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def _get_indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


def make_native_vec_env(env_id: str, n_envs: int, seed: int | None = None, env_kwargs: dict | None = None) -> VecEnv:
    """``make_vec_env`` with the native vector env: episode returns and lengths logged by ``VecMonitor``."""
    venv = NativeVecEnv(gym.make_vec(env_id, num_envs=n_envs, **(env_kwargs or {})))
    venv.seed(seed)
    return VecMonitor(venv)


class CapTerminalPenalty(VecEnvWrapper):
    """Training only: the reward of a terminated step (slack cable, end stop) no lower than ``-cap``.

    The envs charge a terminated step -1 for every step left of the 5 s episode (up to -1150), so that ending early
    never pays.  To a discounted learner, ``1 / (1 - gamma)`` (50 at gamma 0.98) already says that: the most any
    continuation can cost.  A single -1000 transition among rewards in (-1, 0], by contrast, dominates the critic's
    squared error for thousands of updates (measured: SAC's critic loss rose from 0.5 to 40-85 after one early end
    and the run never recovered).  ``agents.train`` gives its EvalCallback the same cap (the returns differ only
    where an episode ends early); the evaluation suites score the env's own trajectories, not rewards."""

    def __init__(self, venv: VecEnv, cap: float) -> None:
        if not cap > 0:
            raise ValueError(f"terminal_penalty_cap={cap!r} must be positive")
        super().__init__(venv)
        self.cap = float(cap)

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, reward, done, infos = self.venv.step_wait()
        for i in np.flatnonzero(done):
            if not infos[i].get("TimeLimit.truncated", False):
                reward[i] = max(reward[i], -self.cap)
        return obs, reward, done, infos


class SameEpisodes(VecEnvWrapper):
    """Evaluation: every ``reset()`` reseeds the envs with ``seed`` (env ``i`` with ``seed + i``), so each of the
    EvalCallback's evaluations runs the very same episodes, one per env, side by side in one batched env."""

    def __init__(self, venv: VecEnv, seed: int) -> None:
        super().__init__(venv)
        self.base_seed = int(seed)

    def reset(self) -> np.ndarray:
        self.venv.seed(self.base_seed)
        return self.venv.reset()

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        return self.venv.step_wait()


class EpisodeRecorder(VecEnvWrapper):
    """Evaluation: per env, over its first episode since the last ``reset()``, the sum of squared acceleration
    errors against the ideal body, the samples, the largest payload speed, and whether the episode ended early
    (cable slack, end stop) rather than at its time limit.  Vectorised, once per step, from the native env's info
    arrays (wrap a :class:`NativeVecEnv`, or wrappers of one)."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self._clear()

    def _clear(self) -> None:
        n = self.num_envs
        self.sq, self.count, self.max_speed = np.zeros(n), np.zeros(n), np.zeros(n)
        self.ended, self.early = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)

    def reset(self) -> np.ndarray:
        self._clear()
        return self.venv.reset()

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, reward, done, infos = self.venv.step_wait()
        info = self.venv.last_info
        live = ~self.ended
        err = info["payload_acc"] - info["ideal_acc"]
        self.sq[live] += err[live] ** 2
        self.count[live] += 1
        self.max_speed[live] = np.maximum(self.max_speed[live], np.abs(info["payload_vel"][live]))
        for i in np.flatnonzero(done & live):
            self.ended[i] = True
            self.early[i] = not infos[i].get("TimeLimit.truncated", False)
        return obs, reward, done, infos

    def rms(self) -> np.ndarray:
        """Per env: the RMS acceleration error of the recorded episode (m/s^2)."""
        return np.sqrt(self.sq / np.maximum(self.count, 1))
