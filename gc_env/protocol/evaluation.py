"""Rollouts return data; metrics are pure functions of it; plots read it (and live elsewhere, in ``experiments``).

One loop runs every episode: :func:`rollout_batch` on a native vector env (many rigs at once), and :func:`rollout`
on a single env, which is that loop with a batch of one.

traj = rollout(env, controller, seed=0)
rms_acceleration_error(traj, start=0.1, duration=1.0)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from gc_env.sim.dynamics import INFO_KEYS

__all__ = [
    "MOVE_THRESHOLD",
    "SUSTAIN_TIME",
    "FrictionTest",
    "Policy",
    "Trajectory",
    "apparent_static_friction",
    "drift",
    "final_velocity_error",
    "friction_test",
    "max_speed",
    "peak_acceleration_error",
    "peak_position_error",
    "peak_velocity_error",
    "rms_acceleration_error",
    "rms_torque",
    "rollout",
    "rollout_batch",
    "saturated_error_share",
]

#: payload speed (m/s) above which the payload counts as moving (the apparent static friction test, stillness)
MOVE_THRESHOLD = 1e-3
#: how long (s) the motion must last in the force's direction to count as breaking free (12 samples at 230 Hz)
SUSTAIN_TIME = 0.05


class Policy(Protocol):
    """Anything with the Stable-Baselines3 ``predict`` (controllers, agents)."""

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]: ...


@dataclass
class Trajectory:
    """One episode, sampled at the control rate: ``time[k]`` is the end of step ``k``; SI arrays."""

    time: np.ndarray
    observation: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    info: dict[str, np.ndarray]
    termination_reason: str | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.time)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.info[key]

    @property
    def acc_error(self) -> np.ndarray:
        return self.info["payload_acc"] - self.info["ideal_acc"]

    @property
    def vel_error(self) -> np.ndarray:
        return self.info["payload_vel"] - self.info["ideal_vel"]

    @property
    def pos_error(self) -> np.ndarray:
        return self.info["payload_pos"] - self.info["ideal_pos"]

    def window(self, start: float, duration: float) -> np.ndarray:
        """Boolean mask of the samples in ``[start, start + duration)``."""
        return (self.time >= start) & (self.time < start + duration)


def rollout(
    env: gym.Env,
    policy: Policy | Callable[[np.ndarray], np.ndarray],
    *,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    max_steps: int | None = None,
) -> Trajectory:
    """Run one episode of ``policy`` (a ``predict`` object, or a function obs -> action) on the single ``env``: a
    batch of one through :func:`rollout_batch`, cut at ``max_steps`` or at the env's time limit, whichever comes
    first (one of them must be set), or at its termination.  ``policy`` sees the single env's observations (5,)."""
    limits = [s for s in (max_steps, _time_limit(env)) if s is not None]
    if not limits:
        raise ValueError(f"{env!r} has no time limit (gym.make's max_episode_steps): give max_steps")
    return rollout_batch(_OneRig(env), _OnePolicy(policy), seeds=[seed], steps=[min(limits)], options=options)[0]


def rollout_batch(
    env: gym.vector.VectorEnv,
    policy: Policy,
    *,
    seeds: list[int] | list[int | None],
    steps: list[int] | np.ndarray,
    options: dict[str, Any] | None = None,
) -> list[Trajectory]:
    """Run many episodes at once, the one rollout loop (:func:`rollout` runs a single env through it as a batch of
    one): one episode per rig of the native vector ``env`` (built with ``max_episode_steps=None``), rig ``i``
    seeded ``seeds[i]`` and cut at ``steps[i]`` steps or at its termination, whichever comes first, as a single env
    with that time limit would end it.  ``policy`` gets the whole batch at every step (its ``predict`` on
    (num_envs, obs) arrays).  Rig ``i``'s trajectory is the one :func:`rollout` gives on a single env of the same
    plant and scenario seeded ``seeds[i]``.  The rigs run until the longest episode ends (a rig past its end keeps
    running, ignored): batch episodes of similar lengths together."""
    n = env.num_envs
    steps = np.asarray(steps, dtype=np.int64).reshape(-1)
    if len(seeds) != n or steps.shape != (n,) or (steps < 1).any():
        raise ValueError(f"rollout_batch needs one seed and one positive length per rig ({n}); got {len(seeds)} and {steps}")
    if getattr(env, "max_episode_steps", None):
        raise ValueError("rollout_batch cuts each episode at its own length: build the vector env with max_episode_steps=None")
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset()
    obs, info0 = env.reset(seed=[None if s is None else int(s) for s in seeds], options=options)
    sample_rate = env.unwrapped.params.sample_rate if hasattr(env, "unwrapped") else env.params.sample_rate
    horizon = int(steps.max())
    observations = np.empty((horizon, *obs.shape), dtype=obs.dtype)
    actions: np.ndarray | None = None
    rewards = np.empty((horizon, n))
    infos = {k: np.empty((horizon, n)) for k in INFO_KEYS}
    end = steps.copy()
    reasons: list[str | None] = ["truncated"] * n
    alive = np.ones(n, dtype=bool)
    episode_start = np.ones(n, dtype=bool)
    state = None
    for k in range(horizon):
        observations[k] = obs
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(n, dtype=bool)
        obs, reward, terminated, _, info = env.step(action)  # no truncation: max_episode_steps=None
        a = np.asarray(action, dtype=np.float64).reshape(n, -1)
        if actions is None:
            actions = np.empty((horizon, n, a.shape[1]))
        actions[k] = a
        rewards[k] = reward
        for key in INFO_KEYS:
            infos[key][k] = info[key]
        ended = alive & terminated
        for i in np.flatnonzero(ended):
            end[i] = k + 1
            reasons[i] = info["termination_reason"][i]
        alive &= ~terminated
        alive &= k + 1 < steps
        if not alive.any():
            break
    assert actions is not None
    out = []
    for i in range(n):
        m = int(end[i])
        out.append(
            Trajectory(
                time=(np.arange(m) + 1) / sample_rate,
                observation=observations[:m, i].copy(),
                action=actions[:m, i].copy(),
                reward=rewards[:m, i].copy(),
                info={key: v[:m, i].copy() for key, v in infos.items()},
                termination_reason=reasons[i],
                extras={"initial_info": {key: _item(v, i) for key, v in info0.items() if not key.startswith("_")}},
            )
        )
    return out


class _OneRig:
    """A single env seen as a vector env of one rig, so that :func:`rollout` runs through :func:`rollout_batch`: its
    time limit is left to the loop (``steps``), its per-step values become arrays of one."""

    num_envs = 1

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        self.unwrapped = env.unwrapped

    def reset(self, *, seed: list[int | None], options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(seed=seed[0], options=options)
        return np.asarray(obs)[None], {key: _one(v) for key, v in info.items()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action[0])
        # the loop reads the INFO_KEYS (a scalar fills a batch of one as it is) and, on termination, rig 0's reason:
        # only the reason, a string, needs to become an array of one (not every value at every step)
        if "termination_reason" in info:
            info = {**info, "termination_reason": _one(info["termination_reason"])}
        return np.asarray(obs)[None], np.array([float(reward)]), np.array([terminated]), np.array([truncated]), info


class _OnePolicy:
    """A policy of the single env (``predict`` on one observation, or a function obs -> action) seen as a policy of
    a batch of one: it gets rig 0's observation, as it would from the single env."""

    def __init__(self, policy: Policy | Callable[[np.ndarray], np.ndarray]) -> None:
        self.policy = policy
        self._predict = getattr(policy, "predict", None)

    def reset(self) -> None:
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset()

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:  # fmt: skip
        if self._predict is not None:
            action, state = self._predict(observation[0], state=state, episode_start=episode_start, deterministic=True)
        else:
            action = self.policy(observation[0])  # type: ignore[operator]
        return np.asarray(action)[None], state


def _one(value: Any) -> np.ndarray:
    """``value`` as a per-rig array of one (any object kept as it is)."""
    out = np.empty(1, dtype=object)
    out[0] = value
    return out


def _time_limit(env: gym.Env) -> int | None:
    """The ``max_episode_steps`` of the first ``TimeLimit`` wrapping ``env`` (``gym.make``'s), or None."""
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.wrappers.TimeLimit):
            return int(env._max_episode_steps)
        env = env.env
    return None


def _item(value: Any, i: int) -> Any:
    """Rig ``i``'s entry of a vector env's info value (a per-rig array), as a single env's info holds it."""
    if isinstance(value, np.ndarray) and value.ndim >= 1:
        v = value[i]
        return v.item() if isinstance(v, np.generic) else v
    return value


def _masked(x: np.ndarray, traj: Trajectory, start: float, duration: float | None) -> np.ndarray:
    if duration is None:
        return x[traj.time >= start]
    return x[traj.window(start, duration)]


def rms_acceleration_error(traj: Trajectory, start: float = 0.0, duration: float | None = None) -> float:
    """RMS of the payload's acceleration error against the ideal body over the window, m/s^2."""
    e = _masked(traj.acc_error, traj, start, duration)
    return float(np.sqrt(np.mean(e**2))) if e.size else float("nan")


def peak_acceleration_error(traj: Trajectory, start: float = 0.0, duration: float | None = None) -> float:
    e = _masked(traj.acc_error, traj, start, duration)
    return float(np.max(np.abs(e))) if e.size else float("nan")


def peak_velocity_error(traj: Trajectory, start: float = 0.0, duration: float | None = None) -> float:
    e = _masked(traj.vel_error, traj, start, duration)
    return float(np.max(np.abs(e))) if e.size else float("nan")


def peak_position_error(traj: Trajectory, start: float = 0.0, duration: float | None = None) -> float:
    e = _masked(traj.pos_error, traj, start, duration)
    return float(np.max(np.abs(e))) if e.size else float("nan")


def final_velocity_error(traj: Trajectory, start: float = 0.0, duration: float | None = None) -> float:
    """Velocity error at the end of the window, m/s."""
    e = _masked(traj.vel_error, traj, start, duration)
    return float(e[-1]) if e.size else float("nan")


@dataclass(frozen=True)
class FrictionTest:
    """What a slow force ramp shows (:func:`friction_test`).

    ``force``: the apparent static friction, N (NaN where it cannot be measured; ``status`` says why);
    ``time``: when the sustained motion starts, s; ``jolt``: the payload moved faster than the threshold before any
    force acted, or against the force before it broke free (the controller, not the push, moved it);
    ``jolt_speed``: the largest such speed, m/s; ``status``: ``"ok"``, ``"jolt"``, ``"never broke free"`` or
    ``"terminated: <reason>"``; ``final_force``: |force| at the last sample, N (a lower bound where it never broke
    free).
    """

    force: float
    time: float
    jolt: bool
    jolt_speed: float
    status: str
    final_force: float

    @property
    def measured(self) -> bool:
        return self.status == "ok"


def friction_test(traj: Trajectory, threshold: float = MOVE_THRESHOLD, sustain: float = SUSTAIN_TIME) -> FrictionTest:
    """Score a slow force ramp (``gc_env.sim.scenarios.ramp``): the apparent static friction by *sustained* motion.

    Definition: the payload breaks free at the first sample from which its speed *in the force's direction* stays
    above ``threshold`` (1 mm/s) for at least ``sustain`` (50 ms, 12 samples at 230 Hz); the apparent static
    friction is |external force| at that sample.  A jolt after the force starts that stops again within
    ``sustain`` does not count as breaking free.  Motion faster than ``threshold`` before any force acts, or against
    the force before the payload breaks free, is a *jolt*: the controller moved the payload, and the test has no
    friction to show (an aggregate scores it as the worst outcome, never as a gap).
    """
    if threshold <= 0 or sustain < 0:
        raise ValueError(f"threshold={threshold!r} must be positive and sustain={sustain!r} non-negative")
    force = np.asarray(traj.info["external_force"], dtype=float)
    vel = np.asarray(traj.info["payload_vel"], dtype=float)
    n = len(force)
    final = float(abs(force[-1])) if n else math.nan
    reason = traj.termination_reason
    direction = np.sign(force)
    acting = direction != 0
    forward = (vel * direction > threshold) & acting
    dt = float(traj.time[0]) if n else 0.0  # time[k] = (k + 1) / fs
    need = max(1, math.ceil(sustain / dt - 1e-9)) if dt > 0 else 1
    start = -1
    run = 0
    for k in range(n):  # first run of `need` forward samples (ends of the episode count only if long enough)
        run = run + 1 if forward[k] else 0
        if run >= need:
            start = k - need + 1
            break
    before = slice(0, start if start >= 0 else n)
    pre_force = (~acting[before]) & (np.abs(vel[before]) > threshold)
    against = acting[before] & (vel[before] * direction[before] < -threshold)
    jolting = pre_force | against
    jolt_speed = float(np.max(np.abs(vel[before][jolting]))) if jolting.any() else 0.0
    if jolting.any():
        return FrictionTest(math.nan, math.nan, True, jolt_speed, "jolt", final)
    if start < 0:
        status = f"terminated: {reason}" if reason not in (None, "truncated") else "never broke free"
        return FrictionTest(math.nan, math.nan, False, 0.0, status, final)
    return FrictionTest(float(abs(force[start])), float(traj.time[start]), False, 0.0, "ok", final)


def apparent_static_friction(traj: Trajectory, threshold: float = MOVE_THRESHOLD, sustain: float = SUSTAIN_TIME) -> float:
    """External force (N) at which the payload starts moving in the force's direction and keeps moving (see
    :func:`friction_test`, which also says why a ramp could not be scored); NaN if it never does, or if the
    controller jolted the payload (moved it before any force, or against the force)."""
    return friction_test(traj, threshold, sustain).force


def first_motion_force(traj: Trajectory, threshold: float = MOVE_THRESHOLD) -> float:
    """The former definition, kept only to show what the protocol changed: |force| at the first sample faster than
    ``threshold`` in either direction, NaN if that is before any force (a jolt, which the former comparison then
    left out of its means)."""
    moving = np.flatnonzero(np.abs(traj.info["payload_vel"]) > threshold)
    if moving.size == 0:
        return float("nan")
    force = float(abs(traj.info["external_force"][moving[0]]))
    return float("nan") if force == 0.0 else force


def max_speed(traj: Trajectory, start: float = 0.0, duration: float | None = None) -> float:
    """Largest payload speed over the window, m/s (stillness at rest: a resting payload should not move)."""
    v = _masked(traj.info["payload_vel"], traj, start, duration)
    return float(np.max(np.abs(v))) if v.size else float("nan")


def drift(traj: Trajectory, start: float = 0.0, duration: float | None = None) -> float:
    """Largest distance of the payload from where it started, m (stillness at rest)."""
    z = _masked(traj.info["payload_pos"], traj, start, duration)
    if not z.size:
        return float("nan")
    z0 = float(traj.extras.get("initial_info", {}).get("payload_pos", z[0]))
    return float(np.max(np.abs(z - z0)))


def rms_torque(traj: Trajectory, start: float = 0.0, duration: float | None = None) -> float:
    """RMS of the applied motor torque, N m."""
    e = _masked(traj.info["motor_torque"], traj, start, duration)
    return float(np.sqrt(np.mean(e**2))) if e.size else float("nan")


def saturated_error_share(
    traj: Trajectory, weights: Any, level: float = 0.9, start: float = 0.0, duration: float | None = None
) -> float:
    """Share of the window's squared acceleration error (what the RMS metric sums) that falls on samples where the
    bounded reward with ``weights`` (a :class:`gc_env.RewardWeights`; effort term left out, at most 1%) is at or
    below ``-level``: error the reward barely tells apart from a worse one (NaN for a window without error).

    At ``r = -c / (1 + c) <= -level`` the reward's slope is ``(1 - level)^2`` of its slope at zero error or less: at
    0.9, a hundredth.  A share near 1 means an agent trained on that reward is nearly blind to what the RMS measures.
    """
    from gc_env.sim.reward import reward

    if not 0.0 < level < 1.0:
        raise ValueError(f"level={level!r} must be in (0, 1)")
    acc, vel, pos = (_masked(x, traj, start, duration) for x in (traj.acc_error, traj.vel_error, traj.pos_error))
    r = reward(acc, vel, pos, 0.0, weights)
    total = float(np.sum(acc**2))
    if total == 0.0:
        return float("nan")
    return float(np.sum(acc[r <= -level] ** 2)) / total
