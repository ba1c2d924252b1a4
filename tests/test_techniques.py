"""agents.techniques: zero start (an untrained agent is its base, bit for bit; warm-up from the base) and the CAPS
smoothness terms (zero for a constant policy, positive for a jittery one); off by default."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import baselines  # noqa: F401
from agents.config import RESIDUAL_ENV_ID, load_hyperparams
from agents.techniques import caps_loss, pop_techniques
from agents.train import build_model
from gc_env.protocol import evaluation as ev
from gc_env.sim import scenarios as sc

KW = dict(base="pi_fuzzy_damped", rest_gate=True, residual_torque=0.03, residual_time_constant=0.005)


def _model(algo: str, **extra: object):
    from stable_baselines3.common.env_util import make_vec_env

    env = make_vec_env(RESIDUAL_ENV_ID, n_envs=1, seed=0, env_kwargs=dict(KW, randomize=True))
    hyper = load_hyperparams(algo, RESIDUAL_ENV_ID)
    hyper.update(extra)
    hyper.pop("n_envs", None)
    return build_model(algo, env, hyper, seed=0, tensorboard_log=None)


class _Zero:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((1,), dtype=np.float32), state


@pytest.mark.parametrize("algo", ["sac", "td3", "tqc", "crossq", "ppo"])
def test_an_untrained_zero_start_agent_is_its_base(algo: str) -> None:
    model = _model(algo, zero_start=True)
    obs = np.random.default_rng(0).uniform(-3, 3, size=(64, model.observation_space.shape[0])).astype(np.float32)
    action, _ = model.predict(obs, deterministic=True)
    assert np.all(action == 0.0)
    for scenario in (sc.step(1.03, start=0.1), sc.ramp(0.25, start=0.5), sc.RandomMotion()):
        rows = []
        for controller in (model, _Zero()):
            env = gym.make(RESIDUAL_ENV_ID, scenario=scenario, max_episode_steps=300, randomize=True, **KW)
            traj = ev.rollout(env, controller, seed=11)
            rows.append(np.asarray(traj.info["motor_torque"]))
        np.testing.assert_array_equal(rows[0], rows[1])
    if algo != "ppo":  # off by default: the random initialisation's mean action is not zero
        assert np.any(_model(algo).predict(obs, deterministic=True)[0] != 0.0)


def test_the_warm_up_comes_from_the_base() -> None:
    model = _model("sac", zero_start=True, learning_starts=200)
    model.learn(total_timesteps=150)
    assert model.replay_buffer.size() == 150
    assert np.all(model.replay_buffer.actions[:150] == 0.0)
    plain = _model("sac", learning_starts=200)
    plain.learn(total_timesteps=150)
    assert np.abs(plain.replay_buffer.actions[:150]).max() > 0.0  # gSDE exploration at warm-up (sac.yml)


@pytest.mark.parametrize("algo", ["sac", "tqc", "crossq"])
def test_the_caps_terms_are_zero_for_a_constant_policy_and_positive_for_a_jittery_one(algo: str) -> None:
    rng = np.random.default_rng(1)
    constant = _model(algo, zero_start=True)
    jittery = _model(algo)
    for model, positive in ((constant, False), (jittery, True)):
        n = model.observation_space.shape[0]
        obs = torch.as_tensor(rng.uniform(-3, 3, (32, n)), dtype=torch.float32)
        nxt = torch.as_tensor(rng.uniform(-3, 3, (32, n)), dtype=torch.float32)
        loss = float(caps_loss(model.actor, obs, nxt, 1.0, 0.5, 0.05))
        assert (loss > 1e-4) if positive else (loss == 0.0)


def test_caps_trains_and_its_options_are_checked() -> None:
    model = _model("sac", caps_temporal=1.0, caps_spatial=0.5, learning_starts=64, batch_size=32)
    before = [p.detach().clone() for p in model.actor.parameters()]
    model.learn(total_timesteps=80)
    assert any(not torch.equal(a, b) for a, b in zip(before, model.actor.parameters(), strict=True))
    with pytest.raises(ValueError, match="caps_temporal"):
        pop_techniques({"caps_temporal": -1.0}, "sac")
    with pytest.raises(ValueError, match="not td3"):
        pop_techniques({"caps_spatial": 0.5}, "td3")


@pytest.mark.slow
def test_an_untrained_zero_start_agent_scores_exactly_as_its_base_on_the_quick_suite() -> None:
    """Every metric of every case of the quick suite, the untrained zero-start agent's against its base controller's
    (the cable damping on the paper's controller, run as a classical controller on the plain env)."""
    from agents.scoring import LiveAgent, agent_maker, case_rows, classical_maker
    from baselines import CableDampingController
    from gc_env.protocol import suites

    model = _model("sac", zero_start=True)
    agent = LiveAgent(model, RESIDUAL_ENV_ID, dict(KW))
    cases = suites.build_suite("quick")
    mine, _ = case_rows(cases, "agent", "agent", agent_maker(agent))
    # the residual base keeps the nominal design (the shipped agents were trained on it)
    base, _ = case_rows(cases, "base", "classical", classical_maker(CableDampingController, design="nominal"))
    strip = lambda r: {k: v for k, v in r.items() if k not in ("controller", "kind")}  # noqa: E731
    assert len(mine) == len(cases) and [strip(r) for r in mine] == [strip(r) for r in base]
