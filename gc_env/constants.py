"""The names and numbers every layer shares, defined once: the env ids, the control rate and the step counts.

Step counts are written as durations (:func:`steps`) at the paper's 230 Hz loop (``PlantParams.sample_rate``'s
default), so a count never hides a rate.
"""

from __future__ import annotations

from dataclasses import fields

from gc_env.sim.params import PlantParams

__all__ = ["BASE_ENV_ID", "EPISODE_SECONDS", "EPISODE_STEPS", "RESIDUAL_ENV_ID", "SAMPLE_RATE", "steps"]

#: the env in which the agent commands the motor torque (registered by ``import gc_env``)
BASE_ENV_ID = "gc_env/GravityCompensation-v0"
#: the env in which the agent adds a residual to a base controller (registered by ``import baselines``)
RESIDUAL_ENV_ID = "gc_env/ResidualGravityCompensation-v0"

#: Hz, the nominal control rate (section VII's 230 Hz loop): the default of ``PlantParams.sample_rate``
SAMPLE_RATE: float = next(f.default for f in fields(PlantParams) if f.name == "sample_rate")


def steps(seconds: float, rate: float = SAMPLE_RATE) -> int:
    """The number of control steps in ``seconds`` at ``rate`` (rounded down, as ``int(seconds * rate)``)."""
    return int(seconds * rate)


#: s, an episode's length in the registration (``max_episode_steps``)
EPISODE_SECONDS = 5.0
#: control steps of an episode at the nominal rate: 1150
EPISODE_STEPS = steps(EPISODE_SECONDS)
