"""Every figure the comparison, the robustness sweep and the docs draw is rendered here, at a size a page can show
and with content (not a blank canvas); the limits a broken controller would stretch are held by the others."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")
pytest.importorskip("torch")

from experiments import figures
from gc_env.protocol.suites import Stat


def _check_png(path: Path, min_px: tuple[int, int] = (500, 250), max_px: tuple[int, int] = (2600, 2600)) -> None:
    """The image exists, is of a readable size, and is not blank: many pixels differ from the background and it
    has more than a handful of colours."""
    import matplotlib.image as mpimg

    img = mpimg.imread(path)
    h, w = img.shape[:2]
    assert min_px[0] <= w <= max_px[0] and min_px[1] <= h <= max_px[1], (path.name, w, h)
    rgb = img[..., :3].reshape(-1, 3)
    background = np.median(rgb, axis=0)
    ink = np.abs(rgb - background).sum(axis=1) > 0.1
    assert ink.mean() > 0.02, f"{path.name} is nearly blank ({ink.mean():.3f} of the pixels drawn)"
    assert len(np.unique((rgb * 255).astype(np.uint8), axis=0)) > 20, f"{path.name} has almost no colours"


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory):
    """One quick comparison (the recommended agent among the controllers), its figures written."""
    from experiments import compare

    out = tmp_path_factory.mktemp("quick")
    return compare.run(["quick"], out=out, progress=False)["quick"]


def test_the_comparisons_figures_render(quick) -> None:
    pngs = sorted(quick.out.glob("*.png"))
    assert {p.name for p in pngs} >= {"bars.png", "step_p1.03.png", "step_p0.286.png"}
    for p in pngs:
        _check_png(p)


def test_the_front_page_figure_renders(quick, tmp_path: Path) -> None:
    path = figures.plot_paired(quick.rows, quick.shown, tmp_path / "paired.png")
    _check_png(path)


def test_a_panel_holds_at_most_eight_lines_each_its_own_style() -> None:
    from experiments import compare

    names = ["passive", "PI", "PI + fuzzy (paper)", "a", "b", "c", "d", "e", "f", "g", "sac_recommended", "oracle",
             "oracle + cable damping"]  # fmt: skip
    lines = compare.figure_lines(names)
    assert len(lines) == figures.MAX_LINES
    assert {"passive", "PI + fuzzy (paper)", "sac_recommended", "oracle"} <= set(lines)
    style = figures.line_styles(lines)
    pairs = {(s["color"], str(s["ls"])) for s in style.values()}
    assert len(pairs) == len(lines)  # no two lines alike in both colour and style


def test_a_broken_controller_is_clipped_not_allowed_to_squash_the_rest() -> None:
    lo, hi, outside = figures.clipped_limits({"a": [60.0, 72.0], "b": [55.0, 75.0], "c": [50.0, 70.0], "broken": [-275.0]})
    assert outside == ["broken"]
    assert 40 < lo < 55 and 75 < hi < 90
    lo, hi, outside = figures.clipped_limits({"a": [-200.0, 10.0], "b": [-150.0, 20.0]})  # all bad: shown in full
    assert outside == [] and lo < -200 and hi > 20
    lo, hi, outside = figures.clipped_limits({"passive": [0.0], "a": [70.0, 88.0], "b": [72.0, 80.0]})
    assert outside == [] and lo < 0  # the reference of a reduction (0 by definition) is never clipped


def _points(axis: str, values: list[float], names: list[str]) -> list[dict]:
    rows = []
    for k, name in enumerate(names):
        for v in values:
            m = -2.75 if name == "sac_scratch" else 0.7 - 0.05 * k - 0.1 * abs(math.log(v))
            rows.append({"axis": axis, "value": v, "controller": name, "kind": "classical", "acc_reduction": m,
                         "acc_lo": m - 0.03, "acc_hi": m + 0.03})  # fmt: skip
    return rows


def test_the_robustness_figures_render(tmp_path: Path) -> None:
    from experiments import robustness as rb

    axes = tuple(a for a in rb.AXES if a.name in ("static_friction", "cable_stiffness"))
    names = ["passive", "PI + fuzzy (paper)", "sac_recommended", "sac_scratch"] + [f"agent{k}" for k in range(12)]
    points = [p for a in axes for p in _points(a.name, sorted(set(a.values)), names)]
    shown = rb.figure_controllers(points)
    assert len(shown) <= figures.MAX_LINES and "sac_recommended" in shown
    for path in rb.plot_axes(points, axes, tmp_path, keep=("sac_scratch",)):
        _check_png(path)
    scores = [{"axis": a.name, "controller": n, "score": (k % 4) / 3, "passing": k % 4, "values": 3}
              for a in axes for k, n in enumerate(names)]  # fmt: skip
    _check_png(rb.plot_heatmap(scores, tmp_path, quick=True))


def test_the_step_hierarchy_renders(tmp_path: Path) -> None:
    from experiments import docs

    levels = [("passive", "classical", Stat(0.0, 0.0, 0.0, 30, 10)),
              ("PI + fuzzy (paper)", "classical", Stat(0.7, 0.68, 0.72, 30, 10)),
              (docs.OPTIMUM, "bound: the rig", Stat(0.9, 0.88, 0.92, 30, 10))]  # fmt: skip
    _check_png(docs.plot_step_levels(levels, tmp_path / "levels.png"), min_px=(500, 150))
