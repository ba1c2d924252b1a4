"""The built wheel, installed somewhere else, is a working project: it carries the shipped agents, registers the
envs, and its tools (the comparison, training) write under the current directory, never into the installed package.

The wheel is built from a copy of the sources (setuptools' ``build/`` folder in a checkout can hold modules that no
longer exist), with the installed setuptools when it can build wheels by itself (70.1 and newer) and in pip's
isolated build environment (setuptools from the package index) otherwise; it is installed with ``pip --target``
into a temporary folder and used from a subprocess whose ``PYTHONPATH`` is that folder and whose current directory
is another temporary folder.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("gc_env", "baselines", "agents", "experiments")

pytestmark = pytest.mark.slow  # about a minute: a build, an install, numba compiling afresh in a new folder

pytest.importorskip("stable_baselines3")  # the agents need the [rl] extra


def _setuptools_builds_wheels() -> bool:
    try:
        import setuptools
    except ImportError:
        return False
    major, minor = (int(x) for x in setuptools.__version__.split(".")[:2])
    return (major, minor) >= (70, 1)  # bdist_wheel without the separate "wheel" package


def _pip(*args: str, cwd: Path) -> None:
    run = subprocess.run([sys.executable, "-m", "pip", *args], cwd=cwd, capture_output=True, text=True)
    assert run.returncode == 0, f"pip {' '.join(args)} failed:\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}"


def _package_files(root: Path) -> set[str]:
    """Files below ``root``, less the caches Python and numba write beside the modules."""
    return {
        str(p.relative_to(root))
        for p in root.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".pyc", ".nbi", ".nbc")
    }


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel built from this checkout, installed (without dependencies) into a fresh folder."""
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc", "*.egg-info")
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, src / pkg, ignore=ignore)
    isolation = ("--no-build-isolation",) if _setuptools_builds_wheels() else ()
    _pip("wheel", "--no-deps", *isolation, "-w", str(base / "dist"), str(src), cwd=base)
    wheels = sorted((base / "dist").glob("gc_env-*.whl"))
    assert len(wheels) == 1, wheels
    target = base / "site"
    _pip("install", "--no-deps", "--no-compile", "--target", str(target), str(wheels[0]), cwd=base)
    return target


def _env(target: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env.update(PYTHONPATH=str(target), MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    return env


def _run(target: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, *args], cwd=cwd, env=_env(target), capture_output=True, text=True, timeout=300)


def test_the_wheel_carries_every_shipped_agent(installed: Path) -> None:
    shipped = sorted(p.name for p in (ROOT / "agents" / "pretrained").iterdir() if p.suffix in (".pt", ".json"))
    assert shipped, "the checkout ships no agents"
    assert sorted(p.name for p in (installed / "agents" / "pretrained").iterdir() if p.suffix in (".pt", ".json")) == shipped
    for pkg in PACKAGES:
        assert (installed / pkg / "py.typed").is_file(), pkg
    for folder in ("hyperparams", "studies"):  # the training configurations and the study specs
        expected = sorted(p.name for p in (ROOT / "agents" / folder).glob("*.yml"))
        assert expected and sorted(p.name for p in (installed / "agents" / folder).glob("*.yml")) == expected, folder


def test_installed_agents_load_and_predict_and_the_envs_register(installed: Path, tmp_path: Path) -> None:
    code = """
import json, sys
import numpy as np
import gymnasium as gym
import gc_env, agents
ids = [i for i in gym.registry if i.startswith("gc_env/")]
agent = agents.load_pretrained(agents.PRETRAINED[0])
env = agent.make_env()
obs, _ = env.reset(seed=0)
action, _ = agent.predict(obs)
print(json.dumps({"files": [gc_env.__file__, agents.__file__], "pretrained": list(agents.PRETRAINED), "ids": ids,
                  "action_ok": bool(env.action_space.contains(np.asarray(action, dtype=np.float32)))}))
"""
    run = _run(installed, tmp_path, "-c", code)
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    for f in out["files"]:  # the installed copy, not this checkout (nor an editable install of it)
        assert Path(f).resolve().is_relative_to(installed.resolve()), f
    shipped = sorted(p.stem for p in (ROOT / "agents" / "pretrained").glob("*.pt"))
    assert out["pretrained"] == shipped
    assert sorted(out["ids"]) == ["gc_env/GravityCompensation-v0", "gc_env/ResidualGravityCompensation-v0"]
    assert out["action_ok"]


def test_installed_tools_write_under_the_current_directory(installed: Path, tmp_path: Path) -> None:
    """The main job (compare) writes results/, training writes runs/, each below its current directory, and
    nothing is written into the installed package.  The two run at once (their wall times overlap)."""
    before = _package_files(installed)
    commands = {
        "compare": ["-m", "experiments.compare", "--quick", "--no-agents", "--no-plots", "--jobs", "1", "--no-progress"],
        "train": ["-m", "agents.train", "--timesteps", "64", "--no-progress"],
    }
    procs = {}
    for name, args in commands.items():
        (tmp_path / name).mkdir()
        procs[name] = subprocess.Popen(
            [sys.executable, *args], cwd=tmp_path / name, env=_env(installed), stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
    for name, proc in procs.items():
        try:
            out, _ = proc.communicate(timeout=300)
        finally:
            proc.kill()
        assert proc.returncode == 0, f"{name}:\n{out[-3000:]}"
    assert (tmp_path / "compare" / "results" / "compare" / "quick" / "results.csv").is_file()
    assert (tmp_path / "compare" / "results" / "compare" / "quick" / "summary.md").is_file()
    (run_dir,) = (tmp_path / "train" / "runs").iterdir()
    assert (run_dir / "meta.json").is_file() and (run_dir / "model.zip").is_file()
    assert _package_files(installed) == before, "a tool wrote into the installed package"
