"""Margins of the discrete loops against closed forms and the simulator, the departure set, the robust designs and
the joint-departure draw."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from baselines import damping_design as dd
from baselines import design
from baselines.margins import (
    DEFAULT_DEPARTURES,
    Departures,
    controller_polynomials,
    departure_sample,
    loop_margins,
    margins_of,
)
from gc_env import PlantParams


@pytest.fixture(autouse=True)
def _quiet() -> None:
    warnings.filterwarnings("ignore", message="stability_margins")


@pytest.mark.parametrize("k", [0.2, 0.5, 0.9])
def test_margins_of_a_pi_loop_match_its_closed_form(k: float) -> None:
    # L(z) = k (z + 1) / (z (z - 1)): a PI (zero at -1) with the one-sample delay around a unit plant.  On the unit
    # circle |L| = k cot(w/2) and arg L = -pi/2 - w, so the gain crossover is at w_c = 2 atan(k), the phase margin
    # 90 deg - w_c, the delay margin (pi/2 - w_c)/w_c samples, and the phase is -180 deg at w = pi/2, |L| = k there.
    m = margins_of(np.array([k, k]), np.array([1.0, -1.0, 0.0]), 1.0)
    wc = 2.0 * math.atan(k)
    assert m.stable
    assert m.gain_margin == pytest.approx(20.0 * math.log10(1.0 / k), abs=1e-6)
    assert m.phase_margin == pytest.approx(90.0 - math.degrees(wc), abs=1e-6)
    assert m.delay_margin == pytest.approx((math.pi / 2 - wc) / wc, rel=1e-6)


def test_the_pi_loop_past_its_gain_margin_is_unstable() -> None:
    # the same loop closes on z^2 + (k - 1) z + k: the product of its poles is k, so it is unstable past k = 1, which
    # is where the gain margin 1/k runs out
    assert margins_of(np.array([0.9, 0.9]), np.array([1.0, -1.0, 0.0]), 1.0).gain_margin > 0
    bad = margins_of(np.array([1.2, 1.2]), np.array([1.0, -1.0, 0.0]), 1.0)
    assert not bad.stable and bad.delay_margin == 0.0 and bad.radius == pytest.approx(math.sqrt(1.2))


def test_the_default_departures_are_the_axes_joint_ranges() -> None:
    from gc_env.protocol.robustness import JOINT_RANGES

    by_field = {
        "payload_mass_scale": "payload_mass", "pulley_damping_scale": "pulley_damping",
        "pulley_inertia_scale": "pulley_inertia", "cable_stiffness_scale": "cable_stiffness",
        "cable_loss_time_scale": "cable_loss_time", "motor_time_constant": "motor_time_constant",
        "gauge_gain_scale": "gauge_gain_error", "sensing_delay": "sensing_delay",
    }  # fmt: skip
    for f, axis in by_field.items():
        assert tuple(getattr(DEFAULT_DEPARTURES, f)) == tuple(JOINT_RANGES[axis]), f


def test_the_departure_sample_stays_in_its_box_and_starts_at_the_nominal_rig() -> None:
    pts = departure_sample(DEFAULT_DEPARTURES, 40, seed=3)
    assert pts[0] == {}
    for pt in pts:
        for name, value in pt.items():
            lo, hi = getattr(DEFAULT_DEPARTURES, name)
            assert lo <= value <= hi, (name, value)
    assert departure_sample(DEFAULT_DEPARTURES, 40, seed=3) == pts
    q, gauge = DEFAULT_DEPARTURES.apply(PlantParams(), {"sensing_delay": 2, "gauge_gain_scale": 1.1})
    assert (q.sensing_delay, gauge) == (2, 1.1)
    with pytest.raises(ValueError, match="cable_stiffness_scale"):
        Departures(cable_stiffness_scale=(2.0, 1.0))


def test_a_loop_the_margins_call_unstable_is_unstable_in_the_simulator() -> None:
    from functools import partial

    import baselines
    from agents import scoring
    from gc_env.protocol import robustness as rb

    p = PlantParams()
    pi = design.default_gains(p)
    nominal, robust = dd.default_damping(p), dd.robust_default_damping(p)
    late = p.replace(sensing_delay=2)
    assert not loop_margins(controller_polynomials(p, pi, nominal), late, 0.0).stable
    assert all(loop_margins(controller_polynomials(p, pi, robust), late, z).stable for z in design.stroke_positions(p))
    cases = [c for c in rb.build_cases(rb.parse_axes(["sensing_delay=2"]), 1) if c.plant.startswith("sensing_delay=2 ")]
    for name, dsg, unstable in (("nominal", "nominal", True), ("robust", "robust", False)):
        maker = scoring.classical_maker(partial(baselines.CableDampingController, design=dsg))
        rows = scoring.case_rows(cases, name, "classical", maker, metrics=rb.case_metrics)[0]
        assert any(rb.is_failure(r) for r in rows) is unstable, name


def test_the_robust_damping_keeps_the_set_stable_with_twice_its_gain() -> None:
    p = PlantParams()
    pi = design.default_gains(p)
    r = dd.robust_damping(p, sample=4, leads=((0.0, 0.3),))
    paper = controller_polynomials(p, pi)
    doubled = controller_polynomials(p, pi, r.gains.with_gain(2 * r.gains.kd))
    for point in departure_sample(DEFAULT_DEPARTURES, 4, 0, corners=False):
        q, gauge = DEFAULT_DEPARTURES.apply(p, point)
        for z in design.stroke_positions(q):
            if loop_margins(paper, q, z, gauge).radius < dd.FIRM_RADIUS:
                assert loop_margins(doubled, q, z, gauge).stable, (point, z)
    assert 0 < r.gains.kd < dd.default_damping(p).kd  # it gives up gain the nominal design takes


def test_the_joint_draw_departs_inside_its_ranges_and_its_draws_are_disjoint() -> None:
    from gc_env.protocol import robustness as rb

    val = rb.joint_draw(5, rb.sweep_seed("validation", joint=True))
    test = rb.joint_draw(5, rb.sweep_seed("test", joint=True))
    assert rb.joint_draw(5, rb.sweep_seed("test", joint=True)) == test
    for _, values in val + test:
        for a in rb.AXES:
            lo, hi = a.joint_range()
            assert lo <= values[a.name] <= hi, (a.name, values[a.name])
    assert {p for p, _ in val}.isdisjoint(p for p, _ in test)
    wide = rb.joint_draw(20, rb.sweep_seed("test", joint=True), wide=True)
    assert any(v["sensing_delay"] == 3 for _, v in wide) and all(0 <= v["sensing_delay"] <= 3 for _, v in wide)
    seeds = {s: {s + 7919 * k for k in range(100)} for s in (*rb.SWEEP_SEEDS.values(), *rb.JOINT_SEEDS.values())}
    for a in seeds:
        for b in seeds:
            assert a == b or seeds[a].isdisjoint(seeds[b])


def test_the_margins_command_rejects_a_bad_sample_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from experiments import margins
    from gc_env.cli import USAGE_ERROR, run_cli

    out = tmp_path / "out"
    assert run_cli(margins.main, ["--sample", "-1", "--out", str(out)], prog="margins") == USAGE_ERROR
    err = capsys.readouterr().err
    assert "--sample -1 must be in [0, 10000]" in err and err.count("\n") == 1
    assert not out.exists()


def test_the_tradeoff_command_rejects_a_bad_gain_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from experiments import tradeoff
    from gc_env.cli import USAGE_ERROR, run_cli

    out = tmp_path / "out"
    assert run_cli(tradeoff.main, ["--kd", "0.5", "--out", str(out)], prog="tradeoff") == USAGE_ERROR
    err = capsys.readouterr().err
    assert "must be gains in [0, 1e-2]" in err and err.count("\n") == 1
    assert not out.exists()
