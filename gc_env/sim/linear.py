"""Linear models of the rig, derived from :class:`gc_env.PlantParams` (sections II-IV of the paper).

* :func:`rigid_transfer_functions`: the rigid-cable model of Table 1 as transfer functions, torque -> payload tension
  ``G(s) = (m1 / (R M)) s / (s + d/M)`` and external force -> payload tension
  ``D(s) = -((M - m1) / M) (s + d/(M - m1)) / (s + d/M)`` with ``M = m1 + m2 + J/R^2``, ``d = D/R^2``
  (Table 2: ``21 s/(s + 0.055)`` and ``-0.8 (s + 0.0688)/(s + 0.055)``).
* :func:`elastic_state_space`: the elastic-cable model linearised at payload height ``z`` (sliding friction off,
  viscous damping on): 3 bodies, 6 states, inputs (motor torque, external force), output the payload tension.
  Second-order strain terms of the simulation are dropped (relative size ~1e-4).
* Discretisation as the paper does it: matched pole-zero for the plant (mapping poles and zeros ``s -> e^{sT}``
  by hand, since python-control 0.10's ``c2d(..., "matched")`` returns NaN for a zero at s = 0), ZOH for state
  space, the bilinear transform for the controller, the 2nd-order Butterworth filter and the (2,2) Pade delay.
* :func:`elastic_transfer_functions`: the elastic model's minimal transfer functions (the unobservable rigid-body
  position removed, so the zero at s = 0 is exact) for the root loci and the Bode plots.
* The PI loop of section III: :func:`continuous_from_pi` (inverse bilinear), :func:`pi_continuous_equivalent`
  (the digital controller with its ZOH and one-sample delay as a continuous system, Pade-approximated, as the
  paper simulates figures 7 and 8), :func:`root_locus` and :func:`stability_limit`.
* Identification on measured arrays (section IV, usable on any rig's data): :func:`sine_response` (a stepped-sine
  lock-in estimate) and :func:`fit_modal_model` (rigid model times lightly damped pole pairs, fitted to a sampled
  frequency response through the exact zero-order hold).

Polynomials are numpy coefficient arrays, highest power first (``numpy.polyval`` order), so nothing here needs
python-control; :func:`to_control` converts when you want its plotting.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg, optimize, signal
from scipy.optimize import linear_sum_assignment

from gc_env.sim.params import PlantParams

__all__ = [
    "ModalData",
    "ModalFit",
    "TransferFunction",
    "butterworth_s",
    "butterworth_z",
    "closed_loop_poles",
    "continuous_from_pi",
    "elastic_state_space",
    "elastic_transfer_functions",
    "fit_modal_model",
    "frequency_response_ss",
    "is_stable",
    "matched_pole_zero",
    "minimal",
    "modes",
    "pade22",
    "pi_continuous_equivalent",
    "pi_controller_z",
    "pi_from_continuous",
    "rigid_transfer_functions",
    "root_locus",
    "sine_response",
    "ss_to_tf",
    "stability_limit",
    "to_control",
    "zoh_state_space",
]


@dataclass(frozen=True)
class TransferFunction:
    """``num(x) / den(x)`` in ``s`` (``dt is None``) or ``z`` (``dt`` = sample period, s)."""

    num: np.ndarray
    den: np.ndarray
    dt: float | None = None

    def __call__(self, x: complex | np.ndarray) -> complex | np.ndarray:
        return np.polyval(self.num, x) / np.polyval(self.den, x)

    @property
    def poles(self) -> np.ndarray:
        return np.roots(self.den)

    @property
    def zeros(self) -> np.ndarray:
        return np.roots(self.num)

    def __mul__(self, other: TransferFunction) -> TransferFunction:
        if self.dt != other.dt:
            raise ValueError(f"cannot multiply transfer functions with dt={self.dt} and dt={other.dt}")
        return TransferFunction(np.polymul(self.num, other.num), np.polymul(self.den, other.den), self.dt)

    def frequency_response(self, freq_hz: np.ndarray) -> np.ndarray:
        """Complex response at frequencies in Hz."""
        w = 2 * np.pi * np.asarray(freq_hz)
        x = 1j * w if self.dt is None else np.exp(1j * w * self.dt)
        return self(x)


def rigid_transfer_functions(p: PlantParams) -> tuple[TransferFunction, TransferFunction]:
    """``(G, D)``: torque (N m) -> payload tension (N) and external force (N) -> payload tension (N), rigid cable."""
    m1 = p.payload_mass
    big_m = p.effective_mass
    d = p.pulley_damping / p.pulley_radius**2
    g = TransferFunction(np.array([m1 / (p.pulley_radius * big_m), 0.0]), np.array([1.0, d / big_m]))
    k = (big_m - m1) / big_m
    dist = TransferFunction(np.array([-k, -k * d / (big_m - m1)]), np.array([1.0, d / big_m]))
    return g, dist


def _stiffness(p: PlantParams, z: float) -> tuple[float, float]:
    ea = p.cable_axial_stiffness
    return ea / (p.payload_cable_length - z), ea / (p.counterweight_cable_length + z)


def elastic_state_space(p: PlantParams, z: float = 0.0, motor_lag: bool = False) -> tuple[np.ndarray, ...]:
    """``(A, B, C, D)`` of the elastic rig linearised at payload height ``z`` (m).

    States ``[z, s, y, z', s', y']`` (payload up, pulley surface ``s = R theta``, counterweight down; deviations from
    static equilibrium, m and m/s), inputs ``[torque (N m), external force (N)]``, output the payload cable tension
    (N, deviation).  With ``motor_lag`` the servo's first-order lag is a 7th state and the torque input is the command.
    """
    m1, m2, r = p.payload_mass, p.counterweight_mass, p.pulley_radius
    k1, k2 = _stiffness(p, z)
    mass = np.diag([m1, p.pulley_inertia / r**2, m2])
    stiff = np.array([[k1, -k1, 0.0], [-k1, k1 + k2, -k2], [0.0, -k2, k2]])
    damp = p.cable_loss_time * stiff + np.diag([0.0, p.pulley_damping / r**2, 0.0])
    inputs = np.array([[0.0, 1.0], [1.0 / r, 0.0], [0.0, 0.0]])
    minv = np.linalg.inv(mass)
    a = np.block([[np.zeros((3, 3)), np.eye(3)], [-minv @ stiff, -minv @ damp]])
    b = np.vstack([np.zeros((3, 2)), minv @ inputs])
    c1 = p.cable_loss_time * k1
    c = np.array([[-k1, k1, 0.0, -c1, c1, 0.0]])
    d = np.zeros((1, 2))
    if motor_lag and p.motor_time_constant > 0:
        tau = p.motor_time_constant
        a = np.block([[a, b[:, :1]], [np.zeros((1, 6)), np.array([[-1.0 / tau]])]])
        b = np.vstack([np.hstack([np.zeros((6, 1)), b[:, 1:]]), np.array([[1.0 / tau, 0.0]])])
        c = np.hstack([c, np.zeros((1, 1))])
    return a, b, c, d


@dataclass(frozen=True)
class ModalData:
    """Oscillatory modes of a linear model: natural frequency (Hz) and damping ratio, ascending frequency."""

    frequency: np.ndarray
    damping: np.ndarray
    poles: np.ndarray


def modes(a: np.ndarray) -> ModalData:
    """Oscillatory (complex) poles of the state matrix ``a`` (continuous time)."""
    ev = np.linalg.eigvals(a)
    osc = ev[ev.imag > 1e-9]
    osc = osc[np.argsort(np.abs(osc))]
    return ModalData(np.abs(osc) / (2 * np.pi), -osc.real / np.abs(osc), osc)


def ss_to_tf(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, input_index: int = 0, dt: float | None = None
) -> TransferFunction:
    """Transfer function of one input of a single-output state-space model."""
    num, den = signal.ss2tf(a, b, c, d, input=input_index)
    num = np.trim_zeros(np.atleast_2d(num)[0], "f")
    return TransferFunction(num if num.size else np.zeros(1), den, dt)


def matched_pole_zero(tf: TransferFunction, dt: float) -> TransferFunction:
    """Matched pole-zero discretisation: poles and zeros map by ``e^{sT}``; the gain is matched at high frequency
    (``s -> inf`` against ``z = -1``) when the model is biproper, else at DC.  Zeros at infinity are left out.

    A strictly proper model with poles or zeros exactly at ``s = 0`` (the elastic ``G(s)``: its DC gain is 0) is
    matched on its low-frequency asymptote instead, ``lim H(s)/s^k`` against ``lim H(z)/((z - 1)/T)^k``, where
    python-control's ``c2d(..., "matched")`` returns NaN.
    """
    zeros = np.exp(tf.zeros * dt)
    poles = np.exp(tf.poles * dt)
    num = np.real_if_close(np.poly(zeros)) if zeros.size else np.ones(1)
    den = np.real_if_close(np.poly(poles))
    num, den = np.real(num), np.real(den)
    if len(tf.num) == len(tf.den):
        target = tf.num[0] / tf.den[0]
        here = np.polyval(num, -1.0) / np.polyval(den, -1.0)
    elif np.polyval(tf.num, 0.0) != 0.0 and np.polyval(tf.den, 0.0) != 0.0:
        target = np.polyval(tf.num, 0.0) / np.polyval(tf.den, 0.0)
        here = np.polyval(num, 1.0) / np.polyval(den, 1.0)
    else:
        zc, pc = tf.zeros, tf.poles
        at_zero_z, at_zero_p = zc == 0, pc == 0
        k = int(at_zero_z.sum() - at_zero_p.sum())
        target = tf.num[np.flatnonzero(tf.num)[0]] / tf.den[0] * np.prod(-zc[~at_zero_z]) / np.prod(-pc[~at_zero_p])
        here = dt**k * np.prod(1 - zeros[~at_zero_z]) / np.prod(1 - poles[~at_zero_p])
        target, here = np.real(target), np.real(here)
    return TransferFunction(num * (target / here), den, dt)


def zoh_state_space(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """Zero-order-hold discretisation of a state-space model."""
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), dt, method="zoh")
    return ad, bd, cd, dd


def pi_controller_z(k2: float, a: float, dt: float, delay: bool = True) -> TransferFunction:
    """``C(z) = K2 (z - a) / (z (z - 1))`` (with the one-sample delay) or ``K2 (z - a)/(z - 1)``."""
    den = np.array([1.0, -1.0, 0.0]) if delay else np.array([1.0, -1.0])
    return TransferFunction(np.array([k2, -k2 * a]), den, dt)


def pi_from_continuous(k: float, b: float, dt: float) -> tuple[float, float]:
    """Bilinear transform of ``C(s) = K (s + b)/s``: returns ``(K2, a)`` with ``K2 = K (1 + bT/2)``,
    ``a = (2 - bT)/(2 + bT)`` (section III)."""
    return k * (1 + b * dt / 2), (2 - b * dt) / (2 + b * dt)


def butterworth_z(sample_rate: float, cutoff: float | None = None) -> TransferFunction:
    """2nd-order Butterworth low-pass (bilinear, prewarped) at ``cutoff`` Hz (default: 1/20 of the sample rate)."""
    fc = sample_rate / 20 if cutoff is None else cutoff
    b, a = signal.butter(2, fc / (sample_rate / 2))
    return TransferFunction(np.asarray(b), np.asarray(a), 1.0 / sample_rate)


def butterworth_s(sample_rate: float, cutoff: float | None = None) -> TransferFunction:
    """The analog prototype of :func:`butterworth_z`: the 2nd-order Butterworth whose bilinear transform (at the
    sample period ``1/sample_rate``, cutoff prewarped) is that digital filter, for continuous-time simulations of
    the filtered loop.  ``butterworth_z(fs)(e^{jwT}) == butterworth_s(fs)(j (2/T) tan(wT/2))``."""
    fc = sample_rate / 20 if cutoff is None else cutoff
    wc = 2.0 * sample_rate * np.tan(np.pi * fc / sample_rate)
    b, a = signal.butter(2, wc, analog=True)
    return TransferFunction(np.asarray(b, dtype=float), np.asarray(a, dtype=float))


def pade22(dt: float) -> TransferFunction:
    """The (2,2) Pade approximant of ``e^{-sT}``: ``(T^2 s^2 - 6 T s + 12) / (T^2 s^2 + 6 T s + 12)``."""
    return TransferFunction(np.array([dt**2, -6 * dt, 12.0]), np.array([dt**2, 6 * dt, 12.0]))


def closed_loop_poles(loop: TransferFunction) -> np.ndarray:
    """Poles of ``L / (1 + L)`` for the open loop ``L`` (negative feedback)."""
    n = len(loop.den)
    num = np.concatenate([np.zeros(max(n - len(loop.num), 0)), loop.num])
    return np.roots(np.polyadd(loop.den, num))


def to_control(tf: TransferFunction):  # -> control.TransferFunction (python-control is optional)
    """A ``control.TransferFunction`` (needs python-control)."""
    import control

    return control.tf(tf.num, tf.den) if tf.dt is None else control.tf(tf.num, tf.den, tf.dt)


# --- the elastic model as minimal transfer functions ---


def _snap_origin(roots: np.ndarray, scale: float, tol: float = 1e-9) -> np.ndarray:
    """Roots within ``tol * scale`` of the origin set to exactly 0 (the structural zero of ``G(s)`` at s = 0)."""
    out = np.array(roots, dtype=complex)
    out[np.abs(out) < tol * scale] = 0.0
    return np.real_if_close(out, tol=1e6)


def _tf_from_roots(zeros: np.ndarray, poles: np.ndarray, gain: float) -> TransferFunction:
    num = gain * np.real(np.poly(zeros)) if len(zeros) else np.array([gain])
    return TransferFunction(np.asarray(num, dtype=float), np.real(np.poly(poles)).astype(float))


def frequency_response_ss(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, freq_hz: np.ndarray, dt: float | None = None, input_index: int = 0
) -> np.ndarray:
    """Complex response of one input of a single-output state-space model at ``freq_hz`` (continuous, or discrete
    with sample period ``dt``), by solving ``(x I - A) v = B`` rather than through polynomials, which lose the
    lightly damped modes' accuracy."""
    w = 2 * np.pi * np.atleast_1d(np.asarray(freq_hz, dtype=float))
    x = 1j * w if dt is None else np.exp(1j * w * dt)
    n = a.shape[0]
    mats = x[:, None, None] * np.eye(n)[None] - a[None]
    v = np.linalg.solve(mats, np.broadcast_to(b[:, input_index], (len(x), n))[..., None])[..., 0]
    return v @ c[0] + d[0, input_index]


def _invariant_zeros(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Finite zeros of a single-input single-output system: the generalised eigenvalues of the Rosenbrock pencil
    (no polynomial coefficients, which would lose the lightly damped zeros)."""
    n = a.shape[0]
    pencil = np.block([[a, b], [c, d]])
    mass = np.zeros_like(pencil)
    mass[:n, :n] = np.eye(n)
    ev = linalg.eigvals(pencil, mass)
    return ev[np.isfinite(ev) & (np.abs(ev) < 1e12)]


def elastic_transfer_functions(
    p: PlantParams, z: float = 0.0, motor_lag: bool = False
) -> tuple[TransferFunction, TransferFunction]:
    """``(G, D)`` of the elastic rig at payload height ``z``: torque (N m; with ``motor_lag`` the servo command) ->
    payload tension (N), and external force (N) -> payload tension, as minimal transfer functions.

    The payload position itself is unobservable from the tension (only the stretches ``s - z`` and ``y - s`` load
    the cables), so :func:`elastic_state_space` is first reduced to the stretches and the velocities; ``G`` then
    has its zero at s = 0 exactly, which :func:`matched_pole_zero` and the root loci rely on.
    """
    a, b, c, d = elastic_state_space(p, z, motor_lag)
    n = a.shape[0]
    # [z, s, y, z', s', y', (lag)] -> [s - z, y - s, z', s', y', (lag)]
    m = np.zeros((n - 1, n))
    m[0, :2] = [-1.0, 1.0]
    m[1, 1:3] = [-1.0, 1.0]
    m[2:, 3:] = np.eye(n - 3)
    m_pinv = np.linalg.pinv(m)
    ar, br, cr = m @ a @ m_pinv, m @ b, c @ m_pinv
    out = []
    poles = np.linalg.eigvals(ar)
    scale = float(np.max(np.abs(poles)))
    poles = _snap_origin(poles, scale)
    for i in range(b.shape[1]):
        zeros = _invariant_zeros(ar, br[:, i : i + 1], cr, d[:, i : i + 1])
        zeros = _snap_origin(zeros, scale)
        unit = _tf_from_roots(zeros, poles, 1.0)
        s0 = np.array([1.0 / (2 * np.pi)])  # 1 rad/s, away from every pole and zero
        gain = frequency_response_ss(ar, br, cr, d, s0, input_index=i)[0] / unit.frequency_response(s0)[0]
        out.append(_tf_from_roots(zeros, poles, float(np.real(gain))))
    return out[0], out[1]


# --- the PI loop of section III ---


def minimal(tf: TransferFunction, tol: float = 1e-9) -> TransferFunction:
    """``tf`` with coincident pole-zero pairs cancelled (e.g. the PI integrator against ``G``'s zero at DC)."""
    zeros, poles = list(tf.zeros), list(tf.poles)
    lead = tf.num[np.flatnonzero(tf.num)[0]] / tf.den[0] if np.any(tf.num) else 0.0
    for zr in list(zeros):
        dist = [abs(zr - pr) for pr in poles]
        if dist and min(dist) <= tol * (1 + abs(zr)):
            poles.pop(int(np.argmin(dist)))
            zeros.remove(zr)
    out = _tf_from_roots(np.asarray(zeros), np.asarray(poles), float(np.real(lead)))
    return TransferFunction(out.num, out.den, tf.dt)


def continuous_from_pi(k2: float, a: float, dt: float) -> tuple[float, float]:
    """Inverse of :func:`pi_from_continuous`: ``(K, b)`` of ``C(s) = K (s + b)/s`` whose bilinear transform is
    ``K2 (z - a)/(z - 1)``: ``b = 2 (1 - a)/(T (1 + a))``, ``K = K2 (1 + a)/2``."""
    return k2 * (1 + a) / 2, 2 * (1 - a) / (dt * (1 + a))


def pi_continuous_equivalent(k2: float, a: float, dt: float, delay: bool = True) -> TransferFunction:
    """The digital PI as a continuous system, as the paper simulates figures 7 and 8: the zero-order hold times
    ``C(z)`` at ``z = e^{sT}``, every ``e^{-sT}`` replaced by its (2,2) Pade approximant ``P(s)``:

        (1 - e^{-sT})/(s T) * K2 (z - a)/(z (z - 1))  =  K2 P (1 - a P) / (s T)      (without ``delay``: no ``P``)

    The ``1/T`` belongs to the sampler (an impulse train of weight T per sample); the paper's formula leaves it
    implicit, and without it the integral gain would be off by the sample rate.
    """
    pade = pade22(dt)
    pn, pd = pade.num, pade.den
    lead = np.polysub(pd, a * pn)  # (1 - a P) = (pd - a pn)/pd
    num = k2 * (np.polymul(lead, pn) if delay else lead)
    den = np.polymul(np.polymul(pd, pd) if delay else pd, np.array([dt, 0.0]))
    return TransferFunction(num, den)


def root_locus(loop: TransferFunction, gains: np.ndarray) -> np.ndarray:
    """Closed-loop poles of ``1 + k L = 0`` for each gain (rows), the columns kept continuous along the locus."""
    n = len(loop.den)
    num = np.concatenate([np.zeros(max(n - len(loop.num), 0)), loop.num])
    rows = []
    prev: np.ndarray | None = None
    for k in np.asarray(gains, dtype=float):
        r = np.roots(np.polyadd(loop.den, k * num))
        if prev is not None and len(r) == len(prev):
            _, order = linear_sum_assignment(np.abs(prev[:, None] - r[None, :]))
            r = r[order]
        rows.append(r)
        prev = r
    return np.array(rows)


def is_stable(poles: np.ndarray, dt: float | None = None, margin: float = 0.0) -> bool:
    """All poles in the open left half plane (``dt is None``) or inside the unit circle."""
    poles = np.asarray(poles)
    if dt is None:
        return bool(np.all(poles.real < -margin))
    return bool(np.all(np.abs(poles) < 1.0 - margin))


def stability_limit(loop: TransferFunction, k_max: float = 1e4, k_min: float = 1e-8, points: int = 400) -> float:
    """The gain ``k*`` at which ``1 + k L`` first becomes unstable (scanning ``[k_min, k_max]`` geometrically, then
    bisecting); ``inf`` if it stays stable, ``0`` if unstable already at ``k_min``."""
    gains = np.geomspace(k_min, k_max, points)

    def stable(k: float) -> bool:
        return is_stable(closed_loop_poles(TransferFunction(k * loop.num, loop.den, loop.dt)), loop.dt)

    if not stable(gains[0]):
        return 0.0
    lo = gains[0]
    for k in gains[1:]:
        if not stable(k):
            hi = k
            break
        lo = k
    else:
        return float("inf")
    for _ in range(60):
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return float(lo)


# --- identification on measured arrays (section IV) ---


def sine_response(u: np.ndarray, y: np.ndarray, freq_hz: float, dt: float) -> complex:
    """Complex gain ``Y/U`` at ``freq_hz`` from a stepped-sine record (input ``u``, output ``y``, sampled at ``dt``):
    a least-squares fit of offset, drift, cosine and sine to each signal, the lock-in amplifier a signal generator
    is read with.  The drift term absorbs the slow rigid-body response; the record need not hold whole periods."""
    k = np.arange(len(u))
    wt = 2 * np.pi * freq_hz * dt * k
    basis = np.column_stack([np.ones_like(wt), k / max(len(k), 1), np.cos(wt), np.sin(wt)])
    cu = np.linalg.lstsq(basis, np.asarray(u, dtype=float), rcond=None)[0]
    cy = np.linalg.lstsq(basis, np.asarray(y, dtype=float), rcond=None)[0]
    return complex((cy[2] - 1j * cy[3]) / (cu[2] - 1j * cu[3]))


def _series(sections: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, ...]:
    """State space of proper first/second-order sections in series (each realised on its own: well conditioned)."""
    a = np.zeros((0, 0))
    b = np.zeros((0, 1))
    c = np.zeros((1, 0))
    d = np.ones((1, 1))
    for num, den in sections:
        a2, b2, c2, d2 = signal.tf2ss(num, den)
        n1, n2 = a.shape[0], a2.shape[0]
        a = np.block([[a, np.zeros((n1, n2))], [b2 @ c, a2]])
        b = np.vstack([b, b2 @ d])
        c = np.hstack([d2 @ c, c2])
        d = d2 @ d
    return a, b, c, d


def _zpk_ss(zeros: np.ndarray, poles: np.ndarray, gain: float) -> tuple[np.ndarray, ...]:
    sos = signal.zpk2sos(zeros, poles, gain, analog=True)
    return _series([(np.trim_zeros(s[:3], "f") if np.any(s[:3]) else np.zeros(1), np.trim_zeros(s[3:], "f")) for s in sos])


@dataclass(frozen=True)
class ModalFit:
    """A linear model fitted to a measured frequency response: ``fixed(s)`` (the known part, e.g. the rigid
    ``G(s)`` and the servo lag) times ``gain * prod(zero pairs) (1 + s/real_zero) / prod(pole pairs)``, each pair
    normalised to unit DC gain.  Frequencies in Hz, ``real_zero`` in rad/s (``inf``: none)."""

    gain: float
    frequency: np.ndarray
    damping: np.ndarray
    zero_frequency: np.ndarray
    zero_damping: np.ndarray
    real_zero: float
    fixed: TransferFunction
    dt: float | None
    rms_log_error: float
    """RMS of ``|log(H_fit / H_measured)|`` over the fitted points (0.01 = 1%)"""
    extras: dict = field(default_factory=dict, compare=False)

    @staticmethod
    def _pairs(freq: np.ndarray, damping: np.ndarray) -> np.ndarray:
        w = 2 * np.pi * np.asarray(freq)
        zeta = np.asarray(damping)
        half = -zeta * w + 1j * w * np.sqrt(np.clip(1 - zeta**2, 0, None))
        return np.concatenate([half, np.conj(half)])

    @property
    def pole_pairs(self) -> np.ndarray:
        """The fitted oscillatory poles, rad/s (upper half plane, ascending frequency)."""
        return self._pairs(self.frequency, self.damping)[: len(self.frequency)]

    @property
    def zero_pairs(self) -> np.ndarray:
        return self._pairs(self.zero_frequency, self.zero_damping)[: len(self.zero_frequency)]

    def zpk(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Zeros, poles (rad/s) and high-frequency gain of the whole fitted model."""
        zp = self._pairs(self.zero_frequency, self.zero_damping)
        pp = self._pairs(self.frequency, self.damping)
        zr = [] if not np.isfinite(self.real_zero) else [-self.real_zero]
        zeros = np.concatenate([self.fixed.zeros, zp, zr]).astype(complex)
        poles = np.concatenate([self.fixed.poles, pp]).astype(complex)
        # unit-DC normalisation of each factor: prod|p|^2 / prod|z|^2, the real zero by 1/c
        norm = np.prod(np.abs(pp)) / np.prod(np.abs(zp)) if len(pp) else 1.0
        if zr:
            norm /= self.real_zero
        lead = self.fixed.num[np.flatnonzero(self.fixed.num)[0]] / self.fixed.den[0]
        return zeros, poles, float(self.gain * norm * lead)

    def transfer_function(self) -> TransferFunction:
        zeros, poles, k = self.zpk()
        return _tf_from_roots(zeros, poles, k)

    def state_space(self) -> tuple[np.ndarray, ...]:
        """Continuous state space (cascaded sections), discretised by ZOH if the fit was to sampled data."""
        ss = _zpk_ss(*self.zpk())
        return ss if self.dt is None else zoh_state_space(*ss, self.dt)

    def frequency_response(self, freq_hz: np.ndarray) -> np.ndarray:
        return frequency_response_ss(*self.state_space(), freq_hz, self.dt)


def _local_maxima(x: np.ndarray) -> np.ndarray:
    return np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:])) + 1


def fit_modal_model(
    freq_hz: np.ndarray,
    response: np.ndarray,
    fixed: TransferFunction,
    dt: float | None = None,
    n_pairs: int = 2,
    real_zero: bool = True,
    guess: tuple[np.ndarray, np.ndarray] | None = None,
) -> ModalFit:
    """Fit :class:`ModalFit` to a measured complex frequency response (``freq_hz``, ``response``).

    Structure (section IV: "two sets of complex conjugate poles" on top of the rigid model): ``n_pairs`` lightly
    damped pole pairs, ``n_pairs - 1`` zero pairs (the anti-resonances between them), an optional real zero (the
    cable's material damping) and a gain, times the known ``fixed`` part.  With ``dt`` the model is discretised
    by the exact zero-order hold before comparing, so a response measured through a sampled loop (command held
    over each period, tension sampled) is fitted without approximation.  Residuals: ``log(H_fit/H_meas)`` (real:
    relative magnitude, imaginary: phase), so the resonances and the valleys weigh alike.  ``guess``: initial
    (pole-pair frequencies, zero-pair frequencies) in Hz; default from the response's largest peaks and the
    valleys between them.
    """
    freq_hz = np.asarray(freq_hz, dtype=float)
    response = np.asarray(response, dtype=complex)
    if guess is None:
        mag = np.abs(response)
        peaks = _local_maxima(mag)
        if len(peaks) < n_pairs:
            raise ValueError(f"found {len(peaks)} resonance peak(s) in the response; {n_pairs} needed (widen the band)")
        peaks = np.sort(peaks[np.argsort(mag[peaks])[-n_pairs:]])
        valleys = [lo + int(np.argmin(mag[lo : hi + 1])) for lo, hi in itertools.pairwise(peaks)]
        guess = (freq_hz[peaks], freq_hz[np.asarray(valleys, dtype=int)])
    f0, fz0 = (np.asarray(g, dtype=float) for g in guess)
    nz = n_pairs - 1

    def unpack(x: np.ndarray) -> ModalFit:
        e = np.exp(x)
        return ModalFit(
            gain=e[0],
            frequency=e[1 : 1 + n_pairs],
            damping=e[1 + n_pairs : 1 + 2 * n_pairs],
            zero_frequency=e[1 + 2 * n_pairs : 1 + 2 * n_pairs + nz],
            zero_damping=e[1 + 2 * n_pairs + nz : 1 + 2 * n_pairs + 2 * nz],
            real_zero=e[-1] if real_zero else np.inf,
            fixed=fixed,
            dt=dt,
            rms_log_error=np.nan,
        )

    def residual(x: np.ndarray) -> np.ndarray:
        r = np.log(unpack(x).frequency_response(freq_hz) / response)
        r = r.real + 1j * np.angle(np.exp(1j * r.imag))  # wrap the phase difference
        return np.concatenate([r.real, r.imag])

    x0 = np.log(np.concatenate([[1.0], f0, np.full(n_pairs, 0.05), fz0, np.full(nz, 0.05), [1e3] if real_zero else []]))
    lo = np.log(np.concatenate([[1e-3], f0 / 2, np.full(n_pairs, 1e-4), fz0 / 2, np.full(nz, 1e-4), [1.0] if real_zero else []]))
    hi = np.log(np.concatenate([[1e3], f0 * 2, np.full(n_pairs, 0.9), fz0 * 2, np.full(nz, 0.9), [1e6] if real_zero else []]))
    sol = optimize.least_squares(residual, x0, bounds=(lo, hi), x_scale="jac")
    fit = unpack(sol.x)
    rms = float(np.sqrt(np.mean(np.abs(np.log(fit.frequency_response(freq_hz) / response)) ** 2)))
    return ModalFit(**{**fit.__dict__, "rms_log_error": rms, "extras": {"success": sol.success, "nfev": sol.nfev}})
