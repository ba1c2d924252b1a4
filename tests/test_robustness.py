"""Robustness sweeps: the axes move the rig's truth, the nominal point is the rigs as they are, failures count."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

pytest.importorskip("torch")

from agents import scoring
from baselines import labels
from experiments import robustness as rb
from gc_env import PlantParams
from gc_env.cli import USAGE_ERROR, run_cli
from gc_env.protocol import suites


def _axes(*items: str) -> tuple[rb.Axis, ...]:
    return rb.parse_axes(list(items))


def test_every_axis_has_its_nominal_value_and_enough_values() -> None:
    for axis in rb.AXES:
        assert axis.nominal in axis.values, axis.name
        if axis.integer or axis.name == "target_gravity":
            continue
        assert len(axis.values) >= 11, axis.name
    assert rb.parse_axes(["sensing_delay"])[0].values == (0, 1, 2, 3)  # an integer axis: every value of its range
    rig = suites.held_out_plants(1, rb.SEED)[0]
    for axis in rb.AXES:  # at the nominal value a rig is itself; elsewhere the axis's field moves
        assert axis.apply(rig, axis.nominal) == rig, axis.name
        far = axis.values[-1] if axis.values[0] == axis.nominal else axis.values[0]
        if axis.name != "target_gravity":
            assert axis.apply(rig, far) != rig, axis.name


def test_the_nominal_point_is_the_suite_on_the_same_rigs() -> None:
    import baselines

    axes = _axes("static_friction=1", "trim_error=0", "gauge_noise=1")
    spec = rb.RobustnessSpec(axes, rigs=2, include_agents=False, controllers=("PI + fuzzy (paper)",))
    rows = rb.sweep(spec, progress=False)
    paper = [r for r in rows if r["controller"] == "PI + fuzzy (paper)"]
    # the same rigs through the suite's runner, each case alone (a batch of one)
    rigs = suites.held_out_plants(2, rb.SEED)
    cases = [suites.Case(t.name, t.group, f"rig #{k + 1}", p, t.scenario(k), rb.SEED + 1 + k * len(rb.CASES) + j,
                         steps=t.steps, window=t.window)
             for k, p in enumerate(rigs) for j, t in enumerate(rb.CASES)]  # fmt: skip
    make = scoring.classical_maker(baselines.PaperController)
    suite_rows = [scoring.case_rows([c], "paper", "classical", make)[0][0] for c in cases]
    keys = ("rms_acc_error", "peak_vel_error", "peak_pos_error", "static_friction", "jolt", "max_speed", "drift")
    by_axis = {}
    for r in paper:
        by_axis.setdefault(r["axis"], []).append(r)
    for axis_rows in by_axis.values():
        assert len(axis_rows) == len(suite_rows)
        for a, b in zip(axis_rows, suite_rows, strict=True):
            for k in keys:
                assert a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])), (a["axis"], a["case"], k)


def test_passive_against_itself_scores_zero_reduction_everywhere() -> None:
    axes = rb.quick_axes(_axes("static_friction", "cable_stiffness", "sensing_delay"))
    spec = rb.RobustnessSpec(axes, rigs=1, include_agents=False, controllers=("passive",))
    points = rb.point_table(rb.sweep(spec, progress=False), axes)
    assert points and all(p["controller"] == "passive" and p["acc_reduction"] == 0.0 for p in points)


def test_an_unstable_setting_is_reported_as_a_failure() -> None:
    axes = _axes("sensing_delay")  # three samples of extra delay destabilise the nominal cable damping's loop
    name = labels.DAMPED_NOMINAL
    spec = rb.RobustnessSpec(axes, rigs=2, include_agents=False, controllers=(name,))
    rows = rb.sweep(spec, progress=False)
    points = rb.point_table(rows, axes)
    damped = {p["value"]: p for p in points if p["controller"] == name}
    assert damped[0]["failures"] == 0 and damped[3]["failures"] > 0
    assert any(r["diverged"] for r in rows if r["controller"] == name and r["value"] == 3)
    score = rb.score_axis(points, axes[0], name)
    assert score["score"] < 1 and "3" in score["failing_values"].split()


def test_the_score_counts_failures_jolts_rest_motion_and_half_the_nominal_reduction() -> None:
    axis = rb.Axis("a", "g", "", "scale", "static_friction", (0.5, 1.0, 2.0, 3.0, 4.0), 1.0)
    base = {"axis": "a", "controller": "c", "kind": "classical", "failures": 0, "jolts": 0, "rest_motion": 0}
    points = [
        {**base, "value": 0.5, "acc_reduction": 0.35},  # passes: at least half of 0.6
        {**base, "value": 1.0, "acc_reduction": 0.6},
        {**base, "value": 2.0, "acc_reduction": 0.29},  # below half
        {**base, "value": 3.0, "acc_reduction": 0.6, "jolts": 1},
        {**base, "value": 4.0, "acc_reduction": 0.6, "rest_motion": 1},
    ]
    s = rb.score_axis(points, axis, "c")
    assert (s["passing"], s["values"], s["score"]) == (2, 5, 0.4)
    assert s["failing_values"] == "2 3 4"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--axes", "no_such_axis"], "unknown axis 'no_such_axis'"),
        (["--axes", "adc_bits=40"], "adc_bits=40 is outside the allowed range"),
        (["--axes", "static_friction=x"], "values must be numbers"),
        (["--agents", "no_such_agent"], "no agent(s) ['no_such_agent']"),
        (["--controllers", "nope"], "unknown controller(s)"),
    ],
)
def test_bad_input_is_one_error_line_and_writes_nothing(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert run_cli(rb.main, [*argv, "--out", str(out)], prog="robustness") == USAGE_ERROR
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not out.exists()


def test_the_extra_delay_axis_reaches_the_plant() -> None:
    axis = _axes("sensing_delay")[0]
    assert axis.apply(PlantParams(), 2).sensing_delay == 2


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--joint", "0", "--wide"], "--wide widens the joint draw"),
        (["--joint", "501"], "--joint 501 must be in [1, 500]"),
        (["--joint", "3", "--axes", "sensing_delay"], "takes no --axes"),
        (["--suite", "train"], "invalid choice"),
    ],
)
def test_bad_joint_input_is_one_error_line(argv: list[str], message: str, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    out = tmp_path / "out"
    assert run_cli(rb.main, [*argv, "--out", str(out)], prog="robustness") == USAGE_ERROR
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not out.exists()


def test_the_joint_table_counts_failures_and_the_steps_alone() -> None:
    base = {"controller": "c", "kind": "classical", "jolt": 0, "note": "", "diverged": 0, "friction_reduction": 0.5,
            "pos_scored": 0.01}  # fmt: skip
    rows = [
        {**base, "plant": "joint rig #1", "group": "step", "acc_reduction": 0.8},
        {**base, "plant": "joint rig #2", "group": "step", "acc_reduction": 0.4, "note": "terminated: cable slack"},
        {**base, "plant": "joint rig #1", "group": "random", "acc_reduction": 0.2},
        {**base, "plant": "joint rig #1", "group": "rest", "acc_reduction": 0.0, "jolt": 1},
        {**base, "plant": "joint rig #2", "group": "ramp", "acc_reduction": 0.0, "jolt": 1, "diverged": 1},
    ]
    (t,) = rb.joint_table(rows)
    assert (t["failures"], t["jolts"], t["rest_motion"], t["cases"]) == (2, 1, 1, 5)
    assert t["step_reduction"] == pytest.approx(0.6) and t["acc_reduction"] == pytest.approx((0.8 + 0.4 + 0.2) / 3)


def test_the_validation_and_test_sweeps_draw_different_rigs() -> None:
    val = suites.held_out_plants(2, rb.sweep_seed("validation"))
    test = suites.held_out_plants(2, rb.sweep_seed("test"))
    assert rb.sweep_seed("test") == rb.SEED and set(val).isdisjoint(test)
    with pytest.raises(ValueError, match="'validation' or 'test'"):
        rb.sweep_seed("quick")


def test_no_agents_with_a_folder_sweeps_only_that_folders_agents(tmp_path: Path) -> None:
    import shutil

    from agents.pretrained import PRETRAINED_DIR

    for ext in ("json", "pt"):
        shutil.copy(PRETRAINED_DIR / f"sac_recommended.{ext}", tmp_path / f"mine.{ext}")
    axes = rb.parse_axes(["sensing_delay=0,1"])
    for shipped, expected in ((False, {"mine"}), (True, {"mine", "sac_recommended"})):
        spec = rb.RobustnessSpec(axes, 1, True, None, tmp_path, ("PI + fuzzy (paper)",), shipped=shipped)
        agents = {e.name for e in spec.build()[1] if "agent" in e.kind}
        assert expected <= agents and (shipped or agents == {"mine"})
