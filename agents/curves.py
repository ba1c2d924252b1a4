"""Collect the EvalCallback learning curves of training runs into ``agents/pretrained/learning_curves.json``.

    python -m agents.curves runs/      # every run directory below runs/ with a meta.json

The comparison's learning-curve figure reads that file (runs are grouped by env and algorithm, one curve per seed).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

__all__ = ["collect", "main"]


def collect(root: Path) -> dict[str, list[dict]]:
    """``{"<algo> on <env>, ...": [{"seed", "legend", "timesteps", "mean_reward", "command", "reward_weights",
    "scenario"}, ...]}`` from the runs below ``root`` (runs with other reward weights, smoothness, residual range or
    time constant, or training scenario form their own groups; ``legend`` is the label without the reward and the
    scenario, which a figure's panel names once)."""
    groups: dict[str, list[dict]] = {}
    for meta_path in sorted(root.glob("*/meta.json")):
        meta = json.loads(meta_path.read_text())
        curve = meta.get("learning_curve")
        if not curve:
            continue
        kwargs = meta.get("env_kwargs", {})
        base = kwargs.get("base")
        env = meta["env_id"].split("/")[-1] + (f", base={base}" if base else "")
        # the legend tells apart the curves of one panel (one reward and training motion: one scale of returns)
        legend = f"{meta['algo'].upper()} on {env}, {meta['timesteps']:,} steps"
        if "smoothness" in kwargs:
            legend += f", smoothness={kwargs['smoothness']:g}"
        if "residual_torque" in kwargs:
            legend += f", residual_torque={kwargs['residual_torque']:g} N m"
        if "residual_time_constant" in kwargs:
            legend += f", residual_time_constant={kwargs['residual_time_constant']:g} s"
        label = legend
        weights = kwargs.get("reward_weights")
        if weights:  # returns under other reward weights are on another scale: their own group (and panel)
            label += ", reward " + " ".join(f"{k}={v:g}" for k, v in sorted(weights.items()))
        scenario = kwargs.get("scenario")
        if scenario is not None:  # another training (and evaluation) motion: returns on another scale
            label += ", scenario " + json.dumps(scenario, separators=(",", ":"))
        groups.setdefault(label, []).append(
            {
                "seed": meta["seed"],
                "legend": legend,
                "command": meta["command"],
                "wall_time_s": meta["wall_time_s"],
                "reward_weights": weights or None,
                "scenario": scenario,
                **curve,
            }
        )
    for runs in groups.values():
        runs.sort(key=lambda r: r["seed"])
    return groups


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.curves", description=__doc__.split("\n")[0])
    parser.add_argument("root", type=Path, help="folder holding run directories (agents.train --run-root)")
    # relative to the current directory (run from the checkout's root to update the shipped file): an installed
    # package never writes into itself
    parser.add_argument("--out", type=Path, default=Path("agents/pretrained/learning_curves.json"), help="(default %(default)s)")
    args = parser.parse_args(argv)
    if not args.root.is_dir():
        parser.error(f"{args.root} is not a folder")
    groups = collect(args.root)
    if not groups:
        parser.error(f"no run with a learning curve below {args.root}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(groups, indent=1) + "\n")
    print(f"wrote {args.out}: " + ", ".join(f"{k} ({len(v)} seeds)" for k, v in groups.items()))
    return 0


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
