"""Hyperparameter files (rl-baselines3-zoo layout) and the seeds that keep training and evaluation apart."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import yaml

from gc_env.suites import SUITE_SEEDS

__all__ = [
    "ALGOS",
    "BASE_ENV_ID",
    "EVAL_SEED",
    "HYPERPARAMS_DIR",
    "RESIDUAL_ENV_ID",
    "TEST_SEED",
    "TRAIN_ENV_KWARGS",
    "VALIDATION_SEED",
    "load_hyperparams",
    "parse_policy_kwargs",
]

#: sac, td3, ppo from Stable-Baselines3; tqc, crossq from sb3-contrib
ALGOS = ("sac", "td3", "ppo", "tqc", "crossq")
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
RESIDUAL_ENV_ID = "gc_env/ResidualGravityCompensation-v0"
BASE_ENV_ID = "gc_env/GravityCompensation-v0"

#: training draws randomised plants and random robot motion with rests (the env's default scenario)
TRAIN_ENV_KWARGS: dict[str, Any] = {"randomize": True}

#: seeds: training envs use ``seed + i`` (< 1000); the EvalCallback uses EVAL_SEED + ...; the validation suite
#: (every choice) VALIDATION_SEED + ..., the test suite (reports only) TEST_SEED + ... (``gc_env.suites``): disjoint.
EVAL_SEED = 10_000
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
    if not path.exists():
        raise FileNotFoundError(f"no hyperparameter file {path}")
    with open(path) as fh:
        table = yaml.safe_load(fh)
    if env_id not in table:
        raise ValueError(f"{path} has no entry for {env_id!r}; entries: {sorted(table)}")
    return dict(table[env_id])
