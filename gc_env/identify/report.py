"""The report of a fit: ``report.md`` (the estimates with their intervals, the fields kept, the held-back segments'
residuals, warnings), ``estimates.csv`` and ``held_back.png`` (recorded against simulated tension and encoder
travel on the segments the fit did not see).  The numbers are the fit's (:class:`gc_env.identify.fit.Fit`); this
module only lays them out."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .fit import INTERVALS_NOTE, Fit
from .log import Log
from .simulate import simulate_outputs

__all__ = ["write_report"]


def _held_back_traces(fit: Fit, log: Log) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """(time, recorded tension, simulated tension, recorded encoder travel, simulated travel) of each held-back
    segment, the tension in N through the fitted gauge calibration, the travel in counts from the segment's start."""
    p = fit.params
    a0 = fit.segments[0][0]
    tension, angle, _ = simulate_outputs([p], log, [(a0, len(log))], np.array([fit.heights[0]]))
    res = p.encoder_resolution
    out = []
    for i in fit.held_back:
        a, b = fit.segments[i]
        k = np.arange(a, b)
        recorded = (log.gauge_V[k] - p.gauge_offset) / p.gauge_gain
        enc = log.encoder_counts[k] - log.encoder_counts[a]
        sim_enc = (angle[0, k] - angle[0, a]) / res
        out.append((log.time[k], recorded, tension[0, k], enc, sim_enc))
    return out


def write_report(fit: Fit, log: Log, directory: str | Path, command: str = "") -> list[Path]:
    """``report.md`` (estimates, the fields kept, the check on the held-back segments, warnings),
    ``estimates.csv`` and ``held_back.png`` (recorded against simulated tension and encoder) into ``directory``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    path = out / "estimates.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["field", "value", "unit", "stderr", "lo95", "hi95", "method"])
        for e in fit.estimates:
            w.writerow([e.name, repr(e.value), e.unit, repr(e.stderr), repr(e.lo), repr(e.hi), e.method])
    written.append(path)
    traces = _held_back_traces(fit, log)
    if traces:
        fig, axes = plt.subplots(2, len(traces), figsize=(3.2 * len(traces), 5.0), squeeze=False, sharey="row")
        for j, (t, rec, sim, enc, sim_enc) in enumerate(traces):
            axes[0, j].plot(t, rec, lw=0.7, label="recorded")
            axes[0, j].plot(t, sim, lw=0.7, label="simulated")
            axes[1, j].plot(t, enc, lw=0.8, label="recorded")
            axes[1, j].plot(t, sim_enc, lw=0.8, label="simulated")
            axes[1, j].set_xlabel("time, s")
        axes[0, 0].set_ylabel("payload cable tension, N")
        axes[1, 0].set_ylabel("encoder travel, counts")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle("held-back segments: recorded against the fitted rig's simulation", fontsize=9)
        fig.tight_layout()
        path = out / "held_back.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    p = fit.params
    lines = [
        "# Identification report",
        "",
        f"Written by `{command}`." if command else "",
        "",
        f"Log: {len(log)} samples ({len(log) / p.sample_rate:.1f} s at {p.sample_rate:g} Hz), {len(fit.segments)} "
        f"segments from rest, {len(fit.held_back)} held back (segments {', '.join(str(i) for i in fit.held_back)}). "
        f"Fit: {fit.seconds:.1f} s.",
        "",
        "## Estimates",
        "",
        "| field | value | unit | standard error | 95% interval | from |",
        "|---|---|---|---|---|---|",
    ]
    for e in fit.estimates:
        lines.append(f"| {e.name} | {e.value:.5g} | {e.unit} | {e.stderr:.2g} | [{e.lo:.5g}, {e.hi:.5g}] | {e.method} |")
    lines += [
        "",
        INTERVALS_NOTE,
        "",
        "## Kept at their known values",
        "",
        "The log cannot determine these; they are `--params`'s (default: Table 2): "
        + ", ".join(f"`{k}`" for k in fit.kept)
        + ".",
        "",
        "## Held-back segments",
        "",
        f"- gauge: {fit.holdout_gauge_rms * 1e3:.2f} mV RMS recorded minus simulated "
        f"({fit.holdout_gauge_rms / p.gauge_gain:.4f} N), against {fit.expected_gauge_rms * 1e3:.2f} mV of noise and "
        f"quantisation ({fit.holdout_gauge_rms / fit.expected_gauge_rms:.1f}x);",
        f"- encoder: {fit.holdout_encoder_rms:.1f} counts RMS (travel from each segment's start).",
        "",
    ]
    if traces:
        lines += ["![held-back segments](held_back.png)", ""]
    lines += ["## Warnings", ""] + ([f"- {w}" for w in fit.warnings] or ["None."]) + [""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    written.append(path)
    return written
