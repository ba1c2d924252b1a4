"""Command-line error handling shared by the scripts of every layer (``agents.train``, ``experiments.compare``):
bad input ends in one line on stderr and a non-zero exit.

A person who mistypes an argument or points a script at a missing or damaged file should read what is wrong, not a
traceback.  Every entry point runs its ``main`` through :func:`run_cli`::

    def main(argv: list[str] | None = None) -> int:
        parser = argparse.ArgumentParser(prog="python -m experiments.compare")
        parser.add_argument("--agent", type=existing_file)
        args = parser.parse_args(argv)
        ...
        return 0

    if __name__ == "__main__":
        sys.exit(run_cli(main))

Usage errors (argparse), ``ValueError`` (bad values, corrupt files: ``json.JSONDecodeError`` is one), ``OSError``
(missing, unreadable files), ``zipfile.BadZipFile`` and ``EOFError`` (truncated archives) print
``<prog>: error: <message>`` on one line and exit with :data:`USAGE_ERROR` (2), and so does a missing module of an
optional extra (:data:`EXTRAS`: the line names the extra to install); Ctrl-C exits with 130.  Anything
else is a bug and keeps its traceback.  Set ``GC_ENV_TRACEBACK=1`` to see the traceback of a handled error too.

What the commands write as tables of rows, they write with :func:`write_csv`.
"""

from __future__ import annotations

import argparse
import csv
import os
import shlex
import sys
import zipfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, NoReturn

__all__ = [
    "EXTRAS", "HANDLED_ERRORS", "INTERRUPTED", "USAGE_ERROR", "UsageError", "existing_file", "invocation", "missing_extra",
    "one_line", "run_cli", "usable_cores", "write_csv",
]  # fmt: skip

#: exit code of a handled error (argparse's own code for a usage error)
USAGE_ERROR = 2
#: exit code after Ctrl-C (128 + SIGINT)
INTERRUPTED = 130


#: the optional extras of pyproject.toml by the top-level modules they bring: a command that needs one of these
#: and does not find it says which extra to install, in one line
EXTRAS: dict[str, str] = {
    **dict.fromkeys(("stable_baselines3", "sb3_contrib", "torch", "tqdm", "rich", "tensorboard", "yaml"), "rl"),
    **dict.fromkeys(("matplotlib", "control"), "analysis"),
    **dict.fromkeys(("moviepy", "pygame"), "render"),
    **dict.fromkeys(("optuna", "sqlalchemy", "psycopg", "psycopg2"), "study"),
    **dict.fromkeys(("sbx", "jax", "jaxlib", "flax", "optax"), "jax"),
}


def missing_extra(exc: BaseException) -> str | None:
    """For an ``ImportError`` of a module that an optional extra brings: one line naming the extra to install
    (None for any other error)."""
    if not isinstance(exc, ImportError) or not exc.name:
        return None
    if "gc-env[" in str(exc):  # the raiser named the extra itself (matplotlib is in [analysis] and in [render])
        return one_line(exc)
    extra = EXTRAS.get(exc.name.split(".")[0])
    if extra is None:
        return None
    return (f"{exc.name} is not installed; it comes with the [{extra}] extra: pip install 'gc-env[{extra}]' "
            f"(from a checkout: pip install -e '.[{extra}]')")  # fmt: skip


class UsageError(Exception):
    """A command-line usage error (what argparse would print before exiting)."""


#: exceptions that mean bad input rather than a bug
HANDLED_ERRORS: tuple[type[BaseException], ...] = (UsageError, ValueError, OSError, zipfile.BadZipFile, EOFError)


def write_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """``rows`` as a CSV file with a header: every key of any row, in the order first seen (a row without a key
    leaves its cell empty)."""
    columns = list(dict.fromkeys(k for row in rows for k in row))
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity; all of them where the OS does not say)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def invocation(prog: str, argv: Sequence[str] | None = None) -> str:
    """The command line that ran ``prog`` with ``argv`` (default: this process's arguments), quoted for a shell: what
    a script writes beside its results so they can be made again."""
    return " ".join([prog, *map(shlex.quote, sys.argv[1:] if argv is None else argv)])


def one_line(exc: BaseException) -> str:
    """The exception's message on a single line (whitespace runs, newlines included, become one space)."""
    text = " ".join(str(exc).split())
    if isinstance(exc, KeyError) or not text:
        text = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return text


def existing_file(path: str) -> Path:
    """``argparse`` ``type=``: a path that must name an existing file."""
    p = Path(path)
    if not p.is_file():
        raise argparse.ArgumentTypeError(f"no such file: {path!r}" if not p.exists() else f"not a file: {path!r}")
    return p


@contextmanager
def _argparse_raises() -> Iterator[None]:
    """Make every ``ArgumentParser.error`` (subparsers included) raise :class:`UsageError` instead of printing the
    usage block and exiting: the caller prints one line."""
    original = argparse.ArgumentParser.error

    def error(self: argparse.ArgumentParser, message: str) -> NoReturn:
        raise UsageError(f"{message} (see {self.prog} --help)")

    argparse.ArgumentParser.error = error  # type: ignore[method-assign]
    try:
        yield
    finally:
        argparse.ArgumentParser.error = original  # type: ignore[method-assign]


def _program_name() -> str:
    """``python -m package.module`` when run with ``-m``, else the script's file name."""
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    if spec is not None and spec.name:
        return f"python -m {spec.name.removesuffix('.__main__')}"
    return Path(sys.argv[0]).name or "gc-env"


def run_cli(
    main: Callable[[list[str] | None], int | None],
    argv: Sequence[str] | None = None,
    *,
    prog: str | None = None,
    stderr: IO[str] | None = None,
) -> int:
    """Run ``main(argv)`` and return its exit code; a handled error prints ``<prog>: error: <message>`` on one line
    to ``stderr`` and returns :data:`USAGE_ERROR`.  ``--help`` and explicit ``sys.exit`` codes pass through."""
    err = sys.stderr if stderr is None else stderr
    name = prog or _program_name()
    try:
        with _argparse_raises():
            code = main(None if argv is None else list(argv))
    except SystemExit as exc:  # --help, --version, or the script's own sys.exit
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=err)
        return INTERRUPTED
    except (*HANDLED_ERRORS, ImportError) as exc:
        if os.environ.get("GC_ENV_TRACEBACK", "0") not in ("", "0"):
            raise
        extra = missing_extra(exc)
        if isinstance(exc, ImportError) and extra is None:
            raise  # not an extra's module: a bug, with its traceback
        print(f"{name}: error: {extra or one_line(exc)}", file=err)
        return USAGE_ERROR
    return 0 if code is None else int(code)
