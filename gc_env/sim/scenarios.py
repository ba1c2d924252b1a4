"""Scenarios: what happens to the rig during an episode.

A scenario is a small frozen description (``step(1.03)``, ``ramp(0.05)``, ``RandomMotion()``, ``power_loss(2.0)``,
...).  At every reset the env *realises* it with its ``np_random`` into a :class:`Profile`: vectorised functions of
time giving the external force on the payload ``F(t)`` (N, up positive), the share of the robot's Earth weight
carried by the static support point ``share(t)`` (the truss, problem 4 of the paper), the motor power
``motor_gain(t)`` (1 = powered, 0 = power lost) and any sensor faults.  Scenarios combine with ``+``.

Force profiles of the random robot motion are built from the force a weightless robot would need for a smooth
motion (``m1 * z''`` of a minimum-jerk move), balanced pushes and ramps, separated by rests, so the ideal body
stays inside the workspace; the stiction at each start from rest is what friction compensation is for.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from functools import partial

import numpy as np

from gc_env._jit import njit
from gc_env.sim.params import PlantParams

__all__ = [
    "CONFIGURABLE",
    "SCENARIO_NAMES",
    "SENSOR_FAULT_KINDS",
    "Combined",
    "Overload",
    "PowerLoss",
    "Profile",
    "Ramp",
    "RandomMotion",
    "Rest",
    "Scenario",
    "SensorFault",
    "Step",
    "TrussShare",
    "WeightChange",
    "named",
    "overload",
    "power_loss",
    "ramp",
    "random_motion",
    "rest",
    "scenario_config",
    "sensor_fault",
    "step",
    "truss_share",
    "weight_change",
]

TimeFn = Callable[[np.ndarray], np.ndarray]


def _zeros(t: np.ndarray) -> np.ndarray:
    return np.zeros_like(t)


def _ones(t: np.ndarray) -> np.ndarray:
    return np.ones_like(t)


# The profiles' time functions are module-level functions bound with functools.partial, not lambdas: an env holds
# its episode's profile, and an env must pickle (copy.deepcopy, AsyncVectorEnv, SubprocVecEnv) at any time.


def _sum(f: TimeFn, g: TimeFn, t: np.ndarray) -> np.ndarray:
    return f(t) + g(t)


def _product(f: TimeFn, g: TimeFn, t: np.ndarray) -> np.ndarray:
    return f(t) * g(t)


def _window(level: float, t0: float, t1: float, t: np.ndarray) -> np.ndarray:
    """``level`` on ``[t0, t1)``, 0 elsewhere."""
    return np.where((t >= t0) & (t < t1), level, 0.0)


def _ramp(rate: float, t0: float, limit: float, t: np.ndarray) -> np.ndarray:
    """``rate * (t - t0)`` from ``t0``, capped at ``+/- limit``."""
    return np.clip(rate * (t - t0), -limit, limit) * (t >= t0)


def _take_on(mass: float, at: float, ramp: float, t: np.ndarray) -> np.ndarray:
    """0 before ``at``, rising linearly to ``mass`` over ``ramp``."""
    return mass * np.clip((t - at) / ramp, 0.0, 1.0)


def _sine(mean: float, amplitude: float, omega: float, phase: float, t: np.ndarray) -> np.ndarray:
    return mean + amplitude * np.sin(omega * t + phase)


@dataclass(frozen=True)
class Profile:
    """One realised scenario: vectorised functions of time (s)."""

    force: TimeFn = _zeros
    """external force on the payload, N (up positive)"""
    share: TimeFn = _zeros
    """share of the robot's Earth weight carried by the static support, in [0, 1)"""
    motor_gain: TimeFn = _ones
    """1 where the motor is powered, 0 where power is lost"""
    initial_position: float | None = None
    """payload height at reset, m (None: mid-stroke)"""
    sensor_faults: tuple[SensorFault, ...] = ()
    extra_mass: TimeFn | None = None
    """mass added to the payload, kg (a load the robot picks up, see :class:`Overload`); None: none"""

    def __add__(self, other: Profile) -> Profile:
        fa, fb, sa, sb, ga, gb = self.force, other.force, self.share, other.share, self.motor_gain, other.motor_gain
        ma, mb = self.extra_mass, other.extra_mass
        return Profile(
            force=fb if fa is _zeros else fa if fb is _zeros else partial(_sum, fa, fb),
            share=sb if sa is _zeros else sa if sb is _zeros else partial(_sum, sa, sb),
            motor_gain=gb if ga is _ones else ga if gb is _ones else partial(_product, ga, gb),
            initial_position=self.initial_position if self.initial_position is not None else other.initial_position,
            sensor_faults=self.sensor_faults + other.sensor_faults,
            extra_mass=mb if ma is None else ma if mb is None else partial(_sum, ma, mb),
        )


class Scenario:
    """Base class: a description realised per episode by :meth:`realize`."""

    def __post_init__(self) -> None:
        """Every field holds the type its annotation names (a wrong one is named, with what it wants); the
        subclasses check their ranges after this."""
        for f in fields(self):  # type: ignore[arg-type]
            check = _FIELD_TYPES.get(str(f.type))
            value = getattr(self, f.name)
            if check is not None and not check[0](value):
                raise ValueError(f"{type(self).__name__}.{f.name}={value!r} must be {check[1]}")

    def realize(self, rng: np.random.Generator, params: PlantParams) -> Profile:
        """The episode's profile for a plant with ``params``, drawing any randomness from ``rng``."""
        raise NotImplementedError

    def __add__(self, other: Scenario) -> Combined:
        left = self.parts if isinstance(self, Combined) else (self,)
        right = other.parts if isinstance(other, Combined) else (other,)
        return Combined(left + right)


@dataclass(frozen=True)
class Combined(Scenario):
    """Several scenarios at once: forces and shares add, motor power multiplies, faults accumulate."""

    parts: tuple[Scenario, ...]

    def realize(self, rng: np.random.Generator, params: PlantParams) -> Profile:
        out = Profile()
        for part in self.parts:
            out = out + part.realize(rng, params)
        return out


def _real(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _reals(n: int) -> Callable[[object], bool]:
    return lambda x: isinstance(x, tuple) and len(x) == n and all(_real(v) for v in x)


#: the annotations of the scenario fields -> (check, what a wrong value is told it must be)
_FIELD_TYPES: dict[str, tuple[Callable[[object], bool], str]] = {
    "float": (_real, "a number"),
    "float | None": (lambda x: x is None or _real(x), "a number or None"),
    "tuple[float, float]": (_reals(2), "a (low, high) pair of numbers"),
    "tuple[float, float, float]": (_reals(3), "a tuple of 3 numbers"),
    "str": (lambda x: isinstance(x, str), "a string"),
    "tuple[Scenario, ...]": (lambda x: isinstance(x, tuple) and all(isinstance(s, Scenario) for s in x), "a tuple of scenarios"),
}


def _check(name: str, value: float, lo: float = -math.inf, hi: float = math.inf, *, positive: bool = False) -> None:
    v = float(value)
    if not math.isfinite(v) or v < lo or v > hi or (positive and v <= 0):
        rng = f"(0, {hi}]" if positive else f"[{lo}, {hi}]"
        raise ValueError(f"{name}={value!r} must be a finite number in {rng}")


@dataclass(frozen=True)
class Step(Scenario):
    """A force step of ``amplitude`` N on the payload from ``start`` s, held for ``duration`` s (default: for the
    rest of the episode), the paper's step disturbance.  ``initial_position`` places the payload (m) so that the
    motion that follows fits the workspace (default: near the end stop opposite to the push)."""

    amplitude: float
    start: float = 0.1
    duration: float = math.inf
    initial_position: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        _check("amplitude", self.amplitude, -100, 100)
        _check("start", self.start, 0)
        if not (self.duration > 0):
            raise ValueError(f"duration={self.duration!r} must be > 0 s")

    def realize(self, rng: np.random.Generator, params: PlantParams) -> Profile:
        a, t0, t1 = float(self.amplitude), self.start, self.start + self.duration
        z0 = self.initial_position
        if z0 is None:
            z0 = -math.copysign(0.8 * params.half_stroke, a) if a != 0 else 0.0
        return Profile(force=partial(_window, a, t0, t1), initial_position=z0)


@dataclass(frozen=True)
class Ramp(Scenario):
    """A slowly rising force ``rate * (t - start)`` N from ``start`` s (capped at ``limit`` N): the apparent static
    friction test (the force at which the payload first moves)."""

    rate: float
    start: float = 0.1
    limit: float = 3.0
    initial_position: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        _check("rate", self.rate, -100, 100)
        _check("start", self.start, 0)
        _check("limit", self.limit, positive=True, hi=100)

    def realize(self, rng: np.random.Generator, params: PlantParams) -> Profile:
        r, t0, lim = float(self.rate), self.start, self.limit
        z0 = self.initial_position
        if z0 is None:
            z0 = -math.copysign(0.8 * params.half_stroke, r) if r != 0 else 0.0
        return Profile(force=partial(_ramp, r, t0, lim), initial_position=z0)


@dataclass(frozen=True)
class Rest(Scenario):
    """No external force: the payload should stay put."""

    initial_position: float | None = None

    def realize(self, rng: np.random.Generator, params: PlantParams) -> Profile:
        return Profile(initial_position=self.initial_position)


@dataclass(frozen=True)
class TrussShare(Scenario):
    """The static support carries ``mean + amplitude * sin(2 pi t / period + phase)`` of the robot's Earth weight
    (random phase per episode unless ``phase`` is given): the mass the cable must hold varies."""

    mean: float = 0.2
    amplitude: float = 0.1
    period: float = 3.0
    phase: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        _check("mean", self.mean, 0, 0.95)
        _check("amplitude", self.amplitude, 0, 0.95)
        _check("period", self.period, positive=True, hi=1e6)
        if self.mean + self.amplitude >= 1.0 or self.mean - self.amplitude < 0.0:
            raise ValueError(f"mean +/- amplitude = {self.mean} +/- {self.amplitude} must stay within [0, 1)")

    def realize(self, rng: np.random.Generator, params: PlantParams) -> Profile:
        phase = float(rng.uniform(0, 2 * math.pi)) if self.phase is None else float(self.phase)
        m, a, w = self.mean, self.amplitude, 2 * math.pi / self.period
        return Profile(share=partial(_sine, m, a, w, phase))


@dataclass(frozen=True)
class PowerLoss(Scenario):
    """Motor torque is zero from ``at`` s on, whatever is commanded; the counterweight keeps the payload up."""

    at: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check("at", self.at, 0)

    def realize(self, rng: np.random.Generator, params: PlantParams) -> Profile:
        at = self.at
        return Profile(motor_gain=partial(_window, 1.0, -math.inf, at))


@dataclass(frozen=True)
class Overload(Scenario):
    """From ``at`` s the payload picks up a load of ``extra_mass`` kg, taken on gradually over ``ramp_time`` s: its
    mass (weight and inertia, and the ideal body's) grows and the tension reference rises by ``extra_mass * g``.
    ``episode_params.payload_mass`` stays the payload's own mass.  Beyond what the motor can add to the
    counterweight (``max_torque / R + (m2 - m1) g`` plus breakaway friction: 12.3 N, 1.25 kg on the default rig)
    the cable cannot hold the payload, which sinks to the lower end stop (``termination_reason="end_stop"``).
    Above about 0.6 kg the strain gauge's A/D saturates too (at 9.0 N) and the reference observation at 8.7 N."""

    extra_mass: float = 2.0
    at: float = 1.0
    ramp_time: float = 0.5
    """a load put on gradually: a sudden one would have the motor yank the counterweight cable slack"""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check("extra_mass", self.extra_mass, 0, 100)
        _check("at", self.at, 0)
        _check("ramp_time", self.ramp_time, 0, 1e6)

    def realize(self, rng: np.random.Generator, params: PlantParams) -> Profile:
        at, mass, ramp = self.at, float(self.extra_mass), self.ramp_time
        if ramp == 0.0:
            return Profile(extra_mass=partial(_window, mass, at, math.inf))
        return Profile(extra_mass=partial(_take_on, mass, at, ramp))


def _weight_share(share: float, at: float, t: np.ndarray) -> np.ndarray:
    """``share`` from ``at`` on, 0 before."""
    return np.where(t >= at, share, 0.0)


@dataclass(frozen=True)
class WeightChange(Scenario):
    """From ``at`` s the weight the cable must hold changes by ``delta`` N at once: the payload takes on weight
    (``delta > 0``: a load, or the truss handing back its share) or sheds it (``delta < 0``: the truss takes more of
    it).  Realised as a step of the static support's share (``share = -delta / (m1 g)``, a support force of
    ``-delta``), so the tension reference (``obs[1]``) follows and the ideal body, which feels the external force
    only, stays weightless and unmoved: the payload should not move either.  The paper's open problem (section VI):
    an offset incurred suddenly, large enough to incite the fuzzy friction compensation (1 N is 1.4 breakaway
    forces on the default rig)."""

    delta: float = 1.0
    at: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check("delta", self.delta, -5, 5)
        _check("at", self.at, 0)

    def realize(self, rng: np.random.Generator, params: PlantParams) -> Profile:
        share = -float(self.delta) / (params.payload_mass * params.gravity)
        return Profile(share=partial(_weight_share, share, self.at))


SENSOR_FAULT_KINDS = ("gauge_stuck", "gauge_dropout", "gauge_spikes", "gauge_drift", "encoder_missed_counts")


@dataclass(frozen=True)
class SensorFault(Scenario):
    """A sensor fault from ``at`` s on.

    ``kind``: ``"gauge_stuck"`` (strain gauge holds its last reading), ``"gauge_dropout"`` (reads 0 V),
    ``"gauge_spikes"`` (spikes of ``magnitude`` N with probability ``rate`` per sample), ``"gauge_drift"``
    (offset growing at ``magnitude`` N/s), ``"encoder_missed_counts"`` (each sample's count increment is lost with
    probability ``rate``).
    """

    kind: str
    at: float = 1.0
    magnitude: float = 1.0
    rate: float = 0.05

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.kind not in SENSOR_FAULT_KINDS:
            raise ValueError(f"sensor fault kind={self.kind!r} is unknown; known: {list(SENSOR_FAULT_KINDS)}")
        _check("at", self.at, 0)
        _check("magnitude", self.magnitude, -100, 100)
        _check("rate", self.rate, 0, 1)

    def realize(self, rng: np.random.Generator, params: PlantParams) -> Profile:
        return Profile(sensor_faults=(self,))


#: peak of |60 s - 180 s^2 + 120 s^3| on [0, 1] (at s = (3 - sqrt 3) / 6)
_MIN_JERK_PEAK = 10.0 / math.sqrt(3.0)


def _triangle(s: np.ndarray) -> np.ndarray:
    """One period of a triangle wave on s in [0, 1): 0 -> 1 -> -1 -> 0 (zero mean, zero first moment of v)."""
    return np.where(s < 0.25, 4 * s, np.where(s < 0.75, 2 - 4 * s, 4 * s - 4))


# displacement of a unit-mass body under a unit triangle wave of period P, in units of P^2: -int_0^1 s f(s) ds
_TRI_S = (np.arange(200_000) + 0.5) / 200_000
_TRIANGLE_DISPLACEMENT = float(-np.mean(_TRI_S * _triangle(_TRI_S)))  # times A P^2 / m


@dataclass(frozen=True)
class RandomMotion(Scenario):
    """Random robot motion: rests, smooth (minimum-jerk) moves, balanced push pairs and force ramps, with peak
    forces up to ``max_force`` N, keeping the ideal body within ``max_displacement`` m of its start."""

    max_force: float = 1.5
    max_push: float = 0.8
    """peak of the sudden push pairs, N: a force step rings the cable, and steps much above 0.8 N slacken a cable of
    the default rig (a physical limit: the counterweight cannot follow more than ~g), which the paper's controller,
    reacting to the tension, makes more likely"""
    min_force: float = 0.15
    max_displacement: float = 0.8
    rest: tuple[float, float] = (0.3, 1.5)
    move_duration: tuple[float, float] = (0.4, 1.5)
    push_duration: tuple[float, float] = (0.05, 0.3)
    ramp_period: tuple[float, float] = (0.4, 2.0)
    weights: tuple[float, float, float] = (0.4, 0.3, 0.3)
    """relative frequency of moves, pushes and ramps"""
    first_rest: float = 0.2
    duration: float = 600.0
    """seconds of motion generated per episode (rest after that)"""
    initial_position: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        _check("max_force", self.max_force, positive=True, hi=100)
        _check("min_force", self.min_force, 0, self.max_force)
        _check("max_push", self.max_push, self.min_force, 100)
        _check("max_displacement", self.max_displacement, positive=True, hi=50)
        _check("duration", self.duration, positive=True, hi=1e6)
        for name in ("rest", "move_duration", "push_duration", "ramp_period"):
            lo, hi = getattr(self, name)
            if not (0 < lo <= hi < math.inf):
                raise ValueError(f"{name}=({lo!r}, {hi!r}) must satisfy 0 < lo <= hi")
        if min(self.weights) < 0 or sum(self.weights) <= 0:
            raise ValueError(f"weights={self.weights!r} must be non-negative with a positive sum")

    def realize(self, rng: np.random.Generator, params: PlantParams) -> Profile:
        # the motion draws from its own generator, seeded by one draw of ``rng``, and is generated lazily as the
        # episode reaches it: an episode costs what it uses, and the segments do not depend on how far ahead, or in
        # what chunks, anyone asks for the force
        child = np.random.default_rng(int(rng.integers(1 << 63)))
        return Profile(force=_MotionForce(self, params, child), initial_position=self.initial_position)


class _MotionForce:
    """The force profile of one realised :class:`RandomMotion`: segments (start, duration, kind, amplitude) drawn
    on demand, evaluated by the compiled :func:`_segment_force`."""

    #: seconds of motion drawn beyond the latest time asked for
    LOOKAHEAD = 5.0

    def __init__(self, motion: RandomMotion, params: PlantParams, rng: np.random.Generator) -> None:
        self.motion = motion
        self.mass = params.payload_mass
        self.lim = min(motion.max_displacement, 0.9 * params.half_stroke)
        # Segment edges sit half-way between the plant's force samples (every substep h) and durations are whole
        # multiples of h, so a balanced push sampled at the substeps is still balanced: no net impulse, and the ideal
        # body does not pick up a residual velocity (and drift) at every push over long runs.
        self.h = params.sample_period / params.substeps
        probs = np.asarray(motion.weights, dtype=float) / sum(motion.weights)
        self.cdf = probs.cumsum()
        self.cdf /= self.cdf[-1]
        self.draw = rng.random
        self.t = motion.first_rest  # where the next segment may start
        self.pos = 0.0  # the ideal body's position at the end of the segments drawn so far (from its start)
        self.segments = np.empty((0, 4))  # rows: start, duration, kind, amplitude; a sentinel row closes the table
        self._rows: list[tuple[float, float, float, float]] = []
        self._extend(0.0)

    def _uniform(self, lo: float, hi: float) -> float:
        return lo + (hi - lo) * self.draw()

    def _extend(self, until: float) -> None:
        """Draw segments until the motion is known up to ``until`` (+ LOOKAHEAD) s or its ``duration`` ends."""
        mo, h, m, lim, draw, uniform = self.motion, self.h, self.mass, self.lim, self.draw, self._uniform
        horizon = min(until + self.LOOKAHEAD, mo.duration)
        t, pos = self.t, self.pos
        # rng.choice(3, p=probs) and rng.uniform(lo, hi) spelled out as numpy computes them, without their per-call
        # overhead
        while t < horizon:
            t = (math.floor(t / h) + 0.5) * h
            kind = int(self.cdf.searchsorted(draw(), side="right"))
            amp = uniform(mo.min_force, mo.max_push if kind == 1 else mo.max_force)
            if kind == 0:  # minimum-jerk move to a random target
                target = uniform(-lim, lim)
                dist = target - pos
                dur = uniform(*mo.move_duration)
                dur = max(dur, math.sqrt(_MIN_JERK_PEAK * abs(dist) * m / mo.max_force))  # peak force <= max_force
                dur = math.ceil(dur / h) * h
                amp = m * dist / (dur * dur)  # force = amp * (min-jerk acceleration profile)
                pos = target
            else:
                if kind == 1:  # +A for d, then -A for d: displacement A d^2 / m
                    dur = max(round(uniform(*mo.push_duration) / h), 1) * h
                    disp = amp * dur * dur / m
                    dur = 2 * dur
                else:  # triangle-wave ramp of period P: displacement c A P^2 / m
                    dur = max(round(uniform(*mo.ramp_period) / h), 1) * h
                    disp = _TRIANGLE_DISPLACEMENT * amp * dur * dur / m
                sign = 1.0 if draw() < 0.5 else -1.0
                if abs(pos + sign * disp) > lim:
                    sign = -sign
                if abs(pos + sign * disp) > lim:  # too big either way: shrink the amplitude
                    scale = max(lim - abs(pos), 0.0) / disp
                    amp *= scale
                    disp *= scale
                    sign = -math.copysign(1.0, pos) if pos != 0 else 1.0
                amp *= sign
                pos += sign * disp
            self._rows.append((t, dur, float(kind), amp))
            t += dur + uniform(*mo.rest)
        self.t, self.pos = t, pos
        # the next segment starts at or after t - h/2 (edges snap to the substep grid); past its duration the
        # motion rests for good
        known = math.inf if t >= mo.duration else t - h
        self.known = known
        self.segments = np.array(self._rows + [(known, 1.0, -1.0, 0.0)], dtype=np.float64).reshape(-1, 4)

    def ensure(self, until: float) -> None:
        """Draw the motion at least up to ``until`` s (the plant, before it evaluates a block)."""
        if until >= self.known:
            self._extend(until)

    def __call__(self, time: np.ndarray) -> np.ndarray:
        time = np.asarray(time, dtype=np.float64)
        if time.size:
            self.ensure(float(time.max()))
        out = np.empty(time.size)
        _segment_force(time.reshape(-1), self.segments, out)
        return out.reshape(time.shape)


@njit()
def _segment_value(seg: np.ndarray, i: int, t: float) -> float:
    """The force at time ``t`` within row ``i`` of a segment table (rows start, duration, kind, amplitude): kind 0
    a minimum-jerk move, 1 a balanced push pair, 2 a triangle-wave ramp; zero past the segment's end."""
    s = (t - seg[i, 0]) / seg[i, 1]
    if s >= 1.0:
        return 0.0
    kind, a = seg[i, 2], seg[i, 3]
    if kind == 0.0:  # the second derivative of the minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5
        return a * (60.0 * s - 180.0 * s * s + 120.0 * s * s * s)
    if kind == 1.0:
        return a if s < 0.5 else -a
    return a * (4.0 * s if s < 0.25 else (2.0 - 4.0 * s if s < 0.75 else 4.0 * s - 4.0))


@njit()
def _segment_force(time: np.ndarray, seg: np.ndarray, out: np.ndarray) -> None:
    """The force at ``time`` (any order; fastest ascending) of a segment table whose last row is a sentinel."""
    last = seg.shape[0] - 1
    i = -1  # the segment starting last at or before the time (-1: before the first)
    for j in range(time.size):
        t = time[j]
        if i >= 0 and t < seg[i, 0]:  # out of order: start the scan again
            i = -1
        while i < last and seg[i + 1, 0] <= t:
            i += 1
        out[j] = _segment_value(seg, i, t) if 0 <= i < last else 0.0


@njit()
def segment_force_blocks(
    starts: np.ndarray, step: float, seg: np.ndarray, offsets: np.ndarray, plants: np.ndarray, out: np.ndarray
) -> None:
    """Blocks of several plants' motion forces at once: plant ``plants[i]``, whose segment table is
    ``seg[offsets[i]:offsets[i + 1]]`` (sentinel last), gets ``out[r, plants[i], c]`` = its force at
    ``starts[i] + (r * cols + c) * step`` (as numpy's ``start + arange(n) * step``).  ``out`` is step-major
    (rows, plants, substeps), written row by row: contiguous when many plants refill together."""
    rows, _, cols = out.shape
    m = plants.size
    cur = offsets[:m] - 1  # per plant: the row starting last at or before the time (below its table: none yet)
    for r in range(rows):
        for i in range(m):
            b, first, last, t0 = plants[i], offsets[i], offsets[i + 1] - 1, starts[i]
            for c in range(cols):
                t = t0 + float(r * cols + c) * step
                while cur[i] < last and seg[cur[i] + 1, 0] <= t:
                    cur[i] += 1
                out[r, b, c] = _segment_value(seg, cur[i], t) if first <= cur[i] < last else 0.0


# --- the short names of the API ---


def step(amplitude: float, start: float = 0.1, duration: float = math.inf, initial_position: float | None = None) -> Step:
    """The paper's step disturbance (1.03 N or 0.286 N)."""
    return Step(amplitude, start, duration, initial_position)


def ramp(rate: float, start: float = 0.1, limit: float = 3.0, initial_position: float | None = None) -> Ramp:
    """A slow force ramp (N/s) for the apparent static friction."""
    return Ramp(rate, start, limit, initial_position)


def rest(initial_position: float | None = None) -> Rest:
    """No external force."""
    return Rest(initial_position)


def random_motion(**kwargs: object) -> RandomMotion:
    """Random robot motion (the default scenario)."""
    return RandomMotion(**kwargs)  # type: ignore[arg-type]


def truss_share(mean: float = 0.2, amplitude: float = 0.1, period: float = 3.0, phase: float | None = None) -> TrussShare:
    """A varying share of the robot's weight on the static support."""
    return TrussShare(mean, amplitude, period, phase)


def power_loss(at: float = 1.0) -> PowerLoss:
    """Motor power lost at ``at`` s."""
    return PowerLoss(at)


def overload(extra_mass: float = 2.0, at: float = 1.0, ramp_time: float = 0.5) -> Overload:
    """An extra load of ``extra_mass`` kg put on the payload over ``ramp_time`` s from ``at`` s (see :class:`Overload`)."""
    return Overload(extra_mass, at, ramp_time)


def weight_change(delta: float = 1.0, at: float = 1.0) -> WeightChange:
    """A sudden change of ``delta`` N of the weight the cable must hold, at ``at`` s (see :class:`WeightChange`)."""
    return WeightChange(delta, at)


def sensor_fault(kind: str, at: float = 1.0, magnitude: float = 1.0, rate: float = 0.05) -> SensorFault:
    """A sensor fault (see :class:`SensorFault`)."""
    return SensorFault(kind, at, magnitude, rate)


_NAMED: dict[str, Callable[[], Scenario]] = {
    "random": RandomMotion,
    "rest": Rest,
    "step_1.03": lambda: Step(1.03),
    "step_0.286": lambda: Step(0.286),
    "step_-1.03": lambda: Step(-1.03),
    "step_-0.286": lambda: Step(-0.286),
    "ramp": lambda: Ramp(0.1),
    "truss_share": lambda: RandomMotion() + TrussShare(),
    "power_loss": lambda: RandomMotion() + PowerLoss(1.0),
    "overload": lambda: Rest() + Overload(2.0, 1.0),
}
SCENARIO_NAMES: tuple[str, ...] = tuple(_NAMED)


def named(name: str) -> Scenario:
    """A scenario by name (``"random"``, ``"step_1.03"``, ...)."""
    if name not in _NAMED:
        raise ValueError(f"unknown scenario {name!r}; known scenarios: {', '.join(SCENARIO_NAMES)}")
    return _NAMED[name]()


#: the scenario classes a mapping may configure (the JSON form of ``scenario=``, see :func:`as_scenario`)
CONFIGURABLE: dict[str, type[Scenario]] = {
    "random": RandomMotion,
    "rest": Rest,
    "step": Step,
    "ramp": Ramp,
    "truss_share": TrussShare,
    "power_loss": PowerLoss,
    "overload": Overload,
    "sensor_fault": SensorFault,
    "weight_change": WeightChange,
}


def _configured(name: object, kwargs: object) -> Scenario:
    if name not in CONFIGURABLE:
        raise ValueError(f"scenario {{{name!r}: ...}}: unknown kind; configurable kinds: {', '.join(CONFIGURABLE)}")
    if not isinstance(kwargs, Mapping):
        raise ValueError(f"scenario {{{name!r}: {kwargs!r}}}: the value must be a mapping of keyword arguments")
    cls = CONFIGURABLE[name]
    # JSON has lists where the dataclasses hold (lo, hi) tuples
    clean = {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}
    try:
        return cls(**clean)
    except TypeError as err:  # an unknown keyword
        known = [f.name for f in fields(cls)]  # type: ignore[arg-type]
        raise ValueError(f"scenario {{{name!r}: ...}}: {err}; {cls.__name__} takes {known}") from None


def as_scenario(scenario: Scenario | str | Mapping[str, Mapping[str, object]] | list) -> Scenario:
    """Accept a Scenario, one of :data:`SCENARIO_NAMES`, or a mapping ``{kind: keyword arguments}`` of
    :data:`CONFIGURABLE` kinds (the form JSON env kwargs give: ``{"random": {"weights": [0.3, 0.2, 0.5]}}`` is
    ``RandomMotion(weights=(0.3, 0.2, 0.5))``; several kinds combine as with ``+``), or a list of such mappings
    (two parts of one kind: ``[{"step": {"amplitude": 1}}, {"step": {"amplitude": -1, "start": 2}}]``)."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str):
        return named(scenario)
    items: list[tuple[object, object]] = []
    if isinstance(scenario, Mapping):
        items = list(scenario.items())
    elif isinstance(scenario, list) and all(isinstance(m, Mapping) for m in scenario):
        items = [item for m in scenario for item in m.items()]
    if items:
        parts = [_configured(name, kwargs) for name, kwargs in items]
        out = parts[0]
        for part in parts[1:]:
            out = out + part
        return out
    raise ValueError(
        f"scenario={scenario!r} must be a gc_env.sim.scenarios.Scenario, one of {list(SCENARIO_NAMES)} or a mapping "
        f"{{kind: keyword arguments}} of the kinds {list(CONFIGURABLE)}"
    )


def scenario_config(scenario: Scenario) -> dict[str, dict[str, object]] | list[dict[str, dict[str, object]]]:
    """The JSON form of ``scenario`` that :func:`as_scenario` reads back: ``{kind: keyword arguments}`` (a list of
    one-kind mappings where a kind occurs twice).  Raises ``ValueError`` for a kind not in :data:`CONFIGURABLE`."""
    kinds = {cls: name for name, cls in CONFIGURABLE.items()}
    parts = scenario.parts if isinstance(scenario, Combined) else (scenario,)
    out: list[dict[str, dict[str, object]]] = []
    for part in parts:
        if type(part) not in kinds:
            raise ValueError(f"{type(part).__name__} has no JSON form; configurable kinds: {', '.join(CONFIGURABLE)}")
        values = {f.name: getattr(part, f.name) for f in fields(part)}  # type: ignore[arg-type]
        out.append({kinds[type(part)]: {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}})
    names = [next(iter(m)) for m in out]
    if len(set(names)) == len(names):
        return {name: m[name] for name, m in zip(names, out, strict=True)}
    return out
