"""Reproduce the results section (VII) of White and Xu in simulation, and the gain story of section IV.

    python -m experiments.reproduce_paper            # figures and summary.md into results/reproduce_paper/
    python -m experiments.reproduce_paper --quick    # smoke run (coarser gain sweep, fewer plants)

Writes into ``results/reproduce_paper/`` (``--out``):

* ``fig17_acc_1.03N.png`` ... ``fig22_pos_0.286N.png``: acceleration, velocity and position error against the
  ideal body after step disturbances of 1.03 N and 0.286 N, passive / PI / PI + fuzzy, default plant;
* ``fig15_fuzzy_surface.png`` (the fuzzy gain surface) and ``fig13_memberships.png``;
* ``gain_sweep.png`` (root-locus spectral radius against K2, with and without the Butterworth filter, and the
  simulated step response at each gain marked stable / unstable) and ``root_locus.png``;
* ``summary.md`` (the design, the results table with reductions against passive, the robustness runs and the
  issue's acceptance checks) and ``metrics.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import gc_env  # noqa: F401  (registers the envs)
from baselines import (
    FuzzyFrictionCompensator,
    OracleController,
    PaperController,
    PassiveController,
    PIController,
    PIGains,
    design_pi,
)
from baselines import design as dsg
from gc_env import PlantParams
from gc_env.cli import run_cli
from gc_env.constants import BASE_ENV_ID
from gc_env.protocol import evaluation as ev
from gc_env.sim import scenarios as sc

__all__ = ["Args", "main", "robust_plants", "run"]

STEP_START = 0.1  # s, gc_env.sim.scenarios.step's default
WINDOW = 1.0  # s: step metrics over 1 s after the step
RAMP_RATE = 0.2  # N/s
RAMP_SECONDS = 6.0
STEPS = (1.03, 0.286)
MOVE_LIMIT = 1e-3  # m: "does not move"


@dataclass
class Args:
    out: Path = Path("results/reproduce_paper")
    """folder for the figures and summary.md"""
    seed: int = 0
    """env seed (strain-gauge noise)"""
    quick: bool = False
    """coarser sweeps, fewer robustness plants (smoke test)"""


def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Args.out, help="output folder (default %(default)s)")
    parser.add_argument("--seed", type=int, default=Args.seed, help="env seed (default %(default)s)")
    parser.add_argument("--quick", action="store_true", help="smoke run: coarser sweeps, fewer plants")
    ns = parser.parse_args(argv)
    return Args(out=ns.out, seed=ns.seed, quick=ns.quick)


def robust_plants(nominal: PlantParams) -> dict[str, PlantParams]:
    """The altered plants of the issue: friction 0.5x and 1.6x, payload mass -15%, counterweight +5%, all at once."""

    def friction(k: float) -> PlantParams:
        return nominal.replace(static_friction=nominal.static_friction * k, coulomb_friction=nominal.coulomb_friction * k)

    return {
        "friction x0.5": friction(0.5),
        "friction x1.6": friction(1.6),
        "payload mass -15%": nominal.replace(payload_mass=nominal.payload_mass * 0.85),
        "counterweight +5%": nominal.replace(counterweight_mass=nominal.counterweight_mass * 1.05),
        "all four (x1.6 friction)": friction(1.6).replace(
            payload_mass=nominal.payload_mass * 0.85, counterweight_mass=nominal.counterweight_mass * 1.05
        ),
    }


def make_env(nominal: PlantParams, true_params: PlantParams | None = None, seconds: float = RAMP_SECONDS) -> gym.Env:
    steps = math.ceil(seconds * nominal.sample_rate) + 10
    return gym.make(BASE_ENV_ID, params=nominal, true_params=true_params, max_episode_steps=steps)


def step_metrics(traj: ev.Trajectory) -> dict[str, float]:
    """The table's step-test numbers, over ``WINDOW`` s after the step."""
    return {
        "rms_acc": ev.rms_acceleration_error(traj, STEP_START, WINDOW),
        "peak_acc": ev.peak_acceleration_error(traj, STEP_START, WINDOW),
        "final_vel": ev.final_velocity_error(traj, STEP_START, WINDOW),
        "peak_pos": ev.peak_position_error(traj, STEP_START, WINDOW),
        "moved": float(np.max(np.abs(traj["payload_pos"] - traj.extras["initial_info"]["payload_pos"]))),
        "ringing_early": ringing(traj, STEP_START, 0.5 * WINDOW),
        "ringing_late": ringing(traj, STEP_START + 0.5 * WINDOW, 0.5 * WINDOW),
        "terminated": traj.termination_reason or "",
    }


def ringing(traj: ev.Trajectory, start: float, duration: float) -> float:
    """RMS of the acceleration error about a quadratic fit over the window, m/s^2: the oscillation (cable modes,
    or a loop going unstable) without the slowly varying error of a stable response; NaN if the episode ended."""
    m = traj.window(start, duration)
    if m.sum() < 0.9 * duration * traj.time.size / max(traj.time[-1], 1e-9):
        return float("nan")
    t, e = traj.time[m], traj.acc_error[m]
    return float(np.sqrt(np.mean((e - np.polyval(np.polyfit(t, e, 2), t)) ** 2)))


def step_rollout(env: gym.Env, policy: Any, amplitude: float, seed: int) -> ev.Trajectory:
    steps = round((STEP_START + WINDOW + 0.1) * env.unwrapped.params.sample_rate)
    return ev.rollout(env, policy, seed=seed, options={"scenario": sc.step(amplitude)}, max_steps=steps)


def static_friction(env: gym.Env, policy: Any, seed: int) -> float:
    steps = int(RAMP_SECONDS * env.unwrapped.params.sample_rate)
    traj = ev.rollout(env, policy, seed=seed, options={"scenario": sc.ramp(RAMP_RATE)}, max_steps=steps)
    return ev.apparent_static_friction(traj)


def controllers(env: gym.Env, gains: PIGains) -> dict[str, Any]:
    return {
        "passive": PassiveController(env),
        "PI": PIController(env, gains),
        "PI + fuzzy": PaperController(env, gains),
        "oracle": OracleController(env),
    }


def stability(m: dict[str, Any]) -> str:
    """Classify a simulated step response: ``"unstable"`` if the episode ended early (a slack cable: the loop's
    oscillation grew until the cable let go) or the ringing did not decay from the first to the second half of the
    window; ``"stable"`` if it decayed to under 30%; ``"marginal"`` in between (lightly damped, near the critical
    gain)."""
    early, late = m["ringing_early"], m["ringing_late"]
    if m["terminated"] not in ("", "truncated") or not (np.isfinite(early) and np.isfinite(late)) or late >= early:
        return "unstable"
    return "stable" if late < 0.3 * early else "marginal"


def is_stable(m: dict[str, Any]) -> bool:
    return stability(m) == "stable"


def run(args: Args) -> dict[str, Any]:
    """Everything: returns the metrics (also written to ``metrics.json``) after writing figures and summary."""
    import matplotlib

    matplotlib.use("Agg")
    from tqdm import tqdm

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    nominal = PlantParams()
    env = make_env(nominal)
    progress = tqdm(total=8, desc="reproduce_paper", unit="part", disable=None)

    # --- section IV: the design ---
    design = design_pi(nominal)
    design_unfiltered = design_pi(nominal, filtered=False)
    gains = design.gains
    progress.update()

    # --- section VII: step tests ---
    ctrls = controllers(env, gains)
    trajs: dict[float, dict[str, ev.Trajectory]] = {}
    metrics: dict[str, Any] = {"steps": {}, "static_friction": {}, "robustness": {}}
    for amp in STEPS:
        trajs[amp] = {name: step_rollout(env, c, amp, args.seed) for name, c in ctrls.items()}
        metrics["steps"][str(amp)] = {name: step_metrics(t) for name, t in trajs[amp].items()}
    progress.update()
    for name, c in ctrls.items():
        metrics["static_friction"][name] = static_friction(env, c, args.seed)
    progress.update()
    _plot_steps(out, trajs)
    progress.update()

    # --- robustness: tuned on the nominal plant, run on altered plants ---
    plants = robust_plants(nominal)
    if args.quick:
        plants = dict(list(plants.items())[:2])
    for pname, true in plants.items():
        renv = make_env(nominal, true)
        row = {}
        for name, c in controllers(renv, gains).items():
            if name == "oracle":
                continue
            m = step_metrics(step_rollout(renv, c, 1.03, args.seed))
            m["stable"] = is_stable(m) if name != "passive" else True  # no feedback: nothing to destabilise
            m["static_friction"] = static_friction(renv, c, args.seed)
            row[name] = m
        metrics["robustness"][pname] = row
    progress.update()

    # --- section IV: gain sweep, linear and simulated ---
    sweep = _gain_sweep(out, nominal, design, design_unfiltered, args)
    metrics["gain_sweep"] = sweep
    progress.update()
    _plot_root_locus(out, nominal, design)
    _plot_fuzzy(out, env)
    progress.update()

    metrics["design"] = {
        "k2": gains.k2,
        "a": gains.a,
        "continuous_K_b": gains.continuous(nominal.sample_period),
        "paper_units": gains.paper_units(nominal),
        "critical_gain": design.critical_gain,
        "gain_margin": design.gain_margin,
        "positions": design.positions,
        "closed_loop_poles": [[float(z.real), float(z.imag)] for z in design.closed_loop_poles],
        "linear_step_error_rms": design.step_error_rms,
        "linear_passive_step_error_rms": design.passive_step_error_rms,
        "unfiltered_k2": design_unfiltered.gains.k2,
        "unfiltered_a": design_unfiltered.gains.a,
        "unfiltered_critical_gain_at_design_a": dsg.critical_gain(nominal, gains.a, filtered=False),
    }
    metrics["checks"] = checks(metrics)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, default=_json_default))
    (out / "summary.md").write_text(summary(metrics, args))
    progress.update()
    progress.close()
    return metrics


def _json_default(x: Any) -> Any:
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    return str(x)


def reduction(value: float, passive: float) -> float:
    """Reduction against passive, %."""
    return 100.0 * (1.0 - value / passive) if passive else float("nan")


def checks(m: dict[str, Any]) -> list[tuple[str, bool, str]]:
    """The issue's acceptance criteria, measured: (criterion, passed, measured)."""
    big, small = m["steps"]["1.03"], m["steps"]["0.286"]
    sf = m["static_friction"]
    r_acc = reduction(big["PI + fuzzy"]["rms_acc"], big["passive"]["rms_acc"])
    r_sf = reduction(sf["PI + fuzzy"], sf["passive"])
    out = [
        ("PI + fuzzy: RMS acceleration error after the 1.03 N step reduced >= 65% vs passive", r_acc >= 65.0, f"{r_acc:.1f}%"),
        (
            "0.286 N step: passive payload moves < 1 mm, controlled one moves",
            small["passive"]["moved"] < MOVE_LIMIT and small["PI + fuzzy"]["moved"] > 10 * MOVE_LIMIT,
            f"passive {1e3 * small['passive']['moved']:.3f} mm, PI + fuzzy {1e3 * small['PI + fuzzy']['moved']:.0f} mm",
        ),
        (
            "apparent static friction reduced >= 80% vs passive",
            r_sf >= 80.0,
            f"{sf['passive']:.3f} N -> {sf['PI + fuzzy']:.3f} N ({r_sf:.1f}%)",
        ),
    ]
    for amp, res in (("1.03", big), ("0.286", small)):
        fin, pas = res["PI + fuzzy"]["final_vel"], res["passive"]["final_vel"]
        pos, ppos = res["PI + fuzzy"]["peak_pos"], res["passive"]["peak_pos"]
        out.append(
            (
                f"{amp} N: velocity error finite, near zero (|final| <= 10% of passive); "
                "position error finite, small (peak <= 15% of passive)",
                bool(np.isfinite(fin) and abs(fin) <= 0.1 * abs(pas) and np.isfinite(pos) and pos <= 0.15 * ppos),
                f"final vel {fin:+.3f} m/s (passive {pas:+.3f}), peak pos {1e3 * pos:.0f} mm (passive {1e3 * ppos:.0f})",
            )
        )
    for pname, row in m["robustness"].items():
        ok = row["PI + fuzzy"]["stable"] and row["PI"]["stable"]
        r = reduction(row["PI + fuzzy"]["rms_acc"], row["passive"]["rms_acc"])
        out.append((f"{pname}: stable and clearly better than passive (>= 50%)", bool(ok and r >= 50.0), f"{r:.1f}%"))
    return out


# --- figures ---

STYLE = {"passive": ("tab:gray", "-"), "PI": ("tab:blue", "-"), "PI + fuzzy": ("tab:red", "-"), "oracle": ("k", ":")}


def _plot_steps(out: Path, trajs: dict[float, dict[str, ev.Trajectory]]) -> None:
    import matplotlib.pyplot as plt

    fig_no = 17
    for amp in STEPS:
        for qty, label, unit, scale in (
            ("acc_error", "acceleration error", "m/s$^2$", 1.0),
            ("vel_error", "velocity error", "m/s", 1.0),
            ("pos_error", "position error", "mm", 1e3),
        ):
            fig, ax = plt.subplots(figsize=(7, 3.6))
            for name in ("passive", "PI", "PI + fuzzy"):
                t = trajs[amp][name]
                color, ls = STYLE[name]
                ax.plot(t.time, getattr(t, qty) * scale, color=color, ls=ls, lw=1.2, label=name)
            ax.axvline(STEP_START, color="0.7", lw=0.8, ls="--")
            ax.set_xlabel("time (s)")
            ax.set_ylabel(f"{label} ({unit})")
            ax.set_title(f"Fig. {fig_no}: {label} against the ideal body, {amp} N step")
            ax.grid(alpha=0.3)
            ax.legend(loc="best", fontsize=8)
            fig.tight_layout()
            fig.savefig(out / f"fig{fig_no}_{qty.split('_')[0]}_{amp}N.png", dpi=120)
            plt.close(fig)
            fig_no += 1


def _gain_sweep(out: Path, p: PlantParams, design: Any, design_unf: Any, args: Args) -> dict[str, Any]:
    """Spectral radius of the closed loop over K2 (the design's zero ``a``), with and without the filter, at the
    checked stroke positions; and the simulated 1.03 N step at a few gains, marked stable / unstable."""
    import matplotlib.pyplot as plt

    a = design.gains.a
    k_design = design.gains.k2
    n = 40 if args.quick else 120
    ks = np.geomspace(k_design / 50, k_design * 8, n)
    radius = {f: dsg.gain_sweep(p, a, ks, filtered=f).max(axis=1) for f in (True, False)}
    crit = {f: dsg.critical_gain(p, a, filtered=f) for f in (True, False)}
    factors = [0.5, 1.0, 2.0, 4.0] if args.quick else [0.125, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0]
    env = make_env(p)
    sim: dict[str, list[dict[str, Any]]] = {"filtered": [], "unfiltered": []}
    for f in (True, False):
        for fac in factors:
            k = k_design * fac
            m = step_metrics(step_rollout(env, PIController(env, PIGains(k, a), filtered=f), 1.03, args.seed))
            sim["filtered" if f else "unfiltered"].append({"k2": k, "stable": stability(m), **m})

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for f, color in ((True, "tab:red"), (False, "tab:blue")):
        label = "with Butterworth filter" if f else "without filter"
        ax.semilogx(ks, radius[f], color=color, label=f"{label}: root locus (critical K2 = {crit[f]:.2g})")
        for row in sim["filtered" if f else "unfiltered"]:
            marker = {"stable": "o", "marginal": "^", "unstable": "x"}[row["stable"]]
            y = 1.0 + (0.02 if f else -0.02)
            ax.plot(row["k2"], y, marker, color=color, mfc="none", ms=7)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axvline(k_design, color="0.5", ls="--", lw=0.8)
    ax.text(k_design, ax.get_ylim()[0], " design K2", color="0.4", fontsize=8, va="bottom")
    ax.set_xlabel("K2 (N m per N of tension error)")
    ax.set_ylabel("largest closed-loop |z| over the stroke")
    ax.set_title(f"Gain sweep, zero a = {a:.2f}: markers: simulated 1.03 N step\n(o stable, ^ marginal, x unstable)")
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out / "gain_sweep.png", dpi=120)
    plt.close(fig)
    return {
        "a": a,
        "critical_gain_filtered": crit[True],
        "critical_gain_unfiltered": crit[False],
        "simulated": {
            key: [
                {"factor": fac, "k2": r["k2"], "stable": r["stable"], "rms_acc": r["rms_acc"]}
                for fac, r in zip(factors, rows, strict=True)
            ]
            for key, rows in sim.items()
        },
    }


def _plot_root_locus(out: Path, p: PlantParams, design: Any) -> None:
    import matplotlib.pyplot as plt

    a = design.gains.a
    ks = np.geomspace(design.gains.k2 / 100, design.critical_gain * 1.5, 300)
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    for ax, filtered in zip(axes, (False, True), strict=True):
        for z_pos, color in zip(design.positions, ("tab:blue", "tab:green", "tab:orange"), strict=True):
            pts = np.concatenate([dsg.closed_loop_poles(p, PIGains(k, a), z_pos, filtered) for k in ks])
            ax.plot(pts.real, pts.imag, ".", ms=1.5, color=color, label=f"z = {z_pos:+.2f} m")
            ol = dsg.open_loop(p, PIGains(1.0, a), z_pos, filtered)
            ax.plot(ol.poles.real, ol.poles.imag, "x", color=color, ms=6)
        cl = dsg.closed_loop_poles(p, design.gains, 0.0, filtered)
        ax.plot(cl.real, cl.imag, "o", mfc="none", color="k", ms=6, label="design K2, mid-stroke")
        th = np.linspace(0, 2 * np.pi, 400)
        ax.plot(np.cos(th), np.sin(th), "k", lw=0.7)
        ax.set_aspect("equal")
        ax.set_xlim(-1.3, 1.3)
        ax.set_ylim(-1.3, 1.3)
        ax.grid(alpha=0.3)
        ax.set_title(f"z-plane root locus, {'with' if filtered else 'without'} filter (a = {a:.2f})")
        ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(out / "root_locus.png", dpi=120)
    plt.close(fig)


def _plot_fuzzy(out: Path, env: gym.Env) -> None:
    import matplotlib.pyplot as plt

    from experiments.analysis import figure_15  # the one gain-surface figure, shared with the analysis command

    fz = FuzzyFrictionCompensator(env)
    s = fz.sets
    p = fz.params
    fig = figure_15(p)
    fig.savefig(out / "fig15_fuzzy_surface.png", dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(7, 7))
    vx = np.linspace(-3 * s.velocity_width, 3 * s.velocity_width, 400)
    for k, name in enumerate(("negative", "near zero", "positive")):
        axes[0].plot(1e3 * vx, s.velocity_membership(vx)[:, k], label=name)
    q = p.encoder_resolution * p.pulley_radius * p.sample_rate
    for c in (-1, 1):
        axes[0].axvline(1e3 * c * q, color="0.6", ls=":", lw=0.8)
    axes[0].set_xlabel("velocity (mm/s); dotted: one encoder count per sample")
    tx = np.linspace(-1.5 * s.torque_big * 1.5, 1.5 * s.torque_big * 1.5, 400)
    for k, name in enumerate(("NB", "NS", "ZE", "PS", "PB")):
        axes[1].plot(1e3 * tx, s.torque_membership(tx)[:, k], label=name)
    axes[1].set_xlabel("applied torque (mN m)")
    ux = fz.universe
    for k, name in enumerate(("NB", "NS", "ZE", "PS", "PB")):
        axes[2].plot(1e3 * ux, fz._out_mf[k], label=name)
    axes[2].set_xlabel("output torque (mN m)")
    for ax in axes:
        ax.legend(fontsize=7, ncol=5, loc="upper center")
        ax.set_ylim(0, 1.25)
        ax.grid(alpha=0.3)
    axes[0].set_title("Fig. 13: fuzzy membership functions (scaled from the nominal friction and encoder)")
    fig.tight_layout()
    fig.savefig(out / "fig13_memberships.png", dpi=120)
    plt.close(fig)


# --- summary ---


def summary(m: dict[str, Any], args: Args) -> str:
    d = m["design"]
    p = PlantParams()
    lines = [
        "# Reproduction of White and Xu, section VII (simulation)",
        "",
        f"Command: `python -m experiments.reproduce_paper{' --quick' if args.quick else ''} --seed {args.seed}`. "
        "Default plant (elastic cable, Tustin friction, 230 Hz, one-sample delay). Metrics over 1 s after the step "
        f"at t = {STEP_START} s; apparent static friction = external force when the payload first exceeds 1 mm/s under a "
        f"{RAMP_RATE} N/s ramp.",
        "",
        "## PI design (section IV: discrete root locus with the cable modes)",
        "",
        f"- C(z) = K2 (z - a) / (z (z - 1)) with **K2 = {d['k2']:.4g} N m/N, a = {d['a']:.3f}** "
        f"(C(s) = K (s + b)/s with K = {d['continuous_K_b'][0]:.4g} N m/N, b = {d['continuous_K_b'][1]:.4g} rad/s; "
        f"in the paper's servo-volt per gauge-volt units: {d['paper_units'][0]:.3g} e(n-1) - {d['paper_units'][1]:.3g} e(n-2)).",
        f"- Loop: C(z) x Butterworth(fs/20) x ZOH elastic model (servo lag included), checked at z = "
        f"{', '.join(f'{z:+.2f}' for z in d['positions'])} m. Critical gain {d['critical_gain']:.4g} N m/N; "
        f"design gain = critical / {d['gain_margin']:.0f} (6 dB gain margin); a chosen to minimise the linear model's "
        f"RMS tension error over 1 s after a force step ({d['linear_step_error_rms']:.3f} N/N against "
        f"{d['linear_passive_step_error_rms']:.3f} passive).",
        f"- Without the filter the critical gain at the same a is {d['unfiltered_critical_gain_at_design_a']:.3g} N m/N "
        f"(the filter widens the stable range {d['critical_gain'] / d['unfiltered_critical_gain_at_design_a']:.1f}x); "
        f"the best unfiltered design is K2 = {d['unfiltered_k2']:.3g}, a = {d['unfiltered_a']:.2f}.",
        "",
        "## Step disturbances (figures 17-22)",
        "",
        "| step | controller | RMS acc. error (m/s^2) | reduction | peak acc. error (m/s^2) | final vel. error (m/s) "
        "| peak pos. error (mm) | payload moved (mm) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for amp, res in m["steps"].items():
        pas = res["passive"]["rms_acc"]
        for name, r in res.items():
            lines.append(
                f"| {amp} N | {name} | {r['rms_acc']:.3f} | {reduction(r['rms_acc'], pas):.1f}% | {r['peak_acc']:.2f} | "
                f"{r['final_vel']:+.4f} | {1e3 * r['peak_pos']:.1f} | {1e3 * r['moved']:.2f} |"
            )
    sf = m["static_friction"]
    lines += ["", "## Apparent static friction (slow ramp)", "", "| controller | force to move (N) | reduction |"]
    lines += ["|---|---|---|"]
    for name, v in sf.items():
        lines.append(f"| {name} | {v:.3f} | {reduction(v, sf['passive']):.1f}% |")
    lines += [
        "",
        f"Breakaway at the payload on the nominal plant: {p.static_friction / p.pulley_radius:.3f} N.",
        "",
        "## Robustness (controller tuned on the nominal plant; 1.03 N step)",
        "",
        "| plant | controller | stable | RMS acc. error | reduction | static friction (N) |",
        "|---|---|---|---|---|---|",
    ]
    for pname, row in m["robustness"].items():
        pas = row["passive"]["rms_acc"]
        for name, r in row.items():
            lines.append(
                f"| {pname} | {name} | {'yes' if r['stable'] else 'NO'} | {r['rms_acc']:.3f} | "
                f"{reduction(r['rms_acc'], pas):.1f}% | {r['static_friction']:.3f} |"
            )
    gs = m["gain_sweep"]
    lines += [
        "",
        "## Gain sweep (section IV)",
        "",
        f"Zero a = {gs['a']:.3f}. Critical gain from the root locus: {gs['critical_gain_filtered']:.3g} N m/N with the "
        f"Butterworth filter, {gs['critical_gain_unfiltered']:.3g} without. Simulated 1.03 N step (stable: the cable "
        "ringing decays below 30% from the first to the second half second; unstable: it grows, or the cable goes slack):",
        "",
        "| K2 / design | K2 (N m/N) | filtered: response, RMS acc. error | unfiltered: response, RMS acc. error |",
        "|---|---|---|---|",
    ]
    for rf, ru in zip(gs["simulated"]["filtered"], gs["simulated"]["unfiltered"], strict=True):
        lines.append(
            f"| {rf['factor']:g} | {rf['k2']:.3g} | {rf['stable']}, {rf['rms_acc']:.3f} | {ru['stable']}, {ru['rms_acc']:.3f} |"
        )
    lines += ["", "## Acceptance checks (GitHub issue 3)", "", "| criterion | result | measured |", "|---|---|---|"]
    for name, ok, measured in m["checks"]:
        lines.append(f"| {name} | {'PASS' if ok else 'FAIL'} | {measured} |")
    lines += [
        "",
        "Figures: fig17-22 (step errors), fig15 (fuzzy gain surface), fig13 (membership functions), gain_sweep.png, "
        "root_locus.png.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    metrics = run(args)
    for name, ok, measured in metrics["checks"]:
        print(f"[{'PASS' if ok else 'FAIL'}] {name}: {measured}")
    print(f"wrote {args.out}/summary.md")
    return 0 if all(ok for _, ok, _ in metrics["checks"]) else 1


if __name__ == "__main__":
    sys.exit(run_cli(main))
