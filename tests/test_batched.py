"""The one runner (``agents.scoring.case_rows``): a case alone, a batch of one, gives the rows of a hand-written gym loop
over the single env, and every case scores the same alone and in a batch of many."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import baselines
import gc_env  # noqa: F401
from agents import scoring
from gc_env.protocol import evaluation as ev
from gc_env.protocol import suites
from gc_env.protocol.cases import base_env
from gc_env.sim.dynamics import INFO_KEYS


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
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) for k in a
    )


def _plain_loop(env: gym.Env, policy: Any, seed: int, max_steps: int | None = None) -> ev.Trajectory:
    """One episode written out as the Gymnasium docs write it: reset, then predict and step until the episode ends."""
    policy.reset()
    obs, info0 = env.reset(seed=seed)
    observations, actions, rewards = [], [], []
    infos: dict[str, list[float]] = {k: [] for k in INFO_KEYS}
    start, reason = np.ones(1, dtype=bool), "truncated"
    while max_steps is None or len(rewards) < max_steps:
        action, _ = policy.predict(obs, episode_start=start, deterministic=True)
        start = np.zeros(1, dtype=bool)
        observations.append(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        actions.append(np.asarray(action, dtype=np.float64).reshape(-1))
        rewards.append(float(reward))
        for k in INFO_KEYS:
            infos[k].append(info[k])
        if terminated:
            reason = info["termination_reason"]
        if terminated or truncated:
            break
    n = len(rewards)
    return ev.Trajectory(
        time=(np.arange(n) + 1) / env.unwrapped.params.sample_rate,
        observation=np.asarray(observations),
        action=np.asarray(actions),
        reward=np.asarray(rewards),
        info={k: np.asarray(v) for k, v in infos.items()},
        termination_reason=reason,
        extras={"initial_info": info0},
    )


def _plain_rows(cases: list[suites.Case], name: str, kind: str, make: Any) -> list[dict[str, Any]]:
    """``case_rows``' rows, each case's by :func:`_plain_loop` on its single env, ``make(case) -> (env, policy)``."""
    rows = []
    for case in cases:
        env, policy = make(case)
        traj = _plain_loop(env, policy, case.seed)
        env.close()
        rows.append({"case": case.name, "group": case.group, "plant": case.plant, "controller": name, "kind": kind,
                     **suites.case_metrics(case, traj)})  # fmt: skip
    return rows


CLASSICAL = [("paper", baselines.PaperController), ("damped", baselines.CableDampingController),
             ("state", baselines.StateFeedbackController), ("oracle", baselines.OracleController)]  # fmt: skip


@pytest.mark.parametrize("name, cls", CLASSICAL)
def test_a_case_alone_gives_the_rows_of_a_plain_gym_loop_bit_for_bit(name: str, cls: type) -> None:
    cases = _sample()
    assert len({c.steps for c in cases}) >= 3 and len({c.target_gravity for c in cases}) == 2  # lengths end their own way
    make = scoring.classical_maker(cls)
    alone = [scoring.case_rows([c], name, "classical", make)[0][0] for c in cases]
    plain = _plain_rows(cases, name, "classical", lambda c: (lambda env: (env, cls(env)))(base_env(c)))
    assert len(alone) == len(cases)
    for a, p in zip(alone, plain, strict=True):
        assert _same(a, p), (a, p)


@pytest.mark.parametrize("name, cls", CLASSICAL)
def test_a_case_scores_the_same_alone_and_in_a_batch(name: str, cls: type) -> None:
    cases = _sample()
    make = scoring.classical_maker(cls)
    batched, _ = scoring.case_rows(cases, name, "classical", make)
    assert len(batched) == len(cases)
    for case, b in zip(cases, batched, strict=True):
        assert _same(scoring.case_rows([case], name, "classical", make)[0][0], b), b


def test_an_agent_scores_the_same_alone_in_a_batch_and_in_a_plain_loop() -> None:
    pytest.importorskip("torch")
    import agents

    agent = agents.load_pretrained("sac_residual")
    cases = _sample()
    batched, _ = scoring.case_rows(cases, "a", "agent", scoring.agent_maker(agent))
    alone = [scoring.case_rows([c], "a", "agent", scoring.agent_maker(agent))[0][0] for c in cases]
    plain = _plain_rows(cases, "a", "agent", lambda c: (agent.make_env(**c.env_kwargs()), agent))
    for b, a, p in zip(batched, alone, plain, strict=True):
        assert _same(b, a) and _same(a, p), (b, a, p)


def test_the_plain_loop_can_tell_a_different_controller() -> None:
    """The comparison above can fail: another controller's rows differ from the paper's."""
    case = next(c for c in _sample() if c.group == "step")
    paper = scoring.case_rows([case], "x", "classical", scoring.classical_maker(baselines.PaperController))[0][0]
    plain = _plain_rows([case], "x", "classical", lambda c: (lambda env: (env, baselines.PIController(env)))(base_env(c)))
    assert not _same(paper, plain[0])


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
    plain = _plain_loop(base_env(cases[2]), _Crash(), seed=cases[2].seed, max_steps=900)
    alone = ev.rollout(base_env(cases[2]), _Crash(), seed=cases[2].seed, max_steps=900)  # the single env's batch of one
    for single in (plain, alone):
        assert single.termination_reason == trajs[2].termination_reason and len(single) == len(trajs[2])
        np.testing.assert_array_equal(single.acc_error, trajs[2].acc_error)


def test_one_plant_per_rig_and_one_scenario_per_rig_are_checked() -> None:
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
