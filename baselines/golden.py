"""The golden trajectory of :class:`baselines.PaperController` kept in ``tests/data/paper_controller_golden.npz``.

A balanced push on the default plant (+0.286 N for 0.3 s, then -0.286 N for 0.3 s, then rest, seed 0, 3 s): the
payload breaks away from rest, moves, is stopped and settles, so the filter, the PI, the fuzzy compensator and the
offset adaptation all act.  ``tests/test_baselines.py`` replays it and compares with a stated tolerance.

Regenerate (only after an intended change of the controller or the plant, and say so in the commit):

    python -m baselines.golden            # writes tests/data/paper_controller_golden.npz (under the current folder)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import gc_env  # noqa: F401  (registers the envs)
from gc_env.cli import run_cli
from gc_env.constants import BASE_ENV_ID
from gc_env.sim import scenarios as sc

from .paper import PaperController

__all__ = ["GOLDEN_PATH", "GOLDEN_SEED", "GOLDEN_STEPS", "golden_scenario", "golden_trajectory"]

GOLDEN_PATH = Path(__file__).resolve().parent.parent / "tests" / "data" / "paper_controller_golden.npz"
GOLDEN_SEED = 0
GOLDEN_STEPS = 690  # 3 s at 230 Hz


def golden_scenario() -> sc.Scenario:
    return sc.step(0.286, start=0.1, duration=0.3) + sc.step(-0.286, start=0.4, duration=0.3, initial_position=-1.2)


def golden_trajectory(steps: int = GOLDEN_STEPS, seed: int = GOLDEN_SEED) -> dict[str, np.ndarray]:
    """Run the paper's controller on the golden scenario; arrays per control step."""
    env = gym.make(BASE_ENV_ID, scenario=golden_scenario(), max_episode_steps=steps + 10)
    ctrl = PaperController(env)
    obs, _ = env.reset(seed=seed)
    rows: dict[str, list] = {"observation": [], "action": [], "internal_state": [], "payload_pos": [], "payload_acc": []}
    start = True
    for _ in range(steps):
        action, _ = ctrl.predict(obs, episode_start=np.array([start]))
        start = False
        rows["observation"].append(obs)
        rows["action"].append(action)
        rows["internal_state"].append(ctrl.internal_state()[0])
        obs, _, terminated, truncated, info = env.step(action)
        rows["payload_pos"].append(info["payload_pos"])
        rows["payload_acc"].append(info["payload_acc"])
        if terminated or truncated:
            break
    out = {k: np.asarray(v) for k, v in rows.items()}
    out["offset_transfers"] = ctrl.adapter.transfers.copy()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m baselines.golden", description="Regenerate the PaperController golden trajectory."
    )
    # relative to the current directory (run from the checkout's root): an installed package never writes into itself
    parser.add_argument("--out", type=Path, default=Path("tests/data/paper_controller_golden.npz"))
    args = parser.parse_args(argv)
    data = golden_trajectory()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **data)
    print(f"wrote {args.out}: {len(data['action'])} steps, {int(data['offset_transfers'][0])} offset transfers")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
