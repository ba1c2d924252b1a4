"""The packages import one way: gc_env <- baselines <- agents <- experiments (STYLE.md, "Layers run one way").

Every import counts, lazy ones inside functions too, except in a module's ``if __name__ == "__main__":`` block (a
command-line runner may borrow the scripts' error handling)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("gc_env", "baselines", "agents", "experiments")
#: known upward imports, each with why it is there and where it should go (a new one fails the test)
KNOWN: dict[tuple[str, str], str] = {}


def _is_main_block(node: ast.AST) -> bool:
    if not isinstance(node, ast.If) or not isinstance(node.test, ast.Compare):
        return False
    left = node.test.left
    return isinstance(left, ast.Name) and left.id == "__name__"


def _imports(tree: ast.AST) -> list[tuple[int, str]]:
    out: list[tuple[int, str]] = []

    def visit(node: ast.AST) -> None:
        if _is_main_block(node):
            return
        if isinstance(node, ast.Import):
            out.extend((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return out


@pytest.mark.parametrize("package", LAYERS[:-1])
def test_no_package_imports_a_higher_layer(package: str) -> None:
    higher = LAYERS[LAYERS.index(package) + 1 :]
    upward = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for line, module in _imports(ast.parse(path.read_text())):
            top = module.split(".")[0]
            if top in higher and (str(path.relative_to(ROOT)), top) not in KNOWN:
                upward.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    assert not upward, "\n".join(upward)
