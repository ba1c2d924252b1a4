"""Faults: power loss, sensor faults, motor saturation and overload do what they say, the counterweight keeps the
payload from falling, and the paper's controller either stays bounded or ends the episode with a reason (never
a NaN, never a command beyond full torque), as documented in docs/safety.md."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import gc_env  # noqa: F401  (registers the env ids)
from baselines import PaperController, PassiveController, PIController
from experiments.faults import CASES
from gc_env import PlantParams
from gc_env.protocol import evaluation as ev
from gc_env.sim import dynamics as dyn
from gc_env.sim import scenarios as sc

ENV_ID = "gc_env/GravityCompensation-v0"
QUIET = PlantParams(gauge_noise=0.0)
CONTROLLERS = [PassiveController, PIController, PaperController]


def open_loop(scenario: sc.Scenario, commands: np.ndarray, params: PlantParams = QUIET, seed: int = 0) -> ev.Trajectory:
    """The same command sequence whatever the sensors say: the plant's true trajectory cannot depend on a sensor
    fault."""
    env = gym.make(ENV_ID, params=params, scenario=scenario, max_episode_steps=len(commands))
    it = iter(commands)
    return ev.rollout(env, lambda obs: np.array([next(it)]), seed=seed)


def moving_commands(steps: int = 1150) -> np.ndarray:
    """A slow torque oscillation around the holding torque: the payload moves both ways within the stroke."""
    p = QUIET
    t = np.arange(steps) / p.sample_rate
    return (p.imbalance_torque + 0.012 * np.sin(2 * np.pi * 0.4 * t)) / p.max_torque


# --- sensor faults corrupt the readings, never the plant ---


@pytest.mark.parametrize("kind", sc.SENSOR_FAULT_KINDS)
def test_sensor_faults_leave_the_plant_alone(kind: str) -> None:
    commands = moving_commands()
    clean = open_loop(sc.rest(), commands)
    faulty = open_loop(sc.rest() + sc.sensor_fault(kind, at=1.0, magnitude=0.5, rate=0.2), commands)
    for key in dyn.INFO_KEYS:
        np.testing.assert_array_equal(faulty.info[key], clean.info[key], err_msg=key)
    before = clean.time < 1.0
    np.testing.assert_array_equal(faulty.observation[before], clean.observation[before])
    assert not np.array_equal(faulty.observation, clean.observation)


def test_stuck_gauge_holds_the_last_reading_of_this_episode() -> None:
    env = gym.make(ENV_ID, params=QUIET)
    env.reset(seed=0, options={"scenario": sc.step(1.03)})  # a first episode whose readings must not leak
    for _ in range(100):
        env.step(np.array([0.3], np.float32))
    it = iter(moving_commands())
    stuck = sc.rest() + sc.sensor_fault("gauge_stuck", 1.0)
    traj = ev.rollout(env, lambda obs: np.array([next(it)]), seed=0, options={"scenario": stuck})
    readings = traj.observation[1:, 0]  # readings[k]: sampled at the end of step k, at time[k]
    after = traj.time[:-1] >= 1.0
    last_good = readings[np.flatnonzero(~after)[-1]]
    assert np.all(readings[after] == last_good)
    assert np.ptp(traj.info["tension"][:-1][after]) > 0.05  # while the true tension moves


def test_gauge_dropout_reads_zero_volts_and_faults_from_t0_show_at_reset() -> None:
    p = QUIET
    zero_volts = dyn.gauge_reading(0.0, dyn.pack_params(p))
    assert zero_volts == pytest.approx(-p.gauge_offset / p.gauge_gain, abs=p.adc_lsb / p.gauge_gain)
    env = gym.make(ENV_ID, params=p, scenario=sc.rest() + sc.sensor_fault("gauge_dropout", at=0.0))
    obs, _ = env.reset(seed=0)
    assert obs[0] == np.float32(zero_volts)
    for _ in range(20):
        obs, *_ = env.step(np.array([p.imbalance_torque / p.max_torque], np.float32))
        assert obs[0] == np.float32(zero_volts)
    stuck = gym.make(ENV_ID, params=p, scenario=sc.rest() + sc.sensor_fault("gauge_stuck", at=0.0))
    obs, info = stuck.reset(seed=0)
    assert obs[0] == pytest.approx(info["tension"], abs=p.adc_lsb / p.gauge_gain)  # the reading at reset, not 0


def test_gauge_spikes_have_the_given_size_and_rate() -> None:
    commands = moving_commands()
    clean = open_loop(sc.rest(), commands)
    faulty = open_loop(sc.rest() + sc.sensor_fault("gauge_spikes", at=1.0, magnitude=0.5, rate=0.2), commands)
    after = clean.time >= 1.0
    diff = (faulty.observation[:, 0] - clean.observation[:, 0])[np.flatnonzero(after)[1:]]
    spikes = diff != 0
    np.testing.assert_allclose(np.abs(diff[spikes]), 0.5, atol=1e-6)  # float32 readings
    n = diff.size
    assert abs(spikes.mean() - 0.2) < 4 * math.sqrt(0.2 * 0.8 / n)  # binomial, 4 sigma
    assert 0.3 < np.mean(diff[spikes] > 0) < 0.7  # both signs


def test_gauge_drift_grows_at_the_given_rate() -> None:
    commands = moving_commands()
    clean = open_loop(sc.rest(), commands)
    faulty = open_loop(sc.rest() + sc.sensor_fault("gauge_drift", at=1.0, magnitude=0.2), commands)
    # observation k + 1 (what the policy sees before step k + 1) is sampled at the end of step k, at time[k]
    t = clean.time[:-1]
    diff = faulty.observation[1:, 0] - clean.observation[1:, 0]
    expected = np.where(t >= 1.0, 0.2 * (t - 1.0), 0.0)
    np.testing.assert_allclose(diff, expected, atol=2e-6)


def test_missed_encoder_counts_lose_increments_at_the_given_rate() -> None:
    commands = moving_commands()
    clean = open_loop(sc.rest(), commands)
    faulty = open_loop(sc.rest() + sc.sensor_fault("encoder_missed_counts", at=1.0, rate=0.2), commands)
    p = QUIET
    count = p.encoder_resolution * p.pulley_radius
    d_clean = np.round(np.diff(clean.observation[:, 2].astype(np.float64)) / count)
    d_fault = np.round(np.diff(faulty.observation[:, 2].astype(np.float64)) / count)
    after = clean.time[:-1] >= 1.0  # d[k]: the increment sampled at the end of step k, at time[k]
    moving = after & (d_clean != 0)
    lost = moving & (d_fault == 0)
    assert np.all((d_fault[moving] == d_clean[moving]) | (d_fault[moving] == 0))  # an increment is kept or lost whole
    assert abs(lost.sum() / moving.sum() - 0.2) < 4 * math.sqrt(0.2 * 0.8 / moving.sum())
    np.testing.assert_array_equal(faulty.observation[1:, 3][lost], 0.0)  # no count change: no velocity
    np.testing.assert_array_equal(d_fault[~after], d_clean[~after])


# --- power loss ---


def test_power_loss_zeroes_the_motor_whatever_is_commanded() -> None:
    commands = np.random.default_rng(0).uniform(-1.0, 1.0, 460)
    traj = open_loop(sc.rest() + sc.power_loss(at=1.0), commands * 0.05 + QUIET.imbalance_torque / QUIET.max_torque)
    start_of_step = traj.time - QUIET.sample_period
    assert np.all(traj.info["motor_torque"][start_of_step >= 1.0 - 1e-12] == 0.0)
    assert np.all(traj.info["motor_torque"][traj.time < 1.0] != 0.0)


#: the payload coasts up after a short push and loses power while moving
COAST = sc.step(0.5, start=0.1, duration=0.4, initial_position=-1.0) + sc.power_loss(at=1.0)


def acceleration_band(p: PlantParams) -> tuple[float, float]:
    """Range of the payload's acceleration with no motor and no external force: the mass imbalance moves it at
    ``(m2 - m1) g / M``, friction up to breakaway holds it back, m/s^2."""
    imbalance = (p.counterweight_mass - p.payload_mass) * p.gravity
    friction = p.static_friction / p.pulley_radius
    m = p.effective_mass
    return (imbalance - friction) / m, (imbalance + friction) / m


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_power_loss_rigid_cable_acceleration_stays_within_the_imbalance_band(controller: type) -> None:
    """Rigid cable: from the loss on, the payload's acceleration is exactly the counterweight's pull less friction
    (0.18 m/s^2 up on the default rig; the band is -0.04 .. 1.03 m/s^2), whatever the controller was doing: it
    does not fall."""
    p = PlantParams(cable_model="rigid", gauge_noise=0.0)
    env = gym.make(ENV_ID, params=p, scenario=COAST)
    traj = ev.rollout(env, controller(env), seed=0)
    after = traj.time - p.sample_period >= 1.0
    lo, hi = acceleration_band(p)
    acc = traj.info["payload_acc"][after]
    assert np.all((acc >= lo - 1e-9) & (acc <= hi + 1e-9)), (acc.min(), acc.max())
    assert np.all(np.abs(acc) < 0.11 * p.gravity)
    assert traj.termination_reason in ("end_stop", "truncated")
    if traj.termination_reason == "end_stop":
        assert traj.info["payload_pos"][-1] > 0  # the top stop: the counterweight pulls the payload up


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_power_loss_elastic_cable_payload_does_not_fall(controller: type) -> None:
    """Elastic cable: the cable rings as the motor torque vanishes, but the acceleration averaged over 0.1 s stays
    within the imbalance band and every sample stays far from free fall."""
    p = QUIET
    env = gym.make(ENV_ID, params=p, scenario=COAST)
    traj = ev.rollout(env, controller(env), seed=0)
    after = traj.time - p.sample_period >= 1.0
    lo, hi = acceleration_band(p)
    vel = traj.info["payload_vel"]
    k = 23  # 0.1 s
    mean_acc = (vel[k:] - vel[:-k]) / (k * p.sample_period)
    window_after = after[:-k]
    assert np.all((mean_acc[window_after] >= lo - 0.05) & (mean_acc[window_after] <= hi + 0.05))
    assert np.all(np.abs(traj.info["payload_acc"][after]) < 0.3 * p.gravity)
    assert np.all(traj.info["payload_vel"][after] > -0.01)  # going up (or held by friction), never falling


def test_power_loss_at_rest_friction_and_the_counterweight_hold_the_payload() -> None:
    """The imbalance torque (6.12e-3 N m) is below breakaway (6.65e-3 N m): without power the idle payload stays
    exactly where it is."""
    p = QUIET
    assert abs(p.imbalance_torque) < p.static_friction
    env = gym.make(ENV_ID, params=p, scenario=sc.rest() + sc.power_loss(at=0.5))
    traj = ev.rollout(env, PaperController(env), seed=0)
    assert traj.termination_reason == "truncated"
    assert np.max(np.abs(traj.info["payload_pos"])) < 1e-9


def test_power_loss_frictionless_acceleration_is_the_imbalance() -> None:
    p = PlantParams(cable_model="rigid", static_friction=0.0, coulomb_friction=0.0, pulley_damping=0.0, gauge_noise=0.0)
    env = gym.make(ENV_ID, params=p, scenario=sc.rest() + sc.power_loss(at=0.5))
    traj = ev.rollout(env, PIController(env), seed=0, max_steps=460)
    after = traj.time - p.sample_period >= 0.5
    imbalance = (p.counterweight_mass - p.payload_mass) * p.gravity / p.effective_mass
    np.testing.assert_allclose(traj.info["payload_acc"][after], imbalance, rtol=1e-9)


# --- motor saturation ---


@pytest.mark.parametrize("offset", [-0.05, 0.0, 0.05])
def test_motor_torque_saturates_at_full_torque_whatever_the_command_and_offset(offset: float) -> None:
    p = PlantParams(servo_offset=offset, motor_time_constant=0.0, gauge_noise=0.0)
    commands = np.random.default_rng(1).choice([-1e6, -1.0, -0.5, 0.5, 1.0, 1e6], 200)
    traj = open_loop(sc.rest(), commands, params=p)
    torque = traj.info["motor_torque"]
    assert np.all(np.abs(torque) <= p.max_torque)
    clipped = np.clip(np.clip(commands[:-1], -1.0, 1.0) * p.max_torque + offset, -p.max_torque, p.max_torque)
    np.testing.assert_allclose(torque[1 : len(clipped) + 1], clipped[: len(torque) - 1], rtol=1e-12)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_controllers_saturate_and_never_emit_nan_on_any_reading(controller: type) -> None:
    """Readings across the observation space and beyond (the env clips them; a controller may be fed raw ones),
    non-finite readings included: commands finite and within [-1, 1], one and a batch at a time."""
    env = gym.make(ENV_ID)
    low, high = env.observation_space.low.astype(np.float64), env.observation_space.high.astype(np.float64)
    rng = np.random.default_rng(2)
    policy = controller(env)
    for k in range(3000):
        obs = rng.uniform(low, high) * (10.0 if k % 7 == 0 else 1.0)
        if k % 11 == 0:
            obs[rng.integers(5)] = rng.choice([np.nan, np.inf, -np.inf])
        action, _ = policy.predict(obs.astype(np.float32), episode_start=np.array([k % 500 == 0]))
        assert action.shape == (1,) and np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
    batch = rng.uniform(low, high, size=(4, 5))
    batch[1, 0] = np.nan
    actions, _ = policy.predict(batch, episode_start=np.ones(4, dtype=bool))
    assert actions.shape == (4, 1) and np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)


# --- overload ---


def test_overload_adds_the_mass_to_the_reference_and_the_payload() -> None:
    p = QUIET
    traj = open_loop(sc.rest() + sc.overload(0.3, at=0.5, ramp_time=0.5), np.full(460, p.imbalance_torque / p.max_torque))
    ref = traj.info["tension_reference"]
    assert ref[0] == pytest.approx(p.payload_mass * p.gravity)
    assert ref[-1] == pytest.approx((p.payload_mass + 0.3) * p.gravity)
    assert np.all(np.diff(ref) >= -1e-12)  # a gradual load
    env = gym.make(ENV_ID, params=p, scenario=sc.rest() + sc.overload(0.3, at=0.0, ramp_time=0.0))
    _, info = env.reset(seed=0)
    assert info["tension"] == pytest.approx((p.payload_mass + 0.3) * p.gravity)  # settled with the load on
    assert env.unwrapped.episode_params.payload_mass == p.payload_mass


@pytest.mark.parametrize("controller", [PassiveController, PaperController])
def test_overload_beyond_the_motor_sinks_to_the_lower_end_stop(controller: type) -> None:
    """2 kg picked up: more than counterweight, motor and breakaway friction can hold (1.25 kg).  The payload
    sinks, slower than free fall (the counterweight and the motor still pull), to the lower end stop."""
    p = PlantParams()
    capacity = (p.max_torque / p.pulley_radius + (p.counterweight_mass - p.payload_mass) * p.gravity) / p.gravity
    capacity += p.static_friction / p.pulley_radius / p.gravity
    assert capacity == pytest.approx(1.25, abs=0.01)
    env = gym.make(ENV_ID, params=p, scenario=sc.rest() + sc.overload(2.0, at=1.0))
    traj = ev.rollout(env, controller(env), seed=0)
    assert traj.termination_reason == "end_stop"
    assert traj.info["payload_pos"][-1] < -p.half_stroke
    assert np.all(traj.info["payload_acc"] > -p.gravity)
    assert np.all(np.abs(traj.action) <= 1.0)


def test_overload_within_reach_is_held_by_the_paper_controller() -> None:
    env = gym.make(ENV_ID, scenario=sc.rest() + sc.overload(0.25, at=1.0))
    traj = ev.rollout(env, PaperController(env), seed=0)
    assert traj.termination_reason == "truncated"
    assert np.max(np.abs(traj.info["payload_pos"])) < 0.5


# --- the documented table: the paper's controller under every fault ---

#: how the paper's controller's episodes end under each case (docs/safety.md, 10 seeds), checked on 3 seeds
DOCUMENTED_ENDS = {
    "none": {"truncated"},
    "none, with pushes": {"truncated", "cable_slack"},
    "power_loss": {"truncated", "end_stop"},
    "power_loss at rest": {"truncated"},
    "gauge_stuck": {"end_stop"},
    "gauge_dropout": {"cable_slack", "end_stop"},
    "gauge_spikes": {"truncated"},
    "gauge_drift": {"end_stop"},
    "encoder_missed_counts": {"truncated"},
    "motor_saturation": {"truncated", "cable_slack"},
    "overload 0.25 kg": {"truncated"},
    "overload 0.5 kg": {"end_stop"},
    "overload 2 kg": {"end_stop"},
}


def test_every_fault_case_is_documented() -> None:
    assert {case.name for case in CASES} == set(DOCUMENTED_ENDS)


@pytest.mark.parametrize("case", CASES, ids=[case.name for case in CASES])
def test_paper_controller_under_each_fault_ends_as_documented_and_never_emits_nan(case) -> None:
    env = gym.make(ENV_ID, scenario=case.build(1.0))
    controller = PaperController(env)
    for seed in range(3):
        traj = ev.rollout(env, controller, seed=seed)
        assert np.all(np.isfinite(traj.action)) and np.all(np.abs(traj.action) <= 1.0)
        assert all(np.all(np.isfinite(v)) for v in traj.info.values())
        assert traj.termination_reason in DOCUMENTED_ENDS[case.name], (seed, traj.termination_reason)


def test_vector_env_rigs_see_the_same_faults_as_single_envs() -> None:
    """Rig i of a vector env seeded s reproduces a single env seeded s + i, faults and overload included."""
    scenario = sc.rest() + sc.overload(0.2, at=0.3) + sc.sensor_fault("gauge_spikes", 0.2, rate=0.3) + sc.sensor_fault(
        "encoder_missed_counts", 0.2, rate=0.3
    )
    commands = moving_commands(300)
    vec = gym.make_vec(ENV_ID, num_envs=3, scenario=scenario)
    obs_v, _ = vec.reset(seed=10)
    out_v = [obs_v]
    for u in commands:
        obs_v, *_ = vec.step(np.full((3, 1), u))
        out_v.append(obs_v)
    out_v = np.asarray(out_v)
    for i in range(3):
        env = gym.make(ENV_ID, scenario=scenario, max_episode_steps=1000)
        obs, _ = env.reset(seed=10 + i)
        out = [obs]
        for u in commands:
            obs, *_ = env.step(np.array([u]))
            out.append(obs)
        np.testing.assert_array_equal(np.asarray(out), out_v[:, i])
