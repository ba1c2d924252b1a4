"""Stability margins of the linear-model-based controllers, on the nominal rig and across the departure set.

    python -m experiments.margins                    # the table, margins.csv, margins.md and margins.png
    python -m experiments.margins --sample 256       # more points drawn inside the departure set

For each controller designed on a linear model (the paper's PI, the cable damping and the state feedback, each in
its robust design, the default, and in its nominal-model design) the loop broken at the torque command
(``baselines.margins``: the ZOH elastic model with the servo lag, the Butterworth, the controller's own paths, the
extra sensing delay as ``z^-k`` and the strain gauge's gain error) is read with python-control's
``stability_margins``: the gain margin (dB), the phase margin (degrees) and the delay margin (samples of extra delay
the loop tolerates).  On the nominal rig, the least over the stroke (mid-stroke and both ends); over the departure
set (``baselines.margins.DEFAULT_DEPARTURES``, the robustness axes' joint ranges: the nominal rig, each axis's ends
alone, every combination of the stiffness, inertia, motor-lag and delay ends with the rest at either end, and
``--sample`` points drawn inside), the worst point, and how many of the set's models each loop leaves unstable.
Nothing here is chosen: it reads the designs.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from gc_env import PlantParams
from gc_env.cli import write_csv

__all__ = ["controllers", "main", "margins_table"]


def controllers(p: PlantParams) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Name -> ``(Cn, Cd)`` of every linear-model-based controller designed on ``p``
    (``baselines.margins.controller_polynomials``)."""
    from baselines import design, state_feedback
    from baselines.damping_design import default_damping, robust_default_damping
    from baselines.margins import controller_polynomials

    pi = design.default_gains(p)
    nominal_state = state_feedback.default_state_design(p)
    robust_state = state_feedback.robust_default_state_design(p)
    leaks = (state_feedback.VELOCITY_LEAK, state_feedback.POSITION_LEAK)
    return {
        "PI (paper)": controller_polynomials(p, pi),
        "cable damping (robust design)": controller_polynomials(p, pi, robust_default_damping(p)),
        "cable damping (nominal design)": controller_polynomials(p, pi, default_damping(p)),
        "state feedback (robust design)": controller_polynomials(
            p, pi, robust_state.damping, (robust_state.gains.kv, robust_state.gains.kp), leaks
        ),
        "state feedback (nominal design)": controller_polynomials(
            p, pi, nominal_state.damping, (nominal_state.gains.kv, nominal_state.gains.kp), leaks
        ),
    }


def margins_table(p: PlantParams, sample: int = 64, seed: int = 0) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """``(summary, points)``: per controller its margins on the nominal rig and at the worst point of the departure
    set; and every (controller, point, height) row."""
    from baselines.design import stroke_positions
    from baselines.margins import DEFAULT_DEPARTURES, departure_sample, loop_margins

    points = departure_sample(DEFAULT_DEPARTURES, sample, seed, corners=True)
    rows: list[dict[str, Any]] = []
    summary = []
    paper_holds: set[tuple[int, float]] = set()  # (point, height) where the paper's PI loop is stable
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's note that it falls back to the frequency-response method
        for name, c in controllers(p).items():
            mine = []
            for i, point in enumerate(points):
                q, gauge = DEFAULT_DEPARTURES.apply(p, point)
                for z in stroke_positions(q):
                    m = loop_margins(c, q, z, gauge)
                    mine.append({"controller": name, "point": i, "height": z, **point, "gain_margin_db": m.gain_margin,
                                 "phase_margin_deg": m.phase_margin, "delay_margin": m.delay_margin,
                                 "stable": int(m.stable), "radius": m.radius})  # fmt: skip
            rows += mine
            if not paper_holds:
                paper_holds = {(r["point"], r["height"]) for r in mine if r["stable"]}
            nominal = [r for r in mine if r["point"] == 0]
            worst_dm = min(mine, key=lambda r: r["delay_margin"])
            worst_gm = min(mine, key=lambda r: r["gain_margin_db"])
            firm = [r for r in mine if r["stable"]]
            alone = [r for r in mine if len(points[r["point"]]) <= 1]  # the nominal rig and each axis's ends alone
            worst_alone = min(alone, key=lambda r: r["delay_margin"])
            held = [r for r in alone if (r["point"], r["height"]) in paper_holds]
            worst_held = min(held, key=lambda r: r["delay_margin"])
            summary.append({
                "controller": name,
                "nominal_gain_margin_db": min(r["gain_margin_db"] for r in nominal),
                "nominal_phase_margin_deg": min(r["phase_margin_deg"] for r in nominal),
                "nominal_delay_margin": min(r["delay_margin"] for r in nominal),
                "worst_gain_margin_db": worst_gm["gain_margin_db"],
                "worst_delay_margin": worst_dm["delay_margin"],
                "worst_point": _describe(points[worst_dm["point"]], worst_dm["height"]),
                "worst_stable_gain_margin_db": min((r["gain_margin_db"] for r in firm), default=math.nan),
                "worst_stable_delay_margin": min((r["delay_margin"] for r in firm), default=math.nan),
                "unstable_models": len(mine) - len(firm),
                "models": len(mine),
                "one_axis_gain_margin_db": min(r["gain_margin_db"] for r in alone),
                "one_axis_delay_margin": worst_alone["delay_margin"],
                "one_axis_worst_point": _describe(points[worst_alone["point"]], worst_alone["height"]),
                "one_axis_unstable": sum(not r["stable"] for r in alone),
                "one_axis_models": len(alone),
                "held_gain_margin_db": min(r["gain_margin_db"] for r in held),
                "held_delay_margin": worst_held["delay_margin"],
                "held_worst_point": _describe(points[worst_held["point"]], worst_held["height"]),
                "held_unstable": sum(not r["stable"] for r in held),
                "held_models": len(held),
            })  # fmt: skip
    return summary, rows


def _describe(point: dict[str, float], z: float) -> str:
    parts = [f"{k.replace('_scale', '')} {v:g}" for k, v in point.items()]
    return ", ".join(parts + [f"height {z:+.2f} m"]) if parts else f"nominal, height {z:+.2f} m"


def _fmt(x: float, digits: int = 1) -> str:
    if math.isinf(x):
        return "none" if x > 0 else "unstable"
    return "n/a" if math.isnan(x) else f"{x:.{digits}f}"


def markdown(summary: list[dict[str, Any]], command: str, sample: int) -> str:
    head = [
        f"Written by `{command}` (baselines.margins: the discrete loop broken at the torque command, python-control's "
        f"stability_margins; the departure set baselines.margins.DEFAULT_DEPARTURES with {sample} points drawn inside).",
        "",
        "The least over the stroke (three payload heights) on the nominal rig; over the set's one-axis departures (each "
        "axis at each end of its joint range alone, the sweep's protocol: the worst point named); over the whole set "
        "(with the box's corners and the points inside, where axes depart together): how many models the loop leaves "
        "unstable, and the least margins where it is stable. A negative phase margin is that of a crossover at a "
        "cable mode; the delay margin (extra samples of sensing delay the loop tolerates) is the least over every "
        "crossover.",
        "",
        "The paper's own PI loop is not stable on every one-axis departure of the linear model (the softest cable "
        "and the shortest loss time at the top of the stroke, which the rig's friction and nonlinearity hold in the "
        "sweep): the columns *where the paper's PI holds* leave those models out.",
        "",
        "| controller | nominal: gain margin (dB) | nominal: phase margin (deg) | nominal: delay margin (samples) | "
        "one axis at a time: models unstable | one axis at a time, where the paper's PI holds: least gain margin (dB) | "
        "... least delay margin (samples), where | whole set: models unstable | whole set, where stable: least gain "
        "margin (dB) / delay margin (samples) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        head.append(
            f"| {s['controller']} | {_fmt(s['nominal_gain_margin_db'])} | {_fmt(s['nominal_phase_margin_deg'])} | "
            f"{_fmt(s['nominal_delay_margin'], 2)} | {s['one_axis_unstable']} of {s['one_axis_models']} | "
            f"{_fmt(s['held_gain_margin_db'])} | {_fmt(s['held_delay_margin'], 2)} ({s['held_worst_point']}) | "
            f"{s['unstable_models']} of {s['models']} | {_fmt(s['worst_stable_gain_margin_db'])} / "
            f"{_fmt(s['worst_stable_delay_margin'], 2)} |"
        )
    return "\n".join(head)


def plot(rows: list[dict[str, Any]], out: Path) -> Path:
    """Two panels: each controller's delay margin and gain margin over the set's models, sorted (an unstable model
    at the floor: 0 samples, and the lowest gain margin drawn)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r["controller"] for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    for name in names:
        mine = [r for r in rows if r["controller"] == name]
        dm = np.sort([min(r["delay_margin"], 12.0) for r in mine])
        gm = np.sort([r["gain_margin_db"] if r["stable"] else -5.0 for r in mine])
        gm = np.clip(gm, -5.0, 20.0)
        share = np.arange(1, len(mine) + 1) / len(mine)
        axes[0].step(share, dm, where="post", label=name)
        axes[1].step(share, gm, where="post", label=name)
    axes[0].axhline(2.0, color="k", lw=0.8, ls=":")
    axes[1].axhline(6.0, color="k", lw=0.8, ls=":")
    axes[0].set_ylabel("delay margin (samples; 0: unstable; capped at 12)")
    axes[1].set_ylabel("gain margin (dB; -5: unstable; capped at 20)")
    for ax in axes:
        ax.set_xlabel("share of the departure set's models (rig x payload height), sorted")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Margins across the departure set (dotted: the targets, 2 samples and 6 dB)", fontsize=11)
    fig.tight_layout()
    path = out / "margins.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.margins", description=__doc__.split("\n")[0])
    parser.add_argument("--sample", type=int, default=64, help="points drawn inside the departure set (default %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="their seed (default %(default)s)")
    parser.add_argument("--out", type=Path, default=Path("results/margins"), help="output folder (default %(default)s)")
    parser.add_argument("--no-plots", action="store_true")
    args = parser.parse_args(argv)
    if not 0 <= args.sample <= 10_000:
        parser.error(f"--sample {args.sample} must be in [0, 10000]")
    p = PlantParams()
    summary, rows = margins_table(p, args.sample, args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, data in (("margins.csv", summary), ("margins_points.csv", rows)):
        write_csv(data, args.out / name)
    command = "python -m experiments.margins " + " ".join(argv if argv is not None else sys.argv[1:])
    text = markdown(summary, command.strip(), args.sample)
    (args.out / "margins.md").write_text(text + "\n")
    if not args.no_plots:
        plot(rows, args.out)
    print(text)
    for s in summary:
        print(f"  {s['controller']}: least delay margin at {s['worst_point']}")
    return 0


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
