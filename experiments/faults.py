"""Faults: what each one does to the rig and how the paper's controller copes (the table of docs/safety.md).

    python -m experiments.faults              # 10 episodes per case
    python -m experiments.faults --quick      # 2 episodes per case (smoke run)

Every case runs the paper's controller (filter + PI + fuzzy + offset buffer) and, for reference, the passive
counterweight, on 5 s episodes with the fault from ``--at`` s on.  Per case: how the episodes end (truncated after
5 s, or terminated with a ``termination_reason``), when, the peak acceleration of the payload and the peak
acceleration and position errors against the ideal body after the fault, and the largest command (the controllers
saturate at 1 and never emit NaN).  Writes ``summary.md`` and ``results.json`` into ``results/faults/`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import gc_env  # noqa: F401  (registers the envs)
from gc_env import PlantParams
from gc_env.cli import run_cli
from gc_env.constants import BASE_ENV_ID
from gc_env.protocol import evaluation as ev
from gc_env.sim import scenarios as sc

__all__ = ["CASES", "SMOOTH", "Args", "FaultCase", "main", "measure", "run"]



@dataclass(frozen=True)
class FaultCase:
    """A named fault on top of a base scenario."""

    name: str
    build: Callable[[float], sc.Scenario]
    """fault time (s) -> the episode's scenario"""
    what: str
    """what the fault does, in a few words"""


#: the base motion: random moves and force ramps without the default scenario's sudden push pairs, which on their
#: own slacken the elastic cable in about 1 episode in 5 (see the "none, with pushes" row), hiding the faults
SMOOTH = {"weights": (0.5, 0.0, 0.5)}


def _moving(*faults: sc.Scenario, **motion: Any) -> sc.Scenario:
    out: sc.Scenario = sc.RandomMotion(**{**SMOOTH, **motion})
    for fault in faults:
        out = out + fault
    return out


CASES: tuple[FaultCase, ...] = (
    FaultCase("none", lambda at: _moving(), "random moves and ramps, no fault (the reference)"),
    FaultCase("none, with pushes", lambda at: sc.RandomMotion(), "the default scenario, no fault"),
    FaultCase("power_loss", lambda at: _moving(sc.power_loss(at)), "motor torque zero"),
    FaultCase("power_loss at rest", lambda at: sc.rest() + sc.power_loss(at), "motor torque zero, robot idle"),
    FaultCase("gauge_stuck", lambda at: _moving(sc.sensor_fault("gauge_stuck", at)), "tension reading frozen"),
    FaultCase("gauge_dropout", lambda at: _moving(sc.sensor_fault("gauge_dropout", at)), "gauge reads 0 V (-0.41 N)"),
    FaultCase(
        "gauge_spikes",
        lambda at: _moving(sc.sensor_fault("gauge_spikes", at, magnitude=2.0, rate=0.05)),
        "+/-2 N spikes on 5% of samples",
    ),
    FaultCase(
        "gauge_drift", lambda at: _moving(sc.sensor_fault("gauge_drift", at, magnitude=0.1)), "reading drifts 0.1 N/s"
    ),
    FaultCase(
        "encoder_missed_counts",
        lambda at: _moving(sc.sensor_fault("encoder_missed_counts", at, rate=0.2)),
        "20% of count increments lost",
    ),
    FaultCase("motor_saturation", lambda at: _moving(max_force=4.0), "robot forces to 4 N: beyond the motor's torque"),
    FaultCase("overload 0.25 kg", lambda at: sc.rest() + sc.overload(0.25, at), "payload picks up 0.25 kg"),
    FaultCase("overload 0.5 kg", lambda at: sc.rest() + sc.overload(0.5, at), "0.5 kg: tension near the gauge's 9 N limit"),
    FaultCase("overload 2 kg", lambda at: sc.rest() + sc.overload(2.0, at), "2 kg: beyond the motor (1.25 kg)"),
)


@dataclass
class Args:
    out: Path = Path("results/faults")
    """output folder"""
    seeds: int = 10
    """episodes per case and controller (env seeds 0 .. seeds-1)"""
    at: float = 1.0
    """fault time, s"""
    quick: bool = False
    """2 episodes per case (smoke run)"""
    progress: bool = True
    """show a progress bar"""


def _controllers() -> dict[str, Callable[[gym.Env], Any]]:
    from baselines import PaperController, PassiveController

    return {"paper": PaperController, "passive": PassiveController}


def measure(case: FaultCase, controller: str, seeds: int, at: float, params: PlantParams | None = None) -> dict[str, Any]:
    """Run ``seeds`` episodes of one case; the figures of one table row (SI units)."""
    env = gym.make(BASE_ENV_ID, params=params or PlantParams(), scenario=case.build(at))
    policy = _controllers()[controller](env)
    ends: Counter[str] = Counter()
    end_times, peak_acc, peak_acc_err, peak_pos_err, max_cmd = [], [], [], [], []
    finite = True
    for seed in range(seeds):
        traj = ev.rollout(env, policy, seed=seed)
        ends[traj.termination_reason or "running"] += 1
        end_times.append(float(traj.time[-1]))
        after = traj.time > at
        if after.any():
            peak_acc.append(float(np.max(np.abs(traj.info["payload_acc"][after]))))
            peak_acc_err.append(ev.peak_acceleration_error(traj, at))
            peak_pos_err.append(ev.peak_position_error(traj, at))
        max_cmd.append(float(np.max(np.abs(traj.action))))
        finite = finite and bool(np.all(np.isfinite(traj.action)))
    env.close()

    def worst(values: list[float]) -> float:
        return float(np.max(values)) if values else float("nan")

    return {
        "case": case.name,
        "what": case.what,
        "controller": controller,
        "episodes": seeds,
        "ends": dict(sorted(ends.items())),
        "median_end_time": float(np.median(end_times)),
        "peak_payload_acc": worst(peak_acc),
        "peak_acc_error": worst(peak_acc_err),
        "peak_pos_error": worst(peak_pos_err),
        "max_command": worst(max_cmd),
        "commands_finite": finite,
    }


def markdown(rows: list[dict[str, Any]], at: float) -> str:
    head = (
        f"| case | what | controller | episodes end (of {rows[0]['episodes']}) | median end, s | "
        f"peak \\|a\\| after {at:g} s, m/s^2 | peak acc. error, m/s^2 | peak pos. error, m | max \\|command\\| |"
    )
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        ends = ", ".join(f"{k} {v}" for k, v in r["ends"].items())
        lines.append(
            f"| {r['case']} | {r['what']} | {r['controller']} | {ends} | {r['median_end_time']:.2f} | "
            f"{r['peak_payload_acc']:.2f} | {r['peak_acc_error']:.2f} | {r['peak_pos_error']:.3f} | "
            f"{r['max_command']:.2f}{'' if r['commands_finite'] else ' (NaN!)'} |"
        )
    return "\n".join(lines)


def run(args: Args) -> list[dict[str, Any]]:
    from tqdm.auto import tqdm

    seeds = 2 if args.quick else args.seeds
    jobs = [(case, name) for case in CASES for name in _controllers()]
    rows = [measure(case, name, seeds, args.at) for case, name in tqdm(jobs, desc="faults", disable=not args.progress)]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(
        json.dumps({"args": {k: str(v) for k, v in asdict(args).items()}, "rows": rows}, indent=2) + "\n"
    )
    summary = "\n".join(
        [
            "# Fault behaviour",
            "",
            f"`python -m experiments.faults{' --quick' if args.quick else f' --episodes {args.seeds}'}"
            f"{f' --at {args.at:g}' if args.at != Args.at else ''}`: 5 s episodes, fault from {args.at:g} s; "
            "'running' = truncated at 5 s.",
            "",
            markdown(rows, args.at),
            "",
        ]
    )
    (args.out / "summary.md").write_text(summary)
    return rows


def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(prog="python -m experiments.faults", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Args.out, help="output folder (default %(default)s)")
    parser.add_argument(
        "--episodes", type=int, default=Args.seeds, help="episodes per case and controller (seeds 0 .. N-1; default %(default)s)"
    )
    parser.add_argument("--at", type=float, default=Args.at, help="fault time, s (default %(default)s)")
    parser.add_argument("--quick", action="store_true", help="2 episodes per case (smoke run)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    ns = parser.parse_args(argv)
    if ns.episodes < 1:
        raise ValueError(f"--episodes {ns.episodes} must be at least 1")
    if not 0.0 <= ns.at < 5.0:
        raise ValueError(f"--at {ns.at} s must lie in [0, 5) (episodes last 5 s)")
    return Args(out=ns.out, seeds=ns.episodes, at=ns.at, quick=ns.quick, progress=not ns.no_progress)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    run(args)
    print((args.out / "summary.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
