"""Target gravity per rig: one vector env holds rigs of several gravities, each exactly as a single env of its own."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import baselines
import gc_env  # noqa: F401  (registers the envs)
from gc_env import GRAVITY_PRESETS, PlantParams
from gc_env.sim import scenarios as sc

BASE_ID = "gc_env/GravityCompensation-v0"
RESIDUAL_ID = "gc_env/ResidualGravityCompensation-v0"
GRAVITIES = [0.0, 1.62, 3.71]


def _vec(env_id: str, gravities: list, **kw) -> gym.vector.VectorEnv:
    return gym.make_vec(env_id, num_envs=len(gravities), vectorization_mode="vector_entry_point",
                        target_gravity=gravities, **kw)  # fmt: skip


@pytest.mark.parametrize("env_id, kw", [(BASE_ID, {}), (RESIDUAL_ID, {"base": "pi_fuzzy", "estimator_obs": True})])
def test_each_rig_of_a_mixed_batch_is_a_single_env_of_its_gravity(env_id: str, kw: dict) -> None:
    vec = _vec(env_id, GRAVITIES, scenario=sc.RandomMotion(), **kw)
    obs, _ = vec.reset(seed=10)
    singles = [gym.make(env_id, scenario=sc.RandomMotion(), target_gravity=g, **kw) for g in GRAVITIES]
    first = [env.reset(seed=10 + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(first))
    rng = np.random.default_rng(0)
    for _ in range(60):
        a = rng.uniform(-0.3, 0.3, size=(len(GRAVITIES), 1)).astype(np.float32)
        obs, reward, *_, info = vec.step(a)
        for i, env in enumerate(singles):
            o, r, _, _, inf = env.step(a[i])
            np.testing.assert_array_equal(obs[i], o)
            assert reward[i] == r
            assert info["tension_reference"][i] == inf["tension_reference"]


def test_the_support_carries_each_rigs_target_weight() -> None:
    """The tension reference at rest is m1 (g - g_target): the support carries the target weight, rig by rig."""
    p = PlantParams()
    vec = _vec(BASE_ID, ["lunar", 0.0, "mars"], scenario="rest")
    _, info = vec.reset(seed=0)
    expected = [p.payload_mass * (p.gravity - g) for g in (GRAVITY_PRESETS["lunar"], 0.0, GRAVITY_PRESETS["mars"])]
    np.testing.assert_allclose(info["tension_reference"], expected, rtol=1e-12)
    np.testing.assert_array_equal(vec.unwrapped.target_gravity, [GRAVITY_PRESETS["lunar"], 0.0, GRAVITY_PRESETS["mars"]])


def test_the_estimator_reads_each_rigs_mass_from_its_own_gravity() -> None:
    """The state estimator reads m1 = T_ref / (g - g_target) per env: with the right gravity, the nominal mass."""
    vec = _vec(BASE_ID, GRAVITIES, scenario="rest")
    obs, _ = vec.reset(seed=0)
    est = baselines.StateDeviationEstimator(vec)
    est.start(obs)
    np.testing.assert_allclose(est.mass, PlantParams().payload_mass, rtol=1e-6)  # float32 readings
    wrong = baselines.StateDeviationEstimator(vec.unwrapped.params)  # no env: gravity 0 for all, lunar/mars rigs off
    wrong.start(obs)
    assert not np.allclose(wrong.mass[1:], PlantParams().payload_mass, rtol=1e-3)


@pytest.mark.parametrize("gravity, message", [
    ([0.0, 1.62], r"target_gravity has 2 values for num_envs=3"),
    ([0.0, -1.0, 1.62], r"target_gravity=-1.0 must be a finite number"),
    ([0.0, "jupiter", 1.62], r"target_gravity='jupiter' is not a known preset"),
])  # fmt: skip
def test_per_rig_gravities_are_checked(gravity: list, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        gym.make_vec(BASE_ID, num_envs=3, vectorization_mode="vector_entry_point", target_gravity=gravity)


def test_a_gravity_at_the_plants_own_is_refused_rig_by_rig() -> None:
    with pytest.raises(ValueError, match=r"target_gravity=3.71 m/s\^2 must be below .*gravity=3.0"):
        _vec(BASE_ID, [0.0, "mars"], params=PlantParams(gravity=3.0))
