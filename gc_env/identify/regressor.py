"""The fit's first stage and what the log gives without simulating it: the segments from rest, the rigid model's
linear regressor, the slow breakaways' torque and the gauge's noise at the quiet rests.

The rigid regressor (:func:`rigid_regressor`) is linear in its parameters, on zero-phase-filtered derivatives of the
encoder angle, so it needs no starting point: it gives the output-error stages of :mod:`gc_env.identify.fit` theirs.
Its covariances, like the stages', are cluster-robust (:func:`sandwich_covariance`): samples within a block of
:data:`BLOCK_SECONDS` are correlated.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from gc_env.sim.params import PlantParams

from .log import Log

__all__ = [
    "BLOCK_SECONDS",
    "QUIET_SECONDS",
    "REST_SECONDS",
    "Regression",
    "breakaway_torque",
    "find_segments",
    "gauge_noise",
    "rigid_regressor",
    "sandwich_covariance",
]

#: a rest: the encoder still for this long (s); the cable modes have decayed and the next segment starts from rest
REST_SECONDS = 0.6
#: the low-pass of the rigid regressor (Hz): below the cable modes (about 18 Hz and 28 Hz)
REGRESSOR_CUTOFF = 6.0
#: the torque balance's low-pass (Hz): lower still, where the counterweight follows the pulley
TORQUE_CUTOFF = 6.0
#: pulley speed above which the regressor takes a sample as sliding (rad/s; many Stribeck velocities)
SLIDING_SPEED = 2.0
#: a load cell's force must spread this much (N, std) to calibrate the gauge
LOAD_CELL_SPREAD = 0.01
#: the residuals' blocks (s) for the cluster-robust covariance: samples within a block are correlated
BLOCK_SECONDS = 1.0
#: a quiet rest for the gauge's noise: the encoder still this long (s), the payload's cable done ringing
QUIET_SECONDS = 1.0


def find_segments(log: Log, params: PlantParams) -> list[tuple[int, int]]:
    """Sample ranges of the log that each start from rest (the encoder still for :data:`REST_SECONDS`) and run to
    the next such start (the last to the end of the log)."""
    w = round(REST_SECONDS * params.sample_rate)
    c = log.encoder_counts
    moved = np.concatenate([[True], c[1:] != c[:-1]])
    # still[k]: no count changed over samples k - w + 1 .. k
    last_move = np.maximum.accumulate(np.where(moved, np.arange(len(c)), 0))
    still = np.arange(len(c)) - last_move >= w
    starts = []
    k = 0
    while k < len(c):
        if still[k]:
            starts.append(k)
            # the next start: after the payload has moved again
            nxt = np.flatnonzero(moved[k:])
            if nxt.size == 0:
                break
            k += int(nxt[0])
        k += 1
    if not starts:
        return []
    bounds = [*starts, len(c)]
    return [(a, b) for a, b in itertools.pairwise(bounds) if b - a > 1]


def breakaway_torque(log: Log, params: PlantParams, segments: Sequence[tuple[int, int]], imbalance: float) -> float:
    """The static friction from the log's slow breakaways: the median net torque on the pulley (command plus
    ``imbalance``, the regressor's ``c0``) at the sample where the encoder first moves after a rest, over the
    breakaways under a slowly changing command (a step's breakaway overshoots), N m; NaN without any."""
    u = log.command * params.max_torque
    applied = np.concatenate([[u[0], u[0]], u[:-2]])  # the torque over the period before sample k
    torques = []
    for a, b in segments:
        c = log.encoder_counts[a:b]
        moved = np.flatnonzero(c != c[0])
        if moved.size == 0 or moved[0] < 2:
            continue
        k = a + int(moved[0])
        net = applied[k] + imbalance
        # slow: the command changed by under 3% of the net torque per sample over the 5 samples before
        slope = np.abs(np.diff(applied[max(k - 6, 0) : k + 1]))
        if slope.size and slope.max() < 0.03 * abs(net):
            torques.append(abs(net))
    return float(np.median(torques)) if torques else math.nan


def gauge_noise(log: Log, params: PlantParams) -> tuple[float, float]:
    """The gauge's noise (V, std) and its standard error from the log's quiet rests (the encoder still for
    :data:`QUIET_SECONDS` under an unchanged command: the tension is constant there): maximum likelihood of a
    normal reading quantised by the A/D (each rest its own mean, one noise), by ``scipy.optimize.minimize``; the
    standard error from the likelihood's curvature.  The noise is below the A/D's step, where ``std^2 - lsb^2 / 12``
    would be biased."""
    from scipy.special import ndtr

    fs = params.sample_rate
    w = round(QUIET_SECONDS * fs)
    c = log.encoder_counts
    moved = np.concatenate([[True], c[1:] != c[:-1]])
    last_move = np.maximum.accumulate(np.where(moved, np.arange(len(c)), 0))
    u = log.command
    changed = np.concatenate([[True], u[1:] != u[:-1]])
    last_change = np.maximum.accumulate(np.where(changed, np.arange(len(u)), 0))
    since = np.arange(len(c)) - np.maximum(last_move, last_change)
    quiet = since >= w
    stretch = np.maximum(last_move, last_change)[quiet]
    values = log.gauge_V[quiet]
    if values.size < 100:
        raise ValueError(
            f"the log has {values.size} samples of quiet rest (encoder and command still for {QUIET_SECONDS:g} s): "
            f"too few for the gauge's noise (the plan starts with a 5 s rest)"
        )
    ids, inverse = np.unique(stretch, return_inverse=True)
    lsb = params.adc_lsb
    means0 = np.array([values[inverse == j].mean() for j in range(len(ids))])

    def nll(theta: np.ndarray) -> float:
        sigma = math.exp(theta[0])
        mu = theta[1:][inverse]
        p = ndtr((values + 0.5 * lsb - mu) / sigma) - ndtr((values - 0.5 * lsb - mu) / sigma)
        return -float(np.sum(np.log(np.maximum(p, 1e-300))))

    theta0 = np.concatenate([[math.log(max(float(np.std(values - means0[inverse])), lsb / 10))], means0])
    sol = optimize.minimize(nll, theta0, method="L-BFGS-B")
    sigma = math.exp(sol.x[0])

    # the curvature of the profile likelihood in log sigma (the means re-fitted), by central differences
    def profile(ls: float) -> float:
        inner = optimize.minimize(lambda m: nll(np.concatenate([[ls], m])), sol.x[1:], method="L-BFGS-B")
        return float(inner.fun)

    h = 0.02
    curv = (profile(sol.x[0] + h) - 2 * float(sol.fun) + profile(sol.x[0] - h)) / h**2
    se_log = 1.0 / math.sqrt(curv) if curv > 0 else math.inf
    return sigma, sigma * se_log


@dataclass(frozen=True)
class Regression:
    """The rigid regressor's estimates (``rigid_inertia`` kg m^2, ``pulley_damping`` N m s/rad,
    ``coulomb_friction`` N m, ``imbalance`` = R g (m2 - m1) + servo offset, N m; ``gauge_m1`` = gauge gain x m1,
    V s^2/m; ``gauge_at_rest`` = gauge_m1 g + gauge offset, V; ``stretch`` = m1 L1 / EA, s^2; with a load cell
    ``gauge_gain``) and the cluster-robust covariance of each regression (names -> matrix)."""

    values: dict[str, float]
    covariances: dict[tuple[str, ...], np.ndarray]
    sliding: np.ndarray
    """the samples the torque regression used: well inside a slide (one way for 0.1 s either side)"""


def _filtered(x: np.ndarray, fs: float, cutoff: float = 0.0) -> np.ndarray:
    b, a = signal.butter(4, (cutoff or REGRESSOR_CUTOFF) / (0.5 * fs))
    return signal.filtfilt(b, a, x)


def rigid_regressor(log: Log, params: PlantParams, segments: Sequence[tuple[int, int]]) -> Regression:
    """The rigid model's two regressions, linear in their parameters, on filtered derivatives of the encoder angle:

    * torque, on sliding samples: ``u = I a + D w + Tc sgn(w) - c0`` with ``I = J + R^2 (m1 + m2)`` and
      ``c0 = R g (m2 - m1) + servo offset``;
    * gauge, on every sample: ``V = k R a + V0 - s V''`` with ``k = gauge_gain * m1``, ``V0 = k g + go`` (the
      reading at rest) and ``s = m1 L1 / EA`` (the payload's cable stretch: near the modes the payload overshoots
      the pulley).
    """
    fs = params.sample_rate
    res = params.encoder_resolution
    theta = np.zeros(len(log))
    tq = np.zeros(len(log))
    force = np.zeros(len(log)) if log.external_force is None else log.external_force
    u = log.command * params.max_torque
    # the torque over (k - 1, k] is the command issued at k - 2 (one sample of delay): centred on sample k, the
    # mean of the commands issued at k - 2 and k - 1
    applied = np.concatenate([[u[0], u[0]], 0.5 * (u[:-2] + u[1:-1])])
    mask_slide = np.zeros(len(log), dtype=bool)
    mask_all = np.zeros(len(log), dtype=bool)
    w_all = np.zeros(len(log))
    w_slow = np.zeros(len(log))
    a_slow = np.zeros(len(log))
    a_all = np.zeros(len(log))
    v_all = np.zeros(len(log))
    f_all = np.zeros(len(log))
    edge = round(0.1 * fs)
    for a, b in segments:
        th = _filtered(log.encoder_counts[a:b] * res, fs) if b - a > 30 else log.encoder_counts[a:b] * res
        w = np.gradient(th, 1.0 / fs)
        acc = np.gradient(w, 1.0 / fs)
        theta[a:b] = th
        w_all[a:b], a_all[a:b] = w, acc
        # the torque balance on a lower cutoff: the counterweight on its cable overshoots the pulley too
        th_slow = _filtered(th, fs, TORQUE_CUTOFF) if b - a > 30 else th
        w_slow[a:b] = np.gradient(th_slow, 1.0 / fs)
        a_slow[a:b] = np.gradient(w_slow[a:b], 1.0 / fs)
        tq[a:b] = _filtered(applied[a:b], fs, TORQUE_CUTOFF) if b - a > 30 else applied[a:b]
        v_all[a:b] = _filtered(log.gauge_V[a:b], fs) if b - a > 30 else log.gauge_V[a:b]
        f_all[a:b] = _filtered(force[a:b], fs) if b - a > 30 else force[a:b]
        inner = np.zeros(b - a, dtype=bool)
        inner[edge : b - a - edge] = True
        fast = np.abs(w) > SLIDING_SPEED
        # a sample well inside a slide: sliding the same way for 0.1 s either side
        sgn = np.sign(w) * fast
        steady = signal.convolve(sgn, np.ones(2 * edge + 1), mode="same")
        mask_slide[a:b] = inner & (np.abs(steady) >= 2 * edge + 1 - 1e-9)
        mask_all[a:b] = inner
    s = mask_slide
    if s.sum() < 50:
        raise ValueError("the log has too little sliding motion to identify the inertia and the friction")
    r = params.pulley_radius
    blocks = (np.arange(len(log)) // round(BLOCK_SECONDS * fs)).astype(np.int64)
    # an external force F on the payload adds R F to the torque balance and -gg F to the gauge
    A = np.column_stack([a_slow[s], w_slow[s], np.sign(w_slow[s]), -np.ones(s.sum())])
    coef, cov_t = _ols(A, tq[s] + r * f_all[s], blocks[s])
    m = mask_all
    # the payload's acceleration is the pulley's less the cable stretch's, e1'' = (L1 / EA) T1'' = (L1 / EA) V'' / gg:
    # near the modes the payload on its cable overshoots the pulley (x1.15 at 6 Hz), so V'' is a regressor too
    vpp = np.zeros(len(log))
    for a, b in segments:
        vpp[a:b] = np.gradient(np.gradient(v_all[a:b], 1.0 / fs), 1.0 / fs)
    # a load cell calibrates the gauge only where its force varies (a constant one is the reading at rest's)
    load_cell = log.external_force is not None and float(np.std(log.external_force)) > LOAD_CELL_SPREAD
    G = np.column_stack([r * a_all[m], np.ones(m.sum()), -vpp[m]] + ([-f_all[m]] if load_cell else []))
    gcoef, cov_g = _ols(G, v_all[m], blocks[m])
    names_t = ("rigid_inertia", "pulley_damping", "coulomb_friction", "imbalance")
    names_g = ("gauge_m1", "gauge_at_rest", "stretch") + (("gauge_gain",) if load_cell else ())
    values = dict(zip(names_t, map(float, coef), strict=True)) | dict(zip(names_g, map(float, gcoef), strict=True))
    return Regression(values, {names_t: cov_t, names_g: cov_g}, mask_slide)


def _ols(A: np.ndarray, y: np.ndarray, blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least squares ``A c = y`` and the covariance of ``c`` robust to correlation within ``blocks`` (the sandwich
    ``(A'A)^-1 (sum_b A_b' e_b e_b' A_b) (A'A)^-1``)."""
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return coef, sandwich_covariance(A, y - A @ coef, blocks)


def sandwich_covariance(J: np.ndarray, e: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """Cluster-robust covariance of least-squares coefficients with Jacobian ``J`` and residuals ``e``."""
    scores = J * e[:, None]
    order = np.argsort(blocks, kind="stable")
    _, first = np.unique(blocks[order], return_index=True)
    sums = np.add.reduceat(scores[order], first, axis=0)
    bread = np.linalg.pinv(J.T @ J)
    n_blocks = len(first)
    correction = n_blocks / max(n_blocks - 1, 1)
    return correction * bread @ (sums.T @ sums) @ bread
