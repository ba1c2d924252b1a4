"""Put your own rig in the simulator: an identification plan, its log, and a fit of :class:`gc_env.PlantParams`.

    python -m gc_env.identify plan --out plan.csv [--duration S] [--params base.json]
    python -m gc_env.identify simulate plan.csv --params rig.json --out log.csv [--seed N]
    python -m gc_env.identify fit log.csv --out rig.json [--params base.json] [--report DIR]

The plan (:func:`make_plan`) is a command sequence at the rig's sample rate: holds, slow torque ramps both ways
(breakaway, the imbalance), the paper's torque steps (inertia, Coulomb friction, damping, the cable's ringing) and a
10-50 Hz chirp over sliding motion (the cable modes), played with a weak centering loop (:func:`centering`).  The log
(:class:`Log`, :data:`LOG_COLUMNS`) is what the paper's hardware records, one row per sample.  The fit
(:func:`fit_log`) runs in stages: the rigid model's linear regressor (filtered derivatives of the encoder angle
against the command and the gauge: damping, Coulomb friction, imbalance, the gauge's calibration against the payload
mass), then ``scipy.optimize.least_squares`` on the plant's own kernel (:func:`gc_env.dynamics._step_one`) run
through the whole log and compared with the recorded gauge and encoder (output error): below 8 Hz for the static
friction, the Stribeck velocity and the rigid inertia, above 8 Hz for the cable (the payload mass, the pulley's
inertia, the cable's stiffness and loss).  A parametric bootstrap widens the intervals.  ``docs/identification.md``
has the workflow and what each part identifies; ``experiments.identify_bench`` measures it on drawn plants.
workflow and what each part identifies.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import itertools
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import optimize, signal

from . import dynamics as dyn
from ._jit import njit
from .cli import existing_file, invocation, run_cli
from .params import PlantParams

__all__ = [
    "FITTED",
    "LOG_COLUMNS",
    "PLAN_COLUMNS",
    "Estimate",
    "Fit",
    "Log",
    "Plan",
    "Regression",
    "breakaway_torque",
    "centering",
    "find_segments",
    "fit_log",
    "gauge_noise",
    "main",
    "make_plan",
    "read_log",
    "read_plan",
    "rigid_regressor",
    "simulate_log",
    "simulate_outputs",
    "write_log",
    "write_plan",
    "write_report",
]

#: the columns of a plan CSV: time (s), the command (fraction of max torque, the env's action), the part's name
PLAN_COLUMNS = ("time_s", "command", "part")
#: the columns of a log CSV (``external_force_N`` optional)
LOG_COLUMNS = ("time_s", "command", "gauge_V", "encoder_counts", "external_force_N")
REQUIRED_LOG_COLUMNS = LOG_COLUMNS[:4]

#: the PlantParams fields the fit estimates (the others are taken as known: ``--params``, default Table 2)
FITTED = (
    "payload_mass", "counterweight_mass", "pulley_inertia", "pulley_damping", "static_friction", "coulomb_friction",
    "stribeck_velocity", "cable_axial_stiffness", "cable_loss_time", "gauge_gain", "gauge_offset", "servo_offset",
)  # fmt: skip
#: estimated from the residual at the rests, not by least squares
NOISE_FIELD = "gauge_noise"

MAX_PLAN_SECONDS = 120.0
MIN_PLAN_SECONDS = 30.0
DEFAULT_PLAN_SECONDS = 90.0
#: the shortest log the fit accepts: a rest, a breakaway cycle and a burst of steps
MIN_LOG_SECONDS = 15.0


# --- the plan ------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Plan:
    """A command sequence (fraction of ``max_torque``, one per sample at ``sample_rate``) and the part each sample
    belongs to."""

    command: np.ndarray
    part: tuple[str, ...]
    sample_rate: float

    def __post_init__(self) -> None:
        if len(self.part) != len(self.command):
            raise ValueError(f"plan: {len(self.part)} part labels for {len(self.command)} commands")

    @property
    def time(self) -> np.ndarray:
        return np.arange(len(self.command)) / self.sample_rate

    @property
    def duration(self) -> float:
        return len(self.command) / self.sample_rate


def _triangle(amplitude: float, half: int) -> np.ndarray:
    """A ramp from 0 to ``amplitude`` over ``half`` samples and back."""
    up = np.arange(1, half + 1) / half
    return amplitude * np.concatenate([up, up[::-1][1:], [0.0]])


def make_plan(base: PlantParams | None = None, duration: float = DEFAULT_PLAN_SECONDS) -> Plan:
    """The identification plan for a rig near ``base`` (default Table 2), at most ``duration`` s long.

    Every command is ``hold + excitation``, ``hold`` the torque that holds ``base``'s masses at rest (trim the rig
    so the payload stays put at that command; see ``docs/identification.md``), and every excitation pattern runs
    ``+, -, -, +``: the payload, pushed one way and then the other, comes back near where it started.

    * ``rest``: holds (the gauge's offset and noise at rest; each later part starts from rest);
    * ``breakaway``: slow triangular torque ramps both ways, growing from 0.4x to 2.3x ``base``'s breakaway torque
      (static friction, the imbalance and servo offset from where it breaks away each way, the Stribeck velocity);
    * ``steps``: the paper's torque steps, here above the friction (inertia, Coulomb friction, damping, the
      cable's ringing after each step);
    * ``chirp``: a 10-50 Hz chirp over slow sliding torque steps (the cable modes, on a sliding pulley: a stuck
      one would hold them).
    """
    base = PlantParams() if base is None else base
    if not (MIN_PLAN_SECONDS <= duration <= MAX_PLAN_SECONDS):
        raise ValueError(f"duration={duration!r} s must lie in [{MIN_PLAN_SECONDS:g}, {MAX_PLAN_SECONDS:g}] s")
    fs = base.sample_rate
    tmax = base.max_torque
    ts = base.static_friction
    pieces: list[tuple[str, np.ndarray]] = []

    def add(part: str, torque: np.ndarray) -> None:
        pieces.append((part, np.asarray(torque, dtype=float)))

    def rest(seconds: float) -> None:
        add("rest", np.zeros(round(seconds * fs)))

    scale = duration / DEFAULT_PLAN_SECONDS
    gap = 1.0  # s of rest after each burst: the payload has stopped before the next one

    def pair(part: str, burst: np.ndarray) -> None:
        # a burst and its mirror image, each from rest: on a trimmed rig the second undoes the first's travel
        add(part, burst)
        rest(gap)
        add(part, -burst)
        rest(gap)

    half = round(0.6 * fs)
    rest(5.0)
    # breakaway: a triangle up and down both ways, growing geometrically
    for a in ts * np.geomspace(0.4, 2.3, max(2, math.floor(7 * scale))):
        pair("breakaway", np.concatenate([_triangle(a, half), -_triangle(a, half)]))
    # steps: the paper's pattern above the friction; +1, 0, -1, 0 leaves the payload at rest
    seg = round(0.3 * fs)
    for _ in range(max(1, round(3 * scale))):
        pair("steps", 0.02 * np.repeat([1.0, 0.0, -1.0, 0.0], seg))
    # chirp: 10 -> 50 Hz over sliding steps (a stuck pulley would hold the cable modes)
    seg = round(0.5 * fs)
    bursts = max(2, 2 * round(4 * scale))
    slide = 0.012 * np.repeat([1.0, 0.0, -1.0, 0.0], seg)
    t = np.arange(bursts * len(slide)) / fs
    chirp = 2.5e-3 * signal.chirp(t, 10.0, t[-1], 50.0, method="logarithmic")
    for k in range(0, bursts, 2):
        pair("chirp", slide + chirp[k * len(slide) : (k + 1) * len(slide)])
        pieces[-2] = ("chirp", -slide + chirp[(k + 1) * len(slide) : (k + 2) * len(slide)])
    torque = np.concatenate([x for _, x in pieces])
    part = tuple(name for name, x in pieces for _ in range(len(x)))
    limit = round(duration * fs)
    if len(torque) > limit:
        raise ValueError(f"the plan's parts take {len(torque) / fs:.1f} s, more than duration={duration!r} s")
    hold = base.imbalance_torque
    command = np.clip((hold + torque) / tmax, -1.0, 1.0)
    return Plan(command, part, fs)


def write_plan(plan: Plan, path: str | Path) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(PLAN_COLUMNS)
        for t, u, part in zip(plan.time, plan.command, plan.part, strict=True):
            w.writerow([f"{t:.6f}", repr(float(u)), part])


def _read_csv(path: Path, required: Sequence[str], what: str) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{what} {str(path)!r} is empty")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in required if c not in header]
    if missing:
        raise ValueError(f"{what} {str(path)!r} lacks column(s) {missing}; it needs {list(required)}")
    body = [r for r in rows[1:] if r]
    bad = [i for i, r in enumerate(body) if len(r) != len(header)]
    if bad:
        raise ValueError(f"{what} {str(path)!r}: row {bad[0] + 2} has {len(body[bad[0]])} fields, the header {len(header)}")
    return header, body


def _column(header: list[str], body: list[list[str]], name: str, what: str) -> np.ndarray:
    i = header.index(name)
    try:
        x = np.array([float(r[i]) for r in body])
    except ValueError as err:
        raise ValueError(f"{what}: column {name!r} holds a non-number ({err})") from None
    if not np.isfinite(x).all():
        k = int(np.flatnonzero(~np.isfinite(x))[0])
        raise ValueError(f"{what}: column {name!r} holds NaN or infinity (row {k + 2})")
    return x


def _check_time(t: np.ndarray, sample_rate: float, what: str) -> None:
    if len(t) < 2:
        raise ValueError(f"{what} has {len(t)} row(s): too short")
    dt = np.diff(t)
    if (dt <= 0).any():
        k = int(np.flatnonzero(dt <= 0)[0])
        raise ValueError(f"{what}: time_s is not increasing at row {k + 3} ({t[k]!r} then {t[k + 1]!r} s)")
    period = 1.0 / sample_rate
    rate = 1.0 / float(np.median(dt))
    if abs(rate - sample_rate) > 1e-3 * sample_rate or np.abs(dt - period).max() > 0.2 * period:
        raise ValueError(
            f"{what}: sampled at {rate:.4g} Hz (steps {dt.min():.4g}-{dt.max():.4g} s); the plant's sample_rate is "
            f"{sample_rate:g} Hz, evenly spaced (resample the log, or give --params with the rig's sample_rate)"
        )


def read_plan(path: str | Path, sample_rate: float) -> Plan:
    what = f"plan {str(path)!r}"
    header, body = _read_csv(Path(path), PLAN_COLUMNS[:2], "plan")
    t = _column(header, body, "time_s", what)
    u = _column(header, body, "command", what)
    _check_time(t, sample_rate, what)
    if np.abs(u).max() > 1.0:
        raise ValueError(f"{what}: commands must lie in [-1, 1] (fractions of the maximum torque)")
    part = tuple(r[header.index("part")] for r in body) if "part" in header else ("",) * len(u)
    return Plan(u, part, sample_rate)


# --- the log -------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Log:
    """One row per sample: the sensors read at ``time`` (s) and the ``command`` issued right after (fraction of
    ``max_torque``; the plant applies it over the next period), the strain gauge's A/D reading ``gauge_V`` (V),
    the encoder's count ``encoder_counts`` and, where a load cell measured it, the external force on the payload
    ``external_force`` (N, up positive; None: none acted)."""

    time: np.ndarray
    command: np.ndarray
    gauge_V: np.ndarray
    encoder_counts: np.ndarray
    external_force: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.time)


def write_log(log: Log, path: str | Path) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(LOG_COLUMNS if log.external_force is not None else REQUIRED_LOG_COLUMNS)
        force = log.external_force if log.external_force is not None else [None] * len(log)
        for t, u, v, c, f in zip(log.time, log.command, log.gauge_V, log.encoder_counts, force, strict=True):
            row = [f"{t:.6f}", repr(float(u)), f"{v:.6f}", str(int(c))]
            w.writerow(row if f is None else [*row, repr(float(f))])


def read_log(path: str | Path, params: PlantParams) -> Log:
    """Read and check a log against the known fields ``params`` (sample rate, A/D range): one ``ValueError`` per
    problem (a missing column, NaN, time not increasing, another sample rate, a saturated gauge, too short)."""
    what = f"log {str(path)!r}"
    header, body = _read_csv(Path(path), REQUIRED_LOG_COLUMNS, "log")
    cols = {c: _column(header, body, c, what) for c in LOG_COLUMNS if c in header}
    _check_time(cols["time_s"], params.sample_rate, what)
    seconds = len(body) / params.sample_rate
    if seconds < MIN_LOG_SECONDS:
        raise ValueError(
            f"{what} lasts {seconds:.2f} s: too short to determine the friction and the cable (at least "
            f"{MIN_LOG_SECONDS:g} s: a rest, one breakaway cycle and the steps; plan --duration {MIN_PLAN_SECONDS:g})"
        )
    if np.abs(cols["command"]).max() > 1.0:
        raise ValueError(f"{what}: commands must lie in [-1, 1] (fractions of the maximum torque)")
    v = cols["gauge_V"]
    edge = params.adc_range - params.adc_lsb
    saturated = np.abs(v) >= edge
    if saturated.any():
        k = int(np.flatnonzero(saturated)[0])
        raise ValueError(
            f"{what}: the gauge is saturated ({int(saturated.sum())} samples at the A/D's +/-{params.adc_range:g} V, "
            f"first at row {k + 2}): the tension left the range the fit can see; lower the plan's amplitudes"
        )
    counts = cols["encoder_counts"]
    if np.any(counts != np.round(counts)):
        raise ValueError(f"{what}: encoder_counts must be whole counts")
    return Log(cols["time_s"], cols["command"], v, counts, cols.get("external_force_N"))


#: the centering loop's stiffness and damping at the payload (N m of torque per m and per m/s of encoder travel)
CENTERING_STIFFNESS = 0.05
CENTERING_DAMPING = 0.035


def centering(counts: float, previous_counts: float, params: PlantParams) -> float:
    """The command (fraction of ``max_torque``) the plan's player adds to keep the payload near where it started:
    ``-(K z + C v) / max_torque`` with ``z`` the encoder's travel (``counts`` x angle per count x radius, m), ``v``
    its first difference x sample rate (m/s), ``K`` = :data:`CENTERING_STIFFNESS`, ``C`` =
    :data:`CENTERING_DAMPING`.  A weak loop (2 rad/s, 0.7 damped on the nominal rig): a servo offset or imbalance
    would otherwise walk the payload to an end stop over the plan (open loop, a 1 mN m offset does within a
    minute).  The log records the command sent, centering included, and the fit uses that."""
    step = params.encoder_resolution * params.pulley_radius
    z = counts * step
    v = (counts - previous_counts) * step * params.sample_rate
    return -(CENTERING_STIFFNESS * z + CENTERING_DAMPING * v) / params.max_torque


def _check_no_sensing_delay(params: PlantParams) -> None:
    """The log format and the fit take the sensors as read one sample before the command acts; a rig with an extra
    sensing delay (a ``sensing_delay`` field, where PlantParams has one) is not modelled here yet."""
    delay = getattr(params, "sensing_delay", 0)
    if delay:
        raise ValueError(f"sensing_delay={delay!r}: identification models no sensing delay beyond the loop's one sample")


def simulate_log(plan: Plan, params: PlantParams, seed: int = 0, *, centered: bool = True) -> Log:
    """Run ``plan`` through the env's plant (``gc_env/GravityCompensation-v0``, at rest at mid-stroke, no
    external force) with its sensors, noise drawn from ``seed``: the log a rig of ``params`` would record.
    ``centered``: add the :func:`centering` loop to the plan's commands (as the plan's player does)."""
    import gymnasium as gym

    from . import scenarios as sc

    _check_no_sensing_delay(params)
    if abs(plan.sample_rate - params.sample_rate) > 1e-9 * params.sample_rate:
        raise ValueError(f"the plan runs at {plan.sample_rate:g} Hz, the rig's sample_rate is {params.sample_rate:g} Hz")
    n = len(plan.command)
    env = gym.make("gc_env/GravityCompensation-v0", params=params, scenario=sc.rest(), max_episode_steps=n + 1)
    try:
        env.reset(seed=seed)
        plant = env.unwrapped.plant
        gauge = np.empty(n)
        counts = np.empty(n)
        force = np.empty(n)
        sent = np.empty(n)
        info = plant.info(0)
        for k in range(n):
            # the A/D level the controller read (obs[0] is it, calibrated to newtons with the rig's gauge fields)
            gauge[k] = plant.obs[0, 0] * params.gauge_gain + params.gauge_offset
            counts[k] = plant.state[0, dyn.S_COUNTS]
            force[k] = info["external_force"]
            u = plan.command[k]
            if centered:
                u += centering(counts[k], counts[k - 1] if k else counts[k], params)
            sent[k] = u = min(max(u, -1.0), 1.0)
            _, _, terminated, _, info = env.step(np.array([u]))
            if terminated and k < n - 1:
                raise ValueError(
                    f"the plan ended the run at {k / params.sample_rate:.2f} s ({info['termination_reason']}): unsafe on this rig"
                )
    finally:
        env.close()
    # the A/D levels exactly (the float arithmetic of the calibration and back leaves a few ulp)
    lsb = params.adc_lsb
    gauge = (np.floor((gauge + params.adc_range) / lsb) + 0.5) * lsb - params.adc_range
    return Log(plan.time.copy(), sent, gauge, counts, None)


# --- the plant's kernel on a batch of parameter sets ----------------------------------------------------------------


@njit()
def _run_segments(
    states: np.ndarray,
    params: np.ndarray,
    weights: np.ndarray,
    command: np.ndarray,
    force: np.ndarray,
    starts: np.ndarray,
    stops: np.ndarray,
    tension: np.ndarray,
    angle: np.ndarray,
    codes: np.ndarray,
) -> None:
    """Simulate plant ``b`` (``params[b]``) over each segment ``j`` from ``states[b, j]``, noise-free: the
    commands issued at samples ``starts[j] .. stops[j] - 1``; the cable tension at the payload and the pulley
    angle after each step into ``tension[b, k + 1]`` / ``angle[b, k + 1]`` (the sensors at sample ``k + 1``)."""
    n_sub = int(params[0, dyn.P_NSUB])
    f_sub = np.zeros(n_sub)
    support = np.zeros(n_sub)
    gain = np.ones(n_sub)
    obs = np.zeros(dyn.OBS_SIZE)
    for b in range(params.shape[0]):
        for j in range(starts.shape[0]):
            s = states[b, j].copy()
            tension[b, starts[j]] = s[dyn.S_T1]
            angle[b, starts[j]] = s[dyn.S_TH]
            for k in range(starts[j], stops[j]):
                f_sub[:] = force[k]
                _, code = dyn._step_one(s, params[b], weights, command[k], f_sub, support, gain, 0.0, obs)
                if k + 1 < tension.shape[1]:
                    tension[b, k + 1] = s[dyn.S_T1]
                    angle[b, k + 1] = s[dyn.S_TH]
                if code != 0 and codes[b] == 0:
                    codes[b] = code


def simulate_outputs(
    plants: Sequence[PlantParams],
    log: Log,
    segments: Sequence[tuple[int, int]],
    initial_height: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The noise-free tension at the payload (N) and pulley angle (rad) of each plant over ``segments`` of ``log``
    (``(start, stop)`` sample ranges, each starting from rest at ``initial_height[j]`` m with the command issued
    before it): arrays (plants, samples), NaN outside the segments, and each plant's termination code (0: none)."""
    n = len(log)
    starts = np.array([a for a, _ in segments], dtype=np.int64)
    stops = np.array([min(b, n) for _, b in segments], dtype=np.int64)
    z0 = np.zeros(len(segments)) if initial_height is None else np.asarray(initial_height, dtype=float)
    force = np.zeros(n) if log.external_force is None else log.external_force
    rows = np.array([dyn.pack_params(p) for p in plants])
    states = np.empty((len(plants), len(segments), dyn.STATE_SIZE))
    for b, p in enumerate(plants):
        for j, a in enumerate(starts):
            previous = log.command[a - 1] if a > 0 else log.command[0]
            states[b, j] = dyn.initial_state(p, float(z0[j]), 0.0, float(force[a]), float(previous))
    tension = np.full((len(plants), n), np.nan)
    angle = np.full((len(plants), n), np.nan)
    codes = np.zeros(len(plants), dtype=np.int64)
    weights = np.ones(dyn.WEIGHT_SIZE)
    weights[dyn.W_TERM] = 0.0
    _run_segments(states, rows, weights, log.command, force, starts, stops, tension, angle, codes)
    return tension, angle, codes


# --- the fit -------------------------------------------------------------------------------------------------------

#: a rest: the encoder still for this long (s); the cable modes have decayed and the next segment starts from rest
REST_SECONDS = 0.6
#: the low-pass of the rigid regressor (Hz): below the cable modes (about 18 Hz and 28 Hz)
REGRESSOR_CUTOFF = 6.0
#: the torque balance's low-pass (Hz): lower still, where the counterweight follows the pulley
TORQUE_CUTOFF = 6.0
#: pulley speed above which the regressor takes a sample as sliding (rad/s; many Stribeck velocities)
SLIDING_SPEED = 2.0
#: a load cell's force must spread this much (N, std) to calibrate the gauge
LOAD_CELL_SPREAD = 0.01
#: every HOLDOUT_EVERY-th segment (from the second) is held back from the fit, for the report
HOLDOUT_EVERY = 5
#: the residuals' blocks (s) for the cluster-robust covariance: samples within a block are correlated
BLOCK_SECONDS = 1.0
#: the encoder residual: its travel over this many samples, in units of ENCODER_SIGMA counts
VELOCITY_SAMPLES = 10
ENCODER_SIGMA = 1.0
#: the finite-difference step of the Jacobian in the fit's coordinates (stick-slip makes smaller steps noisy)
FD_STEP = 1e-2
#: how report.md describes its intervals (one description: what :func:`fit` does)
INTERVALS_NOTE = (
    "Each 95% interval is the value +- q standard errors; the standard error combines the fit's own (the Jacobians' "
    "sandwich covariance: the noise) with the spread of the parametric bootstrap's refits where there are any (the "
    "stick-slip timing the stages trade off), and q is then Student's quantile for that many refits (1.96 without). "
    "A positive quantity whose interval would reach zero takes it on the log scale (value x/ exp(q se / value)). "
    "docs/identification.md gives their measured coverage."
)
#: refits of the parametric bootstrap that widens the intervals (each about as long as the fit itself)
BOOTSTRAP = 6
#: the report warns where the held-back gauge residual's RMS exceeds this many times the gauge's noise
WARN_FACTOR = 25.0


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
        return next(e for e in self.estimates if e.name == name)


def find_segments(log: Log, params: PlantParams) -> list[tuple[int, int]]:
    """Sample ranges of the log that each start from rest (the encoder still for :data:`REST_SECONDS`) and run to
    the next such start (the last to the end of the log)."""
    w = round(REST_SECONDS * params.sample_rate)
    c = log.encoder_counts
    moved = np.concatenate([[True], c[1:] != c[:-1]])
    # still[k]: no count changed over samples k - w + 1 .. k
    last_move = np.maximum.accumulate(np.where(moved, np.arange(len(c)), 0))
    still = np.arange(len(c)) - last_move >= w
    starts = []
    k = 0
    while k < len(c):
        if still[k]:
            starts.append(k)
            # the next start: after the payload has moved again
            nxt = np.flatnonzero(moved[k:])
            if nxt.size == 0:
                break
            k += int(nxt[0])
        k += 1
    if not starts:
        return []
    bounds = [*starts, len(c)]
    return [(a, b) for a, b in itertools.pairwise(bounds) if b - a > 1]


def breakaway_torque(log: Log, params: PlantParams, segments: Sequence[tuple[int, int]], imbalance: float) -> float:
    """The static friction from the log's slow breakaways: the median net torque on the pulley (command plus
    ``imbalance``, the regressor's ``c0``) at the sample where the encoder first moves after a rest, over the
    breakaways under a slowly changing command (a step's breakaway overshoots), N m; NaN without any."""
    u = log.command * params.max_torque
    applied = np.concatenate([[u[0], u[0]], u[:-2]])  # the torque over the period before sample k
    torques = []
    for a, b in segments:
        c = log.encoder_counts[a:b]
        moved = np.flatnonzero(c != c[0])
        if moved.size == 0 or moved[0] < 2:
            continue
        k = a + int(moved[0])
        net = applied[k] + imbalance
        # slow: the command changed by under 3% of the net torque per sample over the 5 samples before
        slope = np.abs(np.diff(applied[max(k - 6, 0) : k + 1]))
        if slope.size and slope.max() < 0.03 * abs(net):
            torques.append(abs(net))
    return float(np.median(torques)) if torques else math.nan


#: a quiet rest for the gauge's noise: the encoder still this long (s), the payload's cable done ringing
QUIET_SECONDS = 1.0


def gauge_noise(log: Log, params: PlantParams) -> tuple[float, float]:
    """The gauge's noise (V, std) and its standard error from the log's quiet rests (the encoder still for
    :data:`QUIET_SECONDS` under an unchanged command: the tension is constant there): maximum likelihood of a
    normal reading quantised by the A/D (each rest its own mean, one noise), by ``scipy.optimize.minimize``; the
    standard error from the likelihood's curvature.  The noise is below the A/D's step, where ``std^2 - lsb^2 / 12``
    would be biased."""
    from scipy.special import ndtr

    fs = params.sample_rate
    w = round(QUIET_SECONDS * fs)
    c = log.encoder_counts
    moved = np.concatenate([[True], c[1:] != c[:-1]])
    last_move = np.maximum.accumulate(np.where(moved, np.arange(len(c)), 0))
    u = log.command
    changed = np.concatenate([[True], u[1:] != u[:-1]])
    last_change = np.maximum.accumulate(np.where(changed, np.arange(len(u)), 0))
    since = np.arange(len(c)) - np.maximum(last_move, last_change)
    quiet = since >= w
    stretch = np.maximum(last_move, last_change)[quiet]
    values = log.gauge_V[quiet]
    if values.size < 100:
        raise ValueError(
            f"the log has {values.size} samples of quiet rest (encoder and command still for {QUIET_SECONDS:g} s): "
            f"too few for the gauge's noise (the plan starts with a 5 s rest)"
        )
    ids, inverse = np.unique(stretch, return_inverse=True)
    lsb = params.adc_lsb
    means0 = np.array([values[inverse == j].mean() for j in range(len(ids))])

    def nll(theta: np.ndarray) -> float:
        sigma = math.exp(theta[0])
        mu = theta[1:][inverse]
        p = ndtr((values + 0.5 * lsb - mu) / sigma) - ndtr((values - 0.5 * lsb - mu) / sigma)
        return -float(np.sum(np.log(np.maximum(p, 1e-300))))

    theta0 = np.concatenate([[math.log(max(float(np.std(values - means0[inverse])), lsb / 10))], means0])
    sol = optimize.minimize(nll, theta0, method="L-BFGS-B")
    sigma = math.exp(sol.x[0])

    # the curvature of the profile likelihood in log sigma (the means re-fitted), by central differences
    def profile(ls: float) -> float:
        inner = optimize.minimize(lambda m: nll(np.concatenate([[ls], m])), sol.x[1:], method="L-BFGS-B")
        return float(inner.fun)

    h = 0.02
    curv = (profile(sol.x[0] + h) - 2 * float(sol.fun) + profile(sol.x[0] - h)) / h**2
    se_log = 1.0 / math.sqrt(curv) if curv > 0 else math.inf
    return sigma, sigma * se_log


def _filtered(x: np.ndarray, fs: float, cutoff: float = 0.0) -> np.ndarray:
    b, a = signal.butter(4, (cutoff or REGRESSOR_CUTOFF) / (0.5 * fs))
    return signal.filtfilt(b, a, x)


def rigid_regressor(log: Log, params: PlantParams, segments: Sequence[tuple[int, int]]) -> Regression:
    """The rigid model's two regressions, linear in their parameters, on filtered derivatives of the encoder angle:

    * torque, on sliding samples: ``u = I a + D w + Tc sgn(w) - c0`` with ``I = J + R^2 (m1 + m2)`` and
      ``c0 = R g (m2 - m1) + servo offset``;
    * gauge, on every sample: ``V = k R a + V0 - s V''`` with ``k = gauge_gain * m1``, ``V0 = k g + go`` (the
      reading at rest) and ``s = m1 L1 / EA`` (the payload's cable stretch: near the modes the payload overshoots
      the pulley).
    """
    fs = params.sample_rate
    res = params.encoder_resolution
    theta = np.zeros(len(log))
    tq = np.zeros(len(log))
    force = np.zeros(len(log)) if log.external_force is None else log.external_force
    u = log.command * params.max_torque
    # the torque over (k - 1, k] is the command issued at k - 2 (one sample of delay): centred on sample k, the
    # mean of the commands issued at k - 2 and k - 1
    applied = np.concatenate([[u[0], u[0]], 0.5 * (u[:-2] + u[1:-1])])
    mask_slide = np.zeros(len(log), dtype=bool)
    mask_all = np.zeros(len(log), dtype=bool)
    w_all = np.zeros(len(log))
    w_slow = np.zeros(len(log))
    a_slow = np.zeros(len(log))
    a_all = np.zeros(len(log))
    v_all = np.zeros(len(log))
    f_all = np.zeros(len(log))
    edge = round(0.1 * fs)
    for a, b in segments:
        th = _filtered(log.encoder_counts[a:b] * res, fs) if b - a > 30 else log.encoder_counts[a:b] * res
        w = np.gradient(th, 1.0 / fs)
        acc = np.gradient(w, 1.0 / fs)
        theta[a:b] = th
        w_all[a:b], a_all[a:b] = w, acc
        # the torque balance on a lower cutoff: the counterweight on its cable overshoots the pulley too
        th_slow = _filtered(th, fs, TORQUE_CUTOFF) if b - a > 30 else th
        w_slow[a:b] = np.gradient(th_slow, 1.0 / fs)
        a_slow[a:b] = np.gradient(w_slow[a:b], 1.0 / fs)
        tq[a:b] = _filtered(applied[a:b], fs, TORQUE_CUTOFF) if b - a > 30 else applied[a:b]
        v_all[a:b] = _filtered(log.gauge_V[a:b], fs) if b - a > 30 else log.gauge_V[a:b]
        f_all[a:b] = _filtered(force[a:b], fs) if b - a > 30 else force[a:b]
        inner = np.zeros(b - a, dtype=bool)
        inner[edge : b - a - edge] = True
        fast = np.abs(w) > SLIDING_SPEED
        # a sample well inside a slide: sliding the same way for 0.1 s either side
        sgn = np.sign(w) * fast
        steady = signal.convolve(sgn, np.ones(2 * edge + 1), mode="same")
        mask_slide[a:b] = inner & (np.abs(steady) >= 2 * edge + 1 - 1e-9)
        mask_all[a:b] = inner
    s = mask_slide
    if s.sum() < 50:
        raise ValueError("the log has too little sliding motion to identify the inertia and the friction")
    r = params.pulley_radius
    blocks = (np.arange(len(log)) // round(BLOCK_SECONDS * fs)).astype(np.int64)
    # an external force F on the payload adds R F to the torque balance and -gg F to the gauge
    A = np.column_stack([a_slow[s], w_slow[s], np.sign(w_slow[s]), -np.ones(s.sum())])
    coef, cov_t = _ols(A, tq[s] + r * f_all[s], blocks[s])
    m = mask_all
    # the payload's acceleration is the pulley's less the cable stretch's, e1'' = (L1 / EA) T1'' = (L1 / EA) V'' / gg:
    # near the modes the payload on its cable overshoots the pulley (x1.15 at 6 Hz), so V'' is a regressor too
    vpp = np.zeros(len(log))
    for a, b in segments:
        vpp[a:b] = np.gradient(np.gradient(v_all[a:b], 1.0 / fs), 1.0 / fs)
    # a load cell calibrates the gauge only where its force varies (a constant one is the reading at rest's)
    load_cell = log.external_force is not None and float(np.std(log.external_force)) > LOAD_CELL_SPREAD
    G = np.column_stack([r * a_all[m], np.ones(m.sum()), -vpp[m]] + ([-f_all[m]] if load_cell else []))
    gcoef, cov_g = _ols(G, v_all[m], blocks[m])
    names_t = ("rigid_inertia", "pulley_damping", "coulomb_friction", "imbalance")
    names_g = ("gauge_m1", "gauge_at_rest", "stretch") + (("gauge_gain",) if load_cell else ())
    values = dict(zip(names_t, map(float, coef), strict=True)) | dict(zip(names_g, map(float, gcoef), strict=True))
    return Regression(values, {names_t: cov_t, names_g: cov_g}, mask_slide)


@dataclass(frozen=True)
class Regression:
    """The rigid regressor's estimates (``rigid_inertia`` kg m^2, ``pulley_damping`` N m s/rad,
    ``coulomb_friction`` N m, ``imbalance`` = R g (m2 - m1) + servo offset, N m; ``gauge_m1`` = gauge gain x m1,
    V s^2/m; ``gauge_at_rest`` = gauge_m1 g + gauge offset, V; ``stretch`` = m1 L1 / EA, s^2; with a load cell
    ``gauge_gain``) and the cluster-robust covariance of each regression (names -> matrix)."""

    values: dict[str, float]
    covariances: dict[tuple[str, ...], np.ndarray]
    sliding: np.ndarray
    """the samples the torque regression used: well inside a slide (one way for 0.1 s either side)"""

    def stderr(self, name: str) -> float:
        for names, cov in self.covariances.items():
            if name in names:
                i = names.index(name)
                return float(math.sqrt(max(cov[i, i], 0.0)))
        raise KeyError(name)


def _ols(A: np.ndarray, y: np.ndarray, blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least squares ``A c = y`` and the covariance of ``c`` robust to correlation within ``blocks`` (the sandwich
    ``(A'A)^-1 (sum_b A_b' e_b e_b' A_b) (A'A)^-1``)."""
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return coef, _sandwich(A, y - A @ coef, blocks)


def _sandwich(J: np.ndarray, e: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """Cluster-robust covariance of least-squares coefficients with Jacobian ``J`` and residuals ``e``."""
    scores = J * e[:, None]
    order = np.argsort(blocks, kind="stable")
    _, first = np.unique(blocks[order], return_index=True)
    sums = np.add.reduceat(scores[order], first, axis=0)
    bread = np.linalg.pinv(J.T @ J)
    n_blocks = len(first)
    correction = n_blocks / max(n_blocks - 1, 1)
    return correction * bread @ (sums.T @ sums) @ bread


def _natural(p: PlantParams) -> dict[str, float]:
    """The fit's natural coordinates of a rig: what the log determines well gets a coordinate of its own (the
    gauge's volts per m/s^2 of payload acceleration ``gauge_gain * m1``, its reading at rest, the rigid inertia, the
    torque holding the payload), apart from the weakly determined splits (m1 from the gauge gain, the pulley's
    inertia from the masses)."""
    r, g = p.pulley_radius, p.gravity
    return {
        "gauge_m1": p.gauge_gain * p.payload_mass,
        "payload_mass": p.payload_mass,
        "rigid_inertia": p.pulley_inertia + r * r * (p.payload_mass + p.counterweight_mass),
        "pulley_inertia": p.pulley_inertia,
        "pulley_damping": p.pulley_damping,
        "static_friction": p.static_friction,
        "coulomb_friction": p.coulomb_friction,
        "stribeck_velocity": p.stribeck_velocity,
        "cable_axial_stiffness": p.cable_axial_stiffness,
        "cable_loss_time": p.cable_loss_time,
        "gauge_at_rest": p.gauge_gain * p.payload_mass * g + p.gauge_offset,
        "imbalance": r * g * (p.counterweight_mass - p.payload_mass) + p.servo_offset,
    }


def _fields_of(known: PlantParams, v: dict[str, float]) -> dict[str, float]:
    """PlantParams fields from the fit's natural coordinates ``v`` (see :func:`_natural`)."""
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


#: the natural coordinates each stage of the fit estimates, in the order of the covariance
REGRESSED = ("pulley_damping", "coulomb_friction", "imbalance", "gauge_m1", "gauge_at_rest")
FRICTION_STAGE = ("static_friction", "stribeck_velocity", "rigid_inertia")
CABLE_STAGE = ("payload_mass", "pulley_inertia", "cable_axial_stiffness", "cable_loss_time")
#: the band the stages see (Hz): the friction stage below it, the cable stage above it
SPLIT_HZ = 8.0
#: the friction stage's loss: a stick or a breakaway a sample off leaves a spike the plain sum of squares would chase
FRICTION_LOSS = "soft_l1"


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
    are ``known``'s (default Table 2).

    Three stages, each estimate with the covariance of its own stage (combined by the delta method):

    1. the rigid regressor (:func:`rigid_regressor`, linear least squares): the damping, Coulomb friction,
       imbalance torque, the gauge's volts per m/s^2 of payload acceleration (gauge gain x m1) and its reading at
       rest (and the rigid inertia, the next stage's start);
    2. output error on the plant's kernel below :data:`SPLIT_HZ` (gauge and encoder travel): static friction,
       Stribeck velocity and the rigid inertia, started at the slow breakaways' torque (:func:`breakaway_torque`);
    3. output error on the gauge above :data:`SPLIT_HZ` (the cable's ringing): the payload mass (hence the gauge
       gain), the pulley's inertia (hence the counterweight mass), the cable's stiffness and loss time.

    ``scipy.optimize.least_squares`` does the output-error fits (trust region reflective, a batched
    finite-difference Jacobian: every perturbed rig in one kernel call).
    """
    start_time = time.perf_counter()
    known = PlantParams() if known is None else known
    _check_no_sensing_delay(known)
    fs = known.sample_rate
    segments = find_segments(log, known)
    if len(segments) < 4:
        raise ValueError(
            f"the log has {len(segments)} rest(s) of {REST_SECONDS:g} s with the encoder still: the fit needs at least "
            f"4 (a log of the plan: python -m gc_env.identify plan)"
        )
    # the first segment is from the log's first rest: keep it in the fit (it holds the gauge at rest)
    held = tuple(range(1, len(segments), holdout_every)) if holdout_every else ()
    train = [s for i, s in enumerate(segments) if i not in held]
    res = known.encoder_resolution
    heights = tuple(float(log.encoder_counts[a] * res * known.pulley_radius) for a, _ in segments)
    reg = rigid_regressor(log, known, train)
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
    static = breakaway_torque(log, known, train, v["imbalance"])
    nat = {
        **{k: v[k] for k in ("rigid_inertia", "pulley_damping", "coulomb_friction", "imbalance", "gauge_m1", "gauge_at_rest")},
        "static_friction": static if static > v["coulomb_friction"] else 2.0 * v["coulomb_friction"],
        "stribeck_velocity": known.stribeck_velocity,
        "payload_mass": m1,
        "pulley_inertia": known.pulley_inertia,
        "cable_axial_stiffness": known.cable_axial_stiffness,
        "cable_loss_time": known.cable_loss_time,
    }
    lsb = known.adc_lsb
    a0, b0 = segments[0]
    quiet = log.gauge_V[a0 : min(b0, a0 + round(2.0 * fs))]
    sigma_v = max(float(np.std(quiet)), lsb / math.sqrt(12.0))
    train_mask = np.zeros(len(log), dtype=bool)
    for a, b in train:
        train_mask[a:b] = True
    train_mask[: a0 + round(0.2 * fs)] = False  # the filters' start-up
    train_idx = np.flatnonzero(train_mask)
    seg_start = np.zeros(len(log), dtype=np.int64)
    for a, b in segments:
        seg_start[a:b] = a
    measured_angle = log.encoder_counts * res
    whole = [(a0, len(log))]  # one run from the first rest (a restart at each rest would start the cable still)
    b_lo, a_lo = signal.butter(2, SPLIT_HZ / (0.5 * fs))
    b_hi, a_hi = signal.butter(2, SPLIT_HZ / (0.5 * fs), btype="high")

    def plant(values: dict[str, float]) -> PlantParams:
        return known.replace(**_fields_of(known, values))

    def simulated(plants: list[PlantParams]) -> tuple[np.ndarray, np.ndarray]:
        tension, angle, _ = simulate_outputs(plants, log, whole, np.array([heights[0]]))
        volts = np.array([[p.gauge_gain] for p in plants]) * tension + np.array([[p.gauge_offset] for p in plants])
        return volts, angle

    def gauge_residual(volts: np.ndarray) -> np.ndarray:
        return np.nan_to_num((volts - log.gauge_V) / sigma_v)

    def travel_residual(angle: np.ndarray) -> np.ndarray:
        k = np.arange(len(log))
        back = np.maximum(k - VELOCITY_SAMPLES, seg_start)
        d = (angle - angle[:, back]) - (measured_angle - measured_angle[back])
        return np.nan_to_num(d / (ENCODER_SIGMA * res))

    def friction_residuals(plants: list[PlantParams]) -> np.ndarray:
        volts, angle = simulated(plants)
        rv = signal.filtfilt(b_lo, a_lo, gauge_residual(volts), axis=1)[:, train_idx]
        ra = signal.filtfilt(b_lo, a_lo, travel_residual(angle), axis=1)[:, train_idx]
        return np.concatenate([rv, ra], axis=1)

    # the cable stage reads the ringing while the pulley slides: a stick or a breakaway simulated a sample early or
    # late would ring too, and the cable's fields would bend to it
    cable_idx = np.flatnonzero(train_mask & reg.sliding)

    def cable_residuals(plants: list[PlantParams]) -> np.ndarray:
        volts, _ = simulated(plants)
        return signal.filtfilt(b_hi, a_hi, gauge_residual(volts), axis=1)[:, cable_idx]

    def stage(names: Sequence[str], residuals_of: object, loss: str) -> np.ndarray:
        """Fit ``names`` (the log of each one's factor on its start), the rest of ``nat`` held; updates ``nat``
        and returns the covariance of the natural values of ``names``."""
        start = {k: nat[k] for k in names}
        lo = np.array([math.log(0.2)] * len(names))
        hi = np.array([math.log(5.0)] * len(names))
        if "static_friction" in names:  # breakaway at or above the Coulomb friction
            lo[list(names).index("static_friction")] = math.log(nat["coulomb_friction"] / start["static_friction"])

        def values(x: np.ndarray) -> dict[str, float]:
            return {**nat, **{k: start[k] * math.exp(float(xi)) for k, xi in zip(names, x, strict=True)}}

        def batch(xs: list[np.ndarray]) -> np.ndarray:
            return residuals_of([plant(values(x)) for x in xs])  # type: ignore[operator]

        def jac(x: np.ndarray) -> np.ndarray:
            xs = [x]
            steps = []
            for i in range(len(names)):
                h = FD_STEP if x[i] + FD_STEP <= hi[i] else -FD_STEP
                xi = x.copy()
                xi[i] += h
                xs.append(xi)
                steps.append(h)
            out = batch(xs)
            return ((out[1:] - out[0]) / np.array(steps)[:, None]).T

        x0 = np.clip(np.zeros(len(names)), lo + 1e-9, hi - 1e-9)
        sol = optimize.least_squares(
            lambda x: batch([x])[0], x0, jac=jac, bounds=(lo, hi), method="trf", x_scale="jac", loss=loss,
            max_nfev=max_nfev, ftol=1e-10, xtol=1e-10,
        )  # fmt: skip
        nat.update(values(sol.x))
        J = jac(sol.x)
        e = batch([sol.x])[0]
        idx = train_idx if residuals_of is friction_residuals else cable_idx
        blocks = np.tile(idx // round(BLOCK_SECONDS * fs), len(e) // len(idx))
        cov_x = _sandwich(J, e, blocks)
        scale = np.array([nat[k] for k in names])  # d value / d x = value
        return cov_x * np.outer(scale, scale)

    cov_friction = stage(FRICTION_STAGE, friction_residuals, FRICTION_LOSS)
    cable_names = CABLE_STAGE if not load_cell else CABLE_STAGE[1:]
    cov_cable = stage(cable_names, cable_residuals, "linear")
    # the covariance of every natural coordinate: the stages' blocks (each stage held the others' values)
    order = (*REGRESSED, *FRICTION_STAGE, *CABLE_STAGE)
    cov = np.zeros((len(order), len(order)))

    def put(names: Sequence[str], block: np.ndarray) -> None:
        idx = [order.index(k) for k in names]
        cov[np.ix_(idx, idx)] = block

    torque_names, gauge_names = list(reg.covariances)
    tn = [k for k in torque_names if k in REGRESSED]
    put(tn, reg.covariances[torque_names][np.ix_(*[[torque_names.index(k) for k in tn]] * 2)])
    gn = [k for k in ("gauge_m1", "gauge_at_rest") if k in REGRESSED]
    put(gn, reg.covariances[gauge_names][np.ix_(*[[gauge_names.index(k) for k in gn]] * 2)])
    put(FRICTION_STAGE, cov_friction)
    put(cable_names, cov_cable)
    if load_cell:  # m1 = gauge_m1 / gauge_gain, both from the gauge's regression
        cg = reg.covariances[gauge_names]
        i, j = gauge_names.index("gauge_m1"), gauge_names.index("gauge_gain")
        grad = np.array([1.0 / v["gauge_gain"], -v["gauge_m1"] / v["gauge_gain"] ** 2])
        put(["payload_mass"], np.array([[grad @ cg[np.ix_([i, j], [i, j])] @ grad]]))
    fitted = plant(nat)
    center = np.array([nat[k] for k in order])

    def fields_at(x: np.ndarray) -> dict[str, float]:
        return _fields_of(known, dict(zip(order, map(float, x), strict=True)))

    base_fields = fields_at(center)
    grads = {name: np.zeros(len(order)) for name in FITTED}
    for i in range(len(order)):
        h = 1e-6 * abs(center[i]) if center[i] else 1e-9
        up, down = center.copy(), center.copy()
        up[i] += h
        down[i] -= h
        fu, fd = fields_at(up), fields_at(down)
        for name in FITTED:
            grads[name][i] = (fu[name] - fd[name]) / (2 * h)
    method = {k: "rigid regressor (linear least squares)" for k in ("pulley_damping", "coulomb_friction")}
    method |= {k: "output error below 8 Hz (gauge, encoder)" for k in FRICTION_STAGE}
    method |= {k: "output error above 8 Hz (gauge), with the regressor" for k in CABLE_STAGE}
    method |= {k: "combination of the regressor and the cable stage" for k in
               ("counterweight_mass", "gauge_gain", "gauge_offset", "servo_offset")}  # fmt: skip
    estimates = []
    for name in FITTED:
        se = float(math.sqrt(max(grads[name] @ cov @ grads[name], 0.0)))
        value = float(base_fields[name])
        unit = PlantParams.__dataclass_fields__[name].metadata["unit"]
        estimates.append(Estimate(name, value, se, *interval(name, value, se, 1.96), unit, method[name]))

    def volts_of(p: PlantParams) -> np.ndarray:
        return simulated([p])[0][0]

    held_idx = np.concatenate([np.arange(*segments[i]) for i in held]) if held else np.arange(0)
    noise, se = gauge_noise(log, known)
    how = "quiet rests, quantised-normal likelihood"
    estimates.append(Estimate(NOISE_FIELD, noise, se, *interval(NOISE_FIELD, noise, se, 1.96), "V", how))
    fitted = fitted.replace(gauge_noise=min(noise, 1.0))
    refits = _bootstrap(log, fitted, known, bootstrap, seed, holdout_every=holdout_every, max_nfev=max_nfev)
    if refits:
        from scipy.stats import t as student

        # the refits' spread is itself an estimate from a few samples: Student's quantile, not the normal one
        q = float(student.ppf(0.975, df=len(refits)))
        widened = []
        for e in estimates:
            d = np.array([getattr(p, e.name) for p in refits]) - e.value
            se = math.sqrt(e.stderr**2 + float(np.mean(d**2)))
            lo, hi = interval(e.name, e.value, se, q)
            how = f"{e.method}; with a parametric bootstrap of {len(refits)} refits"
            widened.append(dataclasses.replace(e, stderr=se, lo=lo, hi=hi, method=how))
        estimates = widened
    regressor = {**reg.values, "breakaway_torque": static}
    kept = tuple(f.name for f in dataclasses.fields(PlantParams) if f.name not in (*FITTED, NOISE_FIELD))
    warnings = []
    if held:
        volts, angle = simulated([fitted])
        dv = volts[0, held_idx] - log.gauge_V[held_idx]
        da = (angle[0, held_idx] - angle[0, seg_start[held_idx]]) - (
            measured_angle[held_idx] - measured_angle[seg_start[held_idx]]
        )
        gauge_rms = float(np.sqrt(np.mean(dv**2)))
        enc_rms = float(np.sqrt(np.mean((da / res) ** 2)))
    else:
        gauge_rms = enc_rms = math.nan
    expected = math.sqrt(fitted.gauge_noise**2 + lsb**2 / 12.0)
    if gauge_rms > WARN_FACTOR * expected:
        warnings.append(
            f"the held-back gauge residual ({gauge_rms * 1e3:.2f} mV RMS) is {gauge_rms / expected:.1f}x the gauge's "
            f"noise and quantisation ({expected * 1e3:.2f} mV): the rig does something the model does not"
        )
    return Fit(
        params=fitted,
        estimates=tuple(estimates),
        kept=kept,
        segments=tuple(segments),
        held_back=held,
        heights=heights,
        holdout_gauge_rms=gauge_rms,
        holdout_encoder_rms=enc_rms,
        expected_gauge_rms=expected,
        warnings=tuple(warnings),
        seconds=time.perf_counter() - start_time,
        regressor=regressor,
    )


# --- the report ----------------------------------------------------------------------------------------------------


def _held_back_traces(fit: Fit, log: Log) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """(time, recorded tension, simulated tension, recorded encoder travel, simulated travel) of each held-back
    segment, the tension in N through the fitted gauge calibration, the travel in counts from the segment's start."""
    p = fit.params
    a0 = fit.segments[0][0]
    tension, angle, _ = simulate_outputs([p], log, [(a0, len(log))], np.array([fit.heights[0]]))
    res = p.encoder_resolution
    out = []
    for i in fit.held_back:
        a, b = fit.segments[i]
        k = np.arange(a, b)
        recorded = (log.gauge_V[k] - p.gauge_offset) / p.gauge_gain
        enc = log.encoder_counts[k] - log.encoder_counts[a]
        sim_enc = (angle[0, k] - angle[0, a]) / res
        out.append((log.time[k], recorded, tension[0, k], enc, sim_enc))
    return out


def _bootstrap(log: Log, fitted: PlantParams, known: PlantParams, n: int, seed: int, **fit_kwargs: int) -> list[PlantParams]:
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


def write_report(fit: Fit, log: Log, directory: str | Path, command: str = "") -> list[Path]:
    """``report.md`` (estimates, the fields kept, the check on the held-back segments, warnings),
    ``estimates.csv`` and ``held_back.png`` (recorded against simulated tension and encoder) into ``directory``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    path = out / "estimates.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["field", "value", "unit", "stderr", "lo95", "hi95", "method"])
        for e in fit.estimates:
            w.writerow([e.name, repr(e.value), e.unit, repr(e.stderr), repr(e.lo), repr(e.hi), e.method])
    written.append(path)
    traces = _held_back_traces(fit, log)
    if traces:
        fig, axes = plt.subplots(2, len(traces), figsize=(3.2 * len(traces), 5.0), squeeze=False, sharey="row")
        for j, (t, rec, sim, enc, sim_enc) in enumerate(traces):
            axes[0, j].plot(t, rec, lw=0.7, label="recorded")
            axes[0, j].plot(t, sim, lw=0.7, label="simulated")
            axes[1, j].plot(t, enc, lw=0.8, label="recorded")
            axes[1, j].plot(t, sim_enc, lw=0.8, label="simulated")
            axes[1, j].set_xlabel("time, s")
        axes[0, 0].set_ylabel("payload cable tension, N")
        axes[1, 0].set_ylabel("encoder travel, counts")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle("held-back segments: recorded against the fitted rig's simulation", fontsize=9)
        fig.tight_layout()
        path = out / "held_back.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    p = fit.params
    lines = [
        "# Identification report",
        "",
        f"Written by `{command}`." if command else "",
        "",
        f"Log: {len(log)} samples ({len(log) / p.sample_rate:.1f} s at {p.sample_rate:g} Hz), {len(fit.segments)} "
        f"segments from rest, {len(fit.held_back)} held back (segments {', '.join(str(i) for i in fit.held_back)}). "
        f"Fit: {fit.seconds:.1f} s.",
        "",
        "## Estimates",
        "",
        "| field | value | unit | standard error | 95% interval | from |",
        "|---|---|---|---|---|---|",
    ]
    for e in fit.estimates:
        lines.append(f"| {e.name} | {e.value:.5g} | {e.unit} | {e.stderr:.2g} | [{e.lo:.5g}, {e.hi:.5g}] | {e.method} |")
    lines += [
        "",
        INTERVALS_NOTE,
        "",
        "## Kept at their known values",
        "",
        "The log cannot determine these; they are `--params`'s (default: Table 2): "
        + ", ".join(f"`{k}`" for k in fit.kept)
        + ".",
        "",
        "## Held-back segments",
        "",
        f"- gauge: {fit.holdout_gauge_rms * 1e3:.2f} mV RMS recorded minus simulated "
        f"({fit.holdout_gauge_rms / p.gauge_gain:.4f} N), against {fit.expected_gauge_rms * 1e3:.2f} mV of noise and "
        f"quantisation ({fit.holdout_gauge_rms / fit.expected_gauge_rms:.1f}x);",
        f"- encoder: {fit.holdout_encoder_rms:.1f} counts RMS (travel from each segment's start).",
        "",
    ]
    if traces:
        lines += ["![held-back segments](held_back.png)", ""]
    lines += ["## Warnings", ""] + ([f"- {w}" for w in fit.warnings] or ["None."]) + [""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    written.append(path)
    return written


# --- the command line ----------------------------------------------------------------------------------------------


def _known(path: Path | None) -> PlantParams:
    if path is None:
        return PlantParams()
    p = PlantParams.coerce(str(path), "--params")
    assert p is not None
    return p


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m gc_env.identify", description="Identify a rig: plan the experiment, simulate its log, fit it."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p_plan = sub.add_parser("plan", help="write the identification plan (commands at the rig's sample rate)")
    p_plan.add_argument("--out", required=True, type=Path, help="the plan CSV to write")
    p_plan.add_argument("--duration", type=float, default=DEFAULT_PLAN_SECONDS, help="at most this long, s (30-120)")
    p_plan.add_argument("--params", type=existing_file, help="the rig's known fields, JSON (default Table 2)")
    p_sim = sub.add_parser("simulate", help="run a plan through the simulated rig and write its log")
    p_sim.add_argument("plan", type=existing_file)
    p_sim.add_argument("--params", type=existing_file, help="the simulated rig, JSON (default Table 2)")
    p_sim.add_argument("--out", required=True, type=Path, help="the log CSV to write")
    p_sim.add_argument("--seed", type=int, default=0, help="seeds the gauge's noise")
    p_fit = sub.add_parser("fit", help="fit PlantParams to a log")
    p_fit.add_argument("log", type=existing_file)
    p_fit.add_argument("--out", required=True, type=Path, help="the identified rig, JSON (PlantParams.to_json)")
    p_fit.add_argument("--params", type=existing_file, help="the rig's known fields, JSON (default Table 2)")
    p_fit.add_argument("--report", type=Path, help="write report.md, estimates.csv and figures here")
    p_fit.add_argument(
        "--bootstrap", type=int, default=BOOTSTRAP, help="refits that widen the intervals (0: the Jacobians' alone)"
    )
    args = parser.parse_args(argv)
    known = _known(args.params)
    if args.command == "plan":
        plan = make_plan(known, args.duration)
        write_plan(plan, args.out)
        print(f"wrote {args.out}: {plan.duration:.1f} s, {len(plan.command)} commands at {plan.sample_rate:g} Hz")
    elif args.command == "simulate":
        plan = read_plan(args.plan, known.sample_rate)
        log = simulate_log(plan, known, seed=args.seed)
        write_log(log, args.out)
        print(f"wrote {args.out}: {len(log)} samples")
    else:
        if args.bootstrap < 0:
            raise ValueError(f"--bootstrap={args.bootstrap} must be >= 0")
        log = read_log(args.log, known)
        fit = fit_log(log, known, bootstrap=args.bootstrap)
        # everything is computed before anything is written
        text = fit.params.to_json()
        args.out.write_text(text)
        print(f"wrote {args.out} (fit {fit.seconds:.1f} s)")
        for e in fit.estimates:
            print(f"  {e.name:22s} {e.value:12.5g} {e.unit:10s} 95% interval [{e.lo:.5g}, {e.hi:.5g}]")
        for w in fit.warnings:
            print(f"warning: {w}", file=sys.stderr)
        if args.report is not None:
            for path in write_report(fit, log, args.report, invocation("python -m gc_env.identify", argv)):
                print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
