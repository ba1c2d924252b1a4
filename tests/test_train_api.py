"""agents.train from Python: ``agents.train(seed=...)`` trains as the command does and returns the agent, loaded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")


def test_a_bad_field_is_refused_before_anything_runs(tmp_path: Path) -> None:
    import agents

    with pytest.raises(ValueError, match=r"not fields of agents\.train\.Args"):
        agents.train(seed=0, timestep=10, save_dir=str(tmp_path))
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_train_returns_the_trained_agent(tmp_path: Path) -> None:
    import agents

    agent = agents.train(seed=0, timesteps=300, eval_freq=0, checkpoint_freq=0, keep="final", progress=False,
                         save_as="tiny", save_dir=str(tmp_path), run_root=str(tmp_path))  # fmt: skip
    assert agent.name == "tiny" and (tmp_path / "tiny.pt").is_file()
    assert f"--save-dir {tmp_path}" in agent.meta["command"]  # the command reproduces where it went
    assert Path(agent.meta["run_dir"]).is_dir()
    obs, _ = agent.make_env().reset(seed=0)
    action, _ = agent.predict(obs, deterministic=True)
    assert action.shape == (1,) and np.all(np.abs(action) <= 1)
    again = agents.load_pretrained("tiny", tmp_path)
    assert np.array_equal(again.predict(obs, deterministic=True)[0], action)
