"""Robustness sweeps: how each controller holds up as the rig departs from its model.

    python -m experiments.robustness                          # every axis, every controller and shipped agent
    python -m experiments.robustness --quick                  # three values an axis, two rigs a point (smoke run)
    python -m experiments.robustness --axes static_friction sensing_delay --agents sac_damped
    python -m experiments.robustness --axes "trim_error=-1,0,1"   # an axis at values of your own

One axis at a time, the controller keeps its nominal design (it is built from the nominal ``PlantParams``, as on a
real rig whose owner tuned it to the datasheet) and the rig's truth moves.  An axis is a name, its values and a way
to change the true parameters (:data:`AXES`, the one table the sweep, the docs and the tests read): ``scale``
multiplies the rig's own value, ``offset`` adds to it, ``set`` replaces it.  Every point (axis, value) is measured on
a set of rigs drawn from the training randomisation (``--rigs``, from seeds of the sweep's own range), each with
the cases that tell the story (:data:`CASES`: two steps, a ramp, a rest, random motion), so that at the nominal
value a point is those rigs as they are.

Each point gives the suite's metrics (``gc_env.suites``: failures scored as the worst outcome, never dropped):
RMS acceleration error reduction against passive, static friction reduction, peak velocity and position errors,
motion at rest, jolts, and failures (slack cable, end stop, and a diverging oscillation, detected as such before it
turns into NaN: :func:`oscillation`).  The **robustness score** of a controller on an axis is the fraction of the
axis's values at which it has no failure, no jolt and no motion at rest, and keeps at least half of its nominal
acceleration error reduction.

Writes ``robustness.csv`` (axis x value x controller), ``scores.csv`` (axis x controller), ``cases.csv`` (every
case), one figure per axis group and the score heatmap to ``results/robustness/`` (``--out``);
``python -m experiments.docs --robustness results/robustness`` turns them into docs/robustness.md.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.robustness import (
    AXES,
    AXIS_NAMES,
    CASES,
    KEEP_SHARE,
    QUICK_RIGS,
    RIGS,
    SEED,
    Axis,
    build_cases,
    case_metrics,
    label_rows,
    oscillation,
    parse_axes,
    point_table,
    quick_axes,
    score_axis,
)
from experiments import compare
from experiments.cli import usable_cores
from gc_env import suites

__all__ = [
    "AXES", "AXIS_NAMES", "CASES", "KEEP_SHARE", "QUICK_RIGS", "RIGS", "SEED", "Axis", "RobustnessSpec", "build_cases",
    "case_metrics", "main", "oscillation", "parse_axes", "point_table", "quick_axes", "score_axis", "sweep",
]  # fmt: skip



@dataclass(frozen=True)
class RobustnessSpec:
    """What a worker process rebuilds the sweep's cases and controllers from (as :class:`compare.SuiteSpec`)."""

    axes: tuple[Axis, ...]
    rigs: int
    include_agents: bool = True
    names: tuple[str, ...] | None = None
    directory: Path | None = None
    controllers: tuple[str, ...] | None = None
    seed: int = SEED

    def build(self) -> tuple[list[suites.Case], list[compare.Entry]]:
        entries = compare.controllers(self.include_agents, None if self.names is None else list(self.names), self.directory)
        if self.controllers is not None:
            entries = [e for e in entries if "agent" in e.kind or e.name in self.controllers or e.name == "passive"]
        return build_cases(self.axes, self.rigs, self.seed), entries


def sweep(spec: RobustnessSpec, jobs: int = 1, progress: bool = True) -> list[dict[str, Any]]:
    """Every controller on every case of the sweep: the scored rows (``gc_env.suites.score_rows``), with ``axis``,
    ``value`` and ``rig`` columns."""
    cases, entries = spec.build()
    rows, _ = compare.evaluate(cases, entries, progress=progress, jobs=jobs, spec=spec, metrics=case_metrics)
    label_rows(rows, spec.axes)
    return rows


def write_rows(rows: list[dict[str, Any]], path: Path) -> None:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)


def plot_axes(points: list[dict[str, Any]], axes: tuple[Axis, ...], out: Path, metric: str = "acc_reduction") -> list[Path]:
    """One figure per axis group: a panel per axis, the metric against the value, a line per controller with its
    rig-level interval as a band, the nominal value marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(p["controller"] for p in points))
    colors = {n: plt.get_cmap("tab20")(i % 20) for i, n in enumerate(names)}
    paths = []
    for group in dict.fromkeys(a.group for a in axes):
        mine = [a for a in axes if a.group == group]
        cols = min(3, len(mine))
        rows_ = math.ceil(len(mine) / cols)
        fig, grid = plt.subplots(rows_, cols, figsize=(5.2 * cols, 3.6 * rows_ + 1.0), squeeze=False)
        for ax, axis in zip(grid.flat, mine, strict=False):
            for name in names:
                pts = sorted((p for p in points if p["axis"] == axis.name and p["controller"] == name), key=lambda p: p["value"])
                if not pts:
                    continue
                x = np.array([p["value"] for p in pts])
                y = 100 * np.array([p[metric] for p in pts])
                style = "--" if name.startswith("oracle") else "-"
                ax.plot(x, y, style, marker=".", lw=1.2, color=colors[name], label=name)
                if metric == "acc_reduction":
                    lo, hi = 100 * np.array([p["acc_lo"] for p in pts]), 100 * np.array([p["acc_hi"] for p in pts])
                    if np.isfinite(lo).all():
                        ax.fill_between(x, lo, hi, color=colors[name], alpha=0.12, lw=0)
            ax.axvline(axis.nominal, color="k", lw=0.8, ls=":")
            if axis.kind == "scale" and min(axis.values) > 0:
                ax.set_xscale("log")
            ax.set_title(axis.name, fontsize=10)
            ax.set_xlabel(axis.label, fontsize=8)
            ax.set_ylabel("RMS acc. error reduction vs passive (%)" if metric == "acc_reduction" else metric, fontsize=8)
            ax.grid(alpha=0.3)
        for ax in list(grid.flat)[len(mine) :]:
            ax.set_visible(False)
        handles, labels = grid.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=min(6, len(labels)), fontsize=7)
        fig.suptitle(f"Robustness: {group} (dotted: nominal; bands: 95% interval over rigs)", fontsize=11)
        fig.tight_layout(rect=(0, 0.12 if len(labels) > 6 else 0.08, 1, 0.96))
        path = out / f"robustness_{group.replace(' ', '_')}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_heatmap(scores: list[dict[str, Any]], out: Path) -> Path:
    """The robustness scores, controllers x axes, the number of passing values in each cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(s["controller"] for s in scores))
    axes = list(dict.fromkeys(s["axis"] for s in scores))
    grid = np.full((len(names), len(axes)), np.nan)
    for s in scores:
        grid[names.index(s["controller"]), axes.index(s["axis"])] = s["score"]
    fig, ax = plt.subplots(figsize=(0.55 * len(axes) + 3.5, 0.38 * len(names) + 2.2))
    im = ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
    for s in scores:
        i, j = names.index(s["controller"]), axes.index(s["axis"])
        ax.text(j, i, f"{s['passing']}/{s['values']}", ha="center", va="center", fontsize=6)
    ax.set_xticks(range(len(axes)), axes, rotation=60, ha="right", fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.set_title("Robustness score: share of an axis's values with no failure, jolt or rest motion\n"
                 f"and at least {KEEP_SHARE:.0%} of the nominal acceleration error reduction", fontsize=9)  # fmt: skip
    fig.colorbar(im, ax=ax, fraction=0.03)
    fig.tight_layout()
    path = out / "scores.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


CLASSICAL_ALIASES = {
    "passive": "passive", "pi": "PI", "paper": "PI + fuzzy (paper)", "kick": compare.KICK, "damped": compare.DAMPED,
    "oracle": "oracle", "oracle_damped": compare.DAMPED_ORACLE,
}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m experiments.robustness",
        description="Sweep the rig's truth one axis at a time, each controller kept at its nominal design.",
    )
    parser.add_argument("--controllers", nargs="+", metavar="NAME",
                        help=f"classical controllers and oracles ({', '.join(CLASSICAL_ALIASES)}; default all; "
                             "passive is always run: the reductions are against it)")  # fmt: skip
    parser.add_argument("--agents", nargs="*", metavar="NAME", default=None,
                        help="shipped agents (default: every one; give none, --agents with no name, for none)")  # fmt: skip
    parser.add_argument("--agents-dir", type=compare._existing_agents_dir, default=None,
                        help="a folder of agents in the shipped format, swept in addition to the shipped ones")  # fmt: skip
    parser.add_argument(
        "--axes", nargs="+", metavar="AXIS[=V1,V2,...]", help=f"axes to sweep (default all: {', '.join(AXIS_NAMES)})"
    )
    parser.add_argument("--rigs", type=int, default=None, help=f"rigs per point (default {RIGS}; --quick {QUICK_RIGS})")
    parser.add_argument("--quick", action="store_true", help="each axis at its ends and nominal, on two rigs (smoke run)")
    parser.add_argument("--out", type=Path, default=Path("results/robustness"), help="output folder (default %(default)s)")
    parser.add_argument("--jobs", type=int, default=usable_cores(), help="worker processes (default %(default)s)")
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    axes = parse_axes(args.axes)
    if args.quick:
        axes = quick_axes(axes)
    rigs = args.rigs if args.rigs is not None else (QUICK_RIGS if args.quick else RIGS)
    if not 1 <= rigs <= 100:
        parser.error(f"--rigs {rigs} must be in [1, 100]")
    if args.jobs < 1:
        parser.error(f"--jobs {args.jobs} must be at least 1")
    controllers = None
    if args.controllers:
        unknown = [c for c in args.controllers if c not in CLASSICAL_ALIASES and c not in CLASSICAL_ALIASES.values()]
        if unknown:
            parser.error(f"unknown controller(s) {unknown}; known: {', '.join(CLASSICAL_ALIASES)}")
        controllers = tuple(CLASSICAL_ALIASES.get(c, c) for c in args.controllers)
    include_agents = args.agents is None or bool(args.agents) or args.agents_dir is not None
    names = tuple(args.agents) if args.agents else None
    spec = RobustnessSpec(axes, rigs, include_agents, names, args.agents_dir, controllers)
    build_cases(axes, rigs)  # an invalid value fails here, before anything runs or is written
    spec.build()  # unknown agents too
    start = time.perf_counter()
    rows = sweep(spec, jobs=args.jobs, progress=not args.no_progress)
    points = point_table(rows, axes)
    names_run = list(dict.fromkeys(p["controller"] for p in points))
    scores = [score_axis(points, a, n) for a in axes for n in names_run]
    elapsed = time.perf_counter() - start
    args.out.mkdir(parents=True, exist_ok=True)
    write_rows(rows, args.out / "cases.csv")
    write_rows(points, args.out / "robustness.csv")
    write_rows(scores, args.out / "scores.csv")
    cases = len({(r["case"], r["plant"]) for r in rows})
    meta = {
        "command": "python -m experiments.robustness " + " ".join(argv if argv is not None else sys.argv[1:]),
        "axes": len(axes), "points": sum(len(a.values) for a in axes), "rigs_per_point": rigs,
        "cases_per_controller": cases, "controllers": len(names_run), "wall_time_s": round(elapsed, 1),
        "jobs": args.jobs,
    }  # fmt: skip
    write_rows([meta], args.out / "run.csv")
    if not args.no_plots:
        plot_axes(points, axes, args.out)
        plot_heatmap(scores, args.out)
    print(takeaway(scores, names_run, axes))
    print(f"{len(axes)} axes, {meta['points']} points x {rigs} rigs, {cases} cases per controller x {len(names_run)} "
          f"controllers in {elapsed:.0f} s; wrote {args.out}/robustness.csv, scores.csv, cases.csv and figures")  # fmt: skip
    return 0


def takeaway(scores: list[dict[str, Any]], names: list[str], axes: tuple[Axis, ...]) -> str:
    """Per controller: its mean score and the axes it is least robust on."""
    lines = ["robustness score (share of an axis's values passed), mean over axes; least robust axes:"]
    width = max(len(n) for n in names)
    for name in names:
        mine = [s for s in scores if s["controller"] == name]
        mean = float(np.mean([s["score"] for s in mine]))
        low = sorted(mine, key=lambda s: s["score"])[:3]
        worst = ", ".join(f"{s['axis']} {s['passing']}/{s['values']}" for s in low if s["score"] < 1) or "none below 1"
        lines.append(f"  {name:<{width}}  {mean:.2f}  {worst}")
    return "\n".join(lines)


if __name__ == "__main__":
    from experiments.cli import run_cli

    sys.exit(run_cli(main))
