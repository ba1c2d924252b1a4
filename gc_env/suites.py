"""The evaluation protocol: validation and test suites of held-out cases, per-case metrics, and aggregates that
never drop a case.

    cases = build_suite("validation")            # choose on this
    cases = build_suite("test")                  # report on this; nothing is ever chosen on it
    row = case_metrics(case, rollout(env, controller, seed=case.seed))

Both suites have the same design (the paper's steps of both signs, other amplitudes, slow force ramps for the
apparent static friction, rests for stillness, random robot motion; on the nominal plant and on randomised plants;
lunar gravity; a varying truss share) and differ in their randomised plants, motions and seeds, which come from
disjoint seed ranges (:data:`SUITE_SEEDS`; training uses seeds below 1000, the EvalCallback 10000 on).

Scoring (:func:`score_rows`): every case of a controller counts.  A ramp on which it jolts the payload (moves it
before any force acts, or against the force) or that it cannot score (never broke free, terminated) counts as no
friction reduction at all (the rig's full static friction, or the measured one where higher); an acceleration case
that terminates early (cable slack, end stop) counts as no better than the passive system.  Friction reductions
are against the rig's own static friction (``Case.breakaway_force``).  Each aggregate
(:func:`mean_ci`) says how many cases it rests on, and an interval over fewer than :data:`MIN_INTERVAL_CASES` is
not given.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import evaluation as ev
from . import scenarios as sc
from .params import PlantParams, Randomization

__all__ = [
    "ACC_GROUPS",
    "MIN_INTERVAL_CASES",
    "SUITES",
    "SUITE_SEEDS",
    "Case",
    "Stat",
    "build_suite",
    "case_metrics",
    "held_out_plants",
    "iqm",
    "mean_ci",
    "paired_differences",
    "score_rows",
]

#: first seed of each suite's plants, motions and episodes (the test suite's are fixed: report only on them)
SUITE_SEEDS: dict[str, int] = {"validation": 200_000, "test": 800_000}
#: ``"quick"``: a handful of the validation suite's design for smoke runs (its own seeds, never for choosing)
SUITES = ("validation", "test", "quick")
QUICK_SEED = 600_000
#: below this, seeds belong to training (< 1000) and the EvalCallback (10000 on)
MIN_SUITE_SEED = 100_000

STEP_START = 0.1
STEP_WINDOW = 1.0  # s: metrics of a step test are taken over 1 s after the step
RAMP_RATE = 0.25  # N/s
RAMP_START = 0.5  # s of rest before the ramp: a controller that jolts a resting payload shows it here
RAMP_STEPS = int(6.5 * 230)  # 6.5 s (1.5 N): the passive payload breaks away near 3.3 s, at 1.6x friction near 5 s
REST_STEPS = 3 * 230
#: groups whose cases score the acceleration error (ramps score friction, rests stillness)
ACC_GROUPS = ("step", "random", "lunar", "truss")
#: an aggregate over fewer cases than this is shown as a mean only, without an interval
MIN_INTERVAL_CASES = 5


@dataclass(frozen=True)
class Case:
    """One held-out test: a plant, a scenario and a seed."""

    name: str
    group: str  # "step", "ramp", "rest", "random", "lunar", "truss"
    plant: str  # "nominal" or "held-out #k"
    true_params: PlantParams
    scenario: sc.Scenario
    seed: int
    steps: int = 1150
    window: tuple[float, float] | None = None  # (start, duration) of the metrics, else the whole episode
    target_gravity: float = 0.0

    @property
    def breakaway_force(self) -> float:
        """The rig's static friction as a force at the payload, N (breakaway torque / pulley radius): what a slow
        push must overcome with no compensation and an exactly trimmed counterweight (0.70 N nominal)."""
        return self.true_params.static_friction / self.true_params.pulley_radius


def held_out_plants(n: int, seed: int, nominal: PlantParams | None = None) -> list[PlantParams]:
    """``n`` plants drawn from the training randomisation with seeds no training run or EvalCallback uses."""
    nominal = PlantParams() if nominal is None else nominal
    return [Randomization().sample(nominal, np.random.default_rng(seed + 7919 * k)) for k in range(n)]


def suite_seed(name: str) -> int:
    if name == "quick":
        return QUICK_SEED
    if name not in SUITE_SEEDS:
        raise ValueError(f"suite {name!r} is not one of {', '.join(map(repr, SUITES))}")
    return SUITE_SEEDS[name]


def build_suite(name: str = "validation", seed: int | None = None) -> list[Case]:
    """The cases of suite ``name`` (``"validation"``, ``"test"`` or ``"quick"``).  ``seed`` overrides the suite's
    first seed (at least 100000): a fresh suite of the same design, e.g. to check a result chosen on validation."""
    quick = name == "quick"
    seed = suite_seed(name) if seed is None else seed
    if not isinstance(seed, (int, np.integer)) or seed < MIN_SUITE_SEED:
        raise ValueError(f"seed={seed!r} must be an integer of at least {MIN_SUITE_SEED} (below: training and evaluation seeds)")
    nominal = PlantParams()
    win = (STEP_START, STEP_WINDOW)
    steps = [1.03, -1.03, 0.286, -0.286, 0.6, -0.6] if not quick else [1.03, 0.286]
    cases: list[Case] = []
    case_seed = int(seed)

    def add(name: str, group: str, plant: str, p: PlantParams, scenario: sc.Scenario, **kw: Any) -> None:
        nonlocal case_seed
        case_seed += 1
        cases.append(Case(name, group, plant, p, scenario, case_seed, **kw))

    drawn = held_out_plants(1 if quick else 4, seed=int(seed))
    plants = [("nominal", nominal)] + [(f"held-out #{k + 1}", p) for k, p in enumerate(drawn)]
    for label, p in plants:
        amps = steps if label == "nominal" else ([1.03, -0.286] if not quick else [1.03])
        for a in amps:
            add(f"step {a:+.3g} N", "step", label, p, sc.step(a, start=STEP_START), steps=int(1.2 * 230), window=win)
        for r in [RAMP_RATE, -RAMP_RATE] if not quick else [RAMP_RATE]:
            add(f"ramp {r:+.2g} N/s", "ramp", label, p, sc.ramp(r, start=RAMP_START), steps=RAMP_STEPS)
        add("rest", "rest", label, p, sc.rest(), steps=REST_STEPS)
        for k in range(1 if quick else 2):
            add(f"random motion {k + 1}", "random", label, p, sc.RandomMotion())
    add("lunar random motion", "lunar", "nominal", nominal, sc.RandomMotion(), target_gravity=1.62)
    add("lunar step +1.03 N", "lunar", "nominal", nominal, sc.step(1.03, start=STEP_START), steps=int(1.2 * 230),
        window=win, target_gravity=1.62)  # fmt: skip
    if not quick:
        add("truss share, random motion", "truss", "nominal", nominal, sc.RandomMotion() + sc.truss_share(0.3, 0.15, 2.5))
        add("truss share, rest", "truss", "nominal", nominal, sc.rest() + sc.truss_share(0.3, 0.15, 2.5))
    return cases


def case_metrics(case: Case, traj: ev.Trajectory) -> dict[str, Any]:
    """The raw metrics of one rollout (NaN where the case's group does not measure them; ``note`` says why a
    metric it does measure could not be had)."""
    nan = math.nan
    reason = traj.termination_reason if traj.termination_reason not in (None, "truncated") else ""
    out: dict[str, Any] = {
        "rms_acc_error": nan,
        "peak_vel_error": nan,
        "peak_pos_error": nan,
        "rms_torque": nan,
        "static_friction": nan,
        "jolt": 0,
        "jolt_speed": 0.0,
        "max_speed": nan,
        "drift": nan,
        "terminated": 1 if reason else 0,
        "note": "",
        "breakaway_force": case.breakaway_force,
        "first_motion_force": nan,
    }
    if case.group == "ramp":  # a friction test: once the payload moves, the ideal body runs away
        test = ev.friction_test(traj)
        out.update(static_friction=test.force, jolt=int(test.jolt), jolt_speed=test.jolt_speed)
        out["first_motion_force"] = ev.first_motion_force(traj)  # the former rule, for the protocol's effect only
        out["note"] = "" if test.measured else test.status
        return out
    if case.group == "rest":
        speed = ev.max_speed(traj)
        moved = speed > ev.MOVE_THRESHOLD
        out.update(max_speed=speed, drift=ev.drift(traj), jolt=int(moved), jolt_speed=speed if moved else 0.0)
        out["note"] = "; ".join(
            x for x in ("moved the resting payload" if moved else "", reason and f"terminated: {reason}") if x
        )
        return out
    start, duration = case.window if case.window else (0.0, None)
    out.update(
        rms_acc_error=ev.rms_acceleration_error(traj, start, duration),
        peak_vel_error=ev.peak_velocity_error(traj, start, duration),
        peak_pos_error=ev.peak_position_error(traj, start, duration),
        rms_torque=ev.rms_torque(traj, start, duration),
    )
    if reason:
        out["note"] = f"terminated: {reason}"
    return out


def score_rows(rows: list[dict[str, Any]], reference: str = "passive") -> list[dict[str, Any]]:
    """Add the scored columns to ``rows`` (one per case and controller), in place: ``acc_reduction`` against
    ``reference`` (the passive system) on the same case, ``friction_reduction`` against the rig's static friction
    (``breakaway_force``: the passive system's apparent static friction with an exactly trimmed counterweight;
    a randomised rig's passive trim is off, and its payload may drift by itself), and ``acc_scored`` /
    ``friction_scored``, the values the aggregates use, where a failure is the worst outcome, never a gap:

    * a ramp that jolted, never broke free or terminated before: the rig's full static friction, or the measured
      one where higher (no reduction at all);
    * an acceleration case that terminated early: the reference's error, or the measured one where worse.
    """
    ref = {(r["case"], r["plant"]): r for r in rows if r["controller"] == reference}
    missing = {(r["case"], r["plant"]) for r in rows if r["group"] in ACC_GROUPS} - set(ref)
    if missing:
        raise ValueError(f"score_rows needs the {reference!r} row of every acceleration case; missing: {sorted(missing)[:3]}")
    for r in rows:
        r["acc_scored"] = r["friction_scored"] = r["acc_reduction"] = r["friction_reduction"] = math.nan
        if r["group"] == "ramp":
            full = r["breakaway_force"]
            ok = not r["jolt"] and not math.isnan(r["static_friction"])
            r["friction_scored"] = r["static_friction"] if ok else max(full, np.nan_to_num(r["static_friction"]))
            r["friction_reduction"] = 1.0 - r["friction_scored"] / full
        elif r["group"] in ACC_GROUPS:
            e, e0 = r["rms_acc_error"], ref[(r["case"], r["plant"])]["rms_acc_error"]
            failed = bool(r["terminated"]) or math.isnan(e)
            r["acc_scored"] = (e0 if math.isnan(e) else max(e, e0)) if failed else e
            r["acc_reduction"] = 1.0 - r["acc_scored"] / e0
    return rows


@dataclass(frozen=True)
class Stat:
    """An aggregate over ``n`` cases: the mean and a 95% bootstrap interval (NaN below :data:`MIN_INTERVAL_CASES`
    cases: too few for an interval)."""

    mean: float
    lo: float
    hi: float
    n: int

    def __iter__(self):  # (mean, lo, hi, n) unpacking
        return iter((self.mean, self.lo, self.hi, self.n))

    @property
    def has_interval(self) -> bool:
        return not math.isnan(self.lo)

    def format(self, scale: float = 1.0, digits: int = 3, unit: str = "", signed: bool = False) -> str:
        """``mean [lo, hi] (n=N)``, or ``mean (n=N)`` below :data:`MIN_INTERVAL_CASES` cases; ``n/a`` without."""
        if self.n == 0 or math.isnan(self.mean):
            return "n/a (n=0)"
        f = f"{{:{'+' if signed else ''}.{digits}f}}"
        m = f.format(scale * self.mean) + unit
        if not self.has_interval:
            return f"{m} (n={self.n})"
        return f"{m} [{f.format(scale * self.lo)}, {f.format(scale * self.hi)}] (n={self.n})"


def mean_ci(values: Iterable[float], resamples: int = 2000, seed: int = 0) -> Stat:
    """Mean and 95% bootstrap percentile interval over the cases.  A NaN is refused: scored values never are
    (:func:`score_rows`), and a silently dropped case is what this protocol exists to prevent."""
    x = np.asarray(list(values), dtype=float)
    if np.isnan(x).any():
        raise ValueError(f"mean_ci got {int(np.isnan(x).sum())} NaN of {x.size} values: score the failures first (score_rows)")
    if x.size == 0:
        return Stat(math.nan, math.nan, math.nan, 0)
    m = float(x.mean())
    if x.size < MIN_INTERVAL_CASES:
        return Stat(m, math.nan, math.nan, int(x.size))
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return Stat(m, float(lo), float(hi), int(x.size))


def iqm(values: Iterable[float]) -> float:
    """Interquartile mean: the mean of the middle 50% (25% trimmed from each end, as rliable's
    ``scipy.stats.trim_mean(x, 0.25)``)."""
    from scipy.stats import trim_mean

    x = np.asarray(list(values), dtype=float)
    return float(trim_mean(x, 0.25)) if x.size else math.nan


def paired_differences(
    rows: list[dict[str, Any]], reference: str, controllers: Iterable[str] | None = None
) -> dict[str, dict[str, Stat]]:
    """controller -> {"acc": relative change of the scored RMS acceleration error against ``reference`` on the
    same case, "friction": change of the scored apparent static friction (N)}: paired, so the case-to-case spread
    cancels.  Scored rows only (:func:`score_rows`): a jolt or a failure is counted, not dropped."""
    ref = {(r["case"], r["plant"]): r for r in rows if r["controller"] == reference}
    names = list(dict.fromkeys(r["controller"] for r in rows)) if controllers is None else list(controllers)
    out: dict[str, dict[str, Stat]] = {}
    for name in names:
        if name == reference:
            continue
        acc, fric = [], []
        for r in rows:
            if r["controller"] != name:
                continue
            base = ref[(r["case"], r["plant"])]
            if r["group"] in ACC_GROUPS:
                acc.append(r["acc_scored"] / base["acc_scored"] - 1.0)
            elif r["group"] == "ramp":
                fric.append(r["friction_scored"] - base["friction_scored"])
        out[name] = {"acc": mean_ci(acc), "friction": mean_ci(fric)}
    return out


def select(rows: list[dict[str, Any]], predicate: Callable[[dict[str, Any]], bool]) -> list[dict[str, Any]]:
    return [r for r in rows if predicate(r)]
