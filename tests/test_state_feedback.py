"""baselines.StateFeedbackController: the cable damping controller's command at zero state gains, the design's
margin and its linear-model step (the position deviation regulated, not left to drift), the residual base, batches."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gc_env  # noqa: F401
from baselines import CableDampingController, StateFeedbackController, StateGains, default_state_design
from baselines.design import stroke_positions
from baselines.state_feedback import state_closed_loop_poles, state_step_response
from gc_env import PlantParams
from gc_env.protocol.evaluation import rollout
from gc_env.sim import scenarios as sc

P = PlantParams()


def _env(scenario: sc.Scenario | None = None, steps: int = 300) -> gym.Env:
    return gym.make("gc_env/GravityCompensation-v0", scenario=scenario or sc.step(1.03), max_episode_steps=steps)


def test_zero_gains_are_the_cable_damping_controller() -> None:
    env = _env()
    zero = StateFeedbackController(env, StateGains(0.0, 0.0), reference_feedforward=False)
    a = rollout(env, zero, seed=0).action
    b = rollout(env, CableDampingController(env), seed=0).action
    np.testing.assert_array_equal(a, b)


def test_the_design_keeps_its_margin_and_bound() -> None:
    d = default_state_design(P)
    for g in (d.gains, d.unforced_gains):
        for z in stroke_positions(P):
            assert np.max(np.abs(state_closed_loop_poles(P, d.pi_gains, d.damping, g.scaled(d.gain_margin), z))) < 1.0
    assert d.critical_factor >= d.gain_margin and d.unforced_critical_factor >= d.gain_margin
    assert d.acc_rms <= d.acc_bound <= d.paper_acc_rms
    assert d.peak_position < 0.5 * d.paper_peak_position
    assert 5.83 / d.unforced_gains.omega <= 2.0


def test_the_linear_model_regulates_the_position_deviation() -> None:
    """The paper's loop leaves a velocity deviation after a force step, so its position deviation grows; with the
    state gains both decay (the error dynamics of natural frequency sqrt(kp))."""
    d = default_state_design(P)
    paper = state_step_response(P, d.pi_gains, d.damping.with_gain(0.0), StateGains(0.0, 0.0), 0.0, 8.0)
    state = state_step_response(P, d.pi_gains, d.damping, d.gains, 0.0, 8.0)
    assert abs(paper[-1, 1]) > 0.05 and abs(paper[-1, 2]) > abs(paper[230, 2])
    peak = np.max(np.abs(state[:, 2]))
    assert peak < 0.5 * np.max(np.abs(paper[:230, 2])) and abs(state[-1, 2]) < 0.2 * peak and abs(state[-1, 1]) < 1e-3
    # the acceleration deviation still goes to zero (type I)
    assert abs(state[-1, 0]) < 1e-3


def test_on_the_rig_the_step_position_error_is_smaller() -> None:
    env = _env(steps=276)
    paper = rollout(env, CableDampingController(env), seed=0)
    state = rollout(env, StateFeedbackController(env), seed=0)
    assert np.max(np.abs(state.pos_error)) < 0.5 * np.max(np.abs(paper.pos_error))


def test_a_resting_payload_stays_still() -> None:
    env = _env(sc.rest(0.0), steps=690)
    traj = rollout(env, StateFeedbackController(env), seed=2)
    assert np.max(np.abs(traj["payload_vel"])) < 1e-3


def test_the_residual_base() -> None:
    res = gym.make("gc_env/ResidualGravityCompensation-v0", base="pi_fuzzy_state", scenario=sc.step(1.03),
                   max_episode_steps=100)  # fmt: skip
    res.reset(seed=4)
    vel = []
    for _ in range(100):
        *_, info = res.step(np.zeros(1, dtype=np.float32))
        vel.append(info["payload_vel"])
    env = _env(steps=100)  # the base keeps the nominal design the shipped agents were trained on
    traj = rollout(env, StateFeedbackController(env, design="nominal"), seed=4)
    np.testing.assert_array_equal(np.asarray(vel), traj["payload_vel"])


def test_a_batch_is_its_rows() -> None:
    vec = gym.make_vec("gc_env/GravityCompensation-v0", num_envs=2, scenario=sc.step(1.03))
    ctrl = StateFeedbackController(vec)
    obs, _ = vec.reset(seed=10)
    actions = []
    for _ in range(60):
        a, _ = ctrl.predict(obs)
        actions.append(a[1, 0])
        obs, *_ = vec.step(a)
    env = _env(steps=60)
    single = rollout(env, StateFeedbackController(env), seed=11).action[:, 0]
    np.testing.assert_array_equal(np.asarray(actions, dtype=np.float32), single.astype(np.float32))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"gains": (1.0, 2.0)}, "gains"), ({"unforced_gains": 3}, "unforced_gains"), ({"position_dead_band": 2.0}, "dead_band")],
)
def test_argument_errors(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        StateFeedbackController(P, **kwargs)
    with pytest.raises(ValueError, match="kv"):
        StateGains(-1.0, 0.0)


def test_the_robust_design_keeps_its_margin_on_the_nominal_rig_and_gives_up_gain() -> None:
    from baselines.state_feedback import robust_default_state_design

    d, n = robust_default_state_design(P), default_state_design(P)
    for g in (d.gains, d.unforced_gains):
        for z in stroke_positions(P):
            assert np.max(np.abs(state_closed_loop_poles(P, d.pi_gains, d.damping, g.scaled(d.gain_margin), z))) < 1.0
    assert d.damping.kd < n.damping.kd and d.gains.omega <= n.gains.omega
    assert d.acc_rms <= d.acc_bound and d.peak_position < 0.7 * d.paper_peak_position


def test_the_reference_feedforward_takes_rises_only() -> None:
    """A rise of the tension reference goes into the offset buffer as R dT at once; a fall is left to the PI (the
    buffer moves as without the feedforward)."""
    env = _env()
    obs, _ = env.reset(seed=0)
    on = StateFeedbackController(env)
    off = StateFeedbackController(env, reference_feedforward=False)
    start = np.ones(1, dtype=bool)
    gaps = []
    for k in range(30):
        o = obs.copy()
        o[1] += 0.5 if 10 <= k < 20 else 0.0  # the reference rises by 0.5 N at k = 10 and falls back at k = 20
        on.predict(o, episode_start=start)
        off.predict(o, episode_start=start)
        start = np.zeros(1, dtype=bool)
        gaps.append(float(on.adapter.buffer[0] - off.adapter.buffer[0]))
    assert gaps[9] == 0.0
    assert gaps[10] == pytest.approx(P.pulley_radius * 0.5, rel=1e-12)
    assert gaps[25] == pytest.approx(gaps[10], rel=1e-12)  # the fall took nothing back
