"""Rig-level statistics: the cluster bootstrap covers at its nominal level where the case-level interval does not,
and no case or rig is ever dropped from an aggregate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gc_env.protocol import stats, suites


def _clustered(rng: np.random.Generator, rigs: int = 40, cases: int = 9) -> tuple[np.ndarray, list[int]]:
    """Cases of one rig share its effect (sd 1) besides their own noise (sd 0.3): intra-rig correlation 0.92."""
    effect = rng.normal(0.0, 1.0, rigs)
    values = np.repeat(effect, cases) + rng.normal(0.0, 0.3, rigs * cases)
    return values, list(np.repeat(np.arange(rigs), cases))


def test_the_rig_bootstrap_covers_at_its_nominal_level_and_the_case_bootstrap_does_not() -> None:
    rng = np.random.default_rng(0)
    reps = 300
    rig_hits = case_hits = 0
    for k in range(reps):
        values, labels = _clustered(rng)
        by_rig = stats.mean_ci(values, resamples=1000, seed=k, rigs=labels)
        by_case = stats.mean_ci(values, resamples=1000, seed=k)
        rig_hits += by_rig.lo <= 0.0 <= by_rig.hi  # the true mean is 0
        case_hits += by_case.lo <= 0.0 <= by_case.hi
    # nominal 95%: with 300 replications the coverage's standard error is about 1.3 points; a percentile bootstrap over
    # 40 clusters runs a little under nominal
    assert 0.88 <= rig_hits / reps <= 0.99, rig_hits / reps
    assert case_hits / reps < 0.75, case_hits / reps  # cases of one rig are not independent


def test_the_rig_interval_says_how_many_cases_and_rigs_and_needs_five_rigs() -> None:
    st = stats.mean_ci([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], rigs=["a", "a", "b", "b", "c", "c"])
    assert (st.n, st.rigs, st.has_interval) == (6, 3, False)  # six cases, but three rigs: no interval
    assert st.format() == "3.500 (n=6 on 3 rigs)"
    st = stats.mean_ci(np.arange(10.0), rigs=list("aabbccddee"))
    assert (st.n, st.rigs) == (10, 5) and st.lo < st.mean < st.hi and st.format().endswith("(n=10 on 5 rigs)")
    with pytest.raises(ValueError, match="one label per value"):
        stats.mean_ci([1.0, 2.0], rigs=["a"])


def test_a_rig_weighs_by_its_cases_as_in_the_point_estimate() -> None:
    values, labels = [0.0] * 9 + [1.0], ["a"] * 9 + ["b"]
    st = stats.mean_ci(values, rigs=labels)
    assert st.mean == pytest.approx(0.1)  # the mean over cases, not over rig means


def test_no_case_or_rig_is_dropped() -> None:
    with_group = suites.build_suite("validation", rigs=6)
    cases = suites.build_suite("validation", rigs=6, low_friction=False)
    lf = [c for c in with_group if c.group == "low_friction"]
    assert with_group[: len(cases)] == cases and len(with_group) == len(cases) + len(lf)  # the group comes last
    assert len({c.plant for c in lf}) == 8 and not {c.plant for c in lf} & {c.plant for c in cases}  # rigs of its own
    assert len({c.plant for c in cases}) == 7
    per_rig: dict[str, set[str]] = {}  # every rig gets the cases that tell the story
    for c in cases:
        per_rig.setdefault(c.plant, set()).add(c.group)
    assert all({"step", "ramp", "rest", "random"} <= groups for groups in per_rig.values())
    rng = np.random.default_rng(1)
    rows = []
    for c in cases:
        for name in ("passive", "paper", "x"):
            failed = name == "x" and c.group in suites.ACC_GROUPS and rng.uniform() < 0.2  # some fail: counted
            rows.append({
                "case": c.name, "plant": c.plant, "group": c.group, "controller": name, "breakaway_force": 0.7,
                "rms_acc_error": math.nan if failed else rng.uniform(0.1, 1.0), "terminated": int(failed),
                "peak_vel_error": rng.uniform(0.01, 0.1), "peak_pos_error": rng.uniform(0.01, 0.1),
                "static_friction": rng.uniform(0.1, 0.7) if c.group == "ramp" else math.nan, "jolt": 0,
            })  # fmt: skip
    suites.score_rows(rows)
    acc_cases = sum(1 for c in cases if c.group in suites.ACC_GROUPS)
    ramps = sum(1 for c in cases if c.group == "ramp")
    paired = suites.paired_differences(rows, "paper")["x"]
    assert (paired["acc"].n, paired["acc"].rigs) == (acc_cases, 7)
    assert (paired["position"].n, paired["friction"].n, paired["friction"].rigs) == (acc_cases, ramps, 7)
    x = [r for r in rows if r["controller"] == "x"]
    acc = suites.rig_mean(x, "acc_reduction", lambda r: r["group"] in suites.ACC_GROUPS)
    assert acc.n == acc_cases and not math.isnan(acc.mean)  # the failed cases scored as no better than passive
