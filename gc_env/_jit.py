"""numba when available (and not disabled); otherwise plain Python running the very same functions.

Set ``GC_ENV_DISABLE_JIT=1`` to run the pure-Python fallback (slow; used by the tests to hold the compiled kernel
to the interpreted one).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

JIT_DISABLED = os.environ.get("GC_ENV_DISABLE_JIT", "0") not in ("", "0", "false", "False")

try:  # pragma: no cover - exercised by the install, not by a test
    if JIT_DISABLED:
        raise ImportError
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False


def njit(*, parallel: bool = False) -> Callable[[F], F]:
    """``numba.njit(cache=True)`` or the identity."""

    def wrap(fn: F) -> F:
        if not HAVE_NUMBA:
            return fn
        return numba.njit(cache=True, parallel=parallel, fastmath=False, error_model="numpy")(fn)  # type: ignore[return-value]

    return wrap


#: ``numba.prange`` inside compiled kernels, ``range`` in the fallback.
prange = numba.prange if HAVE_NUMBA else range


@njit()
def nan_max(x: float, y: float) -> float:
    """``np.maximum`` on two numbers, compiled: NaN propagates from either side; of two zeros, the second."""
    return x if (x > y or x != x) else y


@njit()
def nan_min(x: float, y: float) -> float:
    """``np.minimum`` on two numbers, compiled (``nan_min(nan_max(x, lo), hi)`` is ``np.clip``'s value)."""
    return x if (x < y or x != x) else y
