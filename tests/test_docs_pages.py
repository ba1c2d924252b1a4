"""The reference pages in docs/: their Python snippets run as they are, their links resolve, and they type no
measured figure (those come from the commands that measure them, see STYLE.md)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"
PAGES = ("environment.md", "controllers.md", "agents.md", "analysis.md")
#: pages the reference links to that are written elsewhere: the agent studies (another branch of issue 19) and the
#: generated results (python -m experiments.docs); required once they exist
PENDING = {"studies.md", "results.md"}
#: what the pages may not type by hand: percentages, speeds, wall times in seconds or minutes
MEASURED = re.compile(r"\d[\d.,]*\s?(%|steps/s|env-steps/s|us\b|ms\b(?! lag)| s\)| min\b|minutes)")


def _blocks(page: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", (DOCS / page).read_text(), flags=re.S | re.M)


SNIPPETS = [pytest.param(page, i, id=f"{page}-{i}") for page in PAGES for i in range(len(_blocks(page)))]


def test_every_page_has_a_snippet() -> None:
    assert {page for page in PAGES if _blocks(page)} == set(PAGES)


@pytest.mark.parametrize(("page", "index"), SNIPPETS)
def test_docs_python_snippet_runs(page: str, index: int, tmp_path: Path) -> None:
    """Each block in a fresh interpreter, in an empty folder: no import or name may come from another block."""
    if "import agents" in _blocks(page)[index]:
        pytest.importorskip("torch")
    code = _blocks(page)[index]
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f"{page} python block {index} failed:\n{code}\n{result.stderr[-3000:]}"
    assert list(tmp_path.iterdir()) == [], f"a snippet of {page} wrote files into the current folder"


@pytest.mark.parametrize("page", PAGES)
def test_links_between_pages_resolve(page: str) -> None:
    text = (DOCS / page).read_text()
    for target in re.findall(r"\]\(([^)#:]+\.md)(?:#[^)]*)?\)", text):
        if target in PENDING and not (DOCS / target).exists():
            continue
        assert (DOCS / target).is_file(), f"{page} links to {target}, which does not exist"


#: a confidence level is a choice, not a measurement
CONFIDENCE = re.compile(r"\s(stratified|bootstrap|interval|confidence)")


@pytest.mark.parametrize("page", [*PAGES, "training.md", "safety.md", "studies.md"])
def test_no_measured_figure_is_typed(page: str) -> None:
    """Generated blocks (``<!-- results:NAME -->`` ... written by ``python -m experiments.docs``) excepted."""
    text = re.sub(r"<!-- results:([\w-]+) -->.*?<!-- /results:\1 -->", "", (DOCS / page).read_text(), flags=re.S)
    hits = [m.group(0) for m in MEASURED.finditer(text) if not (m.group(0) == "95%" and CONFIDENCE.match(text, m.end()))]
    assert not hits, f"{page} types measured figures {hits}: say which command writes them instead"


@pytest.mark.parametrize(
    "text", ["reaches 72.2% less", "146,433 steps/s", "costs 0.32 us", "(20 s)", "about 3 minutes", "takes 1.17 ms"]
)
def test_the_typed_figure_check_sees_them(text: str) -> None:
    assert MEASURED.search(text)


WALL_TIME = re.compile(r"(\babout|~)\s*\d+(\.\d+)?\s*(s|min|minutes|seconds)\b")


@pytest.mark.parametrize("package", ["gc_env", "baselines", "agents", "experiments"])
def test_module_docstrings_type_no_wall_time(package: str) -> None:
    """A script's usage line says what it writes, not how long it took once (that drifts: it is measured, by
    ``experiments.bench`` or the run's own meta.json)."""
    import ast

    hits = []
    for path in sorted((DOCS.parent / package).glob("*.py")):
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        hits += [f"{path.name}: {m.group(0)}" for m in WALL_TIME.finditer(doc)]
    assert not hits, hits
