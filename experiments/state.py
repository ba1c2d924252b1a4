"""The state deviation: the estimator against the true state, the state-feedback controller on a suite,
the offset case group, and the residual envs' rest gate.

    python -m experiments.state estimator --suite test        # estimate vs truth, and the figure
    python -m experiments.state suite --suite validation       # choose on validation ...
    python -m experiments.state suite --suite test             # ... report on test
    python -m experiments.state offsets --suite test           # the offsets: back at rest, then drift
    python -m experiments.state gate                           # the rest gate on low-friction rigs
    python -m experiments.state ... --docs                     # also write the table into docs/controllers.md

Each writes a markdown table (with the command that made it) to ``results/state/<part>/<suite>.md``; ``--docs``
puts it between ``<!-- results:state-<part> -->`` and ``<!-- /results:state-<part> -->`` of docs/controllers.md, and
``estimator`` draws ``docs/images/state/estimator.png``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import baselines
import gc_env  # noqa: F401  (registers the envs)
from agents import scoring
from baselines import labels
from gc_env.cli import run_cli
from gc_env.constants import RESIDUAL_ENV_ID
from gc_env.protocol import evaluation as ev
from gc_env.protocol import offsets, stats, suites
from gc_env.protocol.cases import REST_STEPS
from gc_env.sim import scenarios as sc
from gc_env.sim.params import PlantParams, Randomization

__all__ = ["CONTROLLERS", "Args", "estimator_table", "gate_table", "main", "offsets_table", "suite_table"]

PROG = "python -m experiments.state"
DOCS = Path("docs/controllers.md")
FIGURE = Path("docs/images/state/estimator.png")

#: the controllers compared, in table order (their labels: ``baselines.labels``, as in every other table)
CONTROLLERS: dict[str, Callable[[Any], Any]] = {
    labels.PASSIVE: baselines.PassiveController,
    labels.PAPER: baselines.PaperController,
    labels.KICK: baselines.BreakawayKickController,
    labels.DAMPED: baselines.CableDampingController,
    labels.STATE: baselines.StateFeedbackController,
    labels.STATE_NOMINAL: partial(baselines.StateFeedbackController, design="nominal"),
}


@dataclass
class Args:
    part: str = "suite"
    """estimator, suite, offsets or gate"""
    suite: str = "validation"
    """the evaluation suite (gc_env.protocol.suites): choose on validation, report on test"""
    docs: bool = False
    """also write the table into docs/controllers.md"""
    out: Path = Path("results/state")
    """output folder"""


def _trajectories(cases: list[suites.Case], make: Callable[[Any], Any]) -> list[ev.Trajectory]:
    """The controller ``make(env)`` on every case (``agents.scoring.case_rows``, the comparison's runner): each
    case's trajectory, in the order of ``cases``."""
    _, kept = scoring.case_rows(cases, "", "classical", scoring.classical_maker(make), keep=lambda c: True,
                                metrics=lambda c, t: {}, trace_key=lambda i, c: i)  # fmt: skip
    return [kept[i] for i in range(len(cases))]


def _fmt(s: stats.Stat, scale: float = 1.0, digits: int = 1, unit: str = "") -> str:
    return s.format(scale, digits, unit)


# --- the estimator ---


def _estimates(traj: ev.Trajectory, params: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """(estimate, truth), each (n, 4): acceleration, velocity, position deviation and external force at the end of
    every step (the estimator fed the observations the controller saw)."""
    est = baselines.StateDeviationEstimator(params)
    est.update(traj.observation[0])
    rows = []
    after = np.vstack([traj.observation[1:], traj.observation[-1:]])  # observation[k + 1]: the end of step k
    for obs in after[:-1]:
        dev = est.update(obs)
        rows.append([*dev, est.external_force[0]])
    truth = np.column_stack([traj.acc_error, traj.vel_error, traj.pos_error, traj["external_force"]])[: len(rows)]
    return np.asarray(rows), truth


def estimator_table(suite: str, figure: Path | None = FIGURE) -> str:
    """The estimator against the true state on the suite's step, ramp and random-motion cases, driven by the
    paper's controller: per group, the true signals' RMS and the estimate's RMS error."""
    cases = [c for c in suites.build_suite(suite) if c.group in ("step", "ramp", "random")]
    by_group: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    shown: dict[str, tuple[ev.Trajectory, np.ndarray, np.ndarray]] = {}
    for case, traj in zip(cases, _trajectories(cases, baselines.PaperController), strict=True):
        est, truth = _estimates(traj, PlantParams())
        by_group.setdefault(case.group, []).append((est, truth))
        if case.plant == "held-out #1" and case.group not in shown:
            shown[case.group] = (traj, est, truth)
    lines = [
        f"Written by `{PROG} estimator --suite {suite}`: `baselines.StateDeviationEstimator` (the nominal plant's "
        "parameters, its default leaks and rest detector, no tare) fed the observations of the paper's controller "
        f"on the {suite} suite's step, ramp and random-motion cases, against the simulated rig's true deviation "
        "from the ideal body; RMS over every sample of every case of the group (the ramps: to the end, after the "
        "payload has broken free).",
        "",
        "| group | cases | acc. deviation RMS / error RMS (m/s^2) | vel. deviation RMS / error RMS (mm/s) | pos. "
        "deviation RMS / error RMS (mm) | max pos. error (mm) | external force RMS / error RMS (N) |",
        "|---|---|---|---|---|---|---|",
    ]
    for group, pairs in by_group.items():
        est = np.vstack([e for e, _ in pairs])
        truth = np.vstack([t for _, t in pairs])
        rms = np.sqrt(np.mean(truth**2, axis=0))
        err = np.sqrt(np.mean((est - truth) ** 2, axis=0))
        worst = max(float(np.max(np.abs(e[:, 2] - t[:, 2]))) for e, t in pairs)
        lines.append(
            f"| {group} | {len(pairs)} | {rms[0]:.3f} / {err[0]:.3f} | {1e3 * rms[1]:.1f} / {1e3 * err[1]:.2f} | "
            f"{1e3 * rms[2]:.1f} / {1e3 * err[2]:.2f} | {1e3 * worst:.2f} | {rms[3]:.3f} / {err[3]:.3f} |"
        )
    if figure is not None and shown:
        _plot_estimates(shown, figure)
        lines += ["", f"![estimate against truth]({Path('images/state') / figure.name})"]
    return "\n".join(lines)


def _plot_estimates(shown: dict[str, tuple[ev.Trajectory, np.ndarray, np.ndarray]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = ("acc. deviation (m/s$^2$)", "vel. deviation (m/s)", "pos. deviation (m)", "external force (N)")
    fig, axes = plt.subplots(4, len(shown), figsize=(5 * len(shown), 9), sharex="col", squeeze=False)
    for j, (group, (traj, est, truth)) in enumerate(shown.items()):
        t = traj.time[: len(est)]
        for i in range(4):
            ax = axes[i, j]
            ax.plot(t, truth[:, i], color="black", lw=1.2, label="true (simulated rig)")
            ax.plot(t, est[:, i], color="tab:orange", lw=0.9, ls="--", label="estimate (sensors)")
            ax.set_ylabel(labels[i])
            ax.grid(alpha=0.3)
        axes[0, j].set_title(f"{group}, held-out rig #1, paper's controller")
        axes[-1, j].set_xlabel("time (s)")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


# --- the controllers on a suite ---


def suite_rows(suite: str) -> list[dict[str, Any]]:
    """The scored rows, each also with ``ended_after_window``: the episode terminated after its metric window had
    ended (the suite scores that as a failure), and ``ideal_beyond_stroke``: the ideal body was past the end stop
    by then."""
    rows: list[dict[str, Any]] = []
    cases = [c for c in suites.build_suite(suite) if c.group != "offset"]  # the offsets: offsets_table
    for name, make in CONTROLLERS.items():  # each controller on every case at once (agents.scoring.case_rows)
        rows += scoring.case_rows(cases, name, "classical", scoring.classical_maker(make), metrics=_suite_metrics)[0]
    return suites.score_rows(rows)


def _suite_metrics(case: suites.Case, traj: ev.Trajectory) -> dict[str, Any]:
    row = suites.case_metrics(case, traj)
    row["ideal_beyond_stroke"] = int(abs(traj["ideal_pos"][-1]) > case.true_params.half_stroke)
    return row


def suite_table(suite: str) -> str:
    """Every controller of :data:`CONTROLLERS` on the suite against the state-feedback targets."""
    start = time.perf_counter()
    rows = suite_rows(suite)
    lines = []
    paper: dict[str, float] = {}
    late_note = ""
    for name in CONTROLLERS:
        r = [x for x in rows if x["controller"] == name]
        step = suites.rig_mean(r, "acc_reduction", lambda x: x["group"] == "step")
        random = [x for x in r if x["group"] == "random"]
        rand = stats.mean_ci((1.0 - x["acc_reduction"] for x in random), rigs=[x["plant"] for x in random])
        fric = suites.rig_mean(r, "friction_reduction", lambda x: x["group"] == "ramp")
        acc = [x for x in r if x["group"] in suites.ACC_GROUPS]
        pv = suites.rig_mean(acc, "vel_scored")
        pp = suites.rig_mean(acc, "pos_scored")
        worst_pp = max(x["pos_scored"] for x in acc)
        ramp_jolts = sum(x["jolt"] for x in r if x["group"] == "ramp")
        moved = sum(x["jolt"] for x in r if x["group"] == "rest")
        term = sum(x["terminated"] for x in r)
        if name == labels.PAPER:
            paper = {"step": step.mean, "fric": fric.mean, "pp": pp.mean, "worst": worst_pp}
        if name == labels.STATE:
            late = [x for x in r if x["group"] == "step" and x["ended_after_window"]]
            ref = {(x["case"], x["plant"]): x for x in rows if x["controller"] == labels.PASSIVE}
            del ref
            names = ", ".join(f"{x['case']} on {x['plant']}" for x in late)
            late_note = (
                f"{len(late)} step case(s) ended at an end stop after the metric window "
                f"({names}; the ideal body past the end stop by then: "
                f"{sum(x['ideal_beyond_stroke'] for x in late)} of {len(late)}), measured in full and scored by their "
                "window (gc_env.protocol.suites.case_metrics: no failure)"
            )
        lines.append(
            (name, step, rand, fric, pv, pp, worst_pp, ramp_jolts, moved, len([x for x in r if x["group"] == "rest"]), term)
        )
    out = [
        f"Written by `{PROG} suite --suite {suite}` ({time.perf_counter() - start:.0f} s of rollouts): the {suite} "
        "suite (`gc_env.protocol.suites`), scored as `experiments.compare` scores it; 95% cluster-bootstrap intervals over the "
        "rigs (n cases on so many rigs). Peak errors over the acceleration cases (steps, random motion, lunar, truss), "
        "each case's peak in its window.",
        "",
        "| controller | step: reduction vs passive | random: error / passive | friction reduction | peak velocity "
        "error (mm/s) | peak position error (mm) | largest peak position error (mm) | ramp jolts | rests moved | "
        "terminated |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, step, rand, fric, pv, pp, worst, jolts, moved, n_rest, term in lines:
        out.append(
            f"| {name} | {_fmt(step, 100, 1, '%')} | {rand.format(1, 3)} | {_fmt(fric, 100, 1, '%')} | "
            f"{_fmt(pv, 1e3, 1)} | {_fmt(pp, 1e3, 1)} | {1e3 * worst:.1f} | {jolts} | {moved} of {n_rest} | {term} |"
        )
    state = next(x for x in lines if x[0] == labels.STATE)
    if paper:
        checks = [
            ("steps at least the paper's reduction", state[1].mean >= paper["step"],
             f"{100 * state[1].mean:.1f}% against {100 * paper['step']:.1f}%"),
            ("peak position error at most half the paper's (mean over the acceleration cases)",
             state[5].mean <= 0.5 * paper["pp"], f"{1e3 * state[5].mean:.1f} mm against {1e3 * paper['pp']:.1f} mm"),
            ("largest peak position error at most half the paper's", state[6] <= 0.5 * paper["worst"],
             f"{1e3 * state[6]:.1f} mm against {1e3 * paper['worst']:.1f} mm"),
            ("no jolt (ramps) and no rest motion (rests)", state[7] == 0 and state[8] == 0,
             f"{state[7]} jolts, {state[8]} rests moved"),
            ("friction within a point of the paper's", state[3].mean >= paper["fric"] - 0.01,
             f"{100 * state[3].mean:.1f}% against {100 * paper['fric']:.1f}%"),
        ]  # fmt: skip
        out += ["", "Against the targets (`StateFeedbackController`):", ""]
        out += [f"- {what}: **{'met' if ok else 'missed'}** ({how})" for what, ok, how in checks]
        ended = late_note[:1].isdigit() and not late_note.startswith("0")
        out += ["", f"Step cases that ended after their window: {late_note}." if ended
                else "No step case ended at an end stop after its window."]  # fmt: skip
    return "\n".join(out)


# --- the offsets ---


def offset_plants(suite: str, joint: int = 0) -> list[PlantParams]:
    """The nominal rig and the suite's four held-out rigs (``gc_env.protocol.suites.held_out_plants``); ``joint > 0``: that
    many rigs of the joint-departure draw instead (``gc_env.protocol.robustness.joint_draw``, the suite's draw: every axis
    at once), the trim and the servo offset of each rig's own draw kept under the offsets' trims."""
    if joint:
        from gc_env.protocol import robustness as rb

        return [p for p, _ in rb.joint_draw(joint, rb.sweep_seed(suite if suite != "quick" else "validation", joint=True))]
    return [PlantParams(), *suites.held_out_plants(4, suites.suite_seed(suite))]


def offsets_table(suite: str, joint: int = 0) -> str:
    """The offset case group on the suite's plants (``joint``: on rigs of the joint draw), for the controllers of
    :data:`CONTROLLERS` but the passive."""
    start = time.perf_counter()
    cases = offsets.offset_cases(offset_plants(suite, joint), first_seed=suites.suite_seed(suite) + 50_000)
    kinds = {"trim, rest": lambda c: c.name.endswith("rest"), "trim, push pair": lambda c: "push" in c.name,
             "weight change": lambda c: c.name.startswith("weight")}  # fmt: skip
    out = [
        "",
        "| controller | kind | cases meeting the target | worst time to rest (s) | worst drift at rest (mm) | never at "
        "rest again | terminated |",
        "|---|---|---|---|---|---|---|",
    ]
    summary = []
    misses: list[str] = []
    for name, make in CONTROLLERS.items():
        if name == labels.PASSIVE:
            continue
        found, _ = scoring.case_rows(cases, name, "classical", scoring.classical_maker(make), metrics=offsets.offset_metrics)
        rows = list(zip(cases, found, strict=True))
        met_all = sum(m["met"] for _, m in rows)
        summary.append(f"{name}: {met_all} of {len(rows)}")
        if name == labels.STATE:
            misses = [
                f"{c.name} ({c.plant}: {m['settle_time']:.2f} s to rest"
                + (f", then {1e3 * m['rest_drift']:.1f} mm" if math.isfinite(m["settle_time"]) else "")
                + ")"
                for c, m in rows
                if not m["met"]
            ]
        for kind, pick in kinds.items():
            sel = [m for c, m in rows if pick(c)]
            settle = [m["settle_time"] for m in sel]
            drift = [m["rest_drift"] for m in sel if math.isfinite(m["settle_time"])]
            never = sum(not math.isfinite(s) for s in settle)
            finite = [s for s in settle if math.isfinite(s)]
            out.append(
                f"| {name} | {kind} | {sum(m['met'] for m in sel)} of {len(sel)} | "
                f"{max(finite):.2f} | {1e3 * max(drift) if drift else math.nan:.1f} | {never} | "
                f"{sum(m['terminated'] for m in sel)} |"
                if finite
                else f"| {name} | {kind} | 0 of {len(sel)} | n/a | n/a | {never} | {sum(m['terminated'] for m in sel)} |"
            )
    where = (
        f"{joint} rigs of the joint-departure draw (every robustness axis at once, gc_env.protocol.robustness.joint_draw) "
        if joint
        else f"the nominal rig and the {suite} suite's four held-out rigs "
    )
    head = [
        f"Written by `{PROG} offsets --suite {suite}{f' --joint {joint}' if joint else ''}` "
        f"({time.perf_counter() - start:.0f} s of rollouts): `gc_env.protocol.offsets.offset_cases` on {where}"
        f"({len(cases)} cases, 6 s each): counterweight trims off by {', '.join(f'{k:+g}' for k in offsets.TRIMS)} "
        f"breakaway forces, at rest from the start and after a balanced +-{offsets.PUSH} N push pair at "
        f"{offsets.EVENT_TIME:g} s; sudden weight changes of {', '.join(f'{w:+g}' for w in offsets.WEIGHT_CHANGES)} N "
        f"at rest at {offsets.EVENT_TIME:g} s. The target: at rest again (slower than 1 mm/s to the end) within "
        f"{offsets.SETTLE_TARGET:g} s of the event's end, then a drift below {1e3 * offsets.DRIFT_TARGET:g} mm. "
        "Worst figures over the cases that came to rest.",
        "",
        "Cases meeting the target: " + "; ".join(summary) + ".",
    ]
    tail = ["", f"The cases {labels.STATE} misses: " + ("; ".join(misses) if misses else "none") + "."]
    return "\n".join(head + out + tail)


# --- the rest gate ---

#: the residual actions the gate is tried with: name -> action at step k (a generator for the random one)
ACTIONS: dict[str, Callable[[int, np.random.Generator], float]] = {
    "zero": lambda k, rng: 0.0,
    "full +1": lambda k, rng: 1.0,
    "full -1": lambda k, rng: -1.0,
    "random uniform": lambda k, rng: float(rng.uniform(-1.0, 1.0)),
    "bang-bang 4 Hz": lambda k, rng: 1.0 if (k // 29) % 2 == 0 else -1.0,
}


def low_friction_rigs(n: int, seed: int = 700_000) -> list[PlantParams]:
    """Rigs of the training randomisation with the friction 0.2-0.6x nominal (seeds of no suite)."""
    rng = np.random.default_rng(seed)
    return [Randomization(friction=(0.2, 0.6)).sample(PlantParams(), rng) for _ in range(n)]


class _Residuals:
    """A residual action sequence of :data:`ACTIONS` as a policy (obs -> action at step k), its generator seeded at
    every reset."""

    def __init__(self, act: Callable[[int, np.random.Generator], float], seed: int) -> None:
        self.act, self.seed = act, seed

    def reset(self) -> None:
        self.k, self.rng = 0, np.random.default_rng(self.seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        a = np.array([self.act(self.k, self.rng)], dtype=np.float32)
        self.k += 1
        return a


def _rest_speed(env: gym.Env, act: Callable[[int, np.random.Generator], float], seed: int) -> float:
    """The payload's largest speed over a rest of the residual ``env`` driven by ``act`` (m/s)."""
    return ev.max_speed(ev.rollout(env, _Residuals(act, seed), seed=seed, max_steps=REST_STEPS))


def gate_table(rigs: int = 24) -> str:
    """On low-friction rigs the paper's controller holds still for 3 s at rest with no force: how many rigs each
    residual action moves (faster than MOVE_THRESHOLD) with the gate off and on (base ``pi_fuzzy``)."""
    start = time.perf_counter()
    plants = low_friction_rigs(rigs)
    cases = [suites.Case("rest", "rest", f"low-friction #{i}", p, sc.rest(0.0), i, steps=REST_STEPS)
             for i, p in enumerate(plants)]  # fmt: skip
    paper, _ = scoring.case_rows(cases, labels.PAPER, "classical", scoring.classical_maker(baselines.PaperController),
                                 metrics=lambda c, t: {"max_speed": ev.max_speed(t)})  # fmt: skip
    held = [(i, p) for (i, p), r in zip(enumerate(plants), paper, strict=True) if r["max_speed"] <= ev.MOVE_THRESHOLD]
    lines = [
        "",
        "| residual action | rigs moved, gate off | rigs moved, gate on | largest speed, gate on (mm/s) |",
        "|---|---|---|---|",
    ]
    for name, act in ACTIONS.items():
        moved = {False: 0, True: 0}
        worst = 0.0
        for gate in (False, True):
            for i, p in held:
                env = gym.make(
                    RESIDUAL_ENV_ID, base="pi_fuzzy", true_params=p, scenario=sc.rest(0.0),
                    max_episode_steps=REST_STEPS, rest_gate=gate,
                )  # fmt: skip
                speed = _rest_speed(env, act, seed=i)
                moved[gate] += speed > ev.MOVE_THRESHOLD
                if gate:
                    worst = max(worst, speed)
        lines.append(f"| {name} | {moved[False]} of {len(held)} | {moved[True]} of {len(held)} | {1e3 * worst:.3f} |")
    head = [
        f"Written by `{PROG} gate` ({time.perf_counter() - start:.0f} s): {rigs} rigs of the training randomisation "
        f"with static friction 0.2-0.6x nominal (`experiments.state.low_friction_rigs`); the {len(held)} the paper's "
        "controller holds still for 3 s at rest with no force (slower than 1 mm/s throughout) carry the residual env "
        '(`base="pi_fuzzy"`, residual up to 0.01 N m) driven by each action sequence, without and with '
        "`rest_gate=True`. A rig counts as moved when the payload is faster than `gc_env.protocol.evaluation.MOVE_THRESHOLD`.",
    ]
    return "\n".join(head + lines)


def write(part: str, suite: str, text: str, out: Path, docs: bool) -> Path:
    path = out / part / (f"{suite}.md" if part != "gate" else "gate.md")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text + "\n")
    if docs:
        from experiments.docs import replace_block

        DOCS.write_text(replace_block(DOCS.read_text(), f"state-{part}", text))
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("part", choices=("estimator", "suite", "offsets", "gate"))
    parser.add_argument("--suite", default=Args.suite, choices=("validation", "test"), help="the suite (default %(default)s)")
    parser.add_argument("--quick", action="store_true", help="the quick suite instead (a smoke run; never for choosing)")
    parser.add_argument("--docs", action="store_true", help="also write the table into docs/controllers.md")
    parser.add_argument("--out", type=Path, default=Args.out)
    parser.add_argument("--joint", type=int, default=0, metavar="N",
                        help="offsets: on N rigs of the joint-departure draw instead of the suite's rigs")  # fmt: skip
    ns = parser.parse_args(argv)
    ns.suite = "quick" if ns.quick else ns.suite
    if ns.joint and (ns.part != "offsets" or not 1 <= ns.joint <= 100 or ns.docs):
        parser.error(f"--joint {ns.joint}: only for offsets, with 1 to 100 rigs, and not into the docs (--docs)")
    if ns.part == "estimator":
        text = estimator_table(ns.suite, FIGURE if ns.docs else ns.out / "estimator" / "estimator.png")
    elif ns.part == "suite":
        text = suite_table(ns.suite)
    elif ns.part == "offsets":
        text = offsets_table(ns.suite, ns.joint)
    else:
        text = gate_table()
    path = write(ns.part, ns.suite + (f"-joint{ns.joint}" if ns.joint else ""), text, ns.out, ns.docs)
    print(text)
    print(f"\nwritten to {path}" + (f" and {DOCS}" if ns.docs else ""))
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
