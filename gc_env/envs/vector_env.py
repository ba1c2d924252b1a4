"""A native vector env: ``num_envs`` rigs stepped by one kernel call (the same code as the single env)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from gc_env._jit import njit
from gc_env.envs.env import (
    JsonSpec,
    check_action,
    check_true_params,
    clip_observations,
    coerce_plant_args,
    observation_bounds,
)
from gc_env.sim import dynamics as dyn
from gc_env.sim.params import PlantParams, Randomization, resolve_gravity
from gc_env.sim.plant import PlantBatch
from gc_env.sim.reward import RewardWeights
from gc_env.sim.scenarios import Scenario, as_scenario

__all__ = ["GravityCompensationVectorEnv"]

_INFO_INDEX = np.array(dyn._INFO_SLOTS)
_NONE = np.zeros(0, dtype=np.int64)


class GravityCompensationVectorEnv(JsonSpec, VectorEnv):
    """``gym.make_vec("gc_env/GravityCompensation-v0", num_envs=N)``: N independent rigs, batched.

    Same arguments as :class:`gc_env.GravityCompensationEnv`, plus ``num_envs`` and ``max_episode_steps``
    (truncation, 1150 = 5 s by default from the registration); ``true_params`` may also be a list of one plant per
    rig, ``target_gravity`` a list of one per rig (then ``env.target_gravity`` is that array), and
    ``reset(options={"scenarios": [...]})`` gives each rig its own scenario (an evaluation batch of different cases,
    ``gc_env.protocol.evaluation.rollout_batch``).  ``reset(seed=s)`` seeds rig ``i`` with ``s + i``,
    as ``SyncVectorEnv`` does, so rig ``i`` reproduces a single env seeded ``s + i`` step for step.
    Autoreset: ``NEXT_STEP`` (the step after an episode ends returns the new episode's first observation, with
    reward 0).  ``info`` holds an array per key of the single env's info, ``termination_reason`` (object array)
    with its ``_termination_reason`` mask.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        params: PlantParams | Mapping[str, Any] | None = None,
        scenario: Scenario | str | Mapping[str, Any] = "random",
        randomize: bool = False,
        randomization: Randomization | Mapping[str, Any] | None = None,
        target_gravity: float | str | Sequence[float | str] = 0.0,
        reward_weights: RewardWeights | Mapping[str, float] | None = None,
        initial_position: float | None = None,
        true_params: PlantParams | Mapping[str, Any] | list[PlantParams] | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        if not isinstance(randomize, bool):
            raise ValueError(f"randomize={randomize!r} must be True or False")
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} must be a positive integer")
        if render_mode is not None:
            raise ValueError("the vector env does not render; use gym.make for a rendered single env")
        if max_episode_steps is not None and (not isinstance(max_episode_steps, int) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps={max_episode_steps!r} must be a positive integer or None")
        per_rig = None
        if isinstance(true_params, (list, tuple)) and all(isinstance(p, (PlantParams, Mapping)) for p in true_params):
            # one plant per rig (an evaluation batch of different rigs)
            if len(true_params) != num_envs:
                raise ValueError(f"true_params has {len(true_params)} plants for num_envs={num_envs}: give one per env")
            per_rig = [coerce_plant_args(params, p, randomization)[1] for p in true_params]
            true_params = None
        params, true_params, randomization = coerce_plant_args(params, true_params, randomization)
        for p in per_rig or [true_params]:
            check_true_params(params, p, randomize)
        self.params = params
        self.scenario = as_scenario(scenario)
        self.target_gravity = resolve_gravities(target_gravity, num_envs)
        self.max_episode_steps = max_episode_steps
        self.num_envs = num_envs
        self.render_mode = None
        low, high = observation_bounds(params)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._low, self._high = low.astype(np.float64), high.astype(np.float64)
        self._plant = PlantBatch(
            num_envs,
            params,
            target_gravity=self.target_gravity,
            reward_weights=reward_weights,
            randomization=(randomization or Randomization()) if randomize else None,
            initial_position=initial_position,
            true_params=per_rig if per_rig is not None else true_params,
        )
        self._rngs: list[np.random.Generator] = [seeding.np_random()[0] for _ in range(num_envs)]
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._scenarios: list[Scenario] = [self.scenario] * num_envs
        self._started = False

    @property
    def plant(self) -> PlantBatch:
        """The simulated rigs (true state)."""
        return self._plant

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds given for {self.num_envs} envs")
        scenario = self.scenario
        if options:
            unknown = set(options) - {"scenario", "scenarios", "reset_mask"}
            if unknown:
                raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: ['reset_mask', 'scenario', 'scenarios']")
            if "scenario" in options and "scenarios" in options:
                raise ValueError("reset options 'scenario' (one for every env) and 'scenarios' (one per env) exclude each other")
            if "scenario" in options:
                scenario = as_scenario(options["scenario"])
        mask = np.ones(self.num_envs, dtype=bool)
        if options and "reset_mask" in options:
            mask = check_reset_mask(options["reset_mask"], self.num_envs)
        chosen = np.flatnonzero(mask)
        per_env = None
        if options and "scenarios" in options:
            per_env = list(options["scenarios"])
            if len(per_env) != self.num_envs:
                raise ValueError(f"reset option 'scenarios' has {len(per_env)} scenarios for {self.num_envs} envs: one per env")
            per_env = [as_scenario(s) for s in per_env]
        for i in chosen:
            if seeds[i] is not None or not self._started:
                self._rngs[i], _ = seeding.np_random(seeds[i])
            self._scenarios[i] = scenario if per_env is None else per_env[i]
        self._reset_many(chosen)
        self._started = True
        return self._observations(), self._infos(None)

    def _reset_many(self, rigs: np.ndarray) -> None:
        """Start new episodes of ``rigs`` (their signals precomputed in one batch)."""
        if not len(rigs):
            return
        index = rigs.tolist()
        self._plant.reset_plants(index, [self._rngs[i] for i in index], [self._scenarios[i] for i in index])
        self._steps[rigs] = 0
        self._autoreset[rigs] = False

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        return self._step(check_action(actions, self.num_envs))

    def _step(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """``step`` with commands ``a`` (num_envs,) float64 already checked and clipped to [-1, 1]."""
        plant = self._plant
        resets = np.flatnonzero(self._autoreset) if self._autoreset.any() else _NONE
        self._reset_many(resets)
        if len(resets):
            saved = (plant.state[resets].copy(), plant.obs[resets].copy(), plant.cursor[resets].copy())
        plant.step(a)
        self._steps += 1
        reward = plant.reward.copy()
        code = plant.code.copy()
        if len(resets):
            plant.state[resets], plant.obs[resets], plant.cursor[resets] = saved
            self._steps[resets] = 0
            reward[resets] = 0.0
            code[resets] = 0
        terminated = np.empty(self.num_envs, dtype=bool)
        truncated = np.empty(self.num_envs, dtype=bool)
        _end_of_step(reward, code, self._steps, self.max_episode_steps or 0, terminated, truncated, self._autoreset)
        return self._observations(), reward, terminated, truncated, self._infos(code)

    def _observations(self) -> np.ndarray:
        out = np.empty(self._plant.obs.shape, dtype=np.float32)
        clip_observations(self._plant.obs, self._low, self._high, out)
        return out

    def _infos(self, code: np.ndarray | None) -> dict[str, Any]:
        # one gather into a fresh (key, env) array, then a row per key: cheaper than a copy per key
        values = self._plant.state.T[_INFO_INDEX]
        info: dict[str, Any] = dict(zip(dyn.INFO_KEYS, values, strict=True))
        if code is not None and code.any():
            reasons = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(code):
                reasons[i] = dyn.TERMINATION_REASONS[int(code[i])]
            info["termination_reason"] = reasons
            info["_termination_reason"] = code != 0
        return info


def resolve_gravities(target_gravity: Any, num_envs: int) -> float | np.ndarray:
    """The vector env's ``target_gravity``: one value (m/s^2 or a preset name) for every rig, as a float, or a
    list or array of one per rig, as a float array (num_envs,), so that one batch holds cases of several gravities."""
    if isinstance(target_gravity, (str, bool)) or np.ndim(target_gravity) == 0:
        return resolve_gravity(target_gravity)
    values = list(target_gravity)
    if len(values) != num_envs:
        raise ValueError(f"target_gravity has {len(values)} values for num_envs={num_envs}: give one, or one per env")
    return np.array([resolve_gravity(g) for g in values], dtype=np.float64)


def check_reset_mask(mask: Any, num_envs: int) -> np.ndarray:
    """``reset(options={"reset_mask": m})``: ``m`` must be a boolean array with one entry per env."""
    m = np.asarray(mask)
    if m.dtype != np.bool_ or m.shape != (num_envs,):
        raise ValueError(
            f"reset_mask must be a boolean array of shape ({num_envs},), one entry per env; got {m.dtype} of shape {m.shape}"
        )
    return m


@njit()
def _end_of_step(
    reward: np.ndarray,
    code: np.ndarray,
    steps: np.ndarray,
    max_steps: int,
    terminated: np.ndarray,
    truncated: np.ndarray,
    autoreset: np.ndarray,
) -> None:
    """A non-finite reward becomes -1e3 (in place); the termination, truncation and autoreset flags."""
    for b in range(reward.shape[0]):
        if not np.isfinite(reward[b]):
            reward[b] = -1e3
        terminated[b] = code[b] != 0
        # as gym.make's TimeLimit (and CartPoleVectorEnv): the time limit truncates whether or not the step also
        # terminated
        truncated[b] = max_steps > 0 and steps[b] >= max_steps
        autoreset[b] = terminated[b] or truncated[b]
