"""Score an agent on an evaluation suite against the paper's controller: the numbers every choice is made on.

    from agents.scoring import score
    s = score(agents.load_pretrained("sac_recommended"), suite="validation")
    s.beats_paper, s.acc_vs_paper, s.friction_vs_paper, s.jolts

Choose on ``suite="validation"``; report on ``"test"`` (``gc_env.protocol.suites``).  The agent is anything with the SB3
``predict`` and the id and kwargs of its env (``env_id`` and ``meta["env_kwargs"]``: :class:`agents.PretrainedAgent`;
or ``env_kwargs``: :class:`LiveAgent` around a model being trained).  Every row comes from one runner,
:func:`case_rows`.  The passive system's and the paper's rows of a suite are computed once per process.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.labels import PAPER, PASSIVE
from gc_env.constants import BASE_ENV_ID
from gc_env.protocol import evaluation as ev
from gc_env.protocol import robustness, stats, suites

__all__ = [
    "LiveAgent", "Score", "agent_maker", "case_rows", "case_vec_env", "classical_maker",
    "classical_rows", "peak_errors", "score",
]  # fmt: skip


def case_vec_env(env_id: str, env_kwargs: dict[str, Any], cases: list[suites.Case]) -> gym.vector.VectorEnv:
    """One native vector env of ``env_id`` (with the agent's or controller's ``env_kwargs``) holding ``cases``, one
    rig each: their true plants and their target gravities (one per rig).  Scenarios and seeds are given at reset
    (:func:`case_rows`)."""
    import gc_env  # noqa: F401  (registers the envs)

    models = {c.model for c in cases}
    if len(models) != 1:
        raise ValueError("one vector env runs controllers designed on one model: these cases have several")
    model = {} if cases[0].model is None else {"params": cases[0].model}
    kwargs = {**env_kwargs, "randomize": False, "true_params": [c.true_params for c in cases],
              "target_gravity": [c.target_gravity for c in cases], "max_episode_steps": None, **model}  # fmt: skip
    return gym.make_vec(env_id, num_envs=len(cases), vectorization_mode="vector_entry_point", **kwargs)


#: episodes this short (control steps: the 1.2 s step tests) are batched apart from the longer ones
SHORT_EPISODE = 300


def case_rows(
    cases: list[suites.Case], name: str, kind: str, make: Any, keep: Any = None, metrics: Any = suites.case_metrics,
    trace_key: Any = None,
) -> tuple[list[dict[str, Any]], dict[Any, ev.Trajectory]]:
    """One controller on every case, the one runner of the evaluation: its raw rows, in the order of ``cases``, and
    the trajectories of the cases ``keep(case)`` selects.  ``make(cases) -> (vector env, policy)``
    (:func:`classical_maker`, :func:`agent_maker`); the cases run in two batches, the short and the long episodes,
    each of every gravity (each episode ends at its own step; a rig past its end runs on, ignored).  A case's row is
    the same, bit for bit, alone (a batch of one) or in any batch.  ``metrics(case, trajectory)`` makes a row's
    numbers (default ``gc_env.protocol.suites.case_metrics``); ``trace_key(i, case)`` the key of case ``i``'s kept
    trajectory (default ``(case.name, name)``; cases of several suites share names)."""
    groups: dict[bool, list[int]] = {}
    for i, case in enumerate(cases):  # short episodes (steps) apart from long ones: fewer batch steps, little padding
        groups.setdefault(case.steps <= SHORT_EPISODE, []).append(i)
    rows: list[dict[str, Any] | None] = [None] * len(cases)
    kept = {}
    for index in groups.values():
        batch = [cases[i] for i in index]
        env, policy = make(batch)
        trajs = ev.rollout_batch(env, policy, seeds=[c.seed for c in batch], steps=[c.steps for c in batch],
                                 options={"scenarios": [c.scenario for c in batch]})  # fmt: skip
        env.close()
        for i, case, traj in zip(index, batch, trajs, strict=True):
            rows[i] = {"case": case.name, "group": case.group, "plant": case.plant, "controller": name, "kind": kind,
                       **metrics(case, traj)}  # fmt: skip
            if keep is not None and keep(case):
                kept[(case.name, name) if trace_key is None else trace_key(i, case)] = traj
    return [r for r in rows if r is not None], kept


def classical_maker(cls: type, **kwargs: Any) -> Any:
    """``make(cases) -> (vector env, cls(env, **kwargs))`` of a classical controller (or an oracle), for
    :func:`case_rows`."""

    def make(cases: list[suites.Case]) -> tuple[gym.vector.VectorEnv, Any]:
        env = case_vec_env(BASE_ENV_ID, {}, cases)
        return env, cls(env, **kwargs)

    return make


def agent_maker(agent: Any) -> Any:
    """``make(cases) -> (vector env, agent)`` of an agent: its own env (``env_id`` and kwargs), batched, for
    :func:`case_rows`."""

    def make(cases: list[suites.Case]) -> tuple[gym.vector.VectorEnv, Any]:
        kwargs = agent.meta.get("env_kwargs", {}) if hasattr(agent, "meta") else agent.env_kwargs
        return case_vec_env(agent.env_id, dict(kwargs), cases), agent

    return make


@contextmanager
def one_torch_thread() -> Iterator[None]:
    """Torch on one thread while an agent is scored, then as it was.  The agents' small MLPs on a batch of a suite's
    cases are fastest on one thread; on a busy machine torch's default (one thread per core) waits on the others
    and made ``score(agent, "quick")`` several times slower.  (The main job's workers set one thread for good.)"""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


_CLASSICAL: dict[tuple[str, int | None], list[dict[str, Any]]] = {}


def classical_rows(suite: str, seed: int | None = None) -> list[dict[str, Any]]:
    """The passive system's and the paper controller's raw rows on the suite (deterministic; cached)."""
    import baselines

    key = (suite, seed)
    if key not in _CLASSICAL:
        cases = suites.build_suite(suite, seed)
        rows: list[dict[str, Any]] = []
        for name, cls in ((PASSIVE, baselines.PassiveController), (PAPER, baselines.PaperController)):
            rows += case_rows(cases, name, "classical", classical_maker(cls))[0]
        _CLASSICAL[key] = rows
    return [dict(r) for r in _CLASSICAL[key]]


@dataclass
class LiveAgent:
    """A model being trained (anything with ``predict``) and the env id and kwargs it trains on, scored as a
    shipped agent would be."""

    model: Any
    env_id: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def make_env(self, **overrides: Any) -> gym.Env:
        import gc_env  # noqa: F401

        return gym.make(self.env_id, **{**self.env_kwargs, **overrides})

    def reset(self) -> None:
        pass

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        from agents.pretrained import batch_invariant_predict

        return batch_invariant_predict(self.model, observation, state, episode_start, deterministic)


@dataclass
class Score:
    """An agent on a suite.  ``acc_vs_paper``: relative change of the RMS acceleration error against the paper's
    controller, case by case; ``friction_vs_paper``: change of the apparent static friction, N (both negative is
    better, failures scored as the worst outcome); ``jolts``: ramps and rests on which it moved the payload by
    itself (a rest on which it moved the payload is one); ``position_vs_paper``: relative change of the peak position
    error; ``beats_paper``: :func:`gc_env.protocol.suites.better_than` (the rig-level intervals of the acceleration error and
    the static friction below zero, the position error's not above it, no jolt or rest motion on any rig where the
    paper's controller holds the payload still, and on every other rig no more jolt cases than the paper's:
    ``added_jolts``, :func:`gc_env.protocol.suites.added_jolts`; ``jolts`` stays the absolute count; and no case
    ended early where the paper's controller runs to the end: ``added_failures``).  Every interval
    resamples rigs."""

    name: str
    suite: str
    acc_vs_paper: stats.Stat
    friction_vs_paper: stats.Stat
    position_vs_paper: stats.Stat
    acc_reduction: stats.Stat
    friction_reduction: stats.Stat
    jolts: int
    jolt_cases: int
    failures: int
    rows: list[dict[str, Any]]

    @property
    def added_jolts(self) -> int:
        """The jolts the corrected rule counts (:func:`gc_env.protocol.suites.added_jolts` against the paper's controller)."""
        return suites.added_jolts(self.rows, self.name, PAPER)

    @property
    def added_failures(self) -> int:
        """The cases it ended early where the paper's controller ran to the end
        (:func:`gc_env.protocol.suites.added_failures`)."""
        return suites.added_failures(self.rows, self.name, PAPER)

    @property
    def beats_paper(self) -> bool:
        return suites.better_than(
            {"acc": self.acc_vs_paper, "friction": self.friction_vs_paper, "position": self.position_vs_paper},
            self.added_jolts,
            self.added_failures,
        )

    @property
    def verdict(self) -> Any:
        """:func:`gc_env.protocol.verdicts.verdict`: :attr:`beats_paper` with the reasons of a no (each failed criterion and
        its figure); ``s.verdict.text()`` prints ``"yes"`` or ``"no: ..."``."""
        from gc_env.protocol import verdicts

        paired = {"acc": self.acc_vs_paper, "friction": self.friction_vs_paper, "position": self.position_vs_paper}
        return verdicts.verdict(paired, self.added_jolts, added_failures=self.added_failures)

    @property
    def metrics(self) -> dict[str, float]:
        """A flat dict of floats (e.g. for an Optuna trial's user attributes)."""
        own = [r for r in self.rows if r["controller"] == self.name]
        acc = [r for r in own if r["group"] in suites.ACC_GROUPS]
        held = [r["acc_reduction"] for r in acc if r["plant"].startswith("held-out")]
        out: dict[str, float] = {}
        for key, stat in (("acc_vs_paper", self.acc_vs_paper), ("friction_vs_paper", self.friction_vs_paper),
                          ("position_vs_paper", self.position_vs_paper), ("acc_reduction", self.acc_reduction),
                          ("friction_reduction", self.friction_reduction)):  # fmt: skip
            out[key], out[f"{key}_lo"], out[f"{key}_hi"], out[f"{key}_n"] = stat.mean, stat.lo, stat.hi, float(stat.n)
        out["acc_reduction_iqm"] = stats.iqm(r["acc_reduction"] for r in acc)
        out["acc_reduction_held_out"] = float(np.mean(held)) if held else math.nan
        out["rms_acc_error"] = float(np.mean([r["acc_scored"] for r in acc])) if acc else math.nan
        out["static_friction"] = float(np.mean([r["friction_scored"] for r in own if r["group"] == "ramp"] or [math.nan]))
        out.update(peak_errors(self.rows, self.name))
        out["rest_max_speed"] = float(np.nanmax([r["max_speed"] for r in own if r["group"] == "rest"] or [math.nan]))
        out["jolts"], out["failures"], out["beats_paper"] = float(self.jolts), float(self.failures), float(self.beats_paper)
        out["added_jolts"] = float(self.added_jolts)
        out["added_failures"] = float(self.added_failures)
        return out


def peak_errors(rows: list[dict[str, Any]], controller: str) -> dict[str, float]:
    """``controller``'s largest peak velocity and position errors over its acceleration cases among ``rows``
    (NaN where it has none)."""
    acc = [r for r in rows if r["controller"] == controller and r["group"] in suites.ACC_GROUPS]
    return {key: float(np.nanmax([r[key] for r in acc] or [math.nan])) for key in ("peak_vel_error", "peak_pos_error")}


def score(agent: Any, suite: str = "validation", *, seed: int | None = None, name: str | None = None) -> Score:
    """Roll ``agent`` out on every case of ``suite`` and score it against the paper's controller (see
    :class:`Score`)."""
    name = name or getattr(agent, "name", None) or "agent"
    if name in (PASSIVE, PAPER):
        raise ValueError(f"name={name!r} is taken by a reference controller")
    cases = suites.build_suite(suite, seed)
    with one_torch_thread():
        own, _ = case_rows(cases, name, "agent", agent_maker(agent))
        rows = suites.score_rows(classical_rows(suite, seed) + own)
    mine = [r for r in rows if r["controller"] == name]
    paired = suites.paired_differences(rows, PAPER, [name])[name]
    return Score(
        name=name,
        suite=suite,
        acc_vs_paper=paired["acc"],
        friction_vs_paper=paired["friction"],
        position_vs_paper=paired["position"],
        acc_reduction=suites.rig_mean(mine, "acc_reduction", lambda r: r["group"] in suites.ACC_GROUPS),
        friction_reduction=suites.rig_mean(mine, "friction_reduction", lambda r: r["group"] == "ramp"),
        jolts=sum(int(r["jolt"]) for r in mine),
        jolt_cases=sum(1 for r in mine if r["group"] in suites.JOLT_GROUPS),
        failures=sum(1 for r in mine if r["note"]),
        rows=rows,
    )


def agent_scores(
    agent: Any,
    axes: tuple[robustness.Axis, ...] = robustness.AXES,
    rigs: int = robustness.RIGS,
    name: str = "agent",
    suite: str = "test",
) -> list[dict[str, Any]]:
    """The sweep of one agent (``make_env`` and ``predict``, e.g. a study trial's), beside the passive system its
    reductions are against, run in this process: its :func:`gc_env.protocol.robustness.score_axis` row for every axis,
    on the sweep's ``suite`` draw (``"validation"`` to choose, ``"test"`` to report)."""
    import baselines

    cases = robustness.build_cases(axes, rigs, robustness.sweep_seed(suite))
    rows = case_rows(cases, PASSIVE, "classical", classical_maker(baselines.PassiveController),
                                metrics=robustness.case_metrics)[0]  # fmt: skip
    rows += case_rows(cases, name, "agent", agent_maker(agent), metrics=robustness.case_metrics)[0]
    suites.score_rows(rows)
    robustness.label_rows(rows, axes)
    points = robustness.point_table(rows, axes)
    return [robustness.score_axis(points, a, name) for a in axes]


def agent_joint(agent: Any, rigs: int, suite: str = "test", name: str = "agent") -> dict[str, float]:
    """The joint draw (:func:`gc_env.protocol.robustness.build_joint_cases`) of one agent beside the passive system
    and the paper's controller, run in this process: the agent's ``joint_table`` row's failures, jolts, rest motions
    and reductions, and the paper's on the same rigs (``paper_*``)."""
    import baselines

    cases = robustness.build_joint_cases(rigs, suite)
    rows = []
    for label, cls in ((PASSIVE, baselines.PassiveController), (PAPER, baselines.PaperController)):
        rows += case_rows(cases, label, "classical", classical_maker(cls), metrics=robustness.case_metrics)[0]
    rows += case_rows(cases, name, "agent", agent_maker(agent), metrics=robustness.case_metrics)[0]
    suites.score_rows(rows)
    table = {r["controller"]: r for r in robustness.joint_table(rows)}
    mine, paper = table[name], table[PAPER]
    keys = ("failures", "jolts", "rest_motion", "acc_reduction", "step_reduction", "friction_reduction")
    return {**{k: float(mine[k]) for k in keys}, **{f"paper_{k}": float(paper[k]) for k in keys}}
