"""The identification plan: the command sequence a rig owner plays on the rig, and the centering loop that plays it.

    plan = make_plan(PlantParams(), duration=90.0)   # holds, breakaway ramps, torque steps, a 10-50 Hz chirp
    write_plan(plan, "plan.csv")                      # time_s, command, part (PLAN_COLUMNS)

Every part excites what one stage of the fit (:mod:`gc_env.identify.fit`) reads; ``docs/identification.md`` has the
table of parts and what each identifies.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import signal

from gc_env.sim.params import PlantParams

from .tables import check_time, column, read_table

__all__ = [
    "CENTERING_DAMPING",
    "CENTERING_STIFFNESS",
    "DEFAULT_PLAN_SECONDS",
    "MAX_PLAN_SECONDS",
    "MIN_PLAN_SECONDS",
    "PLAN_COLUMNS",
    "Plan",
    "centering",
    "make_plan",
    "read_plan",
    "write_plan",
]

#: the columns of a plan CSV: time (s), the command (fraction of max torque, the env's action), the part's name
PLAN_COLUMNS = ("time_s", "command", "part")

MAX_PLAN_SECONDS = 120.0
MIN_PLAN_SECONDS = 30.0
DEFAULT_PLAN_SECONDS = 90.0


@dataclass(frozen=True)
class Plan:
    """A command sequence (fraction of ``max_torque``, one per sample at ``sample_rate``) and the part each sample
    belongs to."""

    command: np.ndarray
    part: tuple[str, ...]
    sample_rate: float

    def __post_init__(self) -> None:
        if len(self.part) != len(self.command):
            raise ValueError(f"plan: {len(self.part)} part labels for {len(self.command)} commands")

    @property
    def time(self) -> np.ndarray:
        """Each command's time from the start, s."""
        return np.arange(len(self.command)) / self.sample_rate

    @property
    def duration(self) -> float:
        """The plan's length, s."""
        return len(self.command) / self.sample_rate


def _triangle(amplitude: float, half: int) -> np.ndarray:
    """A ramp from 0 to ``amplitude`` over ``half`` samples and back."""
    up = np.arange(1, half + 1) / half
    return amplitude * np.concatenate([up, up[::-1][1:], [0.0]])


def make_plan(base: PlantParams | None = None, duration: float = DEFAULT_PLAN_SECONDS) -> Plan:
    """The identification plan for a rig near ``base`` (default Table 2), at most ``duration`` s long.

    Every command is ``hold + excitation``, ``hold`` the torque that holds ``base``'s masses at rest (trim the rig
    so the payload stays put at that command; see ``docs/identification.md``), and every excitation pattern runs
    ``+, -, -, +``: the payload, pushed one way and then the other, comes back near where it started.

    * ``rest``: holds (the gauge's offset and noise at rest; each later part starts from rest);
    * ``breakaway``: slow triangular torque ramps both ways, growing from 0.4x to 2.3x ``base``'s breakaway torque
      (static friction, the imbalance and servo offset from where it breaks away each way, the Stribeck velocity);
    * ``steps``: the paper's torque steps, here above the friction (inertia, Coulomb friction, damping, the
      cable's ringing after each step);
    * ``chirp``: a 10-50 Hz chirp over slow sliding torque steps (the cable modes, on a sliding pulley: a stuck
      one would hold them).
    """
    base = PlantParams() if base is None else base
    if not (MIN_PLAN_SECONDS <= duration <= MAX_PLAN_SECONDS):
        raise ValueError(f"duration={duration!r} s must lie in [{MIN_PLAN_SECONDS:g}, {MAX_PLAN_SECONDS:g}] s")
    fs = base.sample_rate
    tmax = base.max_torque
    ts = base.static_friction
    pieces: list[tuple[str, np.ndarray]] = []

    def add(part: str, torque: np.ndarray) -> None:
        pieces.append((part, np.asarray(torque, dtype=float)))

    def rest(seconds: float) -> None:
        add("rest", np.zeros(round(seconds * fs)))

    scale = duration / DEFAULT_PLAN_SECONDS
    gap = 1.0  # s of rest after each burst: the payload has stopped before the next one

    def pair(part: str, burst: np.ndarray) -> None:
        # a burst and its mirror image, each from rest: on a trimmed rig the second undoes the first's travel
        add(part, burst)
        rest(gap)
        add(part, -burst)
        rest(gap)

    half = round(0.6 * fs)
    rest(5.0)
    # breakaway: a triangle up and down both ways, growing geometrically
    for a in ts * np.geomspace(0.4, 2.3, max(2, math.floor(7 * scale))):
        pair("breakaway", np.concatenate([_triangle(a, half), -_triangle(a, half)]))
    # steps: the paper's pattern above the friction; +1, 0, -1, 0 leaves the payload at rest
    seg = round(0.3 * fs)
    for _ in range(max(1, round(3 * scale))):
        pair("steps", 0.02 * np.repeat([1.0, 0.0, -1.0, 0.0], seg))
    # chirp: 10 -> 50 Hz over sliding steps (a stuck pulley would hold the cable modes)
    seg = round(0.5 * fs)
    bursts = max(2, 2 * round(4 * scale))
    slide = 0.012 * np.repeat([1.0, 0.0, -1.0, 0.0], seg)
    t = np.arange(bursts * len(slide)) / fs
    chirp = 2.5e-3 * signal.chirp(t, 10.0, t[-1], 50.0, method="logarithmic")
    for k in range(0, bursts, 2):
        pair("chirp", slide + chirp[k * len(slide) : (k + 1) * len(slide)])
        pieces[-2] = ("chirp", -slide + chirp[(k + 1) * len(slide) : (k + 2) * len(slide)])
    torque = np.concatenate([x for _, x in pieces])
    part = tuple(name for name, x in pieces for _ in range(len(x)))
    limit = round(duration * fs)
    if len(torque) > limit:
        raise ValueError(f"the plan's parts take {len(torque) / fs:.1f} s, more than duration={duration!r} s")
    hold = base.imbalance_torque
    command = np.clip((hold + torque) / tmax, -1.0, 1.0)
    return Plan(command, part, fs)


def write_plan(plan: Plan, path: str | Path) -> None:
    """Write ``plan`` as CSV (:data:`PLAN_COLUMNS`, one row per sample; the command's ``repr``, so it reads back
    exactly)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(PLAN_COLUMNS)
        for t, u, part in zip(plan.time, plan.command, plan.part, strict=True):
            w.writerow([f"{t:.6f}", repr(float(u)), part])


def read_plan(path: str | Path, sample_rate: float) -> Plan:
    """Read a plan CSV written by :func:`write_plan` (or by hand: ``time_s`` and ``command`` are required, ``part``
    optional), checked against the rig's ``sample_rate``: one ``ValueError`` per problem."""
    what = f"plan {str(path)!r}"
    header, body = read_table(Path(path), PLAN_COLUMNS[:2], "plan")
    t = column(header, body, "time_s", what)
    u = column(header, body, "command", what)
    check_time(t, sample_rate, what)
    if np.abs(u).max() > 1.0:
        raise ValueError(f"{what}: commands must lie in [-1, 1] (fractions of the maximum torque)")
    part = tuple(r[header.index("part")] for r in body) if "part" in header else ("",) * len(u)
    return Plan(u, part, sample_rate)


#: the centering loop's stiffness and damping at the payload (N m of torque per m and per m/s of encoder travel)
CENTERING_STIFFNESS = 0.05
CENTERING_DAMPING = 0.035


def centering(counts: float, previous_counts: float, params: PlantParams) -> float:
    """The command (fraction of ``max_torque``) the plan's player adds to keep the payload near where it started:
    ``-(K z + C v) / max_torque`` with ``z`` the encoder's travel (``counts`` x angle per count x radius, m), ``v``
    its first difference x sample rate (m/s), ``K`` = :data:`CENTERING_STIFFNESS`, ``C`` =
    :data:`CENTERING_DAMPING`.  A weak loop (2 rad/s, 0.7 damped on the nominal rig): a servo offset or imbalance
    would otherwise walk the payload to an end stop over the plan (open loop, a 1 mN m offset does within a
    minute).  The log records the command sent, centering included, and the fit uses that."""
    step = params.encoder_resolution * params.pulley_radius
    z = counts * step
    v = (counts - previous_counts) * step * params.sample_rate
    return -(CENTERING_STIFFNESS * z + CENTERING_DAMPING * v) / params.max_torque
