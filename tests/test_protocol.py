"""The evaluation protocol: sustained-motion friction, jolts as failures, counts beside every mean, disjoint suites."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import baselines
import gc_env  # noqa: F401
from gc_env.protocol import evaluation as ev
from gc_env.protocol import stats, suites

FS = 230.0


def _synthetic(force: np.ndarray, vel: np.ndarray, reason: str | None = None) -> ev.Trajectory:
    n = len(force)
    info = {k: np.zeros(n) for k in ("payload_vel", "external_force", "payload_pos")}
    info["payload_vel"], info["external_force"] = np.asarray(vel, float), np.asarray(force, float)
    return ev.Trajectory(np.arange(1, n + 1) / FS, np.zeros((n, 5)), np.zeros((n, 1)), np.zeros(n), info, reason)


def _ramp(n: int = 400, start: int = 100, rate: float = 0.25) -> np.ndarray:
    k = np.arange(n)
    return np.where(k >= start, rate * (k - start) / FS, 0.0)


def test_a_brief_jolt_after_the_force_starts_is_not_breaking_free() -> None:
    force, vel = _ramp(), np.zeros(400)
    vel[150:155] = 0.02  # 5 samples (22 ms) forward, then stuck again
    vel[250:] = 0.01  # sustained from sample 250 on
    test = ev.friction_test(_synthetic(force, vel))
    assert test.measured and not test.jolt
    assert test.force == pytest.approx(force[250])
    # the old first-sample rule would have taken the brief jolt
    assert force[150] < test.force


def test_sustained_motion_needs_the_documented_duration() -> None:
    need = math.ceil(ev.SUSTAIN_TIME * FS)
    assert need == 12  # 50 ms at 230 Hz
    force = _ramp()
    short, long = np.zeros(400), np.zeros(400)
    short[200 : 200 + need - 1] = 0.01
    long[200 : 200 + need] = 0.01
    assert ev.friction_test(_synthetic(force, short)).status == "never broke free"
    assert ev.friction_test(_synthetic(force, long)).force == pytest.approx(force[200])


@pytest.mark.parametrize(
    ("where", "speed"),
    [(slice(20, 25), 0.03), (slice(150, 153), -0.005)],  # before any force; against the force
)
def test_motion_before_the_force_or_against_it_is_a_jolt(where: slice, speed: float) -> None:
    force, vel = _ramp(), np.zeros(400)
    vel[where] = speed
    vel[250:] = 0.01
    test = ev.friction_test(_synthetic(force, vel))
    assert test.jolt and test.status == "jolt" and math.isnan(test.force)
    assert test.jolt_speed == pytest.approx(abs(speed))
    assert math.isnan(ev.apparent_static_friction(_synthetic(force, vel)))


def test_negative_ramps_break_free_downward() -> None:
    force, vel = -_ramp(), np.zeros(400)
    vel[260:] = -0.01
    assert ev.friction_test(_synthetic(force, vel)).force == pytest.approx(abs(force[260]))


class _Jolter:
    """The paper's controller plus a torque pulse in the first 20 samples (the ramp starts at 0.5 s, sample 115)."""

    def __init__(self, env: gym.Env) -> None:
        self.inner = baselines.PaperController(env)
        self.k = 0

    def reset(self) -> None:
        self.inner.reset()
        self.k = 0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        action, state = self.inner.predict(obs, state, episode_start, deterministic)
        self.k += 1
        return (action + (0.4 if self.k <= 20 else 0.0)).astype(np.float32), state


def _case(group: str = "ramp") -> suites.Case:
    """The validation suite's first nominal case of ``group`` (its ramps are the suites' 0.25 N/s; the quick suite's
    run four times faster, which the thresholds below are not for)."""
    return next(c for c in suites.build_suite("validation", rigs=1) if c.group == group and c.plant == "nominal")


def _row(case: suites.Case, name: str, policy_cls: type) -> dict:
    env = gym.make("gc_env/GravityCompensation-v0", true_params=case.true_params, scenario=case.scenario,
                   max_episode_steps=case.steps)  # fmt: skip
    traj = ev.rollout(env, policy_cls(env), seed=case.seed)
    return {"case": case.name, "group": case.group, "plant": case.plant, "controller": name, "kind": "",
            **suites.case_metrics(case, traj)}  # fmt: skip


def test_a_controller_that_jolts_a_resting_payload_scores_no_friction_reduction() -> None:
    case = _case("ramp")
    rows = [_row(case, "passive", baselines.PassiveController), _row(case, "paper", baselines.PaperController),
            _row(case, "jolter", _Jolter)]  # fmt: skip
    suites.score_rows(rows)
    _, paper, jolter = rows
    assert jolter["jolt"] == 1 and jolter["jolt_speed"] > ev.MOVE_THRESHOLD and jolter["note"] == "jolt"
    assert paper["jolt"] == 0 and paper["friction_reduction"] > 0.9
    # counted, not dropped: the full static friction of the rig, no reduction
    assert jolter["friction_scored"] == pytest.approx(case.breakaway_force)
    assert jolter["friction_reduction"] == pytest.approx(0.0)
    paired = suites.paired_differences(rows, "paper")
    assert paired["jolter"]["friction"].n == 1
    assert paired["jolter"]["friction"].mean == pytest.approx(case.breakaway_force - paper["friction_scored"])


def test_the_rest_case_flags_a_controller_that_moves_the_payload() -> None:
    case = _case("rest")
    still, moved = _row(case, "paper", baselines.PaperController), _row(case, "jolter", _Jolter)
    assert still["jolt"] == 0 and still["max_speed"] <= ev.MOVE_THRESHOLD and still["note"] == ""
    assert moved["jolt"] == 1 and moved["max_speed"] > ev.MOVE_THRESHOLD and moved["drift"] > 0
    assert "moved the resting payload" in moved["note"]


def test_a_terminated_acceleration_case_is_no_better_than_passive() -> None:
    rows = [
        {"case": "c", "plant": "p", "group": "step", "controller": "passive", "rms_acc_error": 2.0, "terminated": 0},
        {"case": "c", "plant": "p", "group": "step", "controller": "crash", "rms_acc_error": 0.5, "terminated": 1},
        {"case": "c", "plant": "p", "group": "step", "controller": "nan", "rms_acc_error": math.nan, "terminated": 1},
        {"case": "c", "plant": "p", "group": "step", "controller": "ok", "rms_acc_error": 0.5, "terminated": 0},
    ]
    suites.score_rows(rows)
    assert [r["acc_reduction"] for r in rows] == [0.0, 0.0, 0.0, 0.75]


def test_aggregates_say_how_many_cases_and_refuse_gaps() -> None:
    st = stats.mean_ci([1.0, 2.0, 3.0])
    assert (st.mean, st.n, st.has_interval) == (2.0, 3, False)  # below five cases: no interval
    assert st.format() == "2.000 (n=3)"
    st = stats.mean_ci([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    assert st.n == 6 and st.lo < st.mean < st.hi and st.format().endswith("(n=6)")
    with pytest.raises(ValueError, match="NaN"):
        stats.mean_ci([1.0, math.nan])
    assert stats.mean_ci([]).format() == "n/a (n=0)"


def test_iqm_is_the_mean_of_the_middle_half() -> None:
    assert stats.iqm([0, 1, 2, 3, 4, 5, 6, 100]) == pytest.approx(np.mean([2, 3, 4, 5]))


def test_validation_and_test_suites_are_disjoint_and_reproducible() -> None:
    val, test = suites.build_suite("validation"), suites.build_suite("test")
    assert [(c.name, c.group, c.plant) for c in val] == [(c.name, c.group, c.plant) for c in test]  # one design
    assert {c.seed for c in val}.isdisjoint(c.seed for c in test)
    held = lambda cases: {c.true_params for c in cases if c.plant != "nominal" and c.group not in ("offset", "low_friction")}  # noqa: E731
    assert held(val).isdisjoint(held(test)) and len(held(val)) == suites.RIGS
    low = lambda cases: {c.true_params for c in cases if c.group == "low_friction"}  # noqa: E731
    assert low(val).isdisjoint(low(test)) and len(low(val)) == 8
    assert len({c.plant for c in val}) == suites.RIGS + 1 + 8
    assert suites.build_suite("validation") == val and suites.build_suite("test") == test
    assert {c.group for c in val} >= {"step", "ramp", "rest", "random", "lunar", "truss"}
    with pytest.raises(ValueError, match="suite"):
        suites.build_suite("train")


def test_compare_refuses_silent_mistakes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("torch")
    from experiments import compare
    from gc_env.cli import USAGE_ERROR, run_cli

    empty = tmp_path / "empty"
    empty.mkdir()
    for argv, message in (
        (["--agents-dir", str(tmp_path / "missing")], "no such folder"),
        (["--agents-dir", str(empty)], "holds no agent"),
        (["--no-agents", "--agents", "sac_residual"], "cannot be combined"),
        (["--no-shipped"], "needs --agents-dir"),
        (["--agents", "no_such_agent", "--out", str(tmp_path / "o")], "no agent(s) ['no_such_agent']"),
    ):
        assert run_cli(compare.main, argv, prog="compare") == USAGE_ERROR
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()  # nothing written before the arguments are known to be good


def test_quick_writes_to_its_own_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("torch")
    from experiments import compare

    monkeypatch.chdir(tmp_path)
    assert compare.main(["--quick", "--no-agents", "--no-plots", "--no-progress", "--jobs", "1"]) == 0
    assert (tmp_path / "results/compare/quick/summary.md").exists()
    assert not (tmp_path / "results/compare/test").exists()
    text = (tmp_path / "results/compare/quick/summary.md").read_text()
    assert "quick** smoke suite" in text and "| jolts |" in text


def test_compare_runs_on_a_rig_of_ones_own(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("torch")
    from experiments import compare
    from gc_env import PlantParams
    from gc_env.cli import USAGE_ERROR, run_cli

    rig = PlantParams(static_friction=9e-3, payload_mass=0.3)
    path = tmp_path / "rig.json"
    path.write_text(rig.to_json())
    cases = suites.build_suite("quick", nominal=rig)
    assert all(c.model == rig for c in cases) and cases[0].true_params == rig  # the nominal rig is the user's
    out = tmp_path / "out"
    argv = ["--quick", "--no-agents", "--no-plots", "--no-progress", "--jobs", "1", "--params", str(path), "--out", str(out)]
    assert compare.main(argv) == 0
    assert "built around" in (out / "summary.md").read_text()
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert run_cli(compare.main, ["--quick", "--params", str(bad), "--out", str(tmp_path / "o2")], prog="compare") == USAGE_ERROR
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--params" in err, err
    assert not (tmp_path / "o2").exists()


def _jolt_rows(spec: dict[str, dict[str, int]]) -> list[dict]:
    """Rows of ramps/rests: controller -> rig -> jolt cases (of 3 per rig)."""
    rows = []
    for controller, rigs in spec.items():
        for rig, n in rigs.items():
            for k in range(3):
                rows.append({"controller": controller, "plant": rig, "case": f"rest {k}", "group": "rest", "jolt": int(k < n)})
    return rows


def test_the_corrected_rule_counts_only_the_jolts_the_paper_does_not_make() -> None:
    from gc_env.protocol.suites import Stat, added_jolts, better_than

    rows = _jolt_rows({"paper": {"a": 0, "b": 2, "c": 0}, "x": {"a": 0, "b": 2, "c": 0}, "y": {"a": 0, "b": 3, "c": 0},
                       "z": {"a": 1, "b": 0, "c": 0}, "w": {"a": 0, "b": 1, "c": 0}})  # fmt: skip
    assert added_jolts(rows, "x", "paper") == 0  # the paper's own jolts on rig b, matched
    assert added_jolts(rows, "w", "paper") == 0  # fewer than the paper's on b
    assert added_jolts(rows, "y", "paper") == 1  # one more than the paper's on b
    assert added_jolts(rows, "z", "paper") == 1  # a jolt on a rig the paper holds still
    win = Stat(-0.1, -0.2, -0.05, 30, 10)
    paired = {"acc": win, "friction": win, "position": win}
    assert better_than(paired, added_jolts(rows, "x", "paper"))
    assert not better_than(paired, added_jolts(rows, "z", "paper"))
    assert not better_than(paired, added_jolts(rows, "y", "paper"))
    assert sum(r["jolt"] for r in rows if r["controller"] == "x") == 2  # the absolute count is unchanged


def test_the_low_friction_group_comes_last_and_leaves_every_other_case_as_it_was() -> None:
    from gc_env.protocol.offsets import LOW_FRICTION, low_friction_cases

    full, without = suites.build_suite("validation"), suites.build_suite("validation", low_friction=False)
    assert full[: len(without)] == without
    extra = full[len(without) :]
    assert [c.group for c in extra] == ["low_friction"] * 8
    for c in extra:  # 0.3-0.7x the friction, the unknown offset inside it
        nominal = suites.PlantParams()
        friction = c.true_params.static_friction
        assert LOW_FRICTION[0] * nominal.static_friction <= friction <= LOW_FRICTION[1] * nominal.static_friction
        offset = (
            c.true_params.pulley_radius
            * c.true_params.gravity
            * (
                (c.true_params.counterweight_mass - c.true_params.payload_mass)
                - (nominal.counterweight_mass - nominal.payload_mass)
            )
            + c.true_params.servo_offset
        )
        assert abs(offset) < c.true_params.static_friction
    assert extra == low_friction_cases(suites.SUITE_SEEDS["validation"] + suites.LOW_FRICTION_SEED)
    assert {c.seed for c in extra}.isdisjoint(c.seed for c in without)
