"""The layers run one way: ``gc_env`` <- ``baselines`` <- ``agents`` <- ``experiments``; inside ``gc_env``,
``sim`` <- ``envs`` <- ``protocol``.

Every module of the four packages is parsed with ``ast`` and each import (at module level, inside a function or a
``__main__`` block: the command-line helpers live in the lowest layer, ``gc_env.cli``, so no runner needs to reach
up; ``import x`` and ``from x import y``, relative ones resolved) is checked against the layer order: a module may
import its own layer and the layers below it, never one above.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: the layers, lowest first
LAYERS = ("gc_env", "baselines", "agents", "experiments")
#: gc_env's sub-packages, lowest first: the simulation, the environments over it, the evaluation protocol over both
SUBLAYERS = ("sim", "envs", "protocol")

#: known upward imports, each a (module, imported package) pair with the reason it is still there.  Remove an entry
#: with the import it excuses; the test fails on a stale entry too, so the list cannot outlive its reason.  (Empty
#: since the residual env moved into baselines, beside the controllers it is built on.)
ALLOWED: dict[tuple[str, str], str] = {}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(source: str, module: str, is_package: bool = False) -> list[tuple[int, str]]:
    """``(line, absolute module name)`` of every import in ``source`` (the text of module ``module``)."""
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the importing module's package
                package = module.split(".") if is_package else module.split(".")[:-1]
                base = package[: len(package) - (node.level - 1)]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            found.append((node.lineno, name))
    return found


def entry_point_modules(source: str) -> list[tuple[int, str]]:
    """``(line, module)`` of every entry-point string (``"package.module:Name"``) passed as ``entry_point=`` or
    ``vector_entry_point=`` in ``source``: Gymnasium imports it at ``gym.make``, so it is a dependency too."""
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call):
            for kw in node.keywords:
                if kw.arg in ("entry_point", "vector_entry_point") and isinstance(kw.value, ast.Constant):
                    if isinstance(kw.value.value, str) and ":" in kw.value.value:
                        found.append((kw.value.lineno, kw.value.value.split(":", 1)[0]))
    return found


def _rank(name: str) -> tuple[int, int | None]:
    """A module's layer, and inside ``gc_env`` its sub-layer (None for the package's own top-level modules)."""
    parts = name.split(".")
    sub = SUBLAYERS.index(parts[1]) if parts[0] == "gc_env" and len(parts) > 1 and parts[1] in SUBLAYERS else None
    return LAYERS.index(parts[0]), sub


def upward_imports(source: str, module: str, is_package: bool = False) -> list[tuple[int, str]]:
    """Imports (and entry-point strings) in ``source`` of a project package above ``module``'s layer, or of a
    ``gc_env`` sub-package above ``module``'s, as ``(line, imported module)``."""
    own, own_sub = _rank(module)
    out = []
    for line, name in [*imported_modules(source, module, is_package), *entry_point_modules(source)]:
        if name.split(".")[0] not in LAYERS:
            continue
        layer, sub = _rank(name)
        if layer > own or (layer == own and own_sub is not None and sub is not None and sub > own_sub):
            out.append((line, name))
    return out


def project_modules() -> list[Path]:
    return sorted(p for layer in LAYERS for p in (ROOT / layer).rglob("*.py"))


def test_every_layer_has_modules() -> None:
    found = {module_name(p).split(".")[0] for p in project_modules()}
    assert found == set(LAYERS)


def test_no_upward_imports() -> None:
    violations = []
    used = set()
    for path in project_modules():
        module = module_name(path)
        for line, name in upward_imports(path.read_text(), module, path.name == "__init__.py"):
            key = (module, name.split(".")[0])
            if key in ALLOWED:
                used.add(key)
                continue
            violations.append(f"{path.relative_to(ROOT)}:{line}: {module} imports {name}")
    assert not violations, "upward imports (layers: " + " <- ".join(LAYERS) + "):\n" + "\n".join(violations)
    stale = set(ALLOWED) - used
    assert not stale, f"allowlist entries without their import (remove them): {sorted(stale)}"


@pytest.mark.parametrize(
    ("source", "module", "expected"),
    [
        ("import experiments.cli", "agents.train", ["experiments.cli"]),
        ("def f():\n    from experiments.cli import run_cli", "agents.ship", ["experiments.cli"]),
        ("from agents import load_pretrained", "baselines.paper", ["agents"]),
        ("import baselines as b", "gc_env.env", ["baselines"]),
        ("class A:\n    def __init__(self):\n        import agents.pretrained", "gc_env.x", ["agents.pretrained"]),
        ("from gc_env import scenarios", "experiments.compare", []),
        ("from . import dynamics", "gc_env.env", []),
        ("from ..baselines import x", "gc_env.sub.m", []),  # resolves to gc_env.baselines: same layer
        ("import numpy, gymnasium", "gc_env.env", []),
        ("from gc_env.envs.env import X", "gc_env.sim.plant", ["gc_env.envs.env"]),
        ("from gc_env.protocol import suites", "gc_env.envs.vector_env", ["gc_env.protocol"]),
        ("from gc_env.sim import params", "gc_env.protocol.suites", []),
        ("from gc_env.protocol import suites", "gc_env.identify", []),
        ("register(id='x', entry_point='baselines.residual_env:E')", "gc_env", ["baselines.residual_env"]),
        ("register(id='x', vector_entry_point='agents.v:E')", "baselines", ["agents.v"]),
        ("register(id='x', entry_point='gc_env.envs.env:E')", "baselines", []),
    ],
)
def test_the_checker_sees_upward_imports(source: str, module: str, expected: list[str]) -> None:
    assert [name for _, name in upward_imports(source, module)] == expected


def test_relative_imports_resolve() -> None:
    assert imported_modules("from .params import X", "gc_env.env") == [(1, "gc_env.params")]
    assert imported_modules("from . import scenarios", "gc_env", is_package=True) == [(1, "gc_env")]
    assert imported_modules("from .cli import run_cli", "experiments.saturation") == [(1, "experiments.cli")]
