"""The report of an agent study (``python -m agents.study report NAME --out DIR``): ``results.csv`` (one row per
trial), ``report.md`` and figures, aggregated over seeds with :mod:`gc_env.protocol.stats` (rliable's estimators).

The tasks are the cases of the spec's suite: each run (seed) has an RMS acceleration error reduction vs passive on
every acceleration case and an apparent static friction reduction on every ramp, and so does the paper's controller
(one deterministic run).  Each (entry, seed) counts once: its COMPLETE trial (a dead worker's FAIL trial and its
retry are one slot).  A slot with no COMPLETE trial counts as the worst outcome, never as a gap: no reduction on
any case (or the study's worst where that is worse).
"""

from __future__ import annotations

import copy
import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.study_spec import PRIMARY, StudySpec
from agents.study_storage import default_storage_url, display_url, open_study, spec_of, storage_errors
from gc_env.cli import write_csv
from gc_env.protocol.stats import (
    aggregate_iqm,
    aggregate_mean,
    aggregate_median,
    interval_estimates,
    performance_profile,
    probability_of_improvement_ci,
    stratified_bootstrap_ci,
)

__all__ = ["EntryScores", "entry_scores", "final_by_slot", "report", "trial_rows"]

#: the per-case scores (tasks): key, label
TASKS = (("acc_reduction", "RMS acc. error reduction vs passive"), ("friction_reduction", "static friction reduction"))


def _queued(trials: list[Any]) -> list[Any]:
    return [t for t in trials if t.user_attrs.get("slot") is not None]


def _complete(t: Any) -> bool:
    return t is not None and t.state.name == "COMPLETE"


def final_by_slot(trials: list[Any]) -> dict[str, Any]:
    """The trial that counts for each slot: the first COMPLETE one, else the latest attempt."""
    out: dict[str, Any] = {}
    for t in sorted(_queued(trials), key=lambda t: t.number):
        kept = out.get(t.user_attrs["slot"])
        if kept is None or not _complete(kept):
            out[t.user_attrs["slot"]] = t
    return out


def trial_rows(trials: list[Any]) -> list[dict[str, Any]]:
    """One row per queued trial: identity, state, timing, hyperparameters and every metric."""
    rows = []
    for t in sorted(_queued(trials), key=lambda t: t.number):
        duration = None
        if t.datetime_start is not None and t.datetime_complete is not None:
            duration = round((t.datetime_complete - t.datetime_start).total_seconds(), 1)
        row: dict[str, Any] = {
            "trial": t.number,
            "state": t.state.name,
            "slot": t.user_attrs["slot"],
            "entry": t.user_attrs.get("entry"),
            "seed": t.user_attrs.get("seed"),
            "retry_of": t.system_attrs.get("failed_trial", t.user_attrs.get("requeued_from")),
            "host": t.user_attrs.get("host"),
            "duration_s": duration,
            "train_wall_time_s": t.user_attrs.get("train_wall_time_s"),
            "eval_wall_time_s": t.user_attrs.get("eval_wall_time_s"),
            "agent": t.user_attrs.get("agent"),
            "hyperparams": json.dumps(t.user_attrs.get("hyperparams") or {}, sort_keys=True),
            "error": t.user_attrs.get("error"),
        }
        row.update(t.user_attrs.get("metrics") or {})
        rows.append(row)
    return rows


@dataclass
class EntryScores:
    """One entry's runs: per task key, a ``(runs, cases)`` matrix (failed runs filled with the worst outcome)."""

    name: str
    algo: str
    slots: list[str]
    complete: int
    tasks: dict[str, np.ndarray] = field(default_factory=dict)
    suite_means: list[float | None] = field(default_factory=list)
    metrics: list[dict[str, float]] = field(default_factory=list)
    train_s: list[float] = field(default_factory=list)
    curves: list[dict[str, list[float]]] = field(default_factory=list)
    #: per task key, the case names of the matrix's columns (``"<plant> | <case>"``)
    cases: dict[str, list[str]] = field(default_factory=dict)


def _failed_slots(trials: list[Any]) -> set[str]:
    return {t.user_attrs["slot"] for t in trials if t.state.name == "FAIL" and t.user_attrs.get("slot") is not None}


def failure_lines(trials: list[Any]) -> list[str]:
    """One line per failed trial: its number, slot and the one-line cause its worker stored (a trial whose worker
    died has none: Optuna failed it for its silence), and whether a retry is queued or the slot has completed."""
    failed = [t for t in trials if t.state.name == "FAIL" and t.user_attrs.get("slot") is not None]
    if not failed:
        return []
    done = {t.user_attrs["slot"] for t in trials if t.state.name == "COMPLETE" and t.user_attrs.get("slot")}
    live = {t.user_attrs["slot"] for t in trials if t.state.name in ("WAITING", "RUNNING") and t.user_attrs.get("slot")}
    lines = ["", f"failed trials ({len(failed)}), each with its cause:"]
    for t in sorted(failed, key=lambda t: t.number):
        slot = t.user_attrs["slot"]
        cause = t.user_attrs.get("error") or "its worker stopped sending heartbeats (killed, or its machine went away)"
        after = "completed since" if slot in done else "a retry is queued" if slot in live else "no retry left"
        lines.append(f"  trial {t.number} {slot}: {cause} ({after})")
    return lines


def _pending(trial: Any) -> bool:
    return trial.state.name in ("WAITING", "RUNNING")


def _case_names(trials: list[Any], attr: str, key: str) -> list[str]:
    names: set[str] = set()
    for t in trials:
        names |= {c for c, v in (t.user_attrs.get(attr) or {}).items() if key in v}
    return sorted(names)


def entry_scores(spec: StudySpec, final: dict[str, Any]) -> tuple[dict[str, EntryScores], dict[str, np.ndarray]]:
    """The grid entries' scores and the paper controller's ``(1, cases)`` row per task key."""
    done = [t for t in final.values() if _complete(t)]
    paper: dict[str, np.ndarray] = {}
    cases: dict[str, list[str]] = {}
    for key, _ in TASKS:
        cases[key] = _case_names(done, "cases", key)
        ref = next((t.user_attrs["paper_cases"] for t in done if t.user_attrs.get("paper_cases")), {})
        if cases[key] and all(key in ref.get(c, {}) for c in cases[key]):
            paper[key] = np.array([[ref[c][key] for c in cases[key]]])
    raw: dict[str, dict[str, list[list[float] | None]]] = {}
    out: dict[str, EntryScores] = {}
    for e in spec.entries:
        if e.search is not None:
            continue
        slots = [f"{e.name}/s{s}" for s in spec.seeds]
        # a trial not run yet (a study still under way) is left out, not scored: only an (entry, seed) that ran and
        # never completed counts as its worst outcome
        trials = [t for t in (final.get(s) for s in slots) if t is not None and not _pending(t)]
        if not trials:  # none of its seeds has run to an end yet (the Partial note counts them): nothing to aggregate
            continue
        es = EntryScores(e.name, e.algo or "recommended", slots, sum(_complete(t) for t in trials))
        raw[e.name] = {}
        for key, _ in TASKS:
            raw[e.name][key] = [
                [(t.user_attrs.get("cases") or {}).get(c, {}).get(key, np.nan) for c in cases[key]] if _complete(t) else None
                for t in trials
            ]
        for t in trials:
            metrics = (t.user_attrs.get("metrics") or {}) if _complete(t) else {}
            es.metrics.append(metrics)
            es.suite_means.append(metrics.get(PRIMARY))
            if _complete(t):
                es.train_s.append(float(t.user_attrs.get("train_wall_time_s") or 0.0))
                if (t.user_attrs.get("learning_curve") or {}).get("timesteps"):
                    es.curves.append(t.user_attrs["learning_curve"])
        out[e.name] = es
    for key, _ in TASKS:
        if not cases[key]:
            continue
        observed = np.array([r for rows in raw.values() for r in rows[key] if r is not None], dtype=float)
        # no reduction at all, or the study's worst where that is worse
        worst = np.minimum(np.where(np.isnan(observed), np.inf, observed).min(axis=0), 0.0) if observed.size else 0.0
        for name, es in out.items():
            rows = [worst if r is None else r for r in raw[name][key]]
            m = np.array(rows, dtype=float).reshape(len(rows), len(cases[key]))  # (0, cases): an entry not run yet
            es.tasks[key] = np.where(np.isnan(m), worst, m)  # a case a run lacks: its worst outcome too
            es.cases[key] = list(cases[key])
    return out, paper


def rigs_of(cases: list[str]) -> list[str]:
    """The rig of each case of a trial's scores (``"<rig> | <case>"``): the clusters of the rig bootstrap."""
    return [c.split(" | ", 1)[0] for c in cases]


def _fmt(est: tuple[float, float, float], scale: float = 100.0, unit: str = "%", digits: int = 1) -> str:
    point, lo, hi = est
    return f"{scale * point:.{digits}f}{unit} [{scale * lo:.{digits}f}, {scale * hi:.{digits}f}]"


def _label(es: EntryScores) -> str:
    return es.name if es.name == es.algo else f"{es.name} ({es.algo})"


def _band(curves: list[dict[str, list[float]]], axis: str, points: int = 40) -> tuple[np.ndarray, ...]:
    """Mean and 95% bootstrap interval over seeds of the evaluation return, on a grid of ``axis`` every seed covers."""
    usable = [c for c in curves if c.get(axis) and len(c[axis]) == len(c["mean_reward"])]
    if not usable:
        return (np.array([]),) * 4
    start, end = max(min(c[axis]) for c in usable), min(max(c[axis]) for c in usable)
    grid = np.linspace(start, end, points) if end > start else np.array([end])
    ys = np.array([np.interp(grid, c[axis], c["mean_reward"]) for c in usable])  # (seeds, points)
    lo, hi = ys.mean(axis=0).copy(), ys.mean(axis=0).copy()
    if len(usable) >= 2:
        for k in range(len(grid)):
            _, lo[k], hi[k] = stratified_bootstrap_ci(ys[:, k], aggregate_mean, reps=2000)
    return grid, ys.mean(axis=0), lo, hi


def _figures(scores: dict[str, EntryScores], paper: dict[str, np.ndarray], suite: str, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: list[Path] = []
    names = list(scores)
    colors = {n: plt.cm.tab10(k % 10) for k, n in enumerate(names)}
    key, label = TASKS[0]
    stats = (("IQM", aggregate_iqm), ("median", aggregate_median), ("mean", aggregate_mean))

    fig, axes = plt.subplots(1, 3, figsize=(11, 0.6 * len(names) + 1.6), sharey=True)
    for ax, (title, fn) in zip(axes, stats, strict=True):
        for k, n in enumerate(names):
            point, lo, hi = stratified_bootstrap_ci(scores[n].tasks[key], fn, clusters=rigs_of(scores[n].cases[key]))
            ax.barh(k, 100 * (hi - lo), left=100 * lo, height=0.6, color=colors[n], alpha=0.75)
            ax.plot([100 * point] * 2, [k - 0.3, k + 0.3], color="k", lw=1.5)
        if key in paper:
            ax.axvline(100 * float(fn(paper[key])), color="k", ls="--", lw=1, label="paper's controller")
        ax.set_title(title)
        ax.set_xlabel(f"{label} (%)")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(range(len(names)), [_label(scores[n]) for n in names])
    if key in paper:
        axes[0].legend(fontsize=8, loc="lower left")
    fig.suptitle(f"{suite} suite, runs x cases: point estimate and 95% bootstrap interval (rigs and runs resampled)")
    fig.tight_layout()
    paths.append(out / "aggregates.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(TASKS), figsize=(11, 4))
    for ax, (key, label) in zip(axes, TASKS, strict=True):
        if not all(key in scores[n].tasks for n in names):
            ax.set_visible(False)
            continue
        pooled = np.concatenate([scores[n].tasks[key].ravel() for n in names] + [paper.get(key, np.zeros((1, 0))).ravel()])
        taus = np.linspace(pooled.min() - 0.01, min(pooled.max() + 0.01, 1.0), 101)
        for n in names:
            frac, lo, hi = performance_profile(scores[n].tasks[key], taus)
            ax.plot(100 * taus, frac, color=colors[n], label=_label(scores[n]))
            ax.fill_between(100 * taus, lo, hi, color=colors[n], alpha=0.2)
        if key in paper:
            ax.plot(100 * taus, performance_profile(paper[key], taus, reps=1)[0], "k--", label="paper's controller")
        ax.set_xlabel(rf"{label} $\tau$ (%)")
        ax.set_ylabel(r"fraction of runs x cases $> \tau$")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("performance profiles (score distributions), 95% stratified-bootstrap bands")
    fig.tight_layout()
    paths.append(out / "performance_profile.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig = learning_curve_figure(scores, colors)
    paths.append(out / "learning_curves.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


def learning_curve_figure(scores: dict[str, EntryScores], colors: dict[str, Any]) -> Any:
    """The entries' evaluation returns against env steps and wall time, mean over seeds with a 95% band."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, axis, xlabel in zip(axes, ("timesteps", "wall_time_s"), ("env steps", "wall time of training (s)"), strict=True):
        for n in scores:
            grid, mean, lo, hi = _band(scores[n].curves, axis)
            if grid.size:
                ax.plot(grid, mean, color=colors[n], label=_label(scores[n]))
                ax.fill_between(grid, lo, hi, color=colors[n], alpha=0.2)
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)
    # two lines: on one, the label is longer than the axes are tall and the figure cuts it off
    axes[0].set_ylabel("evaluation return\n(mean over seeds, 95% interval)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def _aggregate_table(scores: dict[str, EntryScores], paper: dict[str, np.ndarray]) -> list[str]:
    key = TASKS[0][0]
    cols = ["entry", "algo", "runs", "IQM", "median", "mean", "P(acc. better than paper)", "P(friction better than paper)",
            "acc. error vs paper, paired (mean of runs)", "runs beating the paper", "jolts", "training time"]  # fmt: skip
    lines = ["| " + " | ".join(cols) + " |", "|---" * len(cols) + "|"]
    if key in paper:
        est = [f"{100 * float(fn(paper[key])):.1f}%" for fn in (aggregate_iqm, aggregate_median, aggregate_mean)]
        lines.append("| paper's controller | PI + fuzzy | 1 (deterministic) | " + " | ".join(est) + " | | | | | | |")
    for es in scores.values():
        cells = [es.name, es.algo, f"{es.complete}/{len(es.slots)}"]
        if key in es.tasks:
            est = interval_estimates(es.tasks[key], clusters=rigs_of(es.cases[key]))
            cells += [_fmt(est[s]) for s in ("iqm", "median", "mean")]
        else:
            cells += ["-"] * 3
        for k, _ in TASKS:
            cells.append(_fmt(probability_of_improvement_ci(es.tasks[k], paper[k], clusters=rigs_of(es.cases[k])), 1.0, "", 2)
                         if k in paper else "-")  # fmt: skip
        paired = [m["acc_vs_paper"] for m in es.metrics if "acc_vs_paper" in m]
        cells.append(f"{100 * np.mean(paired):+.1f}%" if paired else "-")
        beats = [m["beats_paper"] for m in es.metrics if "beats_paper" in m]
        jolts = [m["jolts"] for m in es.metrics if "jolts" in m]
        cells.append(f"{int(sum(beats))}/{len(es.slots)}" if beats else "-")
        cells.append(f"{int(sum(jolts))}" if jolts else "-")
        cells.append(f"{np.mean(es.train_s):.0f} s" if es.train_s else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


#: the case groups of the group table: label, task key, which cases (by the case name after "<plant> | "), and
#: whether the figure is the error relative to passive (1 - reduction) rather than the reduction
GROUPS = (
    ("steps: reduction vs passive", "acc_reduction", lambda c: c.startswith("step"), False),
    ("random motion: error / passive", "acc_reduction", lambda c: c.startswith("random motion"), True),
    ("ramps: static friction reduction", "friction_reduction", lambda c: c.startswith("ramp"), False),
)


def _group_table(scores: dict[str, EntryScores], paper: dict[str, np.ndarray]) -> list[str]:
    """Per entry, the IQM [95% interval, rigs and runs resampled] over runs x the cases of each group of :data:`GROUPS`,
    and the peak velocity and position errors (each run's largest over its cases; the median and range over runs)."""
    head = ["entry", "runs", *(g[0] for g in GROUPS), "peak velocity error (mm/s)", "peak position error (mm)", "jolts"]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    ref = next(iter(scores.values()), None)

    def columns(es: EntryScores, key: str, which: Any) -> list[int]:
        return [i for i, c in enumerate(es.cases.get(key, [])) if which(c.split(" | ", 1)[-1])]

    if ref is not None and all(k in paper for k in ("acc_reduction", "friction_reduction")):
        cells = ["paper's controller", "1 (deterministic)"]
        for _, key, which, ratio in GROUPS:
            cols = columns(ref, key, which)
            v = float(aggregate_iqm(paper[key][:, cols])) if cols else float("nan")
            cells.append(f"{(1 - v if ratio else v) * (1 if ratio else 100):.{3 if ratio else 1}f}{'' if ratio else '%'}")
        for metric in ("peak_vel_error", "peak_pos_error"):  # deterministic: every trial scored the same paper
            v = [1000 * m[f"paper_{metric}"] for es in scores.values() for m in es.metrics if f"paper_{metric}" in m]
            cells.append(f"{np.median(v):.0f}" if v else "")
        lines.append("| " + " | ".join(cells) + " | |")
    for es in scores.values():
        cells = [es.name, f"{es.complete}/{len(es.slots)}"]
        for _, key, which, ratio in GROUPS:
            cols = columns(es, key, which)
            if key not in es.tasks or not cols:
                cells.append("-")
                continue
            rigs = [rigs_of(es.cases[key])[i] for i in cols]
            point, lo, hi = stratified_bootstrap_ci(es.tasks[key][:, cols], aggregate_iqm, clusters=rigs)
            cells.append(_fmt((1 - point, 1 - hi, 1 - lo), 1.0, "", 3) if ratio else _fmt((point, lo, hi)))
        for metric in ("peak_vel_error", "peak_pos_error"):
            v = [1000 * m[metric] for m in es.metrics if metric in m]
            cells.append(f"{np.median(v):.0f} ({min(v):.0f}-{max(v):.0f})" if v else "-")
        jolts = [m["jolts"] for m in es.metrics if "jolts" in m]
        cells.append(f"{int(sum(jolts))}" if jolts else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _on_suite(trials: list[Any], suite: str) -> list[Any]:
    """Copies of the trials whose scores are those of the spec's report suite (user attributes ``<suite>:...``)."""
    out = []
    for t in trials:
        t = copy.copy(t)
        attrs = dict(t.user_attrs)
        for key in ("metrics", "cases", "paper_cases"):
            attrs[key] = attrs.get(f"{suite}:{key}")
        if _complete(t) and attrs["metrics"] is None:
            raise ValueError(f"trial {t.number} has no {suite} scores (the spec's report_suite)")
        t.user_attrs = attrs
        out.append(t)
    return out


def joint_lines(final: dict[str, Any]) -> list[str]:
    """The joint-departure section of a study whose spec asks for it (``joint: N``): per entry, over its complete
    runs, the mean failures, jolts and rest motions and the step tests' reduction, beside the paper's on the same
    rigs, and how many runs have no more failures, jolts or rest motions than the paper and a larger step reduction."""
    runs: dict[str, list[dict[str, float]]] = {}
    for t in final.values():
        if _complete(t) and t.user_attrs.get("joint"):
            runs.setdefault(t.user_attrs["entry"], []).append(t.user_attrs["joint"])
    if not runs:
        return []
    lines = [
        "## Joint departures over seeds",
        "",
        "Each run's agent on the joint-departure draw (`agents.scoring.agent_joint`: every axis at once, test draw), "
        "beside the paper's controller on the same rigs; per entry the mean over its runs. **Holds up**: no more "
        "failures, jolts or rest motions than the paper's controller, and a larger step reduction.",
        "",
        "| entry | runs | failures | jolts | rest motion | step reduction | the paper's failures | the paper's step "
        "reduction | runs that hold up |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for entry, rs in runs.items():
        m = {k: float(np.mean([r[k] for r in rs])) for k in rs[0]}
        held = sum(
            r["failures"] <= r["paper_failures"] and r["jolts"] <= r["paper_jolts"]
            and r["rest_motion"] <= r["paper_rest_motion"] and r["step_reduction"] > r["paper_step_reduction"]
            for r in rs
        )  # fmt: skip
        lines.append(f"| {entry} | {len(rs)} | {m['failures']:.1f} | {m['jolts']:.1f} | {m['rest_motion']:.1f} | "
                     f"{100 * m['step_reduction']:.1f}% | {m['paper_failures']:.1f} | "
                     f"{100 * m['paper_step_reduction']:.1f}% | {held} of {len(rs)} |")  # fmt: skip
    return [*lines, ""]


def robustness_lines(final: dict[str, Any]) -> list[str]:
    """The robustness section of a study whose spec asks for it (``robustness: true``): per entry and axis, the mean
    score over its complete runs with the lowest and highest run's (each run's score: ``gc_env.protocol.robustness``)."""
    runs: dict[str, list[dict[str, float]]] = {}
    for t in final.values():
        if _complete(t) and t.user_attrs.get("robustness"):
            runs.setdefault(t.user_attrs["entry"], []).append(t.user_attrs["robustness"])
    if not runs:
        return []
    axes = list(dict.fromkeys(a for rs in runs.values() for r in rs for a in r))
    lines = [
        "## Robustness over seeds",
        "",
        "Each run's agent swept over the robustness axes (`gc_env.protocol.robustness`: the share of an axis's values with no "
        "failure, jolt or rest motion and at least half the nominal acceleration error reduction); per entry, the mean "
        "score over its runs [lowest run, highest run].",
        "",
        "| entry | runs | " + " | ".join(axes) + " | mean |",
        "|---|---|" + "---|" * (len(axes) + 1),
    ]
    for entry, rs in runs.items():
        cells = []
        for a in axes:
            v = [r[a] for r in rs if a in r]
            cells.append(f"{np.mean(v):.2f} [{min(v):.2f}, {max(v):.2f}]" if v else "n/a")
        mean = np.mean([np.mean(list(r.values())) for r in rs])
        lines.append(f"| {entry} | {len(rs)} | " + " | ".join(cells) + f" | {mean:.2f} |")
    return [*lines, ""]


def report(name: str, storage: Any, out: Path, suite: str | None = None) -> list[Path]:
    """Write ``results.csv``, ``report.md`` and the figures into ``out``; returns their paths.  ``suite``: the
    spec's own suite (default; where choices are made) or its ``report_suite`` (e.g. ``"test"``: where results are
    reported)."""
    with storage_errors(storage.url):
        study = open_study(name, storage)
        trials = study.get_trials(deepcopy=False)
    spec = spec_of(study)
    flag = f" --suite {suite}" if suite is not None and suite != spec.suite else ""
    if suite is not None and suite != spec.suite:
        if suite != spec.report_suite:
            scored = [x for x in (spec.suite, spec.report_suite) if x]
            raise ValueError(f"study {name!r} was scored on {scored}, not on {suite!r}")
        trials = _on_suite(trials, suite)
        spec = dataclasses.replace(spec, suite=suite)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = trial_rows(trials)
    write_csv(rows, out / "results.csv")
    paths = [out / "results.csv", out / "report.md"]
    final = final_by_slot(trials)
    scores, paper = entry_scores(spec, final)
    budget = f"{spec.timesteps}" if spec.timesteps is not None else "each algorithm's default number of"
    n_done = sum(_complete(t) for t in final.values())
    n_pending = len(spec.slots()) - sum(1 for t in final.values() if not _pending(t))
    where = "" if storage.url == default_storage_url() else f" --storage '{display_url(storage.url)}'"
    lines = [
        f"# Study `{name}`",
        "",
        f"Written by `python -m agents.study report {name}{where}{flag} --out {out}`. {spec.suite} suite; {budget} env steps "
        f"per trial; seeds {list(spec.seeds)}; {n_done} of {len(spec.slots())} planned trials complete ({len(rows)} "
        "trials in the storage, retries included: each is a row of results.csv).",
        "",
    ]
    if n_pending:
        tried = sum(1 for slot in _failed_slots(trials) if slot not in {s for s, t in final.items() if not _pending(t)})
        also = f" ({tried} of them failed and wait for a retry: see Failed trials)" if tried else ""
        lines += [f"**Partial: {n_pending} planned trials have not completed{also}** and are left out of every aggregate "
                  "below (a trial that ran and never completed counts as its worst outcome).", ""]  # fmt: skip
    failures = failure_lines(trials)
    if failures:
        lines += ["## Failed trials", "", "Each failed attempt with its cause (`error` in results.csv):", ""]
        lines += [f"- {line.strip()}" for line in failures[2:]] + [""]
    key = TASKS[0][0]
    if any(key in es.tasks for es in scores.values()):
        n_cases = {k: m.shape[1] for es in scores.values() for k, m in es.tasks.items()}
        lines += [
            f"RMS acceleration error reduction vs passive over runs x cases ({n_cases.get(key, 0)} acceleration cases "
            f"per run), rliable's estimators (`gc_env.protocol.stats`): point estimate [95% bootstrap interval: "
            f"rigs and runs resampled, the rig the unit]. P(... better than paper): the probability that a run beats the paper's "
            f"controller on a case (Mann-Whitney U over runs, averaged over the cases; friction over the "
            f"{n_cases.get('friction_reduction', 0)} ramps). runs: complete of planned; a run that did not complete "
            "counts as no reduction on every case (or the study's worst, where worse).",
            "",
            *_aggregate_table(scores, paper),
            "",
            "By case group: the IQM [95% interval, rigs and runs resampled] over runs x the group's cases (random motion as "
            "the error relative to passive: lower is better); peak errors: the median (range) over runs of each run's "
            "largest over its acceleration cases; jolts: summed over runs.",
            "",
            *_group_table(scores, paper),
            "",
        ]
        kwargs = {json.dumps(spec.entry(n).env_kwargs, sort_keys=True) for n in scores}
        if len(kwargs) > 1:
            lines += ["The entries train on different env kwargs: their learning-curve returns are not comparable.", ""]
        figures = _figures(scores, paper, spec.suite, out)
        paths += figures
        lines += [f"![{p.stem}]({p.name})" for p in figures] + [""]
    else:
        lines += ["No (entry, seed) with per-case scores has completed yet.", ""]
    lines += robustness_lines(final)
    lines += joint_lines(final)
    for e in spec.entries:
        if e.search is None:
            continue
        mine = [t for t in final.values() if t.user_attrs.get("entry") == e.name and _complete(t)]
        tried = sorted(mine, key=lambda t: -t.value)
        lines += [f"## Search `{e.name}` ({len(tried)} of {e.search.n_trials} trials complete, best first)", ""]
        lines += [f"| trial | seed | hyperparameters | {PRIMARY} |", "|---|---|---|---|"]
        lines += [
            f"| {t.number} | {t.user_attrs['seed']} | `{json.dumps(t.user_attrs.get('hyperparams'), sort_keys=True)}` "
            f"| {100 * t.value:.1f}% |"
            for t in tried
        ]
        lines.append("")
    (out / "report.md").write_text("\n".join(lines))
    return paths
