"""Training callbacks of our own (Stable-Baselines3 ``BaseCallback``)."""

from __future__ import annotations

import time

from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["WallClock"]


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
