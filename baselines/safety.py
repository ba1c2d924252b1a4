"""The residual envs' safety options (issue 32): a rest gate that a resting offset cannot open, a shield that keeps
the cable taut and the residual from pushing against a force before breakaway, and the departures a residual can be
trained on.  Each is an option of :class:`baselines.residual_env.ResidualGravityCompensationEnv`, off by default.

* ``gate_reference="rest"``: the rest gate's "forced" test compares the tension error with the error the rig held
  since its payload came to rest (the mean over the first :data:`baselines.residual_env.GATE_WINDOW` samples at rest), not
  with zero.  A resting rig's reading holds its offsets (A/D level, gauge calibration, a trim the reference does not
  know); only a force *changes* the error while the payload is stuck.  The default ``"zero"`` is the shipped gate.
* ``shield=True``: two projections of the applied residual, after its low-pass (:func:`shield_step`):

  - **taut cable**: the payload tension, predicted from the linear model, stays above :data:`SHIELD_FLOOR` of the
    nominal weight: the residual's magnitude is held within ``(T - floor) / gain``, ``T`` the measured tension and
    ``gain`` the l1 norm of the elastic model's torque-to-tension impulse response (:func:`shield_model`), the most
    any residual so bounded can move the tension, resonating with the cable modes or not;
  - **no push against a force before breakaway**: while the encoder says the payload is stuck (the gate's window)
    and the tension error has changed since it stuck (a force acts), the residual is cut to zero if its sign
    would lower the tension the force already lowers (or raise the one it raises).

  Both only shrink the residual towards zero: with a zero residual the motor gets the base command bit for bit.
* :class:`Departures`: the training randomisation widened by the departures the robustness sweep measures
  (``departures=True``): the extra sensing delay, the cable stiffness, the pulley inertia, the motor time
  constant, the strain gauge's gain, offset and noise, the A/D bits and the encoder counts, drawn per episode from
  :data:`DEPARTURE_RANGES`, each inside the sweep's extreme values (``gc_env.protocol.robustness.AXES``), so the sweep's
  far points measure extrapolation.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gc_env._jit import njit
from gc_env.sim.params import PlantParams, Randomization

__all__ = [
    "DEPARTURE_RANGES",
    "GATE_REFERENCES",
    "SHIELD_FLOOR",
    "Departures",
    "rest_gate_change_step",
    "shield_model",
    "shield_step",
]

#: how the rest gate decides "forced": ``"zero"``, the tension error above the threshold (the shipped gate);
#: ``"rest"``, its change since the payload came to rest above the threshold
GATE_REFERENCES = ("zero", "rest")
#: the shield's floor on the payload tension, a share of the nominal payload weight (2.4 N: 1.44 N); chosen on the
#: +1.03 N step of rigs drawn apart from the sweep's (python -m experiments.safety shield --floor F, seed 450000)
#: among 0.25, 0.4 and 0.6
SHIELD_FLOOR = 0.6
#: samples the shield carries a falling tension ahead
SHIELD_LOOKAHEAD = 4
#: how fast the shield's bound may grow again, a share of the residual range per sample (0.1 in 50 samples, 0.22 s;
#: chosen with the floor on the validation draw of python -m experiments.safety shield, among 0.005 and 0.002)
SHIELD_RELEASE = 0.002


@njit()
def rest_gate_change_step(
    obs: np.ndarray,
    encoder: np.ndarray,
    slot: np.ndarray,
    forced: np.ndarray,
    rest_error: np.ndarray,
    rest_count: np.ndarray,
    travel: float,
    tension: float,
    persist: int,
    gate_open: np.ndarray,
    stuck: np.ndarray,
    force_sign: np.ndarray,
) -> None:
    """One sample of the ``gate_reference="rest"`` gate, in place, for observations (n, 5).

    The encoder ring and the travel test are the shipped gate's (:func:`baselines.residual_env.rest_gate_step`).  While the
    encoder is still (``stuck``), ``rest_error`` learns the tension error the rig holds at rest: the mean of the first
    ``window`` samples since it came to rest whose error stayed within ``tension`` of it (a sample beyond is a force
    candidate, never learned), then held.  ``forced`` counts the samples running whose error is more than
    ``tension`` from it; a move restarts the learning (the rig may come to rest with other offsets).
    ``force_sign``: the sign of the change (+1: the tension error grew, a force lowers the tension), 0 if none."""
    window = encoder.shape[1]
    for i in range(obs.shape[0]):
        oldest = encoder[i, slot[i]]
        encoder[i, slot[i]] = obs[i, 2]
        slot[i] = (slot[i] + 1) % window
        moving = abs(obs[i, 2] - oldest) >= travel
        e = obs[i, 1] - obs[i, 0]
        stuck[i] = not moving
        if moving:
            rest_count[i] = 0
            forced[i] = 0
            force_sign[i] = 0.0
            gate_open[i] = True
            continue
        if rest_count[i] == 0:  # the first sample at rest: the offset is what the error is now
            rest_error[i] = e
            rest_count[i] = 1
            forced[i] = 0
            force_sign[i] = 0.0
            gate_open[i] = False
            continue
        d = e - rest_error[i]
        if abs(d) > tension:
            forced[i] += 1
            force_sign[i] = 1.0 if d > 0 else -1.0
        else:
            forced[i] = 0
            force_sign[i] = 0.0
            if rest_count[i] < window:  # the running mean of the samples at rest, held after a window's worth
                rest_count[i] += 1
                rest_error[i] += d / rest_count[i]
        gate_open[i] = forced[i] >= persist


def shield_model(p: PlantParams, horizon: float = 2.0) -> float:
    """The taut-cable shield's gain on the nominal rig ``p`` (N of payload tension per N m of residual torque): the
    l1 norm of the elastic model's torque-to-tension impulse response (zero-order hold, the motor's lag included)
    over ``horizon`` s (0.12 s: two periods of the rig's lowest cable mode, 18 Hz, and the rigid rise).  It bounds
    how far any residual sequence of at most 1 N m can move the tension over that time, however it resonates with
    the cable modes, so a residual within ``(T - floor) / gain`` cannot take the tension below ``floor``."""
    from gc_env.sim.linear import elastic_state_space, zoh_state_space

    a, b, c, d = elastic_state_space(p, 0.0, motor_lag=True)
    ad, bd, cd, _ = zoh_state_space(a, b[:, :1], c, d[:, :1], p.sample_period)
    x = bd[:, 0].copy()
    total = 0.0
    for _ in range(math.ceil(horizon / p.sample_period)):
        total += abs(float((cd @ x)[0]))
        x = ad @ x
    if not (math.isfinite(total) and total > 0):
        raise ValueError(f"the elastic model's torque-to-tension impulse response has no finite positive norm ({total!r})")
    return total


@njit()
def shield_step(
    applied: np.ndarray,
    tension: np.ndarray,
    previous: np.ndarray,
    bound: np.ndarray,
    floor: float,
    gain: float,
    residual_torque: float,
    stuck: np.ndarray,
    force_sign: np.ndarray,
) -> None:
    """The shield's projection of the low-passed residual ``applied`` (n,), in [-1, 1] of ``residual_torque``, in
    place (module docstring): into ``[-b, b]``, ``b = (T - floor) / (gain residual_torque)`` (0 below the floor),
    ``T`` the measured tension (N) carried :data:`SHIELD_LOOKAHEAD` samples ahead along its fall since the
    ``previous`` reading (a falling tension is seen late: the loop's sample and the sensing delay), ``b`` recovering
    by at most :data:`SHIELD_RELEASE` a sample (``bound``, in place, the last ``b``); then to zero if the payload is
    ``stuck`` and the residual's sign is against the force the gate sees (``force_sign``, +1: a force lowers the
    tension).  Zero stays zero."""
    for i in range(applied.shape[0]):
        a = applied[i]
        predicted = tension[i] + SHIELD_LOOKAHEAD * min(tension[i] - previous[i], 0.0)
        # the bound falls at once and recovers at SHIELD_RELEASE a sample: a bound that followed the tension both
        # ways would make a loop of its own with the tension it moves
        b = min(max((predicted - floor) / (gain * residual_torque), 0.0), bound[i] + SHIELD_RELEASE)
        bound[i] = b
        a = min(max(a, -b), b)
        if stuck[i] and force_sign[i] != 0.0 and a * force_sign[i] < 0.0:
            a = 0.0  # pushing against the force before breakaway
        applied[i] = a


#: the departures ``departures=True`` draws per episode, on top of the training randomisation: field -> (lo, hi)
#: and how (``scale``: x the nominal, log-uniform; ``offset``: + the nominal, uniform; ``int``: an integer,
#: uniform; ``logint``: an integer, log-uniform).  Fixed before any test figure was looked at; each inside the
#: robustness sweep's extremes (gc_env.protocol.robustness.AXES), which the sweep then reaches by extrapolation.
DEPARTURE_RANGES: dict[str, tuple[float, float, str]] = {
    "sensing_delay": (0, 2, "int"),  # samples; the sweep: 0-3
    "cable_axial_stiffness": (0.6, 1.6, "scale"),  # the sweep: 0.3-2x (the randomisation's own 0.7-1.3x replaced)
    "pulley_inertia": (0.5, 2.0, "scale"),  # the sweep: 0.25-4x
    "motor_time_constant": (0.5e-3, 10e-3, "set"),  # s, log-uniform; the sweep: 0-30 ms
    "gauge_gain": (0.93, 1.07, "scale"),  # the sweep: 0.8-1.2x
    "gauge_offset": (-0.1, 0.1, "offset"),  # V; the sweep: +-0.2 V
    "gauge_noise": (0.5, 5.0, "scale"),  # the sweep: 0-30x (the randomisation's own 0.5-2x replaced)
    "adc_bits": (10, 16, "int"),  # the sweep: 8-20
    "encoder_counts": (2000, 16000, "logint"),  # the sweep: 500-64000
}


@dataclasses.dataclass(frozen=True)
class Departures(Randomization):
    """:class:`gc_env.Randomization` plus the departures of :data:`DEPARTURE_RANGES`, drawn after the randomisation's
    own fields from the same generator (so a rig's other fields are the randomisation's own draw)."""

    def sample(self, nominal: PlantParams, rng: np.random.Generator) -> PlantParams:
        p = super().sample(nominal, rng)
        changes: dict[str, float | int] = {}
        for name, (lo, hi, how) in DEPARTURE_RANGES.items():
            u = float(rng.uniform())
            if how == "int":
                changes[name] = int(lo + math.floor(u * (hi - lo + 1)))
            elif how == "logint":
                changes[name] = round(lo * (hi / lo) ** u)
            elif how == "set":
                changes[name] = lo * (hi / lo) ** u
            elif how == "scale":
                changes[name] = getattr(nominal, name) * lo * (hi / lo) ** u
            else:
                changes[name] = getattr(nominal, name) + lo + u * (hi - lo)
        return p.replace(**changes)
