"""Property tests (hypothesis): the plant's physics holds for any parameters, loads and command sequences, not just
for the examples of test_physics.

* Energy: frictionless and undamped, kinetic + gravitational + cable strain energy minus the work of the motor
  and the external forces is conserved within the symplectic integrator's bounded oscillation; with damping and
  friction it never rises (within that oscillation) and decays.
* Sticking: any constant load below breakaway leaves the pulley exactly still, any load above it moves it.
* Any command sequence on any valid plant: tensions never negative, state always finite.
* Determinism of the single, vector and residual envs; different seeds differ when noise or randomisation is on.
* A long run (10^6 plant steps) stays finite and the ideal-body reference does not drift.
"""

from __future__ import annotations

import math
import os

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import registry
from hypothesis import HealthCheck, assume, event, given, settings, target
from hypothesis import strategies as st

import baselines  # noqa: F401  (registers the residual env)
import gc_env
from gc_env import PlantParams
from gc_env._jit import HAVE_NUMBA, njit
from gc_env.sim import dynamics as dyn
from gc_env.sim import scenarios as sc
from gc_env.sim.plant import BLOCK, PlantBatch
from gc_env.sim.reward import RewardWeights

ENV_ID = "gc_env/GravityCompensation-v0"
RESIDUAL_ID = "gc_env/ResidualGravityCompensation-v0"
#: examples per property; raise it for a deeper search (``GC_ENV_HYPOTHESIS_EXAMPLES=500 pytest tests/test_properties.py``)
EXAMPLES = int(os.environ.get("GC_ENV_HYPOTHESIS_EXAMPLES", "25"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: the frictionless, undamped, noiseless rig with an instantaneous motor: energy must be conserved
CONSERVATIVE = {
    "static_friction": 0.0,
    "coulomb_friction": 0.0,
    "pulley_damping": 0.0,
    "cable_loss_time": 0.0,
    "gauge_noise": 0.0,
    "motor_time_constant": 0.0,
}


# --- helpers ---


def mechanical_energy(p: PlantParams, s: np.ndarray) -> np.ndarray:
    """Kinetic + gravitational + cable strain energy, J, of state rows ``s`` (..., STATE_SIZE).

    The strain energy of a segment is ``EA e^2 / (2 L)`` at its current length (the kernel's forces derive from it);
    a slack segment (``e <= 0``) stores none.  Gravity: ``m1 g z`` for the payload, ``-m2 g y`` for the counterweight
    (``y`` is measured downward)."""
    z, vz, th, w, y, vy = (s[..., i] for i in (dyn.S_Z, dyn.S_VZ, dyn.S_TH, dyn.S_W, dyn.S_Y, dyn.S_VY))
    m1, m2, g = p.payload_mass, p.counterweight_mass, p.gravity
    kinetic = 0.5 * m1 * vz**2 + 0.5 * p.pulley_inertia * w**2 + 0.5 * m2 * vy**2
    energy = kinetic + m1 * g * z - m2 * g * y
    if p.cable_model == "elastic":
        r, ea = p.pulley_radius, p.cable_axial_stiffness
        e1 = np.maximum(r * th - z, 0.0)
        e2 = np.maximum(y - r * th, 0.0)
        energy = energy + ea * e1**2 / (2 * (p.payload_cable_length - z)) + ea * e2**2 / (2 * (p.counterweight_cable_length + y))
    return energy


def kinetic_energy(p: PlantParams, s: np.ndarray) -> np.ndarray:
    vz, w, vy = s[..., dyn.S_VZ], s[..., dyn.S_W], s[..., dyn.S_VY]
    return 0.5 * (p.payload_mass * vz**2 + p.pulley_inertia * w**2 + p.counterweight_mass * vy**2)


def batch(p: PlantParams, scenario: sc.Scenario, *, num: int = 1, seed: int = 0, z0: float | None = None) -> PlantBatch:
    """A PlantBatch (the envs' engine, without their per-step Python) reset with ``scenario``."""
    plant = PlantBatch(num, p, target_gravity=0.0, reward_weights=RewardWeights(), randomization=None, initial_position=z0)
    for b in range(num):
        plant.reset_plant(b, np.random.default_rng(seed + b), scenario)
    return plant


def run_recording(plant: PlantBatch, command: float, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step plant 0 with a constant command; returns states (steps + 1, STATE_SIZE), the work done on the system by
    the motor and the external + support forces up to each state, J, and the termination codes."""
    action = np.full(plant.num, command)
    states = np.empty((steps + 1, dyn.STATE_SIZE))
    codes = np.zeros(steps, dtype=np.int64)
    states[0] = plant.state[0]
    for k in range(steps):
        plant.step(action)
        states[k + 1] = plant.state[0]
        codes[k] = plant.code[0]
    # torque and forces are constant within a control period (motor lag off), so each step's work is exact
    s = states[1:]
    work = s[:, dyn.S_GAMMA] * np.diff(states[:, dyn.S_TH]) + (s[:, dyn.S_F] + s[:, dyn.S_SUPPORT]) * np.diff(states[:, dyn.S_Z])
    return states, np.concatenate([[0.0], np.cumsum(work)]), codes


def perturb(plant: PlantBatch, p: PlantParams, stretch: float, velocity: float, spread: tuple[float, float, float]) -> None:
    """Kick plant 0 out of equilibrium: extra pulley angle (``stretch`` m of cable), a common velocity and
    per-body velocity differences (m/s) that excite the cable modes."""
    s = plant.state[0]
    if p.cable_model == "rigid":  # one body: a common velocity only
        v = velocity + spread[0]
        s[dyn.S_VZ] += v
        s[dyn.S_VY] += v
        s[dyn.S_W] += v / p.pulley_radius
        return
    s[dyn.S_TH] += stretch / p.pulley_radius
    s[dyn.S_VZ] += velocity + spread[0]
    s[dyn.S_W] += (velocity + spread[1]) / p.pulley_radius
    s[dyn.S_VY] += velocity + spread[2]


def settle_exactly(plant: PlantBatch, p: PlantParams) -> float:
    """Put elastic plant 0 in exact equilibrium and return the command that holds it there.

    ``dynamics.initial_state`` balances the bodies but holds the motor at the nominal imbalance torque, while the
    pulley feels ``EA e / L`` of each segment (second order in the strain apart from the bodies' force); friction
    absorbs the difference, a frictionless rig would slowly run away on it.  Here the motor torque balances the
    pulley exactly: ``R (EA e1 / L1 - EA e2 / L2)``.
    """
    s = plant.state[0]
    r, ea = p.pulley_radius, p.cable_axial_stiffness
    belt = r * s[dyn.S_TH]
    y = s[dyn.S_Y]
    for _ in range(50):  # fixed point: e2 = L2 (1 - sqrt(1 - 2 T2 / EA)) with L2 = L2_0 + y
        y = belt + (p.counterweight_cable_length + y) * (1.0 - math.sqrt(1.0 - 2.0 * p.counterweight_mass * p.gravity / ea))
    s[dyn.S_Y] = y
    t1 = ea * (belt - s[dyn.S_Z]) / (p.payload_cable_length - s[dyn.S_Z])
    t2 = ea * (y - belt) / (p.counterweight_cable_length + y)
    torque = r * (t1 - t2)
    s[dyn.S_PENDING] = torque / p.max_torque
    s[dyn.S_TAU] = s[dyn.S_GAMMA] = torque
    return torque / p.max_torque


def stable_params(**fields: object) -> PlantParams:
    """PlantParams with at least the default 8 substeps, more if the cable needs them to integrate stably."""
    need = PlantParams(**{**fields, "substeps": 1000}).min_substeps
    return PlantParams(**{**fields, "substeps": max(8, need)})


def hold(p: PlantParams) -> float:
    """The command that holds the masses at rest."""
    return p.imbalance_torque / p.max_torque


def energy_tolerance(p: PlantParams) -> float:
    """Allowed energy error as a fraction of the run's peak kinetic energy: ``w h + 0.2 %``.

    Symplectic Euler conserves a modified energy exactly, so the true energy oscillates (never drifts) with a
    relative amplitude of order ``w h`` for a mode of angular frequency ``w`` (``h`` the substep).  ``w`` here is
    the fastest cable mode the stroke allows (``PlantParams.fastest_mode_frequency``: 62.6 Hz, ``w h = 0.21`` on
    the default rig).  A targeted search over the sampled rigs found errors up to 0.46 ``w h``; the rigid cable
    stays below 0.02 %.
    """
    h = p.sample_period / p.substeps
    return (2 * math.pi * p.fastest_mode_frequency) * h + 0.002


# --- energy ---

rigs = st.fixed_dictionaries(
    {
        "payload_mass": st.floats(0.1, 2.0),
        "counterweight_mass": st.floats(0.1, 2.0),  # rigs the motor cannot hold are discarded below
        "cable_axial_stiffness": st.floats(3e3, 1e5),
        "pulley_radius": st.floats(0.005, 0.03),
        "payload_cable_length": st.floats(2.0, 6.0),
    }
)


@SETTINGS
@given(
    rig=rigs,
    cable=st.sampled_from(["elastic", "rigid"]),
    stretch=st.floats(-3e-4, 3e-4),
    velocity=st.floats(-0.05, 0.05),
    spread=st.tuples(st.floats(-0.02, 0.02), st.floats(-0.02, 0.02), st.floats(-0.02, 0.02)),
    torque=st.floats(-0.01, 0.01),
)
def test_energy_is_conserved_without_friction_and_damping(
    rig: dict, cable: str, stretch: float, velocity: float, spread: tuple, torque: float
) -> None:
    """E(t) - W(t) = E(0) within the integrator's oscillation: no energy appears or vanishes, for any plant,
    initial motion and (constant) motor torque on top of the one that holds the masses."""
    p = stable_params(cable_model=cable, **rig, **CONSERVATIVE)
    plant = batch(p, sc.rest())
    perturb(plant, p, stretch, velocity, spread)
    command = hold(p) + torque / p.max_torque
    assume(abs(command) < 1.0)
    states, work, codes = run_recording(plant, command, 1150)
    end = int(np.argmax(codes != 0)) if codes.any() else len(codes)  # up to an end stop or a slack cable
    assume(end > 100)
    balance = mechanical_energy(p, states[: end + 1]) - work[: end + 1]
    scale = float(np.max(kinetic_energy(p, states[: end + 1])))
    assume(scale > 1e-9)
    drift = np.abs(balance - balance[0])
    target(float(np.max(drift) / scale / energy_tolerance(p)), label="energy error / tolerance")
    assert np.max(drift) <= energy_tolerance(p) * scale + 1e-12, (np.max(drift) / scale, energy_tolerance(p))


def test_energy_does_not_drift_over_a_long_free_vibration() -> None:
    """2 x 10^5 steps (14.5 min) of free cable vibration: the energy error stays the bounded oscillation of the
    first seconds (a drifting integrator would grow it).  The vibration is small because the cable's geometric
    stiffness (strain energy EA e^2 / 2L depends on the length) slowly pushes a vibrating rig along its stroke."""
    p = PlantParams(**CONSERVATIVE)
    plant = batch(p, sc.rest())
    command = settle_exactly(plant, p)
    spread = (0.0015, -0.003, 0.0015)
    masses = (p.payload_mass, p.pulley_inertia / p.pulley_radius**2, p.counterweight_mass)
    drift_velocity = -sum(m * v for m, v in zip(masses, spread, strict=True)) / p.effective_mass
    perturb(plant, p, 4e-5, drift_velocity, spread)  # no net momentum: the rig vibrates in place
    states, work, codes = run_recording(plant, command, 200_000)
    assert not codes.any()
    balance = mechanical_energy(p, states) - work
    drift = np.abs(balance - balance[0])
    scale = float(np.max(kinetic_energy(p, states)))
    first, last = np.max(drift[:20_000]), np.max(drift[-20_000:])
    assert np.max(drift) <= energy_tolerance(p) * scale
    assert last <= 1.5 * first + 1e-12 * scale


@SETTINGS
@given(
    rig=rigs,
    cable=st.sampled_from(["elastic", "rigid"]),
    loss=st.floats(1e-4, 2e-3),
    damping=st.floats(1e-6, 1e-4),
    friction=st.floats(0.0, 5e-3),
    stretch=st.floats(-3e-4, 3e-4),
    velocity=st.floats(-0.05, 0.05),
    spread=st.tuples(st.floats(-0.02, 0.02), st.floats(-0.02, 0.02), st.floats(-0.02, 0.02)),
)
def test_damping_and_friction_never_add_energy(
    rig: dict, cable: str, loss: float, damping: float, friction: float, stretch: float, velocity: float, spread: tuple
) -> None:
    """With damping and friction and the motor only holding the masses, E - W never rises above any earlier value
    by more than the integrator's oscillation, and ends lower than it started."""
    p = stable_params(
        cable_model=cable, cable_loss_time=loss, pulley_damping=damping, static_friction=friction,
        coulomb_friction=0.5 * friction, gauge_noise=0.0, motor_time_constant=0.0, **rig,
    )  # fmt: skip
    plant = batch(p, sc.rest())
    perturb(plant, p, stretch, velocity, spread)
    states, work, codes = run_recording(plant, hold(p), 1150)
    end = int(np.argmax(codes != 0)) if codes.any() else len(codes)
    assume(end > 100)
    balance = mechanical_energy(p, states[: end + 1]) - work[: end + 1]
    scale = float(np.max(kinetic_energy(p, states[: end + 1])))
    assume(scale > 1e-9)
    rise = balance - np.minimum.accumulate(balance)
    target(float(np.max(rise) / scale / energy_tolerance(p)), label="energy rise / tolerance")
    assert np.max(rise) <= energy_tolerance(p) * scale + 1e-12
    assert balance[end] < balance[0]


# --- sticking ---


@SETTINGS
@given(
    fraction=st.floats(0.0, 0.98),
    sign=st.sampled_from([-1.0, 1.0]),
    cable=st.sampled_from(["elastic", "rigid"]),
    breakaway=st.floats(2e-3, 2e-2),
    via=st.sampled_from(["force", "torque"]),
)
def test_no_creep_under_any_load_below_breakaway(fraction: float, sign: float, cable: str, breakaway: float, via: str) -> None:
    """A constant net torque below breakaway on the pulley (from a force on the payload, or from the motor) leaves
    it exactly still for 10^4 steps (43 s): true sticking, no creep."""
    p = PlantParams(cable_model=cable, static_friction=breakaway, coulomb_friction=0.5 * breakaway, gauge_noise=0.0)
    load = sign * fraction * breakaway  # net torque on the pulley, N m
    if via == "force":  # held from t = 0, so the elastic cable starts in its loaded equilibrium
        plant, command = batch(p, sc.step(load / p.pulley_radius, start=0.0, initial_position=0.0)), hold(p)
    else:  # the motor's torque changes after the one-sample delay; a stuck pulley does not ring the cable
        plant, command = batch(p, sc.rest()), (p.imbalance_torque + load) / p.max_torque
    theta0, z0 = plant.state[0, dyn.S_TH], plant.state[0, dyn.S_Z]
    states, _, codes = run_recording(plant, command, 10_000)
    assert not codes.any()
    assert np.all(states[:, dyn.S_TH] == theta0)
    assert np.all(states[:, dyn.S_W] == 0.0)
    assert np.max(np.abs(states[:, dyn.S_Z] - z0)) < 1e-12


@SETTINGS
@given(
    factor=st.floats(1.05, 3.0),
    sign=st.sampled_from([-1.0, 1.0]),
    cable=st.sampled_from(["elastic", "rigid"]),
    breakaway=st.floats(2e-3, 2e-2),
)
def test_any_load_above_breakaway_moves(factor: float, sign: float, cable: str, breakaway: float) -> None:
    p = PlantParams(cable_model=cable, static_friction=breakaway, coulomb_friction=0.5 * breakaway, gauge_noise=0.0)
    force = sign * factor * breakaway / p.pulley_radius
    plant = batch(p, sc.step(force, start=0.0, initial_position=0.0))
    states, _, _ = run_recording(plant, hold(p), 230)
    assert np.sign(states[-1, dyn.S_Z]) == sign
    assert abs(states[-1, dyn.S_Z]) > 1e-3


# --- any valid plant, any command sequence ---


@st.composite
def valid_params(draw: st.DrawFn) -> PlantParams:
    """Plants drawn across the documented ranges of PlantParams (log-uniform where they span decades), with the
    substeps raised to what the plant needs; combinations the validation rejects are discarded."""

    def log(lo: float, hi: float) -> float:
        return float(10 ** draw(st.floats(math.log10(lo), math.log10(hi))))

    m1 = log(0.01, 50.0)
    m2 = min(m1 * log(0.3, 3.0), 50.0)
    length = log(0.5, 50.0)
    static = log(1e-5, 0.5) if draw(st.booleans()) else 0.0
    fields = {
        "payload_mass": m1,
        "counterweight_mass": m2,
        "pulley_inertia": log(1e-7, 1e-2),
        "pulley_radius": log(2e-3, 0.5),
        "gravity": draw(st.floats(1.0, 30.0)),
        "static_friction": static,
        "coulomb_friction": static * draw(st.floats(0.0, 1.0)),
        "stribeck_velocity": log(1e-3, 10.0),
        "cable_model": draw(st.sampled_from(["elastic", "rigid"])),
        "cable_axial_stiffness": log(1e2, 1e7),
        "payload_cable_length": length,
        "counterweight_cable_length": log(0.5, 50.0),
        "cable_loss_time": log(1e-5, 1e-2) if draw(st.booleans()) else 0.0,
        "torque_constant": log(1e-3, 1.0),
        "max_current": log(0.1, 20.0),
        "motor_time_constant": log(1e-4, 1e-2),
        "servo_offset": draw(st.floats(-0.01, 0.01)),
        "gauge_noise": draw(st.floats(0.0, 0.05)),
        "encoder_counts": draw(st.integers(100, 100_000)),
        "sample_rate": log(50.0, 2000.0),
        "half_stroke": 0.0,  # placed below
    }
    fields["half_stroke"] = draw(st.floats(0.05, 0.9)) * min(length, fields["counterweight_cable_length"])
    fields["pulley_damping"] = log(1e-7, 1.0)
    try:
        p = PlantParams(**fields)
    except ValueError:
        p = None
    if p is None:  # the substeps and the pulley damping can be made to fit; anything else is a rejected plant
        try:
            need = PlantParams(**{**fields, "substeps": 1000, "pulley_damping": 0.0}).min_substeps
        except ValueError:
            need = 10_000
        assume(need <= 300)  # beyond that the example is valid but too slow for the test suite
        fields["substeps"] = max(need, draw(st.integers(1, 16)))
        h = 1.0 / fields["sample_rate"] / fields["substeps"]
        rigid = fields["cable_model"] == "rigid"
        inertia = fields["pulley_inertia"] + (fields["pulley_radius"] ** 2 * (m1 + m2) if rigid else 0.0)
        fields["pulley_damping"] = min(fields["pulley_damping"], inertia / h)
        p = PlantParams(**fields)
    return p


@settings(
    max_examples=int(1.6 * EXAMPLES), deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much]
)
@given(
    p=valid_params(),
    commands=st.lists(st.one_of(st.floats(-5.0, 5.0), st.floats(-0.2, 0.2)), min_size=1, max_size=60),
    hold_steps=st.integers(1, 20),
    scenario=st.sampled_from(["rest", "random", "step_1.03", "power_loss"]),
    seed=st.integers(0, 2**16),
)
def test_any_commands_on_any_valid_plant_keep_tension_non_negative_and_state_finite(
    p: PlantParams, commands: list[float], hold_steps: int, scenario: str, seed: int
) -> None:
    """Each command (out-of-range ones clipped) held for ``hold_steps`` steps, the pattern repeated for 600 steps
    (2.6 s at the default rate) or to the episode's end:
    the cables never push, the state stays finite, and no episode ends as ``non_finite``."""
    env = gc_env.GravityCompensationEnv(params=p, scenario=scenario)
    obs, _ = env.reset(seed=seed)
    sequence = np.resize(np.repeat(np.asarray(commands), hold_steps), 600)  # the pattern repeated to 600 steps
    for u in sequence:
        obs, reward, terminated, _, info = env.step(np.array([u]))
        state = env.unwrapped.plant.state[0]
        assert np.all(np.isfinite(state)), state
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        assert info["counterweight_tension"] >= 0.0 or (terminated and p.cable_model == "rigid")
        assert info["tension"] >= 0.0 or (terminated and p.cable_model == "rigid")
        assert abs(info["motor_torque"]) <= p.max_torque * (1 + 1e-12)
        if terminated:
            assert info["termination_reason"] in ("cable_slack", "end_stop")
            break
    steps = env.plant.state[0, dyn.S_TIME] * p.sample_rate
    event(f"{info.get('termination_reason', 'running')} after {10 ** int(math.log10(max(steps, 1)))}+ steps")


# --- determinism ---


def _rollout(env: gym.Env, seed: int, steps: int = 300) -> tuple[np.ndarray, np.ndarray]:
    """Observations and rewards of ``steps`` steps of a seeded random command sequence (the same for every env)."""
    commands = np.random.default_rng(1234).uniform(-0.3, 0.3, size=steps)
    obs, _ = env.reset(seed=seed)
    out, rewards = [obs], []
    for u in commands:
        obs, r, term, trunc, _ = env.step(np.array([u], dtype=np.float32))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.asarray(out), np.asarray(rewards)


@pytest.mark.parametrize("randomize", [False, True])
def test_single_env_same_seed_same_trajectory(randomize: bool) -> None:
    a = _rollout(gym.make(ENV_ID, randomize=randomize), seed=7)
    b = _rollout(gym.make(ENV_ID, randomize=randomize), seed=7)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


@pytest.mark.parametrize("kwargs", [{}, {"randomize": True}, {"params": PlantParams(gauge_noise=0.0), "randomize": True}])
def test_single_env_different_seeds_differ(kwargs: dict) -> None:
    """Noise alone (nominal plant) or randomisation alone (noise off) makes two seeds differ."""
    a = _rollout(gym.make(ENV_ID, scenario="rest", **kwargs), seed=1)
    b = _rollout(gym.make(ENV_ID, scenario="rest", **kwargs), seed=2)
    n = min(len(a[0]), len(b[0]))
    assert not np.array_equal(a[0][:n], b[0][:n])


def test_noiseless_nominal_rest_is_seed_independent() -> None:
    """The converse: with no noise and no randomisation nothing depends on the seed."""
    p = PlantParams(gauge_noise=0.0)
    a = _rollout(gym.make(ENV_ID, params=p, scenario="rest"), seed=1)
    b = _rollout(gym.make(ENV_ID, params=p, scenario="rest"), seed=2)
    np.testing.assert_array_equal(a[0], b[0])


def test_vector_env_same_seed_same_trajectory_and_seeds_differ() -> None:
    def run(seed: int) -> np.ndarray:
        env = gym.make_vec(ENV_ID, num_envs=3, randomize=True)
        obs, _ = env.reset(seed=seed)
        commands = np.random.default_rng(99).uniform(-0.3, 0.3, size=(200, 3, 1))
        out = [obs]
        for u in commands:
            obs, *_ = env.step(u)
            out.append(obs)
        return np.asarray(out)

    a, b, c = run(5), run(5), run(6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a[:, 0], a[:, 1])  # the rigs of one vector env differ too


@pytest.mark.skipif(RESIDUAL_ID not in registry, reason=f"{RESIDUAL_ID} is not registered")
def test_residual_env_same_seed_same_trajectory_and_seeds_differ() -> None:
    a = _rollout(gym.make(RESIDUAL_ID, randomize=True), seed=3)
    b = _rollout(gym.make(RESIDUAL_ID, randomize=True), seed=3)
    c = _rollout(gym.make(RESIDUAL_ID, randomize=True), seed=4)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    n = min(len(a[0]), len(c[0]))
    assert not np.array_equal(a[0][:n], c[0][:n])


# --- long runs ---


@njit()
def _track_block(
    state: np.ndarray, params: np.ndarray, weights: np.ndarray, force: np.ndarray, support: np.ndarray,
    gain: np.ndarray, noise: np.ndarray, cursor: np.ndarray, obs: np.ndarray, reward: np.ndarray, code: np.ndarray,
    hold_command: float, kp: float, kd: float, steps: int, peaks: np.ndarray, worst_code: np.ndarray,
) -> None:
    """``steps`` kernel steps of every plant under a PD command tracking the ideal body on the true state (compiled,
    so a million steps take a second); records peak |z|, peak |z_ideal| and the worst termination code."""
    n = state.shape[0]
    action = np.empty(n)
    for _ in range(steps):
        for b in range(n):
            u = hold_command + kp * (state[b, dyn.S_ZI] - state[b, dyn.S_Z]) + kd * (state[b, dyn.S_VI] - state[b, dyn.S_VZ])
            action[b] = min(max(u, -1.0), 1.0)
        dyn.step_batch(state, params, weights, action, force, support, gain, noise, cursor, obs, reward, code)
        for b in range(n):
            peaks[b, 0] = max(peaks[b, 0], abs(state[b, dyn.S_Z]))
            peaks[b, 1] = max(peaks[b, 1], abs(state[b, dyn.S_ZI]))
            worst_code[b] = max(worst_code[b], code[b])


@pytest.mark.skipif(not HAVE_NUMBA, reason="a million interpreted kernel steps take too long")
def test_a_million_steps_stay_finite_and_the_ideal_body_does_not_drift() -> None:
    """4 rigs x 250 000 steps (18 min of random robot motion each, then 10 s of rest) under a PD command tracking
    the ideal body: every state finite, the payload inside the stroke, and the ideal body, which integrates the
    balanced force profiles, back at rest inside the motion's bounds (no accumulated velocity or position drift).

    The kernel is driven block by block exactly as ``PlantBatch.step`` does (its scenario signals are refilled
    every ``BLOCK`` steps), with the command computed in compiled code."""
    p = PlantParams()
    steps, num = 250_000, 4
    motion = sc.RandomMotion(duration=steps * p.sample_period - 10.0)
    plant = batch(p, motion, num=num, seed=11)
    kp, kd = 20.0 * p.pulley_radius / p.max_torque, 4.0 * p.pulley_radius / p.max_torque  # 20 N/m, 4 N s/m
    peaks = np.zeros((num, 2))
    worst = np.zeros(num, dtype=np.int64)
    done = 0
    while done < steps:
        n = min(BLOCK - int(plant.cursor.max()), steps - done)
        _track_block(
            plant.state, plant.params, plant.weights, plant.force, plant.support, plant.gain, plant.noise,
            plant.cursor, plant.obs, plant.reward, plant.code, hold(p), kp, kd, n, peaks, worst,
        )  # fmt: skip
        done += n
        for b in np.flatnonzero(plant.cursor >= BLOCK):
            plant._refill(int(b))
    s = plant.state
    assert np.all(np.isfinite(s))
    assert np.all(s[:, dyn.S_TIME] == pytest.approx(steps * p.sample_period, rel=1e-9))
    assert np.all(worst != 2) and np.all(worst != 3)  # no end stop, nothing non-finite (a push may slacken a cable)
    assert np.all(peaks[:, 0] < p.half_stroke)
    assert np.all(peaks[:, 1] <= motion.max_displacement + 1e-6)
    assert np.all(np.abs(s[:, dyn.S_VI]) < 1e-9)  # after 10 s of rest: no residual velocity from ~10^3 segments
    assert np.all(s[:, dyn.S_AI] == 0.0)
