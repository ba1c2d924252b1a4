"""A rig owner's identification (the move from one module; split by step next)."""

from .fit import *  # noqa: F403
from .fit import DEFAULT_PLAN_SECONDS, MAX_PLAN_SECONDS, MIN_PLAN_SECONDS, NOISE_FIELD, __all__  # noqa: F401
