"""Training benchmark: the wall time until a training run's policy first beats the paper's controller on the
validation suite, for today's shipped configuration and for the recommended one, side by side in one run; and the
recommended configuration's seeds, each trained as a user would and scored on the validation suite.

    python -m experiments.bench --train                  # the whole bench and this section (long: minutes per run)
    python -m experiments.train_bench --seeds 0 1        # this section alone
    python -m experiments.train_bench --recommended-seeds 0 1 2 3 4   # python -m agents.train --seed S, timed, scored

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
import shlex
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.config import DEFAULT_ENV_KWARGS

__all__ = ["CONFIGS", "RaceResult", "race", "report", "run", "seeds_report", "train_seeds"]

#: sac_residual_kick's training (the agent is retired; its metadata is in git history): SB3 SAC, the residual env's
#: entry of the SAC hyperparameters as it was shipped (agents/hyperparams/sac_v1.yml), evaluations every 5000 steps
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

    # no wall-time cap: the race's own scoring pauses would count against it
    argv = [*CONFIGS[config]["argv"], "--seed", str(seed), "--no-progress", "--checkpoint-freq", "0", "--time-limit", "0"]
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


def _interval(v: list[float], scale: float, digits: int, unit: str) -> str:
    mean, lo, hi = v[:3]
    return f"{scale * mean:+.{digits}f}{unit} [{scale * lo:+.{digits}f}, {scale * hi:+.{digits}f}]"


def report(results: list[RaceResult], command: str | None = None) -> str:
    """Markdown: per run, the training wall time to its first winning check; then every check.  ``command``: the
    command that ran it, named at the top."""
    lines = [
        "## 6. Training: wall time to the first validation check that beats the paper's controller",
        "",
        (f"Written by `{command}`. " if command else "")
        + "Both paired intervals (RMS acceleration error and apparent static friction against PI + fuzzy) below zero"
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
    lines += [
        "",
        "Every check:",
        "",
        "| configuration | seed | env steps | training wall time (s) | RMS acc. error vs paper | static friction vs "
        "paper (N) | jolts | beats |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        for c in r.checks:
            lines.append(
                f"| {r.config} | {r.seed} | {c['steps']} | {c['train_s']:.0f} | {_interval(c['acc_vs_paper'], 100, 1, '%')} | "
                f"{_interval(c['friction_vs_paper'], 1, 4, '')} | {c['jolts']} | {'yes' if c['beats_paper'] else 'no'} |"
            )
    return "\n".join(lines) + "\n"


def train_seeds(seeds: list[int], out: Path, extra: list[str] | None = None) -> list[dict[str, Any]]:
    """``python -m agents.train --seed S`` (the recommended configuration) for each seed, one after the other, each
    in its own process as a user runs it: the process's wall and CPU time and the load around it, then the agent
    (``out/agents/seed<S>``) scored on the validation suite."""
    import resource
    import subprocess

    from agents.pretrained import load_pretrained
    from agents.scoring import score

    rows = []
    for seed in seeds:
        name = f"seed{seed}"
        cmd = [sys.executable, "-m", "agents.train", "--seed", str(seed), *(extra or []), "--save-as", name,
               "--save-dir", str(out / "agents"), "--run-root", str(out / "runs"), "--no-progress"]  # fmt: skip
        load0, cpu0 = os.getloadavg()[0], resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        row: dict[str, Any] = {"seed": seed, "command": shlex.join(["python", "-m", "agents.train", *cmd[3:]]),
                               "wall_s": round(wall, 1), "cpu_s": round(cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime
                               - cpu0.ru_stime, 1), "load_start": load0, "load_end": os.getloadavg()[0]}  # fmt: skip
        if done.returncode != 0:  # a failed run is the worst outcome, never a gap
            row.update(beats_paper=False, error=done.stderr.strip().splitlines()[-1:])
            rows.append(row)
            continue
        agent = load_pretrained(name, directory=out / "agents")
        s = score(agent, suite="validation", name=name)
        row.update(
            learn_wall_s=agent.meta["wall_time_s"], learn_cpu_s=agent.meta.get("cpu_time_s"),
            steps=agent.meta.get("timesteps_done"), kept=agent.meta.get("checkpoint", {}).get("timesteps"),
            acc_vs_paper=[s.acc_vs_paper.mean, s.acc_vs_paper.lo, s.acc_vs_paper.hi, s.acc_vs_paper.n],
            friction_vs_paper=[s.friction_vs_paper.mean, s.friction_vs_paper.lo, s.friction_vs_paper.hi,
                               s.friction_vs_paper.n],
            jolts=s.jolts, jolt_cases=s.jolt_cases, failures=s.failures, beats_paper=s.beats_paper,
            commit=agent.meta.get("git_commit"), finished=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        )  # fmt: skip
        rows.append(row)
        (out / "seeds.json").write_text(json.dumps(rows, indent=2, default=float))
    return rows


def seeds_report(rows: list[dict[str, Any]]) -> str:
    """The seeds' table (markdown)."""

    def ci(v: list[float], scale: float, unit: str) -> str:
        return f"{v[0] * scale:+.{1 if unit == '%' else 4}f}{unit} [{v[1] * scale:+.{1 if unit == '%' else 4}f}, " \
               f"{v[2] * scale:+.{1 if unit == '%' else 4}f}] (n={v[3]})"  # fmt: skip

    lines = [
        "| seed | process wall time (s) | its CPU time (s) | load (start / end) | env steps (kept) | RMS acc. error vs paper "
        "| static friction vs paper (N) | jolts | beats the paper |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "acc_vs_paper" not in r:
            lines.append(f"| {r['seed']} | {r['wall_s']:.0f} | {r['cpu_s']:.0f} | {r['load_start']:.1f} / {r['load_end']:.1f} "
                         f"| failed: {' '.join(r.get('error', []))} | | | | no |")  # fmt: skip
            continue
        lines.append(
            f"| {r['seed']} | {r['wall_s']:.0f} | {r['cpu_s']:.0f} | {r['load_start']:.1f} / {r['load_end']:.1f} | "
            f"{r['steps']} ({r['kept']}) | {ci(r['acc_vs_paper'], 100, '%')} | {ci(r['friction_vs_paper'], 1, '')} | "
            f"{r['jolts']}/{r['jolt_cases']} | {'yes' if r['beats_paper'] else 'no'} |"
        )
    wins = sum(bool(r["beats_paper"]) for r in rows)
    lines += ["", f"{wins} of {len(rows)} seeds beat the paper's controller on the validation suite."]
    commits = sorted({str(r["commit"]) for r in rows if r.get("commit")})
    times = [r["finished"] for r in rows if r.get("finished")]
    loads = [x for r in rows for x in (r["load_start"], r["load_end"])]
    first = rows[0].get("command", "python -m agents.train --seed S") if rows else ""
    head = (
        f"Written by `python -m experiments.train_bench --recommended-seeds {' '.join(str(r['seed']) for r in rows)}` "
        f"(each seed: `{first}` with its own seed and name, in its own process, then "
        f"`agents.scoring.score(agent, suite=\"validation\")`; paired against the paper's controller case by case)"
        + (f", at commit {', '.join(c[:7] + ('+dirty' if c.endswith('+dirty') else '') for c in commits)}" if commits else "")
        + (f", finished {times[0]} to {times[-1]}" if times else "")
        + (f", load average {min(loads):.1f} to {max(loads):.1f} on the 2 cores" if loads else "")
        + ". A 1-minute load average above 1 means other jobs shared the cores: the process's CPU time is then the "
        "better estimate of its wall time alone."
    )
    return head + "\n\n" + "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.train_bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds (default: 0)")
    parser.add_argument("--check-freq", type=int, default=2000, help="env steps between checks (default: %(default)s)")
    parser.add_argument(
        "--max-steps-shipped", type=int, default=40_000,
        help="stop the shipped configuration's run here if it has not won (default: %(default)s of its 1e5)",
    )  # fmt: skip
    parser.add_argument("--out", type=Path, default=Path("results/bench"), help="output folder (default: %(default)s)")
    parser.add_argument(
        "--recommended-seeds", type=int, nargs="+", default=None,
        help="instead: train the recommended configuration with these seeds and score each (default: not)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.check_freq < 1 or any(s < 0 for s in args.seeds + (args.recommended_seeds or [])):
        raise ValueError("--check-freq must be positive and --seeds non-negative")
    if args.recommended_seeds is not None:
        out = args.out.parent / "training" if args.out == Path("results/bench") else args.out
        out.mkdir(parents=True, exist_ok=True)
        text = seeds_report(train_seeds(args.recommended_seeds, out))
        (out / "seeds.md").write_text(text)
        print(text)
        return 0
    results = run(args.seeds, args.check_freq, {"shipped": args.max_steps_shipped})
    args.out.mkdir(parents=True, exist_ok=True)
    from gc_env.cli import invocation

    command = invocation("python -m experiments.train_bench", argv)
    text = report(results, command)
    (args.out / "train_bench.md").write_text(text)
    (args.out / "train_bench.json").write_text(json.dumps([r.__dict__ for r in results], indent=2, default=float))
    print(text)
    return 0


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
