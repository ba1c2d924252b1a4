"""The best any controller can do after a force step: the least-squares torque sequence.

    python -m experiments.bound             # the suite's step tests: table, CSV and a figure in results/bound/
    python -m experiments.bound --quick     # two cases, fewer iterations (a smoke run)

A step is unknown until it happens and constant afterwards.  So once the loop has seen it, which is one sample
later, with the command issued then acting one more sample later, the best possible controller is simply the best
*sequence* of commands from that sample on.  :func:`step_bound` finds it on the simulated rig itself: Gauss-Newton
on the commands, with the Jacobian of the sampled acceleration errors taken by finite differences in one call of
the native vector env (one rig per command), each step a bounded linear least-squares problem (the torque limit,
``scipy.optimize.lsq_linear``) and a line search.  The commands before the step are those that hold the payload at
rest, which any controller that holds it must issue.

The bound is computed on the rig without friction (``static_friction = coulomb_friction = 0``; everything else
stays: the elastic cables, the servo lag, the torque limit, the one-sample delay).  Without friction the rig is
linear in the commands as long as the cables stay taut, so the least-squares optimum is the global one: no
controller, with any sensors, gets a lower RMS acceleration error over the window on that rig.  A sequence that
slackens a cable ends the episode (the rig's own termination) and is refused; where the unconstrained optimum
would (the large upward steps: the counterweight cannot be pulled down faster than it falls), the result is the
best sequence found that keeps both cables taut (``slack_limited``): achievable, but not proven optimal.  With
friction the Gauss-Newton steps are less reliable (the friction torque jumps where the pulley stops);
``friction=True`` gives the best sequence it finds, a controller's achievable result rather than a bound.

The error is the one sampled at the loop rate, as in every metric of the comparison (the optimum's commands alternate
for a few samples after the step, which the cables, resonant at 18-28 Hz, filter from the payload).

That optimum knows the rig exactly, which no controller does.  :func:`robust_step_bound` asks what knowing the step
exactly (its size and time, and the static torque that held the payload before it) but not the rig's dynamics is
worth: the single sequence of command changes, least squares over ``ROBUST_PLANTS`` rigs drawn from the training
randomisation (``gc_env.Randomization``, without friction), then applied to the held-out rig.  It is not a bound
(a feedback controller can adapt to the rig it is on, a fixed sequence cannot), but it tells how much of the
optimum's lead over the oracles is knowledge of the particular rig.

It answers how far the oracles are from the limit: on the default rig the paper's ideal torque (the issue's oracle)
takes 74% off the passive error after the 0.286 N downward step, the best sequence 96%.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from scipy.optimize import lsq_linear

import baselines
import gc_env  # noqa: F401  (registers the env ids)
from baselines import labels
from gc_env import PlantParams, Randomization
from gc_env.cli import run_cli, write_csv
from gc_env.constants import BASE_ENV_ID
from gc_env.frequency_response import identification_plant
from gc_env.protocol import evaluation as ev
from gc_env.protocol.cases import base_env

from . import compare as cmp

__all__ = ["ROBUST_PLANTS", "StepBound", "main", "robust_step_bound", "step_bound", "training_plants"]

#: relative changes of the Gauss-Newton step tried by the line search (0: keep the last sequence)
LINE_SEARCH = (1.0, 0.5, 0.25, 0.1, 0.03, 0.0)
#: the step tests drawn (on the nominal plant): the paper's large step, where the oracles come close to the best, and
#: the small downward one, where they do not
PLOTTED = ("step +1.03 N", "step -0.286 N")
#: rigs the plant-robust sequence is fitted on, and the seeds that draw them (apart from the training seeds, below
#: 100000 for the agents, and the suite's, from 100000)
ROBUST_PLANTS = 40
QUICK_PLANTS = 4  # with --quick
ROBUST_SEED = 900_000
#: command perturbation of the finite-difference Jacobian (of the [-1, 1] command, i.e. 1e-5 N m at 0.104 N m)
DELTA = 1e-4


@dataclass
class StepBound:
    """The best command sequence against one step test and what it achieves."""

    rms_acc_error: float  # m/s^2, over the window
    commands: np.ndarray  # (steps,) in [-1, 1]
    acc_error: np.ndarray  # (steps,) m/s^2, the rig's response to ``commands``
    time: np.ndarray  # (steps,) s, end of each control period
    first_free: int  # index of the first command that can depend on the step
    history: list[float]  # RMS over the window after each Gauss-Newton iteration (the first: the initial guess)
    slack_limited: bool  # the last full Gauss-Newton step slackened a cable: the optimum found is a constrained one


def _vec_kwargs(rig: cmp.Case) -> dict[str, Any]:
    """``gym.make_vec`` keyword arguments of native vector envs of ``rig``'s step test (each rig a copy of it)."""
    return dict(
        true_params=rig.true_params,
        scenario=rig.scenario,
        target_gravity=rig.target_gravity,
        max_episode_steps=rig.steps,
        vectorization_mode="vector_entry_point",
    )


def _run(env: Any, commands: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Roll the vector env's rigs (all seeded alike) through their command rows: acceleration errors (n, steps) and
    whether each rig's episode ended early (slack cable, end stop)."""
    n, steps = commands.shape
    env.reset(seed=[seed] * n)
    err = np.empty((n, steps))
    ended = np.zeros(n, dtype=bool)
    actions = commands.astype(np.float32)
    for k in range(steps):
        _, _, terminated, _, info = env.step(actions[:, k : k + 1])
        err[:, k] = info["payload_acc"] - info["ideal_acc"]
        ended |= terminated
    return err, ended


def step_bound(
    case: cmp.Case,
    *,
    friction: bool = False,
    iterations: int = 6,
    initial: Callable[[gym.Env], Any] | None = None,
) -> StepBound:
    """The least-squares command sequence against the step test ``case`` (module docstring).  ``initial`` builds
    the controller whose commands start the search (default: the oracle with cable damping, or, where it ends the
    episode early, the oracle, then the paper's controller)."""
    if case.window is None:
        raise ValueError(f"case {case.name!r} has no metric window: step_bound is for step tests")
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise ValueError(f"iterations={iterations!r} must be a positive integer")
    rig = case if friction else dataclasses.replace(case, true_params=identification_plant(case.true_params))
    env = base_env(rig)
    # the search starts from the first of these that keeps the episode going: where the oracles' near-weightless
    # motion runs into an end stop within the test, the paper's controller may not
    starts = [initial] if initial is not None else [
        lambda e: baselines.OracleController(e, cable_damping=cmp.ORACLE_CABLE_DAMPING),
        baselines.OracleController,
        baselines.PaperController,
    ]  # fmt: skip
    for make in starts:
        traj = ev.rollout(env, make(env), seed=rig.seed)
        if len(traj) == rig.steps:
            break
    else:
        raise RuntimeError(f"every initial controller ended {rig.name!r} early ({traj.termination_reason})")
    commands = traj.action[:, 0].astype(np.float64)
    acting = np.flatnonzero(traj.info["external_force"] != 0.0)
    if acting.size == 0:
        raise ValueError(f"case {case.name!r} applies no force")
    first_free = int(acting[0]) + 1  # the observation after the step's first period shows it; that command is free
    free = np.arange(first_free, rig.steps)
    start, duration = rig.window
    inside = traj.window(start, duration)

    kwargs = _vec_kwargs(rig)
    jacobian_env = gym.make_vec(BASE_ENV_ID, num_envs=free.size + 1, **kwargs)
    search_env = gym.make_vec(BASE_ENV_ID, num_envs=len(LINE_SEARCH), **kwargs)
    alphas = np.asarray(LINE_SEARCH)

    def rms(err: np.ndarray) -> np.ndarray:
        return np.sqrt(np.mean(err[..., inside] ** 2, axis=-1))

    history = []
    for _ in range(iterations):
        rows = np.tile(commands, (free.size + 1, 1))
        rows[np.arange(1, free.size + 1), free] += DELTA
        err, _ = _run(jacobian_env, rows, rig.seed)
        history.append(float(rms(err[0])))
        jac = (err[1:, inside] - err[0, inside]).T / DELTA  # (window samples, free commands)
        lo, hi = -1.0 - commands[free], 1.0 - commands[free]
        step = lsq_linear(jac, -err[0, inside], bounds=(lo, hi)).x
        trials = np.tile(commands, (alphas.size, 1))
        trials[:, free] += alphas[:, None] * step
        trials = np.clip(trials, -1.0, 1.0)
        trial_err, ended = _run(search_env, trials, rig.seed)
        score = np.where(ended, np.inf, rms(trial_err))
        commands = trials[int(np.argmin(score))]
        slack_limited = bool(ended[0])
    final, _ = _run(search_env, np.tile(commands, (alphas.size, 1)), rig.seed)
    history.append(float(rms(final[0])))
    return StepBound(history[-1], commands, final[0], traj.time, first_free, history, slack_limited)


def training_plants(num: int = ROBUST_PLANTS, nominal: PlantParams | None = None) -> list[PlantParams]:
    """``num`` rigs drawn from the default training randomisation around ``nominal`` (seeds from ``ROBUST_SEED``)."""
    nominal = PlantParams() if nominal is None else nominal
    rand = Randomization()
    return [rand.sample(nominal, np.random.default_rng(ROBUST_SEED + k)) for k in range(num)]


@dataclass
class _Rig:
    """One frictionless rig of a step test, held by its own static torque: its holding commands, the free samples and
    the metric window."""

    case: cmp.Case
    hold: np.ndarray  # (steps,) the rig's holding command, in [-1, 1]
    free: np.ndarray  # indices of the commands that can depend on the step
    inside: np.ndarray  # (steps,) bool, the metric window
    kwargs: dict[str, Any]


def _rig(case: cmp.Case, params: PlantParams) -> _Rig:
    rig = dataclasses.replace(case, true_params=identification_plant(params))
    env = base_env(rig)
    traj = ev.rollout(env, baselines.OracleController(env), seed=rig.seed, max_steps=rig.steps)
    env.close()
    time_ = (np.arange(rig.steps) + 1) / rig.true_params.sample_rate
    acting = np.flatnonzero(traj.info["external_force"] != 0.0)
    if acting.size == 0:
        raise ValueError(f"case {case.name!r} applies no force")
    hold = traj.action[0, 0]  # the oracle's first command: the static torque that holds this rig at rest
    start, duration = rig.window
    return _Rig(rig, np.full(rig.steps, float(hold)), np.arange(int(acting[0]) + 1, rig.steps),
                (time_ >= start) & (time_ < start + duration), _vec_kwargs(rig))  # fmt: skip


def _apply(r: _Rig, change: np.ndarray, env: Any) -> tuple[np.ndarray, np.ndarray]:
    """Each row of ``change`` (n, free) on rig ``r``: window errors (n, window) and early ends (n,)."""
    rows = np.tile(r.hold, (change.shape[0], 1))
    rows[:, r.free] = np.clip(rows[:, r.free] + change, -1.0, 1.0)
    err, ended = _run(env, rows, r.case.seed)
    return err[:, r.inside], ended


def robust_step_bound(
    case: cmp.Case,
    plants: Sequence[PlantParams] | None = None,
    *,
    iterations: int = 3,
    relinearize: bool = False,
) -> tuple[np.ndarray, list[float], bool]:
    """The plant-robust sequence against step test ``case`` (module docstring): the command changes after the
    step, relative to each rig's holding command, that minimise the RMS window error summed over ``plants``
    (default :func:`training_plants`) without friction.  Gauss-Newton from the damped oracle's answer on ``case``'s
    rig, with a line search refusing sequences that slacken a cable on any of the rigs.  The Jacobians are taken
    once, at the start (the rigs are nearly linear in the commands: the payload's travel changes the cable
    stiffness a little), unless ``relinearize``, which takes them again at every iteration at ``iterations`` times
    the cost.  Returns the changes (free commands,), the fitted RMS at each iterate and whether the last full step
    slackened a cable (``slack_limited``)."""
    if case.window is None:
        raise ValueError(f"case {case.name!r} has no metric window: robust_step_bound is for step tests")
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise ValueError(f"iterations={iterations!r} must be a positive integer")
    rigs = [_rig(case, p) for p in (training_plants() if plants is None else plants)]
    if len({r.free[0] for r in rigs}) != 1:
        raise ValueError("the step reaches the rigs at different samples")
    nfree = rigs[0].free.size
    lo = np.max([-1.0 - r.hold[r.free] for r in rigs], axis=0)
    hi = np.min([1.0 - r.hold[r.free] for r in rigs], axis=0)
    # the start: the damped oracle's answer on the case's own rig, as a change from its holding command
    own = _rig(case, case.true_params)
    env = base_env(own.case)
    start = ev.rollout(env, baselines.OracleController(env, cable_damping=cmp.ORACLE_CABLE_DAMPING), seed=own.case.seed)
    env.close()
    change = np.zeros(nfree)
    if len(start) == own.case.steps:
        change = np.clip(start.action[own.free, 0] - own.hold[own.free], lo, hi)
    alphas = np.asarray(LINE_SEARCH)
    make = gym.make_vec
    jac_envs = [make(BASE_ENV_ID, num_envs=nfree + 1, **r.kwargs) for r in rigs]
    search = [make(BASE_ENV_ID, num_envs=alphas.size, **r.kwargs) for r in rigs]
    probe = np.tile(change, (nfree + 1, 1))

    def jacobian() -> tuple[np.ndarray, np.ndarray]:
        probe[:] = change
        probe[np.arange(1, nfree + 1), np.arange(nfree)] += DELTA
        blocks, errors = [], []
        for r, e in zip(rigs, jac_envs, strict=True):
            err, _ = _apply(r, probe, e)
            blocks.append((err[1:] - err[0]).T / DELTA)
            errors.append(err[0])
        return np.vstack(blocks), np.concatenate(errors)

    def window_errors() -> np.ndarray:  # the current sequence's errors on every rig, concatenated
        rows = np.tile(change, (alphas.size, 1))
        return np.concatenate([_apply(r, rows, e)[0][0] for r, e in zip(rigs, search, strict=True)])

    history: list[float] = []
    slack_limited = False
    jac, err = jacobian()
    for it in range(iterations):
        if it and relinearize:
            jac, err = jacobian()
        elif it:
            err = window_errors()
        history.append(float(np.sqrt(np.mean(err**2))))
        step = lsq_linear(jac, -err, bounds=(lo - change, hi - change)).x
        trials = change + alphas[:, None] * step
        total = np.zeros(alphas.size)
        ended = np.zeros(alphas.size, dtype=bool)
        for r, e in zip(rigs, search, strict=True):
            window_err, end = _apply(r, trials, e)
            total += np.sum(window_err**2, axis=1)
            ended |= end
        change = trials[int(np.argmin(np.where(ended, np.inf, total)))]
        slack_limited = bool(ended[0])
    history.append(float(np.sqrt(np.mean(window_errors() ** 2))))
    for e in jac_envs + search:
        e.close()
    return change, history, slack_limited


def robust_rms(case: cmp.Case, change: np.ndarray) -> tuple[float, bool]:
    """RMS window error of the plant-robust ``change`` on ``case``'s own rig without friction, and whether a
    cable went slack."""
    r = _rig(case, case.true_params)
    env = gym.make_vec(BASE_ENV_ID, num_envs=1, **r.kwargs)
    err, ended = _apply(r, change[None], env)
    env.close()
    return float(np.sqrt(np.mean(err[0] ** 2))), bool(ended[0])


# --- the command line ---


def _controllers() -> dict[str, Callable[[gym.Env], Any]]:
    return {
        labels.PASSIVE: baselines.PassiveController,
        labels.PAPER: baselines.PaperController,
        labels.ORACLE: baselines.OracleController,
        labels.DAMPED_ORACLE: lambda e: baselines.OracleController(e, cable_damping=cmp.ORACLE_CABLE_DAMPING),
    }


def evaluate(quick: bool = False, progress: bool = True) -> tuple[list[dict[str, Any]], list[tuple[cmp.Case, StepBound]]]:
    """Every step test of the comparison suite: per case a row of the RMS acceleration errors of the classical
    controllers and the oracles on the real rig and of the bound (on the rig without friction, see the module
    docstring), and the case with its :class:`StepBound`."""
    from tqdm.auto import tqdm

    cases = [c for c in cmp.build_suite(quick=quick) if c.window is not None]
    if quick:
        cases = cases[:2]
    rows, bounds = [], []
    robust: dict[tuple[str, float | str], tuple[np.ndarray, list[float], bool]] = {}
    for case in tqdm(cases, desc="step bounds", disable=not progress):
        row: dict[str, Any] = {"case": case.name, "plant": case.plant}
        for name, make in _controllers().items():
            env = base_env(case)
            row[name] = ev.rms_acceleration_error(ev.rollout(env, make(env), seed=case.seed), *case.window)
        frictionless = dataclasses.replace(case, true_params=identification_plant(case.true_params))
        env = base_env(frictionless)
        row["passive, no friction"] = ev.rms_acceleration_error(
            ev.rollout(env, baselines.PassiveController(env), seed=case.seed), *case.window
        )
        bound = step_bound(case, iterations=2 if quick else 6)
        row["bound"] = bound.rms_acc_error
        row["bound slack-limited"] = bound.slack_limited
        key = (case.name, case.target_gravity)
        if key not in robust:  # one fit per step test (started from its first case, the nominal plant's)
            plants = training_plants(QUICK_PLANTS if quick else ROBUST_PLANTS)
            robust[key] = robust_step_bound(case, plants, iterations=1 if quick else 3)
        change, _, limited = robust[key]
        row["unknown plant"], ended = robust_rms(case, change)
        row["unknown plant slack-limited"] = limited or ended
        rows.append(row)
        bounds.append((case, bound))
    return rows, bounds


def reduction_table(rows: list[dict[str, Any]]) -> str:
    """Markdown: per case, each controller's RMS acceleration error reduction against passive on the real rig (the
    bound's too, though it is computed on the rig without friction: the same yardstick for every column)."""
    names = [n for n in _controllers() if n != labels.PASSIVE]
    head = "| case | plant | " + " | ".join(names) + " | unknown plant | bound |\n|---|---|" + "---|" * (len(names) + 2)
    lines = [head]
    for r in rows:
        cells = [f"{100 * (1 - r[n] / r['passive']):.1f}%" for n in names]
        for col in ("unknown plant", "bound"):
            taut = " (taut cables)" if r[f"{col} slack-limited"] else ""
            cells.append(f"{100 * (1 - r[col] / r['passive']):.1f}%{taut}")
        lines.append(f"| {r['case']} | {r['plant']} | " + " | ".join(cells) + " |")
    means = [np.mean([1 - r[n] / r[labels.PASSIVE] for r in rows]) for n in [*names, "unknown plant", "bound"]]
    lines.append("| **mean** | | " + " | ".join(f"**{100 * m:.1f}%**" for m in means) + " |")
    return "\n".join(lines)


def plot_case(case: cmp.Case, bound: StepBound, out: Path) -> Path:
    """The acceleration error and torque command after the step: paper, oracles and the best sequence."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_e, ax_u) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    start = case.window[0]
    for name, make in _controllers().items():
        if name == labels.PASSIVE:
            continue
        env = base_env(case)
        traj = ev.rollout(env, make(env), seed=case.seed)
        ax_e.plot(traj.time, traj.acc_error, lw=1, label=name)
        ax_u.plot(traj.time, traj.action[:, 0], lw=1, label=name)
    ax_e.plot(bound.time, bound.acc_error, "k", lw=1.5, label="best command sequence (no friction)")
    ax_u.plot(bound.time, bound.commands, "k", lw=1.5)
    ax_e.set_ylabel("acceleration error (m/s$^2$)")
    ax_u.set_ylabel("command (x max torque)")
    ax_u.set_xlabel("time (s)")
    ax_e.set_xlim(start - 0.02, start + 0.4)
    ax_e.legend(fontsize=8)
    ax_e.set_title(f"{case.name}, {case.plant} plant: the oracles against the best possible")
    fig.tight_layout()
    name = case.name.replace(" ", "_").replace("+", "p").replace("-", "m")
    path = out / f"bound_{name}_{case.plant.replace(' ', '').replace('#', '')}.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.bound", description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("results/bound"), help="output folder")
    parser.add_argument("--quick", action="store_true", help="two cases, two iterations (a smoke run)")
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    rows, bounds = evaluate(quick=args.quick, progress=not args.no_progress)
    plants = QUICK_PLANTS if args.quick else ROBUST_PLANTS
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "bound.csv")
    table = reduction_table(rows)
    elapsed = time.perf_counter() - t0
    text = (
        "# The best possible after a step, against the oracles\n\n"
        "RMS acceleration error reduction against passive over 1 s after the step (`python -m experiments.bound`, "
        f"{elapsed:.0f} s). The bound is the least-squares command sequence on the rig without friction; *unknown plant* is "
        f"the one sequence fitted on {plants} rigs of the training randomisation (no friction) and applied to the "
        "case's rig: what knowing the step but not the rig is worth.\n\n" + table + "\n"
    )
    (args.out / "summary.md").write_text(text)
    print(text)
    if not args.no_plots:
        for case, bound in bounds:
            if case.plant == "nominal" and case.name in PLOTTED:
                print("figure:", plot_case(case, bound, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
