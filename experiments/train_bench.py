"""Training benchmark: the wall time until a training run's policy first beats the paper's controller on the
validation suite, for today's shipped configuration and for the recommended one, side by side in one run.

    python -m experiments.bench --train                  # the whole bench and this section (long: minutes per run)
    python -m experiments.train_bench --seeds 0 1        # this section alone

Each run is ``agents.train`` with one more callback: every ``check_freq`` env steps it stops the clock, scores the
policy of that moment on the validation suite (``agents.scoring.score``, paired against the paper's controller, jolts
counted as failures) and starts the clock again, so the time reported is the training's own (env, gradient steps,
the run's own EvalCallback), not the scoring's.  A run ends at the first check that beats the paper, or after
``max_steps``: then it counts as not beaten within that budget (the worst outcome), never as a gap.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.config import DEFAULT_ENV_KWARGS

__all__ = ["CONFIGS", "RaceResult", "race", "report", "run"]

#: sac_residual_kick's training (agents/pretrained/sac_residual_kick.json): SB3 SAC, the residual env's entry of the
#: SAC hyperparameters as it was shipped (agents/hyperparams/sac_v1.yml), evaluations every 5000 steps
SHIPPED = {
    "label": "shipped (sac_residual_kick's configuration, SB3 SAC, 1e5 steps)",
    "argv": [
        "--conf-file",
        "sac_v1",
        "--timesteps",
        "100000",
        "--eval-freq",
        "5000",
        "--keep",
        "final",
        "--stop-after",
        "0",
        "--env-kwargs",
        json.dumps(DEFAULT_ENV_KWARGS),
    ],
}
RECOMMENDED = {"label": "recommended (python -m agents.train)", "argv": []}
CONFIGS = {"shipped": SHIPPED, "recommended": RECOMMENDED}


@dataclass
class RaceResult:
    config: str
    seed: int
    beaten: bool
    train_s: float  # the training's wall time until the check that beat the paper (or until the run ended)
    steps: int
    checks: list[dict[str, Any]]
    load: tuple[float, float]  # load average (1 min) at the start and the end


def _race_callback(check_freq: int, env_id: str, env_kwargs: dict[str, Any], record: dict[str, Any]) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.scoring import LiveAgent, score

    class Race(BaseCallback):
        """Scores the policy every ``check_freq`` env steps, off the clock; stops training once it beats the paper."""

        def _on_training_start(self) -> None:
            record.update(start=time.perf_counter(), paused=0.0, checks=[], beaten=False, next=check_freq)

        def _on_step(self) -> bool:
            if self.num_timesteps < record["next"]:
                return True
            record["next"] += check_freq
            t0 = time.perf_counter()
            s = score(LiveAgent(self.model, env_id, env_kwargs), suite="validation", name="candidate")
            record["paused"] += time.perf_counter() - t0
            train_s = t0 - record["start"] - (record["paused"] - (time.perf_counter() - t0))
            record["checks"].append({
                "steps": int(self.num_timesteps), "train_s": round(train_s, 1), "beats_paper": s.beats_paper,
                "acc_vs_paper": [s.acc_vs_paper.mean, s.acc_vs_paper.lo, s.acc_vs_paper.hi],
                "friction_vs_paper": [s.friction_vs_paper.mean, s.friction_vs_paper.lo, s.friction_vs_paper.hi],
                "jolts": s.jolts,
            })  # fmt: skip
            if s.beats_paper:
                record["beaten"] = True
                return False
            return True

    return Race()


def race(config: str, seed: int, check_freq: int = 2000, max_steps: int | None = None) -> RaceResult:
    """One training run of ``config`` (a key of :data:`CONFIGS`) timed to its first validation win."""
    from agents.config import default_env_kwargs
    from agents.train import parse_args, train

    argv = [*CONFIGS[config]["argv"], "--seed", str(seed), "--no-progress", "--checkpoint-freq", "0"]
    if max_steps is not None:
        argv += ["--timesteps", str(max_steps)]
    with tempfile.TemporaryDirectory() as tmp:
        args = parse_args([*argv, "--run-root", tmp])
        env_kwargs = default_env_kwargs(args.env) if args.env_kwargs is None else args.env_kwargs
        record: dict[str, Any] = {}
        load0 = os.getloadavg()[0]
        run_dir = train(args, callbacks=[_race_callback(check_freq, args.env, env_kwargs, record)])
        meta = json.loads((run_dir / "meta.json").read_text())
    checks = record["checks"]
    if record["beaten"]:
        train_s = checks[-1]["train_s"]
    else:  # the whole run, scoring excluded
        train_s = round(float(meta["wall_time_s"]) - record["paused"], 1)
    return RaceResult(config, seed, record["beaten"], train_s, int(meta["timesteps_done"]), checks,
                      (load0, os.getloadavg()[0]))  # fmt: skip


def run(seeds: list[int], check_freq: int = 2000, max_steps: dict[str, int] | None = None) -> list[RaceResult]:
    """Both configurations for every seed, interleaved (seed by seed) so that load on a shared machine hits both."""
    out = []
    for seed in seeds:
        for config in CONFIGS:
            out.append(race(config, seed, check_freq, (max_steps or {}).get(config)))
    return out


def report(results: list[RaceResult]) -> str:
    lines = [
        "## 6. Training: wall time to the first validation check that beats the paper's controller",
        "",
        "Both paired intervals (RMS acceleration error and apparent static friction against PI + fuzzy) below zero"
        " and no jolt, on the validation suite; scoring off the clock.  A run that never beats it counts at its whole"
        " length, marked `no`.",
        "",
        "| configuration | seed | beats the paper | training wall time (s) | env steps | load (start / end) |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {CONFIGS[r.config]['label']} | {r.seed} | {'yes' if r.beaten else 'no'} | {r.train_s:.0f} | {r.steps} | "
            f"{r.load[0]:.2f} / {r.load[1]:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.train_bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds (default: 0)")
    parser.add_argument("--check-freq", type=int, default=2000, help="env steps between checks (default: %(default)s)")
    parser.add_argument(
        "--max-steps-shipped", type=int, default=40_000,
        help="stop the shipped configuration's run here if it has not won (default: %(default)s of its 1e5)",
    )  # fmt: skip
    parser.add_argument("--out", type=Path, default=Path("results/bench"), help="output folder (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.check_freq < 1 or any(s < 0 for s in args.seeds):
        raise ValueError("--check-freq must be positive and --seeds non-negative")
    results = run(args.seeds, args.check_freq, {"shipped": args.max_steps_shipped})
    args.out.mkdir(parents=True, exist_ok=True)
    text = report(results)
    (args.out / "train_bench.md").write_text(text)
    (args.out / "train_bench.json").write_text(json.dumps([r.__dict__ for r in results], indent=2, default=float))
    print(text)
    return 0


if __name__ == "__main__":
    from experiments.cli import run_cli

    sys.exit(run_cli(main))
