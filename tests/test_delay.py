"""The extra sensing delay (PlantParams.sensing_delay): the readings reach the controller k samples later."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gc_env  # noqa: F401
from gc_env import PlantParams
from gc_env.sim import scenarios


def _readings(delay: int, steps: int = 120, vector: bool = False) -> np.ndarray:
    p = PlantParams(sensing_delay=delay)
    kwargs = {"params": p, "scenario": scenarios.step(1.03, start=0.1)}
    if vector:
        env = gym.make_vec("gc_env/GravityCompensation-v0", num_envs=2, vectorization_mode="vector_entry_point", **kwargs)
        obs, _ = env.reset(seed=[5, 6])
        out = [obs[0]]
        for _ in range(steps):
            obs, *_ = env.step(np.full((2, 1), 0.3, dtype=np.float32))
            out.append(obs[0])
        return np.asarray(out)
    env = gym.make("gc_env/GravityCompensation-v0", **kwargs)
    obs, _ = env.reset(seed=5)
    out = [obs]
    for _ in range(steps):
        obs, *_ = env.step(np.array([0.3], dtype=np.float32))  # a constant command: the readings don't feed back
        out.append(obs)
    return np.asarray(out)


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("vector", [False, True])
def test_a_step_arrives_k_samples_later(k: int, vector: bool) -> None:
    now, late = _readings(0, vector=vector), _readings(k, vector=vector)
    sensed = [0, 2, 3]  # gauge, encoder position, encoder velocity
    np.testing.assert_array_equal(late[k:, sensed], now[:-k, sensed])  # the same readings, k samples later
    np.testing.assert_array_equal(late[:k, sensed], np.repeat(now[:1, sensed], k, axis=0))  # at rest before
    np.testing.assert_array_equal(late[:, [1, 4]], now[:, [1, 4]])  # the reference and the own command: not sensed
    assert not np.array_equal(now[:, 0], np.roll(now[:, 0], k))  # the step is in the readings (a test that can fail)


def test_the_delay_is_an_integer_number_of_samples_in_range() -> None:
    with pytest.raises(ValueError, match="sensing_delay"):
        PlantParams(sensing_delay=11)
    with pytest.raises(ValueError, match="sensing_delay"):
        PlantParams(sensing_delay=1.5)
    assert PlantParams().sensing_delay == 0
