"""Stability margins of the linear-model-based controllers on the discrete loop, on the nominal rig and across a set
of departures from it: the loop each design was made on, read with python-control.

Each controller reads the strain gauge and commands the motor torque.  Broken at the torque command, its loop is

    L(z) = (g_true / g_model) z^-k G1(z) [K2 (z - a) Y(z) / z + kd g (z - 1)^2 (z - z_c) / (T_s z^2 (z - p_c))]

with ``G1`` the ZOH model of the elastic rig with the servo lag (torque -> payload tension, its zero at ``z = 1``
factored out against the PI's integrator, as in :mod:`baselines.design`), ``Y = B`` the Butterworth for the paper's
PI and the cable damping, ``Y = B + kv I_v + kp I_v I_p`` for the state feedback (:mod:`baselines.state_feedback`),
the cable damping's filtered tension rate (:mod:`baselines.damping_design`; ``kd = 0`` for the paper's PI), the
extra sensing delay ``z^-k`` (``PlantParams.sensing_delay``: every reading is late, so both paths are) and the
strain gauge's gain against the one the controller assumes.  The plant is the *true* rig's, the controller the one
designed on the nominal rig.

:func:`loop_margins` gives the gain margin (dB), the phase margin (degrees) and the delay margin (samples: the
extra delay the loop tolerates, ``PM / (w_c T_s)`` at the crossover with the least of it), from
``control.stability_margins`` on the discrete loop, and whether the closed loop is stable at all (its poles).  A
departure set (:class:`Departures`, ranges per field, as the robustness axes' joint ranges) is sampled by
:func:`departure_sample`, and :func:`worst_margins` gives the least of each margin over the sample and the stroke.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any

import numpy as np

from gc_env import PlantParams

from .design import PIGains, _butterworth, plant_models

__all__ = [
    "DEFAULT_DEPARTURES",
    "Departures",
    "LoopMargins",
    "departure_sample",
    "loop_margins",
    "loop_polynomials",
    "loop_tf",
    "margins_of",
]


@dataclass(frozen=True)
class Departures:
    """Ranges ``(lo, hi)`` of the rig's departures that the linear loop sees: factors on the rig's own value
    (``*_scale``), the motor time constant itself (s), the extra sensing delay (samples).  The defaults are the
    joint ranges of the robustness axes (``gc_env.protocol.robustness.AXES``, where the paper's controller passes the
    one-axis sweep; ``tests/test_margins.py`` holds the two equal)."""

    payload_mass_scale: tuple[float, float] = (0.8, 1.4)
    pulley_damping_scale: tuple[float, float] = (0.1, 10.0)
    pulley_inertia_scale: tuple[float, float] = (0.25, 4.0)
    cable_stiffness_scale: tuple[float, float] = (0.618, 2.0)
    cable_loss_time_scale: tuple[float, float] = (0.1, 4.0)
    motor_time_constant: tuple[float, float] = (0.0, 0.03)
    gauge_gain_scale: tuple[float, float] = (0.8, 1.2)
    sensing_delay: tuple[int, int] = (0, 3)

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi = getattr(self, f.name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"Departures.{f.name}=({lo!r}, {hi!r}) must be a finite range with lo <= hi")
            if f.name.endswith("_scale") and lo <= 0:
                raise ValueError(f"Departures.{f.name}=({lo!r}, {hi!r}) must be positive factors")
        if self.motor_time_constant[0] < 0 or not 0 <= self.sensing_delay[0] <= self.sensing_delay[1] <= 10:
            raise ValueError(
                f"motor_time_constant {self.motor_time_constant} must be >= 0 s and sensing_delay {self.sensing_delay} "
                "whole samples in [0, 10]"
            )

    def corners(self) -> list[dict[str, float]]:
        """Every corner of the box (2^8 points)."""
        names = [f.name for f in fields(self)]
        out = []
        for bits in range(1 << len(names)):
            out.append({n: getattr(self, n)[(bits >> i) & 1] for i, n in enumerate(names)})
        return out

    def apply(self, p: PlantParams, point: dict[str, float]) -> tuple[PlantParams, float]:
        """The rig ``p`` departed to ``point`` (field -> value), and the gauge gain factor (which the loop sees as a
        gain: the controller scales readings by the nominal gain)."""
        extra = p.payload_mass * (point.get("payload_mass_scale", 1.0) - 1.0)  # re-trimmed, as the sweep's axis
        q = p.replace(
            payload_mass=p.payload_mass + extra,
            counterweight_mass=p.counterweight_mass + extra,
            pulley_damping=p.pulley_damping * point.get("pulley_damping_scale", 1.0),
            pulley_inertia=p.pulley_inertia * point.get("pulley_inertia_scale", 1.0),
            cable_axial_stiffness=p.cable_axial_stiffness * point.get("cable_stiffness_scale", 1.0),
            cable_loss_time=p.cable_loss_time * point.get("cable_loss_time_scale", 1.0),
            motor_time_constant=point.get("motor_time_constant", p.motor_time_constant),
            sensing_delay=round(point.get("sensing_delay", p.sensing_delay)),
        )
        return q, float(point.get("gauge_gain_scale", 1.0))


#: the default departure set (see :class:`Departures`)
DEFAULT_DEPARTURES = Departures()


def departure_sample(
    departures: Departures = DEFAULT_DEPARTURES, n: int = 64, seed: int = 0, corners: bool = True
) -> list[dict[str, float]]:
    """Points of the departure set: the nominal rig; each field at each end of its range alone (the one-axis sweep's
    departures; the delay at every whole sample); with ``corners``, every combination of the stiffness, inertia,
    motor lag and delay ends with the other fields at their low and at their high ends; and ``n`` points drawn
    inside the box (log-uniform for the factors, uniform for the time constant, whole samples for the delay)."""
    rng = np.random.default_rng(seed)
    names = [f.name for f in fields(departures)]
    points: list[dict[str, float]] = [{}]
    for name in names:
        lo, hi = getattr(departures, name)
        ends = range(int(lo), int(hi) + 1) if name == "sensing_delay" else (lo, hi)
        points += [{name: v} for v in ends]
    key = ("cable_stiffness_scale", "pulley_inertia_scale", "motor_time_constant", "sensing_delay")
    for bits in range(1 << len(key)) if corners else ():
        base = {k: getattr(departures, k)[(bits >> i) & 1] for i, k in enumerate(key)}
        for end in (0, 1):
            points.append({**{n: getattr(departures, n)[end] for n in names if n not in key}, **base})
    for _ in range(n):
        point: dict[str, float] = {}
        for name in names:
            lo, hi = getattr(departures, name)
            if name == "sensing_delay":
                point[name] = int(rng.integers(lo, hi + 1))
            elif name.endswith("_scale"):
                point[name] = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
            else:
                point[name] = float(rng.uniform(lo, hi))
        points.append(point)
    return points


def _integrator(dt: float, leak: float) -> tuple[np.ndarray, np.ndarray]:
    lam = 1.0 if not np.isfinite(leak) else float(np.exp(-dt / leak))
    return np.array([dt / 2.0, dt / 2.0]), np.array([1.0, -lam])


def controller_polynomials(
    p: PlantParams,
    pi: PIGains,
    damping: Any = None,  # a DampingGains (damping_design builds on this module: no import back)
    state: tuple[float, float] | None = None,
    leaks: tuple[float, float] = (30.0, 30.0),
) -> tuple[np.ndarray, np.ndarray]:
    """``(Cn, Cd)``: the controller from the tension reading to the torque, times ``(z - 1)`` (the PI's integrator
    cancelled against the plant's zero), with the loop's one-sample delay; designed on ``p`` (the nominal rig).
    ``state``: ``(kv, kp)`` of the state feedback."""
    b = _butterworth(p.sample_rate)
    dt = p.sample_period
    yn, yd = b.num, b.den
    if state is not None and (state[0] or state[1]):
        kv, kp = state
        inv, idv = _integrator(dt, leaks[0])
        inp, idp = _integrator(dt, leaks[1])
        yd = np.polymul(np.polymul(b.den, idv), idp)
        yn = np.polyadd(
            np.polymul(np.polymul(b.num, idv), idp),
            np.polyadd(kv * np.polymul(np.polymul(inv, b.den), idp), kp * np.polymul(np.polymul(inv, inp), b.den)),
        )
    pn = np.polymul([pi.k2, -pi.k2 * pi.a], yn)
    pd = np.polymul([1.0, 0.0], yd)
    if damping is None or damping.kd == 0.0:
        return pn, pd
    g = damping.kd * damping.lead_gain / dt
    hn = g * np.polymul(np.polymul([1.0, -1.0], [1.0, -1.0]), [1.0, -damping.lead_zero])
    hd = np.polymul([1.0, 0.0, 0.0], [1.0, -damping.lead_pole])
    return np.polyadd(np.polymul(pn, hd), np.polymul(hn, pd)), np.polymul(pd, hd)


@lru_cache(maxsize=8192)
def _plant(p: PlantParams, z: float) -> tuple[np.ndarray, np.ndarray]:
    g1, _ = plant_models(p, float(z))
    return g1.num, g1.den


def loop_polynomials(
    controller: tuple[np.ndarray, np.ndarray], true: PlantParams, z: float = 0.0, gauge_scale: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """``(Ln, Ld)`` of the loop of the module docstring on the true rig ``true`` at payload height ``z``."""
    gn, gd = _plant(true, float(z))
    cn, cd = controller
    ln = gauge_scale * np.polymul(gn, cn)
    ld = np.polymul(np.polymul(gd, cd), np.r_[1.0, np.zeros(true.sensing_delay)])
    return ln, ld


def loop_tf(controller: tuple[np.ndarray, np.ndarray], true: PlantParams, z: float = 0.0, gauge_scale: float = 1.0) -> Any:
    """The loop as a discrete ``control.TransferFunction`` (sample period ``true.sample_period``)."""
    import control

    ln, ld = loop_polynomials(controller, true, z, gauge_scale)
    return control.tf(ln, ld, true.sample_period)


@dataclass(frozen=True)
class LoopMargins:
    """Margins of one loop: ``gain_margin`` in dB (inf: none), ``phase_margin`` in degrees, ``delay_margin`` in
    samples (the extra delay the closed loop tolerates), ``stable``: the closed loop's poles inside the unit circle.
    An unstable loop has all three margins at their floor (-inf dB, -180 degrees, 0 samples)."""

    gain_margin: float
    phase_margin: float
    delay_margin: float
    stable: bool
    radius: float


def _closed_radius(ln: np.ndarray, ld: np.ndarray) -> float:
    m = max(len(ln), len(ld))
    char = np.concatenate([np.zeros(m - len(ld)), ld]) + np.concatenate([np.zeros(m - len(ln)), ln])
    return float(np.max(np.abs(np.roots(np.trim_zeros(char, "f")))))


def margins_of(num: np.ndarray, den: np.ndarray, dt: float) -> LoopMargins:
    """The margins of the discrete loop ``num / den`` (sample period ``dt``) under unit negative feedback:
    ``gain_margin`` the least factor above 1 on the loop gain that makes it unstable (dB), ``phase_margin`` the least
    over the gain crossovers, ``delay_margin`` the least ``PM / (w_c dt)`` over them (a crossover at a high frequency
    with a larger phase margin can tolerate less delay than the one with the least phase margin)."""
    import control

    radius = _closed_radius(np.asarray(num, float), np.asarray(den, float))
    if radius >= 1.0:
        return LoopMargins(-math.inf, -180.0, 0.0, False, radius)
    gms, pms, _, _, wgcs, _ = control.stability_margins(control.tf(num, den, dt), returnall=True)
    up = [g for g in np.atleast_1d(gms) if np.isfinite(g) and g > 1.0]
    gm_db = 20.0 * math.log10(min(up)) if up else math.inf
    pms, wgcs = np.atleast_1d(pms).astype(float), np.atleast_1d(wgcs).astype(float)
    keep = np.isfinite(pms) & (wgcs > 0)
    if not keep.any():
        return LoopMargins(gm_db, math.inf, math.inf, True, radius)
    pm = np.mod(pms[keep] + 180.0, 360.0) - 180.0
    dm = np.deg2rad(np.mod(pms[keep], 360.0)) / (wgcs[keep] * dt)
    return LoopMargins(gm_db, float(np.min(pm)), float(np.min(dm)), True, radius)


def loop_margins(
    controller: tuple[np.ndarray, np.ndarray], true: PlantParams, z: float = 0.0, gauge_scale: float = 1.0
) -> LoopMargins:
    """The margins (:func:`margins_of`) of the loop on the true rig at height ``z`` (module docstring)."""
    ln, ld = loop_polynomials(controller, true, z, gauge_scale)
    return margins_of(ln, ld, true.sample_period)
