"""Every command of the project and its flags, read from the commands' own parsers into ``docs/commands.md``.

    python -m experiments.commands            # rewrite docs/commands.md
    python -m experiments.commands --check    # exit 1 if docs/commands.md is not what the parsers say

The table is the commands' ``argparse`` parsers themselves (each command's ``main`` is run up to its
``parse_args``, which hands over the parser instead of parsing), so it cannot drift from the code.  The same flag
names the same thing in every command: :data:`VOCABULARY` says what each shared flag means, and
``tests/test_commands.py`` holds every command to it.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from gc_env.cli import run_cli

__all__ = ["COMMANDS", "VOCABULARY", "command_parsers", "commands_page", "flag_rows", "main"]

#: the checkout's top folder: defaults inside it are shown relative to it
ROOT = Path(__file__).resolve().parent.parent

#: every command a user runs, as ``python -m`` module names
COMMANDS = (
    "experiments.compare",
    "experiments.robustness",
    "experiments.margins",
    "experiments.tradeoff",
    "experiments.fresh_draws",
    "experiments.damping",
    "experiments.state",
    "experiments.docs",
    "experiments.commands",
    "experiments.compare_bench",
    "experiments.bench",
    "experiments.train_bench",
    "experiments.identify_bench",
    "experiments.reproduce_paper",
    "experiments.analysis",
    "experiments.faults",
    "experiments.saturation",
    "experiments.safety",
    "experiments.bound",
    "agents.train",
    "agents.ship",
    "agents.study",
    "gc_env.identify",
    "baselines.golden",
)

#: the flags several commands share, and the one thing each means in all of them
VOCABULARY: dict[str, str] = {
    "--suite": "the evaluation suite: validation (choose) or test (report)",
    "--quick": "a smoke run on a handful of cases (its own output; never for choosing or reporting)",
    "--suite-seed": "a fresh draw of the suite's design (its first seed)",
    "--rigs": "held-out rigs (per suite, or per sweep point)",
    "--agents": "only these agents, by name (default: all of them)",
    "--no-agents": "no agents: the classical controllers only",
    "--agents-dir": "a folder of agents in the shipped format (<name>.json + <name>.pt)",
    "--controllers": "classical controllers, by name",
    "--seed": "the first seed of what the command draws",
    "--seeds": "a list of seeds, one run each",
    "--repeats": "runs of each measurement (the median is quoted)",
    "--episodes": "episodes per case",
    "--out": "the output folder",
    "--docs": "also write the command's section of the docs",
    "--docs-dir": "the docs folder",
    "--storage": "the study storage URL (sqlite:///... or postgresql://...)",
    "--jobs": "worker processes",
    "--no-plots": "skip the figures",
    "--no-progress": "no progress bar",
    "--force": "overwrite what exists",
}


class _Captured(Exception):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        super().__init__(parser.prog)
        self.parser = parser


def _entry(module: str):
    mod = importlib.import_module(module)
    if hasattr(mod, "main"):
        return mod.main
    return importlib.import_module(module + ".__main__").main  # a package run with python -m


def command_parsers(modules: tuple[str, ...] = COMMANDS) -> list[tuple[str, argparse.ArgumentParser]]:
    """``(module, parser)`` for each command: its ``main`` runs until it parses, and the parser is taken there."""
    found: list[tuple[str, argparse.ArgumentParser]] = []
    original = argparse.ArgumentParser.parse_args

    def capture(self: argparse.ArgumentParser, *args: object, **kwargs: object) -> argparse.Namespace:
        raise _Captured(self)

    argparse.ArgumentParser.parse_args = capture  # type: ignore[method-assign]
    try:
        for module in modules:
            try:
                _entry(module)([])
            except _Captured as got:
                found.append((module, got.parser))
                continue
            raise RuntimeError(f"python -m {module} returned without parsing its arguments")
    finally:
        argparse.ArgumentParser.parse_args = original  # type: ignore[method-assign]
    return found


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, argparse.ArgumentParser]]:
    out: list[tuple[str, argparse.ArgumentParser]] = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            out.extend(action.choices.items())
    return out


def flag_rows(parser: argparse.ArgumentParser) -> list[tuple[str, str, str, str]]:
    """``(flag, value, default, help)`` of each option and positional of ``parser`` (not ``--help``)."""
    fmt = parser._get_formatter()
    rows = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        flag = ", ".join(action.option_strings) or action.dest
        if action.nargs == 0:
            value = ""
        elif action.choices is not None:
            value = "{" + ",".join(map(str, action.choices)) + "}"
        else:
            value = action.metavar or action.dest.upper()
            value = f"{value} ..." if action.nargs in ("+", "*") else value
        default = "" if action.default in (None, False, argparse.SUPPRESS) or action.nargs == 0 else str(action.default)
        text = fmt._expand_help(action) if action.help else ""
        here = f"{ROOT}/"  # a default inside the checkout (the shipped agents' folder): relative, as on any machine
        default, text = default.replace(here, ""), text.replace(here, "")
        if action.dest == "jobs":  # the machine's cores: the page says so rather than this machine's count
            default, text = "one per core", text.replace(f"{action.default}", "one per core")
        rows.append((flag, str(value), default, " ".join(text.split())))
    return rows


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def commands_page(modules: tuple[str, ...] = COMMANDS) -> str:
    """The markdown of ``docs/commands.md``."""
    lines = [
        "# Commands and their flags",
        "",
        "<!-- generated by python -m experiments.commands from the commands' own parsers: do not edit by hand -->",
        "",
        "Every command of gc-env, run from a checkout's top folder. The same flag means the same thing in every "
        "command:",
        "",
        "| flag | means |",
        "|---|---|",
        *(f"| `{flag}` | {what} |" for flag, what in VOCABULARY.items()),
        "",
    ]
    for module, parser in command_parsers(modules):
        parts = _subcommands(parser) or [("", parser)]
        for sub, p in parts:
            title = f"python -m {module}" + (f" {sub}" if sub else "")
            lines += [f"## `{title}`", ""]
            if p.description:
                lines += [" ".join(p.description.split()), ""]
            rows = flag_rows(p)
            if not rows:
                lines += ["No flags.", ""]
                continue
            lines += ["| flag | value | default | what |", "|---|---|---|---|"]
            lines += [
                f"| `{_cell(f)}` | {_cell(v) and '`' + _cell(v) + '`'} | {_cell(d) and '`' + _cell(d) + '`'} | {_cell(h)} |"
                for f, v, d, h in rows
            ]
            lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.commands", description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs/commands.md"), help="the page (default %(default)s)")
    parser.add_argument("--check", action="store_true", help="exit 1 if the page differs from the parsers")
    args = parser.parse_args(argv)
    text = commands_page()
    if args.check:
        same = args.out.is_file() and args.out.read_text() == text
        print(f"{args.out}: " + ("up to date" if same else "stale (python -m experiments.commands rewrites it)"))
        return 0 if same else 1
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
