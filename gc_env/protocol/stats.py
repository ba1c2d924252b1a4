"""The protocol's statistics, in one place: the rig-level aggregate of a suite's cases and the aggregates over seeds.

**Over the cases of a suite** (:class:`Stat`, :func:`mean_ci`): the mean and a 95% cluster-bootstrap interval that
resamples rigs, the unit of evidence (cases of one rig share its friction, trim and cable).

**Over seeds**: aggregate scores over runs the way "Deep RL at the Edge of the Statistical Precipice" (Agarwal et al., 2021)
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

Where the tasks are the cases of a suite, they are not independent: cases of one rig share its friction, trim and
cable.  Given ``clusters`` (one rig label per task), the intervals resample **rigs and runs** instead: each resample
draws the rigs with replacement (all the cases of each rig drawn) and the runs with replacement (a run keeps its
scores on every case), so the interval says how the figure would move on other rigs and other seeds, not on other
runs of the same cases.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats as _stats

__all__ = [
    "MIN_INTERVAL_CASES",
    "MIN_INTERVAL_RIGS",
    "Stat",
    "aggregate_iqm",
    "aggregate_mean",
    "aggregate_median",
    "interval_estimates",
    "iqm",
    "mean_ci",
    "performance_profile",
    "probability_of_improvement",
    "probability_of_improvement_ci",
    "stratified_bootstrap_ci",
]

Statistic = Callable[[np.ndarray], np.ndarray]

#: an aggregate over fewer cases than this is shown as a mean only, without an interval
MIN_INTERVAL_CASES = 5


@dataclass(frozen=True)
class Stat:
    """An aggregate over ``n`` cases on ``rigs`` rigs: the mean and a 95% bootstrap interval that resamples rigs
    (NaN below :data:`MIN_INTERVAL_RIGS` rigs: too few for an interval).  ``rigs=0``: an aggregate whose units are
    the cases themselves (independent runs, not cases of rigs), with no interval below :data:`MIN_INTERVAL_CASES`."""

    mean: float
    lo: float
    hi: float
    n: int
    rigs: int = 0

    def __iter__(self):  # (mean, lo, hi, n) unpacking
        return iter((self.mean, self.lo, self.hi, self.n))

    @property
    def has_interval(self) -> bool:
        return not math.isnan(self.lo)

    def count(self) -> str:
        """``n=N`` or ``n=N on R rigs``."""
        return f"n={self.n}" + (f" on {self.rigs} rigs" if self.rigs else "")

    def format(self, scale: float = 1.0, digits: int = 3, unit: str = "", signed: bool = False) -> str:
        """``mean [lo, hi] (n=N on R rigs)``, or ``mean (n=...)`` without an interval; ``n/a`` without cases."""
        if self.n == 0 or math.isnan(self.mean):
            return "n/a (n=0)"

        def num(x: float) -> str:  # a rounded zero has no sign: never "-0.0" or "+0.0"
            v = round(scale * x, digits) + 0.0
            return f"{v:{'+' if signed and v != 0 else ''}.{digits}f}"

        m = num(self.mean) + unit
        if not self.has_interval:
            return f"{m} ({self.count()})"
        return f"{m} [{num(self.lo)}, {num(self.hi)}] ({self.count()})"


#: an aggregate over fewer rigs than this is shown as a mean only, without an interval
MIN_INTERVAL_RIGS = 5


def mean_ci(values: Iterable[float], resamples: int = 2000, seed: int = 0, rigs: Iterable[Any] | None = None) -> Stat:
    """Mean and 95% bootstrap percentile interval.  A NaN is refused: scored values never are
    (:func:`gc_env.protocol.suites.score_rows`), and a silently dropped case is what this protocol exists to prevent.

    ``rigs`` (one label per value): a cluster bootstrap, the rig the unit.  Cases of one rig share its friction,
    trim and cable, so they are not independent: each resample draws rigs with replacement and takes the mean over
    all the cases of the rigs drawn (each rig weighted by its number of cases, as the point estimate).  Without
    ``rigs``, the values are the units (independent runs)."""
    x = np.asarray(list(values), dtype=float)
    if np.isnan(x).any():
        raise ValueError(f"mean_ci got {int(np.isnan(x).sum())} NaN of {x.size} values: score the failures first (score_rows)")
    labels = None if rigs is None else list(rigs)
    if labels is not None and len(labels) != x.size:
        raise ValueError(f"mean_ci got {x.size} values and {len(labels)} rig labels: one label per value")
    if x.size == 0:
        return Stat(math.nan, math.nan, math.nan, 0, 0)
    m = float(x.mean())
    rng = np.random.default_rng(seed)
    if labels is None:
        if x.size < MIN_INTERVAL_CASES:
            return Stat(m, math.nan, math.nan, int(x.size))
        means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
        lo, hi = np.percentile(means, [2.5, 97.5])
        return Stat(m, float(lo), float(hi), int(x.size))
    _, index = np.unique(np.asarray(labels, dtype=object).astype(str), return_inverse=True)
    k = int(index.max()) + 1
    sums = np.bincount(index, weights=x, minlength=k)
    counts = np.bincount(index, minlength=k).astype(float)
    if k < MIN_INTERVAL_RIGS:
        return Stat(m, math.nan, math.nan, int(x.size), k)
    draw = rng.integers(0, k, size=(resamples, k))
    means = sums[draw].sum(axis=1) / counts[draw].sum(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return Stat(m, float(lo), float(hi), int(x.size), k)


def iqm(values: Iterable[float]) -> float:
    """Interquartile mean: the mean of the middle 50% (25% trimmed from each end, as rliable's
    ``scipy.stats.trim_mean(x, 0.25)``)."""
    x = np.asarray(list(values), dtype=float)
    return float(aggregate_iqm(x[None, :])) if x.size else math.nan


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


def _cluster_columns(clusters: Sequence[Any], tasks: int) -> list[np.ndarray]:
    """The task columns of each cluster (rig), in order of first appearance."""
    labels = [str(c) for c in clusters]
    if len(labels) != tasks:
        raise ValueError(f"got {tasks} tasks and {len(labels)} cluster labels: one label (rig) per task")
    order = list(dict.fromkeys(labels))
    return [np.flatnonzero(np.asarray(labels, dtype=object) == c) for c in order]


def _cluster_draws(columns: list[np.ndarray], runs: int, reps: int, rng: np.random.Generator):
    """``reps`` pairs (rows, cols): the runs drawn with replacement and the columns of the rigs drawn with
    replacement (:func:`stratified_bootstrap_ci`'s ``clusters``)."""
    k = len(columns)
    for _ in range(reps):
        rigs = rng.integers(0, k, size=k)
        yield rng.integers(0, runs, size=runs), np.concatenate([columns[j] for j in rigs])


def stratified_bootstrap_ci(
    scores: Sequence[float] | np.ndarray,
    statistic: Statistic,
    *,
    reps: int = 20_000,
    confidence: float = 0.95,
    seed: int = 0,
    clusters: Sequence[Any] | None = None,
) -> tuple[float, float, float]:
    """``(point, lo, hi)``: the statistic of the scores and its stratified-bootstrap percentile interval; with
    ``clusters`` (a rig label per task), the interval of the bootstrap that resamples rigs and runs (module
    docstring; at most 5 000 resamples)."""
    a = _as_matrix(scores)
    rng = np.random.default_rng(seed)
    if clusters is None:
        boot = statistic(_resample(a, reps, rng))
    else:
        draws = _cluster_draws(_cluster_columns(clusters, a.shape[1]), a.shape[0], min(reps, 5_000), rng)
        boot = np.array([float(statistic(a[np.ix_(rows, cols)])) for rows, cols in draws])
    tail = 100 * (1 - confidence) / 2
    lo, hi = np.percentile(boot, [tail, 100 - tail])
    return float(statistic(a)), float(lo), float(hi)


def interval_estimates(
    scores: Sequence[float] | np.ndarray,
    *,
    reps: int = 20_000,
    confidence: float = 0.95,
    seed: int = 0,
    clusters: Sequence[Any] | None = None,
) -> dict[str, tuple[float, float, float]]:
    """IQM, mean and median, each ``(point, lo, hi)`` (``clusters``: as :func:`stratified_bootstrap_ci`'s)."""
    return {
        name: stratified_bootstrap_ci(scores, fn, reps=reps, confidence=confidence, seed=seed, clusters=clusters)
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
    clusters: Sequence[Any] | None = None,
) -> tuple[float, float, float]:
    """``(P(X > Y), lo, hi)``, X's and Y's runs resampled independently within each task; with ``clusters`` (a rig
    label per task), the rigs resampled too, the same rigs for X and Y."""
    x, y = _as_matrix(scores_x), _as_matrix(scores_y)
    point = probability_of_improvement(x, y)
    rng = np.random.default_rng(seed)
    if clusters is None:
        boot = _improvement(_resample(x, reps, rng), _resample(y, reps, rng))
    else:
        columns = _cluster_columns(clusters, x.shape[1])
        boot = np.array([
            float(_improvement(x[np.ix_(rows, cols)], y[np.ix_(rng.integers(0, y.shape[0], size=y.shape[0]), cols)]))
            for rows, cols in _cluster_draws(columns, x.shape[0], reps, rng)
        ])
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
