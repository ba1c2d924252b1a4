"""The Gymnasium environment of the active Z gravity compensation rig."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec

from gc_env._jit import nan_max, nan_min, njit
from gc_env.sim import dynamics as dyn
from gc_env.sim.params import PlantParams, Randomization, resolve_gravity
from gc_env.sim.plant import PlantBatch
from gc_env.sim.reward import RewardWeights
from gc_env.sim.scenarios import Scenario, as_scenario, scenario_config

__all__ = ["OBS_NAMES", "GravityCompensationEnv", "JsonSpec", "check_action", "observation_bounds"]

#: names of the observation entries, in order
OBS_NAMES = ("tension", "tension_reference", "encoder_position", "velocity_estimate", "last_command")



def observation_bounds(p: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """Finite float32 bounds of the observation for nominal parameters ``p``."""
    t_lo = (-p.adc_range - p.gauge_offset) / p.gauge_gain
    t_hi = (p.adc_range - p.gauge_offset) / p.gauge_gain
    ref = 2.0 * p.payload_mass * max(p.gravity, 1.0) * 1.5 + 1.0
    travel = 4.0 * p.half_stroke + 1.0
    low = np.array([t_lo, -ref, -travel, -dyn.VELOCITY_LIMIT, -1.0], dtype=np.float32)
    high = np.array([t_hi, ref, travel, dyn.VELOCITY_LIMIT, 1.0], dtype=np.float32)
    return low, high


class JsonSpec:
    """Mixin of the envs: ``env.spec`` keeps a scenario object in ``spec.kwargs`` in its JSON form
    (:func:`gc_env.sim.scenarios.scenario_config`), so ``EnvSpec.from_json(env.spec.to_json())`` makes the same env.

    The dataclass arguments need nothing: ``to_json`` writes ``params``, ``true_params``, ``randomization`` and
    ``reward_weights`` as mappings of their fields, which the envs accept.  A scenario, though, would become the
    fields without the kind."""

    _spec: EnvSpec | None = None

    @property
    def spec(self) -> EnvSpec | None:
        return self._spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        scenario = None if value is None else value.kwargs.get("scenario")
        if isinstance(scenario, Scenario):
            try:
                config = scenario_config(scenario)
            except ValueError:  # a user's own Scenario class: kept as the object (its spec does not round-trip)
                config = scenario
            value = dataclasses.replace(value, kwargs={**value.kwargs, "scenario": config})
        self._spec = value


def coerce_plant_args(
    params: PlantParams | Mapping[str, Any] | str | None,
    true_params: PlantParams | Mapping[str, Any] | str | None,
    randomization: Randomization | Mapping[str, Any] | None,
) -> tuple[PlantParams, PlantParams | None, Randomization | None]:
    """The plant arguments of the envs as dataclasses: each may also be a mapping of its fields (the form of
    JSON env kwargs and of ``env.spec.to_json()``), e.g. ``params={"static_friction": 0.008}`` or
    ``randomization={"friction": [0.5, 2.0]}``; the fields not named keep their defaults.  ``params`` and
    ``true_params`` may also be the path of a JSON file of PlantParams fields (``params="rig.json"``, the
    identified rig ``python -m gc_env.identify fit`` writes: ``PlantParams.to_json``)."""
    return (
        PlantParams.coerce(params) or PlantParams(),
        PlantParams.coerce(true_params, "true_params"),
        Randomization.coerce(randomization),
    )


def check_true_params(params: PlantParams, true_params: PlantParams | None, randomize: bool) -> None:
    """Validate the ``true_params`` kwarg against the nominal ``params``."""
    if true_params is None:
        return
    if randomize:
        raise ValueError("true_params fixes the simulated plant: it cannot be combined with randomize=True")
    if true_params.substeps != params.substeps or true_params.sample_rate != params.sample_rate:
        raise ValueError("true_params must share substeps and sample_rate with params")


def check_action(action: Any, num: int) -> np.ndarray:
    """Validate and clip commands: shape (num, 1) or broadcastable; NaN/inf, and anything but real numbers (strings,
    complex numbers, booleans, objects), raise ``ValueError``."""
    raw = np.asarray(action) if not isinstance(action, (str, bytes)) else None
    if raw is None or raw.dtype.kind not in "iuf":
        kind = type(action).__name__ if raw is None else f"{type(action).__name__} of dtype {raw.dtype}"
        raise ValueError(f"action must be real numbers (a float array of shape (1,) in [-1, 1]), got {kind}: {action!r}")
    a = raw.astype(np.float64, copy=False)
    if a.size != num:
        raise ValueError(f"action has shape {np.shape(action)}; expected {num} value(s) (action space shape (1,))")
    out = np.empty(num)
    if not _clip_unit(a.reshape(num), out):
        raise ValueError(f"action must be finite, got {action!r}")
    return out


@njit()
def _clip_unit(a: np.ndarray, out: np.ndarray) -> bool:
    """``np.clip(a, -1, 1)`` into ``out``; False if ``a`` holds a NaN or an infinity."""
    finite = True
    for i in range(a.shape[0]):
        finite = finite and np.isfinite(a[i])
        out[i] = nan_min(nan_max(a[i], -1.0), 1.0)
    return finite


@njit()
def clip_observations(obs: np.ndarray, low: np.ndarray, high: np.ndarray, out: np.ndarray) -> None:
    """``np.minimum(np.maximum(obs, low), high).astype(np.float32)`` into ``out`` (rows of observations, bounds per
    column): ``np.clip``'s values (but for the sign of a zero at a zero bound) without numpy's per-call dispatch."""
    for b in range(obs.shape[0]):
        for k in range(obs.shape[1]):
            out[b, k] = nan_min(nan_max(obs[b, k], low[k]), high[k])


class GravityCompensationEnv(JsonSpec, gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description

    The active Z gravity compensation rig of White and Xu (CMU, 1992): a payload (the robot) hangs from a cable
    over a pulley to a counterweight; a torque motor on the pulley modulates the cable tension so the payload moves
    as if weightless.  The agent commands the motor; it is scored on how closely the payload follows the *ideal
    body*, the same payload under the same external force with no gravity compensation system attached.

    The plant (``gc_env.sim.dynamics``): elastic cable segments with lightly damped modes near 18 Hz and 28 Hz at
    mid-stroke (or the paper's rigid model), Tustin static/Coulomb/viscous friction on the pulley with true
    sticking, a torque servo with saturation and a short lag, a strain gauge through a 12-bit A/D, an encoder, and
    one sample of delay between sensing and actuation.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the motor torque command as a fraction of ``params.max_torque``
    (0.104 N m by default).  Out-of-range values are clipped; NaN or inf, and anything but real numbers (a string,
    a complex number, a bool, an object), raise ``ValueError``.  The command issued
    at step ``n`` reaches the motor at step ``n + 1`` (the loop's one-sample delay).

    ## Observation Space

    Only what the rig's controller can sense, in SI units, float32:

    | index | signal | unit | min | max |
    |---|---|---|---|---|
    | 0 | measured payload cable tension (strain gauge, A/D, calibrated) | N | -9.85 | 9.02 |
    | 1 | tension reference (what the cable should hold) | N | -(3 m1 g + 1) | 3 m1 g + 1 |
    | 2 | encoder position, payload-equivalent (R * angle), zeroed at reset | m | -(4 s + 1) | 4 s + 1 |
    | 3 | velocity estimate: encoder first difference * sample rate | m/s | -20 | 20 |
    | 4 | last command (the one the motor will apply next) | 1 | -1 | 1 |

    (``s`` = ``params.half_stroke``; the table's numbers are for the default parameters.)

    ## Rewards

    ``gc_env.sim.reward``: ``-c / (1 + c)`` with ``c = w_a (e_a/s_a)^2 + w_v (e_v/s_v)^2 + w_p (e_p/s_p)^2 + w_u u^2``,
    the weighted squared acceleration, velocity and position error against the ideal body and the command ``u``
    (scales 1 m/s^2, 0.1 m/s, 0.05 m): in (-1, 0], 0 for a perfect match.  A terminated step also costs -1 for every
    step left of a 5 s episode, so ending early never pays.

    ## Starting State

    At rest at ``initial_position`` (or the scenario's, else mid-stroke) with both cables in static equilibrium and
    the motor holding the nominal mass-imbalance torque; the ideal body starts at the same place, at rest.

    ## Episode End

    Terminated on a slack cable (``"cable_slack"``), an end stop (``"end_stop"``, ``|z| > half_stroke``) or a
    non-finite state (``"non_finite"``), reported as ``info["termination_reason"]``.  Truncated after 5 s
    (``max_episode_steps=1150`` at 230 Hz, set in the registration).  ``step()`` after a termination raises
    ``RuntimeError`` until ``reset()``.

    ## Rendering

    One frame per control step (matplotlib: the rig and the error traces); ``metadata["render_fps"]`` is the
    control rate, ``params.sample_rate``, so a ``gymnasium.wrappers.RecordVideo`` plays in real time (200 steps:
    200/230 of a second).  ``RecordVideo(env, folder, fps=30)`` plays the same frames 230/30 times slower
    (docs/environment.md).

    ## Arguments

    * ``params``: :class:`gc_env.PlantParams` (nominal plant; default: the paper's rig), a mapping of its
      fields (``{"static_friction": 0.008}``; the others keep their defaults), or the path of a JSON file of
      them (``"rig.json"``: an identified rig, ``docs/identification.md``).
    * ``scenario``: a :class:`gc_env.sim.scenarios.Scenario`, a name in ``gc_env.sim.scenarios.SCENARIO_NAMES``
      (default ``"random"``: random robot motion with rests) or a mapping ``{kind: keyword arguments}``
      (``gc_env.sim.scenarios.as_scenario``); per episode also ``reset(options={"scenario": ...})``.
    * ``randomize``: draw a plant around ``params`` at every reset (``randomization``, a
      :class:`gc_env.Randomization` or a mapping of its ranges such as ``{"friction": [0.5, 2.0]}``, sets them).
    * ``target_gravity``: m/s^2 or ``"lunar"`` / ``"mars"``; the static support carries the target weight.
    * ``reward_weights``: :class:`gc_env.RewardWeights`, or a mapping of its fields (``{"velocity": 0.2}``, as
      JSON env kwargs give it; the others keep their defaults).
    * ``initial_position``: payload height at reset, m (overrides the scenario's).
    * ``true_params``: the plant actually simulated, when it should differ from the nominal ``params`` the
      controller reads (held-out plants; an alternative to ``randomize``); a PlantParams or a mapping, as ``params``.

    Every argument has a JSON form, so ``EnvSpec.from_json(env.spec.to_json())`` makes the same env.
    * ``render_mode``: ``"rgb_array"`` or ``"human"``.

    ## Version History

    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 230.0}  # per instance: params.sample_rate

    def __init__(
        self,
        params: PlantParams | Mapping[str, Any] | str | None = None,
        scenario: Scenario | str | Mapping[str, Any] = "random",
        randomize: bool = False,
        randomization: Randomization | Mapping[str, Any] | None = None,
        target_gravity: float | str = 0.0,
        reward_weights: RewardWeights | Mapping[str, float] | None = None,
        initial_position: float | None = None,
        true_params: PlantParams | Mapping[str, Any] | str | None = None,
        render_mode: str | None = None,
    ) -> None:
        super().__init__()
        params, true_params, randomization = coerce_plant_args(params, true_params, randomization)
        check_true_params(params, true_params, randomize)
        if not isinstance(randomize, bool):
            raise ValueError(f"randomize={randomize!r} must be True or False")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} must be None or one of {self.metadata['render_modes']}")
        # initial_position and target_gravity against the plant are checked by PlantBatch (shared with the vector env)
        self.params = params
        self.scenario = as_scenario(scenario)
        self.randomize = randomize
        self.target_gravity = resolve_gravity(target_gravity)
        self.render_mode = render_mode
        # a frame per control step: a video at the control rate plays in real time (RecordVideo reads render_fps)
        self.metadata = {**self.metadata, "render_fps": params.sample_rate}
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        low, high = observation_bounds(params)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._low, self._high = low.astype(np.float64), high.astype(np.float64)
        self._plant = PlantBatch(
            1,
            params,
            target_gravity=self.target_gravity,
            reward_weights=reward_weights,
            randomization=(randomization or Randomization()) if randomize else None,
            initial_position=initial_position,
            true_params=true_params,
        )
        self.reward_weights = self._plant.reward_weights  # validated (and built from a mapping) by the plant
        self._renderer: Any = None
        self._started = False
        self._ended: str | None = None  # the termination reason, until the next reset
        self._command = np.zeros(1)  # the validated command handed to the kernel (reused: no per-step allocation)

    # --- the API ---

    @property
    def episode_params(self) -> PlantParams:
        """The true parameters of the current episode (differ from ``params`` with ``randomize=True``)."""
        return self._plant.episode_params[0]

    @property
    def plant(self) -> PlantBatch:
        """The simulated rig (true state; for oracles and analysis, not for controllers)."""
        return self._plant

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        scenario = self.scenario
        if options:
            unknown = set(options) - {"scenario"}
            if unknown:
                raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: ['scenario']")
            if "scenario" in options:
                scenario = as_scenario(options["scenario"])
        self._plant.reset_plant(0, self.np_random, scenario)
        self._started = True
        self._ended = None
        if self.render_mode is not None:
            self._ensure_renderer().reset()
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._plant.info(0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self._ended is not None:  # the plant's state is past a cable going slack or an end stop: meaningless
            raise RuntimeError(f"the episode has terminated ({self._ended}): call reset() before step()")
        plant = self._plant
        plant.step(self._check_action(action))
        info = plant.info(0)
        reason = plant.termination_reason(0)
        terminated = reason is not None
        if terminated:
            info["termination_reason"] = reason
            self._ended = reason
        reward = float(plant.reward[0])
        if not math.isfinite(reward):
            reward = -1e3
        if self._renderer is not None:
            self._renderer.record(info)
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, False, info

    def _check_action(self, action: Any) -> np.ndarray:
        """``check_action(action, 1)``, with a fast path for the usual float array of shape (1,): the env must not
        be the slow part of a training loop, and numpy's per-call overhead is most of a step's cost."""
        if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":
            v = float(action[0])  # exact: widening to float64, as np.asarray(action, dtype=np.float64)
            if math.isfinite(v):
                self._command[0] = -1.0 if v < -1.0 else 1.0 if v > 1.0 else v
                return self._command
        return check_action(action, 1)

    def _observation(self) -> np.ndarray:
        out = np.empty((1, dyn.OBS_SIZE), dtype=np.float32)
        clip_observations(self._plant.obs, self._low, self._high, out)
        return out[0]

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        return self._ensure_renderer().draw(self._plant.state[0], self._plant.info(0))

    def _ensure_renderer(self) -> Any:
        if self._renderer is None:
            from gc_env.envs.render import Renderer

            self._renderer = Renderer(self.params, self.render_mode)
        return self._renderer

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
