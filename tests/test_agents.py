"""Shipped agents load safely and act; training runs; the comparison runs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

import agents
from agents.config import load_hyperparams, parse_policy_kwargs
from agents.pretrained import PRETRAINED_DIR, load_pretrained, save_pretrained
from baselines import labels
from gc_env import PlantParams
from gc_env.sim import scenarios as sc


def test_pretrained_names_match_the_files() -> None:
    names = agents.PRETRAINED
    assert isinstance(names, tuple)
    for name in names:
        assert (PRETRAINED_DIR / f"{name}.json").exists() and (PRETRAINED_DIR / f"{name}.pt").exists()


@pytest.mark.parametrize("name", agents.PRETRAINED)
def test_every_shipped_agent_loads_and_predicts(name: str) -> None:
    agent = load_pretrained(name)
    meta = agent.meta
    for key in ("env_id", "env_kwargs", "algo", "seed", "timesteps", "wall_time_s", "command"):
        assert key in meta, key
    assert f"--seed {meta['seed']}" in meta["command"] and f"--algo {meta['algo']}" in meta["command"]
    env = agent.make_env(scenario=sc.step(1.03), true_params=PlantParams(), randomize=False)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action, _state = agent.predict(obs, deterministic=True)
        assert action.shape == env.action_space.shape and np.all(np.abs(action) <= 1.0)
        obs, *_ = env.step(action)
    a1, _ = agent.predict(obs)
    a2, _ = agent.predict(obs)
    np.testing.assert_array_equal(a1, a2)  # deterministic
    batch, _ = agent.predict(np.stack([obs, obs]))
    assert batch.shape == (2, 1)


def test_missing_agent_is_a_clear_error() -> None:
    with pytest.raises(FileNotFoundError, match="no shipped agent 'nope'"):
        load_pretrained("nope")


def test_corrupt_agent_files_are_clear_errors(tmp_path: Path) -> None:
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "bad.pt").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="corrupt"):
        load_pretrained("bad", directory=tmp_path)
    (tmp_path / "bad.json").write_text(json.dumps({"algo": "sac", "env_id": "gc_env/ResidualGravityCompensation-v0"}))
    with pytest.raises(ValueError, match="corrupt"):
        load_pretrained("bad", directory=tmp_path)


def test_policy_kwargs_are_parsed_without_eval() -> None:
    assert parse_policy_kwargs("dict(net_arch=[64, 64], log_std_init=-2)") == {"net_arch": [64, 64], "log_std_init": -2}
    with pytest.raises(ValueError):
        parse_policy_kwargs("__import__('os').system('true')")
    with pytest.raises(ValueError):
        parse_policy_kwargs("dict(x=__import__('os'))")


def test_accuracy_eval_scores_the_rms_acceleration_error_against_the_base_on_the_same_episodes(tmp_path: Path) -> None:
    """AccuracyEval's per-episode RMS acceleration error is the one of a single env run of the same seed; the zero
    action (the base controller) scores exactly 1; rests count where the policy moves the payload and the base not;
    a checkpoint is kept by (jolts, ratio)."""
    import gymnasium as gym
    from stable_baselines3 import SAC

    from agents.callbacks import AccuracyEval, _ZeroAction
    from agents.vec_env import EpisodeRecorder, SameEpisodes, make_native_vec_env

    env_id, n, seed = "gc_env/ResidualGravityCompensation-v0", 3, 10_000
    kwargs = dict(randomize=True, max_episode_steps=60)

    class Wobble:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.tanh(50.0 * obs[..., :1]).astype(np.float32), state

    def single(k: int, scenario: dict | None = None) -> tuple[float, float]:
        env = gym.make(env_id, **kwargs, **({"scenario": scenario} if scenario else {}))
        obs, _ = env.reset(seed=seed + k)
        errors, speed, done = [], 0.0, False
        while not done:
            obs, _, term, trunc, info = env.step(Wobble().predict(obs)[0])
            errors.append(info["payload_acc"] - info["ideal_acc"])
            speed, done = max(speed, abs(info["payload_vel"])), term or trunc
        return float(np.sqrt(np.mean(np.square(errors)))), speed

    def batched(**extra: object) -> SameEpisodes:
        return SameEpisodes(EpisodeRecorder(make_native_vec_env(env_id, n, env_kwargs={**kwargs, **extra})), seed)

    venv, rests = batched(), batched(scenario={"rest": {}})
    model = SAC("MlpPolicy", make_native_vec_env(env_id, 1, seed=0, env_kwargs=kwargs), seed=0, device="cpu")
    cb = AccuracyEval(venv, accurate_model_save_path=str(tmp_path / "acc"), rest_env=rests, n_eval_episodes=n,
                      eval_freq=1, verbose=0)  # fmt: skip
    with pytest.raises(ValueError, match="one env per episode"):
        AccuracyEval(venv, accurate_model_save_path="x", n_eval_episodes=n + 1)
    from stable_baselines3.common.logger import configure

    model.set_logger(configure(None, []))
    cb.init_callback(model)
    zero_rms, _ = cb._episode_errors(_ZeroAction((1,)))
    np.testing.assert_array_equal(zero_rms, cb.reference)  # the same episodes every time: the base scores 1
    rms, early = cb._episode_errors(Wobble())
    assert not early.any()
    expected = [single(k) for k in range(n)]
    np.testing.assert_allclose(rms, [e[0] for e in expected], rtol=1e-5)
    moves = cb._rest_moves(Wobble())
    speeds = [single(k, {"rest": {}})[1] for k in range(n)]
    np.testing.assert_array_equal(moves, np.array(speeds) > 1e-3)
    cb.on_step()  # an evaluation of the (untrained) model: one ratio, one jolt count, its model kept
    assert len(cb.ratios) == len(cb.jolts) == 1 and cb.ratios[0] > 0
    assert (tmp_path / "acc" / "best_model.zip").exists()


def test_linear_schedules_decay_from_the_initial_value_to_zero_and_pickle() -> None:
    import pickle

    from agents.config import parse_schedule

    lr = parse_schedule("lin_3e-4")
    assert lr(1.0) == pytest.approx(3e-4) and lr(0.25) == pytest.approx(7.5e-5) and lr(0.0) == 0.0
    assert pickle.loads(pickle.dumps(lr))(0.5) == pytest.approx(1.5e-4)
    assert parse_schedule(1e-3) == 1e-3
    for bad in ("exp_3e-4", "lin_x", "lin_-1"):
        with pytest.raises(ValueError, match="learning_rate"):
            parse_schedule(bad)


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
def test_training_smoke_run_and_round_trip(algo: str, tmp_path: Path) -> None:
    """learn(64) on the residual env, ship it to a temporary folder and load it back: same actions."""
    from stable_baselines3.common.env_util import make_vec_env

    from agents.config import RESIDUAL_ENV_ID
    from agents.train import build_model

    hyper = load_hyperparams(algo, RESIDUAL_ENV_ID)
    hyper.update({"learning_starts": 16, "batch_size": 16} if algo != "ppo" else {"n_steps": 32, "batch_size": 32})
    n_envs = 2 if algo == "ppo" else 1
    env = make_vec_env(RESIDUAL_ENV_ID, n_envs=n_envs, seed=0, env_kwargs={"randomize": True})
    model = build_model(algo, env, hyper, seed=0, tensorboard_log=None)
    model.learn(total_timesteps=64)
    meta = {"env_id": RESIDUAL_ENV_ID, "env_kwargs": {"randomize": True}, "algo": algo, "seed": 0, "timesteps": 64,
            "wall_time_s": 0.0, "command": f"python -m agents.train --algo {algo} --seed 0", "policy_kwargs":
            hyper.get("policy_kwargs"), "use_sde": bool(hyper.get("use_sde", False))}  # fmt: skip
    save_pretrained(model, "smoke", meta, directory=tmp_path)
    agent = load_pretrained("smoke", directory=tmp_path)
    obs = env.reset()
    expected, _ = model.predict(obs, deterministic=True)
    got, _ = agent.predict(obs, deterministic=True)
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7)


def test_train_cli_rejects_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    from agents.train import parse_args

    with pytest.raises(SystemExit) as exc:
        parse_args(["--algo", "dqn"])
    assert exc.value.code != 0
    assert "invalid choice" in capsys.readouterr().err


def test_compare_quick_runs(tmp_path: Path) -> None:
    """The main job end to end on the quick suite (two agents: every shipped one is in its default list, below)."""
    from experiments import compare

    assert compare.main(["--quick", "--out", str(tmp_path), "--no-progress", "--agents", "sac_recommended", "tqc_residual"]) == 0
    text = (tmp_path / "summary.md").read_text()
    for name in ("passive", "PI + fuzzy (paper)", "oracle", "sac_recommended", "tqc_residual"):
        assert name in text
    assert "| jolts |" in text and "Stillness at rest" in text and "(n=" in text
    assert (tmp_path / "results.csv").exists() and (tmp_path / "bars.png").exists()
    shutil.rmtree(tmp_path)


def test_compare_evaluates_every_shipped_agent_by_default() -> None:
    from experiments import compare

    names = [e.name for e in compare.controllers()]
    assert set(agents.PRETRAINED) <= set(names) and len(agents.PRETRAINED) >= 5
    assert names[:5] == ["passive", "PI", "PI + fuzzy (paper)", labels.KICK, labels.DAMPED]
    assert names[-2:] == ["oracle", labels.DAMPED_ORACLE]


def test_compare_suite_seed_draws_a_fresh_suite_of_the_same_design() -> None:
    from experiments import compare

    default, fresh = compare.build_suite(quick=True), compare.build_suite(quick=True, seed=300_000)
    assert [(c.name, c.group, c.plant) for c in default] == [(c.name, c.group, c.plant) for c in fresh]
    assert {c.seed for c in default}.isdisjoint(c.seed for c in fresh)
    held_out = [c.true_params for c in default if c.plant != "nominal"]
    assert held_out and held_out[0] != next(c.true_params for c in fresh if c.plant != "nominal")
    with pytest.raises(ValueError, match="at least 100000"):
        compare.build_suite(seed=10_500)  # an EvalCallback seed


def test_compare_in_worker_processes_gives_the_serial_numbers() -> None:
    """--jobs spreads the controllers over processes that rebuild them: the rows are the serial run's, in order."""
    import math

    from experiments import compare

    spec = compare.SuiteSpec("quick", names=("sac_residual_fuzzy_wide",))
    cases, entries = spec.build()
    serial, _ = compare.evaluate(cases, entries, progress=False)
    parallel, traces = compare.evaluate(cases, entries, progress=False, jobs=2, spec=spec)
    assert len(serial) == len(cases) * len(entries) == len(parallel)
    for a, b in zip(serial, parallel, strict=True):
        assert a.keys() == b.keys()
        for k in a:
            same = a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k]))
            assert same, (a["case"], a["controller"], k, a[k], b[k])
    assert {name for _, name in traces} == {e.name for e in entries}
    with pytest.raises(ValueError, match="SuiteSpec"):
        compare.evaluate(cases, entries, progress=False, jobs=2)


def test_train_cli_writes_a_run_that_ships_and_loads(tmp_path: Path) -> None:
    """The whole path: agents.train (tiny budget) -> run directory -> agents.ship -> load_pretrained."""
    from agents.ship import ship
    from agents.train import parse_args, train

    args = parse_args(["--algo", "td3", "--seed", "5", "--timesteps", "200", "--eval-freq", "100",
                       "--eval-episodes", "1", "--run-root", str(tmp_path / "runs"), "--no-progress"])  # fmt: skip
    run_dir = train(args)
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["seed"] == 5 and meta["timesteps"] == 200 and meta["git_commit"]
    assert (run_dir / "config.yaml").exists() and (run_dir / "evaluations.npz").exists()
    ship(run_dir, "tiny", directory=tmp_path)
    agent = load_pretrained("tiny", directory=tmp_path)
    assert "--save-as tiny" in agent.meta["command"]
    obs, _ = agent.make_env().reset(seed=0)
    assert agent.predict(obs)[0].shape == (1,)


@pytest.mark.parametrize("env_id", ["gc_env/ResidualGravityCompensation-v0", "gc_env/GravityCompensation-v0"])
def test_native_vec_env_runs_the_episodes_of_a_dummy_vec_env(env_id: str) -> None:
    """SB3 semantics (same-step reset, ``terminal_observation``, ``TimeLimit.truncated``) on the batched env:
    the same observations, rewards and episode ends as ``make_vec_env``'s DummyVecEnv of single envs."""
    from stable_baselines3.common.env_util import make_vec_env

    from agents.vec_env import make_native_vec_env

    n, seed = 3, 7
    kwargs = dict(randomize=True, max_episode_steps=29)
    native = make_native_vec_env(env_id, n, seed=seed, env_kwargs=kwargs)
    dummy = make_vec_env(env_id, n_envs=n, seed=seed, env_kwargs=kwargs)
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(2)
    ends = truncations = 0
    for _ in range(80):
        a = rng.uniform(-1, 1, size=(n, 1)).astype(np.float32)
        a *= 0.2 if "Residual" not in env_id else 1.0  # full-scale torque noise slackens the plain rig's cable
        native.step_async(a)
        dummy.step_async(a)
        (o1, r1, d1, i1), (o2, r2, d2, i2) = native.step_wait(), dummy.step_wait()
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for k in np.flatnonzero(d1):
            np.testing.assert_array_equal(i1[k]["terminal_observation"], i2[k]["terminal_observation"])
            assert i1[k]["TimeLimit.truncated"] == i2[k].get("TimeLimit.truncated", False)
            assert i1[k]["episode"]["r"] == pytest.approx(i2[k]["episode"]["r"], rel=1e-5)
            truncations += i1[k]["TimeLimit.truncated"]
        ends += int(d1.sum())
    assert ends >= n and truncations >= 1


def test_same_episodes_evaluates_the_seeded_episodes_side_by_side_every_time() -> None:
    """agents.train's evaluation env: env k runs the episode of a single env reset with seed EVAL_SEED + k, and
    every evaluation (every ``reset()``) runs those very episodes again."""
    import gymnasium as gym
    from stable_baselines3.common.evaluation import evaluate_policy

    from agents.vec_env import SameEpisodes, make_native_vec_env

    env_id, n, seed = "gc_env/ResidualGravityCompensation-v0", 3, 10_000
    kwargs = dict(randomize=True, max_episode_steps=40)

    class Wobble:  # a deterministic policy of the observation, so returns depend on the episode
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.tanh(50.0 * obs[..., :1]).astype(np.float32), state

    singles = []
    for k in range(n):
        env = gym.make(env_id, **kwargs)
        obs, _ = env.reset(seed=seed + k)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(Wobble().predict(obs)[0])
            total, done = total + r, term or trunc
        singles.append(total)
    assert len(set(np.round(singles, 9))) == n  # the episodes differ
    venv = SameEpisodes(make_native_vec_env(env_id, n, env_kwargs=kwargs), seed)
    for _ in range(2):
        returns, _ = evaluate_policy(Wobble(), venv, n_eval_episodes=n, return_episode_rewards=True, warn=False)
        np.testing.assert_allclose(sorted(returns), sorted(singles), rtol=1e-5)


def test_runs_started_in_the_same_second_get_their_own_directories(tmp_path: Path) -> None:
    from agents.train import new_run_dir

    first, second = new_run_dir(tmp_path, "run_s0_t"), new_run_dir(tmp_path, "run_s0_t")
    assert first != second and first.is_dir() and second.is_dir() and second.name == "run_s0_t-2"
