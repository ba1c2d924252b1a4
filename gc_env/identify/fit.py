"""The fit of :class:`gc_env.PlantParams` to a log: :func:`fit_log` and the stages it runs.

    fit = fit_log(read_log("log.csv", known), known)    # known: the fields the log cannot tell (--params)
    fit.params.to_json()                                 # the identified rig; fit.estimates: values and 95% intervals

Three stages, each estimate with the covariance of its own stage (combined by the delta method):

1. the rigid regressor (:func:`gc_env.identify.regressor.rigid_regressor`, linear least squares): the damping,
   Coulomb friction, imbalance torque, the gauge's volts per m/s^2 of payload acceleration (gauge gain x m1) and its
   reading at rest (and the rigid inertia, the next stage's start);
2. output error on the plant's kernel (:func:`gc_env.identify.simulate.simulate_outputs`) below :data:`SPLIT_HZ`
   (gauge and encoder travel): static friction, Stribeck velocity and the rigid inertia;
3. output error on the gauge above :data:`SPLIT_HZ` (the cable's ringing): the payload mass (hence the gauge gain),
   the pulley's inertia (hence the counterweight mass), the cable's stiffness and loss time.

The stages work in *natural coordinates* (:data:`NATURAL`): what the log determines well gets a coordinate of its
own (the gauge's volts per m/s^2 of payload acceleration ``gauge_gain * m1``, its reading at rest, the rigid inertia,
the torque holding the payload), apart from the weakly determined splits (m1 from the gauge gain, the pulley's inertia
from the masses); :func:`fields_of` maps them back to PlantParams fields.  A parametric bootstrap
(:func:`bootstrap_refits`) then widens the intervals (:func:`widen_intervals`): the Jacobians' covariances hold the
noise, not the stick-slip timing the stages trade off against each other.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from gc_env.sim.params import PlantParams

from .log import Log
from .plan import Plan
from .regressor import (
    BLOCK_SECONDS,
    REST_SECONDS,
    Regression,
    breakaway_torque,
    find_segments,
    gauge_noise,
    rigid_regressor,
    sandwich_covariance,
)
from .simulate import check_no_sensing_delay, simulate_log, simulate_outputs

__all__ = [
    "BOOTSTRAP",
    "FITTED",
    "HOLDOUT_EVERY",
    "NATURAL",
    "NOISE_FIELD",
    "WARN_FACTOR",
    "Estimate",
    "Fit",
    "OutputError",
    "Stage",
    "bootstrap_refits",
    "cable_residuals",
    "field_estimates",
    "fields_of",
    "fit_log",
    "fit_stage",
    "friction_residuals",
    "held_back_residuals",
    "natural_covariance",
    "starting_point",
    "widen_intervals",
]

#: the PlantParams fields the fit estimates (the others are taken as known: ``--params``, default Table 2)
FITTED = (
    "payload_mass", "counterweight_mass", "pulley_inertia", "pulley_damping", "static_friction", "coulomb_friction",
    "stribeck_velocity", "cable_axial_stiffness", "cable_loss_time", "gauge_gain", "gauge_offset", "servo_offset",
)  # fmt: skip
#: estimated from the residual at the rests, not by least squares
NOISE_FIELD = "gauge_noise"

#: every HOLDOUT_EVERY-th segment (from the second) is held back from the fit, for the report
HOLDOUT_EVERY = 5
#: the encoder residual: its travel over this many samples, in units of ENCODER_SIGMA counts
VELOCITY_SAMPLES = 10
ENCODER_SIGMA = 1.0
#: the finite-difference step of the Jacobian in the fit's coordinates (stick-slip makes smaller steps noisy)
FD_STEP = 1e-2
#: how report.md describes its intervals (one description: what :func:`fit_log` does)
INTERVALS_NOTE = (
    "Each 95% interval is the value +- q standard errors; the standard error combines the fit's own (the Jacobians' "
    "sandwich covariance: the noise) with the spread of the parametric bootstrap's refits where there are any (the "
    "stick-slip timing the stages trade off), and q is then Student's quantile for that many refits (1.96 without). "
    "A positive quantity whose interval would reach zero takes it on the log scale (value x/ exp(q se / value)). "
    "docs/identification.md gives their measured coverage."
)
#: refits of the parametric bootstrap that widens the intervals (each about as long as the fit itself)
BOOTSTRAP = 6


#: fields that may be negative (offsets): their intervals are always symmetric
SIGNED_FIELDS = ("gauge_offset", "servo_offset")


def interval(name: str, value: float, se: float, q: float) -> tuple[float, float]:
    """The 95% interval of an estimate: ``value +- q se``; for a positive quantity whose symmetric interval would
    reach zero or below (a Stribeck velocity with a wide spread, say), the interval on the log scale instead,
    ``value */ exp(q se / value)`` (the delta method on ``log value``): never a negative friction velocity or mass."""
    lo, hi = value - q * se, value + q * se
    if name in SIGNED_FIELDS or value <= 0 or lo > 0:
        return lo, hi
    factor = math.exp(q * se / value)
    return value / factor, value * factor
#: the report warns where the held-back gauge residual's RMS exceeds this many times the gauge's noise
WARN_FACTOR = 25.0

#: the natural coordinates each stage of the fit estimates, in the order of the covariance (:data:`NATURAL`)
REGRESSED = ("pulley_damping", "coulomb_friction", "imbalance", "gauge_m1", "gauge_at_rest")
FRICTION_STAGE = ("static_friction", "stribeck_velocity", "rigid_inertia")
CABLE_STAGE = ("payload_mass", "pulley_inertia", "cable_axial_stiffness", "cable_loss_time")
NATURAL = (*REGRESSED, *FRICTION_STAGE, *CABLE_STAGE)
#: the band the stages see (Hz): the friction stage below it, the cable stage above it
SPLIT_HZ = 8.0
#: the friction stage's loss: a stick or a breakaway a sample off leaves a spike the plain sum of squares would chase
FRICTION_LOSS = "soft_l1"
#: how each field was had, as the report says it
METHOD: dict[str, str] = {
    **dict.fromkeys(("pulley_damping", "coulomb_friction"), "rigid regressor (linear least squares)"),
    **dict.fromkeys(FRICTION_STAGE, "output error below 8 Hz (gauge, encoder)"),
    **dict.fromkeys(CABLE_STAGE, "output error above 8 Hz (gauge), with the regressor"),
    **dict.fromkeys(("counterweight_mass", "gauge_gain", "gauge_offset", "servo_offset"),
                    "combination of the regressor and the cable stage"),
}  # fmt: skip


@dataclass(frozen=True)
class Estimate:
    """One estimated field: value, standard error and 95% interval (the field's unit), and how it was had."""

    name: str
    value: float
    stderr: float
    lo: float
    hi: float
    unit: str
    method: str


@dataclass(frozen=True)
class Fit:
    """The identified rig (``params``), each estimate with its uncertainty, the fields kept at their known values,
    and the check on the held-back segments."""

    params: PlantParams
    estimates: tuple[Estimate, ...]
    kept: tuple[str, ...]
    """fields the log cannot determine: kept at ``--params``'s (default Table 2) values"""
    segments: tuple[tuple[int, int], ...]
    held_back: tuple[int, ...]
    """indices into ``segments`` of the segments left out of the fit"""
    heights: tuple[float, ...]
    """each segment's starting height from the encoder, m"""
    holdout_gauge_rms: float
    """RMS of recorded minus simulated gauge reading on the held-back segments, V"""
    holdout_encoder_rms: float
    """the same for the encoder, counts"""
    expected_gauge_rms: float
    """what the RMS would be for a rig exactly like the model: the noise and the A/D's quantisation, V"""
    warnings: tuple[str, ...]
    seconds: float
    """the fit's wall time"""
    regressor: dict[str, float]
    """the rigid regressor's estimates (the start of the output-error fit)"""

    def estimate(self, name: str) -> Estimate:
        """The estimate of field ``name`` (a :data:`FITTED` field or :data:`NOISE_FIELD`)."""
        return next(e for e in self.estimates if e.name == name)


# --- natural coordinates -------------------------------------------------------------------------------------------


def fields_of(known: PlantParams, v: Mapping[str, float]) -> dict[str, float]:
    """The :data:`FITTED` PlantParams fields from the fit's natural coordinates ``v`` (:data:`NATURAL`: the gauge's
    volts per m/s^2 of payload acceleration ``gauge_m1`` = gauge gain x m1, its reading at rest ``gauge_at_rest`` =
    gauge_m1 g + gauge offset, the rigid inertia J + R^2 (m1 + m2), the imbalance R g (m2 - m1) + servo offset, and
    the fields the stages fit directly), with ``known``'s pulley radius and gravity.  The static friction is kept at
    or above the Coulomb friction."""
    r, g = known.pulley_radius, known.gravity
    m1 = v["payload_mass"]
    m2 = (v["rigid_inertia"] - v["pulley_inertia"]) / (r * r) - m1
    return {
        "payload_mass": m1,
        "counterweight_mass": m2,
        "pulley_inertia": v["pulley_inertia"],
        "pulley_damping": v["pulley_damping"],
        "static_friction": max(v["static_friction"], v["coulomb_friction"]),
        "coulomb_friction": v["coulomb_friction"],
        "stribeck_velocity": v["stribeck_velocity"],
        "cable_axial_stiffness": v["cable_axial_stiffness"],
        "cable_loss_time": v["cable_loss_time"],
        "gauge_gain": v["gauge_m1"] / m1,
        "gauge_offset": v["gauge_at_rest"] - v["gauge_m1"] * g,
        "servo_offset": v["imbalance"] - r * g * (m2 - m1),
    }


def _plant(known: PlantParams, v: Mapping[str, float]) -> PlantParams:
    """``known`` with the fitted fields of natural coordinates ``v``."""
    return known.replace(**fields_of(known, v))


def starting_point(reg: Regression, known: PlantParams, static: float) -> dict[str, float]:
    """The output-error stages' start in natural coordinates: the regressor's values, the static friction at the
    slow breakaways' torque ``static`` (twice the Coulomb friction where none broke away above it), the payload mass
    from the gauge's product with its known (or load-cell) gain, the rest at ``known``'s.  Raises ``ValueError``
    where the regressor's rig is implausible (a log from another rig, or the wrong known fields)."""
    v = dict(reg.values)
    r = known.pulley_radius
    load_cell = "gauge_gain" in v
    m1 = v["gauge_m1"] / (v["gauge_gain"] if load_cell else known.gauge_gain)
    m2 = (v["rigid_inertia"] - known.pulley_inertia) / r**2 - m1
    if not (0.0 < m1 < 50.0 and 0.0 < m2 < 50.0 and v["coulomb_friction"] > 0.0):
        raise ValueError(
            f"the rigid regressor found no plausible rig (payload {m1:.3g} kg, counterweight {m2:.3g} kg, Coulomb "
            f"friction {v['coulomb_friction']:.3g} N m): is the log from this rig's plan, with --params its known fields?"
        )
    if not 0.1 < v["pulley_damping"] / known.pulley_damping < 10:
        # a small term beside the Coulomb friction: where the regressor's value is implausible, keep the known one
        v["pulley_damping"] = known.pulley_damping
    return {
        **{k: v[k] for k in ("rigid_inertia", "pulley_damping", "coulomb_friction", "imbalance", "gauge_m1", "gauge_at_rest")},
        "static_friction": static if static > v["coulomb_friction"] else 2.0 * v["coulomb_friction"],
        "stribeck_velocity": known.stribeck_velocity,
        "payload_mass": m1,
        "pulley_inertia": known.pulley_inertia,
        "cable_axial_stiffness": known.cable_axial_stiffness,
        "cable_loss_time": known.cable_loss_time,
    }


# --- output error --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class OutputError:
    """What the output-error stages compare a simulated rig with: the log, run as one simulation from its first
    rest (a restart at each rest would start the cable still), and the samples each stage reads."""

    log: Log
    known: PlantParams
    start: int
    """the first rest's sample: the simulation starts there"""
    height: float
    """the payload's height there, m"""
    sigma_v: float
    """the gauge residual's scale, V: the first rest's spread, at least the A/D's quantisation"""
    segment_start: np.ndarray
    """each sample's segment's first sample (the encoder's travel is measured from there)"""
    friction_samples: np.ndarray
    """the training segments' samples (less the filters' start-up): the friction stage reads these"""
    cable_samples: np.ndarray
    """those of them well inside a slide: the cable stage reads these (a stick or a breakaway simulated a sample
    early or late would ring too, and the cable's fields would bend to it)"""

    @classmethod
    def of(
        cls,
        log: Log,
        known: PlantParams,
        segments: Sequence[tuple[int, int]],
        train: Sequence[tuple[int, int]],
        height: float,
        sliding: np.ndarray,
    ) -> OutputError:
        """The comparison for ``log`` cut into ``segments`` (the fit's ``train`` ones), the simulation started at
        ``height`` m, ``sliding`` the regressor's samples well inside a slide."""
        fs = known.sample_rate
        a0, b0 = segments[0]
        quiet = log.gauge_V[a0 : min(b0, a0 + round(2.0 * fs))]
        sigma_v = max(float(np.std(quiet)), known.adc_lsb / math.sqrt(12.0))
        train_mask = np.zeros(len(log), dtype=bool)
        for a, b in train:
            train_mask[a:b] = True
        train_mask[: a0 + round(0.2 * fs)] = False  # the filters' start-up
        seg_start = np.zeros(len(log), dtype=np.int64)
        for a, b in segments:
            seg_start[a:b] = a
        return cls(log, known, a0, height, sigma_v, seg_start, np.flatnonzero(train_mask),
                   np.flatnonzero(train_mask & sliding))  # fmt: skip

    def simulated(self, plants: Sequence[PlantParams]) -> tuple[np.ndarray, np.ndarray]:
        """Each plant's gauge reading (V, through its own calibration) and pulley angle (rad) over the log:
        arrays (plants, samples), NaN before the first rest."""
        tension, angle, _ = simulate_outputs(plants, self.log, [(self.start, len(self.log))], np.array([self.height]))
        volts = np.array([[p.gauge_gain] for p in plants]) * tension + np.array([[p.gauge_offset] for p in plants])
        return volts, angle

    def gauge_residual(self, volts: np.ndarray) -> np.ndarray:
        """Simulated minus recorded gauge, in units of :attr:`sigma_v` (0 where not simulated)."""
        return np.nan_to_num((volts - self.log.gauge_V) / self.sigma_v)

    def travel_residual(self, angle: np.ndarray) -> np.ndarray:
        """Simulated minus recorded encoder travel over the last :data:`VELOCITY_SAMPLES` samples (within the
        segment), in units of :data:`ENCODER_SIGMA` counts: the speed, which a drift of the absolute angle after a
        stick a sample off would not swamp."""
        res = self.known.encoder_resolution
        measured = self.log.encoder_counts * res
        k = np.arange(len(self.log))
        back = np.maximum(k - VELOCITY_SAMPLES, self.segment_start)
        d = (angle - angle[:, back]) - (measured - measured[back])
        return np.nan_to_num(d / (ENCODER_SIGMA * res))


def friction_residuals(problem: OutputError, plants: Sequence[PlantParams]) -> np.ndarray:
    """The friction stage's residuals of each plant: the gauge's and the encoder travel's, low-passed below
    :data:`SPLIT_HZ` (zero phase), on :attr:`OutputError.friction_samples`."""
    b, a = signal.butter(2, SPLIT_HZ / (0.5 * problem.known.sample_rate))
    volts, angle = problem.simulated(plants)
    idx = problem.friction_samples
    rv = signal.filtfilt(b, a, problem.gauge_residual(volts), axis=1)[:, idx]
    ra = signal.filtfilt(b, a, problem.travel_residual(angle), axis=1)[:, idx]
    return np.concatenate([rv, ra], axis=1)


def cable_residuals(problem: OutputError, plants: Sequence[PlantParams]) -> np.ndarray:
    """The cable stage's residuals of each plant: the gauge's, high-passed above :data:`SPLIT_HZ` (the cable's
    ringing), on :attr:`OutputError.cable_samples`."""
    b, a = signal.butter(2, SPLIT_HZ / (0.5 * problem.known.sample_rate), btype="high")
    volts, _ = problem.simulated(plants)
    return signal.filtfilt(b, a, problem.gauge_residual(volts), axis=1)[:, problem.cable_samples]


#: a stage's residuals: of an :class:`OutputError` and candidate rigs, one row per rig
Residuals = Callable[[OutputError, Sequence[PlantParams]], np.ndarray]


@dataclass(frozen=True)
class Stage:
    """One output-error stage: ``names`` fitted as ``x``, the log of each one's factor on its value in ``start``
    (bounded to [0.2, 5]x), every other natural coordinate held at ``start``'s."""

    names: tuple[str, ...]
    start: dict[str, float]
    residuals_of: Residuals
    problem: OutputError
    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def around(cls, names: Sequence[str], start: Mapping[str, float], residuals_of: Residuals,
               problem: OutputError) -> Stage:  # fmt: skip
        """The stage fitting ``names`` from ``start``; the static friction is bounded below by the Coulomb
        friction (a rig breaks away at or above it)."""
        lo = np.array([math.log(0.2)] * len(names))
        hi = np.array([math.log(5.0)] * len(names))
        if "static_friction" in names:
            lo[list(names).index("static_friction")] = math.log(start["coulomb_friction"] / start["static_friction"])
        return cls(tuple(names), dict(start), residuals_of, problem, lo, hi)

    def values(self, x: np.ndarray) -> dict[str, float]:
        """Every natural coordinate at ``x``."""
        return {**self.start, **{k: self.start[k] * math.exp(float(xi)) for k, xi in zip(self.names, x, strict=True)}}

    def residuals(self, xs: Sequence[np.ndarray]) -> np.ndarray:
        """The residuals at each of ``xs``, one row each: every rig in one kernel call."""
        known = self.problem.known
        return self.residuals_of(self.problem, [_plant(known, self.values(x)) for x in xs])

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """Forward differences of the residuals at ``x`` (steps of :data:`FD_STEP`, backwards at an upper bound),
        the perturbed rigs simulated in one batch with ``x``."""
        xs = [x]
        steps = []
        for i in range(len(self.names)):
            h = FD_STEP if x[i] + FD_STEP <= self.hi[i] else -FD_STEP
            xi = x.copy()
            xi[i] += h
            xs.append(xi)
            steps.append(h)
        out = self.residuals(xs)
        return ((out[1:] - out[0]) / np.array(steps)[:, None]).T


def fit_stage(stage: Stage, samples: np.ndarray, loss: str, max_nfev: int) -> tuple[dict[str, float], np.ndarray]:
    """Run ``stage`` (``scipy.optimize.least_squares``, trust region reflective, at most ``max_nfev`` evaluations):
    every natural coordinate after it, and the cluster-robust covariance of the fitted ones' values (clustered
    over :data:`~gc_env.identify.regressor.BLOCK_SECONDS` blocks of ``samples``, the log's samples the residuals'
    columns stand for, repeated once per signal)."""
    x0 = np.clip(np.zeros(len(stage.names)), stage.lo + 1e-9, stage.hi - 1e-9)
    sol = optimize.least_squares(
        lambda x: stage.residuals([x])[0], x0, jac=stage.jacobian, bounds=(stage.lo, stage.hi), method="trf",
        x_scale="jac", loss=loss, max_nfev=max_nfev, ftol=1e-10, xtol=1e-10,
    )  # fmt: skip
    values = stage.values(sol.x)
    J = stage.jacobian(sol.x)
    e = stage.residuals([sol.x])[0]
    fs = stage.problem.known.sample_rate
    blocks = np.tile(samples // round(BLOCK_SECONDS * fs), len(e) // len(samples))
    cov_x = sandwich_covariance(J, e, blocks)
    scale = np.array([values[k] for k in stage.names])  # d value / d x = value
    return values, cov_x * np.outer(scale, scale)


# --- the estimates -------------------------------------------------------------------------------------------------


def natural_covariance(reg: Regression, stages: Sequence[tuple[Sequence[str], np.ndarray]]) -> np.ndarray:
    """The covariance of every natural coordinate (:data:`NATURAL` order), block diagonal: the regressions' blocks
    and each stage's ``(names, covariance)`` (each stage held the others' values).  With a load cell the payload
    mass is the gauge regression's ``gauge_m1 / gauge_gain`` (its variance by the delta method)."""
    cov = np.zeros((len(NATURAL), len(NATURAL)))

    def put(names: Sequence[str], block: np.ndarray) -> None:
        idx = [NATURAL.index(k) for k in names]
        cov[np.ix_(idx, idx)] = block

    torque_names, gauge_names = list(reg.covariances)
    tn = [k for k in torque_names if k in REGRESSED]
    put(tn, reg.covariances[torque_names][np.ix_(*[[torque_names.index(k) for k in tn]] * 2)])
    gn = [k for k in ("gauge_m1", "gauge_at_rest") if k in REGRESSED]
    put(gn, reg.covariances[gauge_names][np.ix_(*[[gauge_names.index(k) for k in gn]] * 2)])
    for names, block in stages:
        put(names, block)
    if "gauge_gain" in reg.values:  # m1 = gauge_m1 / gauge_gain, both from the gauge's regression
        v = reg.values
        cg = reg.covariances[gauge_names]
        i, j = gauge_names.index("gauge_m1"), gauge_names.index("gauge_gain")
        grad = np.array([1.0 / v["gauge_gain"], -v["gauge_m1"] / v["gauge_gain"] ** 2])
        put(["payload_mass"], np.array([[grad @ cg[np.ix_([i, j], [i, j])] @ grad]]))
    return cov


def field_estimates(known: PlantParams, nat: Mapping[str, float], cov: np.ndarray) -> list[Estimate]:
    """Each :data:`FITTED` field's estimate at natural coordinates ``nat`` with covariance ``cov``: its standard
    error by the delta method (central differences of :func:`fields_of`), its 95% interval +/- 1.96 of them."""
    center = np.array([nat[k] for k in NATURAL])

    def fields_at(x: np.ndarray) -> dict[str, float]:
        return fields_of(known, dict(zip(NATURAL, map(float, x), strict=True)))

    base = fields_at(center)
    grads = {name: np.zeros(len(NATURAL)) for name in FITTED}
    for i in range(len(NATURAL)):
        h = 1e-6 * abs(center[i]) if center[i] else 1e-9
        up, down = center.copy(), center.copy()
        up[i] += h
        down[i] -= h
        fu, fd = fields_at(up), fields_at(down)
        for name in FITTED:
            grads[name][i] = (fu[name] - fd[name]) / (2 * h)
    out = []
    for name in FITTED:
        se = float(math.sqrt(max(grads[name] @ cov @ grads[name], 0.0)))
        value = float(base[name])
        unit = PlantParams.__dataclass_fields__[name].metadata["unit"]
        out.append(Estimate(name, value, se, *interval(name, value, se, 1.96), unit, METHOD[name]))
    return out


def bootstrap_refits(log: Log, fitted: PlantParams, known: PlantParams, n: int, seed: int,
                     **fit_kwargs: int) -> list[PlantParams]:  # fmt: skip
    """The fits of ``n`` logs simulated from the fitted rig (its noise, seeds ``seed + 1 ..``) under the log's own
    recorded commands: how far the fit lands from a rig it is handed, bias included (the stick-slip timing the
    stages trade off is in it, the Jacobian's covariance alone holds only the noise)."""
    replay = Plan(np.asarray(log.command, dtype=float), ("",) * len(log), fitted.sample_rate)
    out = []
    for j in range(n):
        try:
            blog = simulate_log(replay, fitted, seed=seed + 1 + j, centered=False)
            out.append(fit_log(blog, known, bootstrap=0, **fit_kwargs).params)
        except ValueError:  # a replay that ends early or cannot be fitted: left out (the interval says how many)
            continue
    return out


def widen_intervals(estimates: Sequence[Estimate], refits: Sequence[PlantParams]) -> list[Estimate]:
    """The estimates with each variance plus the ``refits``' mean square distance from the estimate, and the
    interval at Student's 97.5% quantile for ``len(refits)`` degrees of freedom (the refits' spread is itself an
    estimate from a few samples); the noise's interval stays at or above 0."""
    from scipy.stats import t as student

    q = float(student.ppf(0.975, df=len(refits)))
    widened = []
    for e in estimates:
        d = np.array([getattr(p, e.name) for p in refits]) - e.value
        se = math.sqrt(e.stderr**2 + float(np.mean(d**2)))
        lo, hi = interval(e.name, e.value, se, q)
        how = f"{e.method}; with a parametric bootstrap of {len(refits)} refits"
        widened.append(dataclasses.replace(e, stderr=se, lo=lo, hi=hi, method=how))
    return widened


def held_back_residuals(problem: OutputError, fitted: PlantParams, segments: Sequence[tuple[int, int]],
                        held: Sequence[int]) -> tuple[float, float]:  # fmt: skip
    """The RMS of recorded minus simulated gauge (V) and encoder travel from each segment's start (counts) on the
    ``held`` segments, the fitted rig simulated through the whole log; NaN without any held back."""
    if not held:
        return math.nan, math.nan
    log = problem.log
    idx = np.concatenate([np.arange(*segments[i]) for i in held])
    volts, angle = problem.simulated([fitted])
    res = problem.known.encoder_resolution
    measured = log.encoder_counts * res
    first = problem.segment_start[idx]
    dv = volts[0, idx] - log.gauge_V[idx]
    da = (angle[0, idx] - angle[0, first]) - (measured[idx] - measured[first])
    return float(np.sqrt(np.mean(dv**2))), float(np.sqrt(np.mean((da / res) ** 2)))


# --- the fit -------------------------------------------------------------------------------------------------------


def fit_log(
    log: Log,
    known: PlantParams | None = None,
    *,
    holdout_every: int = HOLDOUT_EVERY,
    max_nfev: int = 30,
    bootstrap: int = BOOTSTRAP,
    seed: int = 0,
) -> Fit:
    """Estimate the :data:`FITTED` fields (and ``gauge_noise``) of the rig that recorded ``log``; the other fields
    are ``known``'s (default Table 2).  The stages are the module's (its docstring); every ``holdout_every``-th
    segment from rest (from the second; 0: none) is left out of them and checked after, ``max_nfev`` bounds each
    output-error stage's evaluations, and ``bootstrap`` refits (seeded from ``seed``) widen the intervals."""
    start_time = time.perf_counter()
    known = PlantParams() if known is None else known
    check_no_sensing_delay(known)
    segments = find_segments(log, known)
    if len(segments) < 4:
        raise ValueError(
            f"the log has {len(segments)} rest(s) of {REST_SECONDS:g} s with the encoder still: the fit needs at least "
            f"4 (a log of the plan: python -m gc_env.identify plan)"
        )
    # the first segment is from the log's first rest: keep it in the fit (it holds the gauge at rest)
    held = tuple(range(1, len(segments), holdout_every)) if holdout_every else ()
    train = [s for i, s in enumerate(segments) if i not in held]
    heights = tuple(float(log.encoder_counts[a] * known.encoder_resolution * known.pulley_radius) for a, _ in segments)
    reg = rigid_regressor(log, known, train)
    static = breakaway_torque(log, known, train, reg.values["imbalance"])
    nat = starting_point(reg, known, static)
    problem = OutputError.of(log, known, segments, train, heights[0], reg.sliding)
    nat, cov_friction = fit_stage(Stage.around(FRICTION_STAGE, nat, friction_residuals, problem),
                                  problem.friction_samples, FRICTION_LOSS, max_nfev)  # fmt: skip
    # with a load cell the payload mass comes from the gauge's regression, not the cable's ringing
    cable_names = CABLE_STAGE if "gauge_gain" not in reg.values else CABLE_STAGE[1:]
    nat, cov_cable = fit_stage(Stage.around(cable_names, nat, cable_residuals, problem), problem.cable_samples,
                               "linear", max_nfev)  # fmt: skip
    cov = natural_covariance(reg, [(FRICTION_STAGE, cov_friction), (cable_names, cov_cable)])
    estimates = field_estimates(known, nat, cov)
    noise, se = gauge_noise(log, known)
    how = "quiet rests, quantised-normal likelihood"
    estimates.append(Estimate(NOISE_FIELD, noise, se, *interval(NOISE_FIELD, noise, se, 1.96), "V", how))
    fitted = _plant(known, nat).replace(gauge_noise=min(noise, 1.0))
    refits = bootstrap_refits(log, fitted, known, bootstrap, seed, holdout_every=holdout_every, max_nfev=max_nfev)
    if refits:
        estimates = widen_intervals(estimates, refits)
    gauge_rms, enc_rms = held_back_residuals(problem, fitted, segments, held)
    expected = math.sqrt(fitted.gauge_noise**2 + known.adc_lsb**2 / 12.0)
    warnings = []
    if gauge_rms > WARN_FACTOR * expected:
        warnings.append(
            f"the held-back gauge residual ({gauge_rms * 1e3:.2f} mV RMS) is {gauge_rms / expected:.1f}x the gauge's "
            f"noise and quantisation ({expected * 1e3:.2f} mV): the rig does something the model does not"
        )
    return Fit(
        params=fitted,
        estimates=tuple(estimates),
        kept=tuple(f.name for f in dataclasses.fields(PlantParams) if f.name not in (*FITTED, NOISE_FIELD)),
        segments=tuple(segments),
        held_back=held,
        heights=heights,
        holdout_gauge_rms=gauge_rms,
        holdout_encoder_rms=enc_rms,
        expected_gauge_rms=expected,
        warnings=tuple(warnings),
        seconds=time.perf_counter() - start_time,
        regressor={**reg.values, "breakaway_torque": static},
    )
