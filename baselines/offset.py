"""Offset drift adaptation (section VI).

The fuzzy rule base assumes the PI output is zero at rest, which it is not when the counterweight is mistrimmed or
the torque servo has an offset.  An *offset buffer* holds the DC torque instead, starting at the nominal imbalance
torque.  Whenever the fuzzy output has been zero (a static rig) for ``window`` cycles, the mean PI command over those
cycles moves from the PI integral into the buffer (the total command is unchanged), unless the variance of the PI
command over the window exceeds ``variance_threshold``: a very slow acceleration must not be mistaken for an offset.
"""

from __future__ import annotations

import numpy as np

from gc_env import PlantParams

__all__ = ["OffsetAdapter", "default_variance_threshold"]


def default_variance_threshold(p: PlantParams) -> float:
    """``(0.02 * static_friction)^2`` (N m)^2: a PI command steadier than 2% of the breakaway torque (RMS) over the
    window is a DC offset; a payload accelerating slowly from rest changes the PI command by more than that within
    100 cycles (0.43 s at 230 Hz)."""
    return (0.02 * p.static_friction) ** 2


class OffsetAdapter:
    """Per-env offset buffers and their detection windows (vectorised over ``n`` envs)."""

    def __init__(self, initial: float, window: int = 100, variance_threshold: float = 1e-8, n: int = 0) -> None:
        if window < 2:
            raise ValueError(f"window={window!r} must be at least 2 cycles")
        if not variance_threshold >= 0:
            raise ValueError(f"variance_threshold={variance_threshold!r} must be >= 0 (N m)^2")
        self.initial = float(initial)
        self.window = int(window)
        self.variance_threshold = float(variance_threshold)
        self.resize(n)

    def resize(self, n: int) -> None:
        self.buffer = np.full(n, self.initial)
        self.count = np.zeros(n, dtype=np.int64)
        self.total = np.zeros(n)
        self.total_sq = np.zeros(n)
        #: number of transfers made per env (for tests and plots)
        self.transfers = np.zeros(n, dtype=np.int64)
        #: number of windows completed but suppressed by the variance test
        self.suppressed = np.zeros(n, dtype=np.int64)

    def start(self, mask: np.ndarray) -> None:
        """New episodes on ``mask``: the buffer back to its initial value, the window emptied."""
        self.buffer[mask] = self.initial
        self.count[mask] = 0
        self.total[mask] = 0.0
        self.total_sq[mask] = 0.0
        self.transfers[mask] = 0
        self.suppressed[mask] = 0

    def update(self, pi_command: np.ndarray, fuzzy_zero: np.ndarray) -> np.ndarray:
        """Feed one cycle; return the amount (N m, per env) to subtract from the PI integral (it has been added to
        the buffer).  ``fuzzy_zero`` (n,) bool: the fuzzy output was zero this cycle."""
        u = np.asarray(pi_command, dtype=np.float64)
        quiet = np.asarray(fuzzy_zero, dtype=bool)
        self.count = np.where(quiet, self.count + 1, 0)
        self.total = np.where(quiet, self.total + u, 0.0)
        self.total_sq = np.where(quiet, self.total_sq + u * u, 0.0)
        shift = np.zeros_like(u)
        full = self.count >= self.window
        if full.any():
            n = self.count[full]
            mean = self.total[full] / n
            var = np.maximum(self.total_sq[full] / n - mean * mean, 0.0)
            ok = var <= self.variance_threshold
            idx = np.flatnonzero(full)
            shift[idx[ok]] = mean[ok]
            self.buffer[idx[ok]] += mean[ok]
            self.transfers[idx[ok]] += 1
            self.suppressed[idx[~ok]] += 1
            self.count[full] = 0
            self.total[full] = 0.0
            self.total_sq[full] = 0.0
        return shift
