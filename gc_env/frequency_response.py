"""Identification of a gravity compensation rig from its data: the stepped-sine (sine sweep) identifier and the
modal fit of its poles and zeros, the torque step test and its spectrum, and the step-disturbance responses.

The experiments run on the simulated rig (:mod:`gc_env`), as the paper ran them on the real one (sections III-IV,
figures 7-11); each returns a frozen dataclass of SI arrays and draws nothing (``experiments.analysis`` draws the
paper's figures from them).  To identify a real rig, feed its measurements to the estimators of :mod:`gc_env.sim.linear`
(``sine_response``, ``fit_modal_model``) as :func:`sine_sweep` and :func:`fit_sweep` do, and compare with
:func:`linearised_response` and :func:`model_step_average`.

Identification runs on the rig with its friction set to zero (:func:`identification_plant`): below the breakaway
torque the pulley sticks and a small excitation would only load the cables on a locked pulley; the cable modes are
what is identified, and the stepped sine needs a linear plant around the operating point.  Everything else (strain
gauge noise and A/D quantisation, the encoder, the servo lag, the one-sample delay) stays in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from scipy import signal

from gc_env.constants import BASE_ENV_ID
from gc_env.protocol.evaluation import Trajectory, rollout
from gc_env.sim import linear as lin
from gc_env.sim import scenarios as sc
from gc_env.sim.params import PlantParams

__all__ = [
    "DisturbanceResponse",
    "SineSweep",
    "TorqueStepTest",
    "disturbance_env",
    "disturbance_linear",
    "fit_sweep",
    "identification_plant",
    "linearised_response",
    "model_step_average",
    "servo_lag",
    "sine_sweep",
    "spectrum_peaks",
    "step_start_height",
    "torque_step_test",
]



# --- the plant ---------------------------------------------------------------------------------------------------

def identification_plant(p: PlantParams | None = None) -> PlantParams:
    """``p`` with the pulley's static and Coulomb friction set to zero (viscous damping kept): the plant the cable
    modes are identified on (see the module docstring)."""
    p = PlantParams() if p is None else p
    return p.replace(static_friction=0.0, coulomb_friction=0.0)


def servo_lag(p: PlantParams) -> lin.TransferFunction:
    """The torque servo's first-order lag ``1 / (tau s + 1)`` (``params.motor_time_constant``; 1 if it is zero)."""
    tau = p.motor_time_constant
    return lin.TransferFunction(np.array([1.0]), np.array([tau, 1.0]) if tau > 0 else np.array([1.0]))


def linearised_response(p: PlantParams, z: float, freq_hz: np.ndarray) -> np.ndarray:
    """What the stepped sine should measure at height ``z``: the elastic linearisation with the servo lag,
    discretised by the exact zero-order hold (command held over a period, tension sampled), torque command (N m)
    -> tension (N)."""
    ss = lin.zoh_state_space(*lin.elastic_state_space(p, z, motor_lag=True), p.sample_period)
    return lin.frequency_response_ss(*ss, freq_hz, p.sample_period)


# --- experiments on the simulated rig ----------------------------------------------------------------------------


@dataclass(frozen=True)
class SineSweep:
    """A stepped-sine test: ``response[i, j]`` = measured tension / commanded torque (N per N m, complex) at height
    ``positions[i]`` and frequency ``freq_hz[j]`` (the command as given to the env: the one-sample delay, the hold
    and the servo are part of what is measured)."""

    freq_hz: np.ndarray
    positions: np.ndarray
    response: np.ndarray
    amplitude: float
    """torque amplitude, N m"""
    params: PlantParams
    drift: np.ndarray
    """largest payload excursion during each position's test, m"""


def sine_sweep(
    p: PlantParams | None = None,
    freq_hz: Sequence[float] | np.ndarray | None = None,
    positions: Sequence[float] = (0.0,),
    *,
    amplitude: float = 4e-3,
    settle: float = 1.5,
    measure: float = 1.0,
    ramp: float = 0.3,
    measured: bool = True,
    seed: int = 0,
) -> SineSweep:
    """Stepped-sine test on the simulated rig, as the paper did with a signal generator (section IV, figure 10).

    Around the holding command (``imbalance_torque``), a torque sine of ``amplitude`` N m at each frequency (faded
    in over ``ramp`` s), ``settle`` s for the transient to die, then ``measure`` s read against the commanded
    torque by :func:`gc_env.sim.linear.sine_response`.  ``measured``: read the strain gauge through the A/D (``obs[0]``),
    else the true tension.  All frequencies and positions run at once as one native vector env.  ``p`` is used as
    given (pass :func:`identification_plant` for the frictionless rig, the default when ``p`` is None).
    """
    p = identification_plant() if p is None else p
    freq_hz = np.arange(10.0, 50.01, 0.5) if freq_hz is None else np.asarray(freq_hz, dtype=float)
    positions = np.asarray(positions, dtype=float)
    nf, npos = len(freq_hz), len(positions)
    fs = p.sample_rate
    n_settle, n_meas = round(settle * fs), round(measure * fs)
    steps = n_settle + n_meas
    k = np.arange(steps)
    fade = np.clip(k / max(ramp * fs, 1.0), 0.0, 1.0)
    freqs = np.tile(freq_hz, npos)
    torque = amplitude * fade[:, None] * np.sin(2 * np.pi * freqs[None, :] * k[:, None] / fs)  # (steps, envs)
    hold = p.imbalance_torque
    env = gym.make_vec(BASE_ENV_ID, num_envs=nf * npos, params=p, scenario=sc.rest(), max_episode_steps=steps + 10)
    try:
        env.reset(seed=seed)
        for i, z in enumerate(positions):
            mask = np.zeros(nf * npos, dtype=bool)
            mask[i * nf : (i + 1) * nf] = True
            env.reset(options={"scenario": sc.rest(initial_position=float(z)), "reset_mask": mask})
        y = np.empty((steps, nf * npos))
        zmax = np.zeros(nf * npos)
        for n in range(steps):
            obs, _, term, _, info = env.step(((hold + torque[n]) / p.max_torque)[:, None])
            if term.any():
                raise RuntimeError(f"the sine sweep ended an episode ({info.get('termination_reason')}); lower amplitude")
            y[n] = obs[:, 0] if measured else info["tension"]
            zmax = np.maximum(zmax, np.abs(info["payload_pos"] - np.repeat(positions, nf)))
    finally:
        env.close()
    # y[n] is sampled after step n; torque[n] drives step n + 1: the ZOH model's y_n <- u_{n-1}
    window = slice(n_settle, steps)
    response = np.array(
        [lin.sine_response(torque[window, j], y[window, j], freqs[j], p.sample_period) for j in range(nf * npos)]
    ).reshape(npos, nf)
    return SineSweep(freq_hz, positions, response, amplitude, p, zmax.reshape(npos, nf).max(axis=1))


def fit_sweep(sweep: SineSweep, band: tuple[float, float] = (0.0, math.inf)) -> list[lin.ModalFit]:
    """A :class:`gc_env.sim.linear.ModalFit` per position of ``sweep``: two pole pairs, their anti-resonance and a real
    zero on top of the known part, the rigid ``G(s)`` and the servo's lag (from the nominal parameters, as a
    researcher would take them from Table 2 and the servo's data sheet); fitted through the exact ZOH."""
    p = sweep.params
    g, _ = lin.rigid_transfer_functions(p)
    fixed = g * servo_lag(p)
    sel = (sweep.freq_hz >= band[0]) & (sweep.freq_hz <= band[1])
    return [lin.fit_modal_model(sweep.freq_hz[sel], h[sel], fixed, dt=p.sample_period) for h in sweep.response]


@dataclass(frozen=True)
class TorqueStepTest:
    """The paper's 20 torque steps (section IV, figure 9): ``responses[i]`` = tension change after step ``i`` (N),
    sign-corrected to a positive step, sampled at ``time``; ``mean`` their average."""

    time: np.ndarray
    responses: np.ndarray
    amplitude: float
    """torque step, N m"""
    commands: np.ndarray
    """the torque command sequence (N m, about the holding torque), as given to the env"""
    tension: np.ndarray
    """the tension sampled after each step (N)"""
    edges: np.ndarray
    """command index of each step"""
    positions: tuple[float, float]
    """lowest and highest payload height during the test, m"""
    params: PlantParams

    @property
    def mean(self) -> np.ndarray:
        return self.responses.mean(axis=0)


class _Schedule:
    """An open-loop policy replaying a precomputed command sequence."""

    def __init__(self, commands: np.ndarray) -> None:
        self.commands = np.asarray(commands, dtype=np.float64)
        self.k = 0

    def reset(self) -> None:
        self.k = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        u = self.commands[min(self.k, len(self.commands) - 1)]
        self.k += 1
        return np.array([u], dtype=np.float32)


def _step_pattern(n_steps: int, segment_samples: int) -> np.ndarray:
    """Levels +1, 0, -1, 0, -1, 0, +1, 0, ... (each held ``segment_samples``): every change is a unit step and the
    payload, accelerated one way and then the other, returns to where it started every 8 segments."""
    cycle = np.array([1, 0, -1, 0, -1, 0, 1, 0], dtype=float)
    levels = np.concatenate([[0.0], np.resize(cycle, n_steps)])
    return np.repeat(levels, segment_samples)


class _Hold:
    """The passive rig's command: the nominal mass-imbalance torque, held (a trimmed counterweight, the command of
    ``baselines.PassiveController``, which this layer may not import)."""

    def __init__(self, p: PlantParams) -> None:
        self.command = np.array([min(max(p.imbalance_torque / p.max_torque, -1.0), 1.0)], dtype=np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.command.copy()


def torque_step_test(
    p: PlantParams | None = None,
    n_steps: int = 20,
    amplitude: float = 2e-3,
    segment: float = 1.0,
    *,
    initial_position: float | None = None,
    measured: bool = True,
    seed: int = 0,
) -> TorqueStepTest:
    """Apply ``n_steps`` torque steps of ``amplitude`` N m (each held ``segment`` s) about the holding torque,
    record the tension after each step and sign-correct them (single env, :func:`gc_env.protocol.evaluation.rollout`).

    The pattern (:func:`_step_pattern`) keeps the payload within about ``amplitude * segment^2 / (R M)`` of its
    start, where the cable modes hardly move; ``initial_position`` defaults to centring that excursion on
    mid-stroke.  ``p`` defaults to :func:`identification_plant`.
    """
    p = identification_plant() if p is None else p
    fs = p.sample_rate
    seg = round(segment * fs)
    pattern = _step_pattern(n_steps, seg)
    commands = amplitude * pattern
    accel = amplitude / (p.pulley_radius * p.effective_mass)
    z0 = -accel * segment**2 if initial_position is None else initial_position  # the excursion is [0, 2 a seg^2]
    env = gym.make(BASE_ENV_ID, params=p, scenario=sc.rest(initial_position=float(z0)), max_episode_steps=len(commands) + 1)
    try:
        traj = rollout(env, _Schedule((p.imbalance_torque + commands) / p.max_torque), seed=seed, max_steps=len(commands))
    finally:
        env.close()
    if traj.termination_reason not in (None, "truncated") or len(traj) < len(commands):
        raise RuntimeError(f"the torque step test ended early: {traj.termination_reason}")
    # tension sampled after step n: the strain gauge read at the next observation, or the true tension
    tension = np.append(traj.observation[1:, 0], np.nan) if measured else traj["tension"]
    edges = np.flatnonzero(np.diff(pattern)) + 1
    signs = np.sign(np.diff(pattern)[edges - 1])
    responses = np.array([s * (tension[e : e + seg] - tension[e]) for e, s in zip(edges, signs, strict=True)])
    if np.isnan(responses[-1, -1]):
        responses[-1, -1] = responses[-1, -2]
    pos = traj["payload_pos"]
    return TorqueStepTest(
        time=np.arange(seg) / fs,
        responses=responses,
        amplitude=amplitude,
        commands=commands,
        tension=tension,
        edges=edges,
        positions=(float(pos.min()), float(pos.max())),
        params=p,
    )


def model_step_average(test: TorqueStepTest, ss: tuple[np.ndarray, ...]) -> np.ndarray:
    """A discrete model's answer to the test's command sequence, cut and averaged exactly as the test was."""
    a, b, c, d = ss
    # dlsim's y[n] is driven by u[:n], as the tension after step n by the commands before it (the one-sample delay)
    _, y, _ = signal.dlsim((a, b[:, :1], c, d[:, :1], test.params.sample_period), test.commands)
    y = y[:, 0]
    seg = len(test.time)
    signs = np.sign(np.diff(test.commands)[test.edges - 1])
    return np.mean([s * (y[e : e + seg] - y[e]) for e, s in zip(test.edges, signs, strict=True)], axis=0)


def spectrum_peaks(
    x: np.ndarray, dt: float, band: tuple[float, float] = (10.0, 50.0), n_peaks: int = 2, pad: int = 16384
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(freq, |X|, peaks)``: the zero-padded FFT magnitude of ``x`` and its ``n_peaks`` largest local maxima in
    ``band`` (Hz, refined by a parabola through the log-magnitude), ascending."""
    spec = np.abs(np.fft.rfft(x, n=max(pad, len(x))))
    freq = np.fft.rfftfreq(max(pad, len(x)), dt)
    inside = np.flatnonzero((freq >= band[0]) & (freq <= band[1]))
    sub = spec[inside]
    loc = np.flatnonzero((sub[1:-1] > sub[:-2]) & (sub[1:-1] >= sub[2:])) + 1
    loc = loc[np.argsort(sub[loc])[::-1][:n_peaks]]
    peaks = []
    for i in loc:
        j = inside[i]
        lm, l0, lp = np.log(spec[j - 1 : j + 2])
        shift = 0.5 * (lm - lp) / (lm - 2 * l0 + lp)
        peaks.append(freq[j] + shift * (freq[1] - freq[0]))
    return freq, spec, np.sort(np.asarray(peaks))


@dataclass(frozen=True)
class DisturbanceResponse:
    """Tension deviation (N) after a force step on the payload; the acceleration error is ``tension / m1``."""

    time: np.ndarray
    tension: np.ndarray
    label: str
    extras: dict[str, Any] = field(default_factory=dict)


def disturbance_linear(
    p: PlantParams,
    gains: tuple[float, float] | None = None,
    *,
    force: float = 1.0,
    start: float = 0.1,
    duration: float = 1.5,
    filtered: bool = True,
    pade: bool = True,
) -> DisturbanceResponse:
    """Figures 7 and 8 as the paper simulated them: the rigid model's ``D(s)`` (uncontrolled, ``gains=None``) or
    ``D/(1 + G C)`` with ``C(s)`` the digital PI's continuous equivalent (:func:`gc_env.sim.linear.
    pi_continuous_equivalent`: the ZOH and the one-sample delay through the (2,2) Pade approximant) and, with
    ``filtered``, the Butterworth filter's analog prototype; simulated in continuous time by python-control."""
    import control

    g, d = lin.rigid_transfer_functions(p)
    dt = p.sample_period
    t = np.arange(0.0, duration, dt / 8)
    u = np.where(t >= start, force, 0.0)
    if gains is None:
        sys = lin.to_control(d)
        label = "linear rigid model, passive"
    else:
        k2, a = gains
        c = lin.pi_continuous_equivalent(k2, a, dt, delay=True) if pade else None
        if c is None:  # the ideal continuous PI without the sampling effects
            kk, b = lin.continuous_from_pi(k2, a, dt)
            c = lin.TransferFunction(np.array([kk, kk * b]), np.array([1.0, 0.0]))
        loop = g * c
        if filtered:
            loop = loop * lin.butterworth_s(p.sample_rate)
        loop = lin.minimal(loop, 1e-7)
        sys = lin.to_control(d) * control.feedback(1, lin.to_control(loop))
        label = "linear rigid model, PI (ZOH + Pade delay" + (", filter)" if filtered else ")")
    resp = control.forced_response(sys, timepts=t, inputs=u)
    return DisturbanceResponse(t, np.asarray(resp.outputs).reshape(-1), label)


def step_start_height(p: PlantParams, force: float, start: float) -> float:
    """Where the step scenario starts the payload (m)."""
    z0 = sc.step(force, start=start).realize(np.random.default_rng(0), p).initial_position
    return 0.0 if z0 is None else float(z0)


def disturbance_env(
    p: PlantParams,
    policy: Any | None = None,
    *,
    force: float = 1.0,
    start: float = 0.1,
    duration: float = 1.5,
    true_params: PlantParams | None = None,
    label: str = "",
    seed: int = 0,
) -> DisturbanceResponse:
    """The same step on the full nonlinear env (elastic cable, friction, sensors, delay), ``policy`` a controller
    class built from the env (``baselines.PIController``) or None for the passive rig (the holding torque);
    ``true_params`` simulates another plant (e.g. frictionless) under the controller designed for ``p``."""
    steps = round(duration * p.sample_rate)
    env = gym.make(
        BASE_ENV_ID, params=p, true_params=true_params, scenario=sc.step(force, start=start), max_episode_steps=steps
    )
    try:
        controller = policy(env) if policy is not None else _Hold(p)
        traj: Trajectory = rollout(env, controller, seed=seed, max_steps=steps)
        rest = traj.extras["initial_info"]["tension"]
    finally:
        env.close()
    return DisturbanceResponse(
        traj.time, traj["tension"] - rest, label, {"termination_reason": traj.termination_reason, "trajectory": traj}
    )
