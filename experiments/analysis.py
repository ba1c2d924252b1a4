"""Sections II-IV of the paper, reproducible: the model, the PI design by root loci, the step-disturbance simulations,
and the identification of the cable dynamics on the simulated rig.

    python -m experiments.analysis                  # every figure into results/analysis/
    python -m experiments.analysis --quick          # coarser sweep, fewer positions (a smoke run)

Each figure is also a function returning a ``matplotlib`` figure (``figure_5(params)``, ...).  The experiments,
functions returning data (``sine_sweep``, ``fit_sweep``, ``torque_step_test``, ``disturbance_env``, ...), live in
the library, :mod:`gc_env.frequency_response` (importable from here too), so a researcher can run the same analysis on
another parameter set without matplotlib, or feed the estimators in :mod:`gc_env.sim.linear` (``sine_response``,
``fit_modal_model``) with measurements from a real rig.

Figures (``results/analysis/``):

* ``model.png``: poles and zeros of the rigid ``G(s)`` (Table 1) and of the elastic model at mid-stroke.
* ``fig05_root_locus_s.png`` / ``fig06_root_locus_z.png``: the PI loop's root loci (s-plane: the rigid design and
  the sampled loop's continuous equivalent; z-plane: the plant by matched pole-zero, ``C(z) = K2 (z-a)/(z(z-1))``),
  the chosen gain (``baselines.design.default_gains``) marked.
* ``fig07_uncontrolled_step.png`` / ``fig08_controlled_step.png``: 1 N step disturbance, the linear continuous-time
  simulation (ZOH and the one-sample delay by the (2,2) Pade approximant) overlaid with the nonlinear env.
* ``fig09_step_fft.png``: 20 torque steps, averaged, and the FFT showing the cable modes.
* ``fig10_bode.png`` / ``fig10_modes_vs_position.png``: stepped-sine Bode plot 10-50 Hz and the modal frequencies
  against payload height (linearisation, and identified at several heights).
* ``fig11_model_comparison.png``: the fitted model's step response against the plant's, fitted poles and zeros.
* ``fig15_fuzzy_surface.png``: the fuzzy friction compensator's gain surface.
* ``summary.md``: the measured numbers.

Identification runs on the rig with its friction set to zero (``identification_plant``): below the breakaway torque
the pulley sticks and a small excitation would only load the cables on a locked pulley; the cable modes are what
is identified, and the stepped sine needs a linear plant around the operating point.  Everything else (strain
gauge noise and A/D quantisation, the encoder, the servo lag, the one-sample delay) stays in.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

try:
    import matplotlib
except ModuleNotFoundError as exc:  # run as a script without the [analysis] extra: one line, not a traceback
    if __name__ != "__main__":
        raise
    import sys

    from gc_env.cli import USAGE_ERROR, missing_extra

    print(f"python -m experiments.analysis: error: {missing_extra(exc) or exc}", file=sys.stderr)
    sys.exit(USAGE_ERROR)

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

import gc_env  # noqa: F401  (registers the env ids)
from gc_env import PlantParams
from gc_env.frequency_response import (  # the tools live in the library layer; their old names stay importable here
    DisturbanceResponse,
    SineSweep,
    TorqueStepTest,
    disturbance_env,
    disturbance_linear,
    fit_sweep,
    identification_plant,
    linearised_response,
    model_step_average,
    sine_sweep,
    spectrum_peaks,
    step_start_height,
    torque_step_test,
)
from gc_env.sim import linear as lin

__all__ = [
    "Args",
    "DisturbanceResponse",
    "SineSweep",
    "TorqueStepTest",
    "chosen_gains",
    "discrete_loops",
    "disturbance_curves",
    "disturbance_elastic",
    "disturbance_env",
    "disturbance_linear",
    "figure_5",
    "figure_6",
    "figure_7",
    "figure_8",
    "figure_9",
    "figure_10_bode",
    "figure_10_modes",
    "figure_11",
    "figure_15",
    "figure_model",
    "fit_sweep",
    "identification_plant",
    "linearised_response",
    "main",
    "model_step_average",
    "run",
    "sine_sweep",
    "spectrum_peaks",
    "step_start_height",
    "torque_step_test",
]



# --- the gains (from the controller design) ----------------------------------------------------------------------


def chosen_gains(p: PlantParams) -> tuple[float, float]:
    """``(K2, a)``: the PI gains :func:`baselines.design.default_gains` chooses for ``p`` (the controller of figure
    8 and the gain marked on the root loci)."""
    from baselines import default_gains

    g = default_gains(p)
    return float(g.k2), float(g.a)


def disturbance_elastic(
    p: PlantParams,
    gains: tuple[float, float] | None = None,
    *,
    force: float = 1.0,
    start: float = 0.1,
    duration: float = 1.5,
    filtered: bool = True,
) -> DisturbanceResponse:
    """The step on the elastic linearisation at the height the step scenario starts from, sampled exactly (ZOH),
    closed through the digital PI with its filter and delay (:func:`baselines.design.disturbance_step_error`, the
    model the gains were designed on)."""
    from baselines.design import PIGains, disturbance_step_error

    z0 = step_start_height(p, force, start)
    y = force * disturbance_step_error(p, None if gains is None else PIGains(*gains), z0, filtered, duration - start)
    t = start + np.arange(len(y)) * p.sample_period
    label = f"linear elastic model at z = {z0:+.2f} m (ZOH), " + ("passive" if gains is None else "PI")
    return DisturbanceResponse(np.concatenate([[0.0], t]), np.concatenate([[0.0], y]), label)



# --- figures -----------------------------------------------------------------------------------------------------


def _pz(ax: Any, zeros: np.ndarray, poles: np.ndarray, color: str, label: str, size: float = 60) -> None:
    ax.scatter(np.real(poles), np.imag(poles), marker="x", s=size, color=color, label=f"{label} poles", zorder=3)
    if len(zeros):
        ax.scatter(np.real(zeros), np.imag(zeros), marker="o", s=size, facecolors="none", edgecolors=color,
                   label=f"{label} zeros", zorder=3)  # fmt: skip


def figure_model(p: PlantParams | None = None, z: float = 0.0) -> Figure:
    """Poles and zeros of ``G(s)`` (torque -> payload tension): the rigid model (Table 1) and the elastic
    linearisation at height ``z`` (the cable modes), with the modal frequencies and damping."""
    p = PlantParams() if p is None else p
    g, _ = lin.rigid_transfer_functions(p)
    ge, _ = lin.elastic_transfer_functions(p, z)
    m = lin.modes(lin.elastic_state_space(p, z)[0])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    _pz(a1, g.zeros, g.poles, "C0", "rigid")
    _pz(a1, ge.zeros[np.abs(ge.zeros) < 0.5], ge.poles[np.abs(ge.poles) < 0.5], "C3", "elastic", 30)
    a1.set_title(f"near the origin: G(s) = {g.num[0]:.1f} s/(s + {g.den[1]:.3f})")
    a1.set_xlim(-0.1, 0.02)
    a1.set_ylim(-0.05, 0.05)
    _pz(a2, ge.zeros[np.abs(ge.zeros) < 500], ge.poles, "C3", "elastic")
    for f, zeta, pole in zip(m.frequency, m.damping, m.poles, strict=True):
        a2.annotate(f"{f:.1f} Hz, zeta {zeta:.3f}", (pole.real, pole.imag), textcoords="offset points", xytext=(8, 4))
    a2.set_title(f"elastic model at z = {z:+.2f} m\n(a zero at -{1 / p.cable_loss_time:.0f} rad/s off-scale)")
    for ax in (a1, a2):
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_xlabel("Re s (rad/s)")
        ax.set_ylabel("Im s (rad/s)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _loci(ax: Any, loop: lin.TransferFunction, k_chosen: float, span: float = 1e3, color: str = "C0") -> np.ndarray:
    """Draw the locus of ``1 + k loop`` around ``k_chosen`` and mark the closed-loop poles there; return them."""
    gains = np.concatenate([[0.0], np.geomspace(k_chosen / span, k_chosen * span, 600)])
    loci = lin.root_locus(loop, gains)
    ax.plot(loci.real, loci.imag, color=color, lw=1.0)
    ol = loop.poles
    _pz(ax, loop.zeros, ol, "k", "open-loop", 40)
    chosen = lin.closed_loop_poles(lin.TransferFunction(k_chosen * loop.num, loop.den, loop.dt))
    ax.scatter(chosen.real, chosen.imag, marker="s", s=40, color="C3", zorder=4, label="closed loop at the chosen gain")
    return chosen


def figure_5(p: PlantParams | None = None, gains: tuple[float, float] | None = None, filtered: bool = True) -> Figure:
    """s-plane root loci of the PI loop: (a) section III's design ``K (s + b)/s * G(s)`` on the rigid model, gain
    ``K`` varied with ``b`` from the chosen ``a``; (b, c) the sampled loop's continuous equivalent (ZOH, one-sample
    delay by the (2,2) Pade approximant, filter) on the rigid and on the elastic model (mid-stroke), ``K2`` varied."""
    p = PlantParams() if p is None else p
    k2, a = chosen_gains(p) if gains is None else gains
    dt = p.sample_period
    g, _ = lin.rigid_transfer_functions(p)
    ge, _ = lin.elastic_transfer_functions(p, 0.0, motor_lag=True)
    kk, b = lin.continuous_from_pi(k2, a, dt)
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    design = lin.minimal(lin.TransferFunction(np.array([1.0, b]), np.array([1.0, 0.0])) * g)
    _loci(axes[0], design, kk)
    axes[0].set_title(f"(a) rigid design K (s + {b:.0f})/s G(s), K = {kk:.2e} marked")
    axes[0].set_xlim(-1.2 * b, 0.1 * b)
    axes[0].set_ylim(-0.3 * b, 0.3 * b)
    ceq = lin.pi_continuous_equivalent(1.0, a, dt)
    filt = lin.butterworth_s(p.sample_rate) if filtered else lin.TransferFunction(np.ones(1), np.ones(1))
    for ax, plant, name, lim in ((axes[1], g, "rigid", 600), (axes[2], ge, "elastic, z = 0", 250)):
        loop = lin.minimal(ceq * filt * plant, 1e-7)
        _loci(ax, loop, k2)
        kc = lin.stability_limit(loop)
        ax.set_title(f"({'b' if ax is axes[1] else 'c'}) {name}: ZOH + Pade delay{' + filter' if filtered else ''}\n"
                     f"K2 = {k2:.2e} marked; unstable beyond K2 = {kc:.2e}")  # fmt: skip
        ax.set_xlim(-lim, 0.3 * lim)
        ax.set_ylim(-lim, lim)
    for ax in axes:
        ax.axvline(0, color="k", lw=0.5)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("Re s (rad/s)")
        ax.set_ylabel("Im s (rad/s)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower left")
    fig.suptitle("Figure 5: s-plane root loci of the PI tension loop")
    fig.tight_layout()
    return fig


def discrete_loops(p: PlantParams, a: float, filtered: bool = True, z: float = 0.0) -> dict[str, lin.TransferFunction]:
    """The z-plane loops of figure 6 per unit ``K2``: ``(z - a)/(z (z - 1)) [B(z)] G(z)`` with ``G`` the rigid and
    the elastic (height ``z``, servo lag) model by matched pole-zero; the integrator / ``G``-zero pair at ``z = 1``
    cancelled (that mode, a constant velocity, stays at ``z = 1`` whatever the gain)."""
    dt = p.sample_period
    c = lin.pi_controller_z(1.0, a, dt)
    if filtered:
        c = c * lin.butterworth_z(p.sample_rate)
    g, _ = lin.rigid_transfer_functions(p)
    ge, _ = lin.elastic_transfer_functions(p, z, motor_lag=True)
    return {name: lin.minimal(c * lin.matched_pole_zero(plant, dt), 1e-6) for name, plant in (("rigid", g), ("elastic", ge))}


def figure_6(p: PlantParams | None = None, gains: tuple[float, float] | None = None, filtered: bool = True) -> Figure:
    """z-plane root loci (section III: plant by matched pole-zero, ``C(z) = K2 (z - a)/(z (z - 1))`` from the
    bilinear transform with the one-sample delay, the filter of section IV): (a) rigid model, (b) elastic model at
    mid-stroke, zoomed on the cable modes; the chosen ``K2`` marked."""
    p = PlantParams() if p is None else p
    k2, a = chosen_gains(p) if gains is None else gains
    loops = discrete_loops(p, a, filtered)
    fig, axes = plt.subplots(1, 2, figsize=(12, 6))
    th = np.linspace(0, 2 * np.pi, 400)
    for ax, (name, loop), zoom in zip(axes, loops.items(), (None, (0.55, 1.1, -0.05, 0.75)), strict=True):
        ax.plot(np.cos(th), np.sin(th), "k", lw=0.8)
        chosen = _loci(ax, loop, k2)
        kc = lin.stability_limit(loop)
        ax.set_title(f"{name} plant (matched pole-zero){', filtered' if filtered else ''}: K2 = {k2:.2e}, a = {a:.2f}\n"
                     f"max |z| = {np.abs(chosen).max():.4f}; unstable beyond K2 = {kc:.2e}")  # fmt: skip
        if zoom is None:
            ax.set_xlim(-1.3, 1.3)
            ax.set_ylim(-1.3, 1.3)
        else:
            ax.set_xlim(*zoom[:2])
            ax.set_ylim(*zoom[2:])
        ax.set_aspect("equal")
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower left")
    fig.suptitle("Figure 6: z-plane root loci of the PI tension loop")
    fig.tight_layout()
    return fig


def _disturbance_figure(title: str, curves: list[DisturbanceResponse], m1: float, note: str) -> Figure:
    fig, ax = plt.subplots(figsize=(10, 5.5))
    styles = [("C0", "-", 2.4), ("k", "-", 1.0), ("C1", "-", 1.0), ("C2", "--", 1.0), ("C3", ":", 1.2)]
    for (color, ls, lw), c in zip(styles, curves, strict=False):
        ax.plot(c.time, c.tension, ls, color=color, lw=lw, label=c.label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("payload tension deviation (N)")
    sec = ax.secondary_yaxis("right", functions=(lambda x: x / m1, lambda x: x * m1))
    sec.set_ylabel("acceleration error (m/s^2)")
    ax.axhline(0, color="k", lw=0.5)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title + ("\n" + note if note else ""))
    fig.tight_layout()
    return fig


def disturbance_curves(
    p: PlantParams, gains: tuple[float, float] | None = None, *, force: float = 1.0, duration: float = 1.5
) -> list[DisturbanceResponse]:
    """The curves of figure 7 (``gains=None``: passive) or 8 (the PI with ``gains``): the paper's linear simulation
    (rigid model), the elastic linearisation, the nonlinear env, and the env with friction off."""
    ctrl = None if gains is None else _pi_factory(gains)
    name = "passive" if gains is None else "PIController"
    return [
        disturbance_linear(p, gains, force=force, duration=duration),
        disturbance_elastic(p, gains, force=force, duration=duration),
        disturbance_env(p, ctrl, force=force, duration=duration, label=f"nonlinear env, {name}"),
        disturbance_env(
            p, ctrl, force=force, duration=duration, true_params=identification_plant(p),
            label=f"nonlinear env, {name}, friction off",
        ),
    ]


def figure_7(p: PlantParams | None = None, curves: list[DisturbanceResponse] | None = None, force: float = 1.0) -> Figure:
    """Uncontrolled response to a ``force`` N step (:func:`disturbance_curves` without gains): the rigid ``D(s)``
    against the elastic linearisation and the nonlinear env."""
    p = PlantParams() if p is None else p
    curves = disturbance_curves(p, None, force=force) if curves is None else curves
    return _disturbance_figure(f"Figure 7: uncontrolled, {force:g} N step disturbance", curves, p.payload_mass, "")


def figure_8(
    p: PlantParams | None = None,
    gains: tuple[float, float] | None = None,
    curves: list[DisturbanceResponse] | None = None,
    force: float = 1.0,
) -> Figure:
    """Controlled response to a ``force`` N step: the paper's linear simulation (rigid model, ZOH + Pade delay,
    filter) against the elastic linearisation and the nonlinear env under :class:`baselines.PIController` with the
    same gains (default :func:`chosen_gains`); the passive linear response for reference."""
    p = PlantParams() if p is None else p
    gains = chosen_gains(p) if gains is None else gains
    curves = disturbance_curves(p, gains, force=force) if curves is None else curves
    passive = disturbance_linear(p, None, force=force, duration=float(curves[0].time[-1]))
    reference = DisturbanceResponse(passive.time, passive.tension, "linear rigid model, passive (figure 7)")
    ends = [c.extras.get("termination_reason") for c in curves[2:]]
    note = f"K2 = {gains[0]:.3g} N m/N, a = {gains[1]:.3g}" + (
        "; the env runs end at the end stop" if any(e == "end_stop" for e in ends) else ""
    )
    title = f"Figure 8: PI controlled, {force:g} N step disturbance"
    return _disturbance_figure(title, [*curves, reference], p.payload_mass, note)


def figure_9(test: TorqueStepTest | None = None) -> Figure:
    """The averaged torque-step response and its FFT (of the first difference: the sampled impulse response, whose
    spectrum is the frequency response), with the linearised modes at the test's heights."""
    test = torque_step_test() if test is None else test
    p = test.params
    freq, spec, peaks = spectrum_peaks(np.diff(test.mean), p.sample_period)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 4.5))
    for r in test.responses:
        a1.plot(test.time, r / test.amplitude, color="0.8", lw=0.5)
    a1.plot(test.time, test.mean / test.amplitude, "C0", lw=1.5, label=f"mean of {len(test.responses)} steps")
    a1.set_xlabel("time after the step (s)")
    a1.set_ylabel("tension / torque step (N/(N m))")
    a1.set_xlim(0, min(0.5, test.time[-1]))
    a1.legend()
    a1.grid(alpha=0.3)
    a2.semilogy(freq, spec / spec[(freq > 5)].max(), "C0")
    lo, hi = (lin.modes(lin.elastic_state_space(p, z)[0]).frequency for z in test.positions)
    for k in range(2):
        a2.axvspan(min(lo[k], hi[k]), max(lo[k], hi[k]) + 1e-9, color="C3", alpha=0.3,
                   label="linearised modes over the test's heights" if k == 0 else None)  # fmt: skip
    for f in peaks:
        a2.axvline(f, color="k", ls=":", lw=1)
        a2.annotate(f"{f:.1f} Hz", (f, 1.0), textcoords="offset points", xytext=(3, -12))
    a2.set_xlim(0, p.sample_rate / 2)
    a2.set_ylim(1e-3, 2)
    a2.set_xlabel("frequency (Hz)")
    a2.set_ylabel("|FFT| of the step response's difference (normalised)")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    fig.suptitle(f"Figure 9: {len(test.responses)} torque steps of {test.amplitude * 1e3:g} mN m, averaged "
                 "(friction off, strain gauge through the A/D)")  # fmt: skip
    fig.tight_layout()
    return fig


def figure_10_bode(sweep: SineSweep | None = None, fits: list[lin.ModalFit] | None = None, position: float = 0.0) -> Figure:
    """Bode plot of the stepped sine at height ``position``: measured points, the linearisation (ZOH, servo lag,
    delay) and the fitted model."""
    sweep = sine_sweep() if sweep is None else sweep
    fits = fit_sweep(sweep) if fits is None else fits
    i = int(np.argmin(np.abs(sweep.positions - position)))
    z = float(sweep.positions[i])
    f = sweep.freq_hz
    fine = np.linspace(f[0], f[-1], 800)
    lin_h = linearised_response(sweep.params, z, fine)
    fit_h = fits[i].frequency_response(fine)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    a1.semilogx(f, 20 * np.log10(np.abs(sweep.response[i])), "o", ms=4, label="stepped sine on the env (measured)")
    a1.semilogx(fine, 20 * np.log10(np.abs(lin_h)), "C3", lw=1, label="linearisation (ZOH)")
    a1.semilogx(fine, 20 * np.log10(np.abs(fit_h)), "k--", lw=1, label="fitted model")
    for fr in fits[i].frequency:
        peak_db = 20 * np.log10(np.abs(fits[i].frequency_response(np.array([fr]))[0]))
        a1.axvline(fr, color="0.5", ls=":")
        a1.annotate(f"{fr:.1f} Hz", (fr, peak_db), textcoords="offset points", xytext=(4, 0))
    a1.set_ylabel("|T1 / torque| (dB re 1 N/(N m))")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3, which="both")
    unwrap = np.unwrap
    a2.semilogx(f, np.degrees(unwrap(np.angle(sweep.response[i]))), "o", ms=4)
    a2.semilogx(fine, np.degrees(unwrap(np.angle(lin_h))), "C3", lw=1)
    a2.semilogx(fine, np.degrees(unwrap(np.angle(fit_h))), "k--", lw=1)
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("frequency (Hz)")
    a2.grid(alpha=0.3, which="both")
    a2.set_xticks([10, 15, 20, 30, 40, 50])
    a2.set_xticklabels(["10", "15", "20", "30", "40", "50"])
    fig.suptitle(f"Figure 10: stepped-sine Bode plot at z = {z:+.2f} m, {sweep.amplitude * 1e3:g} mN m (friction off)")
    fig.tight_layout()
    return fig


def figure_10_modes(
    p: PlantParams | None = None, sweep: SineSweep | None = None, fits: list[lin.ModalFit] | None = None
) -> Figure:
    """Modal frequencies and damping ratios against payload height: the linearisation over the whole stroke and
    the stepped-sine fits at the sweep's heights."""
    p = identification_plant() if p is None else p
    zs = np.linspace(-0.98 * p.half_stroke, 0.98 * p.half_stroke, 121)
    md = [lin.modes(lin.elastic_state_space(p, z)[0]) for z in zs]
    freq = np.array([m.frequency for m in md])
    damp = np.array([m.damping for m in md])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for k in range(freq.shape[1]):
        a1.plot(zs, freq[:, k], "C3", label="linearisation" if k == 0 else None)
        a2.plot(zs, 100 * damp[:, k], "C3")
    if sweep is not None:
        fits = fit_sweep(sweep) if fits is None else fits
        fz = np.array([ft.frequency for ft in fits])
        dz = np.array([ft.damping for ft in fits])
        a1.plot(sweep.positions, fz, "ko", ms=5, label=None)
        a1.plot([], [], "ko", label="identified (stepped sine + fit)")
        a2.plot(sweep.positions, 100 * dz, "ko", ms=5)
    gap = np.argmin(freq[:, 1] - freq[:, 0])
    a1.annotate(f"closest at z = {zs[gap]:+.2f} m", (zs[gap], freq[gap, 1]), textcoords="offset points", xytext=(-40, 14))
    a1.set_xlabel("payload height z (m)")
    a1.set_ylabel("modal frequency (Hz)")
    a1.legend()
    a1.grid(alpha=0.3)
    a2.set_xlabel("payload height z (m)")
    a2.set_ylabel("damping ratio (%)")
    a2.grid(alpha=0.3)
    fig.suptitle("Figure 10: the two cable modes come together and move apart as the payload moves")
    fig.tight_layout()
    return fig


def figure_11(fit: lin.ModalFit | None = None, test: TorqueStepTest | None = None, z: float = 0.0) -> Figure:
    """The fitted model (from the stepped sine) against the plant: step response (the averaged torque-step test, and
    both models driven by the same command sequence and averaged alike), and the fitted poles and zeros against the
    linearisation's."""
    test = torque_step_test() if test is None else test
    p = test.params
    if fit is None:
        fit = fit_sweep(sine_sweep(p, positions=(z,)))[0]
    fitted = model_step_average(test, fit.state_space())
    linear = model_step_average(test, lin.zoh_state_space(*lin.elastic_state_space(p, z, motor_lag=True), p.sample_period))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 5))
    s = 1.0 / test.amplitude
    a1.plot(test.time, test.mean * s, "C0", lw=2, label="plant (env, 20 steps averaged)")
    a1.plot(test.time, fitted * s, "k--", lw=1.2, label="fitted model")
    a1.plot(test.time, linear * s, "C3:", lw=1.2, label="linearisation")
    a1.set_xlim(0, min(0.4, test.time[-1]))
    a1.set_xlabel("time after the step (s)")
    a1.set_ylabel("tension / torque step (N/(N m))")
    a1.legend()
    a1.grid(alpha=0.3)
    ge, _ = lin.elastic_transfer_functions(p, z, motor_lag=True)
    zeros, poles, _ = fit.zpk()
    keep = lambda r: r[(np.abs(r) > 1) & (np.abs(r) < 400)]  # noqa: E731 - the band the fit can see
    _pz(a2, keep(ge.zeros), keep(ge.poles), "C3", "linearisation")
    _pz(a2, keep(zeros), keep(poles), "k", "fit", 30)
    a2.set_xlabel("Re s (rad/s)")
    a2.set_ylabel("Im s (rad/s)")
    a2.set_xlim(-20, 2)
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    a2.set_title("poles and zeros in the measured band (1 < |s| < 400 rad/s)")
    for pole in poles[(poles.imag > 1) & (np.abs(poles) < 400)]:
        a2.annotate(f"fit {abs(pole) / (2 * np.pi):.2f} Hz, zeta {-pole.real / abs(pole):.4f}", (pole.real, pole.imag),
                    textcoords="offset points", xytext=(-150, 8), fontsize=8)  # fmt: skip
    for pole in ge.poles[(ge.poles.imag > 1) & (np.abs(ge.poles) < 400)]:
        a2.annotate(f"lin. {abs(pole) / (2 * np.pi):.2f} Hz, zeta {-pole.real / abs(pole):.4f}", (pole.real, pole.imag),
                    textcoords="offset points", xytext=(-150, -12), fontsize=8, color="C3")  # fmt: skip
    fig.suptitle("Figure 11: fitted model against the plant")
    fig.tight_layout()
    return fig


def figure_15(p: PlantParams | None = None) -> Figure:
    """The fuzzy friction compensator's gain surface (section V): output torque over motor velocity and applied
    torque, from :class:`baselines.FuzzyFrictionCompensator` with its default sets for ``p``."""
    from baselines import FuzzyFrictionCompensator

    p = PlantParams() if p is None else p
    fuzzy = FuzzyFrictionCompensator(p)
    vmax = 4 * fuzzy.sets.velocity_width
    tmax = 1.5 * fuzzy.sets.torque_big
    v = np.linspace(-vmax, vmax, 61)
    t = np.linspace(-tmax, tmax, 61)
    out = fuzzy.surface(v, t)
    vv, tt = np.meshgrid(v, t, indexing="ij")
    fig = plt.figure(figsize=(9, 6.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(1e3 * vv, 1e3 * tt, 1e3 * out, cmap="viridis", linewidth=0, antialiased=True)
    ax.set_xlabel("motor velocity (mm/s at the payload)")
    ax.set_ylabel("applied torque (mN m)")
    ax.set_zlabel("compensation torque (mN m)")
    ax.set_title("Figure 15: fuzzy gain surface")
    fig.tight_layout()
    return fig


# --- the command -------------------------------------------------------------------------------------------------


@dataclass
class Args:
    out: Path = Path("results/analysis")
    """folder for the figures and summary.md"""
    quick: bool = False
    """coarser frequency grid, three heights, ten steps: a smoke run"""
    seed: int = 0
    """seed of every env (strain-gauge noise)"""


def _fmt_c(x: complex) -> str:
    return f"{x.real:.4g} {'+' if x.imag >= 0 else '-'} {abs(x.imag):.4g}j" if abs(x.imag) > 0 else f"{x.real:.4g}"


def _roots(xs: np.ndarray) -> str:
    """Roots for the summary: one of each conjugate pair (the upper one), ascending magnitude."""
    xs = np.asarray(xs, dtype=complex)
    xs = xs[xs.imag >= 0]
    return ", ".join(_fmt_c(x) for x in xs[np.argsort(np.abs(xs))])


def run(args: Args) -> dict[str, Any]:
    """Regenerate every figure into ``args.out`` and write ``summary.md``; returns the measured numbers."""
    from tqdm.auto import tqdm

    t_start = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    p = PlantParams()
    pid = identification_plant(p)
    dt = p.sample_period
    freq = np.arange(10.0, 50.01, 2.0 if args.quick else 0.5)
    positions = (-1.0, 0.0, 1.0) if args.quick else (-1.0, -0.5, 0.0, 0.5, 1.0, 1.4)
    n_steps = 10 if args.quick else 20
    numbers: dict[str, Any] = {}
    lines: list[str] = []

    def model() -> Figure:
        g, d = lin.rigid_transfer_functions(p)
        ge, de = lin.elastic_transfer_functions(p, 0.0)
        m = lin.modes(lin.elastic_state_space(p, 0.0)[0])
        lines.extend([
            "## Model (PlantParams defaults = Table 2)",
            f"- rigid G(s) = {g.num[0]:.3f} s / (s + {g.den[1]:.4f})  (paper: 21 s/(s + 0.055))",
            f"- rigid D(s) = {d.num[0]:.4f} (s + {d.num[1] / d.num[0]:.4f}) / (s + {d.den[1]:.4f})"
            "  (paper: -0.8 (s + 0.0688)/(s + 0.055))",
            f"- elastic G(s) at z = 0: poles {_roots(ge.poles)}; zeros {_roots(ge.zeros)} (rad/s)",
            f"- elastic D(s) at z = 0: zeros {_roots(de.zeros)} (rad/s)",
            "- modes at z = 0: " + ", ".join(f"{f:.2f} Hz (zeta {z:.4f})" for f, z in zip(m.frequency, m.damping, strict=True)),
        ])  # fmt: skip
        return figure_model(p)

    def fig5() -> Figure:
        k2, a = chosen_gains(p)
        kk, b = lin.continuous_from_pi(k2, a, dt)
        numbers.update(k2=k2, a=a)
        loops, unfiltered = discrete_loops(p, a, True), discrete_loops(p, a, False)
        lines.extend([
            "## PI design (baselines.design.default_gains; root loci figures 5, 6)",
            f"- K2 = {k2:.4g} N m/N, a = {a:.4g} (continuous K = {kk:.4g}, b = {b:.4g} rad/s); "
            f"paper units {k2 / (p.torque_per_volt * p.gauge_gain):.4g} V/V",
        ])  # fmt: skip
        for name, loop in loops.items():
            cl = lin.closed_loop_poles(lin.TransferFunction(k2 * loop.num, loop.den, dt))
            numbers[f"closed_loop_{name}"] = cl
            lines.append(
                f"- closed-loop poles at K2, {name} plant (matched pole-zero, filter, delay): {_roots(cl)}; "
                f"max |z| = {np.abs(cl).max():.4f}; unstable beyond K2 = {lin.stability_limit(loop):.4g} "
                f"(without the filter: {lin.stability_limit(unfiltered[name]):.4g})"
            )
        return figure_5(p, (k2, a))

    def fig6() -> Figure:
        return figure_6(p, (numbers["k2"], numbers["a"]))

    def disturbance_table(curves: list[DisturbanceResponse]) -> list[str]:
        rows = ["| curve | just after the step | extreme | RMS 0.1-0.6 s | at the end (s) |", "|---|---|---|---|---|"]
        for c in curves:
            w = (c.time > 0.1) & (c.time < 0.6)
            after = c.tension[np.searchsorted(c.time, 0.1 + 0.5 * dt)]
            end = c.extras.get("termination_reason")
            why = f", {end}" if end and end != "truncated" else ""
            rms = np.sqrt(np.mean(c.tension[w] ** 2))
            rows.append(f"| {c.label} | {after:.3f} | {c.tension[w].min():.3f} | {rms:.3f} "
                        f"| {c.tension[-1]:.3f} ({c.time[-1]:.2f}{why}) |")  # fmt: skip
        return rows

    def fig7() -> Figure:
        curves = disturbance_curves(p, None)
        lines.extend(["## Step disturbance, 1 N (figures 7, 8): payload tension deviation (N)", "", "passive:", "",
                      *disturbance_table(curves), ""])  # fmt: skip
        return figure_7(p, curves)

    def fig8() -> Figure:
        gains = (numbers["k2"], numbers["a"])
        curves = disturbance_curves(p, gains)
        lines.extend(["PI (baselines.PIController):", "", *disturbance_table(curves), ""])
        return figure_8(p, gains, curves)

    def fig9() -> Figure:
        test = torque_step_test(pid, n_steps=n_steps, seed=args.seed)
        numbers["test"] = test
        _, _, peaks = spectrum_peaks(np.diff(test.mean), dt)
        zmid = 0.5 * sum(test.positions)
        lm = lin.modes(lin.elastic_state_space(pid, zmid)[0]).frequency
        numbers["fft_peaks"] = peaks
        lines.extend([
            f"## Identification (friction off; {n_steps} torque steps, stepped sine {freq[0]:g}-{freq[-1]:g} Hz)",
            f"- FFT of the averaged step response (heights {test.positions[0]:+.2f}..{test.positions[1]:+.2f} m): "
            f"peaks {', '.join(f'{f:.2f}' for f in peaks)} Hz; linearisation at z = {zmid:+.2f}: "
            f"{', '.join(f'{f:.2f}' for f in lm)} Hz",
        ])  # fmt: skip
        return figure_9(test)

    def fig10() -> Figure:
        sweep = sine_sweep(pid, freq, positions, seed=args.seed)
        fits = fit_sweep(sweep)
        numbers.update(sweep=sweep, fits=fits)
        rows = ["| z (m) | identified f1, f2 (Hz) | linearised f1, f2 (Hz) | error (%) | identified zeta | linearised zeta |",
                "|---|---|---|---|---|---|"]  # fmt: skip
        errors = []
        for z, ft in zip(sweep.positions, fits, strict=True):
            m = lin.modes(lin.elastic_state_space(pid, z)[0])
            err = 100 * (ft.frequency / m.frequency - 1)
            errors.append(err)
            rows.append(f"| {z:+.2f} | {ft.frequency[0]:.2f}, {ft.frequency[1]:.2f} | {m.frequency[0]:.2f}, {m.frequency[1]:.2f} "
                        f"| {err[0]:+.2f}, {err[1]:+.2f} | {ft.damping[0]:.4f}, {ft.damping[1]:.4f} "
                        f"| {m.damping[0]:.4f}, {m.damping[1]:.4f} |")  # fmt: skip
        numbers["mode_errors"] = np.array(errors)
        lines.extend(["- modal frequencies, stepped sine + fit against the linearisation:", "", *rows, ""])
        return figure_10_bode(sweep, fits)

    def fig10b() -> Figure:
        return figure_10_modes(pid, numbers["sweep"], numbers["fits"])

    def fig11() -> Figure:
        sweep, fits, test = numbers["sweep"], numbers["fits"], numbers["test"]
        i = int(np.argmin(np.abs(sweep.positions)))
        fit = fits[i]
        ge, _ = lin.elastic_transfer_functions(pid, float(sweep.positions[i]), motor_lag=True)
        zeros, poles, _ = fit.zpk()
        fitted = model_step_average(test, fit.state_space())
        rms = float(np.sqrt(np.mean((fitted - test.mean) ** 2)) / np.sqrt(np.mean(test.mean**2)))
        lines.extend([
            f"- fitted model at z = {sweep.positions[i]:+.2f} (rms log error {fit.rms_log_error:.4f}; "
            f"gain / rigid G(s) {fit.gain:.4f}):",
            f"  - poles: fitted {_roots(poles[np.abs(poles) > 1])}; linearised {_roots(ge.poles[np.abs(ge.poles) > 1])} (rad/s)",
            f"  - zeros: fitted {_roots(zeros[zeros != 0])}; linearised {_roots(ge.zeros[ge.zeros != 0])} (rad/s)",
            "  - (the rigid pole -0.055, the zero at 0 and the servo lag -1000 are the fixed part)",
            f"  - fitted model's step response against the plant's (averaged alike): relative RMS difference {rms:.3f}",
        ])  # fmt: skip
        return figure_11(fit, test, float(sweep.positions[i]))

    def fig15() -> Figure:
        return figure_15(p)

    jobs: list[tuple[str, Callable[[], Figure]]] = [
        ("model", model),
        ("fig05_root_locus_s", fig5),
        ("fig06_root_locus_z", fig6),
        ("fig07_uncontrolled_step", fig7),
        ("fig08_controlled_step", fig8),
        ("fig09_step_fft", fig9),
        ("fig10_bode", fig10),
        ("fig10_modes_vs_position", fig10b),
        ("fig11_model_comparison", fig11),
        ("fig15_fuzzy_surface", fig15),
    ]
    for name, job in tqdm(jobs, desc="figures", unit="fig"):
        fig = job()
        fig.savefig(args.out / f"{name}.png", dpi=110)
        plt.close(fig)
    elapsed = time.perf_counter() - t_start
    header = [
        "# Analysis: sections II-IV of White & Xu on gc-env",
        "",
        f"`python -m experiments.analysis{' --quick' if args.quick else ''} --seed {args.seed}` ({elapsed:.0f} s); "
        "figures in this folder.",
        "",
    ]
    (args.out / "summary.md").write_text("\n".join(header + lines) + "\n")
    numbers["elapsed"] = elapsed
    return numbers


def _pi_factory(gains: tuple[float, float]) -> Callable[[gym.Env], Any]:
    from baselines import PIController, PIGains

    def make(env: gym.Env) -> PIController:
        return PIController(env, PIGains(*gains))

    return make


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m experiments.analysis", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Args.out, help="output folder (default %(default)s)")
    parser.add_argument("--quick", action="store_true", help="coarse sweep, three heights, ten steps (smoke run)")
    parser.add_argument("--seed", type=int, default=Args.seed, help="env seed (default %(default)s)")
    ns = parser.parse_args(argv)
    args = Args(out=ns.out, quick=ns.quick, seed=ns.seed)
    run(args)
    print((args.out / "summary.md").read_text())


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
