"""gc-env: a simulation of White and Xu's active Z gravity compensation system as Gymnasium environments.

``import gc_env`` registers ``gc_env/GravityCompensation-v0`` (the agent commands the motor torque).  The residual
env, ``gc_env/ResidualGravityCompensation-v0`` (the agent adds a residual torque to one of the paper's controllers),
is built on the controllers of :mod:`baselines` and so is registered by ``import baselines`` (or
``gym.make("baselines:gc_env/ResidualGravityCompensation-v0")``, which imports it).

The package, by job:

* :mod:`gc_env.sim`: the simulation (parameters, friction, dynamics, the batched plant and its kernel, scenarios,
  the reward the kernel evaluates, the linear model);
* :mod:`gc_env.envs`: the Gymnasium environments (single, vector) and rendering;
* :mod:`gc_env.protocol`: the evaluation protocol (rollouts and metrics, cases, suites, offsets, robustness axes,
  statistics);
* :mod:`gc_env.identify`: a rig owner's identification from logs (plan, simulate, fit, report);
* :mod:`gc_env.frequency_response`: the paper's sine-sweep frequency response and modal fit;
* :mod:`gc_env.cli`: the command-line helpers every command shares.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from gc_env.constants import BASE_ENV_ID, EPISODE_STEPS, RESIDUAL_ENV_ID
from gc_env.envs.env import OBS_NAMES, GravityCompensationEnv
from gc_env.envs.vector_env import GravityCompensationVectorEnv
from gc_env.sim import scenarios
from gc_env.sim.params import GRAVITY_PRESETS, PlantParams, Randomization, resolve_gravity
from gc_env.sim.reward import RewardWeights

__all__ = [
    "BASE_ENV_ID",
    "EPISODE_STEPS",
    "GRAVITY_PRESETS",
    "OBS_NAMES",
    "RESIDUAL_ENV_ID",
    "GravityCompensationEnv",
    "GravityCompensationVectorEnv",
    "PlantParams",
    "Randomization",
    "RewardWeights",
    "resolve_gravity",
    "scenarios",
]

__version__ = "0.1.0"

if BASE_ENV_ID not in registry:
    register(
        id=BASE_ENV_ID,
        entry_point="gc_env.envs.env:GravityCompensationEnv",  # a string: EnvSpec.to_json needs one
        vector_entry_point="gc_env.envs.vector_env:GravityCompensationVectorEnv",
        max_episode_steps=EPISODE_STEPS,
    )
