"""Simulating a log from known parameters: the plan played on the env's plant (:func:`simulate_log`, the log a rig
of those parameters would record, noise included), and the plant's kernel run noise-free over stretches of a
recorded log for a batch of candidate rigs at once (:func:`simulate_outputs`, what the fit compares with the log)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gc_env._jit import njit
from gc_env.constants import BASE_ENV_ID
from gc_env.sim import dynamics as dyn
from gc_env.sim.params import PlantParams

from .log import Log
from .plan import Plan, centering

__all__ = ["check_no_sensing_delay", "simulate_log", "simulate_outputs"]


def check_no_sensing_delay(params: PlantParams) -> None:
    """Refuse a rig with an extra sensing delay (``params.sensing_delay`` > 0): the log format and the fit take the
    sensors as read one sample before the command acts, and model no further delay."""
    if params.sensing_delay:
        raise ValueError(
            f"sensing_delay={params.sensing_delay!r}: identification models no sensing delay beyond the loop's one sample"
        )


def simulate_log(plan: Plan, params: PlantParams, seed: int = 0, *, centered: bool = True) -> Log:
    """Run ``plan`` through the env's plant (``gc_env/GravityCompensation-v0``, at rest at mid-stroke, no
    external force) with its sensors, noise drawn from ``seed``: the log a rig of ``params`` would record.
    ``centered``: add the :func:`centering` loop to the plan's commands (as the plan's player does)."""
    import gymnasium as gym

    from gc_env.sim import scenarios as sc

    check_no_sensing_delay(params)
    if abs(plan.sample_rate - params.sample_rate) > 1e-9 * params.sample_rate:
        raise ValueError(f"the plan runs at {plan.sample_rate:g} Hz, the rig's sample_rate is {params.sample_rate:g} Hz")
    n = len(plan.command)
    env = gym.make(BASE_ENV_ID, params=params, scenario=sc.rest(), max_episode_steps=n + 1)
    try:
        env.reset(seed=seed)
        plant = env.unwrapped.plant
        gauge = np.empty(n)
        counts = np.empty(n)
        force = np.empty(n)
        sent = np.empty(n)
        info = plant.info(0)
        for k in range(n):
            # the A/D level the controller read (obs[0] is it, calibrated to newtons with the rig's gauge fields)
            gauge[k] = plant.obs[0, 0] * params.gauge_gain + params.gauge_offset
            counts[k] = plant.state[0, dyn.S_COUNTS]
            force[k] = info["external_force"]
            u = plan.command[k]
            if centered:
                u += centering(counts[k], counts[k - 1] if k else counts[k], params)
            sent[k] = u = min(max(u, -1.0), 1.0)
            _, _, terminated, _, info = env.step(np.array([u]))
            if terminated and k < n - 1:
                raise ValueError(
                    f"the plan ended the run at {k / params.sample_rate:.2f} s ({info['termination_reason']}): unsafe on this rig"
                )
    finally:
        env.close()
    # the A/D levels exactly (the float arithmetic of the calibration and back leaves a few ulp)
    lsb = params.adc_lsb
    gauge = (np.floor((gauge + params.adc_range) / lsb) + 0.5) * lsb - params.adc_range
    return Log(plan.time.copy(), sent, gauge, counts, None)


# --- the plant's kernel on a batch of parameter sets ----------------------------------------------------------------


@njit()
def _run_segments(
    states: np.ndarray,
    params: np.ndarray,
    weights: np.ndarray,
    command: np.ndarray,
    force: np.ndarray,
    starts: np.ndarray,
    stops: np.ndarray,
    tension: np.ndarray,
    angle: np.ndarray,
    codes: np.ndarray,
) -> None:
    """Simulate plant ``b`` (``params[b]``) over each segment ``j`` from ``states[b, j]``, noise-free: the
    commands issued at samples ``starts[j] .. stops[j] - 1``; the cable tension at the payload and the pulley
    angle after each step into ``tension[b, k + 1]`` / ``angle[b, k + 1]`` (the sensors at sample ``k + 1``)."""
    n_sub = int(params[0, dyn.P_NSUB])
    f_sub = np.zeros(n_sub)
    support = np.zeros(n_sub)
    gain = np.ones(n_sub)
    obs = np.zeros(dyn.OBS_SIZE)
    for b in range(params.shape[0]):
        for j in range(starts.shape[0]):
            s = states[b, j].copy()
            tension[b, starts[j]] = s[dyn.S_T1]
            angle[b, starts[j]] = s[dyn.S_TH]
            for k in range(starts[j], stops[j]):
                f_sub[:] = force[k]
                _, code = dyn._step_one(s, params[b], weights, command[k], f_sub, support, gain, 0.0, obs)
                if k + 1 < tension.shape[1]:
                    tension[b, k + 1] = s[dyn.S_T1]
                    angle[b, k + 1] = s[dyn.S_TH]
                if code != 0 and codes[b] == 0:
                    codes[b] = code


def simulate_outputs(
    plants: Sequence[PlantParams],
    log: Log,
    segments: Sequence[tuple[int, int]],
    initial_height: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The noise-free tension at the payload (N) and pulley angle (rad) of each plant over ``segments`` of ``log``
    (``(start, stop)`` sample ranges, each starting from rest at ``initial_height[j]`` m with the command issued
    before it): arrays (plants, samples), NaN outside the segments, and each plant's termination code (0: none)."""
    n = len(log)
    starts = np.array([a for a, _ in segments], dtype=np.int64)
    stops = np.array([min(b, n) for _, b in segments], dtype=np.int64)
    z0 = np.zeros(len(segments)) if initial_height is None else np.asarray(initial_height, dtype=float)
    force = np.zeros(n) if log.external_force is None else log.external_force
    rows = np.array([dyn.pack_params(p) for p in plants])
    states = np.empty((len(plants), len(segments), dyn.STATE_SIZE))
    for b, p in enumerate(plants):
        for j, a in enumerate(starts):
            previous = log.command[a - 1] if a > 0 else log.command[0]
            states[b, j] = dyn.initial_state(p, float(z0[j]), 0.0, float(force[a]), float(previous))
    tension = np.full((len(plants), n), np.nan)
    angle = np.full((len(plants), n), np.nan)
    codes = np.zeros(len(plants), dtype=np.int64)
    weights = np.ones(dyn.WEIGHT_SIZE)
    weights[dyn.W_TERM] = 0.0
    _run_segments(states, rows, weights, log.command, force, starts, stops, tension, angle, codes)
    return tension, angle, codes
