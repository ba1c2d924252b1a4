"""The plant against analytic results: the paper's transfer functions, static equilibrium, sticking, cable modes."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gc_env  # noqa: F401  (registers the env ids)
from gc_env import PlantParams
from gc_env.sim import dynamics as dyn
from gc_env.sim import linear
from gc_env.sim import scenarios as sc
from gc_env.sim.friction import pulley_velocity_update, tustin_friction

FRICTIONLESS = {"static_friction": 0.0, "coulomb_friction": 0.0}
QUIET = {"gauge_noise": 0.0, "motor_time_constant": 0.0}


def make(params: PlantParams, scenario: sc.Scenario, steps: int = 5000) -> gym.Env:
    return gym.make("gc_env/GravityCompensation-v0", params=params, scenario=scenario, max_episode_steps=steps)


def hold(params: PlantParams) -> float:
    return params.imbalance_torque / params.max_torque


def run(env: gym.Env, actions: np.ndarray | float, steps: int, seed: int = 0) -> dict[str, np.ndarray]:
    env.reset(seed=seed)
    acts = np.broadcast_to(np.asarray(actions, dtype=float), (steps,))
    out: dict[str, list] = {k: [] for k in (*dyn.INFO_KEYS, "theta")}
    for k in range(steps):
        _, _, term, _trunc, info = env.step(np.array([acts[k]]))
        for key in dyn.INFO_KEYS:
            out[key].append(info[key])
        out["theta"].append(env.unwrapped.plant.state[0, dyn.S_TH])
        assert not term, info
    return {k: np.asarray(v) for k, v in out.items()}


# --- the paper's transfer functions ---


def test_rigid_transfer_functions_match_the_paper() -> None:
    g, d = linear.rigid_transfer_functions(PlantParams())
    assert g.num[0] == pytest.approx(21.0, rel=2e-3)
    assert g.den[1] == pytest.approx(0.055, rel=1e-2)
    assert g.num[1] == 0.0
    assert d.num[0] == pytest.approx(-0.8, rel=1e-3)
    assert d.num[1] / d.num[0] == pytest.approx(0.0688, rel=1e-2)  # zero at s = -0.0688
    assert d.den[1] == pytest.approx(0.055, rel=1e-2)


@pytest.mark.parametrize("cable_model", ["rigid"])
def test_rigid_torque_step_gives_g_of_s(cable_model: str) -> None:
    """A torque step dG on the frictionless rigid plant: T1 jumps by G's onset gain and decays at 0.055 1/s."""
    p = PlantParams(cable_model=cable_model, **FRICTIONLESS, **QUIET)
    g, _ = linear.rigid_transfer_functions(p)
    dgamma = 1e-3
    steps = 1000
    tr = run(make(p, sc.rest(initial_position=-1.4), steps + 10), hold(p) + dgamma / p.max_torque, steps)
    t = np.arange(1, steps + 1) / p.sample_rate - p.sample_period  # the step reaches the motor one sample late
    response = (tr["tension"] - p.payload_mass * p.gravity) / dgamma
    expected = g.num[0] * np.exp(-g.den[1] * t)
    np.testing.assert_allclose(response[1:], expected[1:], rtol=2e-3)
    rate = -np.polyfit(t[10:], np.log(response[10:]), 1)[0]
    assert rate == pytest.approx(0.055, rel=1e-2)


def test_rigid_force_step_gives_d_of_s() -> None:
    """A force step F: T1 drops by 0.8 F at once and tends to -F (D(0) = -1) with the 0.055 1/s pole."""
    p = PlantParams(cable_model="rigid", **FRICTIONLESS, **QUIET)
    _, d = linear.rigid_transfer_functions(p)
    force = 0.05
    steps = 1000
    env = make(p, sc.step(force, start=0.0, initial_position=-1.0), steps + 10)
    tr = run(env, hold(p), steps)
    t = np.arange(1, steps + 1) / p.sample_rate
    response = (tr["tension"] - p.payload_mass * p.gravity) / force
    # step response of D(s) = k (s + c)/(s + p): k [c/p + (1 - c/p) e^{-p t}]
    k, c, pole = d.num[0], d.num[1] / d.num[0], d.den[1]
    expected = k * (c / pole + (1 - c / pole) * np.exp(-pole * t))
    np.testing.assert_allclose(response, expected, rtol=1e-4)  # Euler substeps: O(h p) = 1e-5
    assert response[0] == pytest.approx(-0.8, rel=2e-3)


# --- statics and sticking ---


@pytest.mark.parametrize("cable_model", ["elastic", "rigid"])
def test_static_equilibrium_holds(cable_model: str) -> None:
    p = PlantParams(cable_model=cable_model, **QUIET)
    tr = run(make(p, sc.rest()), hold(p), 1150)
    assert np.max(np.abs(tr["payload_pos"])) < 1e-9
    np.testing.assert_allclose(tr["tension"], p.payload_mass * p.gravity, rtol=1e-9)
    assert np.all(tr["pulley_velocity"] == 0.0)


@pytest.mark.parametrize("cable_model", ["elastic", "rigid"])
@pytest.mark.parametrize("fraction", [0.3, 0.7, 0.95])
def test_no_creep_below_breakaway(cable_model: str, fraction: float) -> None:
    """A constant torque below breakaway: the pulley never turns, not by one bit, over 20 s."""
    p = PlantParams(cable_model=cable_model, **QUIET)
    extra = fraction * p.static_friction
    steps = 20 * 230
    env = make(p, sc.rest(), steps + 10)
    tr = run(env, hold(p) + extra / p.max_torque, steps)
    theta = tr["theta"][len(tr["theta"]) // 2 :]  # after the elastic transient of switching the torque on
    assert np.all(theta == theta[0])
    assert np.all(tr["pulley_velocity"][len(theta) :] == 0.0)


@pytest.mark.parametrize("cable_model", ["elastic", "rigid"])
def test_torque_above_breakaway_moves(cable_model: str) -> None:
    p = PlantParams(cable_model=cable_model, **QUIET)
    tr = run(make(p, sc.rest()), hold(p) + 1.2 * p.static_friction / p.max_torque, 460)
    assert tr["payload_pos"][-1] > 1e-3


@pytest.mark.parametrize(("amplitude", "moves"), [(0.286, False), (-0.286, False), (1.03, True), (-1.03, True)])
def test_the_papers_step_observation(amplitude: float, moves: bool) -> None:
    """Uncontrolled, 0.286 N does not break static friction; 1.03 N does (section VII)."""
    p = PlantParams()
    env = make(p, sc.step(amplitude, start=0.1, initial_position=0.0))
    tr = run(env, hold(p), 345)
    travel = np.max(np.abs(tr["payload_pos"]))
    if moves:
        assert travel > 0.05
        assert np.sign(tr["payload_pos"][-1]) == np.sign(amplitude)
    else:
        assert travel < 1e-3


def test_tustin_friction_values() -> None:
    ts, tc, ws = 2.0, 1.0, 0.1
    assert tustin_friction(0.0, ts, tc, ws) == 0.0
    assert tustin_friction(1e-9, ts, tc, ws) == pytest.approx(ts)
    assert tustin_friction(-1e-9, ts, tc, ws) == pytest.approx(-ts)
    assert tustin_friction(ws, ts, tc, ws) == pytest.approx(tc + (ts - tc) * np.exp(-1))
    assert tustin_friction(100.0, ts, tc, ws) == pytest.approx(tc)


def test_velocity_update_sticks_and_breaks_away() -> None:
    j, d, ts, tc, ws, h = 1e-4, 0.0, 2e-3, 1e-3, 0.1, 1e-3
    assert pulley_velocity_update(0.0, 0.999 * ts, j, d, ts, tc, ws, h) == (0.0, pytest.approx(0.999 * ts))
    w, f = pulley_velocity_update(0.0, 1.5 * ts, j, d, ts, tc, ws, h)
    assert w == pytest.approx(h / j * 0.5 * ts) and f == ts
    # a slowly turning pulley whose friction can stop it within the step comes to rest exactly
    assert pulley_velocity_update(1e-4, 0.0, j, d, ts, tc, ws, h)[0] == 0.0
    # a fast one only slows down
    w, _ = pulley_velocity_update(10.0, 0.0, j, d, ts, tc, ws, h)
    assert 0.0 < w < 10.0


# --- the cable ---


def test_cable_modes_at_mid_stroke_near_18_and_28_hz() -> None:
    a, *_ = linear.elastic_state_space(PlantParams(), z=0.0)
    m = linear.modes(a)
    assert m.frequency == pytest.approx([18.0, 28.0], rel=0.02)
    assert np.all((m.damping > 0.01) & (m.damping < 0.08))


def test_cable_modes_come_together_then_apart() -> None:
    p = PlantParams()
    zs = np.linspace(-p.half_stroke, p.half_stroke, 31)
    gap = np.array([np.diff(linear.modes(linear.elastic_state_space(p, z)[0]).frequency)[0] for z in zs])
    k = int(np.argmin(gap))
    assert 0 < k < len(zs) - 1  # the closest approach lies inside the stroke
    assert gap[0] > 1.5 * gap[k] and gap[-1] > 1.02 * gap[k]


def test_simulated_free_vibration_shows_the_linearised_modes() -> None:
    """A torque pulse on the frictionless elastic plant rings at the linearised modal frequencies."""
    p = PlantParams(**FRICTIONLESS, **QUIET)
    steps = 2048
    actions = np.full(steps, hold(p))
    actions[:2] += 0.2
    tr = run(make(p, sc.rest(), steps + 10), actions, steps)
    x = tr["tension"][20:] - np.mean(tr["tension"][20:])
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x)), n=8 * len(x)))
    freq = np.fft.rfftfreq(8 * len(x), p.sample_period)
    band = (freq > 10) & (freq < 40)
    f_band, s_band = freq[band], spectrum[band]
    peaks = [i for i in range(1, len(s_band) - 1) if s_band[i] > s_band[i - 1] and s_band[i] > s_band[i + 1]]
    top = sorted(sorted(peaks, key=lambda i: -s_band[i])[:2])
    expected = linear.modes(linear.elastic_state_space(p, z=0.0)[0]).frequency
    assert f_band[top] == pytest.approx(expected, rel=0.02)


def test_tension_never_negative_under_random_commands() -> None:
    env = gym.make("gc_env/GravityCompensation-v0")
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(2000):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, size=1))
        assert info["tension"] >= 0.0 and info["counterweight_tension"] >= 0.0
        if term or trunc:
            env.reset()
