"""Hyperparameter files (rl-baselines3-zoo layout) and the seeds that keep training and evaluation apart."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

from gc_env.constants import BASE_ENV_ID, RESIDUAL_ENV_ID
from gc_env.protocol.suites import SUITE_SEEDS

__all__ = [
    "ALGOS",
    "BASE_ENV_ID",
    "DEFAULT_ENV_KWARGS",
    "DEFAULT_TRAINING",
    "EVAL_SEED",
    "HYPERPARAMS_DIR",
    "KEEP",
    "RESIDUAL_ENV_ID",
    "REST_SEED",
    "TEST_SEED",
    "TRAIN_ENV_KWARGS",
    "VALIDATION_SEED",
    "default_env_kwargs",
    "load_hyperparams",
    "parse_policy_kwargs",
    "parse_schedule",
]

#: sac, td3, ppo from Stable-Baselines3; tqc, crossq from sb3-contrib
ALGOS = ("sac", "td3", "ppo", "tqc", "crossq")
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"

#: training draws randomised plants and random robot motion with rests (the env's default scenario)
TRAIN_ENV_KWARGS: dict[str, Any] = {"randomize": True}

#: the recommended residual env (``python -m agents.train`` with no ``--env-kwargs``): the paper's controller with
#: the cable damping (``baselines.CableDampingController``, whose damping rests at rest) as the base, the rest gate
#: (the residual cannot act on a payload the sensors say is resting and unforced), a 0.03 N m residual through a
#: 5 ms low-pass, the reward's acceleration scale at 0.25 m/s^2 and training motion rich in slow ramps.  Chosen on the
#: validation suite by the `trusted` study (agents/studies/trusted.yml, entry ``damped``: the fewest jolts of its
#: three bases); the former base, with the breakaway kick, moved resting payloads on low-friction rigs.
DEFAULT_ENV_KWARGS: dict[str, Any] = {
    "randomize": True,
    "base": "pi_fuzzy_damped",
    "rest_gate": True,
    "smoothness": 0.1,
    "residual_torque": 0.03,
    "residual_time_constant": 0.005,
    "reward_weights": {"velocity": 0.1, "position": 0.02, "acceleration_scale": 0.25},
    "scenario": {"random": {"weights": [0.3, 0.2, 0.5], "ramp_period": [0.4, 4.0]}},
}

#: which model of a run ``agents.train --keep`` writes: the best evaluation's return, the best-acc evaluation (below)
#: or the final model
KEEP = ("best", "best-acc", "final")

#: the recommended run around the hyperparameter file: evaluations (env steps apart, episodes each: four over the
#: 28 000 steps of sac.yml, the last at its end), early stop after ``stop_after`` evaluations without a new best (0:
#: never; the budget is fixed and short), and which model
#: ``--save-as`` keeps: ``best-acc``, the evaluation that moves the fewest resting payloads the base holds, then has
#: the lowest RMS acceleration error over the base's on the same episodes (``agents.callbacks.AccuracyEval``; its
#: own seeds, EVAL_SEED + k and REST_SEED + k, never a suite's)
DEFAULT_TRAINING: dict[str, Any] = {"eval_freq": 7000, "eval_episodes": 5, "stop_after": 0, "keep": "best-acc"}


def default_env_kwargs(env_id: str) -> dict[str, Any]:
    """The env keyword arguments ``agents.train`` uses without ``--env-kwargs`` (a fresh copy)."""
    import copy

    return copy.deepcopy(DEFAULT_ENV_KWARGS if env_id == RESIDUAL_ENV_ID else TRAIN_ENV_KWARGS)


#: seeds: training envs use ``seed + i`` (< 1000); the EvalCallback uses EVAL_SEED + ...; the validation suite
#: (every choice) VALIDATION_SEED + ..., the test suite (reports only) TEST_SEED + ... (``gc_env.protocol.suites``): disjoint.
EVAL_SEED = 10_000
#: the rests of agents.train's evaluations (rigs drawn like training's, apart from every other seed)
REST_SEED = 20_000
VALIDATION_SEED = SUITE_SEEDS["validation"]
TEST_SEED = SUITE_SEEDS["test"]

_ACTIVATIONS = {"nn.ReLU": "ReLU", "nn.Tanh": "Tanh", "nn.ELU": "ELU", "nn.LeakyReLU": "LeakyReLU"}


def parse_policy_kwargs(text: str | dict | None) -> dict[str, Any]:
    """Parse the zoo's ``"dict(net_arch=[64, 64], activation_fn=nn.ReLU)"`` without ``eval``: literal keyword
    values only, plus the torch activations by name."""
    if text is None:
        return {}
    if isinstance(text, dict):
        return dict(text)
    tree = ast.parse(text.strip(), mode="eval").body
    if not (isinstance(tree, ast.Call) and isinstance(tree.func, ast.Name) and tree.func.id == "dict" and not tree.args):
        raise ValueError(f"policy_kwargs {text!r} must look like dict(key=value, ...)")
    out: dict[str, Any] = {}
    for kw in tree.keywords:
        src = ast.unparse(kw.value)
        if src in _ACTIVATIONS:
            import torch.nn as nn

            out[kw.arg] = getattr(nn, _ACTIVATIONS[src])
        else:
            out[kw.arg] = ast.literal_eval(kw.value)
    return out


def load_hyperparams(algo: str, env_id: str, path: Path | None = None) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``env_id`` from ``agents/hyperparams/<algo>.yml``."""
    if algo not in ALGOS:
        raise ValueError(f"algo={algo!r} is not one of {list(ALGOS)}")
    path = path or HYPERPARAMS_DIR / f"{algo}.yml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in HYPERPARAMS_DIR.glob("*.yml")))
        raise FileNotFoundError(f"no hyperparameter file {path} (in {HYPERPARAMS_DIR}: {known})")
    import yaml  # [rl]: imported where used, so a missing extra is one line, not a failed import

    with open(path) as fh:
        table = yaml.safe_load(fh)
    if env_id not in table:
        raise ValueError(f"{path} has no entry for {env_id!r}; entries: {sorted(table)}")
    return dict(table[env_id])


def parse_schedule(value: Any, key: str = "learning_rate") -> Any:
    """rl-baselines3-zoo's schedules: ``"lin_3e-4"`` decays linearly from 3e-4 at the start to 0 at the end (an SB3
    schedule of the remaining progress, 1 -> 0); a number stays a number."""
    if isinstance(value, str):
        if not value.startswith("lin_"):
            raise ValueError(f"{key}={value!r}: a number or 'lin_<initial value>'")
        try:
            initial = float(value[4:])
        except ValueError:
            raise ValueError(f"{key}={value!r}: a number or 'lin_<initial value>'") from None
        if not initial > 0:
            raise ValueError(f"{key}={value!r}: the initial value must be positive")
        return LinearSchedule(initial)
    return value


class LinearSchedule:
    """``initial * progress_remaining`` (picklable, unlike a lambda: SB3 saves the schedule with the model)."""

    def __init__(self, initial: float) -> None:
        self.initial = float(initial)

    def __call__(self, progress_remaining: float) -> float:
        return self.initial * progress_remaining

    def __repr__(self) -> str:
        return f"lin_{self.initial:g}"
