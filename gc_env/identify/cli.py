"""The command line, ``python -m gc_env.identify plan|simulate|fit``: each step's library function behind one
``argparse`` command, bad input ending in one ``error:`` line (:func:`gc_env.cli.run_cli`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gc_env.cli import existing_file, invocation
from gc_env.sim.params import PlantParams

from .fit import BOOTSTRAP, fit_log
from .log import read_log, write_log
from .plan import DEFAULT_PLAN_SECONDS, make_plan, read_plan, write_plan
from .report import write_report
from .simulate import simulate_log

__all__ = ["main"]


def _known(path: Path | None) -> PlantParams:
    """The rig's known fields from ``--params`` (a PlantParams JSON file), Table 2 without one."""
    if path is None:
        return PlantParams()
    p = PlantParams.coerce(str(path), "--params")
    assert p is not None
    return p


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run one step; every input is checked before anything is written."""
    parser = argparse.ArgumentParser(
        prog="python -m gc_env.identify", description="Identify a rig: plan the experiment, simulate its log, fit it."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p_plan = sub.add_parser("plan", help="write the identification plan (commands at the rig's sample rate)")
    p_plan.add_argument("--out", required=True, type=Path, help="the plan CSV to write")
    p_plan.add_argument("--duration", type=float, default=DEFAULT_PLAN_SECONDS, help="at most this long, s (30-120)")
    p_plan.add_argument("--params", type=existing_file, help="the rig's known fields, JSON (default Table 2)")
    p_sim = sub.add_parser("simulate", help="run a plan through the simulated rig and write its log")
    p_sim.add_argument("plan", type=existing_file)
    p_sim.add_argument("--params", type=existing_file, help="the simulated rig, JSON (default Table 2)")
    p_sim.add_argument("--out", required=True, type=Path, help="the log CSV to write")
    p_sim.add_argument("--seed", type=int, default=0, help="seeds the gauge's noise")
    p_fit = sub.add_parser("fit", help="fit PlantParams to a log")
    p_fit.add_argument("log", type=existing_file)
    p_fit.add_argument("--out", required=True, type=Path, help="the identified rig, JSON (PlantParams.to_json)")
    p_fit.add_argument("--params", type=existing_file, help="the rig's known fields, JSON (default Table 2)")
    p_fit.add_argument("--report", type=Path, help="write report.md, estimates.csv and figures here")
    p_fit.add_argument(
        "--bootstrap", type=int, default=BOOTSTRAP, help="refits that widen the intervals (0: the Jacobians' alone)"
    )
    args = parser.parse_args(argv)
    known = _known(args.params)
    if args.command == "plan":
        plan = make_plan(known, args.duration)
        write_plan(plan, args.out)
        print(f"wrote {args.out}: {plan.duration:.1f} s, {len(plan.command)} commands at {plan.sample_rate:g} Hz")
    elif args.command == "simulate":
        plan = read_plan(args.plan, known.sample_rate)
        log = simulate_log(plan, known, seed=args.seed)
        write_log(log, args.out)
        print(f"wrote {args.out}: {len(log)} samples")
    else:
        if args.bootstrap < 0:
            raise ValueError(f"--bootstrap={args.bootstrap} must be >= 0")
        log = read_log(args.log, known)
        fit = fit_log(log, known, bootstrap=args.bootstrap)
        # everything is computed before anything is written
        text = fit.params.to_json()
        args.out.write_text(text)
        print(f"wrote {args.out} (fit {fit.seconds:.1f} s)")
        for e in fit.estimates:
            print(f"  {e.name:22s} {e.value:12.5g} {e.unit:10s} 95% interval [{e.lo:.5g}, {e.hi:.5g}]")
        for w in fit.warnings:
            print(f"warning: {w}", file=sys.stderr)
        if args.report is not None:
            for path in write_report(fit, log, args.report, invocation("python -m gc_env.identify", argv)):
                print(f"wrote {path}")
    return 0
