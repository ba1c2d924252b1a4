"""Ship a finished training run as a pretrained agent (weights-only ``.pt`` + metadata ``.json``).

    python -m agents.ship runs/ResidualGravityCompensation-v0_sac_s3_<time> my_agent

Loads the run's ``model.zip`` (a Stable-Baselines3 archive with pickled objects: only for runs you made yourself)
and writes ``agents/pretrained/<name>.{pt,json}`` with the run's ``meta.json``, exactly as ``--save-as`` would have.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from agents.pretrained import PRETRAINED_DIR, check_agent_name, save_pretrained

__all__ = ["main", "ship"]


def ship(run_dir: Path, name: str, directory: Path = PRETRAINED_DIR, best: bool = False, force: bool = False) -> Path:
    """Write the run's final model (``best``: the EvalCallback's best one, chosen on the evaluation seeds, which
    the comparison never uses) as the shipped agent ``name``; returns the weights file.  In the shipped folder an
    existing name is refused unless ``force``."""
    import numpy as np
    import stable_baselines3 as sb3

    check_agent_name(name, directory, force)  # before loading anything

    meta_path = run_dir / "meta.json"
    model_path = run_dir / ("best/best_model.zip" if best else "model.zip")
    if not meta_path.is_file() or not model_path.is_file():
        raise FileNotFoundError(f"{run_dir} is not a finished run (needs meta.json and {model_path.relative_to(run_dir)})")
    meta = json.loads(meta_path.read_text())
    cls = {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}[meta["algo"]]
    model = cls.load(model_path, device="cpu")
    # the training command that writes this very agent itself (agents.train --keep --save-as)
    command = re.sub(r" --(keep \S+|save-as \S+)", "", meta["command"])
    meta["command"] = f"{command} --keep {'best' if best else 'final'} --save-as {name}"
    if best:
        evals = np.load(run_dir / "evaluations.npz")
        k = int(np.argmax(evals["results"].mean(axis=1)))
        meta["checkpoint"] = {
            "which": "best of the EvalCallback (highest mean return on the evaluation seeds)",
            "timesteps": int(evals["timesteps"][k]),
            "mean_reward": round(float(evals["results"][k].mean()), 3),
            "file": "best/best_model.zip of the run",
        }
    return save_pretrained(model, name, meta, directory, force=force)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.ship", description=__doc__.split("\n")[0])
    parser.add_argument("run_dir", type=Path, help="a run directory written by agents.train")
    parser.add_argument("name", help="the shipped agent's name")
    parser.add_argument(
        "--dir", type=Path, default=PRETRAINED_DIR, help="where to write it (default %(default)s; compare: --agents-dir)"
    )
    parser.add_argument("--best", action="store_true", help="the EvalCallback's best model instead of the final one")
    parser.add_argument("--force", action="store_true", help="replace an existing agent of that name in the shipped folder")
    args = parser.parse_args(argv)
    path = ship(args.run_dir, args.name, args.dir, best=args.best, force=args.force)
    print(f"wrote {path} and {path.with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
