"""The residual environment: the agent adds a torque to the paper's PI controller."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from baselines.safety import GATE_REFERENCES, SHIELD_FLOOR, Departures, rest_gate_change_step, shield_model, shield_step
from gc_env._jit import nan_max, nan_min, njit
from gc_env.envs.env import GravityCompensationEnv, JsonSpec, check_action
from gc_env.envs.vector_env import GravityCompensationVectorEnv
from gc_env.sim.params import PlantParams, Randomization
from gc_env.sim.plant import PlantBatch
from gc_env.sim.reward import RewardWeights
from gc_env.sim.scenarios import Scenario

__all__ = [
    "BASES",
    "BASE_CONTROLLERS",
    "ESTIMATOR_NAMES",
    "MAX_HISTORY",
    "RESIDUAL_OBS_NAMES",
    "ResidualCore",
    "ResidualGravityCompensationEnv",
    "ResidualGravityCompensationVectorEnv",
    "register_base",
    "register_estimator",
]

#: scales of the residual observation (each entry is divided by its scale)
TENSION_SCALE = 0.2  # N
VELOCITY_SCALE = 0.2  # m/s
#: past samples of the tension error and velocity in the observation, by default
HISTORY = 4
#: the base controllers ``baselines`` provides: the paper's PI (with filter and offset buffer), the paper's complete
#: controller, that with the breakaway kick of :class:`baselines.BreakawayKickController` (not the paper's), and that
#: with the cable damping of :class:`baselines.CableDampingController` (the paper's closing suggestion), and that with
#: feedback of the estimated velocity and position deviation (:class:`baselines.StateFeedbackController`)
BASES = ("pi", "pi_fuzzy", "pi_fuzzy_kick", "pi_fuzzy_damped", "pi_fuzzy_damped_kick", "pi_fuzzy_state")
#: base controllers by name: ``factory(env) -> controller`` with the batched ``predict``, ``predict_rows``, ``reset``
#: and ``internal_state`` of :class:`baselines.PIController`.  The env gets its base controller passed in this way,
#: so that gc_env imports nothing of the layers above it: ``baselines`` registers the names of :data:`BASES` when it
#: is imported, which ``gym.make`` of the residual env ids does (their entry points are in ``baselines``).
BASE_CONTROLLERS: dict[str, Callable[[Any], Any]] = {}


def register_base(name: str, factory: Callable[[Any], Any]) -> None:
    """Make ``base=name`` build its controller with ``factory(env)`` (``env`` is the inner plain env or vector env)."""
    if not (isinstance(name, str) and name) or not callable(factory):
        raise ValueError(f"register_base needs a name and a callable, got {name!r} and {factory!r}")
    BASE_CONTROLLERS[name] = factory


#: the estimator's entries appended to the residual observation with ``estimator_obs=True``
ESTIMATOR_NAMES = ("acc_deviation", "vel_deviation", "pos_deviation", "external_force")
#: their scales: the reward's (1 m/s^2, 0.1 m/s, 0.05 m) and 1 N
ESTIMATOR_SCALES = np.array([1.0, 0.1, 0.05, 1.0])
#: ``factory(env) -> estimator`` of the state deviation (``start(obs, mask)``, ``update(obs, episode_start)``,
#: ``deviation`` (n, 3), ``external_force`` (n,)): ``baselines`` registers :class:`baselines.StateDeviationEstimator`
ESTIMATOR: dict[str, Callable[[Any], Any]] = {}


def register_estimator(factory: Callable[[Any], Any]) -> None:
    """Make ``estimator_obs=True`` build its state-deviation estimator with ``factory(env)``."""
    if not callable(factory):
        raise ValueError(f"register_estimator needs a callable, got {factory!r}")
    ESTIMATOR["default"] = factory


#: the rest gate (``rest_gate=True``): a payload counts as resting while its encoder has moved less than
#: ``GATE_SPEED * GATE_WINDOW / sample_rate`` over the last ``GATE_WINDOW`` samples (slower than
#: gc_env.protocol.evaluation.MOVE_THRESHOLD on average) ...
GATE_WINDOW = 46  # samples: 0.2 s at 230 Hz
GATE_SPEED = 1e-3  # m/s
#: ... and as unforced unless the tension error ``|T_ref - T|`` has exceeded GATE_TENSION for GATE_PERSIST samples
#: running (above the reading's noise, 2 mN std nominal and up to 4 mN on the randomised rigs, and its 4.6 mN steps)
GATE_TENSION = 0.0125  # N
GATE_PERSIST = 2

#: the longest history the residual envs take (``history=``): 32 samples, 0.14 s at 230 Hz
MAX_HISTORY = 32


def residual_obs_names(history: int = HISTORY, action_history: bool = False) -> tuple[str, ...]:
    """The residual envs' observation, entry by entry, with ``history`` past samples of the tension error and of
    the velocity estimate (the cable modes' periods, 18-28 Hz, are 8-13 samples at 230 Hz); with ``action_history``
    also the ``history`` past residual actions and base commands, at the end (:data:`ACTION_HISTORY_NAMES`)."""
    check_history(history)
    extra = action_history_names(history) if action_history else ()
    return (
        "tension_error",  # (reference - measured) / 0.2 N
        "reference_offset",  # (reference - m1_nominal g) / 1 N
        "velocity_estimate",  # / 0.2 m/s
        "encoder_position",  # / half_stroke
        "last_total_command",  # in [-1, 1] of max_torque
        "last_residual",  # the agent's last action, in [-1, 1]
        "applied_residual",  # the low-passed residual the motor gets, in [-1, 1] of residual_torque
        *(f"tension_error_lag{k}" for k in range(1, history + 1)),
        *(f"velocity_lag{k}" for k in range(1, history + 1)),
        "filtered_tension_error",  # (filtered tension - reference) / 0.2 N, the PI's input
        "pi_torque",  # / residual_torque
        "offset_drift",  # (offset buffer - nominal imbalance torque) / residual_torque
        "fuzzy_torque",  # / residual_torque
    ) + extra


def action_history_names(history: int) -> tuple[str, ...]:
    """The entries ``action_history=True`` appends: the agent's residual actions 1..history steps ago (in [-1, 1])
    and the base controller's commands of those steps (in [-1, 1] of max_torque): what a feed-forward policy needs
    to see its own actions' delayed effect."""
    return (*(f"residual_lag{k}" for k in range(1, history + 1)), *(f"base_command_lag{k}" for k in range(1, history + 1)))


def check_history(history: int) -> None:
    if isinstance(history, bool) or not isinstance(history, (int, np.integer)) or not 1 <= history <= MAX_HISTORY:
        raise ValueError(f"history={history!r} must be an integer number of past samples in [1, {MAX_HISTORY}]")


RESIDUAL_OBS_NAMES = residual_obs_names(HISTORY)


def check_residual_args(
    base: str,
    residual_torque: float,
    residual_time_constant: float,
    smoothness: float,
    history: int = HISTORY,
    rest_gate: bool = False,
    estimator_obs: bool = False,
    gate_reference: str = "zero",
    shield: bool = False,
    departures: bool = False,
    action_history: bool = False,
) -> None:
    """The residual envs' own arguments, with errors that name the argument, its value and the allowed range."""
    if base not in BASE_CONTROLLERS:
        if base in BASES:
            raise ValueError(f"base={base!r} is registered by baselines: import baselines first (gym.make does)")
        known = sorted(set(BASES) | set(BASE_CONTROLLERS))
        raise ValueError(f"base={base!r} must be one of {', '.join(map(repr, known))}")
    if not (isinstance(residual_torque, (int, float)) and 0 < residual_torque <= 1.0):
        raise ValueError(f"residual_torque={residual_torque!r} must be a number in (0, 1] N m")
    if not (isinstance(smoothness, (int, float)) and 0 <= smoothness < 1e6):
        raise ValueError(f"smoothness={smoothness!r} must be a non-negative number")
    if not (isinstance(residual_time_constant, (int, float)) and 0 <= residual_time_constant <= 1.0):
        raise ValueError(f"residual_time_constant={residual_time_constant!r} must be a number in [0, 1] s")
    check_history(history)
    for name, value in (("rest_gate", rest_gate), ("estimator_obs", estimator_obs), ("shield", shield),
                        ("departures", departures), ("action_history", action_history)):  # fmt: skip
        if not isinstance(value, bool):
            raise ValueError(f"{name}={value!r} must be True or False")
    if gate_reference not in GATE_REFERENCES:
        raise ValueError(f"gate_reference={gate_reference!r} must be one of {', '.join(map(repr, GATE_REFERENCES))}")
    if estimator_obs and not ESTIMATOR:
        raise ValueError("estimator_obs=True needs the estimator baselines registers: import baselines first (gym.make does)")


_ONE = np.ones(1, dtype=bool)


def departures_of(
    randomize: bool, randomization: Randomization | Mapping[str, Any] | None, departures: bool
) -> Randomization | Mapping[str, Any] | None:
    """The inner env's randomisation: with ``departures`` (and ``randomize``), the given one (or the default) widened
    by :class:`baselines.safety.Departures`; else ``randomization`` as given.  Like the randomisation, the departures
    are drawn only with ``randomize``: an agent's env on given rigs (the suites, the sweep) is the same with or
    without them."""
    if not (departures and randomize):
        return randomization
    r = Randomization.coerce(randomization) or Randomization()
    return Departures(**{f: getattr(r, f) for f in r.__dataclass_fields__})


class ResidualCore:
    """The residual construction on a batch of ``num`` rigs, shared by the single and the vector residual env:
    the base controller, the residual's scaling and low-pass, the smoothness penalty and the observation.

    Per control step: :meth:`command` (the agent's actions -> total commands for the plant), then
    :meth:`observe` (the plant's new sensor readings -> the smoothness penalty; runs the base controller for the
    next step), then :meth:`features`.  :meth:`start` begins the episodes of the rigs in a mask."""

    def __init__(
        self,
        num: int,
        env: Any,
        base: str,
        residual_torque: float,
        residual_time_constant: float,
        smoothness: float,
        history: int = HISTORY,
        rest_gate: bool = False,
        estimator_obs: bool = False,
        gate_reference: str = "zero",
        shield: bool = False,
        action_history: bool = False,
    ) -> None:
        check_residual_args(base, residual_torque, residual_time_constant, smoothness, history, rest_gate, estimator_obs,
                            gate_reference, shield, False, action_history)  # fmt: skip
        self.params = p = env.params
        if residual_torque > p.max_torque:
            raise ValueError(
                f"residual_torque={residual_torque!r} N m exceeds the motor's limit, params.max_torque={p.max_torque!r} N m"
            )
        self.num = num
        self.base = base
        self.controller = BASE_CONTROLLERS[base](env)
        self.residual_torque = float(residual_torque)
        self.smoothness = float(smoothness)
        #: weight of the new action in the residual's first-order low-pass (1 = no filter)
        dt = p.sample_period
        self.blend = 1.0 - float(np.exp(-dt / residual_time_constant)) if residual_time_constant > 0 else 1.0
        self._weight = p.payload_mass * p.gravity
        self.history = int(history)
        self.action_history = bool(action_history)
        self.obs_names = residual_obs_names(self.history, self.action_history) + (ESTIMATOR_NAMES if estimator_obs else ())
        self.rest_gate = bool(rest_gate)
        self.gate_reference = gate_reference
        self.shield = bool(shield)
        #: the change-of-error gate (baselines.safety) runs for gate_reference="rest" and for the shield
        self._change_gate = self.shield or (self.rest_gate and gate_reference == "rest")
        self._rest_error = np.zeros(num)
        self._rest_count = np.zeros(num, dtype=np.int64)
        self._change_forced = np.zeros(num, dtype=np.int64)
        self._change_open = np.ones(num, dtype=bool)
        self._change_encoder = np.zeros((num, GATE_WINDOW))
        self._change_slot = np.zeros(num, dtype=np.int64)
        self.stuck = np.zeros(num, dtype=bool)
        self.force_sign = np.zeros(num)
        self._tension = np.zeros(num)
        self._tension_prev = np.zeros(num)
        self._shield_bound = np.ones(num)
        self._shield_gain = shield_model(p) if self.shield else 1.0
        self._shield_floor = SHIELD_FLOOR * p.payload_mass * p.gravity
        self._past_residuals = np.zeros((num, self.history))
        self._past_base = np.zeros((num, self.history))
        #: per rig: the residual may act (always, without the gate)
        self.gate_open = np.ones(num, dtype=bool)
        self._encoder = np.zeros((num, GATE_WINDOW))  # ring buffer of the encoder readings, the gate's window
        self._slot = np.zeros(num, dtype=np.int64)  # where each rig's ring is written next (they advance together)
        self._forced_run = np.zeros(num, dtype=np.int64)
        self._gate_travel = GATE_SPEED * GATE_WINDOW * p.sample_period
        self.estimator = ESTIMATOR["default"](env) if estimator_obs else None
        self._errors = np.zeros((num, self.history + 1))
        self._velocities = np.zeros((num, self.history + 1))
        self.last_total = np.zeros(num)
        self.last_residual = np.zeros(num)
        self.applied = np.zeros(num)  # the low-passed residual, in [-1, 1] of residual_torque
        self.base_command = np.zeros(num)  # the base controller's command for the next step, in [-1, 1]
        self._started = False

    @property
    def base_torque(self) -> np.ndarray:
        """The base controller's torque for the next step, N m."""
        return self.base_command * self.params.max_torque

    @property
    def applied_torque(self) -> np.ndarray:
        """The residual torque the motor got in the last step, N m."""
        return self.applied * self.residual_torque

    def _base(self, obs: np.ndarray, starts: np.ndarray | None) -> None:
        action, _ = self.controller.predict(obs, episode_start=starts, deterministic=True)
        self.base_command = np.asarray(action, dtype=np.float64).reshape(self.num)

    def _begin(self, obs: np.ndarray, mask: np.ndarray) -> None:
        """The residual's own state of new episodes (rigs in ``mask``) at their first observation."""
        self._errors[mask] = ((obs[mask, 1] - obs[mask, 0]) / TENSION_SCALE)[:, None]
        self._velocities[mask] = 0.0
        self.last_total[mask] = obs[mask, 4]
        self.last_residual[mask] = 0.0
        self.applied[mask] = 0.0
        if self.rest_gate:  # an episode starts at rest, unforced: the gate closed
            self._encoder[mask] = obs[mask, 2][:, None]
            self._forced_run[mask] = 0
            self.gate_open[mask] = False
        if self._change_gate:  # at rest: the first reading is the offset the rig holds
            self._change_encoder[mask] = obs[mask, 2][:, None]
            self._rest_error[mask] = obs[mask, 1] - obs[mask, 0]
            self._rest_count[mask] = 1
            self._change_forced[mask] = 0
            self._change_open[mask] = False
            self.stuck[mask] = True
            self.force_sign[mask] = 0.0
        self._tension[mask] = obs[mask, 0]
        self._tension_prev[mask] = obs[mask, 0]
        self._shield_bound[mask] = 1.0
        self._past_residuals[mask] = 0.0
        self._past_base[mask] = 0.0
        if self.estimator is not None:
            self.estimator.start(obs, mask if self.estimator.num == self.num else None)

    def _gate(self, obs: np.ndarray) -> None:
        """The rest gate after a new reading: open where the payload moves or a force acts (see GATE_WINDOW)."""
        if self.rest_gate and self.gate_reference == "zero":
            rest_gate_step(obs, self._encoder, self._slot, self._forced_run, self._gate_travel, GATE_TENSION,
                           GATE_PERSIST, self.gate_open)  # fmt: skip
        if self._change_gate:
            rest_gate_change_step(
                obs, self._change_encoder, self._change_slot, self._change_forced, self._rest_error, self._rest_count,
                self._gate_travel, GATE_TENSION, GATE_PERSIST, self._change_open, self.stuck, self.force_sign,
            )  # fmt: skip
            if self.rest_gate and self.gate_reference == "rest":
                self.gate_open[:] = self._change_open

    def start(self, obs: np.ndarray, mask: np.ndarray) -> None:
        """Begin the episodes of the rigs in ``mask`` from their first observations ``obs`` (num, 5), between
        steps; the other rigs are left as they were."""
        mask = np.asarray(mask, dtype=bool)
        self._begin(obs, mask)
        if not self._started or mask.all():  # every episode begins: a fresh controller, as a single env's reset
            self._started = True
            self.controller.reset()
            self._base(obs, np.ones(self.num, dtype=bool))
        else:
            action = self.controller.predict_rows(obs, mask, episode_start=mask)
            self.base_command[mask] = np.asarray(action, dtype=np.float64).reshape(self.num)[mask]

    def command(self, residual: np.ndarray) -> np.ndarray:
        """The agent's actions (num,) in [-1, 1] -> the total commands (num,) in [-1, 1] for this step (with the rest
        gate, a closed gate's rig gets the base command alone and its residual filter restarts from zero)."""
        if self.rest_gate:
            closed = ~self.gate_open
            residual = np.where(closed, 0.0, residual)
            self.applied[closed] = 0.0
        total = np.empty(self.num)
        _command(residual, self.applied, self.blend, self.residual_torque, self.base_command, self.params.max_torque, total)
        if self.shield:  # the applied residual projected (baselines.safety.shield_step), the sum made again
            shield_step(self.applied, self._tension, self._tension_prev, self._shield_bound, self._shield_floor,
                        self._shield_gain, self.residual_torque, self.stuck, self.force_sign)  # fmt: skip
            _command(self.applied, self.applied, 1.0, self.residual_torque, self.base_command, self.params.max_torque,
                     total)  # fmt: skip
        self.last_total = total
        return total

    def observe(self, obs: np.ndarray, residual: np.ndarray, starts: np.ndarray | None = None) -> np.ndarray:
        """After the plant's step: record the readings ``obs`` (num, 5) and run the base controller for the next
        step; returns the smoothness penalty (num,).  ``starts``: rigs whose new episode begins with this
        observation (a vector env's autoreset), which get no penalty."""
        # chattering residuals ring the lightly damped cable modes: penalise the action's rate of change
        penalty = np.empty(self.num)
        if self.action_history:  # the action and the base command of the step just taken, before they move on
            self._past_residuals[:, 1:] = self._past_residuals[:, :-1]
            self._past_residuals[:, 0] = residual
            self._past_base[:, 1:] = self._past_base[:, :-1]
            self._past_base[:, 0] = self.base_command
        _record(obs, residual, self.last_residual, self.smoothness, self._errors, self._velocities, penalty)
        self._tension_prev[:] = self._tension
        self._tension[:] = obs[:, 0]
        if self.rest_gate or self._change_gate:
            self._gate(obs)
        if self.estimator is not None:
            self.estimator.update(obs, episode_start=starts)
        if starts is None or not starts.any():
            self._base(obs, None)
            return penalty
        self._begin(obs, starts)
        self._base(obs, starts)
        return np.where(starts, 0.0, penalty)

    def features(self, obs: np.ndarray) -> np.ndarray:
        """The agent's observations (num, len(obs_names)), float32 (see :func:`residual_obs_names`)."""
        p = self.params
        extra = len(ESTIMATOR_NAMES) if self.estimator is not None else 0
        own = 2 * self.history if self.action_history else 0
        out = np.empty((self.num, len(self.obs_names) - extra - own), dtype=np.float32)
        _features(
            self._errors, self._velocities, obs, self.last_total, self.last_residual, self.applied,
            self.controller.internal_state(), self._weight, p.half_stroke, p.imbalance_torque, self.residual_torque, out,
        )  # fmt: skip
        if self.action_history:
            past = np.hstack([self._past_residuals, self._past_base]).astype(np.float32)
            out = np.hstack([out, past])
        if self.estimator is None:
            return out
        est = np.column_stack([self.estimator.deviation, self.estimator.external_force]) / ESTIMATOR_SCALES
        return np.hstack([out, np.clip(est, -10.0, 10.0).astype(np.float32)])


@njit()
def rest_gate_step(
    obs: np.ndarray,
    encoder: np.ndarray,
    slot: np.ndarray,
    forced: np.ndarray,
    travel: float,
    tension: float,
    persist: int,
    gate_open: np.ndarray,
) -> None:
    """One sample of the rest gate (:data:`GATE_WINDOW`), in place, for observations (n, 5): push the encoder reading
    into each rig's ring ``encoder`` (n, window) at ``slot``, count the samples running with the tension error above
    ``tension`` in ``forced``, and set ``gate_open`` where the encoder moved at least ``travel`` over the window or a
    force has acted ``persist`` samples running.  The residual envs' gate and the cable damping's share it."""
    window = encoder.shape[1]
    for i in range(obs.shape[0]):
        oldest = encoder[i, slot[i]]
        encoder[i, slot[i]] = obs[i, 2]
        slot[i] = (slot[i] + 1) % window
        forced[i] = forced[i] + 1 if abs(obs[i, 1] - obs[i, 0]) > tension else 0
        gate_open[i] = abs(obs[i, 2] - oldest) >= travel or forced[i] >= persist


@njit()
def _command(
    residual: np.ndarray,
    applied: np.ndarray,
    blend: float,
    residual_torque: float,
    base_command: np.ndarray,
    max_torque: float,
    total: np.ndarray,
) -> None:
    """``ResidualCore.command``: the residual low-passed into ``applied`` (in place), scaled and added to the base
    command; the sum saturated into ``total`` (exactly the base command when the residual is 0)."""
    for b in range(residual.shape[0]):
        # a first-order low-pass keeps the residual's energy below the cable modes (18-28 Hz)
        applied[b] += blend * (residual[b] - applied[b])
        torque = applied[b] * residual_torque
        total[b] = nan_min(nan_max(base_command[b] + torque / max_torque, -1.0), 1.0)


@njit()
def _record(
    obs: np.ndarray,
    residual: np.ndarray,
    last_residual: np.ndarray,
    smoothness: float,
    errors: np.ndarray,
    velocities: np.ndarray,
    penalty: np.ndarray,
) -> None:
    """``ResidualCore.observe``'s bookkeeping, in place: the smoothness penalty, the last residual, and the newest
    normalised tension error and velocity pushed onto their histories (in the readings' precision, as numpy)."""
    scale_t = obs.dtype.type(TENSION_SCALE)
    scale_v = obs.dtype.type(VELOCITY_SCALE)
    for b in range(obs.shape[0]):
        d = residual[b] - last_residual[b]
        penalty[b] = smoothness * (d * d)
        last_residual[b] = residual[b]
        for k in range(errors.shape[1] - 1, 0, -1):
            errors[b, k] = errors[b, k - 1]
            velocities[b, k] = velocities[b, k - 1]
        errors[b, 0] = (obs[b, 1] - obs[b, 0]) / scale_t
        velocities[b, 0] = obs[b, 3] / scale_v


@njit()
def _features(
    errors: np.ndarray,
    velocities: np.ndarray,
    obs: np.ndarray,
    last_total: np.ndarray,
    last_residual: np.ndarray,
    applied: np.ndarray,
    ctrl: np.ndarray,
    weight: float,
    half_stroke: float,
    imbalance: float,
    scale: float,
    out: np.ndarray,
) -> None:
    """``ResidualCore.features`` into ``out`` (num, 11 + 2 history) float32, each entry clipped to [-10, 10]."""
    history = errors.shape[1] - 1
    for b in range(out.shape[0]):
        row = np.empty(out.shape[1])
        row[0] = errors[b, 0]
        # in the precision of the readings (float32 observations with Python-float constants, as numpy computes)
        row[1] = obs[b, 1] - obs.dtype.type(weight)  # / 1 N
        row[2] = velocities[b, 0]
        row[3] = obs[b, 2] / obs.dtype.type(half_stroke)
        row[4] = last_total[b]
        row[5] = last_residual[b]
        row[6] = applied[b]
        for k in range(1, history + 1):
            row[6 + k] = errors[b, k]
            row[6 + history + k] = velocities[b, k]
        n = out.shape[1]
        # controller state (columns of baselines.pi.INTERNAL_STATE_NAMES)
        row[n - 4] = (ctrl[b, 0] - obs[b, 1]) / TENSION_SCALE  # filtered tension against the reference
        row[n - 3] = ctrl[b, 2] / scale  # PI torque
        row[n - 2] = (ctrl[b, 3] - imbalance) / scale  # offset buffer drift
        row[n - 1] = ctrl[b, 4] / scale  # fuzzy torque (0 with base="pi")
        for k in range(n):
            out[b, k] = min(max(row[k], -10.0), 10.0)


class ResidualGravityCompensationEnv(JsonSpec, gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description

    The rig of :class:`gc_env.GravityCompensationEnv` with the paper's controller in the loop: every step the
    base controller (Butterworth filter + PI + offset buffer, ``base="pi"``; or with the fuzzy friction compensator,
    ``base="pi_fuzzy"``; or that with a hand-written breakaway kick, ``base="pi_fuzzy_kick"``) computes its torque
    from the sensors, the agent's action in [-1, 1] is scaled to ``+/- residual_torque`` N m, low-passed (first
    order, ``residual_time_constant``) and added, and the sum saturates at the motor limit.  The question it poses:
    can an agent learn the friction (and inertia) compensation the fuzzy system was designed for?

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
    | 7-10 | tension error 1-4 samples ago (1-H with ``history=H``) | 0.2 N |
    | 11-14 | velocity estimate 1-4 samples ago (7+H to 6+2H) | 0.2 m/s |
    | 15 (7+2H) | base controller's filtered tension - reference | 0.2 N |
    | 16 | base controller's PI torque (integral state) | residual_torque |
    | 17 | offset buffer - nominal imbalance torque | residual_torque |
    | 18 (10+2H) | fuzzy friction compensation torque (0 with ``base="pi"``) | residual_torque |

    ``history`` (default 4, at most :data:`MAX_HISTORY`): the past samples of the tension error and the velocity
    estimate in the observation (``baselines.residual_env.residual_obs_names(history)`` names every entry).  The cable
    modes' periods are 8-13 samples at 230 Hz: a history of about 12 spans one.

    ## Rewards

    The base env's reward minus ``smoothness * (a_n - a_{n-1})^2`` on the residual action (default 1.0): a
    chattering residual rings the lightly damped cable modes.  With a zero residual the reward is the base env's.

    ## Starting State, Episode End

    As :class:`gc_env.GravityCompensationEnv` (same ``params``, ``scenario``, ``randomize``, info keys and
    termination reasons).  ``info`` also has ``base_torque`` and ``residual_torque`` (N m).

    ## Options (default off: the env as before, and the shipped agents load)

    * ``rest_gate``: the residual cannot push a payload the sensors say is resting and unforced.  The gate is
      closed while the encoder has moved less than 1 mm/s on average over the last 0.2 s (``GATE_SPEED``,
      ``GATE_WINDOW``) and the tension error ``|T_ref - T|`` has not exceeded 12.5 mN (``GATE_TENSION``, above the
      reading's noise and A/D steps) for 2 samples running; a closed gate gives the motor the base command alone
      and restarts the residual's low-pass from zero.  An episode starts with the gate closed (the rig at rest), so
      on a rest with no force the command is the base controller's at every step as long as the sensors stay
      quiet: a payload the base holds still (slower than ``gc_env.protocol.evaluation.MOVE_THRESHOLD``) stays still, whatever
      the agent does.  ``info["rest_gate_open"]`` says whether the residual acted.
    * ``gate_reference`` (with ``rest_gate``): ``"zero"`` (the shipped gate, above) or ``"rest"``: "forced" when the
      tension error has *changed* by more than 12.5 mN since the payload came to rest (from the mean error of its
      first 0.2 s at rest), so an offset the resting rig holds (A/D level, calibration, an unknown trim) cannot open
      the gate; a real force changes the error (:func:`baselines.safety.rest_gate_change_step`).
    * ``shield``: the applied residual is projected so that the payload tension predicted from the linear model stays
      above a quarter of the nominal weight (cable taut), and cut to zero while the payload is stuck if it would
      push against the force that acts (:func:`baselines.safety.shield_step`); with a zero residual the motor gets the
      base command bit for bit.
    * ``departures`` (with ``randomize``; without it, no effect, as the randomisation): each episode also draws the
      extra sensing delay, cable stiffness, pulley
      inertia, motor time constant, gauge gain, offset and noise, A/D bits and encoder counts
      (:data:`baselines.safety.DEPARTURE_RANGES`).
    * ``action_history``: the ``history`` past residual actions and base commands appended to the observation
      (before the estimator's entries; :func:`action_history_names`).
    * ``estimator_obs``: four entries appended to the observation (``ESTIMATOR_NAMES``): the estimated
      acceleration, velocity and position deviation from the ideal body and the external force
      (:class:`baselines.StateDeviationEstimator`), over 1 m/s^2, 0.1 m/s, 0.05 m and 1 N.

    ## Version History

    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 230.0}  # per instance: params.sample_rate

    def __init__(
        self,
        base: str = "pi",
        residual_torque: float = 0.01,
        residual_time_constant: float = 0.02,
        smoothness: float = 1.0,
        params: PlantParams | Mapping[str, Any] | None = None,
        scenario: Scenario | str | Mapping[str, Any] = "random",
        randomize: bool = False,
        randomization: Randomization | Mapping[str, Any] | None = None,
        target_gravity: float | str = 0.0,
        reward_weights: RewardWeights | Mapping[str, float] | None = None,
        initial_position: float | None = None,
        true_params: PlantParams | Mapping[str, Any] | None = None,
        history: int = HISTORY,
        render_mode: str | None = None,
        rest_gate: bool = False,
        estimator_obs: bool = False,
        gate_reference: str = "zero",
        shield: bool = False,
        departures: bool = False,
        action_history: bool = False,
    ) -> None:
        super().__init__()
        check_residual_args(base, residual_torque, residual_time_constant, smoothness, history, rest_gate, estimator_obs,
                            gate_reference, shield, departures, action_history)  # fmt: skip
        randomization = departures_of(randomize, randomization, departures)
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
        self.params = self.inner.params
        self.metadata = self.inner.metadata  # render_fps: the control rate, as the inner env it renders
        self.core = ResidualCore(
            1, self.inner, base, residual_torque, residual_time_constant, smoothness, history, rest_gate, estimator_obs,
            gate_reference, shield, action_history,
        )  # fmt: skip
        self.base = base
        self.controller = self.core.controller
        self.residual_torque = self.core.residual_torque
        self.smoothness = self.core.smoothness
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = spaces.Box(-10.0, 10.0, shape=(len(self.core.obs_names),), dtype=np.float32)

    @property
    def episode_params(self) -> PlantParams:
        return self.inner.episode_params

    @property
    def plant(self):
        return self.inner.plant

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        obs, info = self.inner.reset(seed=seed, options=options)
        self.core.start(obs[None], _ONE)
        base = float(self.core.base_torque[0])
        return self.core.features(obs[None])[0], dict(info, base_torque=base, residual_torque=0.0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        residual = check_action(action, 1)
        core = self.core
        base_torque = float(core.base_torque[0])
        total = core.command(residual)
        obs, reward, terminated, truncated, info = self.inner.step(total)  # float64 (1,): the env's fast path
        penalty = core.observe(obs[None], residual)
        info["base_torque"] = base_torque
        info["residual_torque"] = float(core.applied_torque[0])
        if core.rest_gate:
            info["rest_gate_open"] = bool(core.gate_open[0])
        return core.features(obs[None])[0], float(reward) - float(penalty[0]), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        return self.inner.render()

    def close(self) -> None:
        self.inner.close()


class ResidualGravityCompensationVectorEnv(JsonSpec, VectorEnv):
    """``gym.make_vec("gc_env/ResidualGravityCompensation-v0", num_envs=N)``: N residual rigs, batched.

    The native :class:`gc_env.GravityCompensationVectorEnv` under one batched base controller: the same
    :class:`ResidualCore` as the single env, so rig ``i`` of ``reset(seed=s)`` reproduces a single residual env
    seeded ``s + i`` step for step.  Same arguments as :class:`ResidualGravityCompensationEnv`, plus ``num_envs`` and
    ``max_episode_steps``; ``target_gravity`` may be one per rig, as in the plain vector env.  Autoreset
    ``NEXT_STEP``; ``reset(options={"reset_mask": m})`` starts new episodes of the rigs in ``m`` only.  ``info``
    holds the base env's arrays plus ``base_torque`` and ``residual_torque``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        base: str = "pi",
        residual_torque: float = 0.01,
        residual_time_constant: float = 0.02,
        smoothness: float = 1.0,
        params: PlantParams | Mapping[str, Any] | None = None,
        scenario: Scenario | str | Mapping[str, Any] = "random",
        randomize: bool = False,
        randomization: Randomization | Mapping[str, Any] | None = None,
        target_gravity: float | str | Sequence[float | str] = 0.0,
        reward_weights: RewardWeights | Mapping[str, float] | None = None,
        initial_position: float | None = None,
        true_params: PlantParams | Mapping[str, Any] | None = None,
        max_episode_steps: int | None = None,
        history: int = HISTORY,
        render_mode: str | None = None,
        rest_gate: bool = False,
        estimator_obs: bool = False,
        gate_reference: str = "zero",
        shield: bool = False,
        departures: bool = False,
        action_history: bool = False,
    ) -> None:
        check_residual_args(base, residual_torque, residual_time_constant, smoothness, history, rest_gate, estimator_obs,
                            gate_reference, shield, departures, action_history)  # fmt: skip
        randomization = departures_of(randomize, randomization, departures)
        self.inner = GravityCompensationVectorEnv(
            num_envs,
            params=params,
            scenario=scenario,
            randomize=randomize,
            randomization=randomization,
            target_gravity=target_gravity,
            reward_weights=reward_weights,
            initial_position=initial_position,
            true_params=true_params,
            max_episode_steps=max_episode_steps,
            render_mode=render_mode,
        )
        self.params = self.inner.params
        self.num_envs = num_envs
        self.core = ResidualCore(
            num_envs, self.inner, base, residual_torque, residual_time_constant, smoothness, history, rest_gate,
            estimator_obs, gate_reference, shield, action_history,
        )  # fmt: skip
        self.base = base
        self.controller = self.core.controller
        self.render_mode = None
        self.single_observation_space = spaces.Box(-10.0, 10.0, shape=(len(self.core.obs_names),), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    @property
    def plant(self) -> PlantBatch:
        return self.inner.plant

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.inner.reset(seed=seed, options=options)
        mask = np.ones(self.num_envs, dtype=bool)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
        self.core.start(obs, mask)
        info["base_torque"] = self.core.base_torque
        info["residual_torque"] = np.where(mask, 0.0, self.core.applied_torque)
        return self.core.features(obs), info

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self.inner._started:  # before the core's state moves
            raise RuntimeError("call reset() before step()")
        residual = check_action(actions, self.num_envs)
        core = self.core
        starts = self.inner._autoreset.copy()  # these rigs begin new episodes in this step (their actions ignored)
        base_torque = core.base_torque
        total = core.command(residual)  # in [-1, 1]
        obs, reward, terminated, truncated, info = self.inner._step(total)
        penalty = core.observe(obs, residual, starts)
        info["base_torque"] = np.where(starts, core.base_torque, base_torque)
        info["residual_torque"] = np.where(starts, 0.0, core.applied_torque)
        if core.rest_gate:
            info["rest_gate_open"] = core.gate_open.copy()
        return core.features(obs), reward - penalty, terminated, truncated, info

    def close(self, **kwargs: Any) -> None:
        self.inner.close()
