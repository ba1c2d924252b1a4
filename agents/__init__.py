"""Stable-Baselines3 agents that learn residual friction compensation on top of the paper's PI controller.

``agents.PRETRAINED`` names the shipped agents; ``agents.load_pretrained(name)`` returns one with the SB3
``predict`` and ``make_env(**overrides)``.  Train more with ``python -m agents.train``.
"""

from __future__ import annotations

import baselines  # noqa: F401  (registers the residual env the agents act in)

from .pretrained import PretrainedAgent, available, load_pretrained

__all__ = ["PRETRAINED", "PretrainedAgent", "load_pretrained"]

#: names of the agents shipped in agents/pretrained/
PRETRAINED: tuple[str, ...] = available()
