"""gc_env.protocol.stats against rliable's definitions, on small examples computed by hand."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from gc_env.protocol.stats import (
    aggregate_iqm,
    aggregate_mean,
    aggregate_median,
    interval_estimates,
    performance_profile,
    probability_of_improvement,
    probability_of_improvement_ci,
    stratified_bootstrap_ci,
)


def test_iqm_is_the_mean_of_the_middle_half_pooled_over_tasks() -> None:
    # 8 scores pooled: 2 cut from each end, mean of 3, 4, 5, 6
    scores = np.array([[1, 8], [2, 7], [3, 6], [4, 5]], dtype=float)
    assert aggregate_iqm(scores) == pytest.approx(4.5)
    # an outlier run does not move it
    assert aggregate_iqm(np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 100.0])[:, None]) == pytest.approx(0.45)


def test_mean_and_median_are_over_per_task_means() -> None:
    scores = np.array([[0.0, 10.0, 1.0], [2.0, 20.0, 1.0]])  # task means 1, 15, 1
    assert aggregate_mean(scores) == pytest.approx(17 / 3)
    assert aggregate_median(scores) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("x", "y", "expected"),
    [
        ([3, 1], [2, 2], 0.5),  # pairs: 3>2, 3>2, 1<2, 1<2
        ([2, 3], [1, 2], 0.875),  # 2>1, 2=2 (one half), 3>1, 3>2: 3.5 of 4
        ([1, 1], [1, 1], 0.5),  # all ties
        ([5, 6, 7], [0], 1.0),
    ],
)
def test_probability_of_improvement_one_task(x: list[float], y: list[float], expected: float) -> None:
    assert probability_of_improvement(x, y) == pytest.approx(expected)


def test_probability_of_improvement_is_mann_whitney_u_averaged_over_tasks() -> None:
    rng = np.random.default_rng(3)
    x = rng.integers(0, 4, size=(5, 3)).astype(float)  # integers: ties happen
    y = rng.integers(0, 4, size=(4, 3)).astype(float)
    u = [sps.mannwhitneyu(x[:, k], y[:, k], alternative="greater").statistic / (5 * 4) for k in range(3)]
    assert probability_of_improvement(x, y) == pytest.approx(np.mean(u))
    # hand example over two tasks: task 0 gives 1, task 1 gives 0
    assert probability_of_improvement([[1, 0], [2, 0]], [[0, 1], [0, 1]]) == pytest.approx(0.5)


def test_stratified_bootstrap_resamples_runs_within_each_task() -> None:
    # task 0 always scores 0 and task 1 always 1: every stratified resample keeps both tasks, so the mean over
    # tasks is exactly 0.5 in each; resampling the pooled scores would spread it
    scores = np.array([[0.0, 1.0]] * 4)
    assert stratified_bootstrap_ci(scores, aggregate_mean, reps=2000) == (0.5, 0.5, 0.5)


def test_bootstrap_interval_of_two_runs() -> None:
    # resampled means of runs {0, 1} are 0, 1/2, 1 with probabilities 1/4, 1/2, 1/4: the 95% percentile interval
    # is [0, 1]
    point, lo, hi = stratified_bootstrap_ci([0.0, 1.0], aggregate_mean, reps=4000)
    assert (point, lo, hi) == (0.5, 0.0, 1.0)


def test_interval_estimates_contain_the_point_and_shrink_with_more_runs() -> None:
    rng = np.random.default_rng(0)
    few, many = rng.normal(size=5), rng.normal(size=500)
    for name, (point, lo, hi) in interval_estimates(few).items():
        assert lo <= point <= hi, name
    width_few = np.diff(interval_estimates(few)["iqm"][1:])[0]
    width_many = np.diff(interval_estimates(many)["iqm"][1:])[0]
    assert width_many < width_few


def test_probability_of_improvement_interval() -> None:
    p, lo, hi = probability_of_improvement_ci([1.0, 2.0, 3.0], [0.0, 0.0, 0.0])
    assert (p, lo, hi) == (1.0, 1.0, 1.0)
    p, lo, hi = probability_of_improvement_ci([0.0, 1.0, 2.0, 3.0], [1.5, 1.5])
    assert p == pytest.approx(0.5) and lo < 0.5 < hi


def test_performance_profile_counts_scores_strictly_above_tau() -> None:
    frac, lo, hi = performance_profile([0.1, 0.2, 0.3, 0.4], [0.0, 0.25, 0.4])
    np.testing.assert_allclose(frac, [1.0, 0.5, 0.0])
    assert np.all(lo <= frac) and np.all(frac <= hi)


def test_non_finite_scores_are_refused() -> None:
    with pytest.raises(ValueError, match="finite"):
        stratified_bootstrap_ci([1.0, np.nan], aggregate_iqm)


def test_the_rig_bootstrap_sees_the_spread_between_rigs_that_the_stratified_one_cannot() -> None:
    """Three runs that agree on every case, on six rigs that differ: resampling runs within cases finds no
    uncertainty; resampling rigs finds the rigs' spread, centred on the point estimate.  Rigs that agree too: none."""
    rigs = [r for r in range(6) for _ in range(4)]  # 4 cases a rig
    per_case = np.array([float(r) for r in rigs])
    scores = np.tile(per_case, (3, 1))
    assert stratified_bootstrap_ci(scores, aggregate_mean, reps=1000) == (2.5, 2.5, 2.5)
    point, lo, hi = stratified_bootstrap_ci(scores, aggregate_mean, reps=1000, clusters=rigs)
    assert point == 2.5 and lo < 2.0 and hi > 3.0
    flat = np.ones_like(scores)
    assert stratified_bootstrap_ci(flat, aggregate_iqm, reps=200, clusters=rigs) == (1.0, 1.0, 1.0)
    p, plo, phi = probability_of_improvement_ci(scores, scores - 1.0, reps=500, clusters=rigs)
    assert (p, plo, phi) == (1.0, 1.0, 1.0)  # better on every case of every rig, whichever rigs are drawn
    with pytest.raises(ValueError, match="one label"):
        stratified_bootstrap_ci(scores, aggregate_mean, clusters=rigs[:-1])
