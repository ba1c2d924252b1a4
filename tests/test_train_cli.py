"""The training command line as users expect it: bad input ends in one line and no run directory, agents are
saved where asked (never over a shipped one without --force), relative paths are relative to the current folder."""

from __future__ import annotations

import io
import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents.pretrained import PRETRAINED_DIR, available, check_agent_name, load_pretrained, save_pretrained
from agents.train import main, parse_args
from gc_env.cli import USAGE_ERROR, run_cli

#: the smallest run: no gradient step (64 < learning_starts), no evaluation (so the final model is kept), no checkpoint
TINY = ["--timesteps", "64", "--eval-freq", "0", "--keep", "final", "--checkpoint-freq", "0", "--no-progress"]


def run(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    code = run_cli(main, argv, prog="python -m agents.train", stderr=err)
    return code, err.getvalue()


BAD = [
    pytest.param(["--seed", "-1"], r"--seed -1 must be a non-negative integer", id="negative-seed"),
    pytest.param(["--env-kwargs", '{"nope": 1}'], r"unexpected keyword argument 'nope'", id="unknown-key"),
    pytest.param(["--env-kwargs", '{"randomize": "yes"}'], r"randomize='yes' must be True or False", id="wrong-type"),
    pytest.param(["--env-kwargs", '{"residual_torque": "big"}'], r"residual_torque='big' must be a number", id="wrong-type-2"),
    pytest.param(["--env-kwargs", "[1, 2]"], r"must be a JSON object", id="not-an-object"),
    pytest.param(["--env-kwargs", "{oops"], r"not valid JSON", id="not-json"),
    pytest.param(["--env-kwargs", '{"params": {"static_friction": "x"}}'], r"params: static_friction='x'", id="bad-params"),
    pytest.param(["--env-kwargs", '{"params": {"friction": 1}}'], r"params has unknown field\(s\) \['friction'\]", id="key"),
    pytest.param(
        ["--env-kwargs", '{"randomize": true, "randomization": {"friction": 2}}'],
        r"Randomization.friction=2 must be a pair of numbers",
        id="bad-randomization",
    ),
    pytest.param(["--hyperparams", '{"learning_rat": 0.1}'], r"unknown key\(s\) \['learning_rat'\] for sac", id="hyperparams"),
    pytest.param(["--timesteps", "0"], r"--timesteps 0 must be positive", id="timesteps"),
    pytest.param(["--time-limit", "-1"], r"--time-limit -1.0 must be seconds >= 0", id="time-limit"),
    pytest.param(["--save-as", "a/b"], r"agent name 'a/b' must be a plain word", id="save-as-path"),
]


@pytest.mark.parametrize(("argv", "pattern"), BAD)
def test_bad_arguments_give_one_error_line_exit_2_and_no_run_directory(
    argv: list[str], pattern: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    code, err = run([*TINY, *argv, "--run-root", "runs"])
    assert code == USAGE_ERROR
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m agents.train: error: "), err
    assert re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # no run directory, not even an empty runs/


def test_an_existing_shipped_name_is_refused_before_training(tmp_path: Path) -> None:
    name = available()[0]
    code, err = run(["--save-as", name, *TINY, "--run-root", str(tmp_path / "runs")])
    assert code == USAGE_ERROR and f"a shipped agent {name!r} exists" in err and "--force" in err
    assert not (tmp_path / "runs").exists()


def test_save_pretrained_and_ship_refuse_shipped_names_unless_forced(tmp_path: Path) -> None:
    from agents.ship import main as ship_main
    from agents.ship import ship

    name = available()[0]
    with pytest.raises(ValueError, match="exists"):
        check_agent_name(name)
    check_agent_name(name, force=True)  # allowed, not done
    check_agent_name(name, tmp_path)  # another folder: free
    with pytest.raises(ValueError, match="exists"):
        save_pretrained(object(), name, {})  # refused before touching the model
    with pytest.raises(ValueError, match="exists"):
        ship(tmp_path / "not-even-a-run", name)  # refused before reading the run
    err = io.StringIO()
    assert run_cli(ship_main, ["nowhere", name], stderr=err) == USAGE_ERROR
    assert "exists" in err.getvalue() and "--force" in err.getvalue()


def test_relative_run_root_is_below_the_current_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, err = run([*TINY, "--run-root", "my_runs"])
    assert code == 0, err
    (run_dir,) = (tmp_path / "my_runs").iterdir()
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["timesteps_done"] == 64
    assert not (run_dir / "evaluations.npz").exists()  # --eval-freq 0: no evaluation
    assert not (run_dir / "checkpoints").exists()


@pytest.mark.slow
def test_save_as_and_save_dir_write_an_agent_that_loads(tmp_path: Path) -> None:
    kwargs = {"randomize": True, "params": {"static_friction": 0.008}, "randomization": {"friction": [0.5, 2.0]}}
    argv = ["--seed", "3", "--timesteps", "128", "--eval-freq", "64", "--eval-episodes", "1", "--checkpoint-freq", "0",
            "--hyperparams", '{"learning_starts": 32, "batch_size": 16}', "--env-kwargs", json.dumps(kwargs), "--keep", "best",
            "--run-root", str(tmp_path / "runs"), "--save-as", "mine", "--save-dir", str(tmp_path / "agents"),
            "--no-progress"]  # fmt: skip
    code, err = run(argv)
    assert code == 0, err
    agent = load_pretrained("mine", directory=tmp_path / "agents")
    assert agent.meta["seed"] == 3 and agent.meta["env_kwargs"] == kwargs
    assert agent.meta["checkpoint"]["timesteps"] in (64, 128)  # --keep best: the EvalCallback's best model
    assert "--seed 3" in agent.meta["command"] and "--save-as mine" in agent.meta["command"]
    env = agent.make_env()
    assert env.unwrapped.params.static_friction == 0.008
    obs, _ = env.reset(seed=0)
    assert agent.predict(obs)[0].shape == (1,)
    # --keep best-acc: the evaluation with the lowest RMS acceleration error relative to the base's, same episodes
    code, err = run([*argv[:-5], "--keep", "best-acc", "--save-as", "acc", "--save-dir", str(tmp_path / "agents"),
                     "--no-progress"])  # fmt: skip
    assert code == 0, err
    meta = load_pretrained("acc", directory=tmp_path / "agents").meta
    ratios = meta["learning_curve"]["acc_error_ratio"]
    assert len(ratios) == len(meta["learning_curve"]["timesteps"]) == 2 and all(r > 0 for r in ratios)
    best = min(zip(meta["learning_curve"]["rest_jolts"], ratios, meta["learning_curve"]["timesteps"], strict=True))
    assert (meta["checkpoint"]["rest_jolts"], meta["checkpoint"]["acc_error_ratio"], meta["checkpoint"]["timesteps"]) == best
    # outside the shipped folder the same name may be written again
    code, err = run([*argv[:-5], "--eval-freq", "0", "--keep", "final", "--save-as", "mine", "--save-dir",
                     str(tmp_path / "agents"), "--no-progress"])  # fmt: skip
    assert code == 0, err
    assert "checkpoint" not in load_pretrained("mine", directory=tmp_path / "agents").meta


def test_the_command_line_reproduces_the_run() -> None:
    args = parse_args(["--seed", "4", "--env-kwargs", '{"randomize": true}', "--eval-freq", "0"])
    from agents.train import command_line

    words = shlex.split(command_line(args))
    assert words[:3] == ["python", "-m", "agents.train"]
    assert parse_args(words[3:]) == args


def test_every_flag_has_help_with_its_default(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        parse_args(["--help"])
    text = capsys.readouterr().out
    entries = re.split(r"\n  (?=-)", text.split("options:")[1])[1:]
    assert len(entries) >= 15
    for entry in entries:
        if entry.startswith("-h"):
            continue
        assert "default" in entry, entry


def test_default_run_trains_the_recommended_configuration() -> None:
    from agents.config import DEFAULT_ENV_KWARGS, RESIDUAL_ENV_ID, load_hyperparams
    from agents.train import check_args, env_kwargs_of

    args = parse_args([])
    assert args.env == RESIDUAL_ENV_ID and env_kwargs_of(args) == DEFAULT_ENV_KWARGS
    assert check_args(args) == load_hyperparams(args.algo, RESIDUAL_ENV_ID)
    assert np.isfinite(float(load_hyperparams("sac", RESIDUAL_ENV_ID)["n_timesteps"]))
    assert PRETRAINED_DIR.is_dir()


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_an_sbx_agent_ships_weights_only_and_loads_with_torch_alone(algo: str, tmp_path: Path) -> None:
    """--lib sbx: the flax actor copied into the SB3 actor; the shipped agent acts as the SBX model."""
    sbx = pytest.importorskip("sbx")
    argv = ["--lib", "sbx", "--algo", algo, "--timesteps", "200", "--eval-freq", "0", "--checkpoint-freq", "0",
            "--keep", "final", "--hyperparams", '{"learning_starts": 50, "batch_size": 16}', "--run-root",
            str(tmp_path / "runs"), "--save-as", "jax", "--save-dir", str(tmp_path), "--no-progress"]  # fmt: skip
    code, err = run(argv)
    assert code == 0, err
    (run_dir,) = (tmp_path / "runs").iterdir()
    model = getattr(sbx, algo.upper()).load(run_dir / "model.zip")
    agent = load_pretrained("jax", directory=tmp_path)
    assert agent.meta["lib"] == "sbx" and "--lib sbx" in agent.meta["command"]
    weights = __import__("torch").load(tmp_path / "jax.pt", weights_only=True)
    assert all(k.startswith("actor.") for k in weights)
    env = agent.make_env()
    obs, _ = env.reset(seed=1)
    rows = [obs]
    for _ in range(40):
        obs, *_ = env.step(agent.predict(obs)[0])
        rows.append(obs)
    batch = np.array(rows)
    np.testing.assert_allclose(agent.predict(batch)[0], model.predict(batch, deterministic=True)[0], atol=1e-6)


def test_sbx_missing_is_one_clear_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "sbx", None)  # as if not installed
    code, err = run(["--lib", "sbx", *TINY, "--run-root", str(tmp_path / "runs")])
    assert code == USAGE_ERROR and "pip install -e" in err and ".[jax]" in err
    assert not (tmp_path / "runs").exists()


def test_terminal_penalty_cap_bounds_the_terminated_reward_only() -> None:
    """Full-scale random torques slacken the cable within a few dozen steps: the env charges the steps left of the
    episode, the training wrapper no more than the cap; other steps are untouched."""
    from stable_baselines3.common.env_util import make_vec_env

    from agents.vec_env import CapTerminalPenalty

    rewards = {}
    for capped in (False, True):
        venv = make_vec_env("gc_env/GravityCompensation-v0", n_envs=1, seed=0)
        venv = CapTerminalPenalty(venv, 50.0) if capped else venv
        venv.reset()
        rng = np.random.default_rng(0)
        out = []
        for _ in range(300):
            _, r, done, _ = venv.step(rng.uniform(-1, 1, size=(1, 1)).astype(np.float32))
            out.append((float(r[0]), bool(done[0])))
            if done[0]:
                break
        rewards[capped] = out
    assert rewards[False][-1][1] and rewards[False][-1][0] < -50  # terminated, charged the steps left
    assert rewards[True][-1][0] == -50.0
    assert [r for r, _ in rewards[True][:-1]] == [r for r, _ in rewards[False][:-1]]
    with pytest.raises(ValueError, match="must be positive"):
        CapTerminalPenalty(make_vec_env("gc_env/GravityCompensation-v0", n_envs=1), 0.0)


def test_train_bench_times_to_the_first_winning_check(monkeypatch: pytest.MonkeyPatch) -> None:
    """The race callback: scoring off the clock, the run stops at the first check that beats the paper (a fake
    score here: the validation rollouts are the bench's job, not a test's)."""
    from types import SimpleNamespace

    import agents.scoring
    from experiments import train_bench

    calls = []

    def fake_score(agent, suite="validation", name=None, **_):
        calls.append(suite)
        stat = SimpleNamespace(mean=-0.1, lo=-0.2, hi=0.1 if len(calls) < 2 else -0.05)
        return SimpleNamespace(beats_paper=len(calls) >= 2, acc_vs_paper=stat, friction_vs_paper=stat, jolts=0)

    monkeypatch.setattr(agents.scoring, "score", fake_score)
    monkeypatch.setitem(train_bench.CONFIGS, "tiny", {"label": "tiny", "argv": ["--eval-freq", "0"]})
    result = train_bench.race("tiny", seed=0, check_freq=32, max_steps=200)
    assert calls == ["validation", "validation"]
    assert result.beaten and result.steps == 64 and [c["steps"] for c in result.checks] == [32, 64]
    assert 0 <= result.checks[0]["train_s"] <= result.checks[1]["train_s"] == result.train_s  # rounded to 0.1 s
    assert "| tiny | 0 | yes |" in train_bench.report([result])


@pytest.mark.parametrize("name", available())
def test_every_shipped_agents_command_parses_to_its_metadata(name: str) -> None:
    """The recorded command reproduces the run under today's defaults: everything that was a default then is
    spelled out (the hyperparameter file, the env kwargs, which model was kept)."""
    from agents.train import env_kwargs_of

    meta = json.loads((PRETRAINED_DIR / f"{name}.json").read_text())
    words = shlex.split(meta["command"])
    assert words[:3] == ["python", "-m", "agents.train"]
    args = parse_args(words[3:])
    assert (args.algo, args.seed, args.save_as, args.env) == (meta["algo"], meta["seed"], name, meta["env_id"])
    assert env_kwargs_of(args) == meta["env_kwargs"]
    from agents.train import kept_model

    chosen = meta.get("checkpoint", {})
    assert kept_model(args) == ("final" if not chosen else "best-acc" if "acc_error_ratio" in chosen else "best")
    assert args.lib == meta.get("lib", "sb3")


def test_seeds_report_counts_a_failed_run_as_not_beating_the_paper() -> None:
    from experiments.train_bench import seeds_report

    good = {"seed": 0, "wall_s": 100.0, "cpu_s": 90.0, "load_start": 1.0, "load_end": 1.2, "steps": 16000,
            "kept": 14000, "acc_vs_paper": [-0.12, -0.2, -0.05, 28], "friction_vs_paper": [-0.015, -0.02, -0.01, 10],
            "jolts": 0, "jolt_cases": 15, "beats_paper": True}  # fmt: skip
    failed = {"seed": 1, "wall_s": 5.0, "cpu_s": 4.0, "load_start": 1.0, "load_end": 1.0, "beats_paper": False,
              "error": ["python -m agents.train: error: ..."]}  # fmt: skip
    text = seeds_report([good, failed])
    assert "| 0 | 100 | 90 | 1.0 / 1.2 | 16000 (14000) | -12.0% [-20.0, -5.0] (n=28) |" in text
    assert "| 1 | 5 | 4 |" in text and "failed" in text
    assert "1 of 2 seeds beat the paper's controller on the validation suite." in text


def test_time_limit_stops_learning_and_the_metadata_says_where(tmp_path: Path) -> None:
    """A wall-time cap ends learning early (the step budget would take seconds of updates); the run records the step
    it stopped at, and without the cap it runs its steps."""
    base = ["--timesteps", "4000", "--eval-freq", "0", "--keep", "final", "--checkpoint-freq", "0", "--no-progress"]
    code, err = run([*base, "--time-limit", "0.5", "--run-root", str(tmp_path / "capped")])
    assert code == 0, err
    meta = json.loads(next((tmp_path / "capped").glob("*/meta.json")).read_text())
    assert meta["time_limit_s"] == 0.5 and meta["stopped_by_time_limit_at"] == meta["timesteps_done"] < 4000
    assert "--time-limit 0.5" in meta["command"]
    code, err = run([*base, "--timesteps", "64", "--time-limit", "0", "--run-root", str(tmp_path / "free")])
    meta = json.loads(next((tmp_path / "free").glob("*/meta.json")).read_text())
    assert code == 0 and meta["time_limit_s"] == 0.0 and meta["stopped_by_time_limit_at"] is None
    assert meta["timesteps_done"] == 64


@pytest.mark.parametrize(("calls", "forced"), [(1500, True), (999, True), (500, False), (3998, True)])
def test_time_limit_evaluates_the_model_it_stops_with_unless_just_evaluated(calls: int, forced: bool) -> None:
    """At the cut, the evaluation (after the cap in the callback list) scores the model in the same step, unless its
    last periodic evaluation is under half a period old."""
    import time
    from types import SimpleNamespace

    from agents.callbacks import TimeLimit

    ev = SimpleNamespace(eval_freq=2000, n_calls=calls)
    limit = TimeLimit(1.0, ev, start=time.perf_counter() - 5.0)
    limit.init_callback(SimpleNamespace(num_timesteps=4 * calls, get_env=lambda: None))
    assert limit.on_step() is False and limit.stopped_at == 4 * calls
    assert ev.eval_freq == (calls + 1 if forced else 2000)
    assert ((ev.n_calls + 1) % ev.eval_freq == 0) == forced  # the next call evaluates


def test_the_default_budget_is_env_steps_not_wall_time() -> None:
    """Issue 28: with no flags a run is a fixed number of env steps (the same seed, the same agent, on any
    machine's speed), its last evaluation at its end; a wall-time cap is opt-in."""
    from agents.config import DEFAULT_TRAINING, RESIDUAL_ENV_ID, load_hyperparams

    hyper = load_hyperparams("sac", RESIDUAL_ENV_ID)
    assert "time_limit" not in hyper
    assert hyper["n_timesteps"] % DEFAULT_TRAINING["eval_freq"] == 0
    assert parse_args([]).time_limit is None


def test_a_run_that_stops_at_its_cap_says_so_at_the_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["--timesteps", "4000", "--eval-freq", "0", "--keep", "final", "--checkpoint-freq", "0", "--no-progress"]
    code, err = run([*base, "--time-limit", "0.5", "--run-root", str(tmp_path)])
    assert code == 0, err
    meta = json.loads(next(tmp_path.glob("*/meta.json")).read_text())
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("note: stopped at the wall-time cap (--time-limit 0.5 s)")
    assert f"after {meta['timesteps_done']} of 4000 env steps" in last
    run(["--timesteps", "64", "--eval-freq", "0", "--keep", "final", "--checkpoint-freq", "0", "--no-progress",
         "--run-root", str(tmp_path / "free")])  # fmt: skip
    assert "note:" not in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.parametrize("keep", ["best-acc", "best"])
def test_a_budget_shorter_than_one_evaluation_period_evaluates_at_the_end(
    keep: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--timesteps 1500`` under the default --eval-freq: no periodic evaluation runs, so the final model is
    evaluated once at the end (and the console says so), and --keep has a model to keep."""
    env = [] if keep == "best-acc" else ["--env", "gc_env/GravityCompensation-v0"]
    argv = ["--timesteps", "1500", "--keep", keep, "--save-as", "short", "--save-dir", str(tmp_path / "agents"),
            "--run-root", str(tmp_path / "runs"), "--no-progress", *env]  # fmt: skip
    code, err = run(argv)
    assert code == 0, err
    meta = json.loads(next((tmp_path / "runs").glob("*/meta.json")).read_text())
    assert meta["evaluated_at_end"] is True and meta["learning_curve"]["timesteps"] == [1500]
    assert meta["checkpoint"]["timesteps"] == 1500
    assert "note: no evaluation ran within the 1500 env steps" in capsys.readouterr().out
    load_pretrained("short", tmp_path / "agents")


@pytest.mark.parametrize("env", ["gc_env/GravityCompensation-v0", "gc_env/ResidualGravityCompensation-v0"])
def test_training_with_evaluations_warns_of_nothing(env: str, tmp_path: Path) -> None:
    """SB3's "Training and eval env are not of the same type" (the smoke study printed it for every trial): the
    eval env batches its episodes by design, so the run silences it; nothing else warns."""
    import warnings

    argv = ["--timesteps", "64", "--eval-freq", "32", "--eval-episodes", "1", "--keep", "final", "--checkpoint-freq", "0",
            "--no-progress", "--env", env, "--run-root", str(tmp_path)]  # fmt: skip
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code, err = run(argv)
    assert code == 0, err
    assert [str(w.message) for w in caught if "same type" in str(w.message)] == []


def test_a_run_that_fails_leaves_nothing_behind(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A failure after the run directory is made (here: while saving the agent) removes the directory."""
    import agents.pretrained

    def broken(*args: object, **kwargs: object) -> None:
        raise OSError("disk full (on purpose)")

    monkeypatch.setattr(agents.pretrained, "save_pretrained", broken)
    code, err = run([*TINY, "--save-as", "x", "--save-dir", str(tmp_path / "agents"), "--run-root", str(tmp_path / "runs")])
    assert code == USAGE_ERROR and "disk full (on purpose)" in err
    assert list((tmp_path / "runs").iterdir()) == [] and not (tmp_path / "agents").exists()
