"""The reward-saturation diagnostic: the share of squared acceleration error the bounded reward barely sees."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from experiments import saturation
from gc_env import RewardWeights
from gc_env.protocol import evaluation as ev
from gc_env.sim.dynamics import INFO_KEYS


def _traj(acc_error: np.ndarray, vel_error: np.ndarray | None = None) -> ev.Trajectory:
    n = len(acc_error)
    info = {k: np.zeros(n) for k in INFO_KEYS}
    info["payload_acc"] = np.asarray(acc_error, dtype=float)
    if vel_error is not None:
        info["payload_vel"] = np.asarray(vel_error, dtype=float)
    return ev.Trajectory(
        time=(np.arange(n) + 1) / 230.0, observation=np.zeros((n, 5)), action=np.zeros((n, 1)), reward=np.zeros(n), info=info
    )


ACC_ONLY = RewardWeights(velocity=0.0, position=0.0, acceleration_scale=0.25)


def test_share_by_hand() -> None:
    # c = (e / 0.25)^2: 0.1 -> 0.16 (r = -0.14), 2.0 -> 64 (r = -0.985), -1.0 -> 16 (r = -0.94)
    traj = _traj(np.array([0.1, 2.0, -1.0]))
    assert ev.saturated_error_share(traj, ACC_ONLY, 0.9) == pytest.approx(5.0 / 5.01, rel=1e-12)
    # at -0.95 only the 2 m/s^2 sample counts
    assert ev.saturated_error_share(traj, ACC_ONLY, 0.95) == pytest.approx(4.0 / 5.01, rel=1e-12)
    # a wider scale sees them all: c = (2 / 4)^2 = 0.25, r = -0.2
    assert ev.saturated_error_share(traj, RewardWeights(velocity=0, position=0, acceleration_scale=4.0)) == 0.0


def test_other_terms_saturate_the_reward_too() -> None:
    # a small acceleration error on a sample whose velocity error already saturates the reward counts as unseen
    traj = _traj(np.array([0.1, 0.1]), vel_error=np.array([0.0, 1.0]))
    w = RewardWeights(velocity=1.0, position=0.0, acceleration_scale=0.25, velocity_scale=0.1)
    assert ev.saturated_error_share(traj, w) == pytest.approx(0.5)


def test_window_and_edge_cases() -> None:
    traj = _traj(np.array([2.0, 0.1, 0.1]))
    assert ev.saturated_error_share(traj, ACC_ONLY, start=1.5 / 230.0) == 0.0  # the window leaves out the first
    assert math.isnan(ev.saturated_error_share(_traj(np.zeros(3)), ACC_ONLY))
    with pytest.raises(ValueError, match="level"):
        ev.saturated_error_share(traj, ACC_ONLY, level=1.0)


def test_threshold_error_is_where_the_reward_reaches_the_level() -> None:
    w = RewardWeights(acceleration=2.0, velocity=0.0, position=0.0, acceleration_scale=0.5)
    e = saturation.threshold_error(w, 0.9)
    from gc_env.sim.reward import reward

    assert float(reward(e, 0.0, 0.0, 0.0, w)) == pytest.approx(-0.9, rel=1e-12)
    assert saturation.threshold_error(RewardWeights(acceleration=0.0), 0.9) == math.inf


def test_quick_run_prints_and_writes_the_table(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert saturation.main(["--quick", "--agents", "sac_recommended", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| PI + fuzzy (paper) | 0.25 | 0.75 |" in out
    assert "| sac_recommended | 0.25 | 0.75 |" in out
    table = (tmp_path / "table.md").read_text()
    assert table.startswith("Written by `python -m experiments.saturation --quick --agents sac_recommended --out")
    assert "| sac_recommended | 0.25 | 0.75 |" in table


def test_bad_level_is_a_usage_error() -> None:
    with pytest.raises(SystemExit) as exc:
        saturation.main(["--level", "1.5"])
    assert exc.value.code == 2
