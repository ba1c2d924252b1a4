"""The cable damping controller on an evaluation suite, against the paper's controller and the two oracles.

    python -m experiments.damping --suite validation     # choose on validation
    python -m experiments.damping --suite test           # report on test
    python -m experiments.damping --suite validation --kd 6e-5 1.2e-4   # extra rows: other damping gains
    python -m experiments.damping --suite test --agents sac_recommended  # only this shipped agent (default: all; --no-agents)

Prints a markdown table (one row per controller: the step tests' RMS acceleration error reduction against passive,
the random-motion error relative to passive, the lunar and truss cases, the apparent static friction's reduction,
the jolts on ramps and rests, the peak velocity and position errors over the acceleration cases; each with its 95%
interval and the number of cases and rigs) and writes it to ``results/damping/<suite>/table.md``.  The rows are
scored as ``experiments.compare`` scores a suite (one runner, ``agents.scoring.case_rows``; a failed or
unmeasurable case is the worst outcome, never left out; every interval resamples rigs).
With ``--estimator`` it also measures, on the suite's step and random-motion cases, how well the damping term's
tension rate tracks the true cable stretch rate (the oracle's damper input) and writes that table too.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import baselines
import gc_env  # noqa: F401  (registers the envs)
from agents import scoring
from baselines import labels
from baselines.damping_design import default_design
from experiments import compare
from gc_env.cli import run_cli
from gc_env.protocol import stats, suites
from gc_env.protocol.cases import base_env
from gc_env.protocol.stats import Stat
from gc_env.sim import dynamics as dyn

__all__ = ["Args", "estimator_table", "evaluate", "main", "relative_error", "table"]


@dataclass
class Args:
    suite: str = "validation"
    """the evaluation suite (gc_env.protocol.suites): choose on validation, report on test"""
    kd: list[float] = field(default_factory=list)
    """extra rows: CableDampingController with these damping gains (N m per N/s), the design's lead"""
    agents: list[str] = field(default_factory=list)
    """extra rows: these shipped agents (agents.PRETRAINED), against the issue's targets for agents"""
    estimator: bool = False
    """also measure the damping term's tension rate against the true cable stretch rate"""
    out: Path = Path("results/damping")
    """output folder (a subfolder per suite)"""


def _damped(kd: float) -> Any:
    """``make(cases)`` (``agents.scoring.case_rows``) of the cable damping controller with its design's lead at gain
    ``kd``."""
    base = scoring.classical_maker(baselines.CableDampingController)

    def make(cases: list[suites.Case]) -> tuple[Any, Any]:
        env, design = base(cases)
        return env, baselines.CableDampingController(env, design.damping.with_gain(kd))

    return make


def entries(extra_kd: Sequence[float] = (), agent_names: Sequence[str] = ()) -> list[tuple[str, str, Any]]:
    """``(name, kind, make)`` of the controllers compared, in table order: the comparison's own
    (:func:`experiments.compare.controllers`: passive, the paper's, the cable damping, the named shipped agents,
    the oracles), the cable damping at the ``extra_kd`` gains after the design's."""
    rows = []
    for e in compare.controllers(include_agents=bool(agent_names), names=list(agent_names) or None):
        if e.name in (labels.PI, labels.KICK):
            continue
        rows.append((e.name, e.kind, e.make))
        if e.name == labels.DAMPED:
            rows += [(f"{labels.DAMPED}, kd={kd:.3g}", "classical", _damped(kd)) for kd in extra_kd]
    return rows


def evaluate(suite: str, extra_kd: Sequence[float] = (), agent_names: Sequence[str] = ()) -> list[dict[str, Any]]:
    """Every controller on every case of ``suite``: the scored rows (``gc_env.protocol.suites.score_rows``)."""
    cases = suites.build_suite(suite)
    rows: list[dict[str, Any]] = []
    for name, kind, make in entries(extra_kd, agent_names):
        rows += scoring.case_rows(cases, name, kind, make)[0]
    return suites.score_rows(rows)


def relative_error(rows: list[dict[str, Any]], group: str) -> Stat:
    """The scored RMS acceleration error relative to passive (``1 - acc_reduction``) over ``group``'s cases, with
    the rig-level interval."""
    chosen = [r for r in rows if r["group"] == group]
    return stats.mean_ci((1.0 - r["acc_reduction"] for r in chosen), rigs=[r["plant"] for r in chosen])


def _reduction(rows: list[dict[str, Any]], group: str) -> Stat:
    return suites.rig_mean(rows, "acc_reduction", lambda r: r["group"] == group)


def table(rows: list[dict[str, Any]]) -> str:
    """The markdown table of the module docstring, from scored rows (``gc_env.protocol.suites.score_rows``): the
    figures ``experiments.compare.summarise`` gives (the scored peaks, the jolts over the ramps and rests), and the
    acceleration groups apart."""
    head = (
        "| controller | step: reduction vs passive | random: error / passive | lunar: reduction | truss: reduction | "
        "friction reduction | jolts (ramps, rests) | peak velocity error (mm/s) | peak position error (mm) |"
    )
    lines = [head, "|---|" + "---|" * 8]
    for name, cols in compare.summarise(rows).items():
        mine = [r for r in rows if r["controller"] == name]
        jolts, tests = cols["jolts"]
        cells = [
            _reduction(mine, "step").format(100, 1, "%"),
            relative_error(mine, "random").format(1, 3),
            _reduction(mine, "lunar").format(100, 1, "%"),
            _reduction(mine, "truss").format(100, 1, "%"),
            cols["friction_reduction"].format(100, 1, "%"),
            f"{jolts} of {tests}" + (" **(moves the payload)**" if jolts else ""),
            cols["vel_scored"].format(1e3, 1),
            cols["pos_scored"].format(1e3, 1),
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def estimator_error(case: suites.Case) -> dict[str, float]:
    """On one case, run the cable damping controller and compare, sample by sample, its filtered tension rate
    divided by the nominal payload-cable stiffness at the payload's height (its estimate of the cable stretch rate,
    m/s) and the external force implied by the tension and the encoder (``m1 * s'' - (T - m1 g)``, differenced
    encoder) with the true stretch rate ``R theta' - z'`` and the true force."""
    env = base_env(case)
    ctrl = baselines.CableDampingController(env)
    p = ctrl.params
    plant = env.unwrapped.plant
    obs, _ = env.reset(seed=case.seed)
    ctrl.reset()
    est, true, f_est, f_true = [], [], [], []
    start = np.array([True])
    pos = [float(obs[2])]
    for _ in range(case.steps):
        action, _ = ctrl.predict(obs, episode_start=start)
        start = np.array([False])
        s = plant.state[0]
        k1 = p.cable_axial_stiffness / (p.payload_cable_length - s[dyn.S_Z])
        est.append(ctrl._y[0] / k1)
        true.append(p.pulley_radius * s[dyn.S_W] - s[dyn.S_VZ])
        if len(pos) >= 3:
            acc = (pos[-1] - 2 * pos[-2] + pos[-3]) * p.sample_rate**2
            f_est.append(p.payload_mass * acc - (obs[0] - obs[1]))
            f_true.append(s[dyn.S_F])
        obs, _, terminated, truncated, _ = env.step(action)
        pos.append(float(obs[2]))
        if terminated or truncated:
            break
    env.close()
    e, t = np.asarray(est), np.asarray(true)
    fe, ft = np.asarray(f_est), np.asarray(f_true)
    return {
        "stretch_rate_rms": float(np.sqrt(np.mean(t**2))),
        "stretch_rate_error_rms": float(np.sqrt(np.mean((e - t) ** 2))),
        "stretch_rate_corr": float(np.corrcoef(e, t)[0, 1]) if t.std() > 0 and e.std() > 0 else math.nan,
        "force_rms": float(np.sqrt(np.mean(ft**2))),
        "force_error_rms": float(np.sqrt(np.mean((fe - ft) ** 2))),
    }


def estimator_table(suite: str) -> str:
    """The damping term's estimates against the true state, per group of acceleration cases (means over the cases)."""
    cases = [c for c in suites.build_suite(suite) if c.group in ("step", "random")]
    found = [(c.group, estimator_error(c)) for c in cases]
    lines = [
        "| group | cases | true stretch rate RMS (mm/s) | its estimate's error RMS (mm/s) | correlation | "
        "true force RMS (N) | force from tension + encoder: error RMS (N) |",
        "|---|---|---|---|---|---|---|",
    ]
    for group in ("step", "random"):
        mine = [m for g, m in found if g == group]
        mean = {k: float(np.mean([m[k] for m in mine])) for k in mine[0]}
        lines.append(
            f"| {group} | {len(mine)} | {1e3 * mean['stretch_rate_rms']:.2f} | {1e3 * mean['stretch_rate_error_rms']:.2f} | "
            f"{mean['stretch_rate_corr']:.2f} | {mean['force_rms']:.3f} | {mean['force_error_rms']:.3f} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.damping", description=__doc__.split("\n")[0])
    parser.add_argument("--suite", default=Args.suite, choices=("validation", "test"), help="the suite (default %(default)s)")
    parser.add_argument("--quick", action="store_true", help="the quick suite instead (a smoke run; never for choosing)")
    parser.add_argument("--kd", type=float, nargs="*", default=[], help="extra rows with these damping gains")
    parser.add_argument("--agents", nargs="+", metavar="NAME", default=None, help="only these shipped agents (default: all)")
    parser.add_argument("--no-agents", action="store_true", help="no agents: the classical controllers only")
    parser.add_argument("--estimator", action="store_true", help="also measure the estimates against the true state")
    parser.add_argument("--out", type=Path, default=Args.out)
    ns = parser.parse_args(argv)
    import agents

    chosen = " --no-agents" if ns.no_agents else (" --agents " + " ".join(ns.agents) if ns.agents else "")
    ns.agents = [] if ns.no_agents else list(agents.PRETRAINED if ns.agents is None else ns.agents)
    ns.suite = "quick" if ns.quick else ns.suite
    unknown = sorted(set(ns.agents) - set(agents.PRETRAINED))
    if unknown:
        parser.error(f"--agents: no shipped agent {unknown}; shipped: {list(agents.PRETRAINED)}")
    args = Args(suite=ns.suite, kd=list(ns.kd), agents=list(ns.agents), estimator=ns.estimator, out=ns.out)
    t0 = time.perf_counter()
    rows = evaluate(args.suite, args.kd, args.agents)
    design = default_design()
    d = design.gains
    text = (
        f"# Cable damping on the {args.suite} suite\n\n"
        f"`python -m experiments.damping {'--quick' if ns.quick else '--suite ' + args.suite}"
        f"{chosen}{' --estimator' if args.estimator else ''}` "
        f"({time.perf_counter() - t0:.0f} s of rollouts). "
        f"{labels.DAMPED}: `baselines.CableDampingController` with the design's damping (kd = {d.kd:.3g} N m per N/s, lead zero "
        f"{d.lead_zero:.2f}, pole {d.lead_pole:.2f}; critical kd {design.critical_gain:.3g}, gain margin "
        f"{design.gain_margin:g}). Scored as `experiments.compare` scores the suite: a failed or unmeasurable case is the "
        "worst outcome, never left out; 95% cluster-bootstrap intervals over the rigs (n cases on so many rigs).\n\n"
        + table(rows) + "\n"
    )
    if args.estimator:
        text += (
            "\n## The damping term's estimates against the true state\n\n"
            "Stretch rate: the filtered tension rate over the nominal payload-cable stiffness at the true height, "
            "against the true `R theta' - z'`. Force: `m1 s'' - (T - T_ref)` from the twice-differenced encoder "
            "and the tension reading, against the true external force.\n\n" + estimator_table(args.suite) + "\n"
        )
    folder = args.out / args.suite
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "table.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
