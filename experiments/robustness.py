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

Each point gives the suite's metrics (``gc_env.protocol.suites``: failures scored as the worst outcome, never dropped):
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
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.pretrained import existing_agents_dir
from baselines import labels
from experiments import compare, figures
from gc_env.cli import usable_cores, write_csv
from gc_env.protocol import suites
from gc_env.protocol.robustness import (
    AXES,
    AXIS_NAMES,
    CASES,
    KEEP_SHARE,
    QUICK_RIGS,
    RIGS,
    SEED,
    Axis,
    build_cases,
    build_joint_cases,
    case_metrics,
    joint_draw,
    joint_table,
    label_rows,
    oscillation,
    parse_axes,
    point_table,
    quick_axes,
    score_axis,
    sweep_seed,
)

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
    joint: int = 0  # > 0: the joint draw of that many rigs (``gc_env.protocol.robustness.build_joint_cases``) instead
    suite: str = "test"
    wide: bool = False
    shipped: bool = True  # the shipped agents too (False: only ``directory``'s)

    def build(self) -> tuple[list[suites.Case], list[compare.Entry]]:
        names = None if self.names is None else list(self.names)
        entries = compare.controllers(self.include_agents, names, self.directory, shipped=self.shipped)
        if self.controllers is not None:
            entries = [e for e in entries if "agent" in e.kind or e.name in self.controllers or e.name == labels.PASSIVE]
        if self.joint:
            return build_joint_cases(self.joint, self.suite, self.wide), entries
        return build_cases(self.axes, self.rigs, self.seed), entries


def sweep(spec: RobustnessSpec, jobs: int = 1, progress: bool = True) -> list[dict[str, Any]]:
    """Every controller on every case of the sweep: the scored rows (``gc_env.protocol.suites.score_rows``), with ``axis``,
    ``value`` and ``rig`` columns."""
    cases, entries = spec.build()
    rows, _ = compare.evaluate(cases, entries, progress=progress, jobs=jobs, spec=spec, metrics=case_metrics)
    if not spec.joint:
        label_rows(rows, spec.axes)
    return rows


def figure_controllers(points: list[dict[str, Any]], limit: int = figures.MAX_LINES, keep: Sequence[str] = ()) -> list[str]:
    """The controllers the sweep's panels show (at most ``limit`` lines): passive, the paper's controller, the
    recommended agent, those named in ``keep`` and the oracle, then the others by their mean score over the axes
    (highest first), in the sweep's order; the rest are in the heatmap and the CSVs."""
    names = list(dict.fromkeys(p["controller"] for p in points))
    rank: dict[str, list[float]] = {}
    for p in points:
        rank.setdefault(p["controller"], []).append(float(p["acc_reduction"]))
    must = [labels.PASSIVE, labels.PAPER, compare.RECOMMENDED, *keep, labels.ORACLE]
    chosen = [n for n in must if n in names]
    others = sorted((n for n in names if n not in chosen and not n.startswith("oracle")),
                    key=lambda n: -float(np.nanmean(rank[n])))  # fmt: skip
    chosen += others[: max(0, limit - len(chosen))]
    return [n for n in names if n in chosen]


def plot_axes(
    points: list[dict[str, Any]], axes: tuple[Axis, ...], out: Path, metric: str = "acc_reduction", quick: bool = False,
    keep: Sequence[str] = (),
) -> list[Path]:
    """One figure per axis group: a panel per axis, the metric against the value, a line per controller (at most
    :data:`experiments.figures.MAX_LINES`, :func:`figure_controllers`) with its rig-level interval as a band, the
    nominal value marked; a controller far below the others is drawn clipped at the panel's edge, and said so."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = figure_controllers(points, keep=keep)
    style = figures.line_styles(names)
    paths = []
    for group in dict.fromkeys(a.group for a in axes):
        mine = [a for a in axes if a.group == group]
        cols = min(3, len(mine))
        rows_ = math.ceil(len(mine) / cols)
        fig, grid = plt.subplots(rows_, cols, figsize=(max(7.5, 5.4 * cols), 3.8 * rows_ + 1.4), squeeze=False)
        notes: list[str] = []
        for ax, axis in zip(grid.flat, mine, strict=False):
            series = {}
            for name in names:
                pts = sorted((p for p in points if p["axis"] == axis.name and p["controller"] == name), key=lambda p: p["value"])
                if pts:
                    series[name] = pts
            lo_lim, hi_lim, outside = figures.clipped_limits(
                {n: [100 * p[metric] for p in pts] for n, pts in series.items()}
            )
            for name, pts in series.items():
                x = np.array([p["value"] for p in pts])
                y = 100 * np.array([p[metric] for p in pts])
                st = style[name]
                ax.plot(x, np.clip(y, lo_lim, hi_lim), ls=st["ls"], marker=st["marker"] or ".", ms=4, lw=st["lw"],
                        color=st["color"], label=name)  # fmt: skip
                if metric == "acc_reduction" and name not in outside:
                    lo, hi = 100 * np.array([p["acc_lo"] for p in pts]), 100 * np.array([p["acc_hi"] for p in pts])
                    if np.isfinite(lo).all():
                        ax.fill_between(x, np.clip(lo, lo_lim, hi_lim), np.clip(hi, lo_lim, hi_lim), color=st["color"],
                                        alpha=0.22, lw=0)  # fmt: skip
                if name in outside:
                    notes.append(f"{name}: down to {np.nanmin(y):.0f}% (clipped at the edge)")
            if notes:
                ax.text(0.02, 0.03, "\n".join(notes), transform=ax.transAxes, fontsize=7, color="0.2", va="bottom",
                        bbox={"facecolor": "white", "edgecolor": "0.7", "pad": 2})  # fmt: skip
                notes = []
            ax.set_ylim(lo_lim, hi_lim)
            ax.axvline(axis.nominal, color="k", lw=0.8, ls=":")
            if axis.kind == "scale" and min(axis.values) > 0:
                ax.set_xscale("log")
            _value_ticks(ax, axis.values)
            ax.set_title(axis.name, fontsize=10)
            ax.set_xlabel(axis.label, fontsize=8)
            ax.set_ylabel("RMS acc. error reduction vs passive (%)" if metric == "acc_reduction" else metric, fontsize=8)
            ax.grid(alpha=0.3)
        for ax in list(grid.flat)[len(mine) :]:
            ax.set_visible(False)
        handles, labels = grid.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=8)
        title = f"Robustness: {group} (dotted: nominal; bands: 95% interval over rigs)"
        if quick:
            title = f"QUICK SMOKE RUN, not the sweep: {group} (few rigs and values; do not compare)"
        fig.suptitle(title, fontsize=11, color="#D55E00" if quick else "k")
        bottom = (0.03 + 0.03 * math.ceil(len(labels) / 4)) / max(1.0, rows_ * 0.8)
        fig.tight_layout(rect=(0, bottom, 1, 0.95))
        path = out / f"robustness_{group.replace(' ', '_')}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def _value_ticks(ax: Any, values: Sequence[float]) -> None:
    """Ticks at the axis's own values, written plainly (no "3x10^-1" minor labels running into each other); every
    other one when there are many."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

    vals = sorted(set(values))
    step = 1 if len(vals) <= 7 else 2
    shown = vals[::step]
    ax.xaxis.set_major_locator(FixedLocator(shown))
    ax.xaxis.set_major_formatter(matplotlib_formatter(shown))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.tick_params(axis="x", labelsize=7)


def matplotlib_formatter(values: Sequence[float]) -> Any:
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda v, _: f"{v:g}")


def plot_heatmap(scores: list[dict[str, Any]], out: Path, quick: bool = False) -> Path:
    """The robustness scores, controllers x axes, the number of passing values in each cell (dark text on light
    cells, white on dark ones, large enough to read)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(s["controller"] for s in scores))
    axes = list(dict.fromkeys(s["axis"] for s in scores))
    grid = np.full((len(names), len(axes)), np.nan)
    for s in scores:
        grid[names.index(s["controller"]), axes.index(s["axis"])] = s["score"]
    fig, ax = plt.subplots(figsize=(0.75 * len(axes) + 4.0, 0.45 * len(names) + 2.6))
    cmap = plt.get_cmap("RdYlGn")
    im = ax.imshow(grid, cmap=cmap, vmin=0, vmax=1, aspect="auto")
    for s in scores:
        i, j = names.index(s["controller"]), axes.index(s["axis"])
        r, g, b, _ = cmap(float(s["score"]))
        dark = 0.299 * r + 0.587 * g + 0.114 * b < 0.5
        ax.text(j, i, f"{s['passing']}/{s['values']}", ha="center", va="center", fontsize=8,
                color="white" if dark else "black")  # fmt: skip
    ax.set_xticks(range(len(axes)), axes, rotation=50, ha="right", fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    title = ("Robustness score: share of an axis's values with no failure, jolt or rest motion\n"
             f"and at least {KEEP_SHARE:.0%} of the nominal acceleration error reduction")  # fmt: skip
    if quick:
        title = "QUICK SMOKE RUN (few rigs, three values an axis): not the sweep's scores, do not compare\n" + title
    ax.set_title(title, fontsize=9, color="#D55E00" if quick else "k")
    fig.colorbar(im, ax=ax, fraction=0.03)
    fig.tight_layout()
    path = out / "scores.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m experiments.robustness",
        description="Sweep the rig's truth one axis at a time, each controller kept at its nominal design.",
    )
    parser.add_argument("--controllers", nargs="+", metavar="NAME",
                        help=f"classical controllers and oracles ({', '.join(labels.LABELS)}; default all; "
                             "passive is always run: the reductions are against it)")  # fmt: skip
    parser.add_argument("--agents", nargs="+", metavar="NAME", default=None, help="only these shipped agents (default: all)")
    parser.add_argument("--no-agents", action="store_true",
                        help="no shipped agents (the classical controllers only; with --agents-dir, that folder's only)")
    parser.add_argument("--agents-dir", type=existing_agents_dir, default=None,
                        help="a folder of agents in the shipped format, swept in addition to the shipped ones")  # fmt: skip
    parser.add_argument(
        "--axes", nargs="+", metavar="AXIS[=V1,V2,...]", help=f"axes to sweep (default all: {', '.join(AXIS_NAMES)})"
    )
    parser.add_argument("--rigs", type=int, default=None, help=f"rigs per point (default {RIGS}; --quick {QUICK_RIGS})")
    parser.add_argument("--quick", action="store_true", help="each axis at its ends and nominal, on two rigs (smoke run)")
    parser.add_argument("--suite", choices=("validation", "test"), default="test",
                        help="the draw of rigs (disjoint seeds): choose on validation, report on test "
                             "(default %(default)s)")  # fmt: skip
    parser.add_argument("--joint", type=int, default=0, metavar="N",
                        help="instead of the one-axis sweep: N rigs each departing on every axis at once, each value "
                             "drawn from its axis's joint range (gc_env.protocol.robustness.JOINT_RANGES: where the paper's "
                             "controller passes the one-axis sweep); writes joint.csv")  # fmt: skip
    parser.add_argument("--wide", action="store_true", help="with --joint: draw each value from the axis's whole sweep range")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default results/robustness; the validation draw: "
                             "results/robustness_validation; --quick: quick/ inside it)")  # fmt: skip
    parser.add_argument("--jobs", type=int, default=usable_cores(), help="worker processes (default %(default)s)")
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    if args.out is None:
        base = Path("results/robustness" if args.suite == "test" else "results/robustness_validation")
        args.out = base / "quick" if args.quick else base
    if args.joint and not 1 <= args.joint <= 500:
        parser.error(f"--joint {args.joint} must be in [1, 500] rigs")
    if args.wide and not args.joint:
        parser.error("--wide widens the joint draw's ranges: give --joint N")
    if args.joint and (args.axes or args.quick or args.rigs is not None):
        parser.error("--joint draws every axis at once: it takes no --axes, --quick or --rigs")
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
        unknown = [c for c in args.controllers if c not in labels.LABELS and c not in labels.LABELS.values()]
        if unknown:
            parser.error(f"unknown controller(s) {unknown}; known: {', '.join(labels.LABELS)}")
        controllers = tuple(labels.LABELS.get(c, c) for c in args.controllers)
    include_agents = not args.no_agents or args.agents_dir is not None
    names = tuple(args.agents) if args.agents else None
    spec = RobustnessSpec(axes, rigs, include_agents, names, args.agents_dir, controllers, sweep_seed(args.suite),
                          args.joint, args.suite, args.wide, shipped=not args.no_agents)  # fmt: skip
    cases = build_cases(axes, rigs, spec.seed) if not args.joint else build_joint_cases(args.joint, args.suite, args.wide)
    spec.build()  # unknown agents too (an invalid value failed above, before anything runs or is written)
    if not args.no_progress:  # a first line at once: the workers' start (each loads every controller) takes longer
        print(f"robustness: {len(axes) if not args.joint else 'every'} axes, {len(cases)} cases per controller"
              f"{f'; starting {args.jobs} workers' if args.jobs > 1 else ''} ...", file=sys.stderr, flush=True)  # fmt: skip
    import torch

    torch.set_num_threads(1)
    if args.joint:
        return joint_main(spec, args, argv)
    start = time.perf_counter()
    rows = sweep(spec, jobs=args.jobs, progress=not args.no_progress)
    points = point_table(rows, axes)
    names_run = list(dict.fromkeys(p["controller"] for p in points))
    scores = [score_axis(points, a, n) for a in axes for n in names_run]
    elapsed = time.perf_counter() - start
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "cases.csv")
    write_csv(points, args.out / "robustness.csv")
    write_csv(scores, args.out / "scores.csv")
    cases = len({(r["case"], r["plant"]) for r in rows})
    meta = {
        "command": "python -m experiments.robustness " + " ".join(argv if argv is not None else sys.argv[1:]),
        "axes": len(axes), "points": sum(len(a.values) for a in axes), "rigs_per_point": rigs,
        "cases_per_controller": cases, "controllers": len(names_run), "wall_time_s": round(elapsed, 1),
        "jobs": args.jobs, "suite": args.suite, "quick": int(args.quick),
    }  # fmt: skip
    write_csv([meta], args.out / "run.csv")
    if not args.no_plots:
        plot_axes(points, axes, args.out, quick=args.quick, keep=names or ())
        plot_heatmap(scores, args.out, quick=args.quick)
    print(takeaway(scores, names_run, axes, quick=args.quick))
    print(f"{len(axes)} axes, {meta['points']} points x {rigs} rigs, {cases} cases per controller x {len(names_run)} "
          f"controllers in {elapsed:.0f} s; wrote {args.out}/robustness.csv, scores.csv, cases.csv and figures")  # fmt: skip
    return 0


def joint_main(spec: RobustnessSpec, args: argparse.Namespace, argv: list[str] | None) -> int:
    """``--joint N``: the joint draw, scored as a sweep point per controller; writes ``joint.csv`` (controller rows),
    ``joint_cases.csv`` (every case), ``joint_rigs.csv`` (each rig's departures) and ``joint_run.csv``."""
    start = time.perf_counter()
    rows = sweep(spec, jobs=args.jobs, progress=not args.no_progress)
    table = joint_table(rows)
    elapsed = time.perf_counter() - start
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "joint_cases.csv")
    write_csv(table, args.out / "joint.csv")
    rigs = joint_draw(spec.joint, sweep_seed(spec.suite, joint=True), spec.wide)
    write_csv([{"rig": k + 1, **v} for k, (_, v) in enumerate(rigs)], args.out / "joint_rigs.csv")
    ranges = "wide" if spec.wide else "default"
    meta = {
        "command": "python -m experiments.robustness " + " ".join(argv if argv is not None else sys.argv[1:]),
        "suite": spec.suite, "rigs": spec.joint, "ranges": ranges, "cases_per_controller": len(rows) // max(len(table), 1),
        "controllers": len(table), "wall_time_s": round(elapsed, 1), "jobs": args.jobs,
    }  # fmt: skip
    write_csv([meta], args.out / "joint_run.csv")
    print(joint_takeaway(table, spec))
    print(f"wrote {args.out}/joint.csv, joint_cases.csv, joint_rigs.csv ({elapsed:.0f} s)")
    return 0


def joint_takeaway(table: list[dict[str, Any]], spec: RobustnessSpec) -> str:
    lines = [f"joint departures, {spec.suite} draw, {spec.joint} rigs ({'wide' if spec.wide else 'default'} ranges), "
             f"{len(CASES)} cases a rig:"]  # fmt: skip
    width = max(len(r["controller"]) for r in table)
    for r in table:
        lines.append(f"  {r['controller']:<{width}}  failures {r['failures']:>3}  jolts {r['jolts']:>2}  rest motion "
                     f"{r['rest_motion']:>2}  acc. reduction {100 * r['acc_reduction']:5.1f}%  "
                     f"steps {100 * r['step_reduction']:5.1f}%  friction {100 * r['friction_reduction']:5.1f}%  "
                     f"peak pos. {1e3 * r['peak_pos_error']:.1f} mm")  # fmt: skip
    return "\n".join(lines)


def takeaway(scores: list[dict[str, Any]], names: list[str], axes: tuple[Axis, ...], quick: bool = False) -> str:
    """Per controller: its mean score and the axes it is least robust on (a quick run's said to be a smoke test's:
    on two rigs and three values an axis, the scores do not compare with the sweep's)."""
    lines = ["robustness score (share of an axis's values passed), mean over axes; least robust axes:"]
    if quick:
        lines = ["QUICK SMOKE RUN: scores on two rigs and three values an axis, NOT the sweep's (they do not compare "
                 "with python -m experiments.robustness without --quick); mean over axes; least robust axes:"]
    width = max(len(n) for n in names)
    for name in names:
        mine = [s for s in scores if s["controller"] == name]
        mean = float(np.mean([s["score"] for s in mine]))
        low = sorted(mine, key=lambda s: s["score"])[:3]
        worst = ", ".join(f"{s['axis']} {s['passing']}/{s['values']}" for s in low if s["score"] < 1) or "none below 1"
        lines.append(f"  {name:<{width}}  {mean:.2f}  {worst}")
    return "\n".join(lines)


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
