"""The paper's controllers as policies for ``gc_env/GravityCompensation-v0``.

Every controller is built from an env (``Controller(env)``, reading only its nominal ``params``), has ``reset()``
and the Stable-Baselines3 ``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)``
on one observation (5,) or a batch (n, 5).

* :class:`PassiveController`: the trimmed passive counterweight.
* :class:`PIController`: Butterworth filter + the type-I controller ``K2 (z - a)/(z (z - 1))`` (sections III, IV).
* :class:`FuzzyFrictionCompensator`: section V's fuzzy friction compensation (and, as a policy, alone).
* :class:`PaperController`: the complete system of figure 16 (filter + PI + fuzzy + offset buffer).
* :class:`BreakawayKickController`: the paper's controller plus a breakaway kick for static friction (not the paper's).
* :class:`CableDampingController`: the paper's controller plus active damping of the cable modes (its design:
  :mod:`baselines.damping_design`).
* :class:`StateDeviationEstimator`: the payload's acceleration, velocity and position deviation from the ideal body
  (section III), and the external force, from the sensors.
* :class:`StateFeedbackController`: the cable damping controller plus feedback of the estimated velocity and position
  deviation (its design: :func:`design_state_feedback`).
* :class:`OracleController`: the ideal torque of section III with the true force, parameters and friction.
* :mod:`baselines.design`: the root-locus gain design.
* :mod:`baselines.labels`: the display label of every controller the evaluation compares (one table).
"""

from __future__ import annotations

from functools import partial

from gymnasium.envs.registration import register, registry

from baselines.residual_env import (
    ResidualGravityCompensationEnv,
    ResidualGravityCompensationVectorEnv,
    register_base,
    register_estimator,
)
from gc_env.constants import EPISODE_STEPS, RESIDUAL_ENV_ID

from .base import BatchController
from .cable_damping import CableDampingController
from .damping_design import DampingDesign, DampingGains, default_damping, design_damping
from .design import PIDesign, PIGains, default_gains, design_pi
from .estimator import DEVIATION_NAMES, StateDeviationEstimator
from .filters import BatchBiquad, butterworth_coefficients
from .fuzzy import RULES, FuzzyFrictionCompensator, FuzzySets
from .kick import BreakawayKickController, CableDampingKickController
from .offset import OffsetAdapter
from .oracle import OracleController
from .paper import PaperController
from .passive import PassiveController
from .pi import INTERNAL_STATE_NAMES, PIController
from .state_feedback import (
    StateDesign,
    StateFeedbackController,
    StateGains,
    default_state_design,
    default_state_gains,
    design_state_feedback,
)

# the residual envs' base controllers, by the names of their ``base=`` argument
register_base("pi", PIController)
register_base("pi_fuzzy", PaperController)
register_base("pi_fuzzy_kick", BreakawayKickController)
# the shipped agents were trained on the nominal-model designs of the cable damping and the state feedback: their
# bases keep them (the robust designs, the controllers' default, are bases of their own)
register_base("pi_fuzzy_damped", partial(CableDampingController, design="nominal"))
register_base("pi_fuzzy_damped_kick", partial(CableDampingKickController, design="nominal"))
register_base("pi_fuzzy_state", partial(StateFeedbackController, design="nominal"))
register_base("pi_fuzzy_damped_robust", CableDampingController)
register_base("pi_fuzzy_state_robust", StateFeedbackController)
register_estimator(StateDeviationEstimator)

# the residual env is built on these controllers, so it is registered here, beside them
if RESIDUAL_ENV_ID not in registry:
    register(
        id=RESIDUAL_ENV_ID,
        entry_point="baselines.residual_env:ResidualGravityCompensationEnv",  # a string: EnvSpec.to_json needs one
        vector_entry_point="baselines.residual_env:ResidualGravityCompensationVectorEnv",
        max_episode_steps=EPISODE_STEPS,
    )

__all__ = [
    "DEVIATION_NAMES",
    "INTERNAL_STATE_NAMES",
    "RULES",
    "BatchBiquad",
    "BatchController",
    "BreakawayKickController",
    "CableDampingController",
    "CableDampingKickController",
    "DampingDesign",
    "DampingGains",
    "FuzzyFrictionCompensator",
    "FuzzySets",
    "OffsetAdapter",
    "OracleController",
    "PIController",
    "PIDesign",
    "PIGains",
    "PaperController",
    "PassiveController",
    "ResidualGravityCompensationEnv",
    "ResidualGravityCompensationVectorEnv",
    "StateDesign",
    "StateDeviationEstimator",
    "StateFeedbackController",
    "StateGains",
    "butterworth_coefficients",
    "default_damping",
    "default_gains",
    "default_state_design",
    "default_state_gains",
    "design_damping",
    "design_pi",
    "design_state_feedback",
]
