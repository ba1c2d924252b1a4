"""Gain design of the PI controller by the paper's method: the discrete root locus of the loop with the cable modes.

Section IV: the gains chosen on the rigid model made the real rig unstable, "suggesting that the high frequency
effects were not negligible"; the authors identified two lightly damped pole pairs (18 Hz and 28 Hz, moving with
the cable lengths), found that they limit the feedback gain, and added the Butterworth filter to push them back.
So the design here draws the root locus of the open loop

    L(z) = C(z) B(z) G(z),   C(z) = K2 (z - a) / (z (z - 1))   (PI + one-sample delay)

with ``B`` the 2nd-order Butterworth at ``fs/20`` and ``G`` the torque -> payload-tension transfer of the *elastic*
model (``gc_env.sim.linear.elastic_state_space``, with the servo lag) discretised with a zero-order hold (exact for
the env's held command), at several payload positions across the stroke, where the cable modes move.

The torque -> tension transfer differentiates (a constant torque moves the rig at a constant speed with the tension
at rest), so ``G`` has a zero at ``z = 1`` that cancels the PI's integrator pole; the closed loop keeps that mode at
``z = 1`` (a constant velocity, not regulated: the paper's "velocity error stays finite").  Both are factored out
before the locus is drawn, as is the unobservable rigid-body position mode.

The choice, for each zero location ``a`` on a grid:

1. the critical gain ``K_crit(a)``: the smallest ``K2`` at which a branch of the locus leaves the unit circle, at any
   of the checked positions (mid-stroke and both ends);
2. the design gain ``K2 = K_crit(a) / gain_margin`` (default 2: a 6 dB gain margin for the parameter spread);
3. the figure of merit: the RMS payload-tension deviation over the first second after a unit force step on the
   linear model at mid-stroke (which is the acceleration error of the results section times ``m1``);

and ``a`` is the grid point with the smallest figure of merit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy import signal

from gc_env import PlantParams
from gc_env.sim import linear as lin

__all__ = [
    "PIDesign",
    "PIGains",
    "closed_loop_poles",
    "critical_gain",
    "default_gains",
    "design_pi",
    "disturbance_step_error",
    "first_unstable_gain",
    "gain_sweep",
    "open_loop",
    "plant_models",
    "stroke_positions",
]


@dataclass(frozen=True)
class PIGains:
    """``C(z) = K2 (z - a) / (z (z - 1))``; ``k2`` in N m of torque per N of tension error."""

    k2: float
    a: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.k2) and self.k2 >= 0.0):
            raise ValueError(f"k2={self.k2!r} must be a finite, non-negative gain (N m/N)")
        if not (np.isfinite(self.a) and -1.0 < self.a < 1.0):
            raise ValueError(f"a={self.a!r} must lie in (-1, 1) (a zero inside the unit circle)")

    def continuous(self, sample_period: float) -> tuple[float, float]:
        """``(K, b)`` of ``C(s) = K (s + b)/s`` whose bilinear transform is these gains (section III)."""
        bt = 2.0 * (1.0 - self.a) / (1.0 + self.a)
        return self.k2 / (1.0 + bt / 2.0), bt / sample_period

    def paper_units(self, p: PlantParams) -> tuple[float, float]:
        """The time-series coefficients in the paper's units (servo volts per strain-gauge volt):
        ``(K2, K2 a) / (torque_per_volt * gauge_gain)`` (the paper's 260 and 216)."""
        scale = p.torque_per_volt * p.gauge_gain
        return self.k2 / scale, self.k2 * self.a / scale


@dataclass(frozen=True)
class PIDesign:
    """The result of :func:`design_pi`."""

    gains: PIGains
    gain_margin: float
    critical_gain: float
    """N m/N: the smallest gain, over ``positions``, that puts a closed-loop pole on the unit circle (chosen ``a``)"""
    positions: tuple[float, ...]
    """payload heights (m) whose models were checked"""
    closed_loop_poles: np.ndarray = field(repr=False)
    """closed-loop poles (z-plane) at mid-stroke, integrator-zero cancellation removed"""
    step_error_rms: float
    """RMS tension deviation (N per N of force step) over the merit window, linear model, mid-stroke"""
    passive_step_error_rms: float
    """the same for the passive system (no feedback)"""
    candidates: np.ndarray = field(repr=False)
    """(n, 3) rows ``(a, K_crit(a), figure of merit)`` of the search"""

    @property
    def min_damping(self) -> float:
        """Smallest damping ratio of the closed-loop poles at mid-stroke (continuous-time equivalent)."""
        z = self.closed_loop_poles.astype(complex)
        s = np.log(z[np.abs(z) > 1e-12])  # poles at the origin (pure delays) have no damping ratio
        s = s[np.abs(s) > 1e-9]
        return float(np.min(-s.real / np.abs(s)))


def stroke_positions(p: PlantParams) -> tuple[float, ...]:
    """Mid-stroke and near both end stops (0.95 of the half stroke), m."""
    h = 0.95 * p.half_stroke
    return (-h, 0.0, h)


def _deflate(poly: np.ndarray, root: float, times: int) -> np.ndarray:
    for _ in range(times):
        poly, rem = np.polydiv(poly, np.array([1.0, -root]))
        if np.max(np.abs(rem)) > 1e-6 * max(np.max(np.abs(poly)), 1e-300):
            raise ArithmeticError("expected a root at z = 1 that is not there")
    return poly


@lru_cache(maxsize=256)
def plant_models(p: PlantParams, z: float = 0.0, motor_lag: bool = True) -> tuple[lin.TransferFunction, lin.TransferFunction]:
    """``(G1, D1)`` at payload height ``z``: ZOH models of the elastic rig, torque (N m) and external force (N) ->
    payload tension (N), with the rigid-body position mode removed and, for ``G``, its zero at ``z = 1`` factored
    out: ``G(z) = (z - 1) G1(z)``."""
    a, b, c, d = lin.elastic_state_space(p, z, motor_lag=motor_lag)
    ad, bd, cd, dd = lin.zoh_state_space(a, b, c, d, p.sample_period)
    g = lin.ss_to_tf(ad, bd, cd, dd, 0, p.sample_period)
    dist = lin.ss_to_tf(ad, bd, cd, dd, 1, p.sample_period)
    g1 = lin.TransferFunction(_deflate(g.num, 1.0, 2), _deflate(g.den, 1.0, 1), p.sample_period)
    d1 = lin.TransferFunction(_deflate(dist.num, 1.0, 1), _deflate(dist.den, 1.0, 1), p.sample_period)
    return g1, d1


@lru_cache(maxsize=8)
def _butterworth(sample_rate: float) -> lin.TransferFunction:
    return lin.butterworth_z(sample_rate)


def open_loop(p: PlantParams, gains: PIGains, z: float = 0.0, filtered: bool = True) -> lin.TransferFunction:
    """``L(z) = K2 (z - a)/z * B(z) * G1(z)``: the loop with the integrator / plant-zero pair at ``z = 1`` cancelled."""
    g1, _ = plant_models(p, float(z))
    loop = lin.TransferFunction(np.array([gains.k2, -gains.k2 * gains.a]), np.array([1.0, 0.0]), p.sample_period) * g1
    if filtered:
        loop = loop * _butterworth(p.sample_rate)
    return loop


@lru_cache(maxsize=4096)
def _loop_polynomials(p: PlantParams, a: float, z: float, filtered: bool) -> tuple[np.ndarray, np.ndarray]:
    """``(N, D)`` with ``L = K2 N / D`` and ``N`` padded to the length of ``D``: the closed-loop poles at gain
    ``K2`` are the roots of ``D + K2 N`` (the root locus)."""
    loop = open_loop(p, PIGains(1.0, a), z, filtered)
    return _pad(loop.num, len(loop.den)), loop.den


def _pad(x: np.ndarray, n: int) -> np.ndarray:
    return np.concatenate([np.zeros(n - len(x)), x])


def closed_loop_poles(p: PlantParams, gains: PIGains, z: float = 0.0, filtered: bool = True) -> np.ndarray:
    """Closed-loop poles (z-plane) of the tension loop at payload height ``z`` (the pole at ``z = 1`` excluded)."""
    return lin.closed_loop_poles(open_loop(p, gains, z, filtered))


def _spectral_radius(p: PlantParams, k2: float, a: float, z: float, filtered: bool) -> float:
    num, den = _loop_polynomials(p, float(a), float(z), bool(filtered))
    return float(np.max(np.abs(np.roots(den + k2 * num))))


def first_unstable_gain(
    radius: Callable[[float, float], float], positions: tuple[float, ...], k_low: float, k_max: float
) -> float:
    """Smallest gain ``k`` at which ``radius(k, z)`` (the closed loop's spectral radius at height ``z``) reaches 1 at
    any of ``positions``: per position a log-spaced scan from ``k_low`` for the first unstable gain, then bisection
    to a relative 1e-4; ``k_max`` if none is unstable below it.  The one search of :func:`critical_gain` and
    ``baselines.damping_design.critical_damping_gain``."""
    best = k_max
    for z in positions:
        grid = np.geomspace(k_low, best, 60)
        first = next((i for i, k in enumerate(grid) if radius(k, z) >= 1.0), None)
        if first is None:
            continue
        hi, lo = grid[first], (grid[first - 1] if first else 0.0)
        while lo == 0.0 or hi / lo > 1.0001:
            mid = np.sqrt(lo * hi) if lo else hi / 2.0
            if radius(mid, z) >= 1.0:
                hi = mid
            else:
                lo = mid
        best = min(best, lo)
    return float(best)


def critical_gain(
    p: PlantParams, a: float, positions: tuple[float, ...] | None = None, filtered: bool = True, k_max: float = 10.0
) -> float:
    """Smallest ``K2`` (N m/N) at which the locus of zero ``a`` leaves the unit circle at any of ``positions``
    (:func:`first_unstable_gain`)."""
    positions = stroke_positions(p) if positions is None else positions
    return first_unstable_gain(lambda k, z: _spectral_radius(p, k, a, z, filtered), positions, 1e-6, k_max)


def disturbance_step_error(
    p: PlantParams, gains: PIGains | None, z: float = 0.0, filtered: bool = True, duration: float = 1.0
) -> np.ndarray:
    """Payload-tension deviation (N) at each sample after a 1 N upward force step, linear elastic model at height
    ``z``; ``gains=None`` gives the passive system.  The acceleration error is this divided by ``m1``."""
    _, d1 = plant_models(p, float(z))
    n = round(duration * p.sample_rate)
    if gains is None:
        num, den = d1.num, d1.den
    else:
        loop = open_loop(p, gains, z, filtered)
        m = max(len(loop.den), len(loop.num))
        char = np.polyadd(_pad(loop.den, m), _pad(loop.num, m))
        num, den = np.polymul(d1.num, loop.den), np.polymul(d1.den, char)
    num = _pad(np.trim_zeros(num, "f"), len(den))
    return signal.lfilter(num / den[0], den / den[0], np.ones(n))


def design_pi(
    p: PlantParams | None = None,
    *,
    gain_margin: float = 2.0,
    zeros: np.ndarray | None = None,
    filtered: bool = True,
    positions: tuple[float, ...] | None = None,
    merit_window: float = 1.0,
) -> PIDesign:
    """Choose ``(K2, a)`` on the discrete root locus (see the module docstring)."""
    p = PlantParams() if p is None else p
    if not gain_margin > 1.0:
        raise ValueError(f"gain_margin={gain_margin!r} must exceed 1")
    positions = stroke_positions(p) if positions is None else tuple(positions)
    zeros = np.linspace(-0.6, 0.95, 32) if zeros is None else np.asarray(zeros, dtype=float)
    rows = []
    for a in zeros:
        kc = critical_gain(p, float(a), positions, filtered)
        err = disturbance_step_error(p, PIGains(kc / gain_margin, float(a)), 0.0, filtered, merit_window)
        rows.append((float(a), kc, float(np.sqrt(np.mean(err**2)))))
    table = np.asarray(rows)
    i = int(np.argmin(table[:, 2]))
    a, kc, merit = table[i]
    gains = PIGains(float(kc / gain_margin), float(a))
    passive = disturbance_step_error(p, None, 0.0, filtered, merit_window)
    return PIDesign(
        gains=gains,
        gain_margin=float(gain_margin),
        critical_gain=float(kc),
        positions=positions,
        closed_loop_poles=closed_loop_poles(p, gains, 0.0, filtered),
        step_error_rms=float(merit),
        passive_step_error_rms=float(np.sqrt(np.mean(passive**2))),
        candidates=table,
    )


@lru_cache(maxsize=32)
def _default_design(p: PlantParams) -> PIDesign:
    return design_pi(p)


def default_gains(p: PlantParams | None = None) -> PIGains:
    """The gains :func:`design_pi` chooses for the nominal plant ``p`` (computed once per parameter set)."""
    return _default_design(PlantParams() if p is None else p).gains


def gain_sweep(
    p: PlantParams, a: float, gains: np.ndarray, positions: tuple[float, ...] | None = None, filtered: bool = True
) -> np.ndarray:
    """Largest closed-loop pole radius (>= 1: unstable) for each gain (rows) and position (columns)."""
    positions = stroke_positions(p) if positions is None else positions
    return np.array([[_spectral_radius(p, float(k), a, z, filtered) for z in positions] for k in gains])
