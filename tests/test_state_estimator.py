"""baselines.StateDeviationEstimator: the integrals of a known tension deviation exactly, the env's true deviation on
steps, ramps and random motion, the tare, the reference's jumps, the rest detector, batches and argument errors."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import gc_env  # noqa: F401
from baselines import PaperController, StateDeviationEstimator
from gc_env import PlantParams
from gc_env.protocol.evaluation import rollout
from gc_env.sim import scenarios as sc

P = PlantParams()
DT = P.sample_period
M = P.payload_mass


W = M * P.gravity  # the nominal payload's weight, N: the reference of a rig without a truss share


def _obs(tension: np.ndarray, reference: float | np.ndarray = W, encoder: np.ndarray | None = None) -> np.ndarray:
    n = len(tension)
    out = np.zeros((n, 5))
    out[:, 0] = tension
    out[:, 1] = reference
    if encoder is not None:
        out[:, 2] = encoder
        out[1:, 3] = np.diff(encoder) * P.sample_rate
    return out


def test_a_constant_deviation_integrates_exactly() -> None:
    """dT = c from the start: da = c/m, dv = c t/m, dp = c t^2/(2m) (the trapezoid is exact on polynomials of
    degree 1; the first sample is the episode's start)."""
    c, n = 0.1, 200
    est = StateDeviationEstimator(P, velocity_leak=math.inf, position_leak=math.inf)
    obs = _obs(np.full(n, W + c))
    est.update(obs[0])  # the episode's start: the integrals begin here, with the deviation already c
    out = np.array([est.update(o) for o in obs[1:]])
    t = np.arange(1, n) * DT
    np.testing.assert_allclose(out[:, 0], c / M, rtol=1e-12)
    np.testing.assert_allclose(out[:, 1], c * t / M, rtol=1e-9)
    np.testing.assert_allclose(out[:, 2], c * t**2 / (2 * M), rtol=1e-9)


def test_leakage_bounds_a_constant_bias() -> None:
    """With leaks tau_v, tau_p a constant bias b settles at dv = b tau_v/m (the discrete geometric sum)."""
    b, tau = 0.05, 0.5
    est = StateDeviationEstimator(P, velocity_leak=tau, position_leak=tau)
    obs = _obs(np.full(4000, W + b))
    for o in obs:
        dev = est.update(o)
    lam = math.exp(-DT / tau)
    np.testing.assert_allclose(dev[1], DT * b / M / (1 - lam), rtol=1e-6)
    np.testing.assert_allclose(dev[2], DT * dev[1] / (1 - lam), rtol=1e-6)


def test_a_reference_jump_counts_from_the_sample_after() -> None:
    """The reference steps by dR between two samples: dv drops by dR dt / m at once (the rectangle of its new value)."""
    est = StateDeviationEstimator(P, velocity_leak=math.inf, position_leak=math.inf, rest_threshold=0.0)
    ref = np.r_[np.full(10, W), np.full(10, W + 1.0)]
    out = np.array([est.update(o) for o in _obs(np.full(20, W), ref)])
    np.testing.assert_allclose(out[9:, 1] - out[9, 1], -np.arange(11) * DT * 1.0 / M, atol=1e-12)


def test_the_tare_removes_an_offset() -> None:
    est = StateDeviationEstimator(P, tare_time=0.1)
    rng = np.random.default_rng(0)
    tension = W + 0.02 + 1e-4 * rng.standard_normal(100)
    out = np.array([est.update(o) for o in _obs(tension)])
    n = est.tare_samples
    assert np.all(out[:n] == 0.0)
    assert abs(est.bias[0] - 0.02) < 1e-4
    assert np.max(np.abs(out[n:, 0])) < 1e-3


def test_a_resting_unforced_payload_forgets_its_velocity_deviation() -> None:
    """Encoder still and |dT| inside the threshold: dv leaks with rest_leak; a larger dT (a force) does not."""
    est = StateDeviationEstimator(P, velocity_leak=math.inf, rest_leak=0.05)
    est.update(_obs(np.full(1, W))[0])
    est.state[0, 1] = 0.01
    for o in _obs(np.full(46, W)):
        dev = est.update(o)
    assert abs(dev[1]) < 0.01 * math.exp(-0.2 / 0.05) * 1.01
    assert est.resting_unforced[0]
    dev = est.update(_obs(np.full(1, W + 0.1))[0])
    assert not est.resting_unforced[0]


@pytest.mark.parametrize(
    ("scenario", "steps"),
    [(sc.step(1.03), 300), (sc.step(-0.286), 300), (sc.ramp(0.25, start=0.5), 900), (sc.RandomMotion(), 1150)],
)
def test_against_the_envs_truth(scenario: sc.Scenario, steps: int) -> None:
    """Fed the paper controller's observations, the estimate follows info's true deviation (payload - ideal)."""
    env = gym.make("gc_env/GravityCompensation-v0", scenario=scenario, max_episode_steps=steps)
    traj = rollout(env, PaperController(env), seed=3)
    est = StateDeviationEstimator(env)
    est.update(traj.observation[0])
    out = np.array([est.update(o) for o in traj.observation[1:]])  # observation[k + 1]: the end of step k
    truth = np.column_stack([traj.acc_error, traj.vel_error, traj.pos_error])[: len(out)]
    err = out - truth
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert rms[0] < 0.02  # m/s^2: the reading's noise and A/D steps over m1
    assert rms[1] < 3e-3  # m/s
    assert rms[2] < 5e-3 and np.max(np.abs(err[:, 2])) < 1e-2  # m
    # the sign convention of info: payload minus ideal
    big = np.abs(truth[:, 1]) > 0.02
    if big.any():
        assert np.all(np.sign(out[big, 1]) == np.sign(truth[big, 1]))


def test_the_external_force_estimate() -> None:
    env = gym.make("gc_env/GravityCompensation-v0", scenario=sc.step(1.03), max_episode_steps=300)
    traj = rollout(env, PaperController(env), seed=1)
    est = StateDeviationEstimator(env)
    est.update(traj.observation[0])
    force = []
    for o in traj.observation[1:]:
        est.update(o)
        force.append(est.external_force[0])
    late = traj.time[: len(force)] > 0.3
    assert abs(np.mean(np.asarray(force)[late]) - 1.03) < 0.05


def test_a_batch_is_its_rows() -> None:
    rng = np.random.default_rng(1)
    obs = np.stack([_obs(W + 0.05 * rng.standard_normal(50), W, np.cumsum(rng.integers(-1, 2, 50)) * 7.5e-6)
                    for _ in range(3)], axis=1)  # fmt: skip
    batch = StateDeviationEstimator(P)
    singles = [StateDeviationEstimator(P) for _ in range(3)]
    for k in range(50):
        out = batch.update(obs[k])
        for i, s in enumerate(singles):
            np.testing.assert_array_equal(out[i], s.update(obs[k, i]))


@pytest.mark.parametrize(
    "kwargs",
    [{"velocity_leak": 0.0}, {"position_leak": -1.0}, {"tare_time": 20.0}, {"rest_samples": 0}, {"rest_threshold": -1.0}],
)
def test_argument_errors(kwargs: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        StateDeviationEstimator(P, **kwargs)
