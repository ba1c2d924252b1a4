"""Time the main job (``python -m experiments.compare``) and the robustness sweep as whole processes.

    python -m experiments.compare_bench                       # the main job at 10, 40 and 160 rigs, the sweeps
    python -m experiments.compare_bench --rigs 40 --no-sweep  # one size only
    python -m experiments.compare_bench --rigs 40 --no-sweep --repeat 5   # the quick runs too, medians of 5

Each command runs in its own process, as a user runs it (imports, agents' loading, both suites, writing the
results), ``--repeat`` times; the table gives the median wall time and the CPU time of the process and its
workers (user + system), and the machine's load before each run, since the machines these figures come from are
shared.  Writes ``timing.md`` and ``timing.csv`` to ``--out`` (default results/compare_bench), which
``python -m experiments.docs`` puts into docs/results.md and docs/robustness.md.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gc_env.cli import usable_cores, write_csv

__all__ = ["main", "time_command"]


#: the README's snippet that scores the recommended agent on the quick suite, as one process
QUICK_SCORE = 'score(agents.load_pretrained("sac_recommended"), suite="quick")'
QUICK_SCORE_CODE = "import agents; from agents.scoring import score; " + QUICK_SCORE


def time_command(argv: list[str]) -> tuple[float, float, float]:
    """(wall s, CPU s of the process and its children, 1-min load average before) of one run of ``argv``."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, load


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.compare_bench", description=__doc__.split("\n")[0])
    parser.add_argument(
        "--rigs", type=int, nargs="+", default=[10, 40, 160], help="held-out rigs per suite (default %(default)s)"
    )
    parser.add_argument("--repeats", type=int, default=1, help="runs of each command (median quoted; default %(default)s)")
    parser.add_argument("--no-sweep", action="store_true", help="leave out the robustness sweeps")
    parser.add_argument("--full-sweep", action="store_true", help="also the full sweep (else --quick only; the full "
                        "sweep writes its own time into its run.csv)")  # fmt: skip
    parser.add_argument("--no-quick", action="store_true",
                        help="leave out the quick runs (compare --quick, the README's score(agent, suite='quick'))")  # fmt: skip
    parser.add_argument("--out", type=Path, default=Path("results/compare_bench"))
    args = parser.parse_args(argv)
    if args.repeats < 1 or any(r < 1 for r in args.rigs):
        parser.error("--repeats and --rigs must be positive")
    py = sys.executable
    commands: list[tuple[str, list[str]]] = []
    with tempfile.TemporaryDirectory() as tmp:
        if not args.no_quick:  # what a newcomer runs first: the README says what each costs
            commands.append(("python -m experiments.compare --quick",
                             [py, "-m", "experiments.compare", "--quick", "--no-progress", "--out", f"{tmp}/quick"]))  # fmt: skip
            commands.append((QUICK_SCORE, [py, "-c", QUICK_SCORE_CODE]))
        for rigs in args.rigs:
            shown = f"python -m experiments.compare --rigs {rigs}"
            commands.append((shown, [py, "-m", "experiments.compare", "--rigs", str(rigs), "--no-progress", "--out",
                                     f"{tmp}/compare{rigs}"]))  # fmt: skip
        if not args.no_sweep:
            commands.append(
                (
                    "python -m experiments.robustness --quick",
                    [py, "-m", "experiments.robustness", "--quick", "--no-progress", "--out", f"{tmp}/rq"],
                )
            )
            if args.full_sweep:
                commands.append(("python -m experiments.robustness",
                                 [py, "-m", "experiments.robustness", "--no-progress", "--out", f"{tmp}/rf"]))  # fmt: skip
        rows = []
        for shown, cmd in commands:
            runs = [time_command(cmd) for _ in range(args.repeats)]
            wall = statistics.median(r[0] for r in runs)
            cpu = statistics.median(r[1] for r in runs)
            load = max(r[2] for r in runs)
            rows.append({"command": shown, "runs": len(runs), "wall_s": round(wall, 1), "cpu_s": round(cpu, 1),
                         "load_before": round(load, 2)})  # fmt: skip
            print(f"{shown}: {wall:.1f} s wall, {cpu:.1f} s CPU (load before {load:.2f})", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "timing.csv")
    lines = [
        f"Measured by `python -m experiments.compare_bench` on {usable_cores()} cores (each command as a whole process, "
        f"imports and writing included; median of {args.repeats} run(s); CPU: the process and its workers, user + "
        "system; the load average before a run says whether the machine was shared):",
        "",
        "| command | wall time (s) | CPU time (s) | load before |",
        "|---|---|---|---|",
        *(f"| `{r['command']}` | {r['wall_s']} | {r['cpu_s']} | {r['load_before']} |" for r in rows),
    ]
    (args.out / "timing.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}/timing.md and timing.csv")
    return 0


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
