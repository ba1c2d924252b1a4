"""The docs site builds: ``mkdocs build --strict`` over docs/ (the [docs] extra), offline, its API reference from the
docstrings; and the same configuration fails on a broken link."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mkdocs")
pytest.importorskip("material")
pytest.importorskip("mkdocstrings")
yaml = pytest.importorskip("yaml")

ROOT = Path(__file__).resolve().parents[1]


def _build(config: Path, site: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NO_MKDOCS_2_WARNING": "1"}
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config), "-d", str(site)],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)  # fmt: skip


def test_the_site_builds_strict(tmp_path: Path) -> None:
    done = _build(ROOT / "mkdocs.yml", tmp_path / "site")
    assert done.returncode == 0, done.stderr[-3000:]
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    assert "score_rows" in api and "verdict" in api  # the reference is built from the docstrings
    assert (tmp_path / "site" / "results" / "index.html").is_file()


def test_a_broken_link_fails_the_build(tmp_path: Path) -> None:
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("# x\n\nSee [the results](results.md) and [nowhere](no_such_page.md).\n")
    (docs / "results.md").write_text("# results\n")
    config.update(docs_dir=str(docs), nav=[{"Home": "index.md"}, {"Results": "results.md"}], plugins=["search"])
    path = tmp_path / "mkdocs.yml"
    path.write_text(yaml.safe_dump(config))
    done = _build(path, tmp_path / "site")
    assert done.returncode != 0 and "no_such_page.md" in done.stderr
