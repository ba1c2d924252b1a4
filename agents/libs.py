"""The RL libraries ``agents.train --lib`` trains with: Stable-Baselines3 (torch, the default) and SBX (JAX, the
optional extra ``pip install -e ".[jax]"``), which has SB3's API with compiled gradient steps.

An SBX agent is shipped in the SB3 format: its actor's flax parameters are copied into the SB3 policy's actor
(``actor_state_dict``), whose network is the same (the hidden Dense layers with ReLU, then the mean, and for SAC the
log-std head; the deterministic action is ``tanh`` of the mean in both), so a shipped agent loads with torch alone,
weights-only, whichever library trained it.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

__all__ = ["LIBS", "actor_state_dict", "model_class", "prepare"]

LIBS = ("sb3", "sbx")
#: algorithms of each library that agents.train runs
LIB_ALGOS = {"sb3": ("sac", "td3", "ppo", "tqc", "crossq"), "sbx": ("sac", "td3")}
#: SB3 hyperparameters that SBX does not implement (gSDE): dropped, and the run's metadata says so
SBX_UNSUPPORTED = ("use_sde", "sde_sample_freq", "use_sde_at_warmup")


def prepare(lib: str, threads: int) -> None:
    """Before the library is imported: one compute thread for JAX as for torch (the machine is shared)."""
    if lib == "sbx" and threads == 1:
        os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")


def model_class(lib: str, algo: str) -> type:
    """The model class of ``algo`` in ``lib``; a ``ValueError`` saying how to install SBX when it is missing."""
    if lib not in LIBS:
        raise ValueError(f"--lib {lib!r} is not one of {list(LIBS)}")
    if algo not in LIB_ALGOS[lib]:
        raise ValueError(f"--algo {algo!r} is not available with --lib {lib} (available: {list(LIB_ALGOS[lib])})")
    if lib == "sb3":  # with sb3-contrib's TQC and CrossQ
        if algo in ("tqc", "crossq"):
            import sb3_contrib

            return {"tqc": sb3_contrib.TQC, "crossq": sb3_contrib.CrossQ}[algo]
        import stable_baselines3 as sb3

        return {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}[algo]
    try:
        import sbx
    except ImportError as err:
        raise ValueError(f'--lib sbx needs the JAX extra: pip install -e ".[jax]" ({err})') from None
    return {"sac": sbx.SAC, "td3": sbx.TD3}[algo]


def is_sbx(model: Any) -> bool:
    return type(model).__module__.startswith("sbx.")


def actor_state_dict(model: Any, algo: str) -> dict[str, Any]:
    """An SBX SAC or TD3 model's actor as the state dict of the SB3 policy's actor (keys ``actor.*``)."""
    import torch

    params = model.policy.actor_state.params["params"]
    dense = [params[f"Dense_{i}"] for i in range(len(params))]
    tensors = [
        (torch.tensor(np.asarray(d["kernel"]).T.copy()), torch.tensor(np.asarray(d["bias"]).copy())) for d in dense
    ]  # flax kernels are (in, out), torch weights (out, in)
    if algo == "sac":  # hidden layers, then the mean and the log-std heads
        hidden, heads = tensors[:-2], {"mu": tensors[-2], "log_std": tensors[-1]}
        names = [f"latent_pi.{2 * i}" for i in range(len(hidden))]
    elif algo == "td3":  # hidden layers and the output layer, all in one Sequential (with ReLUs and a final Tanh)
        hidden, heads = tensors, {}
        names = [f"mu.{2 * i}" for i in range(len(hidden))]
    else:
        raise ValueError(f"no SBX actor export for {algo!r}")
    out: dict[str, Any] = {}
    for name, (w, b) in [*zip(names, hidden, strict=True), *heads.items()]:
        out[f"actor.{name}.weight"], out[f"actor.{name}.bias"] = w, b
    return out
