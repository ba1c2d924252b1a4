"""What every figure of the comparison, the robustness sweep and the docs shares, so that a person can read them:
few lines a panel, each with its own colour *and* line style, and limits that a broken controller cannot stretch.

    style = line_styles(names)                       # name -> {"color", "ls", "marker"}: distinct for up to 8 lines
    lo, hi, out = clipped_limits({name: values})     # the axis range of the well-behaved, and who falls outside
    plot_paired(rows, names, path)                   # the front page's figure: paired change against the paper

A controller outside the range is drawn at its edge, with a triangle and its true value written beside it, and the
figure says so: it is shown, not hidden, and it does not squash the others into a smear.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines import labels

__all__ = ["MAX_LINES", "clipped_limits", "line_styles", "plot_paired"]

#: lines a panel can hold and still be told apart (the story's controllers: more go to the tables)
MAX_LINES = 8
#: colour-blind-safe, well apart from each other (Okabe-Ito, then two dark greys): no two pastels side by side
_COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#8C564B", "#F0E442")
_LINESTYLES = ("-", "--", "-.", (0, (1, 1)), (0, (5, 1, 1, 1)), (0, (3, 1, 1, 1, 1, 1)))
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def line_styles(names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """name -> matplotlib keywords (``color``, ``ls``, ``marker``): passive black, the paper's controller a thick
    blue, the oracles grey and dotted (bounds, not controllers), every other one a colour, a line style and a marker
    of its own, so that two lines differ in at least two ways (and in print)."""
    out: dict[str, dict[str, Any]] = {}
    k = 0
    for name in names:
        if name == labels.PASSIVE:
            out[name] = {"color": "black", "ls": "-", "marker": "x", "lw": 1.2}
        elif name.startswith(labels.PAPER):
            out[name] = {"color": "#0072B2", "ls": "-", "marker": "o", "lw": 2.2}
        elif name.startswith("oracle"):
            dark = "cable" in name
            out[name] = {"color": "0.35" if dark else "0.6", "ls": ":" if dark else (0, (2, 2)), "marker": "", "lw": 1.4}
        else:
            k += 1
            out[name] = {"color": _COLORS[k % len(_COLORS)], "ls": _LINESTYLES[k % len(_LINESTYLES)],
                         "marker": _MARKERS[k % len(_MARKERS)], "lw": 1.4}  # fmt: skip
    return out


def clipped_limits(
    values: dict[str, Sequence[float]], margin: float = 0.08, reach: float = 1.5, never: Sequence[str] = (labels.PASSIVE,)
) -> tuple[float, float, list[str]]:
    """The axis limits ``(lo, hi)`` that show every controller whose values stay near the others', and the names of
    those that do not (drawn clipped at the edge).  A controller falls outside when its values lie more than
    ``reach`` times the spread of the others' beyond that range (the spread: their range's width, at least half their
    largest magnitude, so that a tight cluster does not push a merely worse controller off the scale): the rule is
    relative, so a sweep where every controller is bad is shown in full.  ``never``: names always shown in full (the
    reference, passive, whose reductions are 0 by definition)."""
    clean = {n: np.asarray([v for v in vs if math.isfinite(v)], dtype=float) for n, vs in values.items()}
    clean = {n: v for n, v in clean.items() if v.size}
    if not clean:
        return 0.0, 1.0, []
    outside: list[str] = []
    for name, v in clean.items():
        rest = [w for m, w in clean.items() if m != name and m not in outside]
        if not rest or name in never:
            continue
        allv = np.concatenate(rest)
        lo, hi = float(allv.min()), float(allv.max())
        width = max(hi - lo, 0.5 * max(abs(lo), abs(hi)), 1e-12)
        if v.min() < lo - reach * width or v.max() > hi + reach * width:
            outside.append(name)
    keep = np.concatenate([v for n, v in clean.items() if n not in outside] or list(clean.values()))
    lo, hi = float(keep.min()), float(keep.max())
    pad = margin * max(hi - lo, 1e-9)
    return lo - pad, hi + pad, outside


#: the front page's three criteria: (key of the paired dict, title, scale, unit)
PAIRED_PANELS = (
    ("acc", "RMS acceleration error", 100.0, "%"),
    ("friction", "apparent static friction", 1.0, " N"),
    ("position", "peak position error", 100.0, "%"),
)


def plot_paired(rows: list[dict[str, Any]], names: Sequence[str], path: Path, reference: str = labels.PAPER) -> Path:
    """The front page's figure: for each controller of ``names`` (the story's; the reference left out), its paired
    change against ``reference`` on the same cases, as a point with its 95% interval over rigs, one panel per
    criterion of "better than the paper" (RMS acceleration error, apparent static friction, peak position error).
    Left of zero is better; a controller far outside the others' range is drawn at the edge with its value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gc_env.protocol import suites

    paired = suites.paired_differences(rows, reference, [n for n in names if n != reference])
    kinds = {r["controller"]: str(r.get("kind", "")) for r in rows}
    shown = [n for n in names if n in paired]
    rigs = len({r["plant"] for r in rows})
    cases = len({(r["case"], r["plant"]) for r in rows})
    fig, axes = plt.subplots(1, 3, figsize=(13, 0.42 * len(shown) + 1.9), sharey=True)
    for ax, (key, title, scale, unit) in zip(axes, PAIRED_PANELS, strict=True):
        stats = {n: paired[n][key] for n in shown}
        # here passive is a controller like the others (the reference is the paper's): clipped if it is far out
        lo, hi, outside = clipped_limits({n: [scale * s.mean, scale * s.lo, scale * s.hi] for n, s in stats.items()}, never=())
        lo, hi = min(lo, 0.0), max(hi, 0.0)
        pad = 0.06 * (hi - lo)
        lo, hi = lo - pad, hi + pad
        ax.axvspan(lo, 0, color="#009E73", alpha=0.07, lw=0)
        ax.axvline(0, color="k", lw=0.8)
        for i, name in enumerate(shown):
            st = stats[name]
            color = (
                "0.5"
                if name.startswith("oracle")
                else "black"
                if name == labels.PASSIVE
                else "#D55E00"
                if "agent" in kinds.get(name, "")
                else "#0072B2"
            )
            m = scale * st.mean
            if not math.isfinite(m):
                ax.text(0, i, " n/a", va="center", fontsize=8)
                continue
            if name in outside or not lo <= m <= hi:
                edge = hi if m > hi else lo
                ax.plot([edge], [i], marker=">" if m > hi else "<", color=color, ms=9, clip_on=False)
                value = f"{m:+.0f}{unit}" if unit == "%" else f"{m:+.3f}{unit}"
                ax.text(edge - 0.03 * (hi - lo) if m > hi else edge + 0.03 * (hi - lo), i, f"{value} (off scale)",
                        ha="right" if m > hi else "left", va="center", fontsize=7, color="0.25",
                        bbox={"facecolor": "white", "edgecolor": "none", "pad": 1})  # fmt: skip
                continue
            err = None
            if st.has_interval:
                err = [[m - scale * st.lo], [scale * st.hi - m]]
            ax.errorbar([m], [i], xerr=err, fmt="o", color=color, ms=5, capsize=3, lw=1.6)
        ax.set_xlim(lo, hi)
        ax.set_title(f"{title} vs the paper's\n(paired, {unit.strip() or 'N'}; left of 0: better)", fontsize=9)
        ax.grid(axis="x", alpha=0.3)
        ax.tick_params(axis="x", labelsize=8)
    axes[0].set_yticks(range(len(shown)), shown, fontsize=8)
    for label in axes[0].get_yticklabels():  # the recommended agent: the one a newcomer is told to use
        if label.get_text() == "sac_recommended":
            label.set_fontweight("bold")
    axes[0].invert_yaxis()
    fig.suptitle(f"Change against the paper's controller on the same cases: mean and 95% interval over rigs "
                 f"({cases} cases on {rigs} rigs)\nblue: classical, orange: learned residual agents, grey: oracles, "
                 "bounds that know the true state)", fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
