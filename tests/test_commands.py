"""One set of flags: the same flag means the same thing in every command, every command runs through the shared
``run_cli`` (one-line errors), and docs/commands.md is what the parsers say."""

from __future__ import annotations

import argparse
import importlib
import inspect
from pathlib import Path

import pytest

from experiments import commands

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def parsers() -> list[tuple[str, argparse.ArgumentParser]]:
    found = []
    for module, parser in commands.command_parsers():
        subs = commands._subcommands(parser)
        found += [(f"{module} {name}", p) for name, p in subs] or [(module, parser)]
    return found


def _options(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {flag: a for a in parser._actions for flag in a.option_strings}


def test_every_command_is_listed_and_parses(parsers: list[tuple[str, argparse.ArgumentParser]]) -> None:
    assert {name.split()[0] for name, _ in parsers} == set(commands.COMMANDS)


def test_retired_spellings_are_gone(parsers: list[tuple[str, argparse.ArgumentParser]]) -> None:
    for name, parser in parsers:
        flags = set(_options(parser))
        assert not flags & {"--repeat", "--study-storage"}, name


@pytest.mark.parametrize(
    ("flag", "kind"),
    [
        ("--quick", "switch"), ("--no-agents", "switch"), ("--no-plots", "switch"), ("--no-progress", "switch"),
        ("--docs", "switch"), ("--force", "switch"), ("--agents", "names"), ("--controllers", "names"),
        ("--seeds", "ints"), ("--repeats", "int"), ("--episodes", "int"), ("--rigs", "int"), ("--jobs", "int"),
        ("--seed", "int"), ("--suite-seed", "int"), ("--storage", "text"), ("--suite", "suite"), ("--out", "path"),
    ],
)  # fmt: skip
def test_a_shared_flag_has_one_meaning(parsers: list[tuple[str, argparse.ArgumentParser]], flag: str, kind: str) -> None:
    assert flag in commands.VOCABULARY
    users = [(name, _options(p)[flag]) for name, p in parsers if flag in _options(p)]
    assert users, f"no command has {flag}"
    for name, a in users:
        if kind == "switch":
            assert a.nargs == 0, (name, flag)
        elif kind == "names":
            assert a.nargs == "+" and a.type is None, (name, flag)
        elif kind == "ints":
            assert a.nargs in ("+", "*") and a.type is int, (name, flag)
        elif kind == "int":  # a count (compare_bench's --rigs: one run per count given)
            assert a.type is int and (a.nargs is None or flag == "--rigs"), (name, flag)
        elif kind == "path":
            assert a.nargs is None and a.type is Path, (name, flag)
        elif kind == "text":
            assert a.nargs is None and a.type is None, (name, flag)
        else:  # the suite is one of the two; the quick smoke suite is --quick
            assert set(a.choices) <= {"validation", "test"}, (name, flag, a.choices)


def test_every_command_runs_through_run_cli() -> None:
    for module in commands.COMMANDS:
        mod = importlib.import_module(module)
        if hasattr(mod, "__path__"):  # a package: python -m runs its __main__
            mod = importlib.import_module(module + ".__main__")
        assert "run_cli(main)" in inspect.getsource(mod), module


def test_the_commands_page_is_what_the_parsers_say() -> None:
    page = ROOT / "docs" / "commands.md"
    assert page.read_text() == commands.commands_page(), "stale: python -m experiments.commands rewrites it"
