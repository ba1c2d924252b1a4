"""The batched main job: every case of a suite in one native vector env, scored exactly as the sequential run."""

from __future__ import annotations

import math

import numpy as np
import pytest

import baselines
import gc_env  # noqa: F401
from agents import scoring
from gc_env.protocol import evaluation as ev
from gc_env.protocol import suites


def _sample() -> list[suites.Case]:
    """A sample of the test suite's cases: one of every group (so every length), on the nominal rig and held-out ones,
    both gravities."""
    cases = suites.build_suite("test", rigs=3)
    assert any(c.group == "offset" for c in cases)
    seen, out = set(), []
    for c in cases:
        key = (c.group, c.target_gravity)
        if key not in seen:
            seen.add(key)
            out.append(c)
    out += [c for c in cases if c.plant == "held-out #2" and c.group in ("step", "offset")][:2]  # randomised rigs too
    return out


def _same(a: dict, b: dict) -> bool:
    return all(a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) for k in a)


@pytest.mark.parametrize(
    "name, cls", [("paper", baselines.PaperController), ("damped", baselines.CableDampingController),
                  ("state", baselines.StateFeedbackController), ("oracle", baselines.OracleController)],
)  # fmt: skip
def test_batched_rows_equal_the_sequential_ones_bit_for_bit(name: str, cls: type) -> None:
    cases = _sample()
    assert len({c.steps for c in cases}) >= 3 and len({c.target_gravity for c in cases}) == 2  # lengths end their own way
    sequential, _ = scoring.rollout_rows(cases, name, "classical", scoring.classical_maker(cls))
    batched, _ = scoring.batched_rows(cases, name, "classical", scoring.classical_batch_maker(cls))
    assert len(batched) == len(cases)
    for s, b in zip(sequential, batched, strict=True):
        assert _same(s, b), (s, b)


def test_an_agent_scores_the_same_alone_and_in_a_batch() -> None:
    pytest.importorskip("torch")
    import agents

    agent = agents.load_pretrained("sac_residual")
    cases = _sample()
    sequential, _ = scoring.rollout_rows(cases, "a", "agent", scoring.agent_maker(agent))
    batched, _ = scoring.batched_rows(cases, "a", "agent", scoring.agent_batch_maker(agent))
    for s, b in zip(sequential, batched, strict=True):
        assert _same(s, b), (s, b)


class _Crash:
    """Full downward torque: the payload reaches the end stop (an episode that terminates early)."""

    def reset(self) -> None:
        pass

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        n = 1 if np.ndim(obs) == 1 else np.shape(obs)[0]
        return -np.ones((n, 1), dtype=np.float32).reshape((1,) if np.ndim(obs) == 1 else (n, 1)), state


def test_a_batch_ends_each_episode_at_its_own_length_or_termination() -> None:
    cases = [c for c in suites.build_suite("quick") if c.target_gravity == 0.0][:4]
    env = scoring.case_vec_env("gc_env/GravityCompensation-v0", {}, cases)
    steps = [5, 40, 900, 3]
    trajs = ev.rollout_batch(env, _Crash(), seeds=[c.seed for c in cases], steps=steps,
                             options={"scenarios": [c.scenario for c in cases]})  # fmt: skip
    for traj, n in zip(trajs, steps, strict=True):
        if traj.termination_reason == "truncated":
            assert len(traj) == n
        else:  # ended by the plant before its length: the trajectory stops at the terminating step
            assert len(traj) < n and traj.termination_reason
    assert any(t.termination_reason not in (None, "truncated") for t in trajs)
    single = scoring.case_env(scoring.base_make_env, cases[2])
    alone = ev.rollout(single, _Crash(), seed=cases[2].seed, max_steps=900)
    assert alone.termination_reason == trajs[2].termination_reason and len(alone) == len(trajs[2])
    np.testing.assert_array_equal(alone.acc_error, trajs[2].acc_error)


def test_one_plant_per_rig_and_one_scenario_per_rig_are_checked() -> None:
    import gymnasium as gym

    p = suites.held_out_plants(2, 200_000)
    with pytest.raises(ValueError, match="one per env"):
        gym.make_vec("gc_env/GravityCompensation-v0", num_envs=3, vectorization_mode="vector_entry_point", true_params=p)
    env = gym.make_vec("gc_env/GravityCompensation-v0", num_envs=2, vectorization_mode="vector_entry_point", true_params=p)
    assert env.unwrapped.plant.episode_params == [env.unwrapped.params] * 2  # before reset: the nominal
    env.reset(seed=0)
    assert env.unwrapped.plant.episode_params == p
    with pytest.raises(ValueError, match="one per env"):
        env.reset(options={"scenarios": ["rest"]})
    with pytest.raises(ValueError, match="exclude each other"):
        env.reset(options={"scenarios": ["rest", "rest"], "scenario": "rest"})
