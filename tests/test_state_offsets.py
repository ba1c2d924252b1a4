"""gc_env.protocol.offsets: the trim's imbalance, the case group, the metrics on trajectories with known answers, the weight
change scenario against its definition, and the paper's open problem against the state-feedback controller."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import gc_env  # noqa: F401
from baselines import PaperController, PassiveController, StateFeedbackController
from gc_env import PlantParams
from gc_env.protocol import offsets, suites
from gc_env.protocol.evaluation import Trajectory, rollout
from gc_env.sim import scenarios as sc

P = PlantParams()


@pytest.mark.parametrize("k", [-1.5, 0.0, 0.75])
def test_a_trim_is_k_breakaway_forces(k: float) -> None:
    p = suites.held_out_plants(1, 200_000)[0]
    t = offsets.trimmed(p, k)
    assumed = (P.counterweight_mass - P.payload_mass) * P.gravity
    got = (t.counterweight_mass - t.payload_mass) * t.gravity
    assert p.servo_offset != 0.0
    assert (got - assumed) * p.pulley_radius + p.servo_offset == pytest.approx(k * p.static_friction, abs=1e-12)
    assert t.payload_mass == p.payload_mass and t.static_friction == p.static_friction


def test_the_case_group() -> None:
    plants = [P, *suites.held_out_plants(2, 200_000)]
    cases = offsets.offset_cases(plants, first_seed=300_000)
    per_plant = 2 * len(offsets.TRIMS) + len(offsets.WEIGHT_CHANGES)
    assert len(cases) == per_plant * len(plants)
    assert {c.group for c in cases} == {"offset"}
    assert [c.seed for c in cases] == list(range(300_001, 300_001 + len(cases)))
    assert {c.plant for c in cases} == {"nominal", "held-out #1", "held-out #2"}
    assert all(c.window is not None and c.window[0] + c.window[1] == pytest.approx(6.0) for c in cases)
    with pytest.raises(ValueError, match="nominal_plants"):
        offsets.offset_cases([], 0)


def _traj(vel: np.ndarray) -> Trajectory:
    n = len(vel)
    pos = np.cumsum(vel) / 230
    info = {"payload_vel": vel, "payload_pos": pos}
    return Trajectory(np.arange(1, n + 1) / 230, np.zeros((n, 5)), np.zeros((n, 1)), np.zeros(n), info)


def test_settle_time_and_drift_on_known_trajectories() -> None:
    v = np.zeros(1380)
    v[230:460] = 0.01  # moves 1-2 s at 1 cm/s
    v[700:800] = 5e-4  # then creeps below the threshold
    t = _traj(v)
    assert offsets.settle_time(t, after=1.0) == pytest.approx(460 / 230 + 1 / 230 - 1.0)
    assert offsets.rest_drift(t, after=1.0) == pytest.approx(100 * 5e-4 / 230)
    assert offsets.settle_time(t, after=2.5) == 0.0
    v[-1] = 0.01
    assert offsets.settle_time(_traj(v), after=1.0) == math.inf
    assert math.isnan(offsets.rest_drift(_traj(v), after=1.0))


def test_a_weight_change_moves_the_reference_not_the_ideal_body() -> None:
    env = gym.make("gc_env/GravityCompensation-v0", scenario=sc.rest(0.0) + sc.weight_change(1.0, 0.5),
                   max_episode_steps=230)  # fmt: skip
    traj = rollout(env, PassiveController(env), seed=0)
    ref = traj["tension_reference"]
    assert ref[-1] - ref[0] == pytest.approx(1.0, abs=1e-9)
    assert np.all(traj["ideal_pos"] == traj["ideal_pos"][0]) and np.all(traj["ideal_acc"] == 0.0)
    assert traj["support_force"][-1] == pytest.approx(-1.0)
    assert sc.as_scenario(sc.scenario_config(sc.weight_change(-1.0, 2.0))) == sc.WeightChange(-1.0, 2.0)


def test_the_papers_open_problem_and_the_state_feedback() -> None:
    """A sudden 1 N weight change at rest: the paper's controller never brings the payload to rest again; the
    state-feedback controller does, within the target."""
    case = next(c for c in offsets.offset_cases([P], 0) if c.name == "weight +1 N")
    rows = {}
    for cls in (PaperController, StateFeedbackController):
        env = gym.make("gc_env/GravityCompensation-v0", true_params=case.true_params, scenario=case.scenario,
                       max_episode_steps=case.steps)  # fmt: skip
        rows[cls] = offsets.offset_metrics(case, rollout(env, cls(env), seed=case.seed))
    assert rows[PaperController]["met"] == 0
    assert rows[StateFeedbackController]["met"] == 1
    assert rows[StateFeedbackController]["settle_time"] <= offsets.SETTLE_TARGET


def test_the_state_command_plays_its_cases_through_the_comparisons_runner() -> None:
    """experiments.state's estimator and offsets parts get their trajectories from agents.scoring.case_rows: the
    same, bit for bit, as each case alone on its single env."""
    from experiments import state
    from gc_env.protocol.cases import base_env

    cases = [c for c in suites.build_suite("quick") if c.group in ("step", "offset")][:3]
    for case, traj in zip(cases, state._trajectories(cases, PaperController), strict=True):
        env = base_env(case)
        alone = rollout(env, PaperController(env), seed=case.seed)
        assert len(traj) == len(alone) and traj.termination_reason == alone.termination_reason
        np.testing.assert_array_equal(traj.action, alone.action)
        np.testing.assert_array_equal(traj.acc_error, alone.acc_error)
