"""The type-I tension controller of section III with the filter of section IV.

``C(s) = K (s + b)/s``, discretised by the bilinear transform to ``K2 (z - a)/(z - 1)``; the loop's one-sample
delay between sensing and actuation adds the pole at ``z = 0``: ``C(z) = K2 (z - a)/(z (z - 1))``, the time series
``u(n) = K2 (e(n-1) - a e(n-2)) + u(n-1)`` on the tension error ``e = T_ref - T_filtered``.

The env already delays every command by one sample, so the controller computes, from the *current* sample,
``u_next = K2 (e(n) - a e(n-1)) + u_now``; the motor applies it one sample later, and the applied torque obeys the
paper's time series exactly, with the delay pole physically in the loop.

Units: ``K2`` in N m of motor torque per N of tension error (the paper's coefficients are servo volts per gauge volt:
``K2_SI = K2_paper_volts * 0.077 N m/V * 1.06 V/N``).  The total command is the offset (the nominal imbalance torque,
a perfectly trimmed counterweight) plus the PI torque; it saturates at ``params.max_torque``, and the integral
stops integrating in the direction of saturation (clamping anti-windup).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from gc_env._jit import nan_max, nan_min, njit

from .base import BatchController
from .design import PIGains, default_gains
from .filters import BatchBiquad, biquad_step, butterworth_coefficients

__all__ = ["INTERNAL_STATE_NAMES", "PIController"]

#: columns of :meth:`PIController.internal_state`
INTERNAL_STATE_NAMES = (
    "filtered_tension",  # N: Butterworth output at the last sample
    "tension_error",  # N: e(n) = T_ref - T_filtered, also the e(n-1) of the next step
    "pi_torque",  # N m: the PI output (integral state) u after the last step
    "offset_torque",  # N m: the offset buffer
    "fuzzy_torque",  # N m: the friction compensation of the last step (0 without fuzzy)
    "filter_state_0",  # N: transposed direct form II memory of the Butterworth filter
    "filter_state_1",  # N
)


class PIController(BatchController):
    """Filter + PI on the tension error, on top of the trimmed counterweight (the paper's "PI controlled").

    Args:
        env: the env (its nominal ``params`` and sample rate are read).
        gains: ``K2`` (N m/N) and ``a``; default :func:`baselines.design.default_gains` (the root-locus design on
            the elastic model with the filter and the delay).
        filtered: run the 2nd-order Butterworth at ``cutoff`` (default ``sample_rate / 20``) on the tension.
        anti_windup: stop integrating into saturation.
    """

    def __init__(
        self,
        env: gym.Env | Any,
        gains: PIGains | None = None,
        *,
        filtered: bool = True,
        cutoff: float | None = None,
        anti_windup: bool = True,
    ) -> None:
        super().__init__(env)
        self.gains = default_gains(self.params) if gains is None else gains
        self.k2 = float(self.gains.k2)
        self.a = float(self.gains.a)
        self.filtered = bool(filtered)
        self.anti_windup = bool(anti_windup)
        b, a = butterworth_coefficients(self.params.sample_rate, cutoff)
        self._filter = BatchBiquad(b, a)
        self.offset_initial = float(self.params.imbalance_torque)
        self._allocate(0)

    # --- state ---
    def _allocate(self, n: int) -> None:
        self._filter.resize(n)
        self._t_f = np.zeros(n)
        self._e = np.zeros(n)
        self._u = np.zeros(n)
        self._fz = np.zeros(n)
        self._offset = np.full(n, self.offset_initial)

    def _start(self, obs: np.ndarray, mask: np.ndarray) -> None:
        self._filter.settle(obs[:, 0], mask)
        self._t_f[mask] = obs[mask, 0]
        self._e[mask] = obs[mask, 1] - obs[mask, 0]
        self._u[mask] = 0.0
        self._fz[mask] = 0.0
        self._offset[mask] = self.offset_initial

    def _state_arrays(self) -> list[tuple[Any, str]]:
        own = [(self, name) for name in ("_t_f", "_e", "_u", "_fz", "_offset")]
        return super()._state_arrays() + own + [(self._filter, "state")]

    def internal_state(self) -> np.ndarray:
        """(n, 7) float array per env after the last ``predict``, columns :data:`INTERNAL_STATE_NAMES`: what a
        residual-RL agent may observe of the controller (filter state, last error, PI output, offset buffer,
        fuzzy output)."""
        out = np.empty((len(self._u), len(INTERNAL_STATE_NAMES)))  # = np.column_stack of the columns, cheaper
        out[:, 0], out[:, 1], out[:, 2], out[:, 3], out[:, 4] = self._t_f, self._e, self._u, self._offset, self._fz
        out[:, 5:] = self._filter.state
        return out

    # --- hooks for the complete system (baselines.PaperController) ---
    def _friction_torque(self, obs: np.ndarray, pi_command: np.ndarray, error: np.ndarray) -> np.ndarray:
        return np.zeros(obs.shape[0])

    def _adapt(self, pi_command: np.ndarray, fuzzy: np.ndarray) -> np.ndarray:
        return pi_command

    # --- one step ---
    def _torque(self, obs: np.ndarray) -> np.ndarray:
        t_f, e, u = _pi_update(
            obs[:, 0], obs[:, 1], self.filtered, self._filter.b, self._filter.a, self._filter.state, self._e, self._u,
            self.k2, self.a,
        )  # fmt: skip
        u_prev = self._u
        fz = self._friction_torque(obs, u, e)
        if self.anti_windup:
            _clamp_integral(u, u_prev, self._offset, fz, self.max_torque)
        u = self._adapt(u, fz)
        torque = np.empty(len(u))
        _guard_and_sum(u, e, t_f, u_prev, self._e, self._t_f, self._offset, fz, torque)
        self._t_f, self._e, self._u, self._fz = t_f, e, u, fz
        return torque


@njit()
def _pi_update(
    tension: np.ndarray,
    reference: np.ndarray,
    filtered: bool,
    fb: np.ndarray,
    fa: np.ndarray,
    fstate: np.ndarray,
    e_prev: np.ndarray,
    u_prev: np.ndarray,
    k2: float,
    a: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The filter (its memory ``fstate`` updated) and the PI recursion ``u = u_prev + K2 (e - a e_prev)`` on the
    error ``e = T_ref - T_filtered``: returns new arrays (filtered tension, error, PI command)."""
    n = tension.shape[0]
    t_f = np.empty(n)
    if filtered:
        biquad_step(fb, fa, fstate, tension, t_f)
    else:
        t_f[:] = tension
    e = np.empty(n)
    u = np.empty(n)
    for i in range(n):
        e[i] = reference[i] - t_f[i]
        u[i] = u_prev[i] + k2 * (e[i] - a * e_prev[i])
    return t_f, e, u


@njit()
def _clamp_integral(u: np.ndarray, u_prev: np.ndarray, offset: np.ndarray, fz: np.ndarray, max_torque: float) -> None:
    """Clamping anti-windup, in place: where the total ``offset + u + fz`` would exceed ``+/- max_torque``, the
    integral may not move further in that direction than it was (``u_prev``)."""
    for i in range(u.shape[0]):
        hi = max_torque - offset[i] - fz[i]
        lo = -max_torque - offset[i] - fz[i]
        u[i] = nan_min(nan_max(u[i], nan_min(u_prev[i], lo)), nan_max(u_prev[i], hi))


@njit()
def _guard_and_sum(
    u: np.ndarray,
    e: np.ndarray,
    t_f: np.ndarray,
    u_prev: np.ndarray,
    e_prev: np.ndarray,
    tf_prev: np.ndarray,
    offset: np.ndarray,
    fz: np.ndarray,
    torque: np.ndarray,
) -> None:
    """Never let a NaN into the integral (an env with a non-finite PI value keeps its previous state), then the
    total torque ``offset + u + fz`` into ``torque``."""
    for i in range(u.shape[0]):
        if not (np.isfinite(u[i]) and np.isfinite(e[i]) and np.isfinite(t_f[i])):
            u[i], e[i], t_f[i] = u_prev[i], e_prev[i], tf_prev[i]
        torque[i] = offset[i] + u[i] + fz[i]
