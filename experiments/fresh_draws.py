"""Do agents beat the paper's controller on fresh draws of rigs, not only on the draw they were chosen on?

    python -m experiments.fresh_draws --agents-dir my_agents/ --suite-seeds 681317 965827 1271331

Each agent is scored (``agents.scoring.score``) on the test suite's design drawn afresh from each ``--suite-seed``
(other rigs, motions and seeds: ``gc_env.protocol.suites.build_suite(seed=...)``), against the paper's controller on the same
cases.  "Beats the paper" is :func:`gc_env.protocol.suites.better_than` (the rig-level intervals of the paired RMS
acceleration error and static friction changes below zero, the peak position error's not above zero, no jolt and
no motion at rest on any rig where the paper's controller holds the payload still, and on every other rig no more
jolt cases than the paper's).  Writes ``fresh_draws.md`` and ``fresh_draws.csv`` to ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from gc_env.cli import write_csv
from gc_env.protocol import stats, suites

__all__ = ["main"]


def _paired_group(rows: list[dict[str, Any]], name: str, group: str) -> stats.Stat:
    """The paired relative change of the RMS acceleration error against the paper's, over one group's cases."""
    from baselines.labels import PAPER

    ref = {(r["case"], r["plant"]): r for r in rows if r["controller"] == PAPER}
    mine = [r for r in rows if r["controller"] == name and r["group"] == group]
    values = [r["acc_scored"] / ref[(r["case"], r["plant"])]["acc_scored"] - 1.0 for r in mine]
    return stats.mean_ci(values, rigs=[r["plant"] for r in mine])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.fresh_draws", description=__doc__.split("\n")[0])
    parser.add_argument("--agents-dir", type=Path, required=True, help="agents in the shipped format")
    parser.add_argument("--agents", nargs="+", default=None, metavar="NAME", help="only these (default: all in the folder)")
    parser.add_argument("--suite-seeds", type=int, nargs="+", required=True, help="first seeds of the fresh draws (>= 100000)")
    parser.add_argument("--out", type=Path, default=Path("results/fresh_draws"))
    args = parser.parse_args(argv)
    import torch

    import agents
    from agents.pretrained import available
    from agents.scoring import score
    from baselines.labels import PAPER

    torch.set_num_threads(1)
    names = args.agents or available(args.agents_dir)
    if not names:
        parser.error(f"{args.agents_dir} holds no agent in the shipped format")
    for seed in args.suite_seeds:
        suites.build_suite("test", seed)  # a bad seed fails before any rollout
    rows = []
    for name in names:
        agent = agents.load_pretrained(name, args.agents_dir)
        for seed in args.suite_seeds:
            s = score(agent, suite="test", seed=seed, name=name)
            paper_jolts = sum(int(r["jolt"]) for r in s.rows if r["controller"] == PAPER and r["group"] in ("ramp", "rest"))
            rows.append({
                "agent": name, "suite_seed": seed, "beats_paper": int(s.beats_paper), "verdict": s.verdict.text(),
                "acc_vs_paper": s.acc_vs_paper.mean, "acc_lo": s.acc_vs_paper.lo, "acc_hi": s.acc_vs_paper.hi,
                "steps_vs_paper": _paired_group(s.rows, name, "step").mean,
                "random_vs_paper": _paired_group(s.rows, name, "random").mean,
                "friction_vs_paper": s.friction_vs_paper.mean, "friction_hi": s.friction_vs_paper.hi,
                "position_vs_paper": s.position_vs_paper.mean, "position_lo": s.position_vs_paper.lo,
                "jolts": s.jolts, "paper_jolts": paper_jolts, "rigs": s.acc_vs_paper.rigs, "cases": s.acc_vs_paper.n,
            })  # fmt: skip
            print(f"{name} on draw {seed}: beats the paper {s.verdict.text()} "
                  f"(acc {s.acc_vs_paper.format(100, 1, '%', True)}, jolts {s.jolts})", flush=True)  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "fresh_draws.csv")
    seeds = args.suite_seeds
    lines = [
        f"Written by `python -m experiments.fresh_draws --agents-dir {args.agents_dir} --suite-seeds "
        f"{' '.join(map(str, seeds))}`: the test suite's design drawn afresh from each seed ({rows[0]['rigs']} rigs, "
        f"{rows[0]['cases']} acceleration cases each); per draw, the paired change against the paper's controller "
        "(RMS acceleration error on all acceleration cases, on the steps, on random motion; static friction; peak "
        "position error) and whether the agent beats the paper (rig-level intervals, no jolt, no rest motion).",
        "",
        "| agent | draw | beats the paper | RMS acc. error vs paper | steps | random motion | static friction (N) | "
        "peak position error | jolts (the paper's on the draw) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['agent']} | {r['suite_seed']} | {r['verdict']} | {100 * r['acc_vs_paper']:+.1f}% "
            f"[{100 * r['acc_lo']:+.1f}, {100 * r['acc_hi']:+.1f}] | {100 * r['steps_vs_paper']:+.1f}% | "
            f"{100 * r['random_vs_paper']:+.1f}% | {r['friction_vs_paper']:+.4f} | {100 * r['position_vs_paper']:+.1f}% | "
            f"{r['jolts']} ({r['paper_jolts']}) |"
        )
    every = [n for n in names if all(r["beats_paper"] for r in rows if r["agent"] == n)]
    lines += ["", f"Beat the paper on every one of the {len(seeds)} draws: **{len(every)} of {len(names)}** agents"
              + (f" ({', '.join(every)})" if every else "") + "."]  # fmt: skip
    (args.out / "fresh_draws.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[-1:]))
    print(f"wrote {args.out}/fresh_draws.md and fresh_draws.csv")
    return 0


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
