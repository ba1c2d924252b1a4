"""The complete system of figure 16: Butterworth filter + PI + fuzzy friction compensation + offset buffer."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from .design import PIGains
from .fuzzy import FuzzyFrictionCompensator, FuzzySets
from .offset import OffsetAdapter, default_variance_threshold
from .pi import PIController

__all__ = ["PaperController"]


class PaperController(PIController):
    """The paper's controller (sections III-VI): ``torque = offset buffer + u_PI + u_fuzzy``.

    The fuzzy compensator (section V) sees the encoder velocity ``obs[3]`` and the applied torque
    ``u_PI + R (T_ref - T_measured)``: the PI command plus the tension-imbalance torque, which with the offset
    buffer holding the DC imbalance is the net torque on the pulley apart from friction.  The tension here is the
    raw reading, not the Butterworth output: the breakaway compensation then acts as soon as a force lands on a
    stuck payload (on the default plant this lowers the RMS acceleration error after the 1.03 N step by ~8% against
    the filtered reading); the reading's noise (R x 2 mN) is far inside the *ZE* dead band.  The offset buffer
    (section VI) starts at the nominal imbalance torque and takes over the PI's DC output whenever the fuzzy output
    has been zero for ``window`` cycles with a steady PI command.

    ``fuzzy_enabled`` (or :meth:`toggle_fuzzy`, the paper's keystroke) switches the friction compensation at run
    time; while it is off the fuzzy output is zero, so the offset adaptation runs on the variance test alone.
    """

    def __init__(
        self,
        env: gym.Env | Any,
        gains: PIGains | None = None,
        *,
        fuzzy_sets: FuzzySets | None = None,
        fuzzy_enabled: bool = True,
        offset_adaptation: bool = True,
        window: int = 100,
        variance_threshold: float | None = None,
        filtered: bool = True,
        cutoff: float | None = None,
        anti_windup: bool = True,
    ) -> None:
        super().__init__(env, gains, filtered=filtered, cutoff=cutoff, anti_windup=anti_windup)
        self.fuzzy = FuzzyFrictionCompensator(self.params, sets=fuzzy_sets)
        self.fuzzy_enabled = bool(fuzzy_enabled)
        self.offset_adaptation = bool(offset_adaptation)
        thr = default_variance_threshold(self.params) if variance_threshold is None else float(variance_threshold)
        self.adapter = OffsetAdapter(self.offset_initial, window=window, variance_threshold=thr, n=0)
        self._allocate(0)

    def toggle_fuzzy(self) -> bool:
        """The paper's keystroke: switch the fuzzy friction compensation; returns the new setting."""
        self.fuzzy_enabled = not self.fuzzy_enabled
        return self.fuzzy_enabled

    def _allocate(self, n: int) -> None:
        super()._allocate(n)
        if hasattr(self, "adapter"):
            self.adapter.resize(n)
            self._offset = self.adapter.buffer

    def _state_arrays(self) -> list[tuple[Any, str]]:
        names = ("buffer", "count", "total", "total_sq", "transfers", "suppressed")
        return super()._state_arrays() + [(self.adapter, name) for name in names]

    def _start(self, obs: np.ndarray, mask: np.ndarray) -> None:
        super()._start(obs, mask)
        self.adapter.start(mask)
        self._offset = self.adapter.buffer

    def _friction_torque(self, obs: np.ndarray, pi_command: np.ndarray, error: np.ndarray) -> np.ndarray:
        if not self.fuzzy_enabled:
            return np.zeros(obs.shape[0])
        # the raw (unfiltered) tension: a stuck pulley's load shows at once, not one filter lag later
        applied = pi_command + self.params.pulley_radius * (obs[:, 1] - obs[:, 0])
        return self.fuzzy.compensate(obs[:, 3], applied)

    def _adapt(self, pi_command: np.ndarray, fuzzy: np.ndarray) -> np.ndarray:
        if not self.offset_adaptation:
            return pi_command
        shift = self.adapter.update(pi_command, fuzzy == 0.0)
        self._offset = self.adapter.buffer
        return pi_command - shift
