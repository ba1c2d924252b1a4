"""The plan's and the log's CSV files: read and checked, one ``ValueError`` per problem naming the file, the row and
the value (the command line turns it into one ``error:`` line)."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["check_time", "column", "read_table"]


def read_table(path: Path, required: Sequence[str], what: str) -> tuple[list[str], list[list[str]]]:
    """The header and the non-empty rows of CSV file ``path`` (a ``what``: "plan", "log"), which must have the
    ``required`` columns and as many fields in every row as in the header."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{what} {str(path)!r} is empty")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in required if c not in header]
    if missing:
        raise ValueError(f"{what} {str(path)!r} lacks column(s) {missing}; it needs {list(required)}")
    body = [r for r in rows[1:] if r]
    bad = [i for i, r in enumerate(body) if len(r) != len(header)]
    if bad:
        raise ValueError(f"{what} {str(path)!r}: row {bad[0] + 2} has {len(body[bad[0]])} fields, the header {len(header)}")
    return header, body


def column(header: list[str], body: list[list[str]], name: str, what: str) -> np.ndarray:
    """Column ``name`` of a table as finite floats."""
    i = header.index(name)
    try:
        x = np.array([float(r[i]) for r in body])
    except ValueError as err:
        raise ValueError(f"{what}: column {name!r} holds a non-number ({err})") from None
    if not np.isfinite(x).all():
        k = int(np.flatnonzero(~np.isfinite(x))[0])
        raise ValueError(f"{what}: column {name!r} holds NaN or infinity (row {k + 2})")
    return x


def check_time(t: np.ndarray, sample_rate: float, what: str) -> None:
    """Refuse a time column that is too short, not increasing, or not evenly spaced at ``sample_rate`` (within
    0.1% in rate, 20% of a period in any step)."""
    if len(t) < 2:
        raise ValueError(f"{what} has {len(t)} row(s): too short")
    dt = np.diff(t)
    if (dt <= 0).any():
        k = int(np.flatnonzero(dt <= 0)[0])
        raise ValueError(f"{what}: time_s is not increasing at row {k + 3} ({t[k]!r} then {t[k + 1]!r} s)")
    period = 1.0 / sample_rate
    rate = 1.0 / float(np.median(dt))
    if abs(rate - sample_rate) > 1e-3 * sample_rate or np.abs(dt - period).max() > 0.2 * period:
        raise ValueError(
            f"{what}: sampled at {rate:.4g} Hz (steps {dt.min():.4g}-{dt.max():.4g} s); the plant's sample_rate is "
            f"{sample_rate:g} Hz, evenly spaced (resample the log, or give --params with the rig's sample_rate)"
        )
