"""The identification benchmark: how well ``python -m gc_env.identify fit`` recovers plants it has not seen.

    python -m experiments.identify_bench                        # 24 + 8 plants, the controllers on 8 of them
    python -m experiments.identify_bench --plants 4 --beyond 2 --designs 2 --out results/identify_bench/quick
    python -m experiments.identify_bench --docs                          # also rewrite docs/identification.md's sections

For each plant (``--plants`` drawn from :class:`gc_env.Randomization` around Table 2, ``--beyond`` more with the
friction scaled 1.6x-2x, the rest of the draw as usual), the default plan's log is simulated with noise
(:func:`gc_env.identify.simulate_log`, seeded per plant) and fitted (:func:`gc_env.identify.fit_log`).  Per field:
the relative error against the issue's target, and whether the reported 95% interval holds the truth.  On the
first ``--designs`` plants, the paper's controller built from the fitted rig and one built from the true rig
run the same held-out cases on the true rig (steps, ramps, random motion: :mod:`gc_env.protocol.suites`' design), scored as
the suites score (acceleration error reduction against the passive system, friction reduction, in points).

Writes ``plants.csv``, ``controllers.csv`` and ``summary.md`` to ``--out``; with ``--docs``, the sections of that
page between ``<!-- identify_bench:NAME -->`` markers (the summary, and the worked example made by ``--example``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import gc_env  # noqa: F401  (registers the envs)
from gc_env import identify as idf
from gc_env.cli import invocation, run_cli, write_csv
from gc_env.constants import BASE_ENV_ID
from gc_env.protocol import evaluation as ev
from gc_env.protocol import suites
from gc_env.sim.params import PlantParams, Randomization

__all__ = [
    "BENCH_CASES", "TARGETS", "Args", "bench_cases", "bench_plants", "controller_rows", "fit_rows", "main", "summary_markdown",
]  # fmt: skip


#: the issue's targets: relative error allowed per field, %
TARGETS: dict[str, float] = {
    "payload_mass": 3.0,
    "counterweight_mass": 3.0,
    "static_friction": 10.0,
    "coulomb_friction": 10.0,
    "cable_axial_stiffness": 10.0,
    "pulley_damping": 25.0,
    "gauge_gain": 2.0,
    "gauge_offset": 2.0,
}
#: the share of plants whose 95% interval must hold the truth
COVERAGE_TARGET = 0.90
#: a controller built on the fitted rig must score within this many points of one built on the true rig
POINTS_TARGET = 2.0
#: first seed of the benchmark's plants and logs (apart from training, suites and evaluation seeds)
BENCH_SEED = 900_000


#: the page the benchmark's sections are written into (``--docs``)
DOCS = Path("docs/identification.md")
#: the marker tag of the page's generated blocks (``<!-- identify_bench:NAME -->``), filled by ``experiments.docs.replace_block``
DOCS_TAG = "identify_bench"


@dataclass
class Args:
    plants: int = 24
    """plants drawn from the randomisation"""
    beyond: int = 8
    """more plants with the friction scaled 1.6x-2x (beyond the randomisation's 0.5x-1.6x)"""
    controllers: int = 8
    """plants (the first ones) on which the paper's controller built on the fit is scored against one built on truth"""
    seed: int = BENCH_SEED
    out: Path = Path("results/identify_bench")
    docs: bool = False
    """also write the sections of docs/identification.md"""
    """rewrite this page's generated sections"""
    example: bool = False
    """also run the worked example (the command-line pipeline on one drawn plant) into the docs' images"""


def bench_plants(n: int, beyond: int, seed: int) -> list[tuple[str, PlantParams]]:
    """``n`` plants from ``Randomization()`` and ``beyond`` from it with the friction drawn in [1.6, 2.0]."""
    nominal = PlantParams()
    out = [(f"random #{k + 1}", Randomization().sample(nominal, np.random.default_rng(seed + k))) for k in range(n)]
    wide = Randomization(friction=(1.6, 2.0))
    out += [(f"2x friction #{k + 1}", wide.sample(nominal, np.random.default_rng(seed + 5000 + k))) for k in range(beyond)]
    return out


def fit_rows(plants: list[tuple[str, PlantParams]], seed: int) -> tuple[list[dict[str, Any]], list[PlantParams]]:
    """One row per plant and field (true, estimate, standard error, interval, relative error) and the fitted rigs."""
    plan = idf.make_plan(PlantParams())
    rows: list[dict[str, Any]] = []
    fitted = []
    for k, (label, p) in enumerate(plants):
        log = idf.simulate_log(plan, p, seed=seed + k)
        fit = idf.fit_log(log, PlantParams())
        fitted.append(fit.params)
        for e in fit.estimates:
            true = float(getattr(p, e.name))
            rows.append({
                "plant": label, "field": e.name, "true": true, "estimate": e.value, "stderr": e.stderr, "lo": e.lo,
                "hi": e.hi, "error_pct": 100.0 * (e.value - true) / true if true else math.nan,
                "error": e.value - true, "covered": int(e.lo <= true <= e.hi), "fit_seconds": fit.seconds,
                "holdout_ratio": fit.holdout_gauge_rms / fit.expected_gauge_rms, "warned": int(bool(fit.warnings)),
            })  # fmt: skip
        print(f"{label}: fit {fit.seconds:.1f} s, held-back gauge {fit.holdout_gauge_rms / fit.expected_gauge_rms:.1f}x noise",
              flush=True)  # fmt: skip
    return rows, fitted


#: the suites' cases the benchmark runs on each plant (of :func:`gc_env.protocol.suites.build_suite`'s design, the nominal
#: rig's): steps of both signs, ramps both ways, random motion
BENCH_CASES = ("step +1.03 N", "step -0.286 N", "ramp +0.25 N/s", "ramp -0.25 N/s", "random motion 1")


def bench_cases(p: PlantParams, seed: int) -> list[suites.Case]:
    """:data:`BENCH_CASES` on plant ``p``: the cases a suite built around ``p`` (first seed ``seed``) gives its
    nominal rig, so their scenarios, lengths and metric windows are the suites' own."""
    design = suites.build_suite("validation", seed=seed, rigs=1, nominal=p)
    cases = {c.name: c for c in design if c.plant == "nominal"}
    missing = [name for name in BENCH_CASES if name not in cases]
    if missing:
        raise ValueError(f"the suites' design has no case(s) {missing} on its nominal rig")
    return [cases[name] for name in BENCH_CASES]


def controller_rows(plants: list[tuple[str, PlantParams]], fitted: list[PlantParams], seed: int) -> list[dict[str, Any]]:
    """Per plant and case: the passive system, the paper's controller built on the true rig and on the fitted one,
    all on the true rig; scored by :func:`gc_env.protocol.suites.score_rows`."""
    import baselines
    from baselines import labels

    rows: list[dict[str, Any]] = []
    for k, ((label, p), q) in enumerate(zip(plants, fitted, strict=True)):
        cases = bench_cases(p, seed + 100 * k)
        plant_rows: list[dict[str, Any]] = []
        for name, design, cls in ((labels.PASSIVE, p, baselines.PassiveController),
                                  ("paper, true rig", p, baselines.PaperController),
                                  ("paper, fitted rig", q, baselines.PaperController)):  # fmt: skip
            for case in cases:
                env = gym.make(BASE_ENV_ID, params=design, true_params=p, scenario=case.scenario, max_episode_steps=case.steps)
                traj = ev.rollout(env, cls(env), seed=case.seed)
                env.close()
                plant_rows.append({"case": case.name, "group": case.group, "plant": label, "controller": name,
                                   **suites.case_metrics(case, traj)})  # fmt: skip
        rows += suites.score_rows(plant_rows)
        print(f"{label}: controllers done", flush=True)
    return rows


def _points(rows: list[dict[str, Any]]) -> dict[str, list[float]]:
    """Per plant: the fitted-rig controller's score minus the true-rig one's, points (acceleration error reduction
    over the acceleration cases, friction reduction over the ramps)."""
    out: dict[str, list[float]] = {"acc": [], "friction": []}
    for plant in dict.fromkeys(r["plant"] for r in rows):
        mine = [r for r in rows if r["plant"] == plant]
        for key, col, groups in (("acc", "acc_reduction", suites.ACC_GROUPS), ("friction", "friction_reduction", ("ramp",))):
            fit = [r[col] for r in mine if r["controller"] == "paper, fitted rig" and r["group"] in groups]
            true = [r[col] for r in mine if r["controller"] == "paper, true rig" and r["group"] in groups]
            out[key].append(100.0 * (float(np.mean(fit)) - float(np.mean(true))))
    return out


def summary_markdown(rows: list[dict[str, Any]], ctrl: list[dict[str, Any]], plan_seconds: float, command: str) -> str:
    """The benchmark's tables (markdown)."""
    plants = list(dict.fromkeys(r["plant"] for r in rows))
    n_beyond = sum(1 for p in plants if p.startswith("2x"))
    lines = [
        f"Written by `{command}` ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}): {len(plants)} plants "
        f"({len(plants) - n_beyond} drawn from `Randomization()`, {n_beyond} with 1.6x-2x friction), one log each of "
        f"the default plan ({plan_seconds:.1f} s) with the gauge's noise.",
        "",
        "| field | target | median error | 90th percentile | plants within target | 95% interval holds truth |",
        "|---|---|---|---|---|---|",
    ]
    fields = list(dict.fromkeys(r["field"] for r in rows))
    for f in fields:
        sel = [r for r in rows if r["field"] == f]
        target = TARGETS.get(f)
        if sel[0]["true"] == 0 or not all(math.isfinite(r["error_pct"]) for r in sel):
            err = np.abs([r["error"] for r in sel])
            med, p90 = f"{np.median(err):.3g} (abs)", f"{np.percentile(err, 90):.3g} (abs)"
        else:
            err = np.abs([r["error_pct"] for r in sel])
            med, p90 = f"{np.median(err):.2f}%", f"{np.percentile(err, 90):.2f}%"
        within = f"{sum(e <= target for e in err)}/{len(err)}" if target else "-"
        covered = sum(r["covered"] for r in sel)
        mark = "" if covered >= COVERAGE_TARGET * len(sel) else " (missed)"
        lines.append(f"| `{f}` | {f'{target:g}%' if target else '-'} | {med} | {p90} | {within} | {covered}/{len(sel)}{mark} |")
    seconds = [r["fit_seconds"] for r in rows if r["field"] == fields[0]]
    ratio = [r["holdout_ratio"] for r in rows if r["field"] == fields[0]]
    warned = sum(r["warned"] for r in rows if r["field"] == fields[0])
    lines += [
        "",
        f"Fit time: median {np.median(seconds):.1f} s, longest {max(seconds):.1f} s (one process, this machine's 2 "
        f"shared cores). Held-back gauge residual: median {np.median(ratio):.1f}x, largest {max(ratio):.1f}x the "
        f"gauge's noise and quantisation; {warned} of {len(plants)} fits warned.",
        "",
    ]
    if ctrl:
        pts = _points(ctrl)
        n = len(pts["acc"])
        lines += [
            f"The paper's controller built from the fitted rig against one built from the true rig, both on the true "
            f"rig ({n} plants, 5 cases each: steps of +1.03 N and -0.286 N, ramps both ways, random motion), "
            f"fitted minus true, points:",
            "",
            "| score | mean | largest difference | plants within 2 points |",
            "|---|---|---|---|",
        ]
        for key, label in (("acc", "acceleration error reduction"), ("friction", "friction reduction")):
            x = np.asarray(pts[key])
            lines.append(
                f"| {label} | {x.mean():+.2f} | {x[np.argmax(np.abs(x))]:+.2f} | {int(np.sum(np.abs(x) <= POINTS_TARGET))}/{n} |"
            )
        lines.append("")
    return "\n".join(lines)


def worked_example(images: Path, seed: int) -> str:
    """The command-line pipeline on one drawn plant, its report's figure into ``images``; the doc's section."""
    import json
    import shutil
    import subprocess
    import tempfile

    true = Randomization().sample(PlantParams(), np.random.default_rng(seed + 77))
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "true_rig.json").write_text(true.to_json())
        run = [
            ["plan", "--out", "plan.csv"],
            ["simulate", "plan.csv", "--params", "true_rig.json", "--out", "log.csv", "--seed", "7"],
            ["fit", "log.csv", "--out", "rig.json", "--report", "report"],
        ]
        outputs = []
        for cmd in run:
            res = subprocess.run([py, "-m", "gc_env.identify", *cmd], cwd=d, capture_output=True, text=True, check=True)
            outputs.append((cmd, res.stdout + res.stderr))
        images.mkdir(parents=True, exist_ok=True)
        shutil.copy(d / "report" / "held_back.png", images / "identification_held_back.png")
        fitted = json.loads((d / "rig.json").read_text())
        head = (d / "log.csv").read_text().splitlines()[:4]
    lines = ["The true rig (drawn from `Randomization()`, seed "
             f"{seed + 77}) is written to `true_rig.json`; then:", "", "```"]  # fmt: skip
    for cmd, out in outputs:
        lines.append(f"$ python -m gc_env.identify {' '.join(cmd)}")
        lines += out.rstrip().splitlines()
    lines += [
        "```",
        "",
        "The log's first rows:",
        "",
        "```",
        *head,
        "```",
        "",
        "| field | true | fitted | error |",
        "|---|---|---|---|",
    ]
    for name in idf.FITTED + (idf.NOISE_FIELD,):
        t, f = float(getattr(true, name)), float(fitted[name])
        err = f"{100 * (f - t) / t:+.2f}%" if t else f"{f - t:+.3g}"
        lines.append(f"| `{name}` | {t:.5g} | {f:.5g} | {err} |")
    lines += ["", "![held-back segments of the worked example](images/identification_held_back.png)", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.identify_bench", description=__doc__.split("\n\n")[0])
    defaults = Args()
    parser.add_argument("--plants", type=int, default=defaults.plants)
    parser.add_argument("--beyond", type=int, default=defaults.beyond)
    parser.add_argument("--designs", dest="controllers", type=int, default=defaults.controllers,
                        help="plants on which the paper's controller is designed from the fit and from the truth "
                             "(default %(default)s)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=defaults.seed)
    parser.add_argument("--out", type=Path, default=defaults.out)
    parser.add_argument("--docs", action="store_true", help=f"also write the sections of {DOCS}")
    parser.add_argument("--example", action="store_true")
    args = Args(**vars(parser.parse_args(argv)))
    if args.plants < 0 or args.beyond < 0 or args.plants + args.beyond == 0:
        raise ValueError("--plants and --beyond must be >= 0 and not both 0")
    if not 0 <= args.controllers <= args.plants + args.beyond:
        raise ValueError(f"--designs must lie in [0, {args.plants + args.beyond}]")
    if args.seed < suites.MIN_SUITE_SEED:
        raise ValueError(f"--seed={args.seed} must be at least {suites.MIN_SUITE_SEED} (the suites' seeds; below: training's)")
    if args.docs and not DOCS.is_file():
        raise ValueError(f"--docs: {str(DOCS)!r} is not a file (run from the checkout's top folder)")
    command = invocation("python -m experiments.identify_bench", argv)
    plants = bench_plants(args.plants, args.beyond, args.seed)
    rows, fitted = fit_rows(plants, args.seed)
    ctrl = controller_rows(plants[: args.controllers], fitted[: args.controllers], args.seed) if args.controllers else []
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "plants.csv")
    if ctrl:
        write_csv(ctrl, args.out / "controllers.csv")
    text = summary_markdown(rows, ctrl, idf.make_plan(PlantParams()).duration, command)
    (args.out / "summary.md").write_text(text)
    print(text)
    if args.docs:
        from experiments.docs import replace_block

        page = replace_block(DOCS.read_text(), "summary", text.rstrip(), tag=DOCS_TAG)
        if args.example:
            example = worked_example(DOCS.parent / "images", args.seed)
            page = replace_block(page, "example", example.rstrip(), tag=DOCS_TAG)
        DOCS.write_text(page)
        print(f"wrote {DOCS}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
