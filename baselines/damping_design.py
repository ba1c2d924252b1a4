"""Root-locus design of the cable damping: a filtered tension-rate term added to the paper's PI loop.

The paper closes by proposing to damp the 18-28 Hz cable modes.  The oracle with cable damping
(:class:`baselines.OracleController`) does it with a viscous damper on the payload cable's true stretch rate,
``-c R (R theta' - z')``.  The payload tension is ``k1`` times that stretch (plus its small loss term), so from the
sensors the same damper is a torque on the measured tension's rate of change,

    u_d(n) = -kd * H(z) T(n),   H(z) = (z - 1)/(T_s z) * g (z - z_c)/(z - p_c),   g = (1 - p_c)/(1 - z_c),

a backward difference on the *raw* strain-gauge reading (the Butterworth filter stays on the PI's path only: its lag
at 18-28 Hz would turn the damper into an exciter) times a first-order lead (``z_c > p_c``) normalised to unit DC
gain, so that at low frequency ``kd`` is the damper ``c R / k1`` of the oracle (``kd = 6.6e-5`` N m per N/s for
``c = 20`` N s/m at mid-stroke).  The lead buys back part of the phase the one-sample delay and the difference take
(about 65 degrees at 28 Hz): the naive term (no lead) damps the lower mode, but past ``kd`` of about 1.3e-4 it drives
the upper mode unstable near the top of the stroke, where the cable modes come close together.

The loop with both paths, closed around the ZOH elastic model with the servo lag at each payload height (the same
``G1`` as :mod:`baselines.design`), has the characteristic polynomial

    chi(z) = D0(z) + kd N1(z),
    D0 = G1d Pd Hd + G1n Pn Hd,   N1 = G1n Hn (z - 1) Pd,

with ``Pn/Pd = K2 (z - a) B(z)/z`` the PI (delay included, its integrator cancelled against the plant's zero at
``z = 1``) and ``Hn/Hd = g (z - 1)(z - z_c)/(T_s z^2 (z - p_c))`` the damping filter with the delay: a root locus in
``kd``.  The design:

1. for each lead ``(z_c, p_c)`` on a grid, the critical gain ``kd_crit``: the smallest ``kd`` that puts a closed-loop
   pole on the unit circle at any checked payload height (mid-stroke and both ends, :func:`baselines.design.stroke_positions`);
2. the design gain ``kd = kd_crit / gain_margin`` (default 2: 6 dB of gain margin, as the PI's design);
3. the figure of merit: the *worst* over the stroke of the RMS payload-tension deviation over one second after a
   unit force step on the linear model (the acceleration error times ``m1``);

and the lead with the smallest figure of merit wins.  The PI gains are the paper design's
(:func:`baselines.design.default_gains`): the damper is added to the paper's loop, not a re-tuning of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy import signal

from gc_env import PlantParams

from .design import PIGains, _butterworth, _pad, default_gains, first_unstable_gain, plant_models, stroke_positions

__all__ = [
    "DampingDesign",
    "DampingGains",
    "RobustDampingDesign",
    "critical_damping_gain",
    "damped_closed_loop_poles",
    "damped_step_error",
    "damping_filter",
    "default_damping",
    "default_design",
    "design_damping",
    "robust_damping",
    "robust_default_damping",
]

#: the largest damping gain accepted, N m per N/s (the oracle's damper is 6.6e-5; 1e-2 is 150 times that)
MAX_DAMPING_GAIN = 1e-2


@dataclass(frozen=True)
class DampingGains:
    """The damping term ``u_d = -kd * H(z) T`` of the module docstring.

    Attributes:
        kd: N m of motor torque per N/s of tension rate (low-frequency gain), in ``[0, 1e-2]``.
        lead_zero: ``z_c`` of the lead, in ``(-1, 1)``.
        lead_pole: ``p_c`` of the lead, in ``(-1, 1)``; ``lead_zero == lead_pole`` is the plain difference.
    """

    kd: float
    lead_zero: float = 0.0
    lead_pole: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kd", "lead_zero", "lead_pole"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise ValueError(f"{name}={value!r} must be a real number")
        if not (np.isfinite(self.kd) and 0.0 <= self.kd <= MAX_DAMPING_GAIN):
            raise ValueError(f"kd={self.kd!r} must be a finite damping gain in [0, {MAX_DAMPING_GAIN}] N m per N/s")
        for name in ("lead_zero", "lead_pole"):
            value = getattr(self, name)
            if not (np.isfinite(value) and -1.0 < value < 1.0):
                raise ValueError(f"{name}={value!r} must lie in (-1, 1) (inside the unit circle)")

    @property
    def lead_gain(self) -> float:
        """``g = (1 - p_c)/(1 - z_c)``: unit DC gain of the lead."""
        return (1.0 - self.lead_pole) / (1.0 - self.lead_zero)

    def with_gain(self, kd: float) -> DampingGains:
        return DampingGains(float(kd), self.lead_zero, self.lead_pole)


def damping_filter(d: DampingGains, sample_period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(num, den)`` in ``z`` of the controller's damping path from the tension reading (N) to its torque command
    (N m), without the loop's one-sample delay: ``-kd g (z - 1)(z - z_c) / (T_s z (z - p_c))``."""
    num = -d.kd * d.lead_gain / sample_period * np.polymul([1.0, -1.0], [1.0, -d.lead_zero])
    return num, np.polymul([1.0, 0.0], [1.0, -d.lead_pole])


@lru_cache(maxsize=4096)
def _locus_polynomials(
    p: PlantParams, pi: PIGains, lead_zero: float, lead_pole: float, z: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(D0, N1, Fn)``: the closed-loop poles at gain ``kd`` are the roots of ``D0 + kd N1``; ``Fn / (D0 + kd N1)``
    is the force (N) -> payload tension (N) transfer of the closed loop."""
    g1, d1 = plant_models(p, float(z))
    b = _butterworth(p.sample_rate)
    pn = np.polymul([pi.k2, -pi.k2 * pi.a], b.num)
    pd = np.polymul([1.0, 0.0], b.den)
    unit = DampingGains(MAX_DAMPING_GAIN, lead_zero, lead_pole)
    fn, fd = damping_filter(unit, p.sample_period)
    # per unit kd; the delay; the sign: negative feedback, as the PI's
    hn, hd = -fn / MAX_DAMPING_GAIN, np.polymul(fd, [1.0, 0.0])
    d0 = np.polyadd(np.polymul(np.polymul(g1.den, pd), hd), np.polymul(np.polymul(g1.num, pn), hd))
    n1 = np.polymul(np.polymul(np.polymul(g1.num, hn), [1.0, -1.0]), pd)
    m = max(len(d0), len(n1))
    d0, n1 = _pad(d0, m), _pad(n1, m)
    fn = np.polymul(np.polymul(d1.num, pd), hd)  # G1 and D1 share the plant's denominator: T/F = D1n Pd Hd / chi
    # both paths pass the one delay: Pd and Hd each carry its z, so chi and T/F share one root at z = 0
    if d0[-1] != 0.0 or n1[-1] != 0.0 or fn[-1] != 0.0:
        raise ArithmeticError("expected the shared delay's root at z = 0")
    return d0[:-1], n1[:-1], fn[:-1]


def _characteristic(p: PlantParams, pi: PIGains, d: DampingGains, z: float) -> np.ndarray:
    d0, n1, _ = _locus_polynomials(p, pi, float(d.lead_zero), float(d.lead_pole), float(z))
    return d0 + d.kd * n1


def damped_closed_loop_poles(p: PlantParams, pi: PIGains, d: DampingGains, z: float = 0.0) -> np.ndarray:
    """Closed-loop poles (z-plane) of the PI + damping loop at payload height ``z`` (the PI integrator's pole at
    ``z = 1``, cancelled by the plant's zero, excluded); the filters' states included."""
    return np.roots(_characteristic(p, pi, d, z))


def _spectral_radius(p: PlantParams, pi: PIGains, d: DampingGains, z: float) -> float:
    return float(np.max(np.abs(damped_closed_loop_poles(p, pi, d, z))))


def critical_damping_gain(
    p: PlantParams,
    pi: PIGains,
    lead_zero: float,
    lead_pole: float,
    positions: tuple[float, ...] | None = None,
    k_max: float = MAX_DAMPING_GAIN,
) -> float:
    """Smallest ``kd`` at which the locus leaves the unit circle at any of ``positions`` (the search of
    ``baselines.design.first_unstable_gain``); ``k_max`` if it never does below it, 0 if the loop is unstable
    already without damping."""
    positions = stroke_positions(p) if positions is None else positions
    shape = DampingGains(0.0, lead_zero, lead_pole)
    if any(_spectral_radius(p, pi, shape, z) >= 1.0 for z in positions):
        return 0.0
    return first_unstable_gain(lambda k, z: _spectral_radius(p, pi, shape.with_gain(k), z), positions, 1e-7, k_max)


def damped_step_error(p: PlantParams, pi: PIGains, d: DampingGains, z: float = 0.0, duration: float = 1.0) -> np.ndarray:
    """Payload-tension deviation (N) at each sample after a 1 N force step on the linear model at height ``z``,
    with the PI and the damping term in the loop."""
    _, _, fn = _locus_polynomials(p, pi, float(d.lead_zero), float(d.lead_pole), float(z))
    den = _characteristic(p, pi, d, z)
    num = _pad(np.trim_zeros(fn, "f"), len(den))
    return signal.lfilter(num / den[0], den / den[0], np.ones(round(duration * p.sample_rate)))


@dataclass(frozen=True)
class DampingDesign:
    """The result of :func:`design_damping`."""

    gains: DampingGains
    pi_gains: PIGains
    gain_margin: float
    critical_gain: float
    """N m per N/s: the smallest ``kd``, over ``positions``, that puts a closed-loop pole on the unit circle"""
    positions: tuple[float, ...]
    closed_loop_poles: tuple[np.ndarray, ...] = field(repr=False)
    """the closed-loop poles at each of ``positions``"""
    step_error_rms: tuple[float, ...]
    """RMS tension deviation per N of force step over the merit window, at each of ``positions``"""
    undamped_step_error_rms: tuple[float, ...]
    """the same for the paper's loop (``kd = 0``)"""
    candidates: np.ndarray = field(repr=False)
    """(n, 4) rows ``(z_c, p_c, kd_crit, figure of merit)`` of the search"""

    def min_damping(self, min_frequency: float = 5.0) -> tuple[float, ...]:
        """Smallest damping ratio of the oscillatory closed-loop poles above ``min_frequency`` Hz at each position
        (continuous-time equivalents ``s = ln(z) / T``)."""
        return tuple(_min_damping(poles, self.sample_period, min_frequency) for poles in self.closed_loop_poles)

    sample_period: float = 1.0 / 230.0


def _min_damping(poles: np.ndarray, dt: float, min_frequency: float) -> float:
    z = np.asarray(poles, dtype=complex)
    s = np.log(z[np.abs(z) > 1e-9]) / dt
    osc = s[s.imag > 2 * np.pi * min_frequency]
    return float(np.min(-osc.real / np.abs(osc))) if osc.size else float("nan")


#: the lead grid searched by default: zeros and poles on [-0.6, 0.8]
DEFAULT_LEADS = tuple(
    (round(float(zc), 6), round(float(pc), 6)) for zc in np.linspace(0.0, 0.8, 9) for pc in np.linspace(-0.6, 0.4, 6)
)


def design_damping(
    p: PlantParams | None = None,
    *,
    pi: PIGains | None = None,
    gain_margin: float = 2.0,
    leads: tuple[tuple[float, float], ...] = DEFAULT_LEADS,
    positions: tuple[float, ...] | None = None,
    merit_window: float = 1.0,
) -> DampingDesign:
    """Choose the lead and ``kd`` on the root locus across the stroke (see the module docstring)."""
    p = PlantParams() if p is None else p
    if isinstance(gain_margin, bool) or not isinstance(gain_margin, (int, float)) or not gain_margin > 1.0:
        raise ValueError(f"gain_margin={gain_margin!r} must be a number above 1")
    pi = default_gains(p) if pi is None else pi
    positions = stroke_positions(p) if positions is None else tuple(float(z) for z in positions)
    if not leads:
        raise ValueError("leads must name at least one (lead_zero, lead_pole) pair")
    rows = []
    for zc, pc in leads:
        kc = critical_damping_gain(p, pi, zc, pc, positions)
        d = DampingGains(kc / gain_margin, zc, pc)
        merit = max(float(np.sqrt(np.mean(damped_step_error(p, pi, d, z, merit_window) ** 2))) for z in positions)
        rows.append((zc, pc, kc, merit))
    table = np.asarray(rows)
    i = int(np.argmin(table[:, 3]))
    zc, pc, kc, _ = table[i]
    gains = DampingGains(float(kc / gain_margin), float(zc), float(pc))

    def rms(d: DampingGains, z: float) -> float:
        return float(np.sqrt(np.mean(damped_step_error(p, pi, d, z, merit_window) ** 2)))

    return DampingDesign(
        gains=gains,
        pi_gains=pi,
        gain_margin=float(gain_margin),
        critical_gain=float(kc),
        positions=positions,
        closed_loop_poles=tuple(damped_closed_loop_poles(p, pi, gains, z) for z in positions),
        step_error_rms=tuple(rms(gains, z) for z in positions),
        undamped_step_error_rms=tuple(rms(gains.with_gain(0.0), z) for z in positions),
        candidates=table,
        sample_period=p.sample_period,
    )


@lru_cache(maxsize=32)
def _default_design(p: PlantParams) -> DampingDesign:
    return design_damping(p)


def default_design(p: PlantParams | None = None) -> DampingDesign:
    """:func:`design_damping` for the nominal plant ``p`` with the default arguments (computed once per parameter set)."""
    return _default_design(PlantParams() if p is None else p)


def default_damping(p: PlantParams | None = None) -> DampingGains:
    """The damping :func:`design_damping` chooses for the nominal plant ``p``."""
    return default_design(p).gains


# --- the robust design: the same term, its lead and gain chosen on a sample of the rigs it may meet ---------------

#: the leads the robust design searches (a coarser grid than the nominal one: each lead costs a gain search over
#: every model of the sample)
ROBUST_LEADS = tuple(
    (round(float(zc), 6), round(float(pc), 6)) for zc in (0.0, 0.4, 0.8) for pc in (-0.6, 0.0, 0.3)
)


@dataclass(frozen=True)
class RobustDampingDesign:
    """The result of :func:`robust_damping`."""

    gains: DampingGains
    nominal: DampingGains
    """the nominal-model design (:func:`design_damping`) it is compared with"""
    models: int
    """models (sampled rig x payload height) the design keeps stable"""
    candidates: np.ndarray = field(repr=False)
    """(n, 4) rows ``(z_c, p_c, kd allowed, nominal figure of merit)``"""


#: a loop counts as firmly stable on a model while its closed-loop poles stay within this radius
FIRM_RADIUS = 0.995


class _ModelSet:
    """The models of a departure sample, each loop's stability checked with the last failing model first (a gain
    search asks the same few models again and again)."""

    def __init__(self, p: PlantParams, departures: object, sample: int, seed: int, extra_delay: int, corners: bool) -> None:
        from .margins import departure_sample

        self.models = []
        for point in departure_sample(departures, sample, seed, corners):  # type: ignore[arg-type]
            q, gauge = departures.apply(p, point)  # type: ignore[attr-defined]
            q = q.replace(sensing_delay=min(q.sensing_delay + extra_delay, 10))
            self.models += [(q, gauge, z) for z in stroke_positions(q)]

    def stable(self, controller: tuple[np.ndarray, np.ndarray], only: list[int] | None = None) -> bool:
        from .margins import _closed_radius, loop_polynomials

        order = range(len(self.models)) if only is None else only
        for i in order:
            q, gauge, z = self.models[i]
            if _closed_radius(*loop_polynomials(controller, q, z, gauge)) >= 1.0:
                if only is not None:  # the failing model first next time
                    only.remove(i)
                    only.insert(0, i)
                return False
        return True

    def stable_set(self, controller: tuple[np.ndarray, np.ndarray], below: float = FIRM_RADIUS) -> list[int]:
        """The models on which ``controller``'s loop is firmly stable (every closed-loop pole within ``below``): a
        design must keep those stable (one barely stable already is no constraint: a pole at 0.998 may cross 1 at
        any added gain)."""
        from .margins import _closed_radius, loop_polynomials

        return [i for i, (q, g, z) in enumerate(self.models) if _closed_radius(*loop_polynomials(controller, q, z, g)) < below]


def robust_damping(
    p: PlantParams | None = None,
    departures: object | None = None,
    *,
    pi: PIGains | None = None,
    gain_margin: float = 2.0,
    delay_margin: int = 2,
    leads: tuple[tuple[float, float], ...] = ROBUST_LEADS,
    sample: int = 16,
    corners: bool = False,
    seed: int = 0,
    merit_window: float = 1.0,
) -> RobustDampingDesign:
    """The cable damping designed on a multi-model sample of the departure set (``baselines.margins.Departures``,
    default its joint ranges) instead of the nominal model alone.

    The paper's own loop is not stable on every rig of that set (its PI alone loses the linear model at a few of the
    box's corners), so the design asks of the damping what the paper's loop has: on every sampled model (rig x
    payload height, :func:`baselines.margins.departure_sample`) on which the paper's loop is stable, the damped loop
    must be stable with ``gain_margin`` times its ``kd`` (6 dB by default), and on every model on which the paper's
    loop is stable with ``delay_margin`` more samples of sensing delay, the damped loop must be too.  For each lead,
    the largest such ``kd`` (bisection); the lead whose nominal figure of merit (the worst over the stroke of the RMS
    tension deviation after a unit force step, as :func:`design_damping`) is smallest wins: as much of the nominal
    gain as the set allows."""
    from .margins import DEFAULT_DEPARTURES, controller_polynomials

    p = PlantParams() if p is None else p
    departures = DEFAULT_DEPARTURES if departures is None else departures
    pi = default_gains(p) if pi is None else pi
    nominal = default_damping(p)
    base = _ModelSet(p, departures, sample, seed, 0, corners)
    late = _ModelSet(p, departures, sample, seed, delay_margin, corners)
    paper = controller_polynomials(p, pi)
    keep_base, keep_late = base.stable_set(paper), late.stable_set(paper)
    positions = stroke_positions(p)

    def ok(d: DampingGains) -> bool:
        return base.stable(controller_polynomials(p, pi, d.with_gain(min(gain_margin * d.kd, MAX_DAMPING_GAIN))),
                           keep_base) and late.stable(controller_polynomials(p, pi, d), keep_late)  # fmt: skip

    rows = []
    for zc, pc in leads:
        shape = DampingGains(0.0, zc, pc)
        lo, hi = 0.0, float(nominal.kd) * 2.0
        if ok(shape.with_gain(hi)):
            kd = hi
        else:
            for _ in range(10):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if ok(shape.with_gain(mid)) else (lo, mid)
            kd = lo
        d = shape.with_gain(kd)
        merit = max(float(np.sqrt(np.mean(damped_step_error(p, pi, d, z, merit_window) ** 2))) for z in positions)
        rows.append((zc, pc, kd, merit))
    table = np.asarray(rows)
    i = int(np.argmin(table[:, 3]))
    gains = DampingGains(float(table[i, 2]), float(table[i, 0]), float(table[i, 1]))
    return RobustDampingDesign(gains, nominal, len(keep_base), table)


@lru_cache(maxsize=32)
def _robust_default(p: PlantParams) -> RobustDampingDesign:
    return robust_damping(p)


def robust_default_damping(p: PlantParams | None = None) -> DampingGains:
    """The damping :func:`robust_damping` chooses for the nominal plant ``p`` and the default departure set
    (computed once per parameter set)."""
    return _robust_default(PlantParams() if p is None else p).gains
