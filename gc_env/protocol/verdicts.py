"""Why a controller is, or is not, "better than the paper": the rule's criteria, each with the figure it judged.

    v = verdict(paired, added, added_failures=ended)  # paired: gc_env.protocol.suites.paired_differences(...)[name]
    v.better, v.reasons                        # False, ["peak position +29.9% [+28.2, +31.5] is above zero"]
    v.text()                                   # "no: peak position +29.9% [+28.2, +31.5] is above zero"

The rule (:func:`gc_env.protocol.suites.better_than`) is a conjunction of criteria on the rig-level intervals of the paired
changes against the paper's controller, on the jolts and on the early ends.  :data:`CRITERIA` spells each out with its label, its
test and how its figure prints, so that a "no" can name the one that failed instead of leaving the reader to find it
in a table.  Every function here takes the criteria as an argument: a changed rule is a changed tuple, and the test
holds :func:`verdict` to :func:`gc_env.protocol.suites.better_than` on the same inputs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gc_env.protocol.stats import MIN_INTERVAL_RIGS, Stat


def _has_interval(stat: Stat | None) -> bool:
    return stat is not None and stat.has_interval


__all__ = ["CRITERIA", "Criterion", "Verdict", "reduction", "signed", "verdict"]


@dataclass(frozen=True)
class Criterion:
    """One condition of the rule on one paired change (``key`` of the paired dict, e.g. ``"acc"``).

    ``passes(stat)`` is the test; ``fails_as`` the phrase a failure prints after the figure ("is not below zero");
    ``missing_passes``: whether a change without an interval (too few rigs) or absent passes (the position
    criterion only asks that an interval, where there is one, is not above zero)."""

    key: str
    label: str
    passes: Callable[[Stat], bool]
    fails_as: str
    scale: float = 100.0
    digits: int = 1
    unit: str = "%"
    missing_passes: bool = False

    def judge(self, stat: Stat | None) -> str | None:
        """``None`` if ``stat`` meets this criterion, else the reason it does not, with its figure."""
        if stat is None or not stat.has_interval:
            if self.missing_passes:
                return None
            figure = "n/a" if stat is None else signed(stat, self.scale, self.digits, self.unit)
            return f"{self.label} {figure} has no interval (fewer than {MIN_INTERVAL_RIGS} rigs)"
        if self.passes(stat):
            return None
        return f"{self.label} {signed(stat, self.scale, self.digits, self.unit)} {self.fails_as}"


#: the rule of :func:`gc_env.protocol.suites.better_than`, criterion by criterion (the jolt condition is :func:`verdict`'s)
CRITERIA: tuple[Criterion, ...] = (
    Criterion("acc", "RMS acc. error", lambda s: s.hi < 0, "is not wholly below zero"),
    Criterion("friction", "static friction", lambda s: s.hi < 0, "is not wholly below zero", 1.0, 4, " N"),
    Criterion("position", "peak position", lambda s: s.lo <= 0, "is wholly above zero", missing_passes=True),
)


@dataclass(frozen=True)
class Verdict:
    """Whether every criterion held, and, for each that did not, why (its label and figure)."""

    better: bool
    reasons: tuple[str, ...]

    def text(self) -> str:
        """``"yes"`` or ``"no: <reason>; <reason>"``."""
        return "yes" if self.better else "no: " + "; ".join(self.reasons)


def verdict(
    paired: dict[str, Stat], added_jolts: int, criteria: Sequence[Criterion] = CRITERIA, *, added_failures: int = 0
) -> Verdict:
    """The verdict of ``criteria`` on one controller's paired changes (``paired``: key -> :class:`Stat`), the
    jolts it adds to the paper's controller's (:func:`gc_env.protocol.suites.added_jolts`: a jolt or a rest motion
    on a rig where the paper's controller holds the payload still, or jolt cases beyond the paper's on any other
    rig) and the episodes it ends early where the paper's controller does not (``added_failures``,
    :func:`gc_env.protocol.suites.added_failures`: a slack cable or an end stop): any is a failure."""
    unmeasured = [c.label for c in criteria if not c.missing_passes and not _has_interval(paired.get(c.key))]
    reasons = [r for c in criteria if c.label not in unmeasured and (r := c.judge(paired.get(c.key))) is not None]
    if unmeasured:  # one reason for all: the suite has too few rigs for an interval, whatever the figures
        verb = "has" if len(unmeasured) == 1 else "have"
        reasons.insert(0, f"{' and '.join(unmeasured)} {verb} no interval (fewer than {MIN_INTERVAL_RIGS} rigs)")
    if added_jolts:
        s = "s" if added_jolts != 1 else ""
        reasons.append(f"{added_jolts} jolt{s} the paper's controller does not make on the same rig{s}")
    if added_failures:
        s = "s" if added_failures != 1 else ""
        reasons.insert(0, f"{added_failures} case{s} ended early (slack cable or end stop) where the paper's "
                          f"controller runs to the end")  # fmt: skip
    return Verdict(not reasons, tuple(reasons))


def _num(x: float, digits: int, sign: bool) -> str:
    """``x`` to ``digits`` places, never ``-0.0`` (a rounded zero has no sign)."""
    v = round(x, digits) + 0.0
    return f"{v:{'+' if sign and v != 0 else ''}.{digits}f}"


def signed(stat: Stat, scale: float = 100.0, digits: int = 1, unit: str = "%") -> str:
    """A paired change: ``+29.9% [+28.2, +31.5]``, its sign on the mean and on both ends (``n/a`` without cases)."""
    if stat.n == 0 or stat.mean != stat.mean:
        return "n/a"
    m = _num(scale * stat.mean, digits, True) + unit
    if not stat.has_interval:
        return m
    return f"{m} [{_num(scale * stat.lo, digits, True)}, {_num(scale * stat.hi, digits, True)}]"


def reduction(stat: Stat, scale: float = 100.0, digits: int = 1, unit: str = "%") -> str:
    """A reduction (positive is less): ``68.3% [67.0, 69.7]``, the interval on the same side as the mean; a
    negative mean is an increase and prints with its minus sign on all three numbers."""
    if stat.n == 0 or stat.mean != stat.mean:
        return "n/a"
    m = _num(scale * stat.mean, digits, False) + unit
    if not stat.has_interval:
        return m
    return f"{m} [{_num(scale * stat.lo, digits, False)}, {_num(scale * stat.hi, digits, False)}]"
