"""Train a Stable-Baselines3 agent on the residual (or the plain) gravity compensation env.

    python -m agents.train --algo sac --seed 0 --timesteps 60000
    python -m agents.train --algo ppo --seed 1 --env gc_env/GravityCompensation-v0    # from scratch
    python -m agents.train --algo sac --seed 0 --save-as sac_residual                 # also ship it

Every run writes ``runs/<env>_<algo>_s<seed>_<time>/`` with the resolved config (``config.yaml``), the seed, the git
commit and the wall time (``meta.json``), TensorBoard logs, EvalCallback results on held-out seeds
(``evaluations.npz``), checkpoints and the final model (``model.zip``).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.config import (
    ALGOS,
    BASE_ENV_ID,
    EVAL_SEED,
    RESIDUAL_ENV_ID,
    TRAIN_ENV_KWARGS,
    load_hyperparams,
    parse_policy_kwargs,
)

__all__ = ["Args", "main", "train"]

ROOT = Path(__file__).resolve().parent.parent


@dataclass
class Args:
    algo: str = "sac"
    """one of sac, td3, ppo (Stable-Baselines3), tqc, crossq (sb3-contrib)"""
    seed: int = 0
    """seed of the agent and of the training envs (env i uses seed + i)"""
    timesteps: int | None = None
    """total environment steps (default: n_timesteps of the hyperparameter file)"""
    env: str = RESIDUAL_ENV_ID
    """env id: the residual env, or gc_env/GravityCompensation-v0 to train from scratch"""
    env_kwargs: dict[str, Any] = field(default_factory=lambda: dict(TRAIN_ENV_KWARGS))
    """env keyword arguments (randomised plants by default)"""
    eval_freq: int = 5000
    """env steps between evaluations on held-out seeds"""
    eval_episodes: int = 5
    checkpoint_freq: int = 20_000
    run_root: str = "runs"
    """where run directories are made"""
    save_as: str | None = None
    """also write the policy weights + metadata to agents/pretrained/<save_as>.{pt,json}"""
    progress: bool = True
    """show a progress bar"""
    threads: int = 1
    """torch threads (1 is fastest for these small MLPs on 2 cores)"""
    hyperparams: dict[str, Any] = field(default_factory=dict)
    """overrides of agents/hyperparams/<algo>.yml (zoo keys, e.g. {"learning_rate": 1e-3})"""


class SeedCycle:
    """Gymnasium wrapper factory: every reset takes the next seed of a fixed list, so each evaluation of the
    EvalCallback sees the very same held-out episodes and the learning curve is not scenario noise."""

    def __new__(cls, env: Any, seeds: list[int]) -> Any:
        import gymnasium as gym

        class _SeedCycle(gym.Wrapper):
            def __init__(self, env: gym.Env) -> None:
                super().__init__(env)
                self._seeds = list(seeds)
                self._k = 0

            def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
                seed = self._seeds[self._k % len(self._seeds)]
                self._k += 1
                return self.env.reset(seed=seed, options=options)

        return _SeedCycle(env)


def _git_commit() -> str:
    """HEAD, with ``+dirty`` when tracked files differ from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain", "-uno"], cwd=ROOT, capture_output=True, text=True, timeout=5)
        return (head.stdout.strip() or "unknown") + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def command_line(args: Args) -> str:
    """The command that reproduces a run."""
    parts = ["python -m agents.train", f"--algo {args.algo}", f"--seed {args.seed}", f"--env {args.env}"]
    if args.timesteps is not None:
        parts.append(f"--timesteps {args.timesteps}")
    if args.env_kwargs != TRAIN_ENV_KWARGS:
        parts.append(f"--env-kwargs '{json.dumps(args.env_kwargs)}'")
    if args.hyperparams:
        parts.append(f"--hyperparams '{json.dumps(args.hyperparams)}'")
    if args.save_as:
        parts.append(f"--save-as {args.save_as}")
    return " ".join(parts)


def build_model(algo: str, env: Any, hyper: dict[str, Any], seed: int, tensorboard_log: str | None) -> Any:
    """An SB3 model from zoo-style hyperparameters."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.noise import NormalActionNoise

    hp = dict(hyper)
    hp.pop("n_timesteps", None)
    hp.pop("n_envs", None)
    policy = hp.pop("policy", "MlpPolicy")
    hp["policy_kwargs"] = parse_policy_kwargs(hp.get("policy_kwargs"))
    noise_type = hp.pop("noise_type", None)
    noise_std = hp.pop("noise_std", 0.1)
    if noise_type == "normal":
        n = env.action_space.shape[0]
        hp["action_noise"] = NormalActionNoise(np.zeros(n), noise_std * np.ones(n))
    elif noise_type is not None:
        raise ValueError(f"noise_type={noise_type!r} is not supported (only 'normal')")
    if algo in ("tqc", "crossq"):
        import sb3_contrib

        cls = {"tqc": sb3_contrib.TQC, "crossq": sb3_contrib.CrossQ}[algo]
    else:
        cls = {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}[algo]
    return cls(policy, env, seed=seed, verbose=0, tensorboard_log=tensorboard_log, **hp)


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


def train(args: Args) -> Path:
    """Run one training; returns the run directory."""
    import gymnasium as gym
    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.env_util import make_vec_env

    import gc_env  # noqa: F401  (registers the envs)

    from .callbacks import WallClock
    from .vec_env import make_native_vec_env

    if args.algo not in ALGOS:
        raise ValueError(f"--algo {args.algo!r} is not one of {list(ALGOS)}")
    if args.env not in (RESIDUAL_ENV_ID, BASE_ENV_ID):
        raise ValueError(f"--env {args.env!r} must be {RESIDUAL_ENV_ID} or {BASE_ENV_ID}")
    if args.timesteps is not None and args.timesteps < 1:
        raise ValueError(f"--timesteps {args.timesteps} must be positive")
    torch.set_num_threads(args.threads)
    hyper = {**load_hyperparams(args.algo, args.env), **args.hyperparams}
    timesteps = int(args.timesteps if args.timesteps is not None else hyper["n_timesteps"])
    n_envs = int(hyper.get("n_envs", 1))
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir = new_run_dir(ROOT / args.run_root, f"{args.env.split('/')[-1]}_{args.algo}_s{args.seed}_{stamp}")
    if n_envs > 1:  # one batched env (agents.vec_env): the same episodes as a DummyVecEnv, a fraction of the cost
        env = make_native_vec_env(args.env, n_envs, seed=args.seed, env_kwargs=args.env_kwargs)
    else:
        env = make_vec_env(args.env, n_envs=n_envs, seed=args.seed, env_kwargs=args.env_kwargs)
    eval_seeds = [EVAL_SEED + k for k in range(args.eval_episodes)]
    eval_env = make_vec_env(
        args.env, n_envs=1, env_kwargs=args.env_kwargs, wrapper_class=SeedCycle, wrapper_kwargs={"seeds": eval_seeds}
    )
    model = build_model(args.algo, env, hyper, args.seed, str(run_dir / "tb"))
    config = {"args": asdict(args), "hyperparams": hyper, "timesteps": timesteps, "n_envs": n_envs}
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    wall_clock = WallClock()
    callbacks = CallbackList(
        [
            EvalCallback(
                eval_env,
                n_eval_episodes=args.eval_episodes,
                eval_freq=max(args.eval_freq // n_envs, 1),
                log_path=str(run_dir),
                best_model_save_path=str(run_dir / "best"),
                deterministic=True,
                verbose=0,
                callback_after_eval=wall_clock,
            ),
            CheckpointCallback(max(args.checkpoint_freq // n_envs, 1), str(run_dir / "checkpoints"), name_prefix="model"),
        ]
    )
    commit = _git_commit()  # the code the run starts from (the tree may change while it trains)
    start = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=callbacks, progress_bar=args.progress)
    wall = time.perf_counter() - start
    model.save(run_dir / "model.zip")
    meta = {
        "env_id": args.env,
        "env_kwargs": args.env_kwargs,
        "algo": args.algo,
        "seed": args.seed,
        "timesteps": timesteps,
        "wall_time_s": round(wall, 1),
        "machine": f"{platform.machine()}, {__import__('os').cpu_count()} cores",
        "git_commit": commit,
        "command": command_line(args),
        "policy_kwargs": hyper.get("policy_kwargs", "dict()"),
        "use_sde": bool(hyper.get("use_sde", False)),
        "versions": {
            "python": sys.version.split()[0],
            "stable_baselines3": __import__("stable_baselines3").__version__,
            "torch": torch.__version__,
            "gymnasium": gym.__version__,
        },
    }
    evaluations = run_dir / "evaluations.npz"
    if evaluations.exists():
        data = np.load(evaluations)
        meta["learning_curve"] = {
            "timesteps": data["timesteps"].tolist(),
            "mean_reward": data["results"].mean(axis=1).round(3).tolist(),
            "wall_time_s": wall_clock.wall_time_s,
        }
    (run_dir / "meta.json").write_text(json.dumps(meta, indent=2))
    if args.save_as:
        from agents.pretrained import save_pretrained

        save_pretrained(model, args.save_as, meta)
    env.close()
    eval_env.close()
    return run_dir


def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(prog="python -m agents.train", description=__doc__.split("\n")[0])
    defaults = Args()
    parser.add_argument("--algo", choices=ALGOS, default=defaults.algo, help="RL algorithm")
    parser.add_argument("--seed", type=int, default=defaults.seed, help="seed of agent and training envs")
    parser.add_argument("--timesteps", type=int, default=None, help="total env steps (default: from the YAML)")
    parser.add_argument("--env", default=defaults.env, choices=(RESIDUAL_ENV_ID, BASE_ENV_ID), help="env id")
    parser.add_argument("--env-kwargs", type=json.loads, default=None, help="env kwargs as JSON (default randomize)")
    parser.add_argument("--eval-freq", type=int, default=defaults.eval_freq)
    parser.add_argument("--eval-episodes", type=int, default=defaults.eval_episodes)
    parser.add_argument("--run-root", default=defaults.run_root)
    parser.add_argument("--hyperparams", type=json.loads, default=None, help="overrides of the YAML as a JSON object")
    parser.add_argument("--save-as", default=None, help="also ship as agents/pretrained/<name>")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    ns = parser.parse_args(argv)
    if ns.env_kwargs is not None and not isinstance(ns.env_kwargs, dict):
        parser.error("--env-kwargs must be a JSON object")
    if ns.hyperparams is not None and not isinstance(ns.hyperparams, dict):
        parser.error("--hyperparams must be a JSON object")
    return Args(
        algo=ns.algo,
        seed=ns.seed,
        timesteps=ns.timesteps,
        env=ns.env,
        env_kwargs=dict(TRAIN_ENV_KWARGS) if ns.env_kwargs is None else ns.env_kwargs,
        eval_freq=ns.eval_freq,
        eval_episodes=ns.eval_episodes,
        run_root=ns.run_root,
        save_as=ns.save_as,
        progress=not ns.no_progress,
        hyperparams=ns.hyperparams or {},
    )


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    run_dir = train(args)
    print(f"run directory: {run_dir}")
    return 0


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
