"""The residual envs' safety options measured (issue 32): the rest gate on the low-friction rest group, and the
shield on the +1.03 N step of the robustness sweep's rigs.

    python -m experiments.safety gate --suite validation     # resting payloads moved, per gate and residual
    python -m experiments.safety shield --seed 450000        # slack cables on the sweep axes' rigs, shield off/on
    python -m experiments.safety gate --suite test --docs    # ... into docs/safety.md (so the shield, --seed 400000)
    python -m experiments.safety ranges --docs               # the departures' ranges into docs/training.md
    python -m experiments.safety bases --suite-seeds 5100000 6100000 7100000 8100000 --docs
                                                             # early ends the bases add, on choosing draws

``gate``: the low-friction rest group of a suite (``gc_env.protocol.offsets.low_friction_cases``: 0.3-0.7x static friction,
trim and servo offsets inside it, 3 s at rest); on the rigs the base (``pi_fuzzy_damped``, the recommended base, with
a zero residual) holds still, how many a bang-bang residual (+-1 at 4 Hz) moves with the gate off, the shipped gate
(``gate_reference="zero"``), the change gate (``"rest"``) and the change gate with the shield; and how many the
shipped ``sac_recommended`` moves.  ``shield``: every axis value of the sweep but the target gravity, on rigs drawn
with ``--seed`` (default: a draw of its own, not the sweep's test rigs), the +1.03 N step with a random, a bang-bang
(5-sample half period, near the cable modes), a constant -1 and a constant +1 residual, shield off and on: the cable
slack cases on the rigs where the base alone keeps the cable taut.  ``bases``: every classical controller on the
validation suite and on fresh draws of its design (``--suite-seeds``), the cases it ended early (a slack cable, an
end stop) where the paper's controller runs to the end: the safety check that chose the residual base, on draws that
choose nothing else.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

import numpy as np

PROG = "python -m experiments.safety"
KW = dict(base="pi_fuzzy_damped", residual_torque=0.03, residual_time_constant=0.005)
#: the residual sequences: name -> action (n,) at step k
ACTIONS = {
    "random": lambda k, n, rng: rng.uniform(-1.0, 1.0, n),
    "bang-bang": lambda k, n, rng: np.full(n, 1.0 if (k // 5) % 2 == 0 else -1.0),
    "constant -1": lambda k, n, rng: -np.ones(n),
    "constant +1": lambda k, n, rng: np.ones(n),
}


def _rest_speeds(plants: list, act, steps: int, seed: int, agent=None, **kw: object) -> np.ndarray:
    """The largest payload speed of each rig's rest under the residual ``act`` (or ``agent``), side by side."""
    import baselines  # noqa: F401
    from baselines.residual_env import ResidualGravityCompensationVectorEnv
    from gc_env.sim import scenarios as sc

    env = ResidualGravityCompensationVectorEnv(len(plants), true_params=plants, scenario=sc.rest(0.0),
                                               max_episode_steps=steps, **kw)  # fmt: skip
    obs, _ = env.reset(seed=seed)
    speed = np.zeros(len(plants))
    for k in range(steps):
        if agent is not None:
            a = np.asarray(agent.predict(obs, deterministic=True)[0], dtype=np.float32).reshape(len(plants), 1)
        else:
            a = act(k, len(plants)).astype(np.float32)[:, None]
        obs, _, term, trunc, info = env.step(a)
        speed = np.maximum(speed, np.abs(info["payload_vel"]))
        if (term | trunc).all():
            break
    return speed


def gate_table(suite: str) -> str:
    from agents.pretrained import load_pretrained
    from gc_env.protocol import evaluation as ev
    from gc_env.protocol import suites

    start = time.perf_counter()
    cases = [c for c in suites.build_suite(suite) if c.group == "low_friction"]
    plants = [c.true_params for c in cases]
    steps = cases[0].steps
    seed = cases[0].seed
    bang = ACTIONS["bang-bang"]
    still = _rest_speeds(plants, lambda k, n: np.zeros(n), steps, seed, **KW) <= ev.MOVE_THRESHOLD
    held = [p for p, s in zip(plants, still, strict=True) if s]
    rows = []
    settings = (("no gate", {}), ("shipped gate (gate_reference='zero')", {"rest_gate": True}),
                ("change gate (gate_reference='rest')", {"rest_gate": True, "gate_reference": "rest"}),
                ("change gate and shield", {"rest_gate": True, "gate_reference": "rest", "shield": True}))  # fmt: skip
    for label, kw in settings:
        speed = _rest_speeds(held, lambda k, n: bang(k, n, None), steps, seed, **KW, **kw)
        rows.append((f"bang-bang residual, {label}", int((speed > ev.MOVE_THRESHOLD).sum()), float(speed.max())))
    agent = load_pretrained("sac_recommended")
    kw = {k: v for k, v in agent.meta["env_kwargs"].items() if k not in ("randomize", "scenario")}
    for label, extra in (("as shipped", {}), ("with the change gate", {"gate_reference": "rest"})):
        speed = _rest_speeds(held, None, steps, seed, agent=agent, **dict(kw, **extra))
        rows.append((f"sac_recommended, {label}", int((speed > ev.MOVE_THRESHOLD).sum()), float(speed.max())))
    lines = [
        f"Written by `{PROG} gate --suite {suite}` ({time.perf_counter() - start:.0f} s): the {suite} suite's "
        f"low-friction rest group ({len(plants)} rigs at 0.3-0.7x static friction, trim and servo offsets inside it); "
        f"the base (pi_fuzzy_damped, zero residual) holds {len(held)} of them still.",
        "",
        "| residual | payloads moved (of those the base holds) | largest speed (mm/s) |",
        "|---|---|---|",
    ]
    lines += [f"| {name} | {n} of {len(held)} | {1e3 * v:.2f} |" for name, n, v in rows]
    return "\n".join(lines)


def shield_table(seed: int, rigs: int = 6, floor: float | None = None) -> str:
    import baselines.residual_env
    from baselines.residual_env import ResidualGravityCompensationVectorEnv
    from baselines.safety import SHIELD_FLOOR, SHIELD_LOOKAHEAD
    from gc_env.protocol import suites
    from gc_env.protocol.robustness import AXES
    from gc_env.sim import scenarios as sc

    if floor is not None:  # a what-if: the floor the residual envs read when they are made
        baselines.residual_env.SHIELD_FLOOR = SHIELD_FLOOR = floor

    start = time.perf_counter()
    drawn = suites.held_out_plants(rigs, seed)
    plants = [a.apply(r, v) for a in AXES if a.name != "target_gravity" for v in a.values for r in drawn]

    def slack(act, shield: bool) -> np.ndarray:
        env = ResidualGravityCompensationVectorEnv(
            len(plants), true_params=plants, scenario=sc.step(1.03, start=suites.STEP_START),
            max_episode_steps=suites.STEP_STEPS, shield=shield, rest_gate=True, gate_reference="rest", **KW,
        )  # fmt: skip
        env.reset(seed=1)
        rng = np.random.default_rng(0)
        done = np.zeros(len(plants), dtype=bool)
        out = np.zeros(len(plants), dtype=bool)
        for k in range(suites.STEP_STEPS):
            _, _, term, trunc, info = env.step(act(k, len(plants), rng).astype(np.float32)[:, None])
            reason = info.get("termination_reason")  # present once a rig has ended
            if reason is not None:
                out |= (np.asarray(reason) == "cable_slack") & ~done
            done |= term | trunc
            if done.all():
                break
        return out

    base = slack(lambda k, n, rng: np.zeros(n), False)
    lines = [
        f"Written by `{PROG} shield --seed {seed}{'' if floor is None else f' --floor {floor:g}'}` "
        f"({time.perf_counter() - start:.0f} s): {len(plants)} rigs ({rigs} drawn "
        f"with seed {seed}, at every value of every sweep axis but the target gravity), the +1.03 N step; the base "
        f"(pi_fuzzy_damped, zero residual) slackens the cable on {int(base.sum())}. Cable slack on the other "
        f"{int((~base).sum())}, shield floor {SHIELD_FLOOR:g} of the weight, lookahead {SHIELD_LOOKAHEAD} samples:",
        "",
        "| residual | shield off | shield on |",
        "|---|---|---|",
    ]
    for name, act in ACTIONS.items():
        off, on = (int((slack(act, s) & ~base).sum()) for s in (False, True))
        lines.append(f"| {name} | {off} | {on} |")
    return "\n".join(lines)


#: the sweep axis of each departure (gc_env.protocol.robustness.AXES) and how to print a field's values
_AXIS_OF = {"sensing_delay": "sensing_delay", "cable_axial_stiffness": "cable_stiffness", "pulley_inertia": "pulley_inertia",
            "motor_time_constant": "motor_time_constant", "gauge_gain": "gauge_gain_error",
            "gauge_offset": "gauge_offset_error", "gauge_noise": "gauge_noise", "adc_bits": "adc_bits",
            "encoder_counts": "encoder_counts"}  # fmt: skip
_UNIT = {"sensing_delay": (1.0, " samples"), "motor_time_constant": (1e3, " ms"), "gauge_offset": (1.0, " V")}
_HOW = {"int": "uniform integer", "logint": "log-uniform integer", "set": "log-uniform", "scale": "log-uniform",
        "offset": "uniform"}  # fmt: skip


def ranges_table() -> str:
    """The departures' ranges (baselines.safety.DEPARTURE_RANGES) beside the sweep's values of the same field."""
    from baselines.safety import DEPARTURE_RANGES
    from gc_env.protocol.robustness import AXES

    axes = {a.name: a for a in AXES}
    lines = [
        f"Written by `{PROG} ranges --docs` from `baselines.safety.DEPARTURE_RANGES` and `gc_env.protocol.robustness.AXES`.",
        "",
        "| field | range | drawn | the sweep's values |",
        "|---|---|---|---|",
    ]
    for name, (lo, hi, how) in DEPARTURE_RANGES.items():
        scale, unit = _UNIT.get(name, (1.0, ""))
        axis = axes[_AXIS_OF[name]]
        v = [scale * x for x in axis.values]
        if how == "scale":
            rng, sweep = f"{lo:g} to {hi:g} x nominal", f"{min(v):g} to {max(v):g} x"
        elif how == "offset":
            rng, sweep = f"nominal {lo:+g} to {hi:+g}{unit}", f"{min(v):+g} to {max(v):+g}{unit}"
        else:
            rng, sweep = f"{scale * lo:g} to {scale * hi:g}{unit}", f"{min(v):g} to {max(v):g}{unit}"
        lines.append(f"| {name} | {rng} | {_HOW[how]} | {sweep} |")
    return "\n".join(lines)


def bases_table(suite_seeds: Sequence[int], jobs: int = 1) -> str:
    """The ``bases`` table (module docstring): per classical controller, the early ends it adds to the paper's
    controller's on the validation suite and on each fresh draw of its design."""
    from baselines import labels
    from experiments import compare
    from gc_env.protocol import suites

    t0 = time.perf_counter()
    specs = tuple(compare.SuiteSpec("validation", include_agents=False, seed=s) for s in (None, *suite_seeds))
    groups = [spec.build()[0] for spec in specs]
    entries = [e for e in specs[0].build()[1] if e.kind == "classical"]
    names = [e.name for e in entries if e.name not in (labels.PASSIVE, labels.PAPER)]
    done = compare.evaluate_suites(groups, entries, progress=False, jobs=jobs, spec=compare.SuitesSpec(specs))
    heads = ["validation suite", *(f"draw {s}" for s in suite_seeds)]
    cases = ", ".join(f"{len({(r['case'], r['plant']) for r in rows})} cases on {len({r['plant'] for r in rows})} rigs"
                      for rows, _ in done)  # fmt: skip
    lines = [
        f"Written by `{PROG} bases --suite-seeds {' '.join(map(str, suite_seeds))}` ({cases}; "
        f"{time.perf_counter() - t0:.0f} s): the cases each classical controller ended early (a slack cable or an end "
        "stop) where the paper's controller runs to the end, on the validation suite and on fresh draws of its design.",
        "",
        "| controller | " + " | ".join(heads) + " | draws with any |",
        "|---" * (len(heads) + 2) + "|",
    ]
    for name in names:
        counts = [suites.added_failures(rows, name, labels.PAPER) for rows, _ in done]
        lines.append(f"| {name} | " + " | ".join(map(str, counts)) + f" | {sum(c > 0 for c in counts)} of {len(counts)} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("part", choices=("gate", "shield", "ranges", "bases"))
    parser.add_argument("--suite-seeds", type=int, nargs="+", default=[5_100_000, 6_100_000, 7_100_000, 8_100_000],
                        help="bases: fresh draws of the validation design (default: %(default)s)")  # fmt: skip
    parser.add_argument("--jobs", type=int, default=None, help="bases: worker processes (default: one per core)")
    parser.add_argument("--suite", default="validation", choices=("validation", "test"), help="gate: the suite")
    parser.add_argument("--seed", type=int, default=450_000, help="shield: the rigs' draw (default: %(default)s)")
    parser.add_argument(
        "--floor",
        type=float,
        default=None,
        help="shield: a what-if floor, a share of the weight (default: baselines.safety.SHIELD_FLOOR)",
    )
    parser.add_argument("--docs", action="store_true", help="also write the table into docs/safety.md")
    ns = parser.parse_args(argv)
    if ns.part == "ranges":
        text = ranges_table()
    elif ns.part == "bases":
        from gc_env.cli import usable_cores

        text = bases_table(ns.suite_seeds, ns.jobs or usable_cores())
    else:
        text = gate_table(ns.suite) if ns.part == "gate" else shield_table(ns.seed, floor=ns.floor)
    print(text)
    if ns.docs:
        from pathlib import Path

        from experiments.docs import replace_block

        name = "training.md" if ns.part in ("ranges", "bases") else "safety.md"
        page = Path(__file__).resolve().parent.parent / "docs" / name
        page.write_text(replace_block(page.read_text(), f"safety-{ns.part}", text))
    return 0


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
