"""Where the residual agents' reward stops seeing the acceleration error the comparison scores.

The env's reward is bounded, ``r = -c / (1 + c)`` (see :mod:`gc_env.sim.reward`), so that one large error does not swamp
the return.  The comparison's RMS acceleration error is a plain sum of squares, dominated by the large errors of
the transients after steps and pushes.  For each shipped residual agent (and the paper's controller, scored with
the reward of the best agent) this prints, over the held-out suite's cases that score acceleration (their scoring
windows), the share of the squared error on samples where the agent's own training reward is within
``1 - level`` of its floor (:func:`gc_env.protocol.evaluation.saturated_error_share`), and the acceleration error at
which the acceleration term alone takes the reward there::

    python -m experiments.saturation [--level 0.9] [--agents NAME ...] [--agents-dir DIR] [--quick]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from agents import scoring
from baselines import labels
from gc_env import RewardWeights
from gc_env.cli import invocation, run_cli
from gc_env.protocol import evaluation as ev
from gc_env.protocol.suites import ACC_GROUPS

from . import compare as cmp

__all__ = ["saturation_rows", "threshold_error"]

#: the agent whose reward scores the classical controllers' traces
REFERENCE_AGENT = "sac_recommended"


def threshold_error(weights: RewardWeights, level: float) -> float:
    """|acceleration error| (m/s^2) at which the acceleration term alone makes ``r = -level``: ``c = level /
    (1 - level)``, ``e = s_a sqrt(c / w_a)``."""
    if weights.acceleration == 0.0:
        return math.inf
    return weights.acceleration_scale * math.sqrt(level / (1.0 - level) / weights.acceleration)


def saturation_rows(
    names: list[str] | None = None, level: float = 0.9, quick: bool = False, directory: Path | None = None
) -> list[dict[str, float | str]]:
    """One row per controller: its name, the reward's acceleration scale, :func:`threshold_error`, and the mean
    and range over the cases of the saturated share."""
    entries = [
        e
        for e in cmp.controllers(names=names, directory=directory)
        if e.kind == "residual agent" or e.name == labels.PAPER
    ]
    if names is not None and not any(e.kind == "residual agent" for e in entries):
        raise ValueError(f"none of {names} is a residual agent")
    import agents

    reference = RewardWeights.coerce(agents.load_pretrained(REFERENCE_AGENT).meta["env_kwargs"].get("reward_weights"))
    cases = [c for c in cmp.build_suite(quick=quick) if c.group in ACC_GROUPS]
    rows: list[dict[str, float | str]] = []
    for entry in entries:
        meta = entry.meta or {}
        weights = RewardWeights.coerce(meta.get("env_kwargs", {}).get("reward_weights")) if meta else reference

        def share(case: Any, traj: ev.Trajectory, weights: RewardWeights = weights) -> dict[str, float]:
            start, duration = case.window if case.window else (0.0, None)
            return {"share": ev.saturated_error_share(traj, weights, level, start, duration)}

        found, _ = scoring.case_rows(cases, entry.name, entry.kind, entry.make, metrics=share)
        s = np.asarray([r["share"] for r in found], dtype=float)
        rows.append({
            "controller": entry.name,
            "acceleration_scale": weights.acceleration_scale,
            "threshold": threshold_error(weights, level),
            "share": float(np.nanmean(s)),
            "share_min": float(np.nanmin(s)),
            "share_max": float(np.nanmax(s)),
        })  # fmt: skip
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.saturation", description=__doc__.split("\n\n")[0])
    parser.add_argument("--level", type=float, default=0.9, help="reward level counted as saturated (default 0.9)")
    parser.add_argument("--agents", nargs="+", default=None, help="shipped agents to score (default: all residual)")
    parser.add_argument("--agents-dir", type=Path, default=None, help="where the agents are (default agents/pretrained)")
    parser.add_argument("--quick", action="store_true", help="the quick suite (a smoke run)")
    parser.add_argument(
        "--out", type=Path, default=None,
        help="folder of table.md (default results/saturation; with --quick results/saturation/quick)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if not 0.0 < args.level < 1.0:
        parser.error(f"--level {args.level} must be in (0, 1)")
    rows = saturation_rows(args.agents, args.level, args.quick, args.agents_dir)
    command = invocation("python -m experiments.saturation", argv)
    lines = [
        f"Written by `{command}`: the share of the squared acceleration error on samples where the reward is at or "
        f"below -{args.level:g} (the test suite, {'quick' if args.quick else 'all'} cases that score acceleration; "
        "mean [min, max] over cases).",
        "",
        "| controller | acceleration_scale (m/s^2) | error at the level (m/s^2) | saturated share |",
        "|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['controller']} | {r['acceleration_scale']:g} | {r['threshold']:.2f} | "
            f"{100 * r['share']:.0f}% [{100 * r['share_min']:.0f}, {100 * r['share_max']:.0f}] |"
        )
    out = args.out or (Path("results/saturation") / ("quick" if args.quick else ""))
    out.mkdir(parents=True, exist_ok=True)
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"\nwrote {out / 'table.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
