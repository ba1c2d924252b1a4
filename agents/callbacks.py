"""Training callbacks of our own (Stable-Baselines3 ``BaseCallback``)."""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy

from gc_env.protocol.evaluation import MOVE_THRESHOLD

from .vec_env import EpisodeRecorder

__all__ = ["AccuracyEval", "TimeLimit", "WallClock", "evaluate_now"]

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


class TimeLimit(BaseCallback):
    """Stop training once ``seconds`` of wall time have passed since ``start`` (a ``time.perf_counter()`` reading;
    default: when training starts): a budget that holds on a slower or busier machine.  ``stopped_at`` is the env
    step it stopped at (None: the run ended on its step budget).

    With ``evaluation`` (an ``EvalCallback`` placed after this one in the same ``CallbackList``), the model it stops
    with is evaluated too, unless the last evaluation is less than half an evaluation period old: the cut never
    throws away the steps since the last evaluation unseen."""

    def __init__(self, seconds: float, evaluation: EvalCallback | None = None, start: float | None = None) -> None:
        super().__init__(verbose=0)
        if not seconds > 0:
            raise ValueError(f"TimeLimit needs a positive number of seconds, got {seconds!r}")
        self.seconds = float(seconds)
        self.evaluation = evaluation
        self.start: float | None = start
        self.stopped_at: int | None = None

    def _init_callback(self) -> None:
        if self.start is None:
            self.start = time.perf_counter()

    def _on_step(self) -> bool:
        assert self.start is not None
        if time.perf_counter() - self.start < self.seconds:
            return True
        self.stopped_at = int(self.num_timesteps)
        ev = self.evaluation
        if ev is not None and ev.eval_freq > 0:
            last = ev.n_calls - ev.n_calls % ev.eval_freq  # the calls at the last periodic evaluation
            if 2 * (ev.n_calls + 1 - last) >= ev.eval_freq:
                ev.eval_freq = ev.n_calls + 1  # its next call, in this step, evaluates (n_calls % eval_freq == 0)
        return False


def evaluate_now(evaluation: EvalCallback) -> None:
    """Run one evaluation of ``evaluation`` (an ``EvalCallback``, or :class:`AccuracyEval`) on the model as it is
    now, with everything its periodic evaluations do (the log, the best model saved, the callbacks after it).  For
    after ``learn()``: a run shorter than one evaluation period still gets the evaluation its kept model needs."""
    evaluation.eval_freq = evaluation.n_calls + 1  # its next call evaluates (n_calls % eval_freq == 0)
    evaluation.on_step()


class _ZeroAction:
    """The policy that adds nothing: the residual env's base controller alone."""

    def __init__(self, action_shape: tuple[int, ...]) -> None:
        self.action_shape = action_shape

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        return np.zeros((len(obs), *self.action_shape), dtype=np.float32), state


def _recorder(venv: Any) -> EpisodeRecorder:
    while not isinstance(venv, EpisodeRecorder):
        if not hasattr(venv, "venv"):
            raise ValueError("AccuracyEval's eval envs must wrap an agents.vec_env.EpisodeRecorder")
        venv = venv.venv
    return venv


class AccuracyEval(EvalCallback):
    """An ``EvalCallback`` that also scores every evaluation the way the suites score a controller, and keeps the
    model that scores best on that in ``accurate_model_save_path/best_model.zip``.

    - **Accuracy**: for each evaluation episode (one per env of the batched eval env,
      :class:`agents.vec_env.SameEpisodes`), the RMS acceleration error against the ideal body divided by the zero
      action's on the very same episode (the residual env's base controller), averaged over the episodes; an
      episode that ends early counts as :data:`EARLY_END_RATIO`.  Below 1 beats the base.
    - **Stillness** (with ``rest_env``, rests on randomised rigs, one per env): the rests on which the policy moves
      the payload faster than ``gc_env.protocol.evaluation.MOVE_THRESHOLD`` while the base holds it, the suites' jolt.

    A checkpoint is better with fewer such jolts, then with a lower ratio.  The return, which the EvalCallback ranks
    by, is a bounded per-step reward that saturates on the large errors the RMS is made of; this ranks by what the
    suites score, paired episode by episode as they compare with the paper's controller.  ``ratios`` and ``jolts``
    hold every evaluation's.  The envs must wrap an :class:`agents.vec_env.EpisodeRecorder` with one env per
    episode."""

    def __init__(self, eval_env: Any, *, accurate_model_save_path: str, rest_env: Any = None, **kwargs: Any) -> None:
        super().__init__(eval_env, **kwargs)
        if self.eval_env.num_envs != self.n_eval_episodes:
            raise ValueError(f"AccuracyEval needs one env per episode: {self.eval_env.num_envs} envs, "
                             f"{self.n_eval_episodes} episodes")  # fmt: skip
        self.recorder = _recorder(self.eval_env)
        self.rest_env = rest_env
        self.rest_recorder = None if rest_env is None else _recorder(rest_env)
        self.accurate_model_save_path = accurate_model_save_path
        self.reference: np.ndarray | None = None
        self.base_moves: np.ndarray | None = None
        self.ratios: list[float] = []
        self.jolts: list[int] = []
        self.best: tuple[int, float] = (10**9, np.inf)
        self.best_index: int | None = None  # of the evaluation kept: ratios[best_index], jolts[best_index]

    def _episode_errors(self, policy: Any) -> tuple[np.ndarray, np.ndarray]:
        """One evaluation of ``policy``: per episode, the RMS acceleration error and whether it ended early."""
        evaluate_policy(policy, self.eval_env, n_eval_episodes=self.n_eval_episodes, deterministic=True, warn=False)
        return self.recorder.rms(), self.recorder.early.copy()

    def _rest_moves(self, policy: Any) -> np.ndarray:
        """Per rest episode: did ``policy`` move the resting payload?"""
        evaluate_policy(policy, self.rest_env, n_eval_episodes=self.rest_env.num_envs, deterministic=True, warn=False)
        return self.rest_recorder.max_speed > MOVE_THRESHOLD

    def _init_callback(self) -> None:
        super()._init_callback()
        os.makedirs(self.accurate_model_save_path, exist_ok=True)
        zero = _ZeroAction(self.eval_env.action_space.shape)
        rms, early = self._episode_errors(zero)
        if early.any() or not (rms > 0).all():
            raise ValueError("the zero action ends an evaluation episode early: no reference to score against")
        self.reference = rms
        if self.rest_env is not None:
            self.base_moves = self._rest_moves(zero)

    def _on_step(self) -> bool:
        evaluating = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        result = super()._on_step()  # evaluates the model on eval_env (the recorder sees it)
        if evaluating:
            assert self.reference is not None
            ratio = float(np.where(self.recorder.early, EARLY_END_RATIO, self.recorder.rms() / self.reference).mean())
            jolts = 0
            if self.rest_env is not None:
                assert self.base_moves is not None
                jolts = int((self._rest_moves(self.model) & ~self.base_moves).sum())
            self.ratios.append(round(ratio, 5))
            self.jolts.append(jolts)
            self.logger.record("eval/acc_error_ratio", ratio)
            self.logger.record("eval/rest_jolts", jolts)
            if (jolts, ratio) < self.best:
                self.best, self.best_index = (jolts, ratio), len(self.ratios) - 1
                self.model.save(os.path.join(self.accurate_model_save_path, "best_model"))
        return result
