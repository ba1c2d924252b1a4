"""The residual envs' rest gate and estimator observation: off by default (the env as before); with the gate, a
resting unforced payload gets the base command whatever the agent does, and a force opens the gate."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gc_env  # noqa: F401
from baselines import StateDeviationEstimator
from baselines.residual_env import ESTIMATOR_NAMES, GATE_PERSIST
from gc_env import PlantParams
from gc_env.sim import scenarios as sc

#: a rig with a fifth of the nominal friction, trimmed as the controller assumes: the paper's controller holds it still
LOW_FRICTION = PlantParams().replace(static_friction=0.2 * 6.65e-3, coulomb_friction=0.2 * 3.3e-3)


def _run(action: float | str, steps: int = 300, scenario: sc.Scenario | None = None, **kw: object) -> dict:
    env = gym.make("gc_env/ResidualGravityCompensation-v0", base="pi_fuzzy", true_params=LOW_FRICTION,
                   scenario=scenario or sc.rest(0.0), max_episode_steps=steps, **kw)  # fmt: skip
    obs, info = env.reset(seed=1)
    rng = np.random.default_rng(0)
    out: dict[str, list] = {"vel": [], "open": [], "obs": [obs], "torque": []}
    for k in range(steps):
        a = rng.uniform(-1, 1) if action == "random" else (1.0 if (k // 29) % 2 == 0 else -1.0) if action == "bang" else action
        obs, _, terminated, truncated, info = env.step(np.array([a], dtype=np.float32))
        out["vel"].append(info["payload_vel"])
        out["open"].append(info.get("rest_gate_open"))
        out["obs"].append(obs)
        out["torque"].append(info["motor_torque"])
        if terminated or truncated:
            break
    return out


def test_off_by_default() -> None:
    a = _run(1.0, steps=50)
    b = _run(1.0, steps=50, rest_gate=False, estimator_obs=False)
    np.testing.assert_array_equal(np.asarray(a["obs"]), np.asarray(b["obs"]))
    assert a["open"][0] is None  # no gate key in info


@pytest.mark.parametrize("action", [1.0, -1.0, "random", "bang"])
def test_a_resting_payload_gets_the_base_command_alone(action: float | str) -> None:
    """On a low-friction rig at rest with no force, the gated residual's every action leaves the trajectory the base
    controller's (a zero residual's), bit for bit; without the gate the same actions move the payload."""
    base = _run(0.0, rest_gate=True)
    gated = _run(action, rest_gate=True)
    np.testing.assert_array_equal(gated["torque"], base["torque"])
    assert not any(gated["open"])
    assert np.max(np.abs(base["vel"])) < 1e-3
    if action in (1.0, -1.0):
        assert np.max(np.abs(_run(action)["vel"])) > 1e-3


def test_a_force_opens_the_gate() -> None:
    run = _run(1.0, steps=60, scenario=sc.step(1.03, start=0.1, initial_position=0.0), rest_gate=True)
    first = run["open"].index(True)
    assert 23 <= first <= 23 + GATE_PERSIST + 1  # the step lands at 0.1 s (sample 23)
    zero = _run(0.0, steps=60, scenario=sc.step(1.03, start=0.1, initial_position=0.0), rest_gate=True)
    assert run["torque"][first + 2] != zero["torque"][first + 2]


def test_the_vector_env_gates_alike() -> None:
    vec = gym.make_vec("gc_env/ResidualGravityCompensation-v0", num_envs=2, base="pi_fuzzy", true_params=LOW_FRICTION,
                       scenario=sc.rest(0.0), rest_gate=True)  # fmt: skip
    vec.reset(seed=1)
    for _ in range(100):
        *_, info = vec.step(np.ones((2, 1), dtype=np.float32))
        assert not info["rest_gate_open"].any()


def test_the_estimator_observation() -> None:
    env = gym.make("gc_env/ResidualGravityCompensation-v0", base="pi_fuzzy", scenario=sc.step(1.03),
                   max_episode_steps=60, estimator_obs=True)  # fmt: skip
    assert env.observation_space.shape[0] == 19 + len(ESTIMATOR_NAMES)
    obs, _ = env.reset(seed=0)
    est = StateDeviationEstimator(env.unwrapped.params)
    est.update(env.unwrapped.inner._observation())
    for _ in range(40):
        obs, *_ = env.step(np.zeros(1, dtype=np.float32))
        dev = est.update(env.unwrapped.inner._observation())
    np.testing.assert_allclose(obs[-4:-1], np.clip(dev / [1.0, 0.1, 0.05], -10, 10), rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="rest_gate"):
        gym.make("gc_env/ResidualGravityCompensation-v0", rest_gate=1)
