"""The identification report's intervals (gc_env.identify.interval): symmetric where that stays positive, on the log
scale where a positive quantity's symmetric interval would reach zero, symmetric always for the offsets."""

from __future__ import annotations

import math

import pytest

from gc_env import identify as idf


def test_a_narrow_interval_is_symmetric() -> None:
    assert idf.interval("static_friction", 0.008, 0.0001, 1.96) == pytest.approx((0.008 - 0.000196, 0.008 + 0.000196))


def test_a_wide_interval_of_a_positive_quantity_is_on_the_log_scale() -> None:
    value, se, q = 0.127, 0.09, 2.45  # symmetric: [-0.09, 0.35]
    lo, hi = idf.interval("stribeck_velocity", value, se, q)
    assert 0 < lo < value < hi
    assert math.log(hi) - math.log(value) == pytest.approx(math.log(value) - math.log(lo))  # symmetric in log
    assert lo * hi == pytest.approx(value**2) and hi == pytest.approx(value * math.exp(q * se / value))


def test_an_offset_may_be_negative() -> None:
    assert idf.interval("gauge_offset", 0.01, 0.02, 1.96) == pytest.approx((0.01 - 0.0392, 0.01 + 0.0392))


def test_the_report_describes_its_intervals_once() -> None:
    assert "log scale" in idf.INTERVALS_NOTE and "bootstrap" in idf.INTERVALS_NOTE
