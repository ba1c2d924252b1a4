"""Put your own rig in the simulator: an identification plan, its log, and a fit of :class:`gc_env.PlantParams`.

    python -m gc_env.identify plan --out plan.csv [--duration S] [--params base.json]
    python -m gc_env.identify simulate plan.csv --params rig.json --out log.csv [--seed N]
    python -m gc_env.identify fit log.csv --out rig.json [--params base.json] [--report DIR]

One module per step, each importing only the ones before it:

* :mod:`~gc_env.identify.plan`: the excitation (:func:`make_plan`: holds, breakaway ramps, torque steps, a 10-50 Hz
  chirp) and the weak centering loop that plays it (:func:`centering`);
* :mod:`~gc_env.identify.log`: the log format (:class:`Log`, :data:`LOG_COLUMNS`), read back with every check;
* :mod:`~gc_env.identify.simulate`: a log simulated from known parameters (:func:`simulate_log`), and the plant's
  kernel over a recorded log for a batch of candidate rigs (:func:`simulate_outputs`);
* :mod:`~gc_env.identify.regressor` and :mod:`~gc_env.identify.fit`: the fit (:func:`fit_log`: the rigid
  regressor, then output error below and above 8 Hz on the plant's own kernel, intervals widened by a parametric
  bootstrap, checked on held-back segments);
* :mod:`~gc_env.identify.report`: ``report.md``, ``estimates.csv`` and the held-back figure (:func:`write_report`);
* :mod:`~gc_env.identify.cli`: the command line.

``docs/identification.md`` has the workflow and what each part identifies; ``experiments.identify_bench`` measures
it on drawn plants.
"""

from __future__ import annotations

from .cli import main
from .fit import BOOTSTRAP, FITTED, INTERVALS_NOTE, NOISE_FIELD, SIGNED_FIELDS, Estimate, Fit, fit_log, interval
from .log import LOG_COLUMNS, Log, read_log, write_log
from .plan import (
    DEFAULT_PLAN_SECONDS,
    MAX_PLAN_SECONDS,
    MIN_PLAN_SECONDS,
    PLAN_COLUMNS,
    Plan,
    centering,
    make_plan,
    read_plan,
    write_plan,
)
from .regressor import Regression, breakaway_torque, find_segments, gauge_noise, rigid_regressor
from .report import write_report
from .simulate import simulate_log, simulate_outputs

__all__ = [
    "BOOTSTRAP",
    "DEFAULT_PLAN_SECONDS",
    "FITTED",
    "INTERVALS_NOTE",
    "LOG_COLUMNS",
    "MAX_PLAN_SECONDS",
    "MIN_PLAN_SECONDS",
    "NOISE_FIELD",
    "PLAN_COLUMNS",
    "SIGNED_FIELDS",
    "Estimate",
    "Fit",
    "Log",
    "Plan",
    "Regression",
    "breakaway_torque",
    "centering",
    "find_segments",
    "fit_log",
    "gauge_noise",
    "interval",
    "main",
    "make_plan",
    "read_log",
    "read_plan",
    "rigid_regressor",
    "simulate_log",
    "simulate_outputs",
    "write_log",
    "write_plan",
    "write_report",
]
