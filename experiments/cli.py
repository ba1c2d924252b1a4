"""Moved to :mod:`gc_env.cli` (the lowest layer, so ``agents`` can use it without importing ``experiments``);
re-exported here so old imports keep working."""

from gc_env.cli import (
    HANDLED_ERRORS,
    INTERRUPTED,
    USAGE_ERROR,
    UsageError,
    existing_file,
    invocation,
    one_line,
    run_cli,
    usable_cores,
)

__all__ = [
    "HANDLED_ERRORS", "INTERRUPTED", "USAGE_ERROR", "UsageError", "existing_file", "invocation", "one_line", "run_cli",
    "usable_cores",
]  # fmt: skip
