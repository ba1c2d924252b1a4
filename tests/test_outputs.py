"""Tools write under the current directory, never into the installed package (tests/test_wheel.py runs one from a
built wheel; these check the tools whose output is a file the checkout ships)."""

from __future__ import annotations

from pathlib import Path

import pytest


def test_the_golden_trajectory_is_written_under_the_current_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from baselines import golden

    before = golden.GOLDEN_PATH.read_bytes()
    monkeypatch.chdir(tmp_path)
    golden.main([])
    assert (tmp_path / "tests" / "data" / "paper_controller_golden.npz").is_file()
    assert golden.GOLDEN_PATH.read_bytes() == before
