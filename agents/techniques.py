"""Training options of issue 32, as keys of a hyperparameter entry (``--hyperparams``, a study's ``hyperparams``),
all off by default:

* ``zero_start: true``: the residual starts as the base.  The actor's mean head (SAC, TQC, CrossQ: ``actor.mu``;
  TD3: the last layer of ``actor.mu`` and of its target; PPO: ``action_net``) is zero-initialised, so the untrained
  agent's deterministic action is 0 (``tanh(0)``), and the ``learning_starts`` warm-up transitions are the base's
  (residual 0) instead of uniform random actions over the whole residual range (which on a rig at rest are a
  bang-bang residual) or gSDE's exploration (``use_sde_at_warmup``).
* ``caps_temporal``, ``caps_spatial`` (weights, 0: off) and ``caps_sigma`` (the spatial term's observation noise,
  in the residual env's normalised units; default 0.05): the CAPS smoothness terms of Mysore et al. 2021 ("Regularizing
  Action Policies for Smooth Control with Reinforcement Learning") added to the actor loss of SAC, TQC and CrossQ:
  ``caps_temporal * mean |pi(s_t) - pi(s_t+1)| + caps_spatial * mean |pi(s) - pi(s + N(0, sigma))|`` on a replay batch
  of their own, ``pi`` the deterministic (mean) action.  The terms' gradients are added to the actor's before each of
  its optimiser steps (a step pre-hook), so the algorithms' own ``train()`` runs unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["CAPS_ALGOS", "TECHNIQUE_KEYS", "apply_techniques", "caps_loss", "pop_techniques", "zero_actor"]

#: the hyperparameter keys this module reads (popped before the model is built)
TECHNIQUE_KEYS = ("zero_start", "caps_temporal", "caps_spatial", "caps_sigma")
#: the algorithms with the CAPS terms: the ones whose actor loss is a squashed-Gaussian policy's
CAPS_ALGOS = ("sac", "tqc", "crossq")


def pop_techniques(hp: dict[str, Any], algo: str) -> dict[str, Any]:
    """Take the technique keys out of ``hp`` (in place), checked; returns them with their defaults."""
    out = {"zero_start": bool(hp.pop("zero_start", False))}
    for key in ("caps_temporal", "caps_spatial"):
        value = hp.pop(key, 0.0)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < 1e3:
            raise ValueError(f"{key}={value!r} must be a weight in [0, 1000)")
        out[key] = float(value)
    sigma = hp.pop("caps_sigma", 0.05)
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not 0 < sigma <= 10:
        raise ValueError(f"caps_sigma={sigma!r} must be a noise scale in (0, 10]")
    out["caps_sigma"] = float(sigma)
    if (out["caps_temporal"] or out["caps_spatial"]) and algo not in CAPS_ALGOS:
        raise ValueError(f"caps_temporal / caps_spatial apply to {', '.join(CAPS_ALGOS)}, not {algo}")
    return out


def zero_actor(model: Any) -> None:
    """Zero the weights and bias of the layer that makes the actor's mean action (see the module docstring)."""
    import torch

    policy = model.policy
    layers = []
    if hasattr(policy, "action_net"):  # PPO
        layers.append(policy.action_net)
    else:
        for actor in (getattr(model, "actor", None), getattr(model, "actor_target", None)):
            if actor is None:
                continue
            mu = actor.mu
            layers.append(mu if isinstance(mu, torch.nn.Linear) else [m for m in mu if isinstance(m, torch.nn.Linear)][-1])
    if not layers:
        raise ValueError(f"zero_start: no mean-action layer found on {type(model).__name__}")
    with torch.no_grad():
        for layer in layers:
            layer.weight.zero_()
            layer.bias.zero_()


def _zero_warmup(model: Any) -> None:
    """Make the model's ``learning_starts`` warm-up take action 0 (the base alone) instead of uniform random ones."""
    original = model._sample_action

    def sample_action(learning_starts: int, action_noise: Any = None, n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        if model.num_timesteps < learning_starts:  # gSDE at warm-up (use_sde_at_warmup) too: the base's own transitions
            shape = (n_envs, *model.action_space.shape)
            buffer_action = np.zeros(shape, dtype=np.float32)  # 0 in the scaled [-1, 1] space is 0 in the env's
            return model.policy.unscale_action(buffer_action), buffer_action
        return original(learning_starts, action_noise, n_envs)

    model._sample_action = sample_action
    # the closures are the model's own attributes now: not saved (a loaded model samples as its class does)
    model._excluded_save_params = lambda: [*type(model)._excluded_save_params(model), "_sample_action", "_excluded_save_params"]


def _deterministic(actor: Any, obs: Any) -> Any:
    return actor(obs, deterministic=True)


def caps_loss(actor: Any, obs: Any, next_obs: Any, temporal: float, spatial: float, sigma: float, generator: Any = None) -> Any:
    """The CAPS terms (module docstring) of ``actor`` on a batch: a torch scalar, 0 for a constant policy."""
    import torch

    a = _deterministic(actor, obs)
    loss = torch.zeros((), device=a.device)
    if temporal:
        loss = loss + temporal * torch.linalg.vector_norm(a - _deterministic(actor, next_obs), dim=-1).mean()
    if spatial:
        noise = torch.randn(obs.shape, generator=generator, device=obs.device) * sigma
        loss = loss + spatial * torch.linalg.vector_norm(a - _deterministic(actor, obs + noise), dim=-1).mean()
    return loss


def _add_caps(model: Any, temporal: float, spatial: float, sigma: float) -> None:
    """Add the CAPS terms' gradients to the actor's before each of its optimiser steps."""
    import torch

    actor = model.actor
    generator = torch.Generator(device=model.device)
    generator.manual_seed(int(model.seed or 0))

    def before_step(optimizer: Any, args: Any, kwargs: Any) -> None:
        data = model.replay_buffer.sample(model.batch_size, env=model._vec_normalize_env)
        caps_loss(actor, data.observations, data.next_observations, temporal, spatial, sigma, generator).backward()

    actor.optimizer.register_step_pre_hook(before_step)


def apply_techniques(model: Any, options: dict[str, Any]) -> Any:
    """The options of :func:`pop_techniques` on a freshly built ``model`` (in place; returned)."""
    if options.get("zero_start"):
        zero_actor(model)
        if hasattr(model, "learning_starts"):
            _zero_warmup(model)
    if options.get("caps_temporal") or options.get("caps_spatial"):
        _add_caps(model, options["caps_temporal"], options["caps_spatial"], options["caps_sigma"])
    return model
