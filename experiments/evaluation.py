"""Moved to :mod:`gc_env.evaluation` (the library layer, so ``agents`` can score policies without importing
``experiments``); this name stays for the scripts and notebooks that import it."""

from gc_env.evaluation import *  # noqa: F403
from gc_env.evaluation import __all__, _masked  # noqa: F401
