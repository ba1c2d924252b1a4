"""The trade-off between the cable damping's nominal gain and its robustness, measured on the rig.

    python -m experiments.tradeoff --suite validation --kd 9.6e-6 2e-5 4e-5 8.5e-5

For each damping gain ``kd`` (the robust design's lead, ``baselines.damping_design.robust_default_damping``), and for
the nominal-model design itself: the paired change of the RMS acceleration error against the paper's controller on
the suite (rig-level interval), the passing values of the one-axis sweep on the axes the linear loop sees (the draw
of the same name), and the loop's nominal delay margin.  Choose on validation; this only measures.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from functools import partial
from pathlib import Path
from typing import Any

from baselines import labels
from experiments import compare
from gc_env.protocol import robustness as rb

__all__ = ["main", "tradeoff"]

#: the sweep's axes the linear loop sees (the others leave the damping's loop as it is)
LOOP_AXES = ("pulley_inertia", "cable_stiffness", "cable_loss_time", "motor_time_constant", "sensing_delay", "payload_mass")


def _entries(kds: list[float]) -> list[compare.Entry]:
    import baselines
    from agents import scoring
    from baselines.damping_design import robust_default_damping

    lead = robust_default_damping()
    classical = compare.controllers(include_agents=False)
    keep = [e for e in classical if e.name in (labels.PASSIVE, labels.PAPER)]
    for kd in kds:
        cls = partial(baselines.CableDampingController, damping=lead.with_gain(kd))
        keep.append(compare.Entry(f"damping kd={kd:.3g}", "classical", scoring.classical_maker(cls)))
    cls = partial(baselines.CableDampingController, design="nominal")
    keep.append(compare.Entry("damping (nominal design)", "classical", scoring.classical_maker(cls)))
    return keep


def tradeoff(kds: list[float], suite: str) -> list[dict[str, Any]]:
    """One row per design: the paired acceleration change on ``suite`` and the loop axes' passing values."""
    from baselines import design
    from baselines.damping_design import default_damping, robust_default_damping
    from baselines.margins import controller_polynomials, loop_margins
    from gc_env import PlantParams
    from gc_env.protocol import suites

    entries = _entries(kds)
    rows, _ = compare.evaluate(suites.build_suite(suite), entries, progress=False)
    paired = compare.paired_differences(rows)
    axes = rb.parse_axes(list(LOOP_AXES))
    cases = rb.build_cases(axes, rb.RIGS, rb.sweep_seed(suite))
    sweep, _ = compare.evaluate(cases, entries, progress=False, metrics=rb.case_metrics)
    rb.label_rows(sweep, axes)
    points = rb.point_table(sweep, axes)
    p = PlantParams()
    pi = design.default_gains(p)
    lead = robust_default_damping(p)
    out = []
    for e in entries[2:]:
        d = default_damping(p) if "nominal" in e.name else lead.with_gain(float(e.name.split("=")[1]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            dm = min(loop_margins(controller_polynomials(p, pi, d), p, z).delay_margin for z in design.stroke_positions(p))
        scores = {a.name: rb.score_axis(points, a, e.name) for a in axes}
        paper = {a.name: rb.score_axis(points, a, labels.PAPER) for a in axes}
        out.append({
            "design": e.name, "kd": d.kd, "lead_zero": d.lead_zero, "lead_pole": d.lead_pole,
            "acc_vs_paper": paired[e.name]["acc"].mean, "acc_lo": paired[e.name]["acc"].lo,
            "acc_hi": paired[e.name]["acc"].hi, "nominal_delay_margin": dm,
            **{f"{a}": f"{scores[a]['passing']}/{scores[a]['values']}" for a in LOOP_AXES},
            "axes_at_least_paper": sum(scores[a]["passing"] >= paper[a]["passing"] for a in LOOP_AXES),
        })  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.tradeoff", description=__doc__.split("\n")[0])
    parser.add_argument("--suite", choices=("validation", "test"), default="validation")
    parser.add_argument("--kd", type=float, nargs="+", default=[9.6e-6, 2e-5, 4e-5], help="damping gains, N m per N/s")
    parser.add_argument("--out", type=Path, default=Path("results/tradeoff"))
    args = parser.parse_args(argv)
    if any(not 0 <= k <= 1e-2 for k in args.kd):
        parser.error(f"--kd {args.kd} must be gains in [0, 1e-2] N m per N/s")
    import torch

    torch.set_num_threads(1)
    rows = tradeoff(list(args.kd), args.suite)
    args.out.mkdir(parents=True, exist_ok=True)
    head = ["design", "kd", "acc. error vs paper", "nominal delay margin", *LOOP_AXES, "axes >= paper"]
    lines = [
        f"Written by `python -m experiments.tradeoff {' '.join(argv if argv is not None else sys.argv[1:])}` "
        f"({args.suite} suite and sweep draw; the sweep's passing values on the loop's axes, {rb.RIGS} rigs a point).",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in rows:
        lines.append(f"| {r['design']} | {r['kd']:.3g} | {100 * r['acc_vs_paper']:+.1f}% [{100 * r['acc_lo']:+.1f}, "
                     f"{100 * r['acc_hi']:+.1f}] | {r['nominal_delay_margin']:.2f} | "
                     + " | ".join(r[a] for a in LOOP_AXES) + f" | {r['axes_at_least_paper']} of {len(LOOP_AXES)} |")  # fmt: skip
    text = "\n".join(lines)
    (args.out / f"tradeoff_{args.suite}.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
