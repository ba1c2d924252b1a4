"""The comparison never overwrites results silently, and its terminal output names the agents a newcomer cares
about and what it left out (experiments.compare: selection_tag, output_folders, headline_names, takeaway)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

pytest.importorskip("torch")

from experiments import compare


def _write(folder: Path, names: list[str]) -> None:
    folder.mkdir(parents=True)
    with open(folder / "results.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["case", "controller"])
        w.writeheader()
        w.writerows({"case": "c", "controller": n} for n in names)


def test_a_run_of_other_controllers_gets_its_own_folder() -> None:
    main = compare.main_job_names()
    assert compare.selection_tag(main) is None
    assert compare.selection_tag(main[:5]) == "selection"
    assert compare.selection_tag(main + ["my_agent"], Path("my_agents")) == "my_agents"
    assert compare.selection_tag(main, suite_seed=123456) == "seed123456"
    outs = compare.output_folders(["validation", "test"], main[:5], None, Path("results/compare"), "my_agents", False)
    assert outs == {"validation": Path("results/compare/my_agents/validation"), "test": Path("results/compare/my_agents/test")}


def test_results_of_other_controllers_are_not_overwritten_without_force(tmp_path: Path) -> None:
    _write(tmp_path / "test", ["passive", "PI + fuzzy (paper)", "sac_recommended"])
    with pytest.raises(ValueError, match=r"other controllers.*not in this run: sac_recommended.*--force"):
        compare.output_folders(["test"], ["passive", "PI + fuzzy (paper)", "my_agent"], None, tmp_path, None, False)
    assert compare.output_folders(["test"], ["x"], None, tmp_path, None, True) == {"test": tmp_path / "test"}
    same = ["passive", "PI + fuzzy (paper)", "sac_recommended"]
    assert compare.output_folders(["test"], same, None, tmp_path, None, False) == {"test": tmp_path / "test"}
    _write(tmp_path / "quick", ["a"])  # the smoke folder is the quick run's own: replaced
    assert compare.output_folders(["quick"], ["b"], None, tmp_path, None, False) == {"quick": tmp_path / "quick"}


def test_the_terminal_shows_the_recommended_and_the_users_agents_and_what_it_left_out(tmp_path: Path) -> None:
    res = compare.run(["quick"], agents=["sac_recommended", "tqc_residual"], out=tmp_path, plots=False, progress=False)
    quick = res["quick"]
    assert "sac_recommended" in quick.shown and "tqc_residual" in quick.shown
    text = quick.text
    assert "sac_recommended" in text and "tqc_residual" in text
    left = [n for n in quick.summary if n not in quick.shown]
    assert left and f"left out here: {len(left)} of {len(quick.summary)} controllers" in text
    assert f"{tmp_path}/summary.md" in text
    assert "-0.0" not in text and "[0.0, 0.0]" not in text  # passive is the reference, not a "-0.0% [0.0, 0.0]" row
    for line in text.splitlines():  # a verdict's "no" says why
        if line.rstrip().endswith(" no"):
            pytest.fail(f"a verdict without a reason: {line}")
    v = quick.verdict("sac_recommended")
    assert not v.better and v.reasons  # three rigs: no intervals, and the verdict says so


def test_the_offset_table_says_never_at_rest_not_a_drift_of_zero() -> None:
    inf, nan = float("inf"), float("nan")
    rows = [{"controller": "stuck", "group": "offset", "plant": "nominal", "settle_time": inf, "rest_drift": nan, "met": 0},
            {"controller": "ok", "group": "offset", "plant": "nominal", "settle_time": 0.5, "rest_drift": 0.002, "met": 1},
            {"controller": "ok", "group": "offset", "plant": "held-out #1", "settle_time": inf, "rest_drift": nan,
             "met": 0}]  # fmt: skip
    table = compare.offsets_table(rows)
    assert "| stuck | 0 of 1 on 1 rigs | never | never | none: never back at rest |" in table
    assert "| ok | 1 of 2 on 2 rigs | never | never | 2.0 (over the 1 of 2 cases back at rest) |" in table


def test_the_main_job_is_recognised_as_the_main_job() -> None:
    """``main_job_names`` (what the main job's folder holds, named without loading an agent) is the main job's
    own list of controllers, so that ``python -m experiments.compare`` writes to results/compare/<suite>."""
    from experiments import compare

    names = [e.name for e in compare.controllers()]
    assert compare.main_job_names() == names
    assert compare.selection_tag(names) is None and compare.selection_tag(names[:-1]) == "selection"
