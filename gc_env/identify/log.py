"""The log: what the rig records while it plays the plan, one CSV row per sample (:data:`LOG_COLUMNS`), read back
with every check the fit relies on."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gc_env.sim.params import PlantParams

from .plan import MIN_PLAN_SECONDS
from .tables import check_time, column, read_table

__all__ = ["LOG_COLUMNS", "MIN_LOG_SECONDS", "REQUIRED_LOG_COLUMNS", "Log", "read_log", "write_log"]

#: the columns of a log CSV (``external_force_N`` optional)
LOG_COLUMNS = ("time_s", "command", "gauge_V", "encoder_counts", "external_force_N")
REQUIRED_LOG_COLUMNS = LOG_COLUMNS[:4]
#: the shortest log the fit accepts: a rest, a breakaway cycle and a burst of steps
MIN_LOG_SECONDS = 15.0


@dataclass(frozen=True)
class Log:
    """One row per sample: the sensors read at ``time`` (s) and the ``command`` issued right after (fraction of
    ``max_torque``; the plant applies it over the next period), the strain gauge's A/D reading ``gauge_V`` (V),
    the encoder's count ``encoder_counts`` and, where a load cell measured it, the external force on the payload
    ``external_force`` (N, up positive; None: none acted)."""

    time: np.ndarray
    command: np.ndarray
    gauge_V: np.ndarray
    encoder_counts: np.ndarray
    external_force: np.ndarray | None = None

    def __len__(self) -> int:
        """The number of samples."""
        return len(self.time)


def write_log(log: Log, path: str | Path) -> None:
    """Write ``log`` as CSV (:data:`LOG_COLUMNS`, ``external_force_N`` only where the log has one)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(LOG_COLUMNS if log.external_force is not None else REQUIRED_LOG_COLUMNS)
        force = log.external_force if log.external_force is not None else [None] * len(log)
        for t, u, v, c, f in zip(log.time, log.command, log.gauge_V, log.encoder_counts, force, strict=True):
            row = [f"{t:.6f}", repr(float(u)), f"{v:.6f}", str(int(c))]
            w.writerow(row if f is None else [*row, repr(float(f))])


def read_log(path: str | Path, params: PlantParams) -> Log:
    """Read and check a log against the known fields ``params`` (sample rate, A/D range): one ``ValueError`` per
    problem (a missing column, NaN, time not increasing, another sample rate, a saturated gauge, too short)."""
    what = f"log {str(path)!r}"
    header, body = read_table(Path(path), REQUIRED_LOG_COLUMNS, "log")
    cols = {c: column(header, body, c, what) for c in LOG_COLUMNS if c in header}
    check_time(cols["time_s"], params.sample_rate, what)
    seconds = len(body) / params.sample_rate
    if seconds < MIN_LOG_SECONDS:
        raise ValueError(
            f"{what} lasts {seconds:.2f} s: too short to determine the friction and the cable (at least "
            f"{MIN_LOG_SECONDS:g} s: a rest, one breakaway cycle and the steps; plan --duration {MIN_PLAN_SECONDS:g})"
        )
    if np.abs(cols["command"]).max() > 1.0:
        raise ValueError(f"{what}: commands must lie in [-1, 1] (fractions of the maximum torque)")
    v = cols["gauge_V"]
    edge = params.adc_range - params.adc_lsb
    saturated = np.abs(v) >= edge
    if saturated.any():
        k = int(np.flatnonzero(saturated)[0])
        raise ValueError(
            f"{what}: the gauge is saturated ({int(saturated.sum())} samples at the A/D's +/-{params.adc_range:g} V, "
            f"first at row {k + 2}): the tension left the range the fit can see; lower the plan's amplitudes"
        )
    counts = cols["encoder_counts"]
    if np.any(counts != np.round(counts)):
        raise ValueError(f"{what}: encoder_counts must be whole counts")
    return Log(cols["time_s"], cols["command"], v, counts, cols.get("external_force_N"))
