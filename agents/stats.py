"""Aggregate scores over seeds the way "Deep RL at the Edge of the Statistical Precipice" (Agarwal et al., 2021)
prescribes, with the definitions of its library, rliable, computed here with numpy and scipy (rliable 1.2.0 does not
import with current ``arch`` and pandas).

Scores are a matrix of shape ``(runs, tasks)``: one row per run (seed), one column per task (an evaluation suite or
a group of its cases).  The estimators, as rliable defines them:

- **IQM**, the interquartile mean: the mean of the middle 50% of all scores pooled over runs and tasks
  (``scipy.stats.trim_mean(scores, 0.25, axis=None)``: 25% cut from each end);
- **mean**: the mean over tasks of each task's mean over runs;
- **median**: the median over tasks of each task's mean over runs (with one task it equals the mean);
- **probability of improvement** P(X > Y): for each task, the Mann-Whitney U statistic of X's runs over Y's,
  divided by the number of pairs (a tie counts one half), averaged over tasks;
- **performance profile** (score distribution): the fraction of all runs' scores above each threshold tau.

Intervals come from the **stratified bootstrap**: each task's runs are resampled with replacement, independently of
the other tasks (so every resample keeps every task), and the interval is the percentile interval of the statistic
over the resamples (rliable's default method).  For P(X > Y), X's runs and Y's runs are resampled independently.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy import stats as _stats

__all__ = [
    "aggregate_iqm",
    "aggregate_mean",
    "aggregate_median",
    "interval_estimates",
    "performance_profile",
    "probability_of_improvement",
    "probability_of_improvement_ci",
    "stratified_bootstrap_ci",
]

Statistic = Callable[[np.ndarray], np.ndarray]


def _as_matrix(scores: Sequence[float] | np.ndarray) -> np.ndarray:
    """``(runs, tasks)``; a 1-D sequence is one task."""
    a = np.asarray(scores, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"scores must be a non-empty (runs, tasks) matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("scores must be finite (count a failed run as the worst score, not as NaN)")
    return a


# The statistics take (..., runs, tasks) so that one call evaluates every bootstrap resample at once.


def aggregate_iqm(scores: np.ndarray) -> np.ndarray:
    """Interquartile mean of the scores pooled over runs and tasks (the last two axes)."""
    a = np.asarray(scores, dtype=float)
    return _stats.trim_mean(a.reshape(*a.shape[:-2], -1), 0.25, axis=-1)


def aggregate_mean(scores: np.ndarray) -> np.ndarray:
    """Mean over tasks of the per-task mean over runs."""
    return np.asarray(scores, dtype=float).mean(axis=-2).mean(axis=-1)


def aggregate_median(scores: np.ndarray) -> np.ndarray:
    """Median over tasks of the per-task mean over runs."""
    return np.median(np.asarray(scores, dtype=float).mean(axis=-2), axis=-1)


def _resample(a: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """``(reps, runs, tasks)``: each task's runs drawn with replacement, independently per task (stratified)."""
    runs, tasks = a.shape
    idx = rng.integers(0, runs, size=(reps, runs, tasks))
    return np.take_along_axis(np.broadcast_to(a, (reps, runs, tasks)), idx, axis=1)


def stratified_bootstrap_ci(
    scores: Sequence[float] | np.ndarray,
    statistic: Statistic,
    *,
    reps: int = 20_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """``(point, lo, hi)``: the statistic of the scores and its stratified-bootstrap percentile interval."""
    a = _as_matrix(scores)
    rng = np.random.default_rng(seed)
    boot = statistic(_resample(a, reps, rng))
    tail = 100 * (1 - confidence) / 2
    lo, hi = np.percentile(boot, [tail, 100 - tail])
    return float(statistic(a)), float(lo), float(hi)


def interval_estimates(
    scores: Sequence[float] | np.ndarray, *, reps: int = 20_000, confidence: float = 0.95, seed: int = 0
) -> dict[str, tuple[float, float, float]]:
    """IQM, mean and median, each ``(point, lo, hi)``."""
    return {
        name: stratified_bootstrap_ci(scores, fn, reps=reps, confidence=confidence, seed=seed)
        for name, fn in (("iqm", aggregate_iqm), ("mean", aggregate_mean), ("median", aggregate_median))
    }


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) of ``(..., m, tasks)`` over ``(..., n, tasks)``: U / (m n) per task, averaged over tasks."""
    greater = (x[..., :, None, :] > y[..., None, :, :]).mean(axis=(-3, -2))
    ties = (x[..., :, None, :] == y[..., None, :, :]).mean(axis=(-3, -2))
    return (greater + 0.5 * ties).mean(axis=-1)


def probability_of_improvement(scores_x: Sequence[float] | np.ndarray, scores_y: Sequence[float] | np.ndarray) -> float:
    """P(X > Y): the probability that a run of X scores above a run of Y on a task, averaged over tasks."""
    x, y = _as_matrix(scores_x), _as_matrix(scores_y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"X has {x.shape[1]} tasks and Y {y.shape[1]}")
    return float(_improvement(x, y))


def probability_of_improvement_ci(
    scores_x: Sequence[float] | np.ndarray,
    scores_y: Sequence[float] | np.ndarray,
    *,
    reps: int = 5_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """``(P(X > Y), lo, hi)``, X's and Y's runs resampled independently within each task."""
    x, y = _as_matrix(scores_x), _as_matrix(scores_y)
    point = probability_of_improvement(x, y)
    rng = np.random.default_rng(seed)
    boot = _improvement(_resample(x, reps, rng), _resample(y, reps, rng))
    tail = 100 * (1 - confidence) / 2
    lo, hi = np.percentile(boot, [tail, 100 - tail])
    return point, float(lo), float(hi)


def performance_profile(
    scores: Sequence[float] | np.ndarray,
    taus: Sequence[float] | np.ndarray,
    *,
    reps: int = 2_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(fraction, lo, hi)`` per tau: the fraction of all scores strictly above tau, with its stratified-bootstrap
    interval."""
    a = _as_matrix(scores)
    t = np.asarray(taus, dtype=float)

    def fraction(s: np.ndarray) -> np.ndarray:
        flat = s.reshape(*s.shape[:-2], -1)
        return (flat[..., None] > t).mean(axis=-2)

    rng = np.random.default_rng(seed)
    boot = fraction(_resample(a, reps, rng))
    tail = 100 * (1 - confidence) / 2
    lo, hi = np.percentile(boot, [tail, 100 - tail], axis=0)
    return fraction(a), lo, hi
