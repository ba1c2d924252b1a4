"""Tools write under the current directory, never into the installed package (tests/test_wheel.py runs one from a
built wheel; these check the tools whose output is a file the checkout ships)."""

from __future__ import annotations

from pathlib import Path

import pytest


def test_the_golden_trajectory_is_written_under_the_current_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from baselines import golden

    before = golden.GOLDEN_PATH.read_bytes()
    monkeypatch.chdir(tmp_path)
    golden.main([])
    assert (tmp_path / "tests" / "data" / "paper_controller_golden.npz").is_file()
    assert golden.GOLDEN_PATH.read_bytes() == before


def test_the_pointer_to_the_learning_curves_works_for_a_wheel_user() -> None:
    """A wheel has no docs/ folder: the comparison's pointer to the agent study's learning curves says the file is
    in the source repository, and how to make it."""
    from experiments.compare import STUDY_CURVES

    assert "docs/studies/algorithms/" in STUDY_CURVES and "source repository" in STUDY_CURVES
    assert "python -m agents.study report algorithms" in STUDY_CURVES
