"""Training callbacks of our own (Stable-Baselines3 ``BaseCallback``)."""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy

__all__ = ["AccuracyEval", "WallClock"]

#: the relative error an evaluation episode that ended early (cable slack, end stop) counts as: worse than any run
#: that stays taut can be, so a checkpoint that ends one is never kept over one that does not
EARLY_END_RATIO = 10.0


class WallClock(BaseCallback):
    """Pass as ``EvalCallback(callback_after_eval=...)``: after every evaluation, the env steps so far and the wall
    time since training started (s), so a learning curve can be drawn against wall time as well as steps."""

    def __init__(self) -> None:
        super().__init__(verbose=0)
        self.start: float | None = None
        self.timesteps: list[int] = []
        self.wall_time_s: list[float] = []

    def _init_callback(self) -> None:
        self.start = time.perf_counter()

    def _on_step(self) -> bool:
        assert self.start is not None
        self.timesteps.append(int(self.num_timesteps))
        self.wall_time_s.append(round(time.perf_counter() - self.start, 2))
        return True


class _ZeroAction:
    """The policy that adds nothing: the residual env's base controller alone (on the plain env, no torque)."""

    def __init__(self, action_shape: tuple[int, ...]) -> None:
        self.action_shape = action_shape

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        return np.zeros((len(obs), *self.action_shape), dtype=np.float32), state


class AccuracyEval(EvalCallback):
    """An ``EvalCallback`` that also scores every evaluation the way the suites score a controller, and keeps the
    model that scores best on that, in ``accurate_model_save_path/best_model.zip``.

    The score: for each evaluation episode (one per env of the batched eval env, :class:`agents.vec_env.SameEpisodes`)
    the RMS acceleration error against the ideal body divided by the zero action's on the very same episode (the
    residual env's base controller: the paper's, for the recommended configuration), then the mean over the episodes;
    an episode that ends early counts as :data:`EARLY_END_RATIO`.  Lower is better; below 1 beats the base.  The
    return, which the EvalCallback ranks by, is a bounded per-step reward that saturates on the large errors the RMS
    is made of; this ranks by the RMS itself, paired case by case as the suites compare with the paper's
    controller.  ``ratios`` holds the score of every evaluation.  The eval env must be a
    :class:`agents.vec_env.NativeVecEnv` (wrapped), with as many envs as ``n_eval_episodes``."""

    def __init__(self, eval_env: Any, *, accurate_model_save_path: str, **kwargs: Any) -> None:
        super().__init__(eval_env, **kwargs)
        if self.eval_env.num_envs != self.n_eval_episodes:
            raise ValueError(f"AccuracyEval needs one env per episode: {self.eval_env.num_envs} envs, "
                             f"{self.n_eval_episodes} episodes")  # fmt: skip
        self.accurate_model_save_path = accurate_model_save_path
        self.reference: np.ndarray | None = None
        self.ratios: list[float] = []
        self.best_ratio = np.inf
        self._sq = self._count = self._ended = self._early = None

    def _episode_errors(self, policy: Any) -> tuple[np.ndarray, np.ndarray]:
        """One evaluation of ``policy``: per episode, the RMS acceleration error and whether it ended early."""
        self._start_episodes()
        evaluate_policy(policy, self.eval_env, n_eval_episodes=self.n_eval_episodes, deterministic=True,
                        warn=False, callback=self._accumulate)  # fmt: skip
        return self._finish_episodes()

    def _start_episodes(self) -> None:
        n = self.n_eval_episodes
        self._sq, self._count = np.zeros(n), np.zeros(n)
        self._ended, self._early = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)

    def _finish_episodes(self) -> tuple[np.ndarray, np.ndarray]:
        return np.sqrt(self._sq / np.maximum(self._count, 1)), self._early.copy()

    def _accumulate(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        i = locals_["i"]
        if self._ended[i]:
            return
        info = self.eval_env.last_info  # the NativeVecEnv's, through the wrappers
        err = float(info["payload_acc"][i] - info["ideal_acc"][i])
        self._sq[i] += err * err
        self._count[i] += 1
        if locals_["done"]:
            self._ended[i] = True
            self._early[i] = not locals_["info"].get("TimeLimit.truncated", False)

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        self._accumulate(locals_, globals_)

    def _init_callback(self) -> None:
        super()._init_callback()
        os.makedirs(self.accurate_model_save_path, exist_ok=True)
        rms, early = self._episode_errors(_ZeroAction(self.eval_env.action_space.shape))
        if early.any() or not (rms > 0).all():
            raise ValueError("the zero action ends an evaluation episode early: no reference to score against")
        self.reference = rms

    def _on_step(self) -> bool:
        evaluating = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        if evaluating:
            self._start_episodes()
        result = super()._on_step()
        if evaluating:
            assert self.reference is not None
            rms, early = self._finish_episodes()
            ratio = float(np.where(early, EARLY_END_RATIO, rms / self.reference).mean())
            self.ratios.append(round(ratio, 5))
            self.logger.record("eval/acc_error_ratio", ratio)
            if ratio < self.best_ratio:
                self.best_ratio = ratio
                self.model.save(os.path.join(self.accurate_model_save_path, "best_model"))
        return result
