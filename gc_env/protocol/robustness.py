"""The robustness sweep's core: the axes along which a rig departs from its model, the cases of a point, and the
score (the command, its figures and its parallel run are ``experiments.robustness``; a study's workers sweep a
trial's agent with :func:`agents.scoring.agent_scores`).

An axis is a name, its values and a way to change the true parameters (:data:`AXES`, the one table the sweep, the
docs and the tests read): ``scale`` multiplies the rig's own value, ``offset`` adds to it, ``set`` replaces it.
Every point (axis, value) is measured on the same rigs drawn from the training randomisation, each with
:data:`CASES`, so that at the nominal value a point is those rigs as they are.  The **robustness score** of a
controller on an axis is the share of the axis's values at which it has no failure (a case ended early, or a
diverging oscillation), no jolt and no motion at rest, and keeps at least :data:`KEEP_SHARE` of its own nominal
acceleration error reduction against passive.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from gc_env import PlantParams
from gc_env.protocol import evaluation as ev
from gc_env.protocol import suites
from gc_env.sim import scenarios as sc
from gc_env.sim.params import GRAVITY_PRESETS

__all__ = [
    "AXES",
    "AXIS_NAMES",
    "CASES",
    "JOINT_RANGES",
    "JOINT_SEEDS",
    "KEEP_SHARE",
    "SEED",
    "SWEEP_SEEDS",
    "Axis",
    "build_cases",
    "build_joint_cases",
    "case_metrics",
    "diverged",
    "is_failure",
    "joint_draw",
    "joint_table",
    "oscillation",
    "parse_axes",
    "point_table",
    "quick_axes",
    "score_axis",
    "sweep_seed",
]  # fmt: skip

#: first seed of the sweep's rigs and episodes: its own range, apart from the suites' (gc_env.protocol.suites.SUITE_SEEDS)
SEED = 400_000
#: the sweep's validation and test draws (disjoint rigs: choose on validation, report on test; test is the default)
SWEEP_SEEDS: dict[str, int] = {"validation": 300_000, "test": SEED}
#: the joint-departure draws' first seeds (``build_joint_cases``): rigs and departures of their own
JOINT_SEEDS: dict[str, int] = {"validation": 350_000, "test": 450_000}
#: rigs per point by default (the intervals resample them; at least stats.MIN_INTERVAL_RIGS for an interval)
RIGS = 6
QUICK_RIGS = 2
#: a point keeps this share of the controller's nominal acceleration error reduction to count as robust
KEEP_SHARE = 0.5


@dataclass(frozen=True)
class Axis:
    """A way the rig departs from its model: ``apply(true params, value)`` for each of ``values``."""

    name: str
    group: str
    label: str  # what the value means, with its unit
    kind: str  # "scale" (x the rig's own), "offset" (+ the rig's own), "set" (the value itself)
    field: str  # the PlantParams field it changes ("target_gravity": the env's, not a field)
    values: tuple[float, ...]
    nominal: float
    integer: bool = False
    #: the joint draw's default range (:data:`JOINT_RANGES`: where the paper's controller passes the one-axis
    #: sweep) and its wide range (the axis's whole sweep), in the axis's own values
    joint: tuple[float, float] | None = None
    wide: tuple[float, float] | None = None

    def apply(self, p: PlantParams, value: float) -> PlantParams:
        """The rig ``p`` with this axis at ``value`` (the rig itself at the nominal value)."""
        if self.name == "target_gravity" or (value == self.nominal and self.kind != "set"):
            return p
        if self.name == "static_friction":  # friction as a whole: Coulomb keeps its ratio to breakaway
            return p.replace(static_friction=p.static_friction * value, coulomb_friction=p.coulomb_friction * value)
        if self.name == "coulomb_ratio":
            return p.replace(coulomb_friction=min(p.coulomb_friction * value, p.static_friction))
        if self.name == "payload_mass":  # the truss / counterweight re-trimmed to the new mass: inertia changes alone
            extra = p.payload_mass * (value - 1.0)
            return p.replace(payload_mass=p.payload_mass + extra, counterweight_mass=p.counterweight_mass + extra)
        if self.name == "trim_error":  # +F: the counterweight lighter by F/g, the payload pulled down by F
            return p.replace(counterweight_mass=p.counterweight_mass - value / p.gravity)
        own = getattr(p, self.field)
        if self.kind == "scale":
            new: float = own * value
        elif self.kind == "offset":
            new = own + value
        else:
            new = value
        return p.replace(**{self.field: round(new) if self.integer else new})

    def gravity(self, value: float) -> float | None:
        """The target gravity this point runs at (None: the case's own)."""
        return value if self.name == "target_gravity" else None

    def with_values(self, values: tuple[float, ...]) -> Axis:
        return Axis(self.name, self.group, self.label, self.kind, self.field, tuple(values), self.nominal, self.integer,
                    self.joint, self.wide)  # fmt: skip

    def joint_range(self, wide: bool = False) -> tuple[float, float]:
        """The range the joint draw takes this axis's value from (``wide``: the whole sweep's)."""
        rng = self.wide if wide else self.joint
        if rng is None:
            return (min(self.values), max(self.values)) if wide else (self.nominal, self.nominal)
        return rng

    def draw(self, rng: np.random.Generator, wide: bool = False) -> float:
        """One value from :meth:`joint_range`: log-uniform for a positive ``scale`` axis and the encoder counts
        (rounded), whole numbers equally likely for the other integer axes, uniform otherwise."""
        lo, hi = self.joint_range(wide)
        if self.name == "encoder_counts":
            return round(float(np.exp(rng.uniform(np.log(lo), np.log(hi)))))
        if self.integer:
            return int(rng.integers(int(lo), int(hi) + 1))
        if self.kind == "scale" and lo > 0:
            return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
        return float(rng.uniform(lo, hi))


def _geo(lo: float, hi: float) -> tuple[float, ...]:
    """11 values from ``lo`` to ``hi``, evenly spaced in log, with 1 among them (lo < 1 < hi)."""
    below = np.geomspace(lo, 1.0, 6)[:-1]
    above = np.geomspace(1.0, hi, 6)
    return tuple(float(f"{v:.3g}") for v in (*below, *above))


def _lin(lo: float, hi: float) -> tuple[float, ...]:
    return tuple(float(f"{v:.4g}") for v in np.linspace(lo, hi, 11))


_P = PlantParams()
_BREAKAWAY = _P.static_friction / _P.pulley_radius  # N at the payload
#: every axis of the default sweep, by group; the ranges reach where the paper's controller or the passive rig fail
AXES: tuple[Axis, ...] = (
    Axis("static_friction", "friction", "static (and Coulomb) friction, x the rig's", "scale", "static_friction",
         (0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.25, 1.5, 2.0, 2.5), 1.0),
    Axis("coulomb_ratio", "friction", "Coulomb / static friction ratio, x the rig's", "scale", "coulomb_friction",
         (0.2, 0.4, 0.6, 0.8, 0.9, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0), 1.0),
    Axis("stribeck_velocity", "friction", "Stribeck velocity, x the rig's", "scale", "stribeck_velocity", _geo(0.1, 10.0), 1.0),
    Axis("payload_mass", "weight and trim", "payload mass (re-trimmed), x the rig's", "scale", "payload_mass",
         (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0), 1.0),
    Axis("trim_error", "weight and trim", "counterweight trim error, N at the payload (+: pulled down)", "offset",
         "counterweight_mass", _lin(-1.5 * _BREAKAWAY, 1.5 * _BREAKAWAY), 0.0),
    Axis("servo_offset", "weight and trim", "torque-servo offset added, N m", "offset", "servo_offset",
         _lin(-1.5 * _P.static_friction, 1.5 * _P.static_friction), 0.0),
    Axis("pulley_damping", "mechanics", "pulley damping, x the rig's", "scale", "pulley_damping", _geo(0.1, 10.0), 1.0),
    Axis("pulley_inertia", "mechanics", "pulley inertia, x the rig's", "scale", "pulley_inertia", _geo(0.25, 4.0), 1.0),
    Axis("cable_stiffness", "mechanics", "cable axial stiffness, x the rig's", "scale", "cable_axial_stiffness",
         _geo(0.3, 2.0), 1.0),
    Axis("cable_loss_time", "mechanics", "cable loss time, x the rig's", "scale", "cable_loss_time", _geo(0.1, 4.0), 1.0),
    Axis("motor_time_constant", "actuation and sensing", "motor (torque) time constant, s", "set", "motor_time_constant",
         (0.0, 0.5e-3, 1e-3, 2e-3, 3e-3, 5e-3, 7e-3, 10e-3, 15e-3, 20e-3, 30e-3), _P.motor_time_constant),
    Axis("gauge_gain_error", "actuation and sensing", "strain-gauge gain, x the nominal the controller assumes", "scale",
         "gauge_gain", (0.8, 0.85, 0.9, 0.95, 0.98, 1.0, 1.02, 1.05, 1.1, 1.15, 1.2), 1.0),
    Axis("gauge_offset_error", "actuation and sensing", "strain-gauge offset error, V", "offset", "gauge_offset",
         _lin(-0.2, 0.2), 0.0),
    Axis("gauge_noise", "actuation and sensing", "strain-gauge noise, x the rig's", "scale", "gauge_noise",
         (0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0), 1.0),
    Axis("adc_bits", "actuation and sensing", "A/D resolution, bits", "set", "adc_bits",
         (8, 9, 10, 11, 12, 13, 14, 15, 16, 18, 20), _P.adc_bits, integer=True),
    Axis("encoder_counts", "actuation and sensing", "encoder counts per revolution", "set", "encoder_counts",
         (500, 1000, 2000, 3000, 4000, 6000, 8000, 12000, 16000, 32000, 64000), _P.encoder_counts, integer=True),
    Axis("sensing_delay", "delay and gravity", "extra sensing delay, samples", "set", "sensing_delay",
         (0, 1, 2, 3), 0, integer=True),
    Axis("target_gravity", "delay and gravity", "target gravity, m/s^2 (0, lunar, Mars)", "set", "target_gravity",
         (0.0, GRAVITY_PRESETS["lunar"], GRAVITY_PRESETS["mars"]), 0.0),
)  # fmt: skip
#: each axis's joint range (``Axis.joint``): the values at which the paper's controller passes the one-axis sweep,
#: from its lowest to its highest passing value, read off the sweep of docs/robustness.md (the test draw, 6 rigs a
#: point, before the sweep had a validation draw; ``python -m experiments.robustness --suite validation
#: --controllers paper`` gives the validation draw's, which passes one value fewer of cable stiffness, 0.618).  The
#: linear loop's share of it is ``baselines.margins.DEFAULT_DEPARTURES`` (held equal by tests/test_margins.py).
JOINT_RANGES: dict[str, tuple[float, float]] = {
    "static_friction": (0.8, 2.5), "coulomb_ratio": (0.2, 2.0), "stribeck_velocity": (0.1, 10.0),
    "payload_mass": (0.8, 1.4), "trim_error": (-0.21, 0.0), "servo_offset": (-0.001995, 0.0),
    "pulley_damping": (0.1, 10.0), "pulley_inertia": (0.25, 4.0), "cable_stiffness": (0.618, 2.0),
    "cable_loss_time": (0.1, 4.0), "motor_time_constant": (0.0, 0.03), "gauge_gain_error": (0.8, 1.2),
    "gauge_offset_error": (-0.2, 0.2), "gauge_noise": (0.5, 1.0), "adc_bits": (12, 20), "encoder_counts": (500, 64000),
    "sensing_delay": (0, 3), "target_gravity": (0.0, 0.0),
}  # fmt: skip
AXES = tuple(replace(a, joint=JOINT_RANGES[a.name], wide=(min(a.values), max(a.values))) for a in AXES)
AXIS_NAMES = tuple(a.name for a in AXES)
GROUPS = tuple(dict.fromkeys(a.group for a in AXES))


@dataclass(frozen=True)
class CaseTemplate:
    name: str
    group: str
    scenario: Callable[[int], sc.Scenario]  # of the rig's index (ramps alternate their sign)
    steps: int
    window: tuple[float, float] | None = None


_WIN = (suites.STEP_START, suites.STEP_WINDOW)
#: the cases of every rig at every point
CASES: tuple[CaseTemplate, ...] = (
    CaseTemplate("step +1.03 N", "step", lambda k: sc.step(1.03, start=suites.STEP_START), suites.STEP_STEPS, _WIN),
    CaseTemplate("step -0.286 N", "step", lambda k: sc.step(-0.286, start=suites.STEP_START), suites.STEP_STEPS, _WIN),
    CaseTemplate("ramp", "ramp", lambda k: sc.ramp(suites.RAMP_RATE * (1 if k % 2 == 0 else -1), start=suites.RAMP_START),
                 suites.RAMP_STEPS),
    CaseTemplate("rest", "rest", lambda k: sc.rest(), suites.REST_STEPS),
    CaseTemplate("random motion", "random", lambda k: sc.RandomMotion(), 1150),
)  # fmt: skip


def point_label(axis: Axis, value: float) -> str:
    return f"{axis.name}={value:g}"


def build_cases(axes: tuple[Axis, ...], rigs: int, seed: int = SEED) -> list[suites.Case]:
    """Every case of the sweep: for each axis and value, ``rigs`` rigs of the randomisation (the same rigs at every
    point) with the axis applied, each with :data:`CASES`.  A case's ``plant`` is ``"<axis>=<value> rig #k"``."""
    drawn = suites.held_out_plants(rigs, seed)
    cases: list[suites.Case] = []
    for axis in axes:
        for value in axis.values:
            for k, rig in enumerate(drawn):
                try:
                    p = axis.apply(rig, value)
                except ValueError as err:
                    raise ValueError(f"axis {axis.name} at {value:g} gives an invalid rig: {err}") from None
                gravity = axis.gravity(value)
                for j, t in enumerate(CASES):
                    # the same episode seed at every point: a point differs from the nominal by the axis alone
                    case_seed = seed + 1 + (k * len(CASES) + j)
                    cases.append(suites.Case(t.name, t.group, f"{point_label(axis, value)} rig #{k + 1}", p, t.scenario(k),
                                             case_seed, steps=t.steps, window=t.window,
                                             target_gravity=0.0 if gravity is None else gravity))  # fmt: skip
    return cases


def oscillation(traj: ev.Trajectory, window: float = 0.5) -> float:
    """How fast the acceleration error's oscillation grows: the RMS of its last ``window`` seconds over the RMS of
    the ``window`` before (>1: growing).  0 for an episode shorter than two windows."""
    n = round(window * (len(traj.time) / traj.time[-1])) if len(traj) else 0
    if n == 0 or len(traj) < 2 * n:
        return 0.0
    e = traj.acc_error
    last, before = np.sqrt(np.mean(e[-n:] ** 2)), np.sqrt(np.mean(e[-2 * n : -n] ** 2))
    return float(last / before) if before > 0 else (math.inf if last > 0 else 0.0)


#: an acceleration error whose RMS grows this much over half a second, and is at least DIVERGED_ACC, diverges
DIVERGED_GROWTH = 3.0
DIVERGED_ACC = 1.0  # m/s^2


def diverged(traj: ev.Trajectory) -> bool:
    """A diverging oscillation: the episode ended on non-finite numbers, or its acceleration error grows
    (:func:`oscillation` above :data:`DIVERGED_GROWTH`) to at least :data:`DIVERGED_ACC` RMS."""
    if traj.termination_reason == "non_finite":
        return True
    n = max(1, round(0.5 * len(traj.time) / traj.time[-1])) if len(traj) else 1
    tail = float(np.sqrt(np.mean(traj.acc_error[-n:] ** 2))) if len(traj) else 0.0
    return oscillation(traj) > DIVERGED_GROWTH and tail >= DIVERGED_ACC


def case_metrics(case: suites.Case, traj: ev.Trajectory) -> dict[str, Any]:
    """``gc_env.protocol.suites.case_metrics`` plus ``diverged`` (:func:`diverged`), which the note then says."""
    out = suites.case_metrics(case, traj)
    out["diverged"] = int(diverged(traj))
    if out["diverged"] and "diverging" not in out["note"]:
        out["note"] = "; ".join(x for x in (out["note"], "diverging oscillation") if x)
    return out


def point_table(rows: list[dict[str, Any]], axes: tuple[Axis, ...]) -> list[dict[str, Any]]:
    """One row per axis x value x controller: the point's metrics over its rigs (rig-level intervals)."""
    out = []
    groups: dict[tuple[str, float, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["axis"], r["value"], r["controller"]), []).append(r)
    for axis in axes:
        for value in axis.values:
            for name in dict.fromkeys(r["controller"] for r in rows):
                mine = groups.get((axis.name, value, name), [])
                if not mine:
                    continue
                acc = suites.rig_mean(mine, "acc_reduction", lambda r: r["group"] in suites.ACC_GROUPS)
                fric = suites.rig_mean(mine, "friction_reduction", lambda r: r["group"] == "ramp")
                vel = suites.rig_mean(mine, "vel_scored", lambda r: r["group"] in suites.ACC_GROUPS)
                pos = suites.rig_mean(mine, "pos_scored", lambda r: r["group"] in suites.ACC_GROUPS)
                rests = [r for r in mine if r["group"] == "rest"]
                out.append({
                    "axis": axis.name, "value": value, "controller": name, "kind": mine[0]["kind"],
                    "acc_reduction": acc.mean, "acc_lo": acc.lo, "acc_hi": acc.hi,
                    "friction_reduction": fric.mean, "friction_lo": fric.lo, "friction_hi": fric.hi,
                    "peak_vel_error": vel.mean, "peak_pos_error": pos.mean,
                    "rest_motion": sum(int(r["jolt"]) for r in rests),
                    "rest_max_speed": max((r["max_speed"] for r in rests), default=math.nan),
                    "jolts": sum(int(r["jolt"]) for r in mine if r["group"] == "ramp"),
                    "failures": sum(1 for r in mine if is_failure(r)),
                    "rigs": acc.rigs, "cases": len(mine),
                })  # fmt: skip
    return out


def is_failure(row: dict[str, Any]) -> bool:
    """A case the controller failed: ended early (slack cable, end stop, non-finite numbers: a ramp only before the
    payload broke free, after which the pushed payload runs to the end stop by design) or a diverging oscillation."""
    return "terminated" in row["note"] or bool(row.get("diverged"))


def score_axis(points: list[dict[str, Any]], axis: Axis, controller: str) -> dict[str, Any]:
    """The robustness score of ``controller`` on ``axis`` (module docstring) and which values pass."""
    mine = {p["value"]: p for p in points if p["axis"] == axis.name and p["controller"] == controller}
    nominal = mine.get(axis.nominal)
    if nominal is None:
        raise ValueError(f"axis {axis.name} has no point at its nominal value {axis.nominal:g}")
    need = KEEP_SHARE * max(nominal["acc_reduction"], 0.0)
    passing = [
        v for v, p in mine.items()
        if p["failures"] == 0 and p["jolts"] == 0 and p["rest_motion"] == 0 and p["acc_reduction"] >= need
    ]  # fmt: skip
    worst = min(mine.values(), key=lambda p: p["acc_reduction"])
    return {
        "axis": axis.name, "group": axis.group, "controller": controller, "kind": nominal["kind"],
        "score": len(passing) / len(mine), "passing": len(passing), "values": len(mine),
        "failing_values": " ".join(f"{v:g}" for v in mine if v not in passing),
        "nominal_acc_reduction": nominal["acc_reduction"], "worst_acc_reduction": worst["acc_reduction"],
        "worst_value": worst["value"],
    }  # fmt: skip


def parse_axes(items: list[str] | None) -> tuple[Axis, ...]:
    """``--axes``: names of :data:`AXES`, each optionally ``name=v1,v2,...`` (its nominal value is added)."""
    if not items:
        return AXES
    by_name = {a.name: a for a in AXES}
    chosen = []
    for item in items:
        name, _, values = item.partition("=")
        if name not in by_name:
            raise ValueError(f"unknown axis {name!r}; known: {', '.join(AXIS_NAMES)}")
        axis = by_name[name]
        if values:
            try:
                vals = [float(v) for v in values.split(",") if v.strip()]
            except ValueError:
                raise ValueError(f"axis {name}: values must be numbers separated by commas, got {values!r}") from None
            if axis.integer and any(v != int(v) for v in vals):
                raise ValueError(f"axis {name} takes integers, got {values!r}")
            typed = [int(v) for v in vals] if axis.integer else vals
            axis = axis.with_values(tuple(sorted({*typed, axis.nominal})))
        chosen.append(axis)
    return tuple(chosen)


def quick_axes(axes: tuple[Axis, ...]) -> tuple[Axis, ...]:
    """Each axis at its two ends and its nominal value."""
    return tuple(a.with_values(tuple(sorted({a.values[0], a.nominal, a.values[-1]}))) for a in axes)


def label_rows(rows: list[dict[str, Any]], axes: tuple[Axis, ...]) -> None:
    """Add ``axis``, ``value`` and ``rig`` to each row of a sweep, from its ``plant`` (in place)."""
    by_label = {point_label(a, v): (a.name, v) for a in axes for v in a.values}
    for r in rows:
        point, rig = r["plant"].rsplit(" rig #", 1)
        r["axis"], r["value"] = by_label[point]
        r["rig"] = int(rig)


def sweep_seed(suite: str, joint: bool = False) -> int:
    """The first seed of the sweep's (or, ``joint``, the joint draw's) ``suite`` draw: ``"validation"`` or
    ``"test"``."""
    seeds = JOINT_SEEDS if joint else SWEEP_SEEDS
    if suite not in seeds:
        raise ValueError(f"suite {suite!r} must be 'validation' or 'test'")
    return seeds[suite]


JOINT_PLANT = "joint rig #"


def joint_draw(
    n: int, seed: int, wide: bool = False, axes: tuple[Axis, ...] | None = None
) -> list[tuple[PlantParams, dict[str, float]]]:
    """``n`` rigs of the training randomisation (seeds from ``seed``), each departed on every axis at once: a value
    per axis drawn from its joint range (``wide``: the whole sweep's, :meth:`Axis.draw`), applied in the table's
    order.  Returns each rig with its values (``target_gravity`` among them: the rig's cases run at it)."""
    axes = AXES if axes is None else axes
    if not 1 <= n <= 500:
        raise ValueError(f"joint rigs {n} must be in [1, 500]")
    out = []
    for k, rig in enumerate(suites.held_out_plants(n, seed)):
        rng = np.random.default_rng([seed, k, 1])  # the departures' own stream, apart from the rig's
        values = {a.name: a.draw(rng, wide) for a in axes}
        p = rig
        for a in axes:
            try:
                p = a.apply(p, values[a.name])
            except ValueError as err:
                raise ValueError(f"joint rig #{k + 1}: axis {a.name} at {values[a.name]:g} gives an invalid rig: {err}") from None
        out.append((p, values))
    return out


def build_joint_cases(n: int, suite: str = "test", wide: bool = False) -> list[suites.Case]:
    """The joint draw's cases: each rig of :func:`joint_draw` with :data:`CASES` (plant ``"joint rig #k"``)."""
    seed = sweep_seed(suite, joint=True)
    cases = []
    for k, (p, values) in enumerate(joint_draw(n, seed, wide)):
        for j, t in enumerate(CASES):
            cases.append(suites.Case(t.name, t.group, f"{JOINT_PLANT}{k + 1}", p, t.scenario(k), seed + 1 + k * len(CASES) + j,
                                     steps=t.steps, window=t.window, target_gravity=float(values["target_gravity"])))  # fmt: skip
    return cases


def joint_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per controller over the joint draw's cases, scored as a sweep point (:func:`point_table`'s columns,
    rig-level intervals) plus the step tests' reduction alone."""
    out = []
    for name in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == name]
        acc = suites.rig_mean(mine, "acc_reduction", lambda r: r["group"] in suites.ACC_GROUPS)
        step = suites.rig_mean(mine, "acc_reduction", lambda r: r["group"] == "step")
        fric = suites.rig_mean(mine, "friction_reduction", lambda r: r["group"] == "ramp")
        pos = suites.rig_mean(mine, "pos_scored", lambda r: r["group"] in suites.ACC_GROUPS)
        rests = [r for r in mine if r["group"] == "rest"]
        out.append({
            "controller": name, "kind": mine[0]["kind"],
            "failures": sum(1 for r in mine if is_failure(r)),
            "jolts": sum(int(r["jolt"]) for r in mine if r["group"] == "ramp"),
            "rest_motion": sum(int(r["jolt"]) for r in rests),
            "acc_reduction": acc.mean, "acc_lo": acc.lo, "acc_hi": acc.hi,
            "step_reduction": step.mean, "step_lo": step.lo, "step_hi": step.hi,
            "friction_reduction": fric.mean, "friction_lo": fric.lo, "friction_hi": fric.hi,
            "peak_pos_error": pos.mean, "pos_lo": pos.lo, "pos_hi": pos.hi,
            "rigs": acc.rigs, "cases": len(mine),
        })  # fmt: skip
    return out
