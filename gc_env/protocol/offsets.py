"""Offsets the paper's adaptation cannot recover from (section VI), as a case group, and how they are scored.

    cases = offset_cases([PlantParams()] + suites.held_out_plants(4, 200_000), first_seed=300_000)
    row = offset_metrics(case, rollout(env, controller, seed=case.seed))   # env: the case's true plant and scenario

Two kinds of offset, each on every plant given:

* **Trim** (``group="offset"``, ``name="trim ..."``): the counterweight is off from the trim the controller assumes
  (the nominal imbalance ``R g (m1 - m2)`` its offset buffer starts at) so that, with the rig's torque-servo offset,
  the unknown offset is ``k`` times the rig's breakaway torque, ``k`` in :data:`TRIMS` (up to 1.5 either way).
  At rest (no force: beyond 1x the payload starts moving at once)
  and after a balanced push pair at :data:`EVENT_TIME` (the ideal body ends at rest, displaced; the payload must
  come to rest too, with the hidden trim now free to act).
* **Weight change** (``name="weight ..."``): the weight the cable must hold changes by :data:`WEIGHT_CHANGES` N at
  rest at :data:`EVENT_TIME` (:class:`gc_env.sim.scenarios.WeightChange`; the ideal body stays weightless and put).

Every case is scored from the end of its event (``Case.window[0]``: 0 for the trims at rest, whose offset acts from
the start) to the end of the episode: :func:`settle_time`, the time until the payload is at rest again (slower than
:data:`gc_env.protocol.evaluation.MOVE_THRESHOLD` from then to the end), then :func:`rest_drift`, how far it moves after.
The target: at rest again within :data:`SETTLE_TARGET` s, then a drift below :data:`DRIFT_TARGET`.

No force of a case acts in its first :data:`EVENT_TIME` s but the trim at rest's, which acts from the start: a
start-up tare (``baselines.StateDeviationEstimator(tare_time=...)``) shorter than that sees the rig at rest.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gc_env.constants import steps
from gc_env.protocol import evaluation as ev
from gc_env.protocol.cases import REST_STEPS, Case
from gc_env.sim import scenarios as sc
from gc_env.sim.params import PlantParams

__all__ = [
    "DRIFT_TARGET",
    "EVENT_TIME",
    "OFFSET_STEPS",
    "SETTLE_TARGET",
    "TRIMS",
    "WEIGHT_CHANGES",
    "offset_cases",
    "offset_metrics",
    "rest_drift",
    "settle_time",
    "trimmed",
]

#: counterweight trim errors, in breakaway forces of the rig (positive: the counterweight too heavy)
TRIMS = (-1.5, -0.75, 0.75, 1.5)
#: sudden changes of the weight the cable must hold, N (positive: the payload takes on weight)
WEIGHT_CHANGES = (1.0, -1.0)
#: when the events start, s
EVENT_TIME = 1.0
#: the balanced push pair after which a mistrimmed rig must come to rest: +-PUSH N for PUSH_TIME s each
PUSH = 0.5
PUSH_TIME = 0.2
#: 6 s episodes at 230 Hz
OFFSET_STEPS = steps(6.0)
#: the targets: at rest again within 2 s of the event's end, then drifting less than 5 mm
SETTLE_TARGET = 2.0
DRIFT_TARGET = 5e-3


def trimmed(p: PlantParams, k: float, nominal: PlantParams | None = None) -> PlantParams:
    """``p`` with its counterweight changed so that the offset the controller does not know, the torque on the pulley
    at rest under the nominal imbalance command (the counterweight's imbalance against ``nominal``'s, the one the
    controller assumes, plus ``p``'s torque-servo offset), is ``k`` breakaway torques of ``p``:
    ``R g ((m2 - m1) - (m2_n - m1_n)) + servo_offset = k static_friction``."""
    nominal = PlantParams() if nominal is None else nominal
    assumed = (nominal.counterweight_mass - nominal.payload_mass) * nominal.gravity
    target = assumed + (k * p.static_friction - p.servo_offset) / p.pulley_radius
    return p.replace(counterweight_mass=p.payload_mass + target / p.gravity)


def _push_pair(start: float) -> sc.Scenario:
    return sc.step(PUSH, start=start, duration=PUSH_TIME, initial_position=0.0) + sc.step(
        -PUSH, start=start + PUSH_TIME, duration=PUSH_TIME
    )


def offset_cases(nominal_plants: list[PlantParams], first_seed: int) -> list[Case]:
    """The offset case group (module docstring) on each of ``nominal_plants`` (e.g. the nominal rig and a suite's
    held-out plants, labelled ``"nominal"``, ``"held-out #1"``, ... in order), with seeds from ``first_seed + 1``."""
    if not nominal_plants or not all(isinstance(p, PlantParams) for p in nominal_plants):
        raise ValueError("nominal_plants must be a non-empty list of gc_env.PlantParams")
    if isinstance(first_seed, bool) or not isinstance(first_seed, (int, np.integer)) or first_seed < 0:
        raise ValueError(f"first_seed={first_seed!r} must be a non-negative integer")
    cases: list[Case] = []
    seed = int(first_seed)
    duration = OFFSET_STEPS / nominal_plants[0].sample_rate
    for i, p in enumerate(nominal_plants):
        label = "nominal" if i == 0 else f"held-out #{i}"
        plan: list[tuple[str, PlantParams, sc.Scenario, float]] = []
        for k in TRIMS:
            plan.append((f"trim {k:+.2g}x, rest", trimmed(p, k), sc.rest(0.0), 0.0))
            plan.append((f"trim {k:+.2g}x, push pair", trimmed(p, k), _push_pair(EVENT_TIME), EVENT_TIME + 2 * PUSH_TIME))
        for dw in WEIGHT_CHANGES:
            plan.append((f"weight {dw:+.2g} N", p, sc.rest(0.0) + sc.weight_change(dw, EVENT_TIME), EVENT_TIME))
        for name, true, scenario, event_end in plan:
            seed += 1
            window = (event_end, duration - event_end)
            cases.append(Case(name, "offset", label, true, scenario, seed, steps=OFFSET_STEPS, window=window))
    return cases


def settle_time(traj: ev.Trajectory, after: float = 0.0, threshold: float = ev.MOVE_THRESHOLD) -> float:
    """Seconds from ``after`` until the payload is at rest for good: slower than ``threshold`` (m/s) from then to the
    end of the trajectory (0 if it never moves after ``after``; ``inf`` if it still moves at the last sample)."""
    v = np.abs(np.asarray(traj.info["payload_vel"], dtype=float))
    late = traj.time >= after
    if not late.any():
        return math.nan
    moving = np.flatnonzero(late & (v > threshold))
    if moving.size == 0:
        return 0.0
    last = int(moving[-1])
    if last == len(v) - 1:
        return math.inf
    return float(traj.time[last + 1] - after) if traj.time[last + 1] > after else 0.0


def rest_drift(traj: ev.Trajectory, after: float = 0.0, threshold: float = ev.MOVE_THRESHOLD) -> float:
    """How far (m) the payload moves once at rest again (:func:`settle_time`): the largest distance from where it is
    then, to the end; NaN if it never comes to rest."""
    t_rest = settle_time(traj, after, threshold)
    if not math.isfinite(t_rest):
        return math.nan
    z = np.asarray(traj.info["payload_pos"], dtype=float)
    rest = traj.time >= after + t_rest - 1e-12
    zr = z[rest]
    return float(np.max(np.abs(zr - zr[0]))) if zr.size else math.nan


def offset_metrics(case: Case, traj: ev.Trajectory) -> dict[str, Any]:
    """The offset case's scores: ``settle_time`` (s, ``inf``: never at rest again), ``rest_drift`` (m, NaN: never
    at rest), ``met`` (1 if both meet the targets and the episode ran to its end), ``terminated`` and ``note``."""
    after = case.window[0] if case.window else 0.0
    reason = traj.termination_reason if traj.termination_reason not in (None, "truncated") else ""
    t_rest = settle_time(traj, after)
    drift = rest_drift(traj, after)
    met = not reason and t_rest <= SETTLE_TARGET and drift < DRIFT_TARGET
    note = f"terminated: {reason}" if reason else ("never at rest again" if not math.isfinite(t_rest) else "")
    return {"settle_time": t_rest, "rest_drift": drift, "met": int(met), "terminated": int(bool(reason)), "note": note}


#: the low-friction rest group (issue 32): rigs of the training randomisation with their static friction at
#: LOW_FRICTION x nominal, and the offset the controller does not know (counterweight trim plus torque-servo offset)
#: at LOW_FRICTION_TRIMS x their breakaway torque, inside the static friction: a resting payload stays put
#: unless a controller moves it.  Scored as rests: a jolt is a payload faster than MOVE_THRESHOLD.
LOW_FRICTION = (0.3, 0.7)
LOW_FRICTION_TRIMS = (-0.6, -0.3, 0.3, 0.6)
#: rigs of the group per suite
LOW_FRICTION_RIGS = 8


def low_friction_rigs(n: int, seed: int, nominal: PlantParams | None = None) -> list[PlantParams]:
    """``n`` low-friction rigs (:data:`LOW_FRICTION`) drawn with ``seed``, their unknown offset cycling through
    :data:`LOW_FRICTION_TRIMS` breakaway torques (:func:`trimmed`)."""
    from gc_env.sim.params import Randomization

    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n={n!r} must be a positive integer")
    nominal = PlantParams() if nominal is None else nominal
    rng = np.random.default_rng(seed)
    draw = Randomization(friction=LOW_FRICTION)
    return [trimmed(draw.sample(nominal, rng), LOW_FRICTION_TRIMS[k % len(LOW_FRICTION_TRIMS)], nominal) for k in range(n)]


def low_friction_cases(first_seed: int, rigs: int = LOW_FRICTION_RIGS, nominal: PlantParams | None = None) -> list[Case]:
    """The low-friction rest group: one rest (3 s, group ``"low_friction"``, rigs ``"low-friction #k"``) on each of
    :func:`low_friction_rigs` (drawn with ``first_seed``), episode seeds from ``first_seed + 1``."""
    plants = low_friction_rigs(rigs, first_seed, nominal)
    name = "rest, offset inside friction"
    return [
        Case(name, "low_friction", f"low-friction #{k + 1}", p, sc.rest(0.0), first_seed + 1 + k, steps=REST_STEPS)
        for k, p in enumerate(plants)
    ]
