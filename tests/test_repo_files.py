"""The files a newcomer and a citing author look for at the top of the repository (issue 28): the license that
pyproject.toml names, a citation of the project and of White and Xu's paper, a changelog, how to contribute, and
a .gitignore that keeps what the README's commands write out of git."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent


def _pyproject() -> dict:
    tomllib = pytest.importorskip("tomllib")
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_the_license_file_is_the_license_pyproject_names() -> None:
    assert _pyproject()["license"] == "MIT"  # an SPDX expression (PEP 639)
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "Permission is hereby granted, free of charge" in text


def test_the_citation_names_the_project_and_the_paper() -> None:
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["version"] == _pyproject()["version"]
    assert cff["license"] == "MIT" and cff["title"] and cff["authors"]
    refs = cff["references"]
    assert all(r["title"] == "An Active Z Gravity Compensation System" for r in refs)
    assert all([a["family-names"] for a in r["authors"]] == ["White", "Xu"] for r in refs)
    assert {r.get("number") for r in refs} >= {"CMU-RI-TR-92-09"}  # the report the README links


def test_the_changelog_and_the_contributing_guide_name_real_commands() -> None:
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert "## Unreleased" in changelog and f"## {_pyproject()['version']}" in changelog
    guide = (ROOT / "CONTRIBUTING.md").read_text()
    for command in ("python -m experiments.docs", "python -m experiments.compare", "bash .ci/run", "ruff check",
                    "python -m pytest", "experiments.compare.controllers()", "experiments/robustness.py"):  # fmt: skip
        assert command in guide, command
    for module in re.findall(r"python -m ([\w.]+)", guide):  # every module it runs exists (robustness is to come)
        assert (ROOT / Path(*module.split("."))).with_suffix(".py").is_file() or module in ("pytest", "venv"), module


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="not a git checkout")
@pytest.mark.parametrize("path", ["my_agents/my_agent.pt", "results/compare/test/results.csv", "runs/x/meta.json"])
def test_what_the_readme_commands_write_is_ignored(path: str) -> None:
    proc = subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT)
    assert proc.returncode == 0, path


def test_the_tracked_result_figures_are_not_ignored() -> None:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    assert subprocess.run(["git", "check-ignore", "-q", "docs/images/results/new.png"], cwd=ROOT).returncode == 1
