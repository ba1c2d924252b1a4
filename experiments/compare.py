"""Compare every controller on the evaluation suites: the project's main job.

    python -m experiments.compare                      # validation (every choice is made on it), then test (report)
    python -m experiments.compare --suite test         # one suite alone (--suite-seed S: a fresh draw of its design)
    python -m experiments.compare --rigs 160           # more held-out rigs per suite (default gc_env.protocol.suites.RIGS)
    python -m experiments.compare --quick              # smoke run (its own cases and output folder)

Controllers: the passive counterweight, PI, PI + fuzzy (the paper's complete system), the paper's controller with
the breakaway kick (a hand rule), the paper's with the cable damping, every shipped agent (``agents.PRETRAINED``)
and any in ``--agents-dir``, and the two oracles (the paper's ideal torque with the true force and friction, limited
only by the sampling delay; the second also damps the cable modes with the true stretch rate: bounds that know the
true state, not controllers).

Each controller runs on all the cases of both suites at once, one native vector env per episode length holding
every suite and gravity (``agents.scoring.case_rows``: a case's row is the same alone or in any batch, bit for bit),
the controllers spread over ``--jobs`` worker processes.

Suites (``gc_env.protocol.suites``): validation and test have the same design and disjoint rigs, motions and seeds.  Every
case counts: a ramp on which a controller jolts the payload, or that it cannot score, is its worst outcome (no
friction reduction), an acceleration case it ends early is no better than passive, and every aggregate says how
many cases and rigs it rests on; every interval resamples rigs.  Writes ``summary.md``, ``results.csv`` and PNG
figures to ``results/compare/<suite>/`` and prints a short takeaway.
"""

from __future__ import annotations

import argparse
import csv
import gc
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

import gc_env  # noqa: F401  (registers the envs)
from agents import scoring
from agents.pretrained import existing_agents_dir
from baselines import labels
from gc_env import PlantParams
from gc_env.cli import existing_file, usable_cores, write_csv
from gc_env.protocol import evaluation as ev
from gc_env.protocol import stats, suites, verdicts
from gc_env.protocol.stats import Stat
from gc_env.protocol.suites import (
    ACC_GROUPS,
    STEP_START,
    STEP_WINDOW,  # noqa: F401  (re-exported: experiments.bound and its tests use it)
    Case,
    held_out_plants,
)

__all__ = [
    "Case", "SuiteResult", "SuiteSpec", "build_suite", "controllers", "evaluate", "held_out_plants", "main", "run",
    "summarise",
]  # fmt: skip


def build_suite(
    suite: str = "test", seed: int | None = None, *, quick: bool = False, rigs: int | None = None,
    nominal: PlantParams | None = None,
) -> list[Case]:
    """``gc_env.protocol.suites.build_suite``: the cases of ``suite`` (``quick=True``: the smoke suite)."""
    return suites.build_suite("quick" if quick else suite, seed, rigs, nominal=nominal)


#: the second oracle: the paper's ideal torque plus a damper on the true cable stretch rate (N s/m), see
#: :class:`baselines.OracleController`
ORACLE_CABLE_DAMPING = 20.0
#: learning curves are the study's (one reward, seeds as bands), not the shipped agents' mixed rewards
STUDY_CURVES = (
    "Learning curves, one reward and five seeds per algorithm as bands, against env steps and wall time: the agent "
    "study's report (`python -m agents.study report algorithms`): learning_curves.png in the folder "
    "docs/studies/algorithms/ of gc-env's source repository (a checkout, not the installed package)."
)


@dataclass
class Entry:
    """A controller under test: how to build its env and its policy for a batch of cases."""

    name: str
    kind: str  # "classical", "residual agent", "agent", "oracle"
    #: ``make(cases) -> (vector env, policy)``: every case of a batch at once (``agents.scoring.case_rows``)
    make: Callable[[list[Case]], tuple[Any, Any]]
    meta: dict[str, Any] = field(default_factory=dict)


_AGENTS: dict[tuple[str, Path], Any] = {}


def _agent(name: str, directory: Path) -> Any:
    """A shipped agent, loaded lazily (its policy at its first rollout: a parallel run's main process, which only
    names the agents, builds none) and once per process (a worker serving both suites loads it once)."""
    import agents

    key = (name, Path(directory).resolve())
    if key not in _AGENTS:
        _AGENTS[key] = agents.load_pretrained(name, directory, lazy=True)
    return _AGENTS[key]


def controllers(
    include_agents: bool = True,
    names: list[str] | None = None,
    directory: Path | None = None,
    shipped: bool = True,
) -> list[Entry]:
    """Everything the comparison evaluates, in table order: the classical controllers, the agents (the shipped
    ones unless ``shipped=False``, plus those in ``directory``; only ``names`` if given) and the two oracles."""
    import baselines

    def classical(name: str, cls: type) -> Entry:
        return Entry(name, "classical", scoring.classical_maker(cls))

    entries = [
        classical(labels.PASSIVE, baselines.PassiveController),
        classical(labels.PI, baselines.PIController),
        classical(labels.PAPER, baselines.PaperController),
        classical(labels.KICK, baselines.BreakawayKickController),
        classical(labels.DAMPED, baselines.CableDampingController),
        classical(labels.STATE, baselines.StateFeedbackController),
        classical(labels.DAMPED_NOMINAL, partial(baselines.CableDampingController, design="nominal")),
        classical(labels.STATE_NOMINAL, partial(baselines.StateFeedbackController, design="nominal")),
    ]
    if include_agents:
        from agents.pretrained import PRETRAINED_DIR, available

        sources: dict[str, Path] = {}
        if shipped:
            sources.update({n: PRETRAINED_DIR for n in available(PRETRAINED_DIR)})
        if directory is not None:
            for n in available(directory):
                if n in sources and sources[n] != directory:
                    raise ValueError(f"agent {n!r} is both shipped and in {directory}: rename one, or pass --no-shipped")
                sources[n] = directory
        unknown = sorted(set(names or ()) - set(sources))
        if unknown:
            raise ValueError(f"no agent(s) {unknown} among the agents compared; available: {sorted(sources)}")
        for name in sorted(sources) if names is None else names:
            agent = _agent(name, sources[name])
            kind = "residual agent" if "Residual" in agent.env_id else "agent (from scratch)"
            entries.append(Entry(name, kind, scoring.agent_maker(agent), agent.meta))

    bound = "oracle (bound: knows the true state)"
    entries.append(Entry(labels.ORACLE, bound, scoring.classical_maker(baselines.OracleController)))
    entries.append(Entry(labels.DAMPED_ORACLE, bound,
                         scoring.classical_maker(baselines.OracleController, cable_damping=ORACLE_CABLE_DAMPING)))  # fmt: skip
    return entries


#: the nominal-plant step cases whose traces the figures overlay
TRACED = ("step +1.03 N", "step +0.286 N")


def _rollouts(cases: list[Case], entry: Entry, metrics: Callable = suites.case_metrics) -> tuple[list[dict[str, Any]], dict]:
    """One controller on every case (``agents.scoring.case_rows``): its raw rows and the step traces the figures overlay,
    keyed ``(index of the case, case name, controller)`` (the cases of several suites share names)."""
    keep = lambda c: c.plant == "nominal" and c.name in TRACED  # noqa: E731
    key = lambda i, c: (i, c.name, entry.name)  # noqa: E731
    if "agent" in entry.kind:
        _worker_start()  # torch on one thread here too (a parallel run's main process never imports it)
    return scoring.case_rows(cases, entry.name, entry.kind, entry.make, keep, metrics, trace_key=key)


@dataclass(frozen=True)
class SuiteSpec:
    """What a worker process rebuilds the cases and controllers from (closures do not cross processes)."""

    suite: str = "test"
    include_agents: bool = True
    names: tuple[str, ...] | None = None
    directory: Path | None = None
    seed: int | None = None
    shipped: bool = True
    rigs: int | None = None
    nominal: PlantParams | None = None  # a rig of one's own (gc_env.identify); None: the paper's

    def build(self) -> tuple[list[Case], list[Entry]]:
        names = None if self.names is None else list(self.names)
        cases = suites.build_suite(self.suite, self.seed, self.rigs, nominal=self.nominal)
        return cases, controllers(self.include_agents, names, self.directory, self.shipped)


@dataclass(frozen=True)
class SuitesSpec:
    """Several suites rolled out as one (the main job's validation and test suites): each controller runs on all
    their cases at once, in one batch per episode length instead of one per suite and length (half the batch steps;
    every rig is the same alone or in a batch, so the rows are each suite's own, bit for bit).  Their controllers
    must be the same (specs that differ in the suite, its seed, its rigs)."""

    specs: tuple[SuiteSpec, ...]

    def build(self) -> tuple[list[Case], list[Entry]]:
        built = [spec.build() for spec in self.specs]
        return [c for cases, _ in built for c in cases], built[0][1]


_WORKER: dict[str, Any] = {}


def _worker_start() -> None:
    import torch

    # one core per worker, and the same numbers in every process that runs an agent: small MLPs are fastest on one
    torch.set_num_threads(1)


def _worker_run(spec: Any, metrics: Callable, index: int) -> tuple[int, list[dict[str, Any]], dict]:
    """Controller ``index`` of ``spec`` on its cases, in a worker: the cases and controllers built once per spec and
    worker (the main job's :class:`SuitesSpec` holds both suites: its workers start once and roll both out at once)."""
    if spec not in _WORKER:
        _WORKER[spec] = spec.build()
        gc.freeze()  # the imports, cases and controllers: long-lived, kept out of every later garbage collection
    cases, entries = _WORKER[spec]
    rows, traces = _rollouts(cases, entries[index], metrics)
    return index, rows, traces


def worker_pool(jobs: int) -> Any:
    """The spawned worker processes :func:`evaluate` spreads controllers over (no fork of a process holding torch
    and numba threads)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn"), initializer=_worker_start)


def evaluate(
    cases: list[Case],
    entries: list[Entry],
    progress: bool = True,
    jobs: int = 1,
    spec: Any = None,
    metrics: Callable = suites.case_metrics,
    pool: Any = None,
) -> tuple[list[dict[str, Any]], dict]:
    """Roll out every controller on every case; returns one scored row per (case, controller), case by case
    (``gc_env.protocol.suites.score_rows``), and the step traces.  ``jobs > 1`` spreads the controllers over that many
    worker processes, which rebuild ``cases`` and ``entries`` from ``spec`` (anything with ``build() -> (cases,
    entries)``, e.g. a :class:`SuiteSpec`; ``metrics``, a module-level function, makes each row's numbers; the
    rollouts are seeded by their case, so the numbers do not depend on ``jobs``).  ``pool``: a :func:`worker_pool`
    to use (else one is started and stopped here).  The workers are spawned: a script that calls this with
    ``jobs > 1`` needs ``if __name__ == "__main__":``."""
    return evaluate_suites([cases], entries, progress, jobs, spec, metrics, pool)[0]


def evaluate_suites(
    groups: list[list[Case]],
    entries: list[Entry],
    progress: bool = True,
    jobs: int = 1,
    spec: Any = None,
    metrics: Callable = suites.case_metrics,
    pool: Any = None,
) -> list[tuple[list[dict[str, Any]], dict]]:
    """:func:`evaluate` of several suites' cases (``groups``) at once: every controller on all of them in one batch
    per episode length (``spec``, for ``jobs > 1``: a :class:`SuitesSpec` of theirs, whose cases are the groups'
    in order); the scored rows and traces of each group, each scored on its own."""
    from tqdm.auto import tqdm

    cases = [c for group in groups for c in group]
    per_entry: list[tuple[list[dict[str, Any]], dict]] = [([], {})] * len(entries)
    bar = tqdm(total=len(cases) * len(entries), desc="compare", disable=not progress, unit="episode")
    if (jobs > 1 or pool is not None) and len(entries) > 1:
        from concurrent.futures import as_completed

        if spec is None:
            raise ValueError("evaluate(jobs > 1) needs the SuiteSpec the workers rebuild cases and entries from")
        own = pool is None
        pool = worker_pool(min(jobs, len(entries))) if own else pool
        try:
            # the slowest controllers (agents) first, so that no worker is left with one at the end
            order = sorted(range(len(entries)), key=lambda i: "agent" not in entries[i].kind)
            futures = [pool.submit(_worker_run, spec, metrics, i) for i in order]
            for future in as_completed(futures):
                i, rows, traces = future.result()
                if len(rows) != len(cases):
                    raise ValueError(f"a worker rebuilt {len(rows)} cases from spec, not these {len(cases)}")
                per_entry[i] = (rows, traces)
                bar.update(len(cases))
        finally:
            if own:
                pool.shutdown()
    else:
        for i, entry in enumerate(entries):
            per_entry[i] = _rollouts(cases, entry, metrics)
            bar.update(len(cases))
    bar.close()
    out = []
    start = 0
    for group in groups:
        end = start + len(group)
        rows = [per_entry[e][0][c] for c in range(start, end) for e in range(len(entries))]  # case by case
        traces = {(name, ctrl): v for _, t in per_entry for (i, name, ctrl), v in t.items() if start <= i < end}
        out.append((suites.score_rows(rows, labels.PASSIVE), traces))
        start = end
    return out


#: (column, label, rows it is taken over, scale, digits, unit)
COLUMNS = (
    ("acc_reduction", "RMS acc. error reduction vs passive", "acc", 100, 1, "%"),
    ("acc_scored", "RMS acc. error (m/s^2)", "acc", 1, 3, ""),
    ("vel_scored", "peak vel. error (m/s)", "acc", 1, 3, ""),
    ("pos_scored", "peak pos. error (m)", "acc", 1, 3, ""),
    ("friction_scored", "apparent static friction (N)", "ramp", 1, 3, ""),
    ("friction_reduction", "static friction reduction", "ramp", 100, 1, "%"),
)
_ROWS = {
    "acc": lambda r: r["group"] in ACC_GROUPS,
    "ramp": lambda r: r["group"] == "ramp",
    "rest": lambda r: r["group"] == "rest",
}


def summarise(rows: list[dict[str, Any]], subset: Callable[[dict], bool] = lambda r: True) -> dict[str, dict[str, Any]]:
    """controller -> column -> :class:`gc_env.protocol.stats.Stat` over the rows in ``subset`` (each column over its own
    groups: acceleration metrics over the acceleration cases, friction over the ramps; intervals resample rigs),
    plus ``jolts`` (ramps and rests on which the controller moved the payload itself, of how many), ``jolt_rigs``
    (the rigs it did that on), ``failures`` and the rests' stillness."""
    out: dict[str, dict[str, Any]] = {}
    names = list(dict.fromkeys(r["controller"] for r in rows))
    for name in names:
        mine = [r for r in rows if r["controller"] == name and subset(r)]
        cols: dict[str, Any] = {}
        for key, _, which, *_ in COLUMNS:
            cols[key] = suites.rig_mean(mine, key, _ROWS[which])
        tests = [r for r in mine if r["group"] in suites.JOLT_GROUPS]
        cols["jolts"] = (sum(int(r["jolt"]) for r in tests), len(tests))
        cols["jolt_rigs"] = sorted({r["plant"] for r in tests if r["jolt"]})
        cols["rigs"] = len({r["plant"] for r in mine})
        cols["failures"] = sum(1 for r in mine if r["note"] and not r["jolt"])
        rest = [r for r in mine if r["group"] == "rest"]
        cols["rest_max_speed"] = max((r["max_speed"] for r in rest), default=math.nan)
        cols["rest_drift"] = max((r["drift"] for r in rest), default=math.nan)
        cols["n_rest"] = len(rest)
        out[name] = cols
    return out


def markdown_table(summary: dict[str, dict[str, Any]]) -> str:
    head = "| controller | " + " | ".join(label for _, label, *_ in COLUMNS) + " | jolts | failures |"
    lines = [head, "|---|" + "---|" * (len(COLUMNS) + 2)]
    for name, cols in summary.items():
        cells = [cols[key].format(scale, digits, unit) for key, _, _, scale, digits, unit in COLUMNS]
        j, n = cols["jolts"]
        cells += [f"{j} of {n}" + (" **(moves the payload)**" if j else ""), str(cols["failures"])]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def stillness_table(summary: dict[str, dict[str, Any]]) -> str:
    """Max payload speed and drift at rest (no force) per controller; a controller that moves a resting payload
    (faster than ``MOVE_THRESHOLD``) is flagged."""
    lines = ["| controller | rest cases | max payload speed (mm/s) | max drift (mm) | at rest |", "|---|---|---|---|---|"]
    for name, cols in summary.items():
        speed, drift, n = cols["rest_max_speed"], cols["rest_drift"], cols["n_rest"]
        if n == 0:
            continue
        flag = "**moves the resting payload**" if speed > ev.MOVE_THRESHOLD else "still"
        lines.append(f"| {name} | {n} | {1e3 * speed:.2f} | {1e3 * drift:.2f} | {flag} |")
    return "\n".join(lines)


def failures_table(rows: list[dict[str, Any]]) -> str:
    """Every case a controller jolted, could not be scored on, or ended early: what happened and how it counts."""
    lines = ["| controller | case | plant | what happened | counted as |", "|---|---|---|---|---|"]
    for r in rows:
        if not r["note"]:
            continue
        if r["group"] == "offset":
            counted = "offset target missed"
        elif r["group"] == "ramp":
            counted = f"friction {r['friction_scored']:.3f} N (no reduction)"
        elif r["group"] in ACC_GROUPS:
            counted = f"acc. error reduction {100 * r['acc_reduction']:.1f}% (no better than passive)"
        else:
            counted = "a jolt"
        what = r["note"] + (f" ({1e3 * r['jolt_speed']:.1f} mm/s)" if r["jolt"] else "")
        lines.append(f"| {r['controller']} | {r['case']} | {r['plant']} | {what} | {counted} |")
    return "\n".join(lines) if len(lines) > 2 else "none"


def offsets_table(rows: list[dict[str, Any]]) -> str:
    """The offset group (``gc_env.protocol.offsets``): per controller, the cases back at rest within the target time and
    drifting less than the target after, the median and worst time to rest ("never": not back at rest by the end),
    and the largest drift once back at rest, with the number of cases it is over (none for a controller that
    never comes to rest: not a drift of 0)."""
    from gc_env.protocol import offsets

    lines = [f"| controller | target met (at rest within {offsets.SETTLE_TARGET:g} s, then drift < "
             f"{1e3 * offsets.DRIFT_TARGET:g} mm) | median time to rest (s) | worst time to rest (s) | largest drift (mm) |",
             "|---|---|---|---|---|"]  # fmt: skip
    for name in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == name and r["group"] == "offset"]
        if not mine:
            continue
        t = np.array([r["settle_time"] for r in mine], dtype=float)
        drift = [r["rest_drift"] for r in mine if not math.isnan(r["rest_drift"])]
        met = sum(int(r["met"]) for r in mine)
        worst = "never" if np.isinf(t).any() else f"{np.nanmax(t):.2f}"
        median = float(np.nanmedian(t))
        # the drift is measured only once at rest: over the cases that came to rest, and said how many
        largest = (f"{1e3 * max(drift):.1f} (over the {len(drift)} of {len(mine)} cases back at rest)" if drift
                   else "none: never back at rest")  # fmt: skip
        lines.append(f"| {name} | {met} of {len(mine)} on {len({r['plant'] for r in mine})} rigs | "
                     f"{'never' if math.isinf(median) else f'{median:.2f}'} | {worst} | {largest} |")  # fmt: skip
    return "\n".join(lines) if len(lines) > 2 else "no offset cases in this suite"


def protocol_table(rows: list[dict[str, Any]]) -> str:
    """The friction figures of the former protocol (first sample faster than 1 mm/s, jolts left out of the mean)
    beside this one's (sustained motion, jolts counted as no reduction), from the same rollouts."""
    lines = ["| controller | former: mean friction over the ramps it could score | now: mean over all ramps | jolts | "
             "former: reduction | now: reduction |", "|---|---|---|---|---|---|"]  # fmt: skip
    for name in dict.fromkeys(r["controller"] for r in rows):
        ramps = [r for r in rows if r["controller"] == name and r["group"] == "ramp"]
        old = [(r["first_motion_force"], r["breakaway_force"]) for r in ramps if not math.isnan(r["first_motion_force"])]
        old_f = f"{np.mean([f for f, _ in old]):.4f} N (n={len(old)} of {len(ramps)})" if old else f"n/a (n=0 of {len(ramps)})"
        old_r = f"{100 * np.mean([1 - f / b for f, b in old]):.1f}%" if old else "n/a"
        new = suites.rig_mean(ramps, "friction_scored")
        red = suites.rig_mean(ramps, "friction_reduction")
        jolts = sum(int(r["jolt"]) for r in ramps)
        lines.append(f"| {name} | {old_f} | {new.format(1, 4, ' N')} | {jolts} | {old_r} | {red.format(100, 1, '%')} |")
    return "\n".join(lines)


PAIRED_REFERENCE = labels.PAPER


def paired_differences(rows: list[dict[str, Any]], reference: str = PAIRED_REFERENCE) -> dict[str, dict[str, Stat]]:
    """controller -> {"acc": relative change of the RMS acceleration error against ``reference`` on the same case,
    "friction": change of the apparent static friction (N)}: ``gc_env.protocol.suites.paired_differences`` on scored rows."""
    return suites.paired_differences(rows, reference)


def paired_table(rows: list[dict[str, Any]], reference: str = PAIRED_REFERENCE) -> str:
    """Markdown: each controller against ``reference``, case by case, with rig-level intervals; "better than the
    paper" by :func:`gc_env.protocol.verdicts.verdict` (the rule of :func:`gc_env.protocol.suites.better_than`,
    counting the jolts the paper's controller does not make on the same rig), a "no" with the criteria that failed
    and their figures; the table keeps the absolute jolt counts."""
    paired = paired_differences(rows, reference)
    summary = summarise(rows)
    lines = [
        f"| controller | RMS acc. error vs {reference} | apparent static friction vs {reference} (N) | peak position error "
        f"vs {reference} | jolts (rigs) | better than the paper |",
        "|---|---|---|---|---|---|",
    ]
    for name, d in paired.items():
        acc, fric, pos = d["acc"], d["friction"], d["position"]
        j, n = summary[name]["jolts"]
        lines.append(f"| {name} | {acc.format(100, 1, '%', True)} | {fric.format(1, 4, '', True)} | "
                     f"{pos.format(100, 1, '%', True)} | {j} of {n} ({len(summary[name]['jolt_rigs'])}) | "
                     f"{suites.judge(rows, d, name, reference).text()} |")  # fmt: skip
    return "\n".join(lines)


#: the columns of results.csv that hold numbers
NUMERIC = {
    "rms_acc_error", "peak_vel_error", "peak_pos_error", "rms_torque", "static_friction", "jolt", "jolt_speed",
    "max_speed", "drift", "terminated", "breakaway_force", "first_motion_force", "acc_scored", "friction_scored",
    "acc_reduction", "friction_reduction", "vel_scored", "pos_scored", "settle_time", "rest_drift", "met",
}  # fmt: skip


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The scored rows a comparison wrote (``results.csv``), numbers as numbers."""
    if not path.is_file():
        raise FileNotFoundError(
            f"no {path}: run python -m experiments.compare{'' if 'test' in str(path) else ' --suite validation'} first"
        )
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k in NUMERIC & r.keys():
            r[k] = float(r[k]) if r[k] not in ("", "nan") else math.nan
        r["jolt"] = int(r.get("jolt", 0) or 0)
        r["terminated"] = int(r.get("terminated", 0) or 0)
    return rows


def story(
    summary: dict[str, dict[str, Any]], entries: list[Entry], ranking: dict[str, dict[str, Any]] | None = None
) -> list[str]:
    """The few controllers a figure shows: passive, the paper's, the best other classical one, the best agent of
    each algorithm (by mean acceleration error reduction on ``ranking``, the validation suite's summary, where it has
    the controller; else on ``summary``), and the oracles (the rest is in the CSV)."""
    kinds = {e.name: e.kind for e in entries}
    return story_names(summary, kinds, {e.name: str(e.meta.get("algo", "agent")) for e in entries}, ranking)


def story_names(
    summary: dict[str, dict[str, Any]],
    kinds: dict[str, str],
    algos: dict[str, str],
    ranking: dict[str, dict[str, Any]] | None = None,
) -> list[str]:
    """:func:`story` from each controller's kind and algorithm (``kinds`` in table order)."""

    def score(name: str) -> float:
        return (ranking if ranking is not None and name in ranking else summary)[name]["acc_reduction"].mean

    best: dict[str, tuple[float, str]] = {}
    for name, kind in kinds.items():
        if "agent" in kind:
            algo = algos.get(name, "agent")
            m = score(name)
            if algo not in best or m > best[algo][0]:
                best[algo] = (m, name)
    classical = [n for n, k in kinds.items() if k == "classical" and n not in (labels.PASSIVE, labels.PAPER)]
    top = max(classical, key=score, default=None)
    names = [labels.PASSIVE, labels.PAPER] + ([top] if top else []) + [n for _, n in sorted(best.values(), reverse=True)]
    return names + [n for n, k in kinds.items() if k.startswith("oracle")]


def figure_lines(names: list[str], keep: tuple[str, ...] = ()) -> list[str]:
    """At most :data:`experiments.figures.MAX_LINES` of ``names`` for a panel of lines: passive, the paper's
    controller, the recommended agent, ``keep`` and the first oracle always, then the others in their order."""
    from experiments import figures

    must = [labels.PASSIVE, labels.PAPER, RECOMMENDED, *keep, labels.ORACLE]
    chosen = [n for n in must if n in names]
    chosen += [n for n in names if n not in chosen][: max(0, figures.MAX_LINES - len(chosen))]
    return [n for n in names if n in chosen]


def plot_traces(traces: dict, out: Path, show: list[str] | None = None) -> list[Path]:
    """The step responses of the nominal plant, one figure per step: ``show`` (default: all; at most
    :data:`experiments.figures.MAX_LINES`, :func:`figure_lines`), each in its own colour and line style, the
    oracles grey and dotted, the legend beside the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from experiments import figures

    paths = []
    names = show if show is not None else list(dict.fromkeys(n for _, n in traces))
    names = figure_lines(names)
    style = figures.line_styles(names)
    for case in sorted({c for c, _ in traces}):
        fig, axes = plt.subplots(3, 1, figsize=(11, 7), sharex=True)
        for name in names:
            traj = traces.get((case, name))
            if traj is None:
                continue
            t = traj.time - STEP_START
            for ax, y in zip(axes, (traj.acc_error, traj.vel_error, traj.pos_error), strict=True):
                st = style[name]
                ax.plot(t, y, lw=st["lw"] * 0.8, label=name, color=st["color"], ls=st["ls"])
        for ax, label in zip(axes, ("acceleration error (m/s$^2$)", "velocity error (m/s)", "position error (m)"), strict=True):
            ax.set_ylabel(label)
            ax.axhline(0, color="0.8", lw=0.5)
            ax.grid(alpha=0.3)
        axes[0].set_title(f"{case} on the nominal plant: error against the ideal weightless body")
        axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        axes[-1].set_xlabel("time after the step (s)")
        fig.tight_layout()
        path = out / f"step_{case.split()[1].replace('+', 'p').replace('-', 'm')}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_bars(summary: dict[str, dict[str, Any]], out: Path) -> Path:
    """Horizontal bars of the two reductions with their intervals and ``n``; a value that could not be measured is
    written "n/a", not drawn as an empty bar."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from experiments import figures

    names = list(summary)
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.35 * len(names) + 2.0), sharey=True)
    notes = []
    for ax, key, title in zip(
        axes,
        ("acc_reduction", "friction_reduction"),
        ("RMS acceleration error reduction vs passive (%)", "apparent static friction reduction (%)"),
        strict=True,
    ):
        lo_lim, hi_lim, outside = figures.clipped_limits(
            {n: [100 * summary[n][key].mean, 100 * summary[n][key].lo, 100 * summary[n][key].hi] for n in names}
        )
        lo_lim, hi_lim = min(lo_lim, 0.0), max(hi_lim, 0.0)
        for i, name in enumerate(names):
            st: Stat = summary[name][key]
            color = "0.3" if name == labels.PASSIVE else "0.65" if name.startswith("oracle") else "tab:blue"
            if st.n == 0 or math.isnan(st.mean):
                ax.text(0, i, " n/a", va="center", fontsize=8)
                continue
            m = 100 * st.mean
            if name in outside:  # a broken controller: clipped at the edge, its value said
                edge = lo_lim if m < lo_lim else hi_lim
                ax.barh(i, edge, color="#D55E00", alpha=0.5)
                ax.text(edge, i, f" {m:.0f}% (off scale)", va="center", ha="left", fontsize=7, color="0.2")
                notes.append(f"{name}: {m:.0f}%")
                continue
            err = None if not st.has_interval else [[m - 100 * st.lo], [100 * st.hi - m]]
            ax.barh(i, m, xerr=err, capsize=3, color=color, hatch="//" if name.startswith("oracle") else None)
        ax.set_xlim(lo_lim, hi_lim)
        ax.set_yticks(range(len(names)), names, fontsize=8)
        ax.invert_yaxis()
        ax.set_title(title, fontsize=10)
        ax.axvline(0, color="k", lw=0.6)
        ax.grid(axis="x", alpha=0.3)
    rigs = {summary[n]["rigs"] for n in names}
    caption = f"mean and 95% interval over rigs ({'/'.join(map(str, sorted(rigs)))} rigs)"
    if notes:
        caption += "; off scale, clipped: " + ", ".join(dict.fromkeys(notes))
    fig.text(0.5, 0.005, caption, ha="center", va="bottom", fontsize=7, color="0.3")
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    path = out / "bars.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


SUITE_NOTE = {
    "test": "the **test** suite: report on it; nothing is chosen on it",
    "validation": "the **validation** suite: every choice (configurations, seeds, checkpoints, thresholds) is made on it",
    "quick": "the **quick** smoke suite: a handful of cases, for a smoke run only",
}


def _story_ranking(suite: str, out: Path) -> tuple[dict[str, dict[str, Any]] | None, str]:
    """What the figures' "best" is chosen on: the validation suite's results beside ``out`` when this run is not
    on validation (and they exist), else this run's own; and the phrase that says so."""
    val = out.parent / "validation" / "results.csv"
    if suite != "validation" and val.is_file():
        return summarise(read_rows(val)), f"best on the validation suite ({val})"
    if suite == "validation":
        return None, "best on this suite (validation)"
    return None, f"best on this {suite} suite (no {val} to choose on: run --suite validation first)"


#: the recommended agent (the robust study's pick; its command in its metadata): always a row of the terminal's table
RECOMMENDED = "sac_recommended"


def main_job_names() -> list[str]:
    """The controllers of the main job (every classical one, every shipped agent, the oracles), by name, without
    loading an agent: what a run's folder holds unless it is told otherwise (:func:`output_folders`)."""
    from agents.pretrained import PRETRAINED_DIR, available

    entries = controllers(include_agents=False)  # the one list of the classical controllers and the oracles
    classical = [e.name for e in entries if e.kind == "classical"]
    return classical + list(available(PRETRAINED_DIR)) + [e.name for e in entries if e.kind != "classical"]


def selection_tag(
    names: list[str], agents_dir: Path | None = None, suite_seed: int | None = None, rigs: int | None = None
) -> str | None:
    """The folder name of a run that is not the main job (another set of controllers, a fresh draw of the suite,
    another number of rigs), so that it never lands on the main job's results; None for the main job itself."""
    parts = []
    if list(names) != main_job_names():
        parts.append(agents_dir.name if agents_dir is not None else "selection")
    if suite_seed is not None:
        parts.append(f"seed{suite_seed}")
    if rigs is not None and rigs != suites.RIGS:
        parts.append(f"rigs{rigs}")
    return "_".join(parts) or None


def output_folders(
    plan: list[str], names: list[str], out: Path | None, root: Path, tag: str | None, force: bool
) -> dict[str, Path]:
    """suite -> the folder its results go to: ``out`` (``<out>/<suite>`` for several suites), else
    ``<root>/<suite>``, or ``<root>/<tag>/<suite>`` for a run that is not the main job (:func:`selection_tag`).  A
    folder that already holds results of another set of controllers is refused unless ``force`` (the quick suite's
    smoke folder excepted): results are never overwritten silently."""
    if out is None:
        base = root if tag is None else root / tag
        outs = {s: base / s for s in plan}
    elif len(plan) == 1:
        outs = {plan[0]: out}
    else:
        outs = {s: out / s for s in plan}
    for suite, folder in outs.items():
        previous = folder / "results.csv"
        if suite == "quick" or force or not previous.is_file():
            continue
        with open(previous, newline="") as fh:
            held = list(dict.fromkeys(r["controller"] for r in csv.DictReader(fh)))
        if held != list(names):
            gone, new = sorted(set(held) - set(names)), sorted(set(names) - set(held))
            raise ValueError(
                f"{folder} holds the results of other controllers ({len(held)}; not in this run: {', '.join(gone) or '-'}; "
                f"new: {', '.join(new) or '-'}): pass --out FOLDER for this run, or --force to replace them"
            )
    return outs


@dataclass
class SuiteResult:
    """One suite of a comparison: where it was written, every scored row (a case and a controller each), the
    summary (:func:`summarise`), the paired changes against the paper's controller, the controllers the terminal
    shows (:func:`headline_names`) and the takeaway it printed."""

    suite: str
    out: Path
    rows: list[dict[str, Any]]
    summary: dict[str, dict[str, Any]]
    paired: dict[str, dict[str, Stat]]
    shown: list[str]
    text: str = ""

    def verdict(self, name: str) -> Any:
        """:func:`gc_env.protocol.verdicts.verdict` of controller ``name`` (better than the paper, and why not)."""
        return suites.judge(self.rows, self.paired[name], name, PAIRED_REFERENCE)


def run(
    plan: list[str] | tuple[str, ...] = ("validation", "test"),
    *,
    agents: list[str] | None = None,
    agents_dir: Path | None = None,
    shipped: bool = True,
    include_agents: bool = True,
    rigs: int | None = None,
    suite_seed: int | None = None,
    params: Path | None = None,
    out: Path | str | None = None,
    jobs: int = 1,
    plots: bool = True,
    progress: bool = True,
    force: bool = False,
) -> dict[str, SuiteResult]:
    """The comparison from Python: every controller on the suites of ``plan`` (``"validation"``, ``"test"``,
    ``"quick"``), in that order, each suite's ``summary.md``, ``results.csv`` and figures written to its folder
    (:func:`output_folders`), and suite -> :class:`SuiteResult` returned::

        from experiments import compare
        res = compare.run(["quick"])
        res["quick"].summary["sac_recommended"]["acc_reduction"], res["quick"].verdict("sac_recommended").text()

    ``agents``: only these agents (default: all those found; on the quick suite the recommended one and those of
    ``agents_dir``); ``agents_dir``: a folder of agents in the shipped format, compared as well (``shipped=False``:
    only those); ``include_agents=False``: classical controllers and oracles only; ``params``: a rig of one's own
    (``PlantParams.to_json``); ``jobs > 1`` spreads the controllers over worker processes (call it under
    ``if __name__ == "__main__":`` then)."""
    import torch

    plan = list(plan)
    out = None if out is None else Path(out)  # a str from a notebook is a folder too
    quick = plan == ["quick"]
    nominal = None if params is None else PlantParams.coerce(str(params), "params")
    if quick and agents is None and include_agents:
        from agents.pretrained import PRETRAINED_DIR, available

        # a smoke run: the recommended agent and the user's, not every shipped one (run without --quick for all)
        agents = ([RECOMMENDED] if shipped and RECOMMENDED in available(PRETRAINED_DIR) else []) + (
            list(available(agents_dir)) if agents_dir is not None else []
        )
    torch.set_num_threads(1)  # small MLPs: one thread is fastest, and the workers of --jobs use one each
    names = None if agents is None else tuple(agents)
    specs = {s: SuiteSpec(s, include_agents, names, agents_dir, suite_seed, shipped, rigs, nominal) for s in plan}
    say = (lambda m: print(m, file=sys.stderr, flush=True)) if progress else (lambda m: None)
    if names is not None and include_agents:  # a wrong name fails here, before the first line of progress
        from agents.pretrained import PRETRAINED_DIR, available

        known = set(available(PRETRAINED_DIR) if shipped else ()) | set(available(agents_dir) if agents_dir else ())
        unknown = sorted(set(names) - known)
        if unknown:
            raise ValueError(f"no agent(s) {unknown} among the agents compared; available: {sorted(known)}")
    say(f"compare: building the {', '.join(plan)} suite{'s' if len(plan) > 1 else ''} and loading the controllers ...")
    built = {s: spec.build() for s, spec in specs.items()}  # raises on unknown agents before anything is written
    entry_names = [e.name for e in built[plan[0]][1]]
    root = Path("results/compare") if params is None else Path("results/compare") / Path(params).stem
    tag = None if quick else selection_tag(entry_names, agents_dir, suite_seed, rigs)
    outs = output_folders(plan, entry_names, out, root, tag, force)
    chosen_on: dict[str, dict[str, Any]] | None = None
    results: dict[str, SuiteResult] = {}
    for suite in plan:
        outs[suite].mkdir(parents=True, exist_ok=True)
    cases_of = {s: built[s][0] for s in plan}
    say(f"compare: {', '.join(f'{s} {len(c)} cases' for s, c in cases_of.items())} x {len(built[plan[0]][1])} "
        f"controllers{f', on {jobs} worker processes' if jobs > 1 else ''} ...")  # fmt: skip
    start = time.perf_counter()
    # every suite's cases at once: one batch per controller and episode length (each suite's rows are its own)
    evaluated = evaluate_suites(list(cases_of.values()), built[plan[0]][1], progress=progress, jobs=jobs,
                                spec=SuitesSpec(tuple(specs[s] for s in plan)))  # fmt: skip
    elapsed = time.perf_counter() - start
    for suite, (rows, traces) in zip(plan, evaluated, strict=True):
        cases, entries = built[suite]
        folder = outs[suite]
        start = time.perf_counter()
        overall = summarise(rows)
        if suite == "validation":
            chosen_on = overall
        ranking, chosen = (chosen_on, "best on the validation suite, run first in this command") \
            if chosen_on is not None and suite != "validation" else _story_ranking(suite, folder)  # fmt: skip
        text = suite_report(suite, suite_seed, cases, entries, rows, traces, folder, ranking, chosen, plots,
                            None if params is None else str(params))  # fmt: skip
        text.append(f"wall time {elapsed + time.perf_counter() - start:.1f} s (the rollouts of all {len(plan)} suite(s) "
                    f"together: {elapsed:.1f} s)")  # fmt: skip
        (folder / "summary.md").write_text("\n".join(text) + "\n")
        write_csv(rows, folder / "results.csv")
        extra = list(agents or ()) + (list(_available(agents_dir)) if agents_dir is not None else [])
        shown = headline_names(overall, entries, ranking, rows, extra)
        res = SuiteResult(suite, folder, rows, overall, paired_differences(rows), shown)
        res.text = takeaway(res, tag is not None and out is None)
        results[suite] = res
    return results


def _available(directory: Path) -> tuple[str, ...]:
    from agents.pretrained import available

    return available(directory)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m experiments.compare",
        description="Compare every controller (classical, shipped agents, oracles) on the evaluation suites: choose on "
        "validation, report on test (both by default; --suite runs one alone).",
    )
    parser.add_argument("--suite", choices=("validation", "test"), default=None,
                        help="run this suite alone (default: validation, then test, choosing on validation)")  # fmt: skip
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run in seconds: the quick suite, the classical controllers, the recommended agent "
                        "and the oracles (and --agents / --agents-dir's), in this process; its own output folder")  # fmt: skip
    parser.add_argument(
        "--out", type=Path, default=None,
        help="output folder (default results/compare/<suite> for the main job; a run of other controllers, another "
        "--suite-seed or --rigs: results/compare/<--agents-dir's name, or 'selection'>/<suite>; with both suites: "
        "<out>/<suite>)",
    )  # fmt: skip
    parser.add_argument("--force", action="store_true",
                        help="replace the results of another set of controllers in the output folder")  # fmt: skip
    parser.add_argument("--rigs", type=int, default=None,
                        help=f"held-out rigs per suite (default {suites.RIGS}; quick {suites.QUICK_RIGS})")  # fmt: skip
    parser.add_argument(
        "--params", type=existing_file, default=None, metavar="RIG.json",
        help="a rig of your own (PlantParams.to_json, e.g. from python -m gc_env.identify fit): the suites are built "
        "around it and every controller is designed on it (default: the paper's rig; output under results/compare/<rig>/)",
    )  # fmt: skip
    parser.add_argument("--no-agents", action="store_true", help="classical controllers and the oracles only")
    parser.add_argument("--agents", nargs="+", metavar="NAME", help="only these agents (default: all of them)")
    parser.add_argument(
        "--agents-dir",
        type=existing_agents_dir,
        default=None,
        help="a folder of agents in the shipped format, compared IN ADDITION to the shipped ones (see --no-shipped)",
    )
    parser.add_argument(
        "--no-shipped", action="store_true", help="with --agents-dir: only that folder's agents, not the shipped ones"
    )
    parser.add_argument("--jobs", type=int, default=None,
                        help=f"worker processes (default: one per core, {usable_cores()}; --quick: 1, in this "
                        "process)")  # fmt: skip
    parser.add_argument("--suite-seed", type=int, default=None,
                        help="first seed of the suite's plants and motions (default: the suite's own, "
                             "gc_env.protocol.suites.SUITE_SEEDS; "
                             "another value >= 100000: a fresh suite of the same design; needs --suite)")  # fmt: skip
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    jobs = args.jobs if args.jobs is not None else (1 if args.quick else usable_cores())
    if jobs < 1:  # before anything is written
        parser.error(f"--jobs {jobs} must be at least 1")
    if args.rigs is not None and not 1 <= args.rigs <= suites.MAX_RIGS:
        parser.error(f"--rigs {args.rigs} must be in [1, {suites.MAX_RIGS}]")
    if args.no_agents and (args.agents or args.agents_dir):
        parser.error("--no-agents cannot be combined with --agents or --agents-dir")
    if args.no_shipped and args.agents_dir is None:
        parser.error("--no-shipped needs --agents-dir (else there is no agent to compare)")
    if args.suite_seed is not None and args.suite is None and not args.quick:
        parser.error("--suite-seed draws a fresh suite of one design: name it with --suite validation or --suite test")
    nominal = None if args.params is None else PlantParams.coerce(str(args.params), "--params")
    if nominal is not None and nominal.sample_rate != PlantParams().sample_rate:
        parser.error(f"--params: the suites' cases are laid out at {PlantParams().sample_rate:g} Hz; this rig samples at "
                     f"{nominal.sample_rate:g} Hz")  # fmt: skip
    plan = ["quick"] if args.quick else [args.suite] if args.suite is not None else ["validation", "test"]
    results = run(
        plan, agents=args.agents, agents_dir=args.agents_dir, shipped=not args.no_shipped,
        include_agents=not args.no_agents, rigs=args.rigs, suite_seed=args.suite_seed, params=args.params,
        out=args.out, jobs=jobs, plots=not args.no_plots, progress=not args.no_progress, force=args.force,
    )  # fmt: skip
    print("\n\n".join(r.text for r in results.values()))
    return 0


def suite_report(
    suite: str,
    suite_seed: int | None,
    cases: list[Case],
    entries: list[Entry],
    rows: list[dict[str, Any]],
    traces: dict,
    out: Path,
    ranking: dict[str, dict[str, Any]] | None,
    chosen: str,
    plots: bool,
    rig: str | None = None,
) -> list[str]:
    """The lines of one suite's ``summary.md`` (and its figures, written to ``out``)."""
    overall = summarise(rows)
    held_out = summarise(rows, lambda r: r["plant"].startswith("held-out"))
    nominal = summarise(rows, lambda r: r["plant"] == "nominal")
    first = suites.suite_seed(suite) if suite_seed is None else suite_seed
    groups = {g: sum(1 for c in cases if c.group == g) for g in dict.fromkeys(c.group for c in cases)}
    rigs = len({c.plant for c in cases})
    moving = [n for n, c in overall.items() if c["jolts"][0]]
    text = [
        f"# Controller comparison on the {suite} suite",
        "",
        f"{SUITE_NOTE[suite]} (first seed {first}). {len(cases)} cases on {rigs} rigs (the nominal one and {rigs - 1} "
        f"held-out rigs drawn from the training randomisation) x {len(entries)} controllers "
        f"({', '.join(f'{n} {g}' for g, n in groups.items())}). Each figure is the mean [95% cluster-bootstrap interval: "
        f"the resamples draw **rigs**, each with all its cases] (n = the cases it rests on, and on how many rigs; no "
        f"interval below {stats.MIN_INTERVAL_RIGS} rigs). Step metrics over 1 s after the step. "
        f"Apparent static friction from {suites.RAMP_RATE} N/s ramps after {suites.RAMP_START} s at rest: the force at which "
        f"the payload starts moving in the force's direction and keeps moving faster than {1e3 * ev.MOVE_THRESHOLD:g} mm/s "
        f"for {1e3 * ev.SUSTAIN_TIME:g} ms; reductions against the rig's own static friction. A **jolt** (the payload "
        "moves faster than that before any force acts, or against the force, or at rest) counts as no friction "
        "reduction on that ramp; a case ended early (cable slack, end stop) as no better than passive. No case is dropped.",
        "",
        *([f"**Your rig**: the suite is built around `{rig}` (its held-out rigs drawn from the training randomisation "
           "around it) and every controller is designed on it; the shipped agents were trained around the paper's rig "
           "(Table 2), and their base controllers here are designed on yours.", ""] if rig else []),
        "**Jolts (moved the payload before any force, against it, or at rest; see the stillness table for rests):** "
        + (", ".join(f"{n} ({overall[n]['jolts'][0]} on {len(overall[n]['jolt_rigs'])} rigs)" for n in moving) or "none"),
        "",
        "## All cases",
        "",
        markdown_table(overall),
        "",
        f"## Case by case against {PAIRED_REFERENCE}",
        "",
        "Mean [95% cluster-bootstrap interval over rigs] of each controller's change against the paper's controller on "
        "the same case (RMS acceleration error and peak position error relative, static friction in N; negative is "
        "better). **Better than the paper**: the acceleration and friction intervals below zero, the position "
        "interval not above zero, no jolt or rest motion on any rig where the paper's controller holds the payload "
        "still, on every other rig no more jolt cases than the paper's (the jolt column keeps the absolute counts), and "
        "no case ended early (slack cable, end stop) where the paper's controller runs to the end.",
        "",
        paired_table(rows),
        "",
        "## Stillness at rest (no force)",
        "",
        stillness_table(overall),
        "",
        "## Offsets the paper could not recover from",
        "",
        "The counterweight's trim off by up to 1.5x the rig's static friction either way (at rest, and after a balanced "
        "push pair), and a sudden change of 1 N in the supported weight at rest (`gc_env.protocol.offsets`): the time until the "
        "payload is at rest again, then how far it drifts.",
        "",
        offsets_table(rows),
        "",
        "## Held-out randomised rigs",
        "",
        markdown_table(held_out),
        "",
        "## Nominal rig (incl. lunar gravity and truss share)",
        "",
        markdown_table(nominal),
        "",
        "## What the protocol changed (static friction)",
        "",
        "The same rollouts scored by the former rule (the force at the first sample faster than 1 mm/s in either "
        "direction; a jolt before any force was left out of the mean) and by this one.",
        "",
        protocol_table(rows),
        "",
        "## Jolts and failures, case by case",
        "",
        failures_table(rows),
        "",
    ]
    if plots:
        figures = plot_traces(traces, out, story(overall, entries, ranking)) + [plot_bars(overall, out)]
        text += ["## Figures", "", f"The step figures show passive, the paper's controller, the best other classical "
                 f"controller, the best agent of each algorithm ({chosen}) and the oracles; every controller is in "
                 "the tables and results.csv.", ""]  # fmt: skip
        text += [f"![{p.stem}]({p.name})" for p in figures] + [""]
        text += [STUDY_CURVES, ""]
    return text


def headline_names(
    summary: dict[str, dict[str, Any]],
    entries: list[Entry],
    ranking: dict[str, dict[str, Any]] | None,
    rows: list[dict[str, Any]],
    extra: list[str] | tuple[str, ...] = (),
) -> list[str]:
    """The terminal's rows: the story's controllers (:func:`story`), the recommended agent, the agents the user
    named or brought (``extra``), and every controller better than the paper (a verdict never names a controller
    that is not shown), in table order, the oracles last."""
    paired = paired_differences(rows)
    better = [n for n, d in paired.items() if suites.judge(rows, d, n, PAIRED_REFERENCE).better]
    wanted = set(story(summary, entries, ranking)) | {RECOMMENDED, *extra, *better}
    names = [e.name for e in entries if e.name in wanted and e.name in summary]
    return [n for n in names if not n.startswith("oracle")] + [n for n in names if n.startswith("oracle")]


def takeaway(result: SuiteResult, own_folder: bool = False) -> str:
    """The few lines the terminal gets: per shown controller (:func:`headline_names`) the acceleration error's
    reduction against passive, its paired change against the paper's and the verdict with its reason; what was left
    out, and where the files went (the full tables are in summary.md)."""
    rows, overall, paired, names = result.rows, result.summary, result.paired, result.shown
    rigs = len({r["plant"] for r in rows})
    cases = len({(r["case"], r["plant"]) for r in rows})
    interval = "95% intervals resample rigs" if rigs >= stats.MIN_INTERVAL_RIGS else \
        f"fewer than {stats.MIN_INTERVAL_RIGS} rigs: means only, no intervals"  # fmt: skip
    lines = [f"{result.suite} suite: {cases} cases on {rigs} rigs ({interval})"]
    if result.suite == "quick":
        lines.append("  (a smoke run: the quick suite's short cases and fast ramps do not compare with the suites')")
    width = max(len(n) for n in [*names, "controller"])
    head = (f"  {'controller':<{width}}  {'acc. error cut vs passive':<25}  {'acc. error vs paper':<26}  jolts  "
            "better than the paper?")  # fmt: skip
    lines.append(head)
    for name in names:
        cols = overall[name]
        j, n = cols["jolts"]
        if name == labels.PASSIVE:
            cut = "(reference)"
        else:
            cut = verdicts.reduction(cols["acc_reduction"])
        if name in paired:
            vs = verdicts.signed(paired[name]["acc"])
            v = suites.judge(rows, paired[name], name, PAIRED_REFERENCE)
            said = "yes" if v.better else f"no: {v.reasons[0]}" + (f" (+{len(v.reasons) - 1} more)" if len(v.reasons) > 1 else "")
        else:
            vs, said = "(reference)", ""
        lines.append(f"  {name:<{width}}  {cut:<25}  {vs:<26}  {f'{j}/{n}':<5}  {said}".rstrip())
    better = [n for n, d in paired.items() if suites.judge(rows, d, n, PAIRED_REFERENCE).better]
    lines.append(f"  better than the paper (acc. and friction intervals below zero, position's not above, no jolt the "
                 f"paper's controller does not make on the same rig, no case ended early where the paper's runs to "
                 f"the end): "
                 f"{', '.join(better) or 'none'} of {len(paired)}")  # fmt: skip
    left = [n for n in overall if n not in names]
    if left:
        lines.append(f"  left out here: {len(left)} of {len(overall)} controllers ({', '.join(left)})")
    where = "its own folder (other controllers than the main job's)" if own_folder else "the folder"
    lines.append(f"  wrote {where}: {result.out}/ -- every controller: {result.out}/summary.md, every case: "
                 f"{result.out}/results.csv")  # fmt: skip
    if result.suite == "quick":
        lines.append("  the quick run compares only these; all of them: python -m experiments.compare (minutes)")
    return "\n".join(lines)


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
