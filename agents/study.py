"""Agent studies: algorithms x seeds (and hyperparameter searches) as trials of an Optuna study on an RDB storage.

    python -m agents.study create algorithms --spec agents/studies/algorithms.yml
    python -m agents.study work algorithms        # on each machine, as many at once as there are cores to spare
    python -m agents.study status algorithms
    python -m agents.study report algorithms --out results/studies/algorithms

The storage is a SQLite file (``runs/studies.db`` under the current directory) unless ``--storage`` gives a database
URL (``postgresql://user:password@host/db`` for a cluster: every machine runs the same ``work`` command against it).
``create`` puts one WAITING trial per (entry, seed) in the study's queue (``Study.enqueue_trial``), plus ``n_trials``
for every entry with a ``search:`` section, whose hyperparameters Optuna's sampler (TPE) draws when a worker starts
the trial.  ``work`` runs Optuna's own loop (``Study.optimize``) one trial at a time while the queue holds any: it
trains (``agents.train.train``), saves the agent in the shipped format under ``runs/studies/<name>/agents/``,
evaluates it on the spec's suite and stores every metric, the entry, the seed and the learning curve as the trial's
user attributes.  A worker's heartbeat keeps its trial RUNNING; when a worker dies, the next worker to look fails the
trial and Optuna's retry callback queues a copy with the same parameters, so nothing is lost and each (entry, seed)
completes once.  See docs/studies.md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import socket
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from agents.study_spec import PRIMARY, SUITES, Entry, Search, StudySpec, load_spec, parse_spec
from agents.study_storage import (
    MAX_RETRY,
    _retry_callback,
    default_storage_url,
    display_url,
    open_storage,
    open_study,
    scrub,
    spec_of,
    storage_errors,
)

__all__ = [
    "PRIMARY",
    "SUITES",
    "Entry",
    "Evaluation",
    "Search",
    "StudySpec",
    "TrainedAgent",
    "TrialJob",
    "create",
    "default_storage_url",
    "load_spec",
    "main",
    "open_storage",
    "open_study",
    "parse_spec",
    "score_agent",
    "status",
    "train_job",
    "work",
]

#: a worker whose trials fail this many times in a row stops
MAX_FAILURES_IN_A_ROW = 3
#: a RUNNING trial that never started (no heartbeat) is orphaned this long after the grace period (s): clocks of
#: different machines may differ a little, and a loaded machine may take a while from taking a trial to starting it
ORPHAN_MARGIN_S = 30
DEFAULT_HEARTBEAT_S = 60


def create(name: str, spec: StudySpec, storage: Any) -> Any:
    """A new study ``name`` with every planned trial in its queue."""
    import optuna

    if not name or not all(c.isalnum() or c in "_-" for c in name):
        raise ValueError(f"study name {name!r} must be a plain word (letters, digits, _ and -)")
    try:
        study = optuna.create_study(study_name=name, storage=storage, direction="maximize")
    except optuna.exceptions.DuplicatedStudyError:
        raise ValueError(
            f"study {name!r} exists in {display_url(storage.url)}; pick another name or delete it "
            f"(optuna delete-study --study-name {name} --storage URL)"
        ) from None
    study.set_user_attr("spec", spec.to_dict())
    for slot, entry, seed in spec.slots():
        study.enqueue_trial({"entry": entry, "seed": seed}, user_attrs={"slot": slot, "entry": entry, "seed": seed})
    return study


# --- one trial ------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrialJob:
    """What a trainer needs for one trial."""

    study: str
    slot: str
    entry: Entry
    seed: int
    spec: StudySpec
    hyperparams: dict[str, Any]
    """the entry's overrides and the sampled values of a search"""
    directory: Path
    """the study's folder: agents/ (shipped format) and runs/ (agents.train's run directories)"""

    @property
    def agent_name(self) -> str:
        return self.slot.replace("/", "_")


@dataclass
class TrainedAgent:
    """A trainer's result: the agent to evaluate (``predict`` and ``make_env``) and what to record of the run."""

    agent: Any
    name: str
    files: Path | None = None
    wall_time_s: float | None = None
    learning_curve: dict[str, list[float]] | None = None
    run_dir: Path | None = None
    notes: list[str] = field(default_factory=list)
    """how the run ended, when worth saying (``agents.train.stop_notes``: an evaluation made only at its end)"""


Trainer = Callable[[TrialJob], TrainedAgent]


def _model_class(algo: str) -> Any:
    if algo in ("tqc", "crossq"):
        import sb3_contrib

        return {"tqc": sb3_contrib.TQC, "crossq": sb3_contrib.CrossQ}[algo]
    import stable_baselines3 as sb3

    return {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}[algo]


def train_job(job: TrialJob) -> TrainedAgent:
    """Train with ``agents.train.train``, save the agent in the shipped format in ``<study dir>/agents/`` and load it
    back as the agent to evaluate (so the evaluation sees exactly the shipped files)."""
    from agents.pretrained import load_pretrained, save_pretrained
    from agents.train import Args, stop_notes, train

    available = {f.name for f in fields(Args)}
    defaults = Args()
    entry = job.entry
    agents_dir = job.directory / "agents"
    kwargs: dict[str, Any] = {
        "algo": entry.algo or defaults.algo,
        "seed": job.seed,
        "timesteps": job.spec.timesteps if job.spec.timesteps is not None else defaults.timesteps,
        "env": entry.env or defaults.env,
        "env_kwargs": dict(entry.env_kwargs) if entry.env_kwargs is not None else defaults.env_kwargs,
        "eval_freq": job.spec.eval_freq,
        "eval_episodes": job.spec.eval_episodes,
        "run_root": str((job.directory / "runs").resolve()),
        "progress": False,
        "hyperparams": dict(job.hyperparams),
    }
    if entry.algo is not None and {"stop_after", "keep"} <= available:
        # one budget for every entry: no early stop, the final model (an entry with only a name keeps the
        # recommended configuration's own choices)
        kwargs.update(stop_after=0, keep="final")
    if job.spec.keep is not None and "keep" in available:  # the spec's one selection rule for every entry
        kwargs["keep"] = job.spec.keep
    if "time_limit" in available:  # no wall-time cap: every trial its steps, on a busy machine as on an idle one
        kwargs["time_limit"] = 0.0
    if entry.lib is not None:
        if "lib" in available:
            kwargs["lib"] = entry.lib
        elif entry.lib != "sb3":
            raise ValueError(f"entry {entry.name}: lib={entry.lib!r} needs an agents.train with --lib")
    saves_itself = "save_dir" in available  # agents.train writes the shipped format where it is told
    if saves_itself:
        kwargs.update(save_as=job.agent_name, save_dir=str(agents_dir.resolve()))
        if "force" in available:
            kwargs["force"] = True  # a retried trial rewrites its own agent
    run_dir = Path(train(Args(**kwargs)))
    meta = json.loads((run_dir / "meta.json").read_text())
    if not saves_itself:
        model = _model_class(kwargs["algo"]).load(run_dir / "model.zip", device="cpu")
        save_pretrained(model, job.agent_name, meta, agents_dir)
    agent = load_pretrained(job.agent_name, agents_dir)
    curve = meta.get("learning_curve")
    return TrainedAgent(agent, job.agent_name, agents_dir, meta.get("wall_time_s"), curve, run_dir, stop_notes(meta))


@dataclass
class Evaluation:
    """An agent scored on a suite: ``metrics``, flat floats (the primary :data:`PRIMARY` among them), and per case
    (``"<plant> | <case>"``) the agent's and the paper controller's reductions, the tasks of the report's
    aggregates (``acc_reduction`` on the acceleration cases, ``friction_reduction`` on the ramps)."""

    metrics: dict[str, float]
    cases: dict[str, dict[str, float]] = field(default_factory=dict)
    paper_cases: dict[str, dict[str, float]] = field(default_factory=dict)


Evaluate = Callable[[Any, str], Evaluation]


def _case_scores(rows: list[dict[str, Any]], controller: str) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for r in rows:
        if r["controller"] != controller:
            continue
        values = {k: float(r[k]) for k in ("acc_reduction", "friction_reduction") if r.get(k) is not None and math.isfinite(r[k])}
        if values:
            out[f"{r['plant']} | {r['case']}"] = values
    return out


def score_agent(agent: Any, suite: str) -> Evaluation:
    """``agents.scoring.score``: its flat ``metrics`` (every one becomes a user attribute of the trial) and the
    per-case reductions of the agent and of the paper's controller."""
    from agents.scoring import peak_errors, score
    from baselines.labels import PAPER

    result = score(agent, suite=suite, name="agent")
    # the paper's largest peaks over the same cases, for the report's row
    paper = {f"paper_{key}": value for key, value in peak_errors(result.rows, PAPER).items()}
    metrics = {**result.metrics, **paper}
    return Evaluation(metrics, _case_scores(result.rows, "agent"), _case_scores(result.rows, PAPER))


# --- workers --------------------------------------------------------------------------------------------------------


def _quiet_optuna() -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)  # keep Optuna's warnings (a failed trial's traceback)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


def _requeue(study: Any, trial: Any, slot: str, entry: str, seed: int) -> None:
    """Queue a copy of ``trial`` (same parameters, a search's sampled ones included) before it is recorded FAIL."""
    again = {"slot": slot, "entry": entry, "seed": seed, "requeued_from": trial.number}
    study.enqueue_trial(dict(trial.params), user_attrs=again)


def _record(trial: Any, job: TrialJob, trained: TrainedAgent, evaluation: Evaluation, train_s: float, eval_s: float) -> None:
    """Everything a trial leaves in the storage: the metrics (also one user attribute each), the per-case scores,
    where its agent and run are, its hyperparameters, learning curve and times."""
    metrics = {k: float(v) for k, v in evaluation.metrics.items()}
    trial.set_user_attr("metrics", metrics)
    for key, value in metrics.items():
        trial.set_user_attr(key, value)
    trial.set_user_attr("cases", evaluation.cases)
    trial.set_user_attr("paper_cases", evaluation.paper_cases)
    trial.set_user_attr("agent", trained.name)
    trial.set_user_attr("agent_dir", str(trained.files) if trained.files else None)
    trial.set_user_attr("run_dir", str(trained.run_dir) if trained.run_dir else None)
    trial.set_user_attr("hyperparams", job.hyperparams)
    trial.set_user_attr("learning_curve", trained.learning_curve)
    if trained.notes:
        trial.set_user_attr("notes", trained.notes)
    trial.set_user_attr("train_wall_time_s", trained.wall_time_s if trained.wall_time_s is not None else round(train_s, 2))
    trial.set_user_attr("eval_wall_time_s", round(eval_s, 2))


def _await_first_heartbeat(storage: Any, trial_id: int, timeout_s: float = 120.0) -> None:
    """Return once Optuna's heartbeat thread has written the trial's first heartbeat.  (Read from Optuna's
    ``trial_heartbeats`` table: the storage has no public read of it.)"""
    import sqlalchemy

    query = sqlalchemy.text("SELECT COUNT(*) FROM trial_heartbeats WHERE trial_id = :trial_id")
    deadline = time.monotonic() + timeout_s
    while True:
        with storage.engine.connect() as connection:
            if connection.execute(query, {"trial_id": trial_id}).scalar():
                return
        if time.monotonic() > deadline:
            raise RuntimeError(f"no heartbeat of trial {trial_id} reached the storage in {timeout_s:.0f} s")
        time.sleep(0.05)  # and let the heartbeat thread run


def _heartbeat_ages(storage: Any) -> dict[int, float]:
    """Seconds since each trial's last heartbeat, by trial id, in the database's clock (Optuna's
    ``trial_heartbeats`` table: the storage has no public read of it)."""
    import sqlalchemy

    beats = sqlalchemy.table("trial_heartbeats", sqlalchemy.column("trial_id"), sqlalchemy.column("heartbeat"))
    with storage.engine.connect() as connection:
        now = connection.execute(sqlalchemy.select(sqlalchemy.func.now())).scalar()
        rows = connection.execute(sqlalchemy.select(beats.c.trial_id, beats.c.heartbeat)).all()
    now = _as_datetime(now)
    return {int(trial_id): (now - _as_datetime(beat)).total_seconds() for trial_id, beat in rows}


def _as_datetime(value: Any) -> datetime.datetime:
    """SQLite returns its timestamps as text."""
    if isinstance(value, str):
        value = datetime.datetime.fromisoformat(value)
    return value.replace(tzinfo=None)


def _orphaned(trial: Any, after_s: float) -> bool:
    """A RUNNING trial whose worker died before its first heartbeat (between taking the trial and starting its
    objective, or in the objective's first moments): Optuna's stale check skips trials without a heartbeat, so it
    would stay RUNNING for ever.  Its objective had not marked it started."""
    if trial.state.name != "RUNNING" or trial.user_attrs.get("worker_started") == trial.number or trial.datetime_start is None:
        return False
    return (datetime.datetime.now() - trial.datetime_start).total_seconds() > after_s


def _fail_and_retry(study: Any, storage: Any, trial_id: int, retry: Callable[[Any, Any], None]) -> None:
    """What Optuna does with a stale trial: FAIL (if no other worker did first) and the retry callback's copy."""
    import optuna
    from optuna.trial import TrialState

    try:
        if storage.set_trial_state_values(trial_id, state=TrialState.FAIL):
            retry(study, storage.get_trial(trial_id))
    except optuna.exceptions.UpdateFinishedTrialError:
        pass


def work(
    name: str,
    storage_url: str | None = None,
    *,
    heartbeat: int = DEFAULT_HEARTBEAT_S,
    directory: Path | None = None,
    trainer: Trainer = train_job,
    evaluate: Evaluate = score_agent,
    log: Callable[[str], None] = print,
    orphan_after_s: float | None = None,
) -> dict[str, int]:
    """Pull the study's trials until its queue is empty and no other worker's trial is running (a running trial may
    still die and come back to the queue).  A trial that raises is recorded FAIL and queued again, up to
    :data:`MAX_RETRY` times per (entry, seed); after :data:`MAX_FAILURES_IN_A_ROW` failures in a row the worker stops
    (its machine is likely broken: it should not burn the queue).  Returns how many trials this worker completed and
    failed, whether it stopped for failures, and how many of the study's (entry, seed) have not completed when it
    leaves (only those whose every attempt failed, unless it stopped)."""
    import optuna
    from optuna.trial import TrialState

    _quiet_optuna()
    url = storage_url or default_storage_url()
    storage = open_storage(url, heartbeat=heartbeat, existing=True)
    with storage_errors(url):
        study = open_study(name, storage)
    spec = spec_of(study)
    study_id = storage.get_study_id_from_name(name)
    entry_names = [e.name for e in spec.entries]
    directory = Path(directory) if directory is not None else Path.cwd() / "runs" / "studies" / name
    host = socket.gethostname()
    retry = _retry_callback()[1]
    counts = {"complete": 0, "failed": 0, "in_a_row": 0, "stopped": 0, "missing": 0}

    def objective(trial: optuna.Trial) -> float:
        slot = trial.user_attrs.get("slot")
        if slot is None:  # another worker took the last queued trial between our look and our ask
            raise optuna.TrialPruned("no queued trial was left (a spare trial, ignored by status and report)")
        entry = spec.entry(trial.suggest_categorical("entry", entry_names))
        seed = trial.suggest_categorical("seed", list(spec.seeds))
        sampled = entry.search.suggest(trial, entry.name) if entry.search is not None else {}
        # wait for the heartbeat thread's first write (a busy main thread can delay it past a kill), then mark the
        # attempt started: from here Optuna's stale check covers it, before it the orphan check does
        _await_first_heartbeat(storage, storage.get_trial_id_from_study_id_trial_number(study_id, trial.number))
        attrs = (("worker_started", trial.number), ("heartbeat_s", heartbeat), ("host", host), ("pid", os.getpid()))
        for key, value in attrs:
            trial.set_user_attr(key, value)
        job = TrialJob(name, slot, entry, seed, spec, {**entry.hyperparams, **sampled}, directory)
        log(f"trial {trial.number} {slot}: training on {host} (pid {os.getpid()})")
        t0 = time.perf_counter()
        try:
            trained = trainer(job)
            t1 = time.perf_counter()
            for note in trained.notes:
                log(f"trial {trial.number} {slot}: note: {note}")
            evaluation = evaluate(trained.agent, spec.suite)
            if PRIMARY not in evaluation.metrics:
                raise ValueError(f"the evaluation returned no {PRIMARY!r} (keys: {sorted(evaluation.metrics)})")
            reported = evaluate(trained.agent, spec.report_suite) if spec.report_suite else None
            # both draws of the sweep: the validation one may choose, the test one reports
            swept = {d: sweep_scores(trained.agent, d) for d in ("validation", "test")} if spec.robustness else None
            joint = joint_scores(trained.agent, spec.joint) if spec.joint else None
        except KeyboardInterrupt:  # Optuna records the trial FAIL: put the same trial back in the queue first
            _requeue(study, trial, slot, entry.name, seed)
            raise
        except Exception as exc:
            trial.set_user_attr("error", scrub(f"{type(exc).__name__}: {' '.join(str(exc).split())}", url)[:500])
            failed = study.get_trials(deepcopy=False, states=(TrialState.FAIL,))
            # perhaps this machine's trouble: another attempt, maybe elsewhere
            if sum(t.user_attrs.get("slot") == slot for t in failed) < MAX_RETRY:
                _requeue(study, trial, slot, entry.name, seed)
            if scrub(str(exc), url) != str(exc):  # Optuna logs the error: never with the storage's password
                raise RuntimeError(scrub(f"{type(exc).__name__}: {exc}", url)) from None
            raise
        t2 = time.perf_counter()
        _record(trial, job, trained, evaluation, t1 - t0, t2 - t1)
        if reported is not None:  # the report suite's scores, kept apart: nothing chooses on them
            prefix = f"{spec.report_suite}:"
            trial.set_user_attr(prefix + "metrics", {k: float(v) for k, v in reported.metrics.items()})
            trial.set_user_attr(prefix + "cases", reported.cases)
            trial.set_user_attr(prefix + "paper_cases", reported.paper_cases)
        if joint is not None:  # the joint-departure draw (agents.scoring.agent_joint), nothing chooses on it
            trial.set_user_attr("joint", joint)
        if swept is not None:  # the robustness score of every axis (gc_env.protocol.robustness) on each draw
            for attr, scores in (("robustness", swept["test"]), ("robustness_validation", swept["validation"])):
                trial.set_user_attr(attr, scores)
                trial.set_user_attr(f"{attr}_mean", sum(scores.values()) / len(scores))
        value = float(evaluation.metrics[PRIMARY])
        log(f"trial {trial.number} {slot}: {PRIMARY} {value:.4f} (train {t1 - t0:.0f} s, evaluate {t2 - t1:.0f} s)")
        return value

    def tally(study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        if trial.user_attrs.get("slot") is None:
            return
        if trial.state == TrialState.COMPLETE:
            counts["complete"] += 1
            counts["in_a_row"] = 0
        elif trial.state == TrialState.FAIL:
            counts["failed"] += 1
            counts["in_a_row"] += 1

    with storage_errors(url):
        while counts["in_a_row"] < MAX_FAILURES_IN_A_ROW:
            live = study.get_trials(deepcopy=False, states=(TrialState.WAITING, TrialState.RUNNING))
            # the grace period is each worker's own setting: never judge a trial by a shorter heartbeat than its
            # worker's (a worker started with --heartbeat 5 must not fail the trials of one beating every 60 s)
            beats = [int(t.user_attrs.get("heartbeat_s", heartbeat)) for t in live if t.state == TrialState.RUNNING]
            storage.grace_period = 2 * max([heartbeat, *beats])
            orphan_s = storage.grace_period + ORPHAN_MARGIN_S if orphan_after_s is None else orphan_after_s
            for t in live:
                if _orphaned(t, orphan_s):
                    _fail_and_retry(study, storage, storage.get_trial_id_from_study_id_trial_number(study_id, t.number), retry)
            optuna.storages.fail_stale_trials(study)  # a dead worker's trial: FAIL, and a copy back in the queue
            states = [t.state for t in study.get_trials(deepcopy=False, states=(TrialState.WAITING, TrialState.RUNNING))]
            if TrialState.WAITING in states:
                # catch: a trial that raises is recorded FAIL (with Optuna's traceback warning) and the worker goes on
                try:
                    study.optimize(objective, n_trials=1, catch=(Exception,), callbacks=[tally], gc_after_trial=True)
                except (ValueError, optuna.exceptions.UpdateFinishedTrialError) as exc:
                    if isinstance(exc, ValueError) and "Cannot tell a" not in str(exc):
                        raise
                    # another worker finished this trial first (it judged this worker's heartbeat stale, e.g. after
                    # the machine was suspended): that worker's outcome stands, this one's is dropped
                    log(f"a trial of this worker was finished by another worker first; its result is dropped ({exc})")
            elif TrialState.RUNNING in states:
                time.sleep(heartbeat)  # another worker's trial: wait until it completes or goes stale
            else:
                break
        else:
            counts["stopped"] = 1
            log(f"worker stops: its last {MAX_FAILURES_IN_A_ROW} trials failed (see the errors above)")
        done = {t.user_attrs.get("slot") for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))}
    counts["missing"] = sum(slot not in done for slot, _, _ in spec.slots())
    log(
        f"worker done: {counts['complete']} trials completed, {counts['failed']} failed; "
        + (f"{counts['missing']} of the study's trials have not completed" if counts["missing"] else "the study is complete")
    )
    return counts


# --- status ---------------------------------------------------------------------------------------------------------


def _duration_s(trial: Any) -> float | None:
    if trial.datetime_start is None or trial.datetime_complete is None:
        return None
    return (trial.datetime_complete - trial.datetime_start).total_seconds()


def _hours(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def projection(trial_s: list[float], workers: int) -> float:
    """Wall time of trials taking ``trial_s`` each on ``workers`` workers pulling from one queue: the work shared
    out, but never less than the longest trial (a trial runs on one worker)."""
    if not trial_s:
        return 0.0
    return max(sum(trial_s) / workers, max(trial_s))


def status(name: str, storage_url: str | None = None, *, machines: tuple[int, ...] = (1, 4, 32)) -> str:
    """Trials by state and by entry, the mean time per trial (per entry: algorithms differ), the time left at the
    current rate and the projected wall time of the whole study on 1, 4 and 32 machines with one worker each."""
    from optuna.trial import TrialState

    _quiet_optuna()
    url = storage_url or default_storage_url()
    storage = open_storage(url, existing=True)  # a read: it creates nothing
    with storage_errors(url):
        study = open_study(name, storage)
        trials = study.get_trials(deepcopy=False)
    spec = spec_of(study)
    planned = spec.slots()
    queued = [t for t in trials if t.user_attrs.get("slot") is not None]
    spare = len(trials) - len(queued)
    done = {t.user_attrs["slot"] for t in queued if t.state == TrialState.COMPLETE}
    lines = [f"study {name} on {display_url(url)}: {len(planned)} planned trials, {len(done)} complete"]
    by_state: dict[str, int] = {}
    for t in queued:
        by_state[t.state.name] = by_state.get(t.state.name, 0) + 1
    retried = sum(1 for t in queued if "failed_trial" in t.system_attrs or "requeued_from" in t.user_attrs)
    state_text = ", ".join(f"{k} {v}" for k, v in sorted(by_state.items()))
    lines.append(f"trials by state: {state_text}" + (f" ({retried} retries of stopped workers' trials)" if retried else ""))
    if spare:
        lines.append(f"spare trials (no queued trial was left when a worker asked; ignored): {spare}")
    header = f"{'entry':<24} {'complete':>8} {'running':>8} {'waiting':>8} {'failed':>8} {'of':>4} {'time/trial':>10}"
    lines += ["", header]
    all_durations = [d for t in queued if t.state == TrialState.COMPLETE and (d := _duration_s(t)) is not None]
    overall = sum(all_durations) / len(all_durations) if all_durations else None
    per_entry: dict[str, float | None] = {}
    for e in spec.entries:
        mine = [t for t in queued if t.user_attrs.get("entry") == e.name]
        slots = {s for s, en, _ in planned if en == e.name}
        done_e = {t.user_attrs["slot"] for t in mine if t.state == TrialState.COMPLETE}
        running = sum(t.state == TrialState.RUNNING for t in mine)
        waiting = sum(t.state == TrialState.WAITING for t in mine)
        # a slot failed when its every attempt ended FAIL and none is left in the queue
        live = {t.user_attrs["slot"] for t in mine if t.state in (TrialState.RUNNING, TrialState.WAITING)}
        failed = len(slots - done_e - live)
        durations = [d for t in mine if t.state == TrialState.COMPLETE and (d := _duration_s(t)) is not None]
        per_entry[e.name] = sum(durations) / len(durations) if durations else None
        shown = f"{per_entry[e.name]:.0f} s" if durations else "-"
        lines.append(f"{e.name:<24} {len(done_e):>8} {running:>8} {waiting:>8} {failed:>8} {len(slots):>4} {shown:>10}")
    from agents.study_report import failure_lines

    lines += failure_lines(queued)
    running_now = [t for t in queued if t.state == TrialState.RUNNING]
    if running_now:
        with storage_errors(url):
            ages = _heartbeat_ages(storage)
            study_id = storage.get_study_id_from_name(name)
            lines += ["", "running trials (last heartbeat; a worker's trial is retried after twice its heartbeat):"]
            for t in running_now:
                age = ages.get(storage.get_trial_id_from_study_id_trial_number(study_id, t.number))
                beat = "no heartbeat yet" if age is None else f"last heartbeat {age:.0f} s ago"
                every = t.user_attrs.get("heartbeat_s")
                late = age is not None and every is not None and age > 2 * every
                where = f"{t.user_attrs.get('host', '?')} (pid {t.user_attrs.get('pid', '?')})"
                text = f"  trial {t.number} {t.user_attrs['slot']} on {where}: {beat}" + (f", every {every} s" if every else "")
                lines.append(text + (" - its worker is gone; the next worker retries it" if late else ""))
    lines.append("")
    if overall is None:
        lines.append("mean time per trial: no trial has completed yet")
        return "\n".join(lines)
    lines.append(f"mean time per trial: {overall:.0f} s over {len(all_durations)} complete trials (training + evaluation)")
    guessed = [e for e, v in per_entry.items() if v is None]
    if guessed:
        lines.append(f"(entries with no complete trial yet, counted at the mean: {', '.join(guessed)})")

    def cost(entry: str) -> float:
        value = per_entry.get(entry)
        return overall if value is None else value

    running = by_state.get("RUNNING", 0)
    left = [cost(e) for s, e, _ in planned if s not in done]
    if not left:
        lines.append("time left: none, the study is complete")
    elif running:
        eta = _hours(projection(left, running))
        lines.append(f"time left at the current rate ({running} running trial{'s' if running > 1 else ''}): about {eta}")
    else:
        lines.append(f"time left: {len(left)} trials and no worker running (start one with: python -m agents.study work {name})")
    whole = [cost(e) for _, e, _ in planned]
    lines.append(
        f"the whole study ({len(planned)} trials, {_hours(sum(whole))} of work), one worker per machine: "
        + ", ".join(f"{m} machine{'s' if m > 1 else ''} {_hours(projection(whole, m))}" for m in machines)
    )
    return "\n".join(lines)


# --- ship ---------------------------------------------------------------------------------------------------------


#: the choosing suite's scores a shipped agent's metadata records
PICKED_SCORES = ("acc_reduction", "acc_vs_paper", "friction_vs_paper", "jolts", "added_jolts", "added_failures", "beats_paper")


def sweep_scores(agent: Any, suite: str = "test") -> dict[str, float]:
    """A trial's agent swept over every robustness axis on the sweep's ``suite`` draw
    (``agents.scoring.agent_scores``): axis -> score."""
    from agents.scoring import agent_scores

    return {s["axis"]: float(s["score"]) for s in agent_scores(agent, suite=suite)}


def joint_scores(agent: Any, rigs: int) -> dict[str, float]:
    """A trial's agent on ``rigs`` rigs of the joint-departure draw (``agents.scoring.agent_joint``, test)."""
    from agents.scoring import agent_joint

    return agent_joint(agent, rigs)


def pick(trials: list[Any], entry: str) -> Any | None:
    """The trial of ``entry`` the spec's (choosing) suite picks: among its complete runs, those that beat the paper's
    controller first, then those that add no jolt and no early end (slack cable, end stop) to the paper's
    controller's, then the highest mean RMS acceleration error reduction (the objective)."""
    from agents.study_report import final_by_slot

    done = [t for t in final_by_slot(trials).values() if t.user_attrs.get("entry") == entry and t.state.name == "COMPLETE"]
    if not done:
        return None

    def rank(t: Any) -> tuple[bool, bool, float]:
        # no jolt and no early end that the paper's controller does not have (the corrected rule; a trial scored
        # before the rule counted them: its absolute jolts)
        still = not t.user_attrs.get("added_jolts", t.user_attrs.get("jolts")) and not t.user_attrs.get("added_failures")
        return (t.user_attrs.get("beats_paper", 0.0) > 0 and still, still, t.value)

    return max(done, key=rank)


def ship(
    name: str, storage_url: str | None, names: dict[str, str], directory: Path, *, force: bool = False
) -> list[tuple[str, Any]]:
    """Copy, for each ``entry -> shipped name`` of ``names``, the agent :func:`pick` chooses into ``directory`` in the
    shipped format, with where it came from, why, and the command that trains it again.  Returns (name, trial)."""
    import re

    from agents.pretrained import check_agent_name, load_pretrained, save_pretrained

    url = storage_url or default_storage_url()
    with storage_errors(url):
        study = open_study(name, open_storage(url, existing=True))
        trials = study.get_trials(deepcopy=False)
    spec = spec_of(study)
    unknown = sorted(set(names) - {e.name for e in spec.entries})
    if unknown:
        raise ValueError(f"study {name!r} has no entry {unknown}; entries: {[e.name for e in spec.entries]}")
    chosen = []
    for entry, shipped in names.items():
        trial = pick(trials, entry)
        if trial is None:
            raise ValueError(f"entry {entry!r} of study {name!r} has no complete trial to ship")
        check_agent_name(shipped, directory, force=force)
        chosen.append((entry, shipped, trial))
    out = []
    for entry, shipped, trial in chosen:
        source = load_pretrained(trial.user_attrs["agent"], Path(trial.user_attrs["agent_dir"]))
        meta = dict(source.meta)
        meta["command"] = re.sub(r"--save-as \S+", f"--save-as {shipped}", meta["command"])
        meta["study"] = {
            "name": name,
            "entry": entry,
            "trial": trial.number,
            "seed": trial.user_attrs["seed"],
            "picked": f"on the {spec.suite} suite: of the entry's {len(spec.seeds)} seeds, one that beats the paper's "
            "controller if any, else one that adds no jolt and no early end to the paper's controller's if any, then "
            "the highest mean RMS acceleration error reduction",
            "scores": {k: trial.user_attrs[k] for k in PICKED_SCORES if k in trial.user_attrs},
        }
        save_pretrained(source, shipped, meta, directory, force=force)
        out.append((shipped, trial))
    return out


# --- command line ---------------------------------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m agents.study", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    storage_help = "database URL (default: sqlite:///runs/studies.db under the current directory)"

    p = sub.add_parser("create", help="create a study from a YAML spec and queue its trials")
    p.add_argument("name", help="study name (letters, digits, _ and -)")
    p.add_argument("--spec", type=Path, required=True, help="the study's YAML spec (e.g. agents/studies/algorithms.yml)")
    p.add_argument("--storage", default=None, help=storage_help)

    p = sub.add_parser("work", help="pull and run the study's trials until none is left")
    p.add_argument("name")
    p.add_argument("--storage", default=None, help=storage_help)
    p.add_argument(
        "--heartbeat",
        type=int,
        default=DEFAULT_HEARTBEAT_S,
        help=f"seconds between heartbeats; a trial silent for twice as long is retried (default {DEFAULT_HEARTBEAT_S})",
    )
    p.add_argument("--dir", type=Path, default=None, help="the study's folder for agents and runs (default runs/studies/NAME)")

    p = sub.add_parser("status", help="trials by state and entry, time per trial and time left")
    p.add_argument("name")
    p.add_argument("--storage", default=None, help=storage_help)

    p = sub.add_parser("report", help="results.csv, report.md and figures, aggregated over seeds (rliable)")
    p.add_argument("name")
    p.add_argument("--storage", default=None, help=storage_help)
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--suite", default=None, choices=("validation", "test"),
        help="the spec's suite (default: where choices are made) or its report_suite (e.g. test)",
    )

    p = sub.add_parser("ship", help="copy the agent the choosing suite picks for each entry into the shipped format")
    p.add_argument("name")
    p.add_argument("--storage", default=None, help=storage_help)
    p.add_argument("--as", dest="names", nargs="+", required=True, metavar="ENTRY=NAME",
                   help="the entries to ship and their shipped names, e.g. sac=sac_residual td3=td3_residual")  # fmt: skip
    p.add_argument("--dir", type=Path, default=None, help="where to write them (default: the shipped folder agents/pretrained)")
    p.add_argument("--force", action="store_true", help="replace agents of the same name in --dir")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    _quiet_optuna()
    if args.command == "create":
        if not args.spec.is_file():
            raise ValueError(f"no such spec file: {str(args.spec)!r}")
        spec = load_spec(args.spec)
        url = args.storage or default_storage_url()
        storage = open_storage(url)
        with storage_errors(url):
            create(args.name, spec, storage)
        print(
            f"created study {args.name} in {display_url(url)}: {len(spec.slots())} trials queued "
            f"({len(spec.entries)} entries, seeds {list(spec.seeds)}, suite {spec.suite}); "
            f"run workers with: python -m agents.study work {args.name}"
            + (f" --storage '{display_url(url)}'" if args.storage else "")
        )
        return 0
    if args.command == "work":
        if args.heartbeat < 1:
            raise ValueError(f"--heartbeat {args.heartbeat} must be at least 1 s")
        counts = work(args.name, args.storage, heartbeat=args.heartbeat, directory=args.dir)
        return 1 if counts["stopped"] or counts["missing"] else 0
    if args.command == "status":
        print(status(args.name, args.storage))
        return 0
    if args.command == "ship":
        from agents.pretrained import PRETRAINED_DIR

        pairs = [n.split("=", 1) for n in args.names]
        if any(len(p) != 2 or not all(p) for p in pairs):
            raise ValueError(f"--as takes ENTRY=NAME pairs, got {args.names}")
        for shipped, trial in ship(args.name, args.storage, dict(pairs), args.dir or PRETRAINED_DIR, force=args.force):
            print(f"shipped {shipped}: trial {trial.number} ({trial.user_attrs['slot']})")
        return 0
    from agents.study_report import report

    url = args.storage or default_storage_url()
    for path in report(args.name, open_storage(url, existing=True), args.out, suite=args.suite):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
