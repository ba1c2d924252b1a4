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


def test_the_pointer_to_the_learning_curves_works_for_a_wheel_user() -> None:
    """A wheel has no docs/ folder: the comparison's pointer to the agent study's learning curves says the file is
    in the source repository, and how to make it."""
    import re
    import shlex

    from agents import study
    from experiments.compare import STUDY_CURVES

    # the file it names is in this checkout (the source repository) ...
    folder = re.search(r"(docs/[\w/]+/)", STUDY_CURVES).group(1)
    name = re.search(r"(\w+\.png)", STUDY_CURVES).group(1)
    assert (Path(__file__).resolve().parent.parent / folder / name).is_file(), (folder, name)
    # ... and the command it gives to make it is one the study's command line accepts
    command = shlex.split(re.search(r"`(python -m agents\.study [^`]+)`", STUDY_CURVES).group(1))[3:]
    with pytest.raises(SystemExit) as done:
        study.main([*command, "--help"])
    assert done.value.code == 0
