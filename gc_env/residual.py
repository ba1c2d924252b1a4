"""The residual environment: the agent adds a torque to the paper's PI controller."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .env import GravityCompensationEnv, check_action
from .params import PlantParams, Randomization
from .reward import RewardWeights
from .scenarios import Scenario

__all__ = ["RESIDUAL_OBS_NAMES", "ResidualGravityCompensationEnv"]

#: scales of the residual observation (each entry is divided by its scale)
TENSION_SCALE = 0.2  # N
VELOCITY_SCALE = 0.2  # m/s
HISTORY = 4

RESIDUAL_OBS_NAMES = (
    "tension_error",  # (reference - measured) / 0.2 N
    "reference_offset",  # (reference - m1_nominal g) / 1 N
    "velocity_estimate",  # / 0.2 m/s
    "encoder_position",  # / half_stroke
    "last_total_command",  # in [-1, 1] of max_torque
    "last_residual",  # the agent's last action, in [-1, 1]
    "applied_residual",  # the low-passed residual the motor gets, in [-1, 1] of residual_torque
    *(f"tension_error_lag{k}" for k in range(1, HISTORY + 1)),
    *(f"velocity_lag{k}" for k in range(1, HISTORY + 1)),
    "filtered_tension_error",  # (filtered tension - reference) / 0.2 N, the PI's input
    "pi_torque",  # / residual_torque
    "offset_drift",  # (offset buffer - nominal imbalance torque) / residual_torque
    "fuzzy_torque",  # / residual_torque
)


class ResidualGravityCompensationEnv(gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description

    The rig of :class:`gc_env.GravityCompensationEnv` with the paper's controller in the loop: every step the
    base controller (Butterworth filter + PI + offset buffer, ``base="pi"``; or with the fuzzy friction compensator,
    ``base="pi_fuzzy"``) computes its torque from the sensors, the agent's action in [-1, 1] is scaled to
    ``+/- residual_torque`` N m, low-passed (first order, ``residual_time_constant``) and added, and the sum
    saturates at the motor limit.  The question it poses: can an
    agent learn the friction (and inertia) compensation the fuzzy system was designed for?

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: residual torque / ``residual_torque`` (0.01 N m by default, 1.5 times the
    nominal breakaway torque).  Clipped if out of range; NaN/inf raise ``ValueError``.

    ## Observation Space

    Normalised inside the env (no external normalisation wrapper needed), float32 in [-10, 10]:
    the base env's sensor signals, the base controller's internal state and a short history, so the agent's
    decision problem stays Markov under the one-sample sensing delay.

    | index | signal | scale |
    |---|---|---|
    | 0 | tension error, reference - measured | 0.2 N |
    | 1 | reference - nominal payload weight | 1 N |
    | 2 | velocity estimate (encoder difference) | 0.2 m/s |
    | 3 | encoder position | half_stroke |
    | 4 | last total command (base + residual, saturated) | max_torque |
    | 5 | last residual action | 1 |
    | 6 | applied (low-passed) residual | residual_torque |
    | 7-10 | tension error 1-4 samples ago | 0.2 N |
    | 11-14 | velocity estimate 1-4 samples ago | 0.2 m/s |
    | 15 | base controller's filtered tension - reference | 0.2 N |
    | 16 | base controller's PI torque (integral state) | residual_torque |
    | 17 | offset buffer - nominal imbalance torque | residual_torque |
    | 18 | fuzzy friction compensation torque (0 with ``base="pi"``) | residual_torque |

    ## Rewards

    The base env's reward minus ``smoothness * (a_n - a_{n-1})^2`` on the residual action (default 1.0): a
    chattering residual rings the lightly damped cable modes.  With a zero residual the reward is the base env's.

    ## Starting State, Episode End

    As :class:`gc_env.GravityCompensationEnv` (same ``params``, ``scenario``, ``randomize``, info keys and
    termination reasons).  ``info`` also has ``base_torque`` and ``residual_torque`` (N m).

    ## Version History

    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(
        self,
        base: str = "pi",
        residual_torque: float = 0.01,
        residual_time_constant: float = 0.02,
        smoothness: float = 1.0,
        params: PlantParams | None = None,
        scenario: Scenario | str = "random",
        randomize: bool = False,
        randomization: Randomization | None = None,
        target_gravity: float | str = 0.0,
        reward_weights: RewardWeights | None = None,
        initial_position: float | None = None,
        true_params: PlantParams | None = None,
        render_mode: str | None = None,
    ) -> None:
        super().__init__()
        if base not in ("pi", "pi_fuzzy"):
            raise ValueError(f"base={base!r} must be 'pi' or 'pi_fuzzy'")
        if not (isinstance(residual_torque, (int, float)) and 0 < residual_torque <= 1.0):
            raise ValueError(f"residual_torque={residual_torque!r} must be a number in (0, 1] N m")
        if not (isinstance(smoothness, (int, float)) and 0 <= smoothness < 1e6):
            raise ValueError(f"smoothness={smoothness!r} must be a non-negative number")
        self.smoothness = float(smoothness)
        if not (isinstance(residual_time_constant, (int, float)) and 0 <= residual_time_constant <= 1.0):
            raise ValueError(f"residual_time_constant={residual_time_constant!r} must be a number in [0, 1] s")
        dt = (params or PlantParams()).sample_period
        #: weight of the new action in the residual's first-order low-pass (1 = no filter)
        self._blend = 1.0 - float(np.exp(-dt / residual_time_constant)) if residual_time_constant > 0 else 1.0
        self.inner = GravityCompensationEnv(
            params=params,
            scenario=scenario,
            randomize=randomize,
            randomization=randomization,
            target_gravity=target_gravity,
            reward_weights=reward_weights,
            initial_position=initial_position,
            true_params=true_params,
            render_mode=render_mode,
        )
        from baselines import PaperController, PIController  # baselines builds on gc_env: import late

        self.base = base
        self.controller = PIController(self.inner) if base == "pi" else PaperController(self.inner)
        self.params = self.inner.params
        self.residual_torque = float(residual_torque)
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        size = len(RESIDUAL_OBS_NAMES)
        self.observation_space = spaces.Box(-10.0, 10.0, shape=(size,), dtype=np.float32)
        self._weight = self.params.payload_mass * self.params.gravity
        self._errors = np.zeros(HISTORY + 1)
        self._velocities = np.zeros(HISTORY + 1)
        self._last_total = 0.0
        self._last_residual = 0.0
        self._applied = 0.0
        self._base_command = 0.0

    @property
    def episode_params(self) -> PlantParams:
        return self.inner.episode_params

    @property
    def plant(self):
        return self.inner.plant

    def _push(self, obs: np.ndarray) -> None:
        """Shift the history by one sample and record the newest."""
        self._errors[1:] = self._errors[:-1]
        self._velocities[1:] = self._velocities[:-1]
        self._errors[0] = (obs[1] - obs[0]) / TENSION_SCALE
        self._velocities[0] = obs[3] / VELOCITY_SCALE

    def _features(self, obs: np.ndarray) -> np.ndarray:
        head = np.array(
            [
                self._errors[0],
                (obs[1] - self._weight) / 1.0,
                self._velocities[0],
                obs[2] / self.params.half_stroke,
                self._last_total,
                self._last_residual,
                self._applied,
            ]
        )
        c = self.controller.internal_state()[0]  # columns: baselines.pi.INTERNAL_STATE_NAMES
        scale = self.residual_torque
        ctrl = np.array(
            [
                (c[0] - obs[1]) / TENSION_SCALE,  # filtered tension against the reference
                c[2] / scale,  # PI torque
                (c[3] - self.params.imbalance_torque) / scale,  # offset buffer drift
                c[4] / scale,  # fuzzy torque (0 with base="pi")
            ]
        )
        out = np.concatenate([head, self._errors[1:], self._velocities[1:], ctrl])
        return np.clip(out, -10.0, 10.0).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        obs, info = self.inner.reset(seed=seed, options=options)
        self.controller.reset()
        self._errors[:] = (obs[1] - obs[0]) / TENSION_SCALE
        self._velocities[:] = 0.0
        self._last_total = float(obs[4])
        self._last_residual = 0.0
        self._applied = 0.0
        base, _ = self.controller.predict(obs, deterministic=True)
        self._base_command = float(np.asarray(base).reshape(-1)[0])
        info = dict(info, base_torque=self._base_command * self.params.max_torque, residual_torque=0.0)
        return self._features(obs), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        residual = float(check_action(action, 1)[0])
        tmax = self.params.max_torque
        base_torque = self._base_command * tmax
        # a first-order low-pass keeps the residual's energy below the cable modes (18-28 Hz)
        self._applied += self._blend * (residual - self._applied)
        residual_torque = self._applied * self.residual_torque
        total = float(np.clip(self._base_command + residual_torque / tmax, -1.0, 1.0))  # exact when residual = 0
        obs, reward, terminated, truncated, info = self.inner.step(np.array([total]))
        # chattering residuals ring the lightly damped cable modes: penalise the action's rate of change
        reward = float(reward) - self.smoothness * (residual - self._last_residual) ** 2
        self._last_total = total
        self._last_residual = residual
        self._push(obs)
        info["base_torque"] = base_torque
        info["residual_torque"] = residual_torque
        base, _ = self.controller.predict(obs, deterministic=True)
        self._base_command = float(np.asarray(base).reshape(-1)[0])
        return self._features(obs), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        return self.inner.render()

    def close(self) -> None:
        self.inner.close()
