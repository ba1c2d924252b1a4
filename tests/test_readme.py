"""The README's Python snippets run as they are, and its Quickstart has the two blocks CI runs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", README.read_text(), flags=re.S | re.M)


def test_the_quickstart_has_an_install_and_main_job_block_then_a_test_block() -> None:
    text = README.read_text()
    quick = text.split("## Quickstart", 1)[1].split("\n## ", 1)[0]
    shell = re.findall(r"^```bash\n(.*?)^```", quick, flags=re.S | re.M)
    assert len(shell) == 2
    assert "python -m experiments.compare" in shell[0] and "pip install" in shell[0]
    assert "pytest" in shell[1] and "pip install" in shell[1]


@pytest.mark.parametrize("index", range(len(_blocks("python"))))
def test_readme_python_snippet_runs(index: int, tmp_path: Path) -> None:
    """Each block in a fresh interpreter, in an empty folder: no import or name may come from another block."""
    code = _blocks("python")[index]
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f"README python block {index} failed:\n{code}\n{result.stderr[-3000:]}"
    assert list(tmp_path.iterdir()) == [], "a README snippet wrote files into the current folder"
