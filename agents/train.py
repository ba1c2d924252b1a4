"""Train a Stable-Baselines3 agent on the residual (or the plain) gravity compensation env.

    python -m agents.train                                                   # the recommended configuration
    python -m agents.train --seed 3 --save-as my_agent --save-dir my_agents  # ... and keep it, in the shipped format
    python -m agents.train --algo ppo --seed 1 --env gc_env/GravityCompensation-v0 --env-kwargs '{"randomize": true}'
    python -m agents.train --env-kwargs '{"params": {"static_friction": 0.008}, "randomization": {"friction": [0.5, 2]}}'

With no configuration flags it trains the recommended configuration (``agents.config.DEFAULT_ENV_KWARGS``, the
residual env's entry of ``agents/hyperparams/<algo>.yml``, ``agents.config.DEFAULT_TRAINING``).  Every run writes
``runs/<env>_<algo>_s<seed>_<time>/`` (below the current directory, or ``--run-root``) with the resolved config
(``config.yaml``), the seed, the git commit and the wall time (``meta.json``), TensorBoard logs, EvalCallback results
on held-out seeds (``evaluations.npz``), checkpoints and the final model (``model.zip``).  Everything is checked before
the run directory is made: a rejected start leaves nothing behind.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
import types
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import (
    ALGOS,
    BASE_ENV_ID,
    DEFAULT_ENV_KWARGS,
    DEFAULT_TRAINING,
    EVAL_SEED,
    HYPERPARAMS_DIR,
    KEEP,
    RESIDUAL_ENV_ID,
    REST_SEED,
    default_env_kwargs,
    load_hyperparams,
    parse_policy_kwargs,
    parse_schedule,
)
from agents.libs import LIBS
from agents.pretrained import PRETRAINED_DIR, check_agent_name
from gc_env.protocol.cases import REST_STEPS

__all__ = ["Args", "check_args", "main", "stop_notes", "train"]

ROOT = Path(__file__).resolve().parent.parent
#: hyperparameter-file keys that configure the run, not the model
RUN_KEYS = ("n_timesteps", "n_envs", "terminal_penalty_cap", "time_limit")


@dataclass
class Args:
    algo: str = "sac"
    """one of sac, td3, ppo (Stable-Baselines3), tqc, crossq (sb3-contrib); with --lib sbx: sac, td3"""
    lib: str = "sb3"
    """sb3 (Stable-Baselines3, torch) or sbx (SBX, JAX: the extra pip install -e ".[jax]"; sac and td3)"""
    seed: int = 0
    """seed of the agent and of the training envs (env i uses seed + i); >= 0"""
    timesteps: int | None = None
    """total environment steps (default: n_timesteps of the hyperparameter file)"""
    time_limit: float | None = None
    """opt-in: stop learning once the run (imports, envs and learning) has taken this many seconds of wall time,
    evaluate the model it stops with and keep the best evaluation.  The steps reached then depend on the machine's
    speed, so the same seed gives another agent elsewhere (default: time_limit of the hyperparameter file, which
    the shipped files do not set: the run is its fixed number of env steps); 0: no limit"""
    env: str = RESIDUAL_ENV_ID
    """env id: the residual env, or gc_env/GravityCompensation-v0 to train from scratch"""
    env_kwargs: dict[str, Any] | None = None
    """env keyword arguments, JSON values (None: agents.config.default_env_kwargs(env))"""
    conf_file: str | None = None
    """YAML file of hyperparameters, or the name of one in agents/hyperparams (default: <algo>.yml there)"""
    hyperparams: dict[str, Any] = field(default_factory=dict)
    """overrides of the hyperparameter file's entry (as rl-zoo3's --hyperparams)"""
    eval_freq: int = DEFAULT_TRAINING["eval_freq"]
    """env steps between evaluations on held-out seeds; 0 or negative: no evaluation"""
    eval_episodes: int = DEFAULT_TRAINING["eval_episodes"]
    """episodes per evaluation (seeds EVAL_SEED + k, the same every time)"""
    stop_after: int = DEFAULT_TRAINING["stop_after"]
    """stop when this many evaluations in a row did not improve on the best (0: never)"""
    keep: str | None = None
    """the model saved with --save-as: 'best-acc' (agents.callbacks.AccuracyEval's best), 'best' (the EvalCallback's
    best return) or 'final'; None: DEFAULT_TRAINING's 'best-acc' on the residual env, 'best' on the plain env"""
    checkpoint_freq: int = 20_000
    """env steps between checkpoints; 0 or negative: none"""
    run_root: str = "runs"
    """where run directories are made (relative: to the current directory)"""
    save_as: str | None = None
    """also write the agent in the shipped format (weights + metadata) as <save_dir>/<save_as>.{pt,json}"""
    save_dir: str = str(PRETRAINED_DIR)
    """folder of --save-as (default: the shipped agents, where an existing name needs --force)"""
    force: bool = False
    """let --save-as replace an agent of that name in the shipped folder"""
    progress: bool = True
    """show a progress bar"""
    threads: int = 1
    """torch threads (1 is fastest for these small MLPs on 2 cores)"""


def _versions(*modules: str) -> dict[str, str]:
    """The versions of the installed ``modules`` (those not installed left out)."""
    import importlib

    out = {}
    for name in modules:
        try:
            out[name] = str(importlib.import_module(name).__version__)
        except ImportError:
            continue
    return out


def _git_commit() -> str:
    """HEAD, with ``+dirty`` when tracked files differ from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain", "-uno"], cwd=ROOT, capture_output=True, text=True, timeout=5)
        return (head.stdout.strip() or "unknown") + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def command_line(args: Args) -> str:
    """The command that reproduces a run (flags that differ from the defaults)."""
    d = Args()
    parts = ["python -m agents.train", f"--algo {args.algo}", f"--seed {args.seed}"]
    if args.lib != d.lib:
        parts.append(f"--lib {args.lib}")
    if args.env != d.env:
        parts.append(f"--env {args.env}")
    if args.timesteps is not None:
        parts.append(f"--timesteps {args.timesteps}")
    if args.time_limit is not None:
        parts.append(f"--time-limit {args.time_limit:g}")
    if args.env_kwargs is not None:
        parts.append(f"--env-kwargs '{json.dumps(args.env_kwargs)}'")
    if args.conf_file is not None:
        parts.append(f"--conf-file {args.conf_file}")
    if args.hyperparams:
        parts.append(f"--hyperparams '{json.dumps(args.hyperparams)}'")
    for name, flag in (("eval_freq", "--eval-freq"), ("eval_episodes", "--eval-episodes"), ("stop_after", "--stop-after"),
                       ("keep", "--keep")):  # fmt: skip
        if getattr(args, name) != getattr(d, name):
            parts.append(f"{flag} {getattr(args, name)}")
    if args.save_as:
        parts.append(f"--save-as {args.save_as}")
        if Path(args.save_dir).resolve() != Path(d.save_dir).resolve():  # where the agent went: part of the command
            parts.append(f"--save-dir {args.save_dir}")
    return " ".join(parts)


def build_model(algo: str, env: Any, hyper: dict[str, Any], seed: int, tensorboard_log: str | None, lib: str = "sb3") -> Any:
    """An SB3 (or SBX) model from zoo-style hyperparameters."""
    from stable_baselines3.common.noise import NormalActionNoise

    from .libs import SBX_UNSUPPORTED, model_class
    from .techniques import apply_techniques, pop_techniques

    hp = dict(hyper)
    for key in RUN_KEYS:
        hp.pop(key, None)
    techniques = pop_techniques(hp, algo)
    if lib == "sbx" and any(techniques[k] for k in ("zero_start", "caps_temporal", "caps_spatial")):
        raise ValueError("zero_start and the CAPS terms (agents.techniques) need --lib sb3")
    if lib == "sbx":
        for key in SBX_UNSUPPORTED:
            hp.pop(key, None)
    policy = hp.pop("policy", "MlpPolicy")
    hp["policy_kwargs"] = parse_policy_kwargs(hp.get("policy_kwargs"))
    for key in ("learning_rate", "clip_range"):  # the zoo's "lin_<value>" schedules
        if key in hp:
            hp[key] = parse_schedule(hp[key], key)
    if lib == "sbx":  # torch's optimiser options (fused Adam) mean nothing to optax
        hp["policy_kwargs"].pop("optimizer_kwargs", None)
    noise_type = hp.pop("noise_type", None)
    noise_std = hp.pop("noise_std", 0.1)
    if noise_type == "normal":
        n = env.action_space.shape[0]
        hp["action_noise"] = NormalActionNoise(np.zeros(n), noise_std * np.ones(n))
    elif noise_type is not None:
        raise ValueError(f"noise_type={noise_type!r} is not supported (only 'normal')")
    cls = model_class(lib, algo)
    try:
        model = cls(policy, env, seed=seed, verbose=0, tensorboard_log=tensorboard_log, **hp)
    except TypeError as err:  # an unknown hyperparameter
        raise ValueError(f"hyperparameters of {algo}: {err}") from None
    return apply_techniques(model, techniques)


def new_run_dir(root: Path, name: str) -> Path:
    """A fresh directory ``root/name`` (``name-2``, ``name-3``, ... if taken: two runs started in the same second
    must not write into one directory)."""
    root.mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        path = root / (name if k == 1 else f"{name}-{k}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise RuntimeError(f"no free run directory {name}-k below {root}")


def check_env_kwargs(env_id: str, env_kwargs: Any) -> None:
    """Build the env once: an unknown key, a wrong type or a bad value is a ``ValueError`` naming it."""
    import gymnasium as gym

    import gc_env  # noqa: F401  (registers the envs)

    if not isinstance(env_kwargs, dict):
        raise ValueError(f"--env-kwargs must be a JSON object, got {env_kwargs!r}")
    try:
        env = gym.make(env_id, **env_kwargs)
    except TypeError as err:  # an unknown keyword, or a value of a type the env's checks did not expect
        raise ValueError(f"--env-kwargs for {env_id}: {err}") from None
    except ValueError as err:
        raise ValueError(f"--env-kwargs for {env_id}: {err}") from None
    env.close()


def check_args(args: Args) -> dict[str, Any]:
    """Validate everything a run needs before it starts; returns the resolved hyperparameters."""
    if args.algo not in ALGOS:
        raise ValueError(f"--algo {args.algo!r} is not one of {list(ALGOS)}")
    if args.env not in (RESIDUAL_ENV_ID, BASE_ENV_ID):
        raise ValueError(f"--env {args.env!r} must be {RESIDUAL_ENV_ID} or {BASE_ENV_ID}")
    if isinstance(args.seed, bool) or not isinstance(args.seed, int) or args.seed < 0:
        raise ValueError(f"--seed {args.seed!r} must be a non-negative integer")
    if args.timesteps is not None and args.timesteps < 1:
        raise ValueError(f"--timesteps {args.timesteps} must be positive")
    if args.time_limit is not None and not (isinstance(args.time_limit, (int, float)) and args.time_limit >= 0):
        raise ValueError(f"--time-limit {args.time_limit!r} must be seconds >= 0 (0: no limit)")
    if args.eval_freq > 0 and args.eval_episodes < 1:
        raise ValueError(f"--eval-episodes {args.eval_episodes} must be positive (or --eval-freq 0: no evaluation)")
    if args.stop_after < 0:
        raise ValueError(f"--stop-after {args.stop_after} must be 0 (never) or positive")
    keep = kept_model(args)
    if keep not in KEEP:
        raise ValueError(f"--keep {keep!r} must be one of {list(KEEP)}")
    if keep != "final" and args.eval_freq <= 0 and args.save_as:
        raise ValueError(f"--keep {keep} needs evaluations: give --eval-freq > 0 or --keep final")
    if keep == "best-acc" and args.env != RESIDUAL_ENV_ID:
        raise ValueError(f"--keep best-acc scores against the residual env's base controller: use --env {RESIDUAL_ENV_ID}")
    if args.threads < 1:
        raise ValueError(f"--threads {args.threads} must be positive")
    if not isinstance(args.hyperparams, dict):
        raise ValueError(f"--hyperparams must be a JSON object, got {args.hyperparams!r}")
    if args.save_as is not None:
        check_agent_name(args.save_as, Path(args.save_dir), force=args.force)
    from .libs import model_class

    model_class(args.lib, args.algo)  # the library is installed and has the algorithm
    hyper = load_hyperparams(args.algo, args.env, conf_path(args.conf_file))
    unknown = sorted(set(args.hyperparams) - _hyperparam_keys(args.lib, args.algo))
    if unknown:
        raise ValueError(f"--hyperparams: unknown key(s) {unknown} for {args.algo}")
    hyper.update(args.hyperparams)
    from .techniques import pop_techniques

    pop_techniques(dict(hyper), args.algo)  # the training options' values (agents.techniques), before any run
    check_env_kwargs(args.env, env_kwargs_of(args))
    return hyper


def kept_model(args: Args) -> str:
    """Which model ``--save-as`` writes: ``args.keep``, or by default ``best-acc`` on the residual env (it scores
    against the base controller) and ``best`` on the plain env."""
    if args.keep is not None:
        return args.keep
    return DEFAULT_TRAINING["keep"] if args.env == RESIDUAL_ENV_ID else "best"


def conf_path(conf_file: str | None) -> Path | None:
    """``--conf-file``: a path, or a bare name (``sac_v1``) of a file in ``agents/hyperparams``."""
    if conf_file is None:
        return None
    path = Path(conf_file)
    if not path.suffix and path.parent == Path("."):
        path = HYPERPARAMS_DIR / f"{conf_file}.yml"
    return path


def env_kwargs_of(args: Args) -> dict[str, Any]:
    """The env keyword arguments of a run: ``--env-kwargs`` or the env's default."""
    return default_env_kwargs(args.env) if args.env_kwargs is None else args.env_kwargs


def _hyperparam_keys(lib: str, algo: str) -> set[str]:
    """The keys a hyperparameter entry of ``algo`` may hold: the model's constructor arguments and the zoo's."""
    import inspect

    from .libs import model_class

    cls = model_class(lib, algo)
    own = set(inspect.signature(cls.__init__).parameters) - {"self", "env", "seed", "verbose", "tensorboard_log"}
    from .techniques import TECHNIQUE_KEYS

    return own | set(RUN_KEYS) | set(TECHNIQUE_KEYS) | {"policy", "noise_type", "noise_std"}


@contextmanager
def _removed_on_failure(run_dir: Path) -> Iterator[None]:
    """Remove ``run_dir`` when the block raises: a run that fails leaves no half-written folder.  (Ctrl-C is not a
    failure: an interrupted run keeps its checkpoints.)"""
    try:
        yield
    except Exception:
        shutil.rmtree(run_dir, ignore_errors=True)
        raise


def stop_notes(meta: dict[str, Any]) -> list[str]:
    """What a run's console says at its end about how it ended, from its ``meta.json``: a cap it stopped at, with
    the env steps it reached, and an evaluation made only at the end."""
    notes = []
    done, planned = meta.get("timesteps_done"), meta.get("timesteps")
    if meta.get("stopped_by_time_limit_at") is not None:
        notes.append(
            f"stopped at the wall-time cap (--time-limit {meta['time_limit_s']:g} s) after {done} of {planned} env steps: "
            "on a machine of another speed the same seed stops elsewhere and gives another agent"
        )
    elif done is not None and planned is not None and done < planned:
        notes.append(f"stopped early (--stop-after: no new best evaluation) after {done} of {planned} env steps")
    if meta.get("evaluated_at_end"):
        notes.append(
            f"no evaluation ran within the {done} env steps (--eval-freq {meta.get('eval_freq')}): the final model was "
            "evaluated once at the end, and that evaluation chose the model kept"
        )
    return notes


def train(args: Args, callbacks: list[Any] | None = None) -> Path:
    """Run one training; returns the run directory.  Raises ``ValueError`` for bad arguments before it makes any.
    ``callbacks``: more SB3 callbacks (``experiments.train_bench`` times the run with one)."""
    import gymnasium as gym
    import torch
    import yaml  # [rl]: imported where used, so a missing extra is one line, not a failed import
    from stable_baselines3.common.callbacks import (
        CallbackList,
        CheckpointCallback,
        EvalCallback,
        StopTrainingOnNoModelImprovement,
    )
    from stable_baselines3.common.env_util import make_vec_env

    from .callbacks import AccuracyEval, TimeLimit, WallClock, evaluate_now
    from .libs import prepare
    from .vec_env import CapTerminalPenalty, EpisodeRecorder, SameEpisodes, make_native_vec_env

    started = time.perf_counter()
    prepare(args.lib, args.threads)
    hyper = check_args(args)
    torch.set_num_threads(args.threads)
    timesteps = int(args.timesteps if args.timesteps is not None else hyper["n_timesteps"])
    time_limit = float(args.time_limit if args.time_limit is not None else hyper.get("time_limit") or 0.0)
    n_envs = int(hyper.get("n_envs", 1))
    env_kwargs = env_kwargs_of(args)
    if n_envs > 1:  # one batched env (agents.vec_env): the same episodes as a DummyVecEnv, a fraction of the cost
        env = make_native_vec_env(args.env, n_envs, seed=args.seed, env_kwargs=env_kwargs)
    else:
        env = make_vec_env(args.env, n_envs=n_envs, seed=args.seed, env_kwargs=env_kwargs)
    if hyper.get("terminal_penalty_cap") is not None:
        env = CapTerminalPenalty(env, float(hyper["terminal_penalty_cap"]))
    model = build_model(args.algo, env, hyper, args.seed, None, lib=args.lib)
    # every check has passed: only now the run directory
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir = new_run_dir(Path(args.run_root), f"{args.env.split('/')[-1]}_{args.algo}_s{args.seed}_{stamp}")
    with _removed_on_failure(run_dir):  # a run that fails leaves nothing behind
        model.tensorboard_log = str(run_dir / "tb")  # read by learn()
        config = {"args": asdict(args), "hyperparams": hyper, "timesteps": timesteps, "n_envs": n_envs}
        (run_dir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
        callbacks = list(callbacks or [])
        eval_env = eval_callback = None
        wall_clock = WallClock()
        if args.eval_freq > 0:
            # the episodes of seeds EVAL_SEED + k, k < eval_episodes, side by side: one batched env, one episode each
            # checkpoints are chosen on the training randomisation without the departures: training on departures
            # asks the residual to hold up there, but a base that fails on some of them (the nominal cable damping
            # under extra delay) leaves no zero-action reference to score a checkpoint against
            eval_kwargs = {k: v for k, v in env_kwargs.items() if k != "departures"}
            eval_env = SameEpisodes(
                EpisodeRecorder(make_native_vec_env(args.env, args.eval_episodes, env_kwargs=eval_kwargs)), EVAL_SEED
            )
            if isinstance(env, CapTerminalPenalty):  # the same reward as training (they differ only on an early end)
                eval_env = CapTerminalPenalty(eval_env, env.cap)
            after_eval: list[Any] = [wall_clock]  # steps and wall time at each evaluation: curves against wall time
            if args.stop_after > 0:
                after_eval.append(StopTrainingOnNoModelImprovement(args.stop_after, min_evals=1))
            evaluation = dict(
                n_eval_episodes=args.eval_episodes,
                eval_freq=max(args.eval_freq // n_envs, 1),
                log_path=str(run_dir),
                best_model_save_path=str(run_dir / "best"),
                deterministic=True,
                verbose=0,
                callback_after_eval=CallbackList(after_eval),
            )
            if args.env == RESIDUAL_ENV_ID:  # also the RMS acceleration error against the base on the same episodes,
                # and rests of the suites' length on randomised rigs of the training distribution (seeds of their own)
                rest_kwargs = dict(eval_kwargs, scenario={"rest": {}}, max_episode_steps=REST_STEPS)
                rest_env = SameEpisodes(
                    EpisodeRecorder(make_native_vec_env(args.env, args.eval_episodes, env_kwargs=rest_kwargs)), REST_SEED
                )
                eval_callback = AccuracyEval(
                    eval_env, accurate_model_save_path=str(run_dir / "best_acc"), rest_env=rest_env, **evaluation
                )
            else:
                eval_callback = EvalCallback(eval_env, **evaluation)
        # the wall-time cap goes before the evaluation, which then scores the model it stops with
        limit = TimeLimit(time_limit, eval_callback, start=started) if time_limit > 0 else None
        callbacks += [c for c in (limit, eval_callback) if c is not None]
        if args.checkpoint_freq > 0:
            callbacks.append(
                CheckpointCallback(max(args.checkpoint_freq // n_envs, 1), str(run_dir / "checkpoints"), name_prefix="model")
            )
        commit = _git_commit()  # the code the run starts from (the tree may change while it trains)
        start, cpu_start = time.perf_counter(), time.process_time()
        validate = torch.distributions.Distribution._validate_args
        torch.distributions.Distribution.set_default_validate_args(False)  # argument checks: 6% of a SAC update
        try:
            with warnings.catch_warnings():
                # SB3's EvalCallback warns when the eval env's class differs from the training env's; ours differ by
                # design (the eval env batches its fixed-seed episodes side by side, agents.vec_env.SameEpisodes,
                # around the same env and kwargs) and neither is normalised, which is what the check protects
                warnings.filterwarnings("ignore", "Training and eval env are not of the same type", UserWarning)
                model.learn(total_timesteps=timesteps, callback=CallbackList(callbacks), progress_bar=args.progress)
        finally:
            torch.distributions.Distribution.set_default_validate_args(validate)
        # a budget shorter than one evaluation period (a quick study's trial, --timesteps 1500): evaluate the final
        # model once, so --keep best / best-acc has an evaluation to keep and the run a learning curve
        evaluated_at_end = eval_callback is not None and not eval_callback.evaluations_timesteps
        if evaluated_at_end:
            evaluate_now(eval_callback)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        model.save(run_dir / "model.zip")
        meta: dict[str, Any] = {
            "env_id": args.env,
            "env_kwargs": env_kwargs,
            "algo": args.algo,
            "lib": args.lib,
            "seed": args.seed,
            "timesteps": timesteps,
            "timesteps_done": int(model.num_timesteps),
            # the wall-time cap on the run (s from its start; 0: none) and the step it stopped at (None: all its steps)
            "time_limit_s": time_limit,
            "stopped_by_time_limit_at": None if limit is None else limit.stopped_at,
            "eval_freq": args.eval_freq,
            # the run was shorter than one evaluation period: its only evaluation is the final model's, made at the end
            "evaluated_at_end": evaluated_at_end,
            "wall_time_s": round(wall, 1),
            # the process's CPU time while learning: on a shared machine, what the wall time would be alone (one thread)
            "cpu_time_s": round(cpu, 1),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "git_commit": commit,
            "command": command_line(args),
            "hyperparams": {k: v for k, v in hyper.items() if isinstance(v, (int, float, str, bool, type(None)))},
            "policy_kwargs": hyper.get("policy_kwargs", "dict()"),
            "use_sde": bool(hyper.get("use_sde", False)) and args.lib == "sb3",  # SBX has no gSDE
            "versions": {
                "python": sys.version.split()[0],
                "stable_baselines3": __import__("stable_baselines3").__version__,
                "torch": torch.__version__,
                "gymnasium": gym.__version__,
                **_versions("numpy", "scipy", "numba", "sb3_contrib"),  # a float's last bit changes an RL run's course
            },
        }
        if args.lib == "sbx":
            import jax
            import sbx

            meta["versions"].update(sbx=sbx.__version__, jax=jax.__version__)
        evaluations = run_dir / "evaluations.npz"
        if evaluations.exists():
            data = np.load(evaluations)
            meta["learning_curve"] = {
                "timesteps": data["timesteps"].tolist(),
                "mean_reward": data["results"].mean(axis=1).round(3).tolist(),
                "wall_time_s": wall_clock.wall_time_s,
            }
            if isinstance(eval_callback, AccuracyEval):  # RMS acceleration error / the base's, same episodes
                meta["learning_curve"]["acc_error_ratio"] = eval_callback.ratios
                meta["learning_curve"]["rest_jolts"] = eval_callback.jolts
        if args.save_as:
            from agents.pretrained import save_pretrained

            kept, keep = model, kept_model(args)
            if keep == "best":
                kept = type(model).load(run_dir / "best" / "best_model.zip", device="cpu")
                curve = meta["learning_curve"]
                k = int(np.argmax(curve["mean_reward"]))
                meta["checkpoint"] = {
                    "which": "best of the EvalCallback (highest mean return on the evaluation seeds)",
                    "timesteps": curve["timesteps"][k],
                    "mean_reward": curve["mean_reward"][k],
                }
            elif keep == "best-acc":
                kept = type(model).load(run_dir / "best_acc" / "best_model.zip", device="cpu")
                curve, k = meta["learning_curve"], eval_callback.best_index
                meta["checkpoint"] = {
                    "which": "the evaluation with the fewest rests it moves (and the base does not), then the lowest RMS "
                    "acceleration error relative to the base controller on the same episodes (agents.callbacks.AccuracyEval)",
                    "timesteps": curve["timesteps"][k],
                    "rest_jolts": curve["rest_jolts"][k],
                    "acc_error_ratio": curve["acc_error_ratio"][k],
                    "mean_reward": curve["mean_reward"][k],
                }
            meta["total_wall_time_s"] = round(time.perf_counter() - started, 1)  # checks, envs, training and saving
            meta["total_cpu_time_s"] = round(time.process_time(), 1)
            save_pretrained(kept, args.save_as, meta, Path(args.save_dir), force=args.force)
        meta["total_wall_time_s"] = round(time.perf_counter() - started, 1)
        meta["total_cpu_time_s"] = round(time.process_time(), 1)  # of the whole process: imports, checks, envs, saving
        (run_dir / "meta.json").write_text(json.dumps(meta, indent=2))
        env.close()
        if eval_env is not None:
            eval_env.close()
    return run_dir


def _json_object(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(f"not valid JSON ({err})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object {{...}}, got {text!r}")
    return value


def parse_args(argv: list[str] | None = None) -> Args:
    d = Args()
    parser = argparse.ArgumentParser(
        prog="python -m agents.train",
        description=__doc__.split("\n")[0],
    )
    parser.add_argument("--algo", choices=ALGOS, default=d.algo, help="RL algorithm (default: %(default)s)")
    parser.add_argument(
        "--lib", choices=LIBS, default=d.lib,
        help="sb3: Stable-Baselines3 (torch); sbx: SBX (JAX, sac and td3; the extra pip install -e '.[jax]') "
        "(default: %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--seed", type=int, default=d.seed, help="seed of the agent and the training envs, >= 0 (default: %(default)s)"
    )
    parser.add_argument("--timesteps", type=int, default=None, help="total env steps (default: n_timesteps of the YAML)")
    parser.add_argument(
        "--time-limit", type=float, default=None, metavar="SECONDS",
        help="opt-in: stop learning once the run has taken this much wall time (imports and envs included), evaluate "
        "the model it stops with and keep the best evaluation; the steps it reaches then depend on the machine's speed; "
        "0: no limit (default: none, unless the YAML sets time_limit: the run is its fixed number of env steps)",
    )  # fmt: skip
    parser.add_argument("--env", default=d.env, choices=(RESIDUAL_ENV_ID, BASE_ENV_ID), help="env id (default: %(default)s)")
    parser.add_argument(
        "--env-kwargs", type=_json_object, default=None, metavar="JSON",
        help=f"env keyword arguments as a JSON object; params, true_params and randomization take mappings of their "
        f"fields (default, for the residual env: {json.dumps(DEFAULT_ENV_KWARGS)}; for the plain env: "
        f"{json.dumps(default_env_kwargs(BASE_ENV_ID))})",
    )  # fmt: skip
    parser.add_argument(
        "--conf-file", default=None, metavar="YAML",
        help="hyperparameter file, or the name of one in agents/hyperparams such as sac_v1 (default: <algo>.yml there)",
    )  # fmt: skip
    parser.add_argument(
        "--hyperparams", type=_json_object, default={}, metavar="JSON",
        help="overrides of agents/hyperparams/<algo>.yml, e.g. '{\"learning_rate\": 0.001}' (default: none)",
    )  # fmt: skip
    parser.add_argument(
        "--eval-freq", type=int, default=d.eval_freq, help="env steps between evaluations; <= 0: none (default: %(default)s)"
    )
    parser.add_argument(
        "--eval-episodes", type=int, default=d.eval_episodes, help="episodes per evaluation (default: %(default)s)"
    )
    parser.add_argument(
        "--stop-after", type=int, default=d.stop_after,
        help="stop after this many evaluations without a new best; 0: never (default: %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--keep", choices=KEEP, default=None,
        help="the model --save-as writes: best-acc (the evaluation that moves the fewest resting payloads the base "
        "holds, then has the lowest RMS acceleration error over the base's), best (the highest mean return) or final "
        "(default: best-acc on the residual env, best on the plain env)",
    )  # fmt: skip
    parser.add_argument(
        "--checkpoint-freq",
        type=int,
        default=d.checkpoint_freq,
        help="env steps between checkpoints; <= 0: none (default: %(default)s)",
    )
    parser.add_argument(
        "--run-root", default=d.run_root, help="folder of the run directories, relative to the current one (default: %(default)s)"
    )
    parser.add_argument(
        "--save-as", default=None, metavar="NAME", help="also write the agent in the shipped format as NAME (default: not)"
    )
    parser.add_argument(
        "--save-dir", default=d.save_dir, metavar="DIR", help="folder of --save-as (default: the shipped agents, %(default)s)"
    )
    parser.add_argument(
        "--force", action="store_true", help="let --save-as replace an existing agent in the shipped folder (default: refuse)"
    )
    parser.add_argument("--threads", type=int, default=d.threads, help="torch threads (default: %(default)s)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (default: show one)")
    ns = parser.parse_args(argv)
    return Args(
        algo=ns.algo,
        lib=ns.lib,
        seed=ns.seed,
        timesteps=ns.timesteps,
        time_limit=ns.time_limit,
        env=ns.env,
        env_kwargs=ns.env_kwargs,
        conf_file=ns.conf_file,
        hyperparams=ns.hyperparams,
        eval_freq=ns.eval_freq,
        eval_episodes=ns.eval_episodes,
        stop_after=ns.stop_after,
        keep=ns.keep,
        checkpoint_freq=ns.checkpoint_freq,
        run_root=ns.run_root,
        save_as=ns.save_as,
        save_dir=ns.save_dir,
        force=ns.force,
        progress=not ns.no_progress,
        threads=ns.threads,
    )


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    run_dir = train(args)
    print(f"run directory: {run_dir}")
    if args.save_as:
        print(f"agent: {Path(args.save_dir) / args.save_as}.{{pt,json}}")
    for note in stop_notes(json.loads((run_dir / "meta.json").read_text())):
        print(f"note: {note}")
    return 0


def fit(seed: int = 0, *, save_as: str = "my_agent", save_dir: str = "my_agents", **fields: Any) -> Any:
    """Train one agent from Python and return it, loaded (:class:`agents.PretrainedAgent`: ``predict``,
    ``make_env``), as ``python -m agents.train --seed SEED --save-as SAVE_AS --save-dir SAVE_DIR`` would::

        import agents
        agent = agents.train(seed=0)                       # the recommended configuration, 28 000 env steps
        agents.scoring.score(agent, suite="validation")

    ``fields``: any other field of :class:`Args` (``algo="td3"``, ``timesteps=2000``, ``progress=False``, ...).  The
    agent is written to ``SAVE_DIR/SAVE_AS.{pt,json}`` (the shipped folder only with ``force=True``); the run
    directory is the agent's ``meta["run_dir"]``."""
    from agents.pretrained import load_pretrained

    unknown = sorted(set(fields) - set(Args.__dataclass_fields__))
    if unknown:
        raise ValueError(f"agents.train got {unknown}: not fields of agents.train.Args ({', '.join(Args.__dataclass_fields__)})")
    args = Args(seed=seed, save_as=save_as, save_dir=str(save_dir), **fields)
    run_dir = train(args)
    agent = load_pretrained(save_as, save_dir)
    agent.meta["run_dir"] = str(run_dir)
    return agent


class _CallableModule(types.ModuleType):
    """This module, callable: ``agents.train(seed=0)`` is :func:`fit` (the module's name is the command's, ``python
    -m agents.train``, and an attribute ``agents.train`` cannot be both a function and the submodule Python binds
    there on import)."""

    def __call__(self, seed: int = 0, **kwargs: Any) -> Any:
        return fit(seed, **kwargs)


sys.modules[__name__].__class__ = _CallableModule


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
