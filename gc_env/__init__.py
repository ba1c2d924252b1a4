"""gc-env: a simulation of White and Xu's active Z gravity compensation system as Gymnasium environments.

``import gc_env`` registers ``gc_env/GravityCompensation-v0`` (the agent commands the motor torque) and
``gc_env/ResidualGravityCompensation-v0`` (the agent adds a residual torque to the paper's PI controller).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from . import scenarios
from .env import OBS_NAMES, GravityCompensationEnv
from .params import GRAVITY_PRESETS, PlantParams, Randomization, resolve_gravity
from .residual import RESIDUAL_OBS_NAMES, ResidualGravityCompensationEnv, ResidualGravityCompensationVectorEnv
from .reward import RewardWeights
from .vector_env import GravityCompensationVectorEnv

__all__ = [
    "EPISODE_STEPS",
    "GRAVITY_PRESETS",
    "OBS_NAMES",
    "RESIDUAL_OBS_NAMES",
    "GravityCompensationEnv",
    "GravityCompensationVectorEnv",
    "PlantParams",
    "Randomization",
    "ResidualGravityCompensationEnv",
    "ResidualGravityCompensationVectorEnv",
    "RewardWeights",
    "resolve_gravity",
    "scenarios",
]

__version__ = "0.1.0"

#: 5 s at the default 230 Hz
EPISODE_STEPS = 1150

if "gc_env/GravityCompensation-v0" not in registry:
    register(
        id="gc_env/GravityCompensation-v0",
        entry_point="gc_env.env:GravityCompensationEnv",
        vector_entry_point="gc_env.vector_env:GravityCompensationVectorEnv",
        max_episode_steps=EPISODE_STEPS,
    )
if "gc_env/ResidualGravityCompensation-v0" not in registry:
    register(
        id="gc_env/ResidualGravityCompensation-v0",
        # in baselines, which registers the base controllers the residual env is built on (lazy: a string)
        entry_point="baselines:ResidualGravityCompensationEnv",
        vector_entry_point="baselines:ResidualGravityCompensationVectorEnv",
        max_episode_steps=EPISODE_STEPS,
    )
