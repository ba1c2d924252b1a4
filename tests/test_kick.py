"""baselines.BreakawayKickController: the paper's command plus the kick of its equation, and what it does on a ramp."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gc_env  # noqa: F401
from baselines import BreakawayKickController, PaperController
from gc_env import PlantParams
from gc_env.protocol import evaluation as ev
from gc_env.sim import scenarios as sc


def _ramp_env() -> gym.Env:
    return gym.make("gc_env/GravityCompensation-v0", scenario=sc.ramp(0.2, start=0.1), max_episode_steps=6 * 230)


def test_command_is_the_papers_plus_the_kick_of_its_equation() -> None:
    """On the same observation stream the kick controller's torque is the paper controller's plus
    ``sign(e) Ts`` exactly where the encoder reads no motion and ``|e| > threshold``, ``e = T_ref - T``."""
    env = _ramp_env()
    p = PlantParams()
    kick, paper = BreakawayKickController(env, threshold=0.0125), PaperController(env)
    traj = ev.rollout(env, paper, seed=3, max_steps=400)
    obs = traj.observation
    kicked = 0
    for k in range(len(obs)):
        start = np.array([k == 0])
        a_paper, _ = paper.predict(obs[k], episode_start=start)
        a_kick, _ = kick.predict(obs[k], episode_start=start)
        e = float(obs[k, 1]) - float(obs[k, 0])
        expected = p.static_friction * np.sign(e) if obs[k, 3] == 0.0 and abs(e) > 0.0125 else 0.0
        kicked += expected != 0.0
        total = np.clip(float(a_paper[0]) * p.max_torque + expected, -p.max_torque, p.max_torque)
        assert float(a_kick[0]) == pytest.approx(np.float32(total / p.max_torque), abs=1e-7)
    assert kicked > 0  # the ramp does load the stuck pulley past the threshold


def test_kick_breaks_the_payload_free_earlier_on_a_slow_ramp() -> None:
    env = _ramp_env()
    paper = ev.apparent_static_friction(ev.rollout(env, PaperController(env), seed=0))
    kick = ev.apparent_static_friction(ev.rollout(env, BreakawayKickController(env), seed=0))
    assert kick < 0.7 * paper  # measured: 0.017 N against 0.036 N on the default rig
    assert kick > 0.0


def test_gain_zero_is_the_paper_and_bad_arguments_fail() -> None:
    env = _ramp_env()
    a = ev.rollout(env, BreakawayKickController(env, gain=0.0), seed=1, max_steps=300).action
    b = ev.rollout(env, PaperController(env), seed=1, max_steps=300).action
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="threshold"):
        BreakawayKickController(env, threshold=0.0)
    with pytest.raises(ValueError, match="gain"):
        BreakawayKickController(env, gain=-1.0)


def test_cable_damping_kick_adds_both_terms_to_the_papers_command() -> None:
    """CableDampingKickController = paper + cable damping + kick: its command is the damped controller's plus the
    kick controller's minus the paper's, on a ramp whose kick fires (and it is the residual env's pi_fuzzy_damped_kick)."""
    import gymnasium as gym
    import numpy as np

    import baselines
    from gc_env.sim import scenarios

    env = gym.make("gc_env/GravityCompensation-v0", scenario=scenarios.ramp(0.25, start=0.5), max_episode_steps=400)
    obs, _ = env.reset(seed=1)
    both, damped = baselines.CableDampingKickController(env), baselines.CableDampingController(env)
    kick, paper = baselines.BreakawayKickController(env), baselines.PaperController(env)
    kicks = 0
    for _ in range(300):
        u = {c: c.predict(obs)[0] for c in (both, damped, kick, paper)}
        np.testing.assert_allclose(u[both], u[damped] + u[kick] - u[paper], atol=1e-6)
        kicks += bool(np.any(u[kick] != u[paper]))
        obs, *_ = env.step(u[paper])
    assert kicks > 0
    residual = gym.make("gc_env/ResidualGravityCompensation-v0", base="pi_fuzzy_damped_kick")
    assert type(residual.unwrapped.controller) is baselines.CableDampingKickController
