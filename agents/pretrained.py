"""Shipped agents: policy weights (``<name>.pt``) and metadata (``<name>.json``) in ``agents/pretrained/``.

Loading is safe by construction: the weights are read with ``torch.load(..., weights_only=True)`` (tensors only, no
pickled code) and the policy network is rebuilt from the metadata by this module's own code.  Stable-Baselines3
``.zip`` files, by contrast, carry cloudpickled objects that run code when loaded: load a ``.zip`` only if you trust
whoever made it (``agents.train`` writes one into each run directory for that purpose; it is not shipped).
"""

from __future__ import annotations

import json
import os
import weakref
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.config import parse_policy_kwargs

__all__ = [
    "PRETRAINED_DIR",
    "PretrainedAgent",
    "available",
    "check_agent_name",
    "existing_agents_dir",
    "load_pretrained",
    "save_pretrained",
]

PRETRAINED_DIR = Path(__file__).parent / "pretrained"


def available(directory: str | os.PathLike[str] = PRETRAINED_DIR) -> tuple[str, ...]:
    """Names of the agents in ``directory`` (a ``.json`` and a ``.pt`` each)."""
    return tuple(sorted(p.stem for p in Path(directory).glob("*.json") if p.with_suffix(".pt").exists()))


def check_agent_name(name: str, directory: Path = PRETRAINED_DIR, force: bool = False) -> None:
    """``name`` must be a plain word; in the shipped folder an existing agent is replaced only with ``force``."""
    if not name or any(c in name for c in "/\\. ") or name.startswith("-"):
        raise ValueError(f"agent name {name!r} must be a plain word (letters, digits, _ and -)")
    shipped = directory.resolve() == PRETRAINED_DIR.resolve()
    if shipped and not force and ((directory / f"{name}.json").exists() or (directory / f"{name}.pt").exists()):
        raise ValueError(
            f"a shipped agent {name!r} exists in {directory}: choose another name, another folder (--save-dir / "
            f"--dir), or replace it with --force"
        )


def save_pretrained(
    model: Any, name: str, meta: dict[str, Any], directory: Path = PRETRAINED_DIR, force: bool = False
) -> Path:
    """Write ``model``'s policy weights and ``meta`` as a shipped agent.  In the shipped folder an existing name is
    refused unless ``force`` (elsewhere it is replaced)."""
    import torch

    from agents.libs import actor_state_dict, is_sbx

    check_agent_name(name, directory, force)
    directory.mkdir(parents=True, exist_ok=True)
    weights = directory / f"{name}.pt"
    if is_sbx(model):  # flax parameters, copied into the SB3 actor's layout: loads with torch alone
        state = actor_state_dict(model, meta["algo"])
        meta = dict(meta, lib="sbx", weights_of="actor")
    else:
        state = {k: v.detach().cpu() for k, v in model.policy.state_dict().items()}
    torch.save(state, weights)
    meta = dict(meta, name=name, weights=weights.name)
    (directory / f"{name}.json").write_text(json.dumps(meta, indent=2) + "\n")
    return weights


@dataclass
class PretrainedAgent:
    """A shipped agent: the SB3 ``predict`` and the env it was trained for.  ``policy`` None: loaded from
    ``directory`` at the first ``predict`` (``load_pretrained(..., lazy=True)``)."""

    name: str
    meta: dict[str, Any]
    policy: Any
    directory: Path | None = None

    @property
    def env_id(self) -> str:
        return self.meta["env_id"]

    def make_env(self, **overrides: Any) -> gym.Env:
        """The exact env the agent was trained for, with keyword overrides (``params=``, ``scenario=``, ...)."""
        import gc_env  # noqa: F401

        kwargs = dict(self.meta.get("env_kwargs", {}))
        kwargs.update(overrides)
        return gym.make(self.env_id, **kwargs)

    def reset(self) -> None:
        """Stateless policy: nothing to reset (kept for the controller interface)."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        if self.policy is None:
            if self.directory is None:
                raise ValueError(f"agent {self.name!r} has no policy and no folder to load it from")
            self.policy = _load_policy(self.name, self.meta, self.directory)
        return batch_invariant_predict(self.policy, observation, state, episode_start, deterministic)


#: a batch is padded to a multiple of this many rows (:func:`batch_invariant_predict`)
BATCH_MULTIPLE = 8


def batch_invariant_predict(
    policy: Any, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
) -> tuple[np.ndarray, Any]:
    """``policy.predict`` whose result for an observation does not depend on how many others share its batch.

    Matrix products round a row differently by how the batch is cut into the kernel's blocks (one row takes torch's
    matrix-vector path, a batch's last few rows a tail kernel): the same agent on the same case would score a hair
    apart alone and in a batch of cases.  Every batch is padded to a multiple of :data:`BATCH_MULTIPLE` rows by
    repeating its last row, so every row goes through the same kernel (measured with MKL on this project's
    machines: rows agree bit for bit in batches of 1 to 3000; tests/test_batched.py checks it on a suite's cases)."""
    torch_policy = _torch_policy(policy)
    if torch_policy is None:  # another kind of policy (SBX's, a classical controller): its own predict as it is
        return policy.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)
    obs = np.asarray(observation)
    single = obs.ndim == 1
    rows = obs.reshape(1, -1) if single else obs
    n = rows.shape[0]
    padded = -(-n // BATCH_MULTIPLE) * BATCH_MULTIPLE
    if n and padded > n:
        rows = np.concatenate([rows, np.repeat(rows[-1:], padded - n, axis=0)])
    action = _predict_torch(torch_policy, rows, deterministic)[:n]
    return (action[0] if single else action), state


#: each torch policy's modules, listed once (the eval-mode check runs at every step)
_MODULES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _torch_policy(policy: Any) -> Any:
    """The Stable-Baselines3 torch policy behind ``policy`` (a policy, or an algorithm holding one), else None
    (e.g. SBX's JAX policies, which keep their own ``predict``)."""
    from stable_baselines3.common.policies import BasePolicy

    inner = getattr(policy, "policy", policy)
    if isinstance(inner, BasePolicy) and not getattr(inner, "_recurrent", False) and not hasattr(inner, "lstm_actor"):
        return inner
    return None


def _predict_torch(policy: Any, rows: np.ndarray, deterministic: bool) -> np.ndarray:
    """Stable-Baselines3's ``BasePolicy.predict`` on a batch, the same operations in the same order, without its
    per-call ``set_training_mode`` walk over every module (a third of an agent's time in the batched main job), and
    for a deterministic action without building the action distribution (:func:`_deterministic_forward`)."""
    import torch as th
    from gymnasium import spaces

    modules = _MODULES.get(policy)
    if modules is None:
        modules = _MODULES[policy] = list(policy.modules())
    if any(m.training for m in modules):  # as predict: eval mode (batch norm, dropout), a cheap check first
        policy.set_training_mode(False)
    obs_tensor, _ = policy.obs_to_tensor(rows)
    with th.no_grad():
        fast = _deterministic_forward(policy) if deterministic else None
        if fast is None:
            actions = policy._predict(obs_tensor, deterministic=deterministic)
        elif policy in _CHECKED:
            actions = fast(obs_tensor)
        else:  # the first batch: the shortcut must give SB3's own actions exactly, else SB3's path is kept
            actions = policy._predict(obs_tensor, deterministic=deterministic)
            same = fast(obs_tensor)
            if same.shape == actions.shape and th.equal(same, actions):
                _CHECKED[policy] = True
            else:
                _FAST[policy] = None
    actions = actions.cpu().numpy().reshape((-1, *policy.action_space.shape))
    if isinstance(policy.action_space, spaces.Box):
        if policy.squash_output:
            actions = policy.unscale_action(actions)
        else:
            actions = np.clip(actions, policy.action_space.low, policy.action_space.high)
    return actions


#: each torch policy's deterministic forward (or None: SB3's own path), and the policies whose first batch checked it
_FAST: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_CHECKED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _deterministic_forward(policy: Any) -> Any:
    """The deterministic action of ``policy`` as the tensors SB3 computes it, without the distribution object SB3
    builds (and validates) around the mean at every call only to return its mode: ``tanh(mu(latent_pi(features)))``
    for the squashed actors of SAC, TQC and CrossQ (plain or gSDE), ``action_net(forward_actor(features))`` (squashed
    if its gSDE squashes) for a PPO policy with a diagonal Gaussian; None for anything else (SB3's own ``_predict``
    then; TD3's builds no distribution).  The first batch of
    each policy runs both and keeps the shortcut only if the actions are equal (:func:`_predict_torch`)."""
    if policy in _FAST:
        return _FAST[policy]
    import torch as th
    from stable_baselines3.common.distributions import (
        DiagGaussianDistribution,
        SquashedDiagGaussianDistribution,
        StateDependentNoiseDistribution,
    )
    from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy

    fast = None
    actor = getattr(policy, "actor", None)
    dist = getattr(actor, "action_dist", None)
    squashed = isinstance(dist, SquashedDiagGaussianDistribution) or (
        isinstance(dist, StateDependentNoiseDistribution) and dist.bijector is not None
    )
    if squashed and all(hasattr(actor, a) for a in ("latent_pi", "mu", "extract_features", "features_extractor")):

        def fast(obs: Any) -> Any:
            return th.tanh(actor.mu(actor.latent_pi(actor.extract_features(obs, actor.features_extractor))))

    elif isinstance(policy, ActorCriticPolicy) and (
        type(policy.action_dist) is DiagGaussianDistribution or isinstance(policy.action_dist, StateDependentNoiseDistribution)
    ):
        squash = getattr(policy.action_dist, "bijector", None) is not None

        def fast(obs: Any) -> Any:
            features = BasePolicy.extract_features(policy, obs, policy.pi_features_extractor)
            mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
            return th.tanh(mean) if squash else mean

    _FAST[policy] = fast
    return fast


def _policy_class(algo: str) -> type:
    if algo == "sac":
        from stable_baselines3.sac.policies import SACPolicy

        return SACPolicy
    if algo == "td3":
        from stable_baselines3.td3.policies import TD3Policy

        return TD3Policy
    if algo == "ppo":
        from stable_baselines3.common.policies import ActorCriticPolicy

        return ActorCriticPolicy
    if algo == "tqc":
        from sb3_contrib.tqc.policies import TQCPolicy

        return TQCPolicy
    if algo == "crossq":
        from sb3_contrib.crossq.policies import CrossQPolicy

        return CrossQPolicy
    raise ValueError(f"unknown algorithm {algo!r} in the agent's metadata")


class _NoOptimizer:
    """Stands in for the optimizers an SB3 policy builds for training: a loaded agent only predicts, and building
    the first ``torch.optim`` optimizer of a process imports ``torch._dynamo`` (seconds of every worker's start)."""

    def __init__(self, params: Any, **kwargs: Any) -> None:
        self.param_groups: list[dict[str, Any]] = []


def load_pretrained(name: str, directory: str | os.PathLike[str] = PRETRAINED_DIR, *, lazy: bool = False) -> PretrainedAgent:
    """Load a shipped agent by name (see ``agents.PRETRAINED``), or one in the shipped format from ``directory``.
    ``lazy``: read and check the metadata now, the weights at the first ``predict`` (a process that only names the
    agents, e.g. the main process of a parallel comparison, then builds no policy and no env)."""
    directory = Path(directory)
    meta_path = directory / f"{name}.json"
    weights_path = directory / f"{name}.pt"
    if not meta_path.exists() or not weights_path.exists():
        known = ", ".join(available(directory)) or "none"
        raise FileNotFoundError(f"no shipped agent {name!r} in {directory} (need {name}.json and {name}.pt); known: {known}")
    try:
        meta = json.loads(meta_path.read_text())
        meta["algo"]
        parse_policy_kwargs(meta.get("policy_kwargs"))
    except (json.JSONDecodeError, KeyError, ValueError, SyntaxError) as exc:
        raise ValueError(f"agent metadata {meta_path} is corrupt: {exc}") from exc
    agent = PretrainedAgent(name, meta, None, directory)
    if not lazy:
        agent.policy = _load_policy(name, meta, directory)
    return agent


def _load_policy(name: str, meta: dict[str, Any], directory: Path) -> Any:
    """The torch policy of a shipped agent, rebuilt from its metadata, its weights loaded (weights only)."""
    import torch

    weights_path = directory / f"{name}.pt"
    algo = meta["algo"]
    policy_kwargs = parse_policy_kwargs(meta.get("policy_kwargs"))
    try:
        state = torch.load(weights_path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a damaged file
        if not zipfile.is_zipfile(weights_path):  # torch.save writes a zip archive; a cut one has no central directory
            size = weights_path.stat().st_size
            raise ValueError(
                f"agent weights {weights_path} ({size} bytes) are truncated or corrupt: not a complete PyTorch archive "
                f"(copy or ship the agent again) [{exc}]"
            ) from exc
        raise ValueError(f"agent weights {weights_path} are corrupt or not a weights-only file: {exc}") from exc
    env = PretrainedAgent(name, meta, None).make_env()
    if algo in ("ppo", "sac", "tqc", "crossq") and meta.get("use_sde"):
        policy_kwargs["use_sde"] = True  # a model argument in SB3, but it shapes the policy network
    policy_kwargs["optimizer_class"] = _NoOptimizer  # a loaded agent only predicts
    policy = _policy_class(algo)(env.observation_space, env.action_space, lambda _: 0.0, **policy_kwargs)
    try:
        if meta.get("weights_of") == "actor":  # an SBX agent: the actor only (all that predict uses)
            policy.actor.load_state_dict({k.removeprefix("actor."): v for k, v in state.items()})
        else:
            policy.load_state_dict(state)
    except RuntimeError as exc:
        raise ValueError(f"agent weights {weights_path} do not fit its metadata: {exc}") from exc
    policy.set_training_mode(False)
    env.close()
    return policy


def existing_agents_dir(path: str) -> Path:
    """An ``argparse`` type for ``--agents-dir``: a folder holding at least one agent in the shipped format."""
    import argparse

    p = Path(path)
    if not p.is_dir():
        raise argparse.ArgumentTypeError(f"no such folder: {path!r}")
    if not available(p):
        raise argparse.ArgumentTypeError(f"{path!r} holds no agent in the shipped format (<name>.json + <name>.pt)")
    return p
