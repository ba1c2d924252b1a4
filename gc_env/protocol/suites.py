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
from dataclasses import replace
from typing import Any

import numpy as np

from gc_env.constants import steps
from gc_env.protocol import evaluation as ev
from gc_env.protocol import verdicts
from gc_env.protocol.cases import RAMP_STEPS, REST_STEPS, STEP_STEPS, Case
from gc_env.protocol.offsets import low_friction_cases, offset_cases, offset_metrics
from gc_env.protocol.stats import MIN_INTERVAL_CASES, Stat, iqm, mean_ci
from gc_env.sim import scenarios as sc
from gc_env.sim.params import PlantParams, Randomization

__all__ = [
    "ACC_GROUPS",
    "JOLT_GROUPS",
    "MIN_INTERVAL_CASES",
    "SUITES",
    "SUITE_SEEDS",
    "Case",
    "Stat",
    "added_jolts",
    "better_than",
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
#: groups whose cases score the acceleration error (ramps score friction, rests stillness)
ACC_GROUPS = ("step", "random", "lunar", "truss")
#: groups whose cases count jolts: the ramps, the rests and the low-friction rests (gc_env.protocol.offsets.low_friction_cases)
JOLT_GROUPS = ("ramp", "rest", "low_friction")
#: the peak errors a failed case scores where neither it nor the reference measured one: the end stops' span (m),
#: and the speed a payload reaches falling that far under the push of a large step (m/s)
WORST_POSITION_ERROR = 2 * PlantParams().half_stroke
WORST_VELOCITY_ERROR = 1.0
#: the most held-out rigs a suite can have (their seeds stay inside the suite's own range)
MAX_RIGS = 500  # case seeds then stay below the second rig's plant seed (seed + 7919)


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


#: the rigs (the nominal one first, then the first held-out ones) that also get the offset group (gc_env.protocol.offsets:
#: counterweight trims up to 1.5x the static friction either way, sudden weight changes of 1 N at rest)
OFFSET_RIGS = 5
#: the offset group's case seeds start here past the suite's first seed (beyond the other cases' at MAX_RIGS rigs)
OFFSET_SEED = 5000
#: the low-friction rest group's rig draw and case seeds start here past the suite's first seed (after the offset
#: group's)
LOW_FRICTION_SEED = 6000
#: held-out rigs per suite (``build_suite(rigs=...)``, ``compare --rigs``): enough that no single rig decides a result
RIGS = 40
QUICK_RIGS = 2
#: the quick suite's force ramps (N/s): four times the suites' rate, so that a ramp reaches 2 N in 2 s and the
#: smoke run stays short (a smoke figure: it does not compare with the suites' 0.25 N/s ramps)
QUICK_RAMP_RATE = 1.0
#: the quick suite's ramps, rests and random motions: 2.5 s (0.5 s at rest, then 2 s), the longest episode it has
QUICK_LONG_STEPS = steps(2.5)
#: the held-out rigs (after the nominal one) that also get the lunar-gravity and truss-share cases
GRAVITY_RIGS = 2


def build_suite(
    name: str = "validation",
    seed: int | None = None,
    rigs: int | None = None,
    nominal: PlantParams | None = None,
    low_friction: bool = True,
) -> list[Case]:
    """The cases of suite ``name`` (``"validation"``, ``"test"`` or ``"quick"``).  ``seed`` overrides the suite's
    first seed (at least 100000): a fresh suite of the same design, e.g. to check a result chosen on validation.
    ``rigs``: the held-out rigs drawn from the training randomisation (default :data:`RIGS`, quick
    :data:`QUICK_RIGS`), besides the nominal one.  ``nominal``: the rig the suite is built around (default: the
    paper's, Table 2), e.g. one identified from a log (``gc_env.identify``); the held-out rigs are drawn around it,
    and the controllers are designed on it (``Case.model``).

    Every rig gets the cases that tell the story: steps of both signs and two amplitudes (the paper's 1.03 N and
    0.286 N) and a third amplitude (0.6 N, its sign alternating from rig to rig), slow force ramps both ways, a rest
    and random robot motion.  The nominal rig has both signs of every amplitude and two random motions; it and the
    first :data:`GRAVITY_RIGS` held-out rigs also run lunar gravity and a varying truss share, and the first
    :data:`OFFSET_RIGS` rigs the offset group (``gc_env.protocol.offsets``: the counterweight's trim off by up to 1.5x the rig's
    static friction either way, a sudden weight change of 1 N at rest; scored by the time until the payload is at
    rest again and its drift after).  Last, unless ``low_friction=False``, the low-friction rest group
    (``gc_env.protocol.offsets.low_friction_cases``: 8 rigs at 0.3-0.7x static friction whose trim and servo offsets are
    inside it, resting, unforced; scored for rest motion as the rests are), on rigs of its own.

    The quick suite (``name="quick"``) is a smoke run, small so that a run takes seconds: on each rig two steps,
    one ramp at :data:`QUICK_RAMP_RATE` (its sign alternating), a rest and a random motion, none longer than
    :data:`QUICK_LONG_STEPS` steps, all at earth gravity (one batch of short and one of long episodes per
    controller); its figures are for checking that things run, not for comparing with the suites'."""
    quick = name == "quick"
    seed = suite_seed(name) if seed is None else seed
    if not isinstance(seed, (int, np.integer)) or seed < MIN_SUITE_SEED:
        raise ValueError(f"seed={seed!r} must be an integer of at least {MIN_SUITE_SEED} (below: training and evaluation seeds)")
    rigs = (QUICK_RIGS if quick else RIGS) if rigs is None else rigs
    if isinstance(rigs, bool) or not isinstance(rigs, (int, np.integer)) or not 1 <= rigs <= MAX_RIGS:
        raise ValueError(f"rigs={rigs!r} must be an integer in [1, {MAX_RIGS}]")
    model = nominal
    nominal = PlantParams() if nominal is None else nominal
    if nominal.sample_rate != PlantParams().sample_rate:
        raise ValueError(f"nominal: the suites' cases are laid out at {PlantParams().sample_rate:g} Hz, not "
                         f"{nominal.sample_rate:g} Hz")  # fmt: skip
    win = (STEP_START, STEP_WINDOW)
    cases: list[Case] = []
    case_seed = int(seed)

    def add(name: str, group: str, plant: str, p: PlantParams, scenario: sc.Scenario, **kw: Any) -> None:
        nonlocal case_seed
        case_seed += 1
        cases.append(Case(name, group, plant, p, scenario, case_seed, model=model, **kw))

    def step(label: str, p: PlantParams, a: float, **kw: Any) -> None:
        add(f"step {a:+.3g} N", "step", label, p, sc.step(a, start=STEP_START), steps=STEP_STEPS, window=win, **kw)

    drawn = held_out_plants(int(rigs), seed=int(seed), nominal=nominal)
    plants = [("nominal", nominal)] + [(f"held-out #{k + 1}", p) for k, p in enumerate(drawn)]
    if quick:
        for k, (label, p) in enumerate(plants):
            for a in [1.03, 0.286] if k == 0 else [1.03, -0.286]:
                step(label, p, a)
            rate = QUICK_RAMP_RATE if k % 2 == 0 else -QUICK_RAMP_RATE
            add(f"ramp {rate:+.2g} N/s", "ramp", label, p, sc.ramp(rate, start=RAMP_START), steps=QUICK_LONG_STEPS)
            add("rest", "rest", label, p, sc.rest(), steps=QUICK_LONG_STEPS)
            add("random motion 1", "random", label, p, sc.RandomMotion(), steps=QUICK_LONG_STEPS)
        return cases
    for k, (label, p) in enumerate(plants):
        if k == 0:
            amps = [1.03, -1.03, 0.286, -0.286, 0.6, -0.6]
        else:
            amps = [1.03, -1.03, 0.286, -0.286, 0.6 if k % 2 else -0.6]
        for a in amps:
            step(label, p, a)
        for r in [RAMP_RATE, -RAMP_RATE]:
            add(f"ramp {r:+.2g} N/s", "ramp", label, p, sc.ramp(r, start=RAMP_START), steps=RAMP_STEPS)
        add("rest", "rest", label, p, sc.rest(), steps=REST_STEPS)
        for j in range(2 if k == 0 else 1):
            add(f"random motion {j + 1}", "random", label, p, sc.RandomMotion())
        if k <= GRAVITY_RIGS:
            add("lunar random motion", "lunar", label, p, sc.RandomMotion(), target_gravity=1.62)
            step(label, p, 1.03, target_gravity=1.62)
            cases[-1] = replace(cases[-1], name="lunar step +1.03 N", group="lunar")
            if not quick:
                add("truss share, random motion", "truss", label, p, sc.RandomMotion() + sc.truss_share(0.3, 0.15, 2.5))
                add("truss share, rest", "truss", label, p, sc.rest() + sc.truss_share(0.3, 0.15, 2.5))
    if not quick:
        shared = [p for _, p in plants[:OFFSET_RIGS]]
        cases += [replace(c, model=model) for c in offset_cases(shared, first_seed=int(seed) + OFFSET_SEED)]
        if low_friction:  # last, so that every other case keeps its seed and its row
            lf = low_friction_cases(int(seed) + LOW_FRICTION_SEED, nominal=nominal)
            cases += [replace(c, model=model) for c in lf]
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
        "settle_time": nan,
        "rest_drift": nan,
        "met": nan,
        "ended_after_window": "",
    }
    if case.group == "ramp":  # a friction test: once the payload moves, the ideal body runs away
        test = ev.friction_test(traj)
        out.update(static_friction=test.force, jolt=int(test.jolt), jolt_speed=test.jolt_speed)
        out["first_motion_force"] = ev.first_motion_force(traj)  # the former rule, for the protocol's effect only
        out["note"] = "" if test.measured else test.status
        return out
    if case.group == "offset":
        out.update(offset_metrics(case, traj))
        out["jolt"] = 0  # the offset moves the payload, not the controller: scored by settling and drift instead
        return out
    if case.group in ("rest", "low_friction"):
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
    half_sample = 0.5 / case.true_params.sample_rate
    if reason and duration is not None and len(traj) and traj.time[-1] >= start + duration - half_sample:
        # ended after its metric window (a payload tracking the ideal body under a constant push reaches the end
        # stop when the ideal body does): the window was measured in full, so this is no failure
        out["terminated"] = 0
        out["ended_after_window"] = reason
        return out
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

    ``vel_scored`` / ``pos_scored``: the peak velocity and position errors of an acceleration case (the rest of the
    state deviation the paper's objective weighs), a failure scored as the reference's, or the measured one where
    worse (:data:`WORST_POSITION_ERROR` / :data:`WORST_VELOCITY_ERROR` where neither was measured).
    """
    ref = {(r["case"], r["plant"]): r for r in rows if r["controller"] == reference}
    missing = {(r["case"], r["plant"]) for r in rows if r["group"] in ACC_GROUPS} - set(ref)
    if missing:
        raise ValueError(f"score_rows needs the {reference!r} row of every acceleration case; missing: {sorted(missing)[:3]}")
    for r in rows:
        r["acc_scored"] = r["friction_scored"] = r["acc_reduction"] = r["friction_reduction"] = math.nan
        r["vel_scored"] = r["pos_scored"] = math.nan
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
            base = ref[(r["case"], r["plant"])]
            for key, scored, worst in (("peak_vel_error", "vel_scored", WORST_VELOCITY_ERROR),
                                       ("peak_pos_error", "pos_scored", WORST_POSITION_ERROR)):  # fmt: skip
                v, v0 = r.get(key, math.nan), base.get(key, math.nan)
                if failed or math.isnan(v):
                    known = [x for x in (v, v0) if not math.isnan(x)]
                    v = max(known) if known else worst
                r[scored] = v
    return rows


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
        acc, fric, pos = [], [], []
        for r in rows:
            if r["controller"] != name:
                continue
            base = ref[(r["case"], r["plant"])]
            if r["group"] in ACC_GROUPS:
                acc.append((r["acc_scored"] / base["acc_scored"] - 1.0, r["plant"]))
                pos.append((r["pos_scored"] / base["pos_scored"] - 1.0, r["plant"]))
            elif r["group"] == "ramp":
                fric.append((r["friction_scored"] - base["friction_scored"], r["plant"]))
        out[name] = {key: mean_ci((v for v, _ in pairs), rigs=[p for _, p in pairs])
                     for key, pairs in (("acc", acc), ("friction", fric), ("position", pos))}  # fmt: skip
    return out


def judge(rows: list[dict[str, Any]], paired: dict[str, Stat], controller: str, reference: str) -> Any:
    """:func:`gc_env.protocol.verdicts.verdict` of ``controller`` against ``reference`` on ``rows``: its paired
    changes, the jolts (:func:`added_jolts`) and the early ends (:func:`added_failures`) it adds."""
    return verdicts.verdict(paired, added_jolts(rows, controller, reference),
                            added_failures=added_failures(rows, controller, reference))  # fmt: skip


def rig_mean(rows: list[dict[str, Any]], key: str, where: Callable[[dict[str, Any]], bool] = lambda r: True) -> Stat:
    """:func:`mean_ci` of ``key`` over the ``rows`` that ``where`` selects, resampling their rigs."""
    chosen = [r for r in rows if where(r)]
    return mean_ci((r[key] for r in chosen), rigs=[r["plant"] for r in chosen])


def added_jolts(rows: list[dict[str, Any]], controller: str, reference: str) -> int:
    """The jolt cases (ramps and rests on which it moved the payload itself, rest motion included) of ``controller``
    that the corrected "better than the paper" rule counts against it: every one on a rig where ``reference`` (the
    paper's controller) holds the payload still in every case, and on each other rig those beyond the reference's
    own count there.  A rig whose trim is off by more than its static friction, where the paper's controller moves
    the payload itself, then counts only what a controller adds."""
    own: dict[str, int] = {}
    ref: dict[str, int] = {}
    for r in rows:
        if r["controller"] == controller and r["jolt"]:
            own[r["plant"]] = own.get(r["plant"], 0) + 1
        elif r["controller"] == reference and r["jolt"]:
            ref[r["plant"]] = ref.get(r["plant"], 0) + 1
    return sum(n if rig not in ref else max(0, n - ref[rig]) for rig, n in own.items())


def _failed(row: dict[str, Any]) -> bool:
    return bool(row["terminated"]) and row["terminated"] not in ("False", "0")


def added_failures(rows: list[dict[str, Any]], controller: str, reference: str) -> int:
    """The cases on which ``controller``'s episode ended early (a slack cable or an end stop) and ``reference``'s
    (the paper's controller's) ran to its end: the safety rule's count (no controller may slacken a cable the
    paper's controller keeps taut)."""
    ended = {(r["case"], r["plant"]) for r in rows if r["controller"] == reference and _failed(r)}
    return sum(1 for r in rows if r["controller"] == controller and _failed(r) and (r["case"], r["plant"]) not in ended)


def better_than(paired: dict[str, Stat], jolts: int, failures: int = 0) -> bool:
    """ "Better than the paper": the rig-level intervals of the paired change of the RMS acceleration error and of the
    apparent static friction both below zero, the peak position error's not above zero (no worse on position), no
    jolt the paper's controller does not make (``jolts``: :func:`added_jolts`, no jolt and no motion at rest on
    any rig where the paper's controller holds the payload still, and on every other rig no more jolt cases than
    the paper's), and no episode ended early (a slack cable, an end stop) where the paper's ran to its end
    (``failures``: :func:`added_failures`)."""
    acc, fric, pos = paired["acc"], paired["friction"], paired.get("position")
    return (
        jolts == 0
        and failures == 0
        and acc.has_interval
        and fric.has_interval
        and acc.hi < 0
        and fric.hi < 0
        and (pos is None or not pos.has_interval or pos.lo <= 0)
    )
