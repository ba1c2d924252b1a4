"""Tools write under the current directory, never into the installed package (tests/test_wheel.py runs one from a
built wheel; these check the tools whose output is a file the checkout ships)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest


def test_learning_curves_are_written_under_the_current_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from agents import curves
    from agents.pretrained import PRETRAINED_DIR

    runs = tmp_path / "runs"
    (runs / "a").mkdir(parents=True)
    meta = {
        "env_id": "gc_env/ResidualGravityCompensation-v0", "env_kwargs": {}, "algo": "sac", "seed": 0, "timesteps": 100,
        "wall_time_s": 1.0, "command": "python -m agents.train",
        "learning_curve": {"timesteps": [50, 100], "mean_reward": [-3.0, -2.0]},
    }  # fmt: skip
    (runs / "a" / "meta.json").write_text(json.dumps(meta))
    shipped = PRETRAINED_DIR / "learning_curves.json"
    before = shipped.read_bytes() if shipped.exists() else None
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert curves.main([str(runs)]) == 0
    written = json.loads((work / "agents" / "pretrained" / "learning_curves.json").read_text())
    assert [len(v) for v in written.values()] == [1]
    assert (shipped.read_bytes() if shipped.exists() else None) == before


def test_the_golden_trajectory_is_written_under_the_current_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from baselines import golden

    before = golden.GOLDEN_PATH.read_bytes()
    monkeypatch.chdir(tmp_path)
    golden.main([])
    assert (tmp_path / "tests" / "data" / "paper_controller_golden.npz").is_file()
    assert golden.GOLDEN_PATH.read_bytes() == before
