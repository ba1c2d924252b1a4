"""The payload's state deviation from the ideal weightless body, estimated from the sensors (section III).

The payload obeys ``m1 z'' = T1 + S + F - m1 g`` and the ideal body ``m1 z_i'' = F`` (the support ``S`` carries the
target weight), so the deviation is the tension's deviation from the reference ``T_ref = m1 g - S`` (``obs[1]``):

    da = (T1 - T_ref) / m1,   dv = int da dt,   dp = int dv dt,

the paper's ``delta z = (1/m) [dT, int dT, int int dT]``.  It holds on the elastic rig too: the strain gauge reads the
tension at the payload's end of the cable, whatever the cable and the pulley do.  So the estimator needs neither
friction nor the motor command (the controller's own command reaches the payload only through ``T1``, which it
reads), only the tension reading, the reference and the nominal mass ``m1``.

What limits it, and how each limit is handled:

* **Noise and quantisation** of the reading (2 mN, 4.6 mN per A/D step): integrated, white noise is a random walk
  (about 0.5 mm/s and 1 mm after 5 s on the default rig); the noise dithers the A/D, so its bias is ~0.05 mN.
* **A gauge offset the calibration missed** (or a reference that does not know the weight) is a constant ``b``: it
  would grow ``dv`` linearly and ``dp`` quadratically.  Two defences: *leakage* (``velocity_leak``,
  ``position_leak``: first-order forgetting with those time constants, so ``b`` shows as at most ``b tau_v / m1``
  and ``b tau_v tau_p / m1``), and an optional *start-up tare* (``tare_time``): the mean of ``T - T_ref`` over the
  first seconds of an episode at rest is taken as ``b`` (at rest ``T1 = T_ref`` exactly, whatever the friction
  holds).  A tare over ``N`` samples leaves a bias of ``sigma / sqrt(N)``, which on the simulated rig (calibrated
  exactly) is worse than no tare; use it on a rig whose calibration is not trusted, and start no force during it.
* **Rest.** While the sensors say the payload rests unforced (the encoder has not counted for ``rest_samples``
  samples and ``|T - T_ref|`` is within ``rest_threshold``, above the reading's noise), the ideal body is taken to
  rest too: ``dv`` leaks to zero with ``rest_leak``, so the noise's random walk does not build a velocity (and a
  position) deviation a controller would chase on a resting payload.  ``dp`` is kept: a deviation left by a motion
  stays until a motion removes it.
* **The payload mass**: the reference is the weight the cable must hold, ``T_ref = m1 (g - g_target) - S``, so with
  ``mass_from_reference`` (default) each episode's ``m1`` is read from its first reference reading (the target
  gravity from the env, the truss share taken as zero); a value more than ``mass_tolerance`` (25%) from the nominal
  ``m1`` is not believed and the nominal is used.  Where the truss carries part of the weight at the start, the
  mass (the estimate's scale, never its sign or zero) is off by that share.

The external force: the ideal body's acceleration is the payload's minus ``da``; the payload's is the encoder's
second difference (the pulley surface, corrected for the payload cable's stretch ``T1 L1 / EA``), so
``F = m1 a_encoder - (T1 - T_ref)``, low-passed (``force_time_constant``) against the encoder's quantisation.

Batched as the controllers: ``update(obs)`` takes one observation (5,) or a batch (n, 5), with per-env state.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from gc_env._jit import njit
from gc_env.sim.dynamics import OBS_SIZE

from .base import nominal_params

__all__ = ["DEVIATION_NAMES", "StateDeviationEstimator"]

#: the columns of :meth:`StateDeviationEstimator.update`
DEVIATION_NAMES = ("acc_deviation", "vel_deviation", "pos_deviation")


def _leak(time_constant: float, dt: float, name: str) -> float:
    if isinstance(time_constant, bool) or not isinstance(time_constant, (int, float)) or not time_constant > 0:
        raise ValueError(f"{name}={time_constant!r} must be a positive time constant in s (math.inf: no leakage)")
    return 0.0 if time_constant == 0 else math.exp(-dt / time_constant)


class StateDeviationEstimator:
    """Estimated acceleration, velocity and position deviation of the payload from the ideal body (module docstring).

    Args:
        env: the env (its nominal ``params`` are read), a Stable-Baselines3 VecEnv of them or a PlantParams.
        velocity_leak: time constant (s) of the velocity integrator's forgetting; ``math.inf`` for none.
        position_leak: the same for the position integrator.
        tare_time: seconds of start-up tare (0: none): the estimates stay 0 while the offset is averaged.
        force_time_constant: low-pass of the external-force estimate, s.
        stretch_correction: correct the encoder for the payload cable's stretch (elastic cable).
        rest_samples: samples without an encoder count after which the payload counts as resting.
        rest_threshold: largest ``|T - T_ref|`` (N) of a resting payload that counts as unforced.
        rest_leak: time constant (s) of ``dv``'s forgetting while resting unforced (``math.inf``: none).
        mass_from_reference: read each episode's payload mass from its first reference reading.
        mass_tolerance: the largest relative difference from the nominal mass believed.
    """

    def __init__(
        self,
        env: gym.Env | Any,
        *,
        velocity_leak: float = 60.0,
        position_leak: float = 60.0,
        tare_time: float = 0.0,
        force_time_constant: float = 0.01,
        stretch_correction: bool = True,
        rest_samples: int = 12,
        rest_threshold: float = 0.0125,
        rest_leak: float = 0.1,
        mass_from_reference: bool = True,
        mass_tolerance: float = 0.25,
    ) -> None:
        p = self.params = nominal_params(env)
        dt = p.sample_period
        self.nominal_mass = p.payload_mass
        self.mass_from_reference = bool(mass_from_reference)
        self.mass_tolerance = float(mass_tolerance)
        target = getattr(getattr(env, "unwrapped", env), "target_gravity", 0.0)
        #: m/s^2: one for every env, or an array of one per env (a vector env holding cases of several gravities)
        self.target_gravity: float | np.ndarray = (
            np.array(target, dtype=np.float64) if np.ndim(target) else float(target) if isinstance(target, (int, float)) else 0.0
        )
        self.velocity_leak = float(velocity_leak)
        self.position_leak = float(position_leak)
        self.lambda_v = _leak(velocity_leak, dt, "velocity_leak")
        self.lambda_p = _leak(position_leak, dt, "position_leak")
        if isinstance(tare_time, bool) or not isinstance(tare_time, (int, float)) or not 0.0 <= tare_time <= 10.0:
            raise ValueError(f"tare_time={tare_time!r} must be a number of seconds in [0, 10]")
        self.tare_time = float(tare_time)
        self.tare_samples = round(tare_time * p.sample_rate)
        if not (isinstance(force_time_constant, (int, float)) and force_time_constant >= 0):
            raise ValueError(f"force_time_constant={force_time_constant!r} must be a non-negative number of seconds")
        self.force_blend = 1.0 - math.exp(-dt / force_time_constant) if force_time_constant > 0 else 1.0
        if isinstance(rest_samples, bool) or not isinstance(rest_samples, (int, np.integer)) or rest_samples < 1:
            raise ValueError(f"rest_samples={rest_samples!r} must be a positive integer")
        if not (isinstance(rest_threshold, (int, float)) and rest_threshold >= 0):
            raise ValueError(f"rest_threshold={rest_threshold!r} must be a non-negative tension in N")
        self.rest_samples = int(rest_samples)
        self.rest_threshold = float(rest_threshold)
        self.lambda_rest = _leak(rest_leak, dt, "rest_leak")
        # payload-cable compliance at mid-stroke, m/N (the stroke changes it by +-36%: a small correction anyway)
        rigid = p.cable_model == "rigid" or not stretch_correction
        self.compliance = 0.0 if rigid else p.payload_cable_length / p.cable_axial_stiffness
        self.num = 0
        self._allocate(0)

    def _allocate(self, n: int) -> None:
        #: per env: [da, dv, dp, F, bias, tare count, tare sum, last payload position, last payload velocity,
        #: samples without an encoder count, last tension reading, resting unforced (1.0) or not]
        self.state = np.zeros((n, 12))
        self._out = np.zeros((n, 3))
        #: (n,): the payload mass each env's estimates use, kg
        self.mass = np.full(n, self.nominal_mass)

    def reset(self) -> None:
        """Forget every env: the next :meth:`update` starts new episodes."""
        self.num = 0

    def start(self, obs: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Begin the episodes of the envs in ``mask`` (all by default) with their first observation ``obs`` (the
        rig at rest), which this records: the deviations zero, the tare (if any) begun; the next :meth:`update`
        takes the next sample."""
        obs = np.asarray(obs, dtype=np.float64).reshape(-1, OBS_SIZE)
        if obs.shape[0] != self.num:
            self.num = obs.shape[0]
            self._allocate(self.num)
            mask = None
        rows = np.ones(self.num, dtype=bool) if mask is None else np.asarray(mask, dtype=bool).reshape(self.num)
        s = self.state
        s[rows] = 0.0
        s[rows, 7] = obs[rows, 2] - self.compliance * obs[rows, 0]
        s[rows, 9] = self.rest_samples  # an episode starts at rest
        s[rows, 10] = obs[rows, 0]
        s[rows, 11] = 1.0
        self.mass[rows] = self.nominal_mass
        if self.mass_from_reference:
            gravity = self.target_gravity
            if isinstance(gravity, np.ndarray):
                if gravity.shape != (self.num,):
                    raise ValueError(f"the estimator has {gravity.size} target gravities (one per env) for {self.num} envs")
                gravity = gravity[rows]
            m = obs[rows, 1] / (self.params.gravity - gravity)
            ok = np.isfinite(m) & (np.abs(m / self.nominal_mass - 1.0) <= self.mass_tolerance)
            self.mass[rows] = np.where(ok, m, self.nominal_mass)

    def update(self, obs: np.ndarray, episode_start: np.ndarray | None = None) -> np.ndarray:
        """One sample: observation (5,) -> ``[da, dv, dp]`` (3,) in m/s^2, m/s, m; or (n, 5) -> (n, 3).
        ``episode_start`` (n,) bool: envs whose episode begins with this observation (:meth:`start`; the first call
        begins all), whose estimates are then zero."""
        x = np.asarray(obs, dtype=np.float64)
        single = x.ndim == 1
        x = x.reshape(-1, OBS_SIZE)
        if x.shape[0] != self.num:
            self.start(x)
            skip = np.ones(self.num, dtype=bool)
        elif episode_start is not None and np.any(episode_start):
            skip = np.asarray(episode_start, dtype=bool).reshape(self.num)
            self.start(x, skip)
        else:
            skip = np.zeros(self.num, dtype=bool)
        out = self._out
        _update(
            x, self.state, self.mass, self.params.sample_period, self.lambda_v, self.lambda_p, self.tare_samples,
            self.compliance, self.force_blend, self.rest_samples, self.rest_threshold, self.lambda_rest, skip, out,
        )  # fmt: skip
        return out[0].copy() if single else out.copy()

    @property
    def deviation(self) -> np.ndarray:
        """(n, 3): the last estimates (acceleration, velocity, position deviation)."""
        return self.state[:, :3].copy()

    @property
    def external_force(self) -> np.ndarray:
        """(n,): the last estimate of the external force on the payload, N (up positive)."""
        return self.state[:, 3].copy()

    @property
    def resting_unforced(self) -> np.ndarray:
        """(n,) bool: the sensors said "resting, unforced" at the last sample (the rest detector above)."""
        return self.state[:, 11] > 0.5

    @property
    def bias(self) -> np.ndarray:
        """(n,): the tension offset the tare found (0 without a tare), N."""
        return self.state[:, 4].copy()

    def _state_arrays(self) -> list[tuple[Any, str]]:
        return [(self, "state"), (self, "mass")]


@njit()
def _update(
    obs: np.ndarray,
    s: np.ndarray,
    masses: np.ndarray,
    dt: float,
    lv: float,
    lp: float,
    tare: int,
    compliance: float,
    blend: float,
    rest_samples: int,
    rest_threshold: float,
    lrest: float,
    skip: np.ndarray,
    out: np.ndarray,
) -> None:
    """One sample of :class:`StateDeviationEstimator` per env, state ``s`` (n, 12) in place; the rows in ``skip``
    (episodes that start with this sample, already recorded by ``start``) are left as they are.  The tension, which the cable
    makes continuous, is integrated by the trapezoid rule; the reference, which jumps (a weight change), by the
    rectangle of its new value, as if it changed right after the previous sample (the trapezoid would put half of
    a 1 N jump half a sample early: 8 mm/s of velocity deviation on the default rig).  The leaks act on the
    previous value."""
    fs = 1.0 / dt
    for b in range(obs.shape[0]):
        mass = masses[b]
        t, ref, enc = obs[b, 0], obs[b, 1], obs[b, 2]
        if skip[b] or not (math.isfinite(t) and math.isfinite(ref) and math.isfinite(enc)):
            out[b, 0], out[b, 1], out[b, 2] = s[b, 0], s[b, 1], s[b, 2]
            continue
        z = enc - compliance * t  # the payload's height up to a constant: the pulley surface less the stretch
        v_enc = (z - s[b, 7]) * fs
        a_enc = (v_enc - s[b, 8]) * fs
        s[b, 7], s[b, 8] = z, v_enc
        s[b, 9] = s[b, 9] + 1.0 if obs[b, 3] == 0.0 else 0.0
        if s[b, 5] < tare:  # the start-up tare: the rig at rest, T1 = T_ref exactly; the mean difference is the offset
            s[b, 5] += 1.0
            s[b, 6] += t - ref
            s[b, 4] = s[b, 6] / s[b, 5]
            s[b, 10] = t
            out[b, 0], out[b, 1], out[b, 2] = 0.0, 0.0, 0.0
            continue
        da = (t - ref - s[b, 4]) / mass
        mean = (0.5 * (t + s[b, 10]) - ref - s[b, 4]) / mass  # the mean deviation over the last period
        s[b, 10] = t
        resting = s[b, 9] >= rest_samples and abs(t - ref - s[b, 4]) <= rest_threshold
        s[b, 11] = 1.0 if resting else 0.0
        dv = (lrest if resting else lv) * s[b, 1] + dt * mean
        dp = lp * s[b, 2] + 0.5 * dt * (dv + s[b, 1])
        force = mass * (a_enc - da)
        s[b, 3] += blend * (force - s[b, 3])
        s[b, 0], s[b, 1], s[b, 2] = da, dv, dp
        out[b, 0], out[b, 1], out[b, 2] = da, dv, dp
