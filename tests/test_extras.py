"""A command that needs an optional extra which is not installed says so in one line, naming the extra, instead of
a traceback (issue 28).  Each case runs the command as ``python -m`` does, in a fresh interpreter in which the
extra's modules cannot be imported."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from gc_env.cli import EXTRAS, missing_extra

ROOT = Path(__file__).resolve().parent.parent

#: python -m <module> <argv> without <blocked>: the line names [<extra>]
CASES = {
    "study": ("agents.study", ["status", "s"], ["optuna"]),
    "study-driver": ("agents.study", ["status", "s"], ["sqlalchemy"]),
    "rl": ("agents.train", ["--timesteps", "64"], ["stable_baselines3"]),
    "rl-yaml": ("agents.train", ["--timesteps", "64"], ["yaml"]),
    "jax": ("agents.train", ["--lib", "sbx", "--timesteps", "64"], ["sbx", "jax"]),
    "analysis": ("experiments.analysis", ["--quick"], ["matplotlib"]),
    "render": ("RENDER", [], ["matplotlib"]),
}

#: blocks the imports of the named top-level modules, then runs the module as ``python -m`` would
RUNNER = """
import runpy, sys
blocked = set(sys.argv[1].split(","))
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in blocked:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, Block())
module, argv = sys.argv[2], sys.argv[3:]
if module == "RENDER":  # the env's renderer, from a script run through the project's CLI helper
    import gymnasium as gym
    import gc_env
    from gc_env.cli import run_cli
    def main(argv):
        gym.make("gc_env/GravityCompensation-v0", render_mode="rgb_array").unwrapped.render()
    sys.exit(run_cli(main, [], prog="render"))
sys.argv = [module, *argv]
runpy.run_module(module, run_name="__main__", alter_sys=True)
"""


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_missing_extra_is_one_line_naming_it(case: str, tmp_path: Path) -> None:
    module, argv, blocked = CASES[case]
    extra = case.split("-")[0]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""), MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, "-c", RUNNER, ",".join(blocked), module, *argv],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert f"[{extra}]" in lines[0] and "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []  # and nothing was made on the way


def test_every_module_of_the_table_comes_with_its_extra() -> None:
    """The table agrees with pyproject.toml: each module's distribution is a requirement of the extra named."""
    tomllib = pytest.importorskip("tomllib")
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    dists = {"yaml": "pyyaml", "sqlalchemy": "sqlalchemy", "psycopg": "psycopg", "control": "control",
             "stable_baselines3": "stable-baselines3", "sb3_contrib": "sb3-contrib", "sbx": "sbx-rl"}  # fmt: skip
    for module, extra in EXTRAS.items():
        if module in ("psycopg2", "jaxlib"):  # an alternative driver; jax's own companion
            continue
        wanted = dists.get(module, module)
        assert any(req.split("[")[0].split(">")[0].split("=")[0].split("<")[0] == wanted for req in extras[extra]), module


def test_other_import_errors_are_not_dressed_up() -> None:
    assert missing_extra(ModuleNotFoundError("No module named 'numpyy'", name="numpyy")) is None
    assert missing_extra(ValueError("x")) is None
    assert "[study]" in missing_extra(ModuleNotFoundError("No module named 'optuna'", name="optuna"))
    assert set(EXTRAS.values()) == {"rl", "analysis", "render", "study", "jax"}
