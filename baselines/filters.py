"""The tension filter of section IV: a 2nd-order Butterworth low-pass at 1/20 of the sampling frequency.

The paper puts "a pre-determined pair of dominant poles ... at a lower frequency than that of the oscillations"
(the 18 Hz and 28 Hz cable modes) on the strain-gauge reading.  At 230 Hz the cut-off is 11.5 Hz.  The filter is a
biquad in transposed direct form II run over a batch of independent channels (one per rig), so the vectorised
controllers keep one filter state per env.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from gc_env._jit import njit

__all__ = ["BatchBiquad", "butterworth_coefficients"]


def butterworth_coefficients(sample_rate: float, cutoff: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(b, a)`` of the 2nd-order digital Butterworth low-pass (bilinear transform with prewarping) at ``cutoff`` Hz,
    by default ``sample_rate / 20`` (the paper's choice); ``a[0] == 1``."""
    fc = sample_rate / 20.0 if cutoff is None else float(cutoff)
    if not 0.0 < fc < sample_rate / 2.0:
        raise ValueError(f"cutoff={fc!r} Hz must lie in (0, {sample_rate / 2}) Hz (below Nyquist)")
    b, a = signal.butter(2, fc / (sample_rate / 2.0))
    return np.asarray(b, dtype=np.float64), np.asarray(a, dtype=np.float64)


class BatchBiquad:
    """A second-order IIR filter ``b(z)/a(z)`` over ``n`` channels (transposed direct form II).

    ``state`` (n, 2) is the filter memory; :meth:`settle` sets it to the steady state of a constant input, so a
    filter started on a rig at rest reads the rest tension at once instead of ringing up from zero.
    """

    def __init__(self, b: np.ndarray, a: np.ndarray, n: int = 1) -> None:
        b = np.asarray(b, dtype=np.float64)
        a = np.asarray(a, dtype=np.float64)
        if b.shape != (3,) or a.shape != (3,) or a[0] == 0.0:
            raise ValueError("BatchBiquad needs b and a of length 3 with a[0] != 0")
        self.b = b / a[0]
        self.a = a / a[0]
        self.state = np.zeros((n, 2))

    @property
    def dc_gain(self) -> float:
        return float(np.sum(self.b) / np.sum(self.a))

    def resize(self, n: int) -> None:
        """Re-allocate for ``n`` channels (state cleared)."""
        self.state = np.zeros((n, 2))

    def settle(self, x: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Steady state for the constant input ``x`` (n,) on the channels in ``mask`` (all by default)."""
        b, a = self.b, self.a
        y = np.asarray(x, dtype=np.float64) * self.dc_gain
        s2 = b[2] * x - a[2] * y
        s1 = b[1] * x - a[1] * y + s2
        new = np.stack([s1, s2], axis=-1)
        if mask is None:
            self.state[:] = new
        else:
            self.state[mask] = new[mask]

    def step(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample per channel: ``x`` (n,) -> ``y`` (n,)."""
        y = np.empty(len(self.state))
        biquad_step(self.b, self.a, self.state, np.asarray(x, dtype=np.float64), y)
        return y


@njit()
def biquad_step(b: np.ndarray, a: np.ndarray, s: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """One sample of the biquad (transposed direct form II) per channel: ``x`` (n,) -> ``y`` (n,), the memory
    ``s`` (n, 2) updated in place (``a[0] == 1``)."""
    for i in range(x.shape[0]):
        yi = b[0] * x[i] + s[i, 0]
        s[i, 0] = b[1] * x[i] - a[1] * yi + s[i, 1]
        s[i, 1] = b[2] * x[i] - a[2] * yi
        y[i] = yi
