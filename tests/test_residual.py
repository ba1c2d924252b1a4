"""The residual env: the paper's PI controller in the loop, the agent's torque added."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from baselines import BreakawayKickController, PaperController, PIController, residual_env
from gc_env import PlantParams
from gc_env.sim import scenarios as sc

RESIDUAL_ID = "gc_env/ResidualGravityCompensation-v0"
BASE_ID = "gc_env/GravityCompensation-v0"


def test_check_env_passes_without_warnings() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(RESIDUAL_ID).unwrapped)
        check_env(gym.make(RESIDUAL_ID, base="pi_fuzzy", randomize=True).unwrapped)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(residual_env.ResidualGravityCompensationEnv(), warn=True)


@pytest.mark.parametrize(
    ("base", "controller"),
    [("pi", PIController), ("pi_fuzzy", PaperController), ("pi_fuzzy_kick", BreakawayKickController)],
)
def test_zero_residual_is_the_base_controller(base: str, controller: type) -> None:
    """With a zero action the residual env reproduces the base controller on the base env, step for step."""
    env = gym.make(BASE_ID, randomize=True)
    ctrl = controller(env)
    res = gym.make(RESIDUAL_ID, base=base, randomize=True)
    obs, _ = env.reset(seed=4)
    res.reset(seed=4)
    for _ in range(600):
        action, _ = ctrl.predict(obs)
        obs, reward, term, trunc, info = env.step(action)
        _, r_reward, _r_term, _r_trunc, r_info = res.step(np.zeros(1, np.float32))
        assert r_info["base_torque"] == pytest.approx(float(action[0]) * env.unwrapped.params.max_torque, abs=1e-15)
        assert r_info["motor_torque"] == info["motor_torque"]
        assert r_reward == reward
        if term or trunc:
            break


def test_residual_torque_is_scaled_added_and_saturated() -> None:
    res = gym.make(RESIDUAL_ID, residual_torque=0.02, residual_time_constant=0.0, scenario="rest").unwrapped
    res.reset(seed=0)
    _, _, _, _, info = res.step(np.array([0.5], np.float32))
    assert info["residual_torque"] == pytest.approx(0.01)
    _, _, _, _, info = res.step(np.array([5.0], np.float32))  # clipped to 1
    assert info["residual_torque"] == pytest.approx(0.02)
    # the total the motor receives (one sample later) is base + residual, within the motor limit
    _, _, _, _, nxt = res.step(np.zeros(1, np.float32))
    expected = np.clip(info["base_torque"] + 0.02, -0.104, 0.104)
    assert nxt["motor_torque"] == pytest.approx(expected, rel=2e-2)  # the 1 ms servo lag within the 4.3 ms step
    with pytest.raises(ValueError):
        res.step(np.array([np.nan], np.float32))


def test_observation_is_normalised_and_documented() -> None:
    env = gym.make(RESIDUAL_ID, randomize=True)
    assert env.observation_space.shape == (len(residual_env.RESIDUAL_OBS_NAMES),)
    obs, _ = env.reset(seed=1)
    seen = [obs]
    for _ in range(1150):
        obs, _, term, trunc, _ = env.step(np.zeros(1, np.float32))
        seen.append(obs)
        if term or trunc:
            break
    seen = np.asarray(seen)
    assert np.all(np.abs(seen) <= 10.0)
    assert np.median(np.abs(seen).max(axis=0)) < 5.0  # scaled to order one, not to the clip


def test_same_info_keys_and_kwargs_as_the_base_env() -> None:
    res = gym.make(RESIDUAL_ID, params=PlantParams(), scenario=sc.step(1.03), target_gravity="lunar")
    _, info = res.reset(seed=0)
    base = gym.make(BASE_ID)
    _, base_info = base.reset(seed=0)
    assert set(base_info) <= set(info)
    _, _, _, _, info = res.step(np.zeros(1, np.float32))
    assert {"base_torque", "residual_torque"} <= set(info)


def test_same_seed_same_rollout() -> None:
    def run() -> np.ndarray:
        env = gym.make(RESIDUAL_ID, randomize=True)
        obs, _ = env.reset(seed=9)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(300):
            obs, *_ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
            out.append(obs)
        return np.asarray(out)

    np.testing.assert_array_equal(run(), run())


def test_bad_base_is_rejected() -> None:
    with pytest.raises(ValueError, match="base"):
        gym.make(RESIDUAL_ID, base="pid")
    with pytest.raises(ValueError, match="residual_torque"):
        gym.make(RESIDUAL_ID, residual_torque=-1.0)


def test_residual_is_low_passed_with_its_time_constant() -> None:
    tau = 0.02
    res = gym.make(RESIDUAL_ID, residual_torque=0.01, residual_time_constant=tau, scenario="rest").unwrapped
    res.reset(seed=0)
    dt = res.params.sample_period
    for n in range(1, 30):
        _, _, _, _, info = res.step(np.ones(1, np.float32))
        assert info["residual_torque"] == pytest.approx(0.01 * (1 - np.exp(-n * dt / tau)), rel=1e-9)
    with pytest.raises(ValueError, match="residual_time_constant"):
        gym.make(RESIDUAL_ID, residual_time_constant=-1.0)


def _single_residual_envs(n: int, seed: int, **kwargs: object) -> list[gym.Env]:
    envs = [gym.make(RESIDUAL_ID, **kwargs) for _ in range(n)]
    for i, env in enumerate(envs):
        env.reset(seed=seed + i)
    return envs


@pytest.mark.parametrize("base", ["pi", "pi_fuzzy"])
def test_vector_residual_env_rig_i_is_the_single_env_seeded_s_plus_i(base: str) -> None:
    """Through autoresets (NEXT_STEP: the step after an episode's end starts the next one with reward 0): the
    batched base controller and residual state reproduce single residual envs exactly."""
    n, seed, horizon = 3, 21, 37
    kwargs = dict(base=base, randomize=True, max_episode_steps=horizon)
    venv = gym.make_vec(RESIDUAL_ID, num_envs=n, **kwargs)
    assert isinstance(venv, residual_env.ResidualGravityCompensationVectorEnv)
    singles = _single_residual_envs(n, seed, **kwargs)
    vobs, _ = venv.reset(seed=seed)
    rng = np.random.default_rng(0)
    done = np.zeros(n, dtype=bool)
    ends = 0
    for _ in range(100):
        a = rng.uniform(-1, 1, size=(n, 1)).astype(np.float32)
        vobs, vr, vterm, vtrunc, vinfo = venv.step(a)
        for i, env in enumerate(singles):
            if done[i]:
                obs, _ = env.reset()
                r, term, trunc, info = 0.0, False, False, None
            else:
                obs, r, term, trunc, info = env.step(a[i])
            np.testing.assert_array_equal(vobs[i], obs)
            assert vr[i] == r and vterm[i] == term and vtrunc[i] == trunc
            if info is not None:
                assert vinfo["base_torque"][i] == info["base_torque"]
                assert vinfo["residual_torque"][i] == info["residual_torque"]
                assert vinfo["tension"][i] == info["tension"]
        done = vterm | vtrunc
        ends += int(done.sum())
    assert ends >= n  # every rig went through an autoreset


def test_vector_residual_partial_reset_leaves_the_other_rigs_alone() -> None:
    """``reset(options={"reset_mask": m})`` between steps starts new episodes of the masked rigs only: the base
    controller of every other rig keeps its state (filter, integral, offset buffer)."""
    n, seed = 3, 5
    kwargs = dict(base="pi_fuzzy", randomize=True)
    venv = residual_env.ResidualGravityCompensationVectorEnv(n, **kwargs)
    singles = _single_residual_envs(n, seed, **kwargs)
    venv.reset(seed=seed)
    rng = np.random.default_rng(1)
    mask = np.array([False, True, False])
    for k in range(250):
        if k == 120:
            vobs, _ = venv.reset(options={"reset_mask": mask})
            obs, _ = singles[1].reset()
            np.testing.assert_array_equal(vobs[1], obs)
        a = rng.uniform(-0.3, 0.3, size=(n, 1)).astype(np.float32)
        vobs, vr, *_ = venv.step(a)
        for i, env in enumerate(singles):
            obs, r, *_ = env.step(a[i])
            np.testing.assert_array_equal(vobs[i], obs)
            assert vr[i] == r


def test_the_residual_env_is_registered_by_baselines_beside_its_base_controllers() -> None:
    """gc_env imports nothing above it: ``import gc_env`` registers the plain env only; ``import baselines``
    (where the residual env lives, beside the controllers it is built on) registers the residual env, and
    ``gym.make("baselines:...")`` imports it on the way."""
    import subprocess
    import sys

    code = (
        "import sys, gymnasium as gym, gc_env\n"
        "assert 'baselines' not in sys.modules\n"
        "assert 'gc_env/GravityCompensation-v0' in gym.registry\n"
        "assert 'gc_env/ResidualGravityCompensation-v0' not in gym.registry\n"
        "env = gym.make('baselines:gc_env/ResidualGravityCompensation-v0', base='pi_fuzzy')\n"
        "assert 'baselines' in sys.modules and type(env.unwrapped.core.controller).__name__ == 'PaperController'\n"
        "import baselines\n"
        "env = baselines.residual_env.ResidualGravityCompensationEnv(base='pi_fuzzy_kick')\n"
        "assert type(env.core.controller).__name__ == 'BreakawayKickController'\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr


def test_history_holds_the_past_readings_and_the_rest_is_the_default_observation() -> None:
    """``history=H``: entries 7..6+H are the tension error 1..H steps ago and 7+H..6+2H the velocity estimate, exactly
    as the env observed them then; every other entry equals the default (history 4) env's on the same episode."""
    from baselines.residual_env import residual_obs_names

    h = 12
    short = gym.make(RESIDUAL_ID, base="pi_fuzzy", randomize=True)
    long = gym.make(RESIDUAL_ID, base="pi_fuzzy", randomize=True, history=h)
    assert long.observation_space.shape == (len(residual_obs_names(h)),) == (11 + 2 * h,)
    assert residual_obs_names(h)[6 + h] == f"tension_error_lag{h}" and residual_obs_names() == residual_env.RESIDUAL_OBS_NAMES
    o_short, _ = short.reset(seed=5)
    o_long, _ = long.reset(seed=5)
    past = [o_long]
    rng = np.random.default_rng(0)
    for _ in range(3 * h):
        a = rng.uniform(-1, 1, size=1).astype(np.float32)
        o_short, *_ = short.step(a)
        o_long, *_ = long.step(a)
        past.append(o_long)
        np.testing.assert_array_equal(o_long[:7], o_short[:7])
        np.testing.assert_array_equal(o_long[-4:], o_short[-4:])
        np.testing.assert_array_equal(o_long[7:11], o_short[7:11])  # the first 4 lags are the default's
    for k in range(1, h + 1):
        assert o_long[6 + k] == past[-1 - k][0]  # tension error k steps ago
        assert o_long[6 + h + k] == past[-1 - k][2]  # velocity estimate k steps ago


def test_vector_residual_env_takes_the_history_too() -> None:
    venv = gym.make_vec(RESIDUAL_ID, num_envs=2, vectorization_mode="vector_entry_point", base="pi_fuzzy", history=9)
    single = gym.make(RESIDUAL_ID, base="pi_fuzzy", history=9)
    vobs, _ = venv.reset(seed=3)
    obs, _ = single.reset(seed=4)  # rig 1 of reset(seed=3)
    for _ in range(20):
        vobs, *_ = venv.step(np.full((2, 1), 0.2, dtype=np.float32))
        obs, *_ = single.step(np.full(1, 0.2, dtype=np.float32))
    assert vobs.shape == (2, 29)
    np.testing.assert_array_equal(vobs[1], obs)


@pytest.mark.parametrize("history", [0, 33, 2.5, True, "4"])
def test_a_bad_history_is_refused(history: object) -> None:
    with pytest.raises(ValueError, match="history="):
        gym.make(RESIDUAL_ID, history=history)
