"""The report of an agent study (``python -m agents.study report NAME --out DIR``): ``results.csv`` (one row per
trial), ``report.md`` and figures, aggregated over seeds with :mod:`agents.stats` (rliable's estimators).

Each (entry, seed) counts once: its COMPLETE trial (a dead worker's FAIL trial and its retry are one slot).  A slot
with no COMPLETE trial counts as the worst outcome of every metric, never as a gap: the worst run of the study for
the aggregates, and a loss to the paper's controller for the probability of improvement.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from agents.stats import interval_estimates, performance_profile, probability_of_improvement_ci, stratified_bootstrap_ci
from agents.study import PRIMARY, StudySpec, open_study, spec_of, storage_errors

__all__ = ["final_by_slot", "report", "trial_rows"]

#: paired comparisons with the paper's controller (lower is better: a negative change is an improvement)
PAIRED = (("acc_vs_paper", "RMS acc. error"), ("friction_vs_paper", "static friction"))


def _queued(trials: list[Any]) -> list[Any]:
    return [t for t in trials if t.user_attrs.get("slot") is not None]


def final_by_slot(trials: list[Any]) -> dict[str, Any]:
    """The trial that counts for each slot: the first COMPLETE one, else the latest attempt."""
    from optuna.trial import TrialState

    out: dict[str, Any] = {}
    for t in sorted(_queued(trials), key=lambda t: t.number):
        slot = t.user_attrs["slot"]
        kept = out.get(slot)
        if kept is None or (kept.state != TrialState.COMPLETE):
            out[slot] = t
    return out


def trial_rows(trials: list[Any]) -> list[dict[str, Any]]:
    """One row per queued trial: identity, state, timing, hyperparameters and every metric."""
    rows = []
    for t in sorted(_queued(trials), key=lambda t: t.number):
        duration = None
        if t.datetime_start is not None and t.datetime_complete is not None:
            duration = round((t.datetime_complete - t.datetime_start).total_seconds(), 1)
        retried = t.system_attrs.get("failed_trial", t.user_attrs.get("requeued_from"))
        row: dict[str, Any] = {
            "trial": t.number,
            "state": t.state.name,
            "slot": t.user_attrs["slot"],
            "entry": t.user_attrs.get("entry"),
            "seed": t.user_attrs.get("seed"),
            "retry_of": retried,
            "host": t.user_attrs.get("host"),
            "duration_s": duration,
            "train_wall_time_s": t.user_attrs.get("train_wall_time_s"),
            "eval_wall_time_s": t.user_attrs.get("eval_wall_time_s"),
            "agent": t.user_attrs.get("agent"),
            "hyperparams": json.dumps(t.user_attrs.get("hyperparams") or {}, sort_keys=True),
        }
        row.update(t.user_attrs.get("metrics") or {})
        rows.append(row)
    return rows


def _write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def _grid_slots(spec: StudySpec) -> dict[str, list[str]]:
    return {e.name: [f"{e.name}/s{s}" for s in spec.seeds] for e in spec.entries if e.search is None}


def _metric(final: dict[str, Any], slots: list[str], key: str) -> list[float | None]:
    """The metric of each slot's counted trial (None where it did not complete or lacks the metric)."""
    from optuna.trial import TrialState

    out: list[float | None] = []
    for s in slots:
        t = final.get(s)
        value = None if t is None or t.state != TrialState.COMPLETE else (t.user_attrs.get("metrics") or {}).get(key)
        out.append(None if value is None or not np.isfinite(value) else float(value))
    return out


def _fill_worst(values: list[float | None], worst: float) -> np.ndarray:
    return np.array([worst if v is None else v for v in values])


def _fmt(est: tuple[float, float, float], scale: float = 100.0, unit: str = "%", digits: int = 1) -> str:
    point, lo, hi = est
    return f"{scale * point:.{digits}f}{unit} [{scale * lo:.{digits}f}, {scale * hi:.{digits}f}]"


def _entry_label(spec: StudySpec, name: str) -> str:
    e = spec.entry(name)
    return f"{name} ({e.algo.upper() if e.algo else 'recommended'})"


def _learning_curves(final: dict[str, Any], slots: list[str]) -> list[dict[str, list[float]]]:
    from optuna.trial import TrialState

    out = []
    for s in slots:
        t = final.get(s)
        curve = t.user_attrs.get("learning_curve") if t is not None and t.state == TrialState.COMPLETE else None
        if curve and curve.get("timesteps"):
            out.append(curve)
    return out


def _band(curves: list[dict[str, list[float]]], axis: str, points: int = 40) -> tuple[np.ndarray, ...]:
    """Mean and 95% bootstrap interval over seeds of the mean return, on a grid of ``axis`` that every seed covers."""
    usable = [c for c in curves if c.get(axis) and len(c[axis]) == len(c["mean_reward"])]
    if not usable:
        return (np.array([]),) * 4
    end = min(max(c[axis]) for c in usable)
    start = max(min(c[axis]) for c in usable)
    grid = np.linspace(start, end, points) if end > start else np.array([end])
    ys = np.array([np.interp(grid, c[axis], c["mean_reward"]) for c in usable])  # (seeds, points)
    mean = ys.mean(axis=0)
    if len(usable) < 2:
        return grid, mean, mean, mean
    lo, hi = np.empty_like(mean), np.empty_like(mean)
    for k in range(len(grid)):
        _, lo[k], hi[k] = stratified_bootstrap_ci(ys[:, k], lambda a: a.mean(axis=(-2, -1)), reps=2000)
    return grid, mean, lo, hi


def _figures(spec: StudySpec, final: dict[str, Any], scores: dict[str, np.ndarray], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: list[Path] = []
    names = list(scores)
    colors = {n: plt.cm.tab10(k % 10) for k, n in enumerate(names)}

    # aggregate intervals, as rliable's plot_interval_estimates
    fig, axes = plt.subplots(1, 3, figsize=(11, 0.6 * len(names) + 1.5), sharey=True)
    for ax, stat in zip(axes, ("iqm", "median", "mean"), strict=True):
        for k, n in enumerate(names):
            point, lo, hi = interval_estimates(scores[n])[stat]
            ax.barh(k, 100 * (hi - lo), left=100 * lo, height=0.6, color=colors[n], alpha=0.75)
            ax.plot([100 * point] * 2, [k - 0.3, k + 0.3], color="k", lw=1.5)
        ax.set_title(stat.upper() if stat == "iqm" else stat)
        ax.set_xlabel("RMS acc. error reduction vs passive (%)")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(range(len(names)), [_entry_label(spec, n) for n in names])
    fig.suptitle(f"{spec.suite} suite: point estimate and 95% stratified-bootstrap interval over seeds")
    fig.tight_layout()
    paths.append(out / "aggregates.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    # performance profile: the fraction of runs above each reduction
    pooled = np.concatenate(list(scores.values()))
    taus = np.linspace(pooled.min() - 0.01, pooled.max() + 0.01, 101)
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for n in names:
        frac, lo, hi = performance_profile(scores[n], taus)
        ax.plot(100 * taus, frac, color=colors[n], label=_entry_label(spec, n))
        ax.fill_between(100 * taus, lo, hi, color=colors[n], alpha=0.2)
    ax.set_xlabel(r"RMS acc. error reduction vs passive $\tau$ (%)")
    ax.set_ylabel(r"fraction of runs with reduction $> \tau$")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "performance_profile.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    # learning curves against env steps and wall time
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, axis, label in zip(axes, ("timesteps", "wall_time_s"), ("env steps", "wall time (s)"), strict=True):
        for n in names:
            grid, mean, lo, hi = _band(_learning_curves(final, _grid_slots(spec)[n]), axis)
            if grid.size:
                ax.plot(grid, mean, color=colors[n], label=_entry_label(spec, n))
                ax.fill_between(grid, lo, hi, color=colors[n], alpha=0.2)
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("evaluation return (mean over seeds, 95% interval)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "learning_curves.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


def report(name: str, storage: Any, out: Path) -> list[Path]:
    """Write ``results.csv``, ``report.md`` and the figures into ``out``; returns their paths."""
    with storage_errors(storage.url):
        study = open_study(name, storage)
        trials = study.get_trials(deepcopy=False)
    spec = spec_of(study)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = trial_rows(trials)
    _write_csv(rows, out / "results.csv")
    paths = [out / "results.csv"]
    final = final_by_slot(trials)
    grid = _grid_slots(spec)

    complete = {n: [v for v in _metric(final, slots, PRIMARY) if v is not None] for n, slots in grid.items()}
    observed = [v for vs in complete.values() for v in vs]
    budget = f"{spec.timesteps}" if spec.timesteps is not None else "each algorithm's default number of"
    lines = [
        f"# Study `{name}`",
        "",
        f"{spec.suite} suite; {budget} env steps per "
        f"trial; seeds {list(spec.seeds)}; {sum(1 for t in final.values() if t.state.name == 'COMPLETE')} of "
        f"{len(spec.slots())} planned trials complete ({len(rows)} trials run, retries of dead workers' trials "
        "included). Written by `python -m agents.study report " + name + " --out " + str(out) + "`.",
        "",
    ]
    scores: dict[str, np.ndarray] = {}
    if observed:
        worst = min(observed)
        lines += [
            f"Aggregates over seeds (rliable's estimators, `agents.stats`): point estimate [95% stratified-bootstrap "
            f"interval]. n = complete runs of planned; a run that did not complete counts as the study's worst run "
            f"({100 * worst:.1f}%) and as a loss to the paper's controller. P(better than paper) is the probability "
            "that a run's paired change against the paper's controller on the same cases is an improvement "
            "(Mann-Whitney U against the paper's zero).",
            "",
            "| entry | algo | n | RMS acc. error reduction vs passive, IQM | median | mean | "
            + " | ".join(f"P({label} better than paper)" for _, label in PAIRED)
            + " | runs beating the paper | jolts | mean training time |",
            "|---" * (9 + len(PAIRED)) + "|",
        ]
        for n, slots in grid.items():
            values = _metric(final, slots, PRIMARY)
            done = sum(v is not None for v in values)
            scores[n] = _fill_worst(values, worst)
            est = interval_estimates(scores[n])
            cells = [n, spec.entry(n).algo or "recommended", f"{done}/{len(slots)}"]
            cells += [_fmt(est[s]) for s in ("iqm", "median", "mean")]
            for key, _ in PAIRED:
                paired = _metric(final, slots, key)
                if all(v is None for v in paired):
                    cells.append("-")
                    continue
                # improvement = minus the change; a run that did not complete loses to the paper
                gains = [(-v if v is not None else None) for v in paired]
                loss = min([g for g in gains if g is not None] + [0.0]) - 1.0
                p = probability_of_improvement_ci(_fill_worst(gains, loss), [0.0])
                cells.append(_fmt(p, 1.0, "", 2))
            beats = [v for v in _metric(final, slots, "beats_paper") if v is not None]
            jolts = [v for v in _metric(final, slots, "jolts") if v is not None]
            times = [v for v in _metric_attr(final, slots, "train_wall_time_s") if v is not None]
            cells.append(f"{int(sum(beats))}/{len(slots)}" if beats else "-")
            cells.append(f"{int(sum(jolts))}" if jolts else "-")
            cells.append(f"{np.mean(times):.0f} s" if times else "-")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        kwargs = {json.dumps(spec.entry(n).env_kwargs, sort_keys=True) for n in grid}
        if len(kwargs) > 1:
            lines += ["The entries train on different env kwargs: their learning-curve returns are not comparable.", ""]
        paths += _figures(spec, final, scores, out)
        lines += [f"![{p.stem}]({p.name})" for p in paths[1:]] + [""]
    else:
        lines += ["No (entry, seed) of the study has completed yet.", ""]

    for e in spec.entries:
        if e.search is None:
            continue
        tried = sorted(
            (t for t in final.values() if t.user_attrs.get("entry") == e.name and t.state.name == "COMPLETE"),
            key=lambda t: -t.value,
        )
        lines += [f"## Search `{e.name}` ({len(tried)} of {e.search.n_trials} trials complete, best first)", ""]
        lines += ["| trial | seed | hyperparameters | " + PRIMARY + " |", "|---|---|---|---|"]
        lines += [
            f"| {t.number} | {t.user_attrs['seed']} | `{json.dumps(t.user_attrs.get('hyperparams'), sort_keys=True)}` "
            f"| {100 * t.value:.1f}% |"
            for t in tried
        ]
        lines.append("")
    (out / "report.md").write_text("\n".join(lines))
    paths.insert(1, out / "report.md")
    return paths


def _metric_attr(final: dict[str, Any], slots: list[str], key: str) -> list[float | None]:
    from optuna.trial import TrialState

    out: list[float | None] = []
    for s in slots:
        t = final.get(s)
        out.append(t.user_attrs.get(key) if t is not None and t.state == TrialState.COMPLETE else None)
    return out
