"""The fuzzy friction compensator of section V.

Two inputs (the paper combines the PI command and the tension-imbalance torque into one, "applied torque", since
both act on the pulley alike):

* motor velocity, from the encoder's first difference (``obs[3]``, payload-equivalent m/s): negative / near zero /
  positive;
* applied torque (N m): negative big, negative small, near zero, positive small, positive big;

five output sets (NB, NS, ZE, PS, PB), the rule base of figure 14 (:data:`RULES`, kept as data), Mamdani min
inference, max aggregation and centroid defuzzification over a sampled output universe.  Everything is vectorised
over a batch (one row per rig), so the compensator runs inside the 230 Hz loop of a vector env; scikit-fuzzy is
used only as a test oracle.

The scan lost figure 13 (the membership functions), so the breakpoints are derived from the nominal plant (see
:meth:`FuzzySets.from_params`): velocity from the encoder's quantum (one count per sample), torques from the
nominal breakaway (``static_friction``) and Coulomb (``coulomb_friction``) torques.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from gc_env import PlantParams
from gc_env._jit import njit

from .base import BatchController

__all__ = [
    "OUTPUT_NAMES",
    "RULES",
    "TORQUE_NAMES",
    "VELOCITY_NAMES",
    "FuzzyFrictionCompensator",
    "FuzzySets",
    "trapezoid",
]

VELOCITY_NAMES = ("negative", "zero", "positive")
TORQUE_NAMES = ("NB", "NS", "ZE", "PS", "PB")
OUTPUT_NAMES = ("NB", "NS", "ZE", "PS", "PB")
NB, NS, ZE, PS, PB = range(5)

#: Figure 14: ``RULES[velocity set, applied-torque set]`` = output set.  Moving (negative / positive): a small
#: output in the direction of motion, whatever the torque (Coulomb compensation).  At rest: the output follows the
#: applied torque, large for a large torque (breakaway compensation) but small for a small one, so that a small
#: applied torque does not jerk the payload.
RULES = np.array(
    [
        [NS, NS, NS, NS, NS],  # velocity negative
        [NB, NS, ZE, PS, PB],  # velocity near zero
        [PS, PS, PS, PS, PS],  # velocity positive
    ],
    dtype=np.int64,
)


def trapezoid(x: np.ndarray, a: float, b: float, c: float, d: float) -> np.ndarray:
    """Trapezoidal membership: 0 below ``a``, rising to 1 at ``b``, 1 up to ``c``, falling to 0 at ``d``.
    ``a = b = -inf`` or ``c = d = inf`` make a shoulder; ``b = c`` a triangle."""
    x = np.asarray(x, dtype=np.float64)
    up = np.ones_like(x) if np.isneginf(a) else np.clip((x - a) / (b - a), 0.0, 1.0) if b > a else (x >= a).astype(float)
    down = np.ones_like(x) if np.isposinf(d) else np.clip((d - x) / (d - c), 0.0, 1.0) if d > c else (x <= d).astype(float)
    return np.minimum(up, down)


@dataclass(frozen=True)
class FuzzySets:
    """Breakpoints of the membership functions (SI units).

    Velocity (m/s, payload-equivalent): *near zero* is a triangle of half-width ``velocity_width``; *negative* and
    *positive* are its complementary shoulders (the three sum to one).  Applied torque (N m): *ZE* is 1 for
    ``|tau| <= torque_small[0]`` and 0 beyond ``torque_small[1]``; *PS* rises from ``torque_small[0]`` to 1 at
    ``torque_small[1]`` and falls to 0 at ``torque_big``; *PB* rises from ``torque_small[1]`` to 1 at ``torque_big``
    (negative side mirrored).  Outputs (N m): triangles of half-width ``output_width`` centred at
    ``-/+ output_big`` (NB/PB), ``-/+ output_small`` (NS/PS) and 0 (ZE).
    """

    velocity_width: float
    torque_small: tuple[float, float]
    torque_big: float
    output_small: float
    output_big: float
    output_width: float

    def __post_init__(self) -> None:
        t0, t1 = self.torque_small
        if not (self.velocity_width > 0 and 0 <= t0 < t1 < self.torque_big):
            raise ValueError(f"FuzzySets breakpoints must satisfy velocity_width > 0 and 0 <= t0 < t1 < big: {self!r}")
        if not (0 < self.output_small <= self.output_big and self.output_width > 0):
            raise ValueError(f"FuzzySets outputs must satisfy 0 < small <= big and width > 0: {self!r}")

    @classmethod
    def from_params(cls, p: PlantParams) -> FuzzySets:
        """Sets scaled from the nominal plant.

        * ``velocity_width`` = 1.5 encoder counts per sample (``encoder_resolution * R * sample_rate`` each): a
          stopped encoder (0 counts/sample) is fully *near zero*; one count per sample (1.7 mm/s on the default rig,
          where friction is already mostly Coulomb) is 2/3 *moving*.
        * applied torque: *ZE* flat to 0.1 and gone at 0.3 breakaway torques; *PB* complete at 0.6.  With the
          output sets below, a rig at rest breaks away at about 0.4 of the breakaway torque applied, instead of 1.
        * outputs: *PB* = the breakaway torque (static friction), *PS* = the Coulomb torque (kinetic friction); all
          sets a quarter of the breakaway torque wide.
        """
        ts, tc = p.static_friction, p.coulomb_friction
        q = p.encoder_resolution * p.pulley_radius * p.sample_rate
        return cls(
            velocity_width=1.5 * q,
            torque_small=(0.1 * ts, 0.3 * ts),
            torque_big=0.6 * ts,
            output_small=tc,
            output_big=ts,
            output_width=0.25 * ts,
        )

    # --- memberships, vectorised ---
    def velocity_membership(self, v: np.ndarray) -> np.ndarray:
        """(n,) velocities -> (n, 3) memberships (negative, zero, positive)."""
        w = self.velocity_width
        inf = np.inf
        return np.stack(
            [trapezoid(v, -inf, -inf, -w, 0.0), trapezoid(v, -w, 0.0, 0.0, w), trapezoid(v, 0.0, w, inf, inf)], axis=-1
        )

    def torque_breakpoints(self) -> list[tuple[float, float, float, float]]:
        """The five (a, b, c, d) trapezoids of the applied-torque sets, NB..PB."""
        t0, t1 = self.torque_small
        big = self.torque_big
        inf = np.inf
        return [(-inf, -inf, -big, -t1), (-big, -t1, -t1, -t0), (-t1, -t0, t0, t1), (t0, t1, t1, big), (t1, big, inf, inf)]

    def torque_membership(self, tau: np.ndarray) -> np.ndarray:
        """(n,) applied torques -> (n, 5) memberships (NB, NS, ZE, PS, PB)."""
        return np.stack([trapezoid(tau, *bp) for bp in self.torque_breakpoints()], axis=-1)

    def output_centres(self) -> np.ndarray:
        s, b = self.output_small, self.output_big
        return np.array([-b, -s, 0.0, s, b])

    def output_universe(self, resolution: int = 401) -> np.ndarray:
        """Symmetric sampled output universe covering every output set."""
        edge = self.output_big + self.output_width
        return np.linspace(-edge, edge, resolution)

    def output_membership(self, universe: np.ndarray) -> np.ndarray:
        """(5, X) membership of each output set on the sampled universe."""
        w = self.output_width
        return np.stack([trapezoid(universe, c - w, c, c, c + w) for c in self.output_centres()])


class FuzzyFrictionCompensator(BatchController):
    """Section V's fuzzy friction compensation: :meth:`compensate` maps (velocity, applied torque) to a friction
    compensation torque for a batch.

    As a policy (``predict``), it runs alone on the trimmed counterweight: the nominal imbalance torque plus the
    fuzzy output for the applied torque ``R (T_ref - T_measured)`` (the tension-imbalance torque; there is no PI
    command).  That is an ablation; the paper's system is :class:`baselines.PaperController`, which feeds the PI
    command in as well.
    """

    def __init__(self, env: gym.Env | Any, sets: FuzzySets | None = None, resolution: int = 401) -> None:
        super().__init__(env)
        self.sets = FuzzySets.from_params(self.params) if sets is None else sets
        if resolution < 11 or resolution % 2 == 0:
            raise ValueError(f"resolution={resolution!r} must be an odd integer >= 11 (a symmetric universe with 0)")
        self.universe = self.sets.output_universe(resolution)
        self._out_mf = self.sets.output_membership(self.universe)  # (5, X)
        self._support = _supports(self._out_mf)  # (5, 2): where each output set is above zero on the universe
        w = self.sets.velocity_width
        self._velocity_bp = np.array([(-np.inf, -np.inf, -w, 0.0), (-w, 0.0, 0.0, w), (0.0, w, np.inf, np.inf)])
        self._torque_bp = np.array(self.sets.torque_breakpoints())
        #: outputs with a magnitude below this count as zero (the offset adaptation waits for "zero" output)
        self.zero_tolerance = 1e-9 * self.params.static_friction

    def rule_strengths(self, velocity: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """(n, 5) activation of each output set: max over its rules of min(velocity membership, torque membership)."""
        v = np.ascontiguousarray(velocity, dtype=np.float64).reshape(-1)
        t = np.ascontiguousarray(torque, dtype=np.float64).reshape(-1)
        mv = np.empty((v.size, 3))
        mt = np.empty((t.size, 5))
        _memberships(v, self._velocity_bp, mv)
        _memberships(t, self._torque_bp, mt)
        out = np.empty((v.size, 5))
        _rule_strengths(mv, mt, RULES, out)  # max over each set's rules of min(velocity, torque membership)
        return out

    def compensate(self, velocity: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """Compensation torque (N m) for velocities (m/s) and applied torques (N m) of any matching shape."""
        shape = np.broadcast_shapes(np.shape(velocity), np.shape(torque))
        v = np.broadcast_to(velocity, shape).reshape(-1)
        t = np.broadcast_to(torque, shape).reshape(-1)
        act = self.rule_strengths(v, t)  # (n, 5)
        out = np.empty(act.shape[0])
        _centroid(act, self._out_mf, self.universe, self.zero_tolerance, self._support, out)
        return out.reshape(shape)

    def surface(self, velocity: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """The gain surface of figure 15: output on the grid ``velocity`` x ``torque`` (shape (len(v), len(t)))."""
        vv, tt = np.meshgrid(np.asarray(velocity, dtype=float), np.asarray(torque, dtype=float), indexing="ij")
        return self.compensate(vv, tt)

    # --- as a policy: fuzzy compensation alone on the trimmed counterweight ---
    def _torque(self, obs: np.ndarray) -> np.ndarray:
        applied = self.params.pulley_radius * (obs[:, 1] - obs[:, 0])
        return self.params.imbalance_torque + self.compensate(obs[:, 3], applied)


def _supports(out_mf: np.ndarray) -> np.ndarray:
    """(k, 2) int64: the first and one past the last sample of the universe where each output set is above zero
    (``[0, 0]`` for a set that is zero everywhere)."""
    out = np.zeros((out_mf.shape[0], 2), dtype=np.int64)
    for k, row in enumerate(out_mf):
        above = np.flatnonzero(row > 0.0)
        if above.size:
            out[k] = above[0], above[-1] + 1
    return out


@njit()
def _centroid(
    act: np.ndarray, out_mf: np.ndarray, universe: np.ndarray, zero_tolerance: float, support: np.ndarray, out: np.ndarray
) -> None:
    """Mamdani's clip-and-max aggregation and the centroid over the sampled universe, row by row into ``out``: each
    output set ``k`` (membership ``out_mf[k]`` on ``universe``) clipped at its activation ``act[:, k]``, the sets'
    maximum, then its centre of area (0 where it is empty, and where its magnitude is below ``zero_tolerance``).

    Only the samples inside the ``support`` of a firing set (activation above zero) are visited, and only the firing
    sets: everywhere else the aggregate is 0, whose terms add exactly nothing to the area and the moment (a sum that
    starts at +0.0 never becomes -0.0), so the result is that of the whole universe bit for bit, at a fifth of the
    work or less.  A row with a NaN activation visits everything (NaN fires no set by that test)."""
    nk = out_mf.shape[0]
    nx = universe.shape[0]
    firing = np.empty(nk, dtype=np.int64)
    for b in range(act.shape[0]):
        count = 0
        lo = nx
        hi = 0
        full = False
        for k in range(nk):
            a = act[b, k]
            if a != a:
                full = True
            elif a > 0.0 and support[k, 1] > support[k, 0]:
                firing[count] = k
                count += 1
                lo = min(lo, support[k, 0])
                hi = max(hi, support[k, 1])
        if full:
            count = nk
            for k in range(nk):
                firing[k] = k
            lo = 0
            hi = nx
        area = 0.0
        moment = 0.0
        for x in range(lo, hi):
            agg = 0.0
            for j in range(count):
                k = firing[j]
                m = min(act[b, k], out_mf[k, x])
                if m > agg:
                    agg = m
            area += agg
            moment += agg * universe[x]
        c = moment / area if area > 0.0 else 0.0
        out[b] = 0.0 if abs(c) < zero_tolerance else c


@njit()
def _memberships(x: np.ndarray, breakpoints: np.ndarray, out: np.ndarray) -> None:
    """:func:`trapezoid` of ``x`` (n,) for each row (a, b, c, d) of ``breakpoints`` (k, 4) into ``out`` (n, k),
    compiled: the same operations, so the same numbers."""
    for j in range(breakpoints.shape[0]):
        a, b, c, d = breakpoints[j, 0], breakpoints[j, 1], breakpoints[j, 2], breakpoints[j, 3]
        for i in range(x.shape[0]):
            v = x[i]
            if a == -np.inf:
                up = 1.0
            elif b > a:
                up = min(max((v - a) / (b - a), 0.0), 1.0)
            else:
                up = 1.0 if v >= a else 0.0
            if d == np.inf:
                down = 1.0
            elif d > c:
                down = min(max((d - v) / (d - c), 0.0), 1.0)
            else:
                down = 1.0 if v <= d else 0.0
            out[i, j] = min(up, down)


@njit()
def _rule_strengths(mv: np.ndarray, mt: np.ndarray, rules: np.ndarray, out: np.ndarray) -> None:
    """Mamdani min inference with max aggregation per output set: ``out[n, k]`` = the largest
    ``min(mv[n, i], mt[n, j])`` over the rules ``(i, j)`` whose output is ``k`` (0 for a set no rule fires)."""
    for n in range(mv.shape[0]):
        for k in range(out.shape[1]):
            out[n, k] = 0.0
        for i in range(rules.shape[0]):
            for j in range(rules.shape[1]):
                w = min(mv[n, i], mt[n, j])
                k = rules[i, j]
                if w > out[n, k]:
                    out[n, k] = w
