"""Compare every controller on a held-out suite: the project's main job.

    python -m experiments.compare            # full suite, about a minute with the shipped agents on 2 cores
    python -m experiments.compare --quick    # smoke run

Controllers: the passive counterweight, PI, PI + fuzzy (the paper's complete system), every shipped agent
(``agents.PRETRAINED``: residual agents on the PI controller, and the agent trained from scratch) and the two oracles
(the paper's ideal torque with the true force and friction, limited only by the sampling delay; the second also
damps the cable modes with the true stretch rate).

Suite (seeds disjoint from training and from the EvalCallback): the paper's steps (1.03 N and 0.286 N, both
signs), other amplitudes, slow ramps (apparent static friction), random robot motion; on the nominal plant and on
randomised plants never seen in training; lunar gravity; a varying truss share.  Writes ``summary.md``,
``results.csv`` and PNG figures to ``results/compare/``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import textwrap
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import gc_env  # noqa: F401  (registers the envs)
from agents.config import TEST_SEED
from experiments import evaluation as ev
from experiments.cli import usable_cores
from gc_env import PlantParams, Randomization
from gc_env import scenarios as sc

__all__ = ["Case", "SuiteSpec", "build_suite", "controllers", "evaluate", "main", "summarise"]

STEP_START = 0.1
STEP_WINDOW = 1.0  # s: metrics of a step test are taken over 1 s after the step
RAMP_RATE = 0.2  # N/s
RAMP_STEPS = 6 * 230  # 6 s: the passive payload breaks away near 3.6 s


@dataclass(frozen=True)
class Case:
    """One held-out test: a plant, a scenario and a seed."""

    name: str
    group: str  # "step", "ramp", "random", "lunar", "truss"
    plant: str  # "nominal" or "held-out #k"
    true_params: PlantParams
    scenario: sc.Scenario
    seed: int
    steps: int = 1150
    window: tuple[float, float] | None = None  # (start, duration) of the metrics, else the whole episode
    target_gravity: float = 0.0


def held_out_plants(n: int, nominal: PlantParams | None = None, seed: int = TEST_SEED) -> list[PlantParams]:
    """``n`` plants drawn from the training distribution with seeds no training run or EvalCallback uses."""
    nominal = PlantParams() if nominal is None else nominal
    return [Randomization().sample(nominal, np.random.default_rng(seed + 7919 * k)) for k in range(n)]


def build_suite(quick: bool = False, seed: int = TEST_SEED) -> list[Case]:
    """The held-out suite (``quick``: a handful of cases for a smoke run).  ``seed`` draws its randomised plants and
    motions: another value (far from the training seeds, below 1000, and the EvalCallback's, from 10000) gives a
    fresh suite of the same design, to check a result that was chosen on this one."""
    if seed < 100_000:
        raise ValueError(f"seed={seed!r} must be at least 100000 (below, the seeds are the training and evaluation ones)")
    nominal = PlantParams()
    win = (STEP_START, STEP_WINDOW)
    steps = [1.03, -1.03, 0.286, -0.286, 0.6, -0.6] if not quick else [1.03, 0.286]
    cases: list[Case] = []
    case_seed = seed

    def add(name: str, group: str, plant: str, p: PlantParams, scenario: sc.Scenario, **kw: Any) -> None:
        nonlocal case_seed
        case_seed += 1
        cases.append(Case(name, group, plant, p, scenario, case_seed, **kw))

    drawn = held_out_plants(1 if quick else 4, seed=seed)
    plants = [("nominal", nominal)] + [(f"held-out #{k + 1}", p) for k, p in enumerate(drawn)]
    for label, p in plants:
        amps = steps if label == "nominal" else ([1.03, -0.286] if not quick else [1.03])
        for a in amps:
            add(f"step {a:+.3g} N", "step", label, p, sc.step(a, start=STEP_START), steps=int(1.2 * 230), window=win)
        for r in [RAMP_RATE, -RAMP_RATE] if not quick else [RAMP_RATE]:
            add(f"ramp {r:+.2g} N/s", "ramp", label, p, sc.ramp(r, start=STEP_START), steps=RAMP_STEPS)
        for k in range(1 if quick else 2):
            add(f"random motion {k + 1}", "random", label, p, sc.RandomMotion())
    add("lunar random motion", "lunar", "nominal", nominal, sc.RandomMotion(), target_gravity=1.62)
    add(
        "lunar step +1.03 N",
        "lunar",
        "nominal",
        nominal,
        sc.step(1.03, start=STEP_START),
        steps=int(1.2 * 230),
        window=win,
        target_gravity=1.62,
    )
    if not quick:
        add("truss share, random motion", "truss", "nominal", nominal, sc.RandomMotion() + sc.truss_share(0.3, 0.15, 2.5))
        add("truss share, rest", "truss", "nominal", nominal, sc.rest() + sc.truss_share(0.3, 0.15, 2.5))
    return cases


#: the second oracle: the paper's ideal torque plus a damper on the true cable stretch rate (N s/m), see
#: :class:`baselines.OracleController`
ORACLE_CABLE_DAMPING = 20.0
DAMPED_ORACLE = "oracle + cable damping"
#: the paper's controller with the breakaway kick (baselines.kick): not the paper's, a hand rule for static friction
KICK = "PI + fuzzy + breakaway kick"


@dataclass
class Entry:
    """A controller under test: how to build its env and its policy for a case."""

    name: str
    kind: str  # "classical", "residual agent", "agent", "oracle"
    make: Callable[[Case], tuple[gym.Env, Any]]
    meta: dict[str, Any] = field(default_factory=dict)


def _base_env(case: Case) -> gym.Env:
    return gym.make(
        "gc_env/GravityCompensation-v0",
        true_params=case.true_params,
        scenario=case.scenario,
        target_gravity=case.target_gravity,
        max_episode_steps=case.steps,
    )


def controllers(
    include_agents: bool = True, names: list[str] | None = None, directory: Path | None = None
) -> list[Entry]:
    """Everything the comparison evaluates, in table order: the classical controllers, the shipped agents (only
    ``names`` if given; from ``directory``, default ``agents/pretrained``) and the oracle."""
    import baselines

    def classical(cls: type) -> Callable[[Case], tuple[gym.Env, Any]]:
        def make(case: Case) -> tuple[gym.Env, Any]:
            env = _base_env(case)
            return env, cls(env)

        return make

    entries = [
        Entry("passive", "classical", classical(baselines.PassiveController)),
        Entry("PI", "classical", classical(baselines.PIController)),
        Entry("PI + fuzzy (paper)", "classical", classical(baselines.PaperController)),
        Entry(KICK, "classical", classical(baselines.BreakawayKickController)),
    ]
    if include_agents:
        import agents
        from agents.pretrained import PRETRAINED_DIR, available

        directory = PRETRAINED_DIR if directory is None else directory
        known = available(directory)
        unknown = sorted(set(names or ()) - set(known))
        if unknown:
            raise ValueError(f"no shipped agent(s) {unknown} in {directory}; available: {list(known)}")
        for name in known if names is None else names:
            agent = agents.load_pretrained(name, directory)

            def make(case: Case, agent: Any = agent) -> tuple[gym.Env, Any]:
                env = agent.make_env(
                    randomize=False,
                    true_params=case.true_params,
                    scenario=case.scenario,
                    target_gravity=case.target_gravity,
                    max_episode_steps=case.steps,
                )
                return env, agent

            kind = "residual agent" if "Residual" in agent.env_id else "agent (from scratch)"
            entries.append(Entry(name, kind, make, agent.meta))
    def oracle(**kw: Any) -> Callable[[Case], tuple[gym.Env, Any]]:
        def make(case: Case) -> tuple[gym.Env, Any]:
            env = _base_env(case)
            return env, baselines.OracleController(env, **kw)

        return make

    entries.append(Entry("oracle", "oracle", oracle()))
    entries.append(Entry(DAMPED_ORACLE, "oracle", oracle(cable_damping=ORACLE_CABLE_DAMPING)))
    return entries


def case_metrics(case: Case, traj: ev.Trajectory) -> dict[str, float]:
    """The metrics of one rollout."""
    if case.group == "ramp":  # a ramp is a friction test: once the payload moves, the ideal body runs away
        nan = math.nan
        return {
            "rms_acc_error": nan,
            "peak_vel_error": nan,
            "peak_pos_error": nan,
            "rms_torque": nan,
            "static_friction": ev.apparent_static_friction(traj),
            "terminated": 0.0,
        }
    start, duration = case.window if case.window else (0.0, None)
    out = {
        "rms_acc_error": ev.rms_acceleration_error(traj, start, duration),
        "peak_vel_error": ev.peak_velocity_error(traj, start, duration),
        "peak_pos_error": ev.peak_position_error(traj, start, duration),
        "rms_torque": ev.rms_torque(traj, start, duration),
        "static_friction": ev.apparent_static_friction(traj) if case.group == "ramp" else math.nan,
        "terminated": 1.0 if traj.termination_reason not in (None, "truncated") else 0.0,
    }
    return out


def _rollouts(cases: list[Case], entry: Entry) -> tuple[list[dict[str, Any]], dict]:
    """One controller on every case: its rows and the step traces the figures overlay."""
    rows: list[dict[str, Any]] = []
    traces: dict[tuple[str, str], ev.Trajectory] = {}
    for case in cases:
        env, policy = entry.make(case)
        traj = ev.rollout(env, policy, seed=case.seed)
        env.close()
        rows.append({
            "case": case.name,
            "group": case.group,
            "plant": case.plant,
            "controller": entry.name,
            "kind": entry.kind,
            **case_metrics(case, traj),
        })  # fmt: skip
        if case.plant == "nominal" and case.name in ("step +1.03 N", "step +0.286 N"):
            traces[(case.name, entry.name)] = traj
    return rows, traces


@dataclass(frozen=True)
class SuiteSpec:
    """What a worker process rebuilds the cases and controllers from (closures do not cross processes)."""

    quick: bool = False
    include_agents: bool = True
    names: tuple[str, ...] | None = None
    directory: Path | None = None
    seed: int = TEST_SEED

    def build(self) -> tuple[list[Case], list[Entry]]:
        names = None if self.names is None else list(self.names)
        return build_suite(self.quick, self.seed), controllers(self.include_agents, names, self.directory)


_WORKER: dict[str, Any] = {}


def _worker_start(spec: SuiteSpec) -> None:
    import torch

    torch.set_num_threads(1)  # one core per worker (and the same numbers as a serial run, which sets the same)
    _WORKER["cases"], _WORKER["entries"] = spec.build()


def _worker_run(index: int) -> tuple[int, list[dict[str, Any]], dict]:
    rows, traces = _rollouts(_WORKER["cases"], _WORKER["entries"][index])
    return index, rows, traces


def evaluate(
    cases: list[Case], entries: list[Entry], progress: bool = True, jobs: int = 1, spec: SuiteSpec | None = None
) -> tuple[list[dict[str, Any]], dict]:
    """Roll out every controller on every case; returns one row per (case, controller), case by case, and the step
    traces.  ``jobs > 1`` spreads the controllers over that many worker processes, which rebuild ``cases`` and
    ``entries`` from ``spec`` (the rollouts are seeded by their case, so the numbers do not depend on ``jobs``).
    The workers are spawned: a script that calls this with ``jobs > 1`` needs ``if __name__ == "__main__":``."""
    from tqdm.auto import tqdm

    per_entry: list[tuple[list[dict[str, Any]], dict]] = [([], {})] * len(entries)
    bar = tqdm(total=len(cases) * len(entries), desc="compare", disable=not progress, unit="episode")
    if jobs > 1 and len(entries) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        if spec is None:
            raise ValueError("evaluate(jobs > 1) needs the SuiteSpec the workers rebuild cases and entries from")
        ctx = mp.get_context("spawn")  # no fork of a process holding torch and numba threads
        with ProcessPoolExecutor(min(jobs, len(entries)), mp_context=ctx, initializer=_worker_start, initargs=(spec,)) as pool:
            futures = [pool.submit(_worker_run, i) for i in range(len(entries))]
            for future in as_completed(futures):
                i, rows, traces = future.result()
                per_entry[i] = (rows, traces)
                bar.update(len(cases))
    else:
        for i, entry in enumerate(entries):
            per_entry[i] = _rollouts(cases, entry)
            bar.update(len(cases))
    bar.close()
    rows = [per_entry[e][0][c] for c in range(len(cases)) for e in range(len(entries))]  # case by case
    traces = {k: v for _, t in per_entry for k, v in t.items()}
    passive = {(r["case"], r["plant"]): r for r in rows if r["controller"] == "passive"}
    for r in rows:
        ref = passive[(r["case"], r["plant"])]
        r["acc_reduction"] = 1.0 - r["rms_acc_error"] / ref["rms_acc_error"]
        r["friction_reduction"] = 1.0 - r["static_friction"] / ref["static_friction"] if r["group"] == "ramp" else math.nan
    return rows, traces


def mean_ci(values: list[float], resamples: int = 2000) -> tuple[float, float, float]:
    """Mean and a 95% bootstrap percentile interval over the cases (NaNs, i.e. not measurable, are left out)."""
    x = np.asarray([v for v in values if not math.isnan(v)], dtype=float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if x.size < 2:
        return m, m, m
    rng = np.random.default_rng(0)
    means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return m, float(lo), float(hi)


COLUMNS = (
    ("rms_acc_error", "RMS acc. error (m/s^2)", 3),
    ("acc_reduction", "acc. error reduction vs passive", 1),
    ("peak_vel_error", "peak vel. error (m/s)", 3),
    ("peak_pos_error", "peak pos. error (m)", 3),
    ("static_friction", "apparent static friction (N)", 3),
    ("friction_reduction", "friction reduction vs passive", 1),
    ("rms_torque", "RMS torque (N m)", 4),
)


def summarise(rows: list[dict[str, Any]], subset: Callable[[dict], bool] = lambda r: True) -> dict[str, dict[str, tuple]]:
    """controller -> column -> (mean, lo, hi) over the rows in ``subset``."""
    out: dict[str, dict[str, tuple]] = {}
    for r in rows:
        if subset(r):
            out.setdefault(r["controller"], {k: [] for k, _, _ in COLUMNS})
            for k, _, _ in COLUMNS:
                out[r["controller"]][k].append(r[k])
    return {c: {k: mean_ci(v) for k, v in cols.items()} for c, cols in out.items()}


def markdown_table(summary: dict[str, dict[str, tuple]]) -> str:
    head = "| controller | " + " | ".join(label for _, label, _ in COLUMNS) + " |"
    sep = "|---|" + "---|" * len(COLUMNS)
    lines = [head, sep]
    for name, cols in summary.items():
        cells = []
        for key, _, digits in COLUMNS:
            m, lo, hi = cols[key]
            if math.isnan(m):
                cells.append("-")
            elif key.endswith("reduction"):
                cells.append(f"{100 * m:.{digits}f}% [{100 * lo:.{digits}f}, {100 * hi:.{digits}f}]")
            else:
                cells.append(f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


PAIRED_REFERENCE = "PI + fuzzy (paper)"


def paired_differences(rows: list[dict[str, Any]], reference: str = PAIRED_REFERENCE) -> dict[str, dict[str, tuple]]:
    """controller -> {"acc": relative change of the RMS acceleration error against ``reference`` on the same case,
    "friction": change of the apparent static friction (N)} as (mean, lo, hi) over the cases: paired, so the
    case-to-case spread (which dominates the intervals of the absolute figures) cancels."""
    ref = {(r["case"], r["plant"]): r for r in rows if r["controller"] == reference}
    acc: dict[str, list[float]] = {}
    fric: dict[str, list[float]] = {}
    for r in rows:
        base = ref.get((r["case"], r["plant"]))
        if base is None or r["controller"] == reference:
            continue
        acc.setdefault(r["controller"], [])
        fric.setdefault(r["controller"], [])
        if not math.isnan(r["rms_acc_error"]) and base["rms_acc_error"] > 0:
            acc[r["controller"]].append(r["rms_acc_error"] / base["rms_acc_error"] - 1.0)
        if not math.isnan(r["static_friction"]) and not math.isnan(base["static_friction"]):
            fric[r["controller"]].append(r["static_friction"] - base["static_friction"])
    return {c: {"acc": mean_ci(acc[c]), "friction": mean_ci(fric[c])} for c in acc}


def paired_table(paired: dict[str, dict[str, tuple]], reference: str = PAIRED_REFERENCE) -> str:
    """Markdown: each controller against ``reference``, case by case; "better" when the whole interval is < 0."""
    lines = [
        f"| controller | RMS acc. error vs {reference} | apparent static friction vs {reference} (N) | better on both |",
        "|---|---|---|---|",
    ]
    for name, d in paired.items():
        (am, alo, ahi), (fm, flo, fhi) = d["acc"], d["friction"]
        acc = "-" if math.isnan(am) else f"{100 * am:+.1f}% [{100 * alo:+.1f}, {100 * ahi:+.1f}]"
        fric = "-" if math.isnan(fm) else f"{fm:+.4f} [{flo:+.4f}, {fhi:+.4f}]"
        better = "yes" if ahi < 0 and fhi < 0 else "no"
        lines.append(f"| {name} | {acc} | {fric} | {better} |")
    return "\n".join(lines)


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def plot_traces(traces: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for case in sorted({c for c, _ in traces}):
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for (c, name), traj in traces.items():
            if c != case:
                continue
            t = traj.time - STEP_START
            style = {"passive": "k", "oracle": "0.6", DAMPED_ORACLE: "0.3"}.get(name)
            for ax, y in zip(axes, (traj.acc_error, traj.vel_error, traj.pos_error), strict=True):
                ax.plot(t, y, lw=0.9, label=name, color=style, ls="--" if name.startswith("oracle") else "-")
        for ax, label in zip(axes, ("acceleration error (m/s$^2$)", "velocity error (m/s)", "position error (m)"), strict=True):
            ax.set_ylabel(label)
            ax.axhline(0, color="0.8", lw=0.5)
            ax.grid(alpha=0.3)
        axes[0].set_title(f"{case} on the nominal plant: error against the ideal weightless body")
        axes[0].legend(fontsize=7, ncol=3)
        axes[-1].set_xlabel("time after the step (s)")
        fig.tight_layout()
        path = out / f"step_{case.split()[1].replace('+', 'p').replace('-', 'm')}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_bars(summary: dict[str, dict[str, tuple]], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, key, title in zip(
        axes,
        ("acc_reduction", "friction_reduction"),
        ("RMS acceleration error reduction vs passive", "apparent static friction reduction"),
        strict=True,
    ):
        m = np.array([summary[n][key][0] for n in names]) * 100
        lo = np.array([summary[n][key][1] for n in names]) * 100
        hi = np.array([summary[n][key][2] for n in names]) * 100
        ax.bar(
            range(len(names)),
            np.nan_to_num(m),
            yerr=[np.nan_to_num(m - lo), np.nan_to_num(hi - m)],
            capsize=4,
            color=["0.3" if n == "passive" else "0.6" if n.startswith("oracle") else "tab:blue" for n in names],
        )
        ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel("%")
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path = out / "bars.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _reference_returns(
    reward_weights: dict | None = None, scenario: Any = None, episodes: int = 5
) -> list[tuple[str, float, str]]:
    """Returns of the classical controllers on the EvalCallback's episodes (``agents.train``: seeds EVAL_SEED + k,
    randomised plants, the training ``scenario``) under ``reward_weights``: the lines a learning curve must cross (a
    zero residual earns the base controller's return)."""
    import baselines
    from agents.config import EVAL_SEED

    out = []
    for label, cls, style in (("PI (zero residual)", baselines.PIController, "--"),
                              ("PI + fuzzy (paper)", baselines.PaperController, ":")):  # fmt: skip
        total = 0.0
        for k in range(episodes):
            env = gym.make(
                "gc_env/GravityCompensation-v0",
                randomize=True,
                reward_weights=reward_weights,
                **({} if scenario is None else {"scenario": scenario}),
            )
            total += float(ev.rollout(env, cls(env), seed=EVAL_SEED + k).reward.sum())
        out.append((label, total / episodes, style))
    return out


def plot_learning_curves(out: Path) -> Path | None:
    """Learning curves (EvalCallback on held-out seeds) of the shipped agents and their sibling seeds: one panel
    per reward (returns under other weights are on another scale), each with the classical controllers' returns."""
    import json

    from agents.pretrained import PRETRAINED_DIR

    curves_file = PRETRAINED_DIR / "learning_curves.json"
    if not curves_file.exists():
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = json.loads(curves_file.read_text())
    panels: dict[str, list[str]] = {}
    for group, runs in curves.items():  # a panel per reward and training scenario: the returns' scale
        key = json.dumps([runs[0].get("reward_weights"), runs[0].get("scenario")], sort_keys=True)
        panels.setdefault(key, []).append(group)
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 6.5), squeeze=False)
    for ax, (key, groups) in zip(axes[0], panels.items(), strict=True):
        weights, scenario = json.loads(key)
        for group in groups:
            runs = curves[group]
            xs = [np.asarray(r["timesteps"]) for r in runs]
            n = min(len(x) for x in xs)
            ys = np.array([np.asarray(r["mean_reward"])[:n] for r in runs])
            x = xs[0][:n]
            # the panel's title names the reward and the training motion; the legend tells the panel's curves apart
            short = textwrap.fill(runs[0]["legend"].replace("ResidualGravityCompensation-v0", "residual env"), 64)
            (line,) = ax.plot(x, ys.mean(axis=0), label=f"{short} ({len(runs)} seed{'s' if len(runs) > 1 else ''})")
            ax.fill_between(x, ys.min(axis=0), ys.max(axis=0), color=line.get_color(), alpha=0.2)
        for label, value, style in _reference_returns(weights, scenario):
            ax.axhline(value, color="k", ls=style, lw=1.0, label=label)
        title = "default reward" if weights is None else "reward weights " + ", ".join(f"{k} {v:g}" for k, v in weights.items())
        title += " (shaded: min-max over seeds)"
        if scenario is not None:
            title += "\ntraining motion " + json.dumps(scenario, separators=(",", ":"))
        ax.set_title("\n".join(textwrap.fill(line, 72) for line in title.split("\n")), fontsize=9)
        ax.set_xlabel("environment steps")
        ax.set_ylabel("mean episode return (held-out eval seeds)")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16))
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "learning_curves.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m experiments.compare", description="Compare every controller on the held-out suite."
    )
    parser.add_argument("--quick", action="store_true", help="a few cases only (smoke run)")
    parser.add_argument("--out", type=Path, default=Path("results/compare"), help="output folder")
    parser.add_argument("--no-agents", action="store_true", help="classical controllers and the oracle only")
    parser.add_argument("--agents", nargs="+", metavar="NAME", help="only these shipped agents (default: all)")
    parser.add_argument(
        "--agents-dir", type=Path, default=None, help="folder of agents in the shipped format (default agents/pretrained)"
    )
    parser.add_argument("--jobs", type=int, default=usable_cores(), help="worker processes (default: one per core, %(default)s)")
    parser.add_argument(
        "--suite-seed", type=int, default=TEST_SEED,
        help="seed of the suite's plants and motions (default %(default)s; another value >= 100000: a fresh suite)",
    )  # fmt: skip
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.jobs < 1:  # before anything is written
        parser.error(f"--jobs {args.jobs} must be at least 1")
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    import torch

    torch.set_num_threads(1)  # small MLPs: one thread is fastest, and the workers of --jobs use one each
    names = None if args.agents is None else tuple(args.agents)
    spec = SuiteSpec(args.quick, not args.no_agents, names, args.agents_dir, args.suite_seed)
    cases, entries = spec.build()
    rows, traces = evaluate(cases, entries, progress=not args.no_progress, jobs=args.jobs, spec=spec)
    overall = summarise(rows)
    held_out = summarise(rows, lambda r: r["plant"].startswith("held-out"))
    nominal = summarise(rows, lambda r: r["plant"] == "nominal")
    write_csv(rows, args.out / "results.csv")
    text = [
        "# Controller comparison on the held-out suite",
        "",
        f"{len(cases)} cases x {len(entries)} controllers; mean [95% bootstrap interval] over the cases. Step metrics over 1 s "
        "after the step; static friction from slow ramps (force when the payload first exceeds 1 mm/s).",
        "",
        "## All cases",
        "",
        markdown_table(overall),
        "",
        f"## Case by case against {PAIRED_REFERENCE}",
        "",
        "Mean [95% bootstrap interval] over the cases of each controller's change against the paper's controller on the "
        "same case (RMS acceleration error relative, static friction in N; negative is better).",
        "",
        paired_table(paired_differences(rows)),
        "",
        "## Held-out randomised plants",
        "",
        markdown_table(held_out),
        "",
        "## Nominal plant (incl. lunar gravity and truss share)",
        "",
        markdown_table(nominal),
        "",
    ]
    if not args.no_plots:
        figures = plot_traces(traces, args.out) + [plot_bars(overall, args.out)]
        curve = plot_learning_curves(args.out)
        if curve:
            figures.append(curve)
        text += ["## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figures] + [""]
    text.append(f"wall time {time.perf_counter() - start:.1f} s")
    summary = "\n".join(text)
    (args.out / "summary.md").write_text(summary + "\n")
    print(summary)
    print(f"\nwrote {args.out}/summary.md, results.csv and figures")
    return 0


if __name__ == "__main__":
    from experiments.cli import run_cli

    sys.exit(run_cli(main))
