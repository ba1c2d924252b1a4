"""The verdicts' reasons (gc_env.protocol.verdicts): the same yes/no as the rule (gc_env.protocol.suites.better_than)
on every kind of input, a "no" that names the failing criterion with its figure, and signs that never contradict each other."""

from __future__ import annotations

import itertools
import math

import pytest

from gc_env.protocol import suites, verdicts
from gc_env.protocol.suites import Stat

NAN = math.nan


def _stat(mean: float, lo: float, hi: float, rigs: int = 41) -> Stat:
    return Stat(mean, lo, hi, 100, rigs)


#: intervals wholly below zero, straddling it, wholly above it, and none (too few rigs)
KINDS = {
    "below": _stat(-0.1, -0.15, -0.05),
    "across": _stat(0.01, -0.02, 0.04),
    "above": _stat(0.3, 0.28, 0.32),
    "none": Stat(-0.1, NAN, NAN, 9, 3),
}


@pytest.mark.parametrize("acc,fric,pos,jolts", list(itertools.product(KINDS, KINDS, KINDS, (0, 2))))
def test_the_verdict_agrees_with_the_rule(acc: str, fric: str, pos: str, jolts: int) -> None:
    paired = {"acc": KINDS[acc], "friction": KINDS[fric], "position": KINDS[pos]}
    v = verdicts.verdict(paired, jolts)
    assert v.better == suites.better_than(paired, jolts)
    assert v.better == (not v.reasons)


def test_a_no_names_the_failed_criterion_with_its_figure() -> None:
    paired = {"acc": _stat(-0.109, -0.140, -0.075), "friction": _stat(-0.01, -0.02, -0.005),
              "position": _stat(0.299, 0.282, 0.315)}  # fmt: skip
    v = verdicts.verdict(paired, 0)
    assert not v.better
    assert v.reasons == ("peak position +29.9% [+28.2, +31.5] is wholly above zero",)
    assert v.text() == "no: peak position +29.9% [+28.2, +31.5] is wholly above zero"
    assert verdicts.verdict(paired, 3).reasons[-1] == "3 jolts the paper's controller does not make on the same rigs"
    assert verdicts.verdict(paired, 1).reasons[-1] == "1 jolt the paper's controller does not make on the same rig"


def test_too_few_rigs_is_one_reason() -> None:
    few = Stat(-0.2, NAN, NAN, 9, 3)
    v = verdicts.verdict({"acc": few, "friction": few, "position": few}, 0)
    assert v.reasons == ("RMS acc. error and static friction have no interval (fewer than 5 rigs)",)


def test_the_criteria_are_an_argument() -> None:
    """A changed rule is a changed tuple of criteria: here the acceleration error alone."""
    paired = {"acc": KINDS["below"], "friction": KINDS["above"], "position": KINDS["above"]}
    assert verdicts.verdict(paired, 0, verdicts.CRITERIA[:1]).better
    assert not verdicts.verdict(paired, 0).better


def test_signs_never_contradict() -> None:
    assert verdicts.signed(_stat(-0.109, -0.140, -0.075)) == "-10.9% [-14.0, -7.5]"
    assert verdicts.signed(_stat(0.0, 0.0, 0.0)) == "0.0% [0.0, 0.0]"
    assert verdicts.signed(_stat(-1e-9, -1e-9, 1e-9)) == "0.0% [0.0, 0.0]"  # no "-0.0"
    assert verdicts.reduction(_stat(0.683, 0.670, 0.697)) == "68.3% [67.0, 69.7]"  # a cut: positive, same side
    assert verdicts.reduction(_stat(-0.05, -0.08, -0.02)) == "-5.0% [-8.0, -2.0]"  # an increase
    assert _stat(-1e-9, -2e-9, 1e-9).format(100, 1, "%", True) == "0.0% [0.0, 0.0] (n=100 on 41 rigs)"
    assert _stat(-0.2, -0.3, -0.1).format(100, 1, "%", True).startswith("-20.0% [-30.0, -10.0]")


def test_a_score_carries_its_verdict() -> None:
    """agents.scoring.Score.verdict is beats_paper with its reasons (the same rule)."""
    from agents.scoring import Score

    s = Score("x", "test", KINDS["below"], KINDS["below"], KINDS["above"], KINDS["below"], KINDS["below"], 0, 10, 0, [])
    assert not s.beats_paper and s.verdict.text() == "no: peak position +30.0% [+28.0, +32.0] is wholly above zero"


def test_an_early_end_the_paper_does_not_have_fails_the_rule() -> None:
    """The safety rule: a case ended early (slack cable, end stop) where the paper's controller runs to the end is a
    "no", whatever the figures; an early end the paper's controller shares is not counted."""
    rows = [
        {"controller": "paper", "case": "a", "plant": "r1", "terminated": 0},
        {"controller": "paper", "case": "b", "plant": "r1", "terminated": 1},
        {"controller": "x", "case": "a", "plant": "r1", "terminated": 0},
        {"controller": "x", "case": "b", "plant": "r1", "terminated": 1},
        {"controller": "y", "case": "a", "plant": "r1", "terminated": "1"},  # as read back from results.csv
        {"controller": "y", "case": "b", "plant": "r1", "terminated": "0"},
    ]
    assert suites.added_failures(rows, "x", "paper") == 0
    assert suites.added_failures(rows, "y", "paper") == 1
    good = Stat(-0.1, -0.2, -0.05, 40, 8)
    paired = {"acc": good, "friction": good, "position": good}
    assert suites.better_than(paired, 0, 0) and not suites.better_than(paired, 0, 1)
    v = verdicts.verdict(paired, 0, added_failures=1)
    said = "1 case ended early (slack cable or end stop) where the paper's controller runs to the end"
    assert not v.better and v.reasons == (said,)
