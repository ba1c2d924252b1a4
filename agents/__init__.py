"""Stable-Baselines3 agents that learn residual friction compensation on top of the paper's PI controller.

``agents.PRETRAINED`` names the shipped agents; ``agents.load_pretrained(name)`` returns one with the SB3
``predict`` and ``make_env(**overrides)``.  Train more with ``python -m agents.train``, or from Python with
``agents.train(seed=0)``, which returns the trained agent (:func:`agents.train.fit`).
"""

from __future__ import annotations

import baselines  # noqa: F401  (registers the residual env the agents act in)

from .pretrained import PretrainedAgent, available, load_pretrained

__all__ = ["PRETRAINED", "PretrainedAgent", "load_pretrained", "train"]

#: names of the agents shipped in agents/pretrained/
PRETRAINED: tuple[str, ...] = available()


def __getattr__(name: str) -> object:
    """``agents.train``, imported on first use (it pulls in the training stack): the module, callable as
    :func:`agents.train.fit`."""
    if name == "train":
        import importlib

        return importlib.import_module("agents.train")
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
