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

Polynomials are numpy coefficient arrays, highest power first (``numpy.polyval`` order), so nothing here needs
python-control; :func:`to_control` converts when you want its plotting.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from .params import PlantParams

__all__ = [
    "TransferFunction",
    "rigid_transfer_functions",
    "elastic_state_space",
    "modes",
    "ModalData",
    "matched_pole_zero",
    "zoh_state_space",
    "ss_to_tf",
    "pi_controller_z",
    "pi_from_continuous",
    "butterworth_z",
    "pade22",
    "closed_loop_poles",
    "to_control",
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


def ss_to_tf(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, input_index: int = 0, dt: float | None = None) -> TransferFunction:
    """Transfer function of one input of a single-output state-space model."""
    num, den = signal.ss2tf(a, b, c, d, input=input_index)
    num = np.trim_zeros(np.atleast_2d(num)[0], "f")
    return TransferFunction(num if num.size else np.zeros(1), den, dt)


def matched_pole_zero(tf: TransferFunction, dt: float) -> TransferFunction:
    """Matched pole-zero discretisation: poles and zeros map by ``e^{sT}``; the gain is matched at high frequency
    (``s -> inf`` against ``z = -1``) when the model is biproper, else at DC.  Zeros at infinity are left out."""
    zeros = np.exp(tf.zeros * dt)
    poles = np.exp(tf.poles * dt)
    num = np.real_if_close(np.poly(zeros)) if zeros.size else np.ones(1)
    den = np.real_if_close(np.poly(poles))
    num, den = np.real(num), np.real(den)
    if len(tf.num) == len(tf.den):
        target = tf.num[0] / tf.den[0]
        here = np.polyval(num, -1.0) / np.polyval(den, -1.0)
    else:
        target = np.polyval(tf.num, 0.0) / np.polyval(tf.den, 0.0)
        here = np.polyval(num, 1.0) / np.polyval(den, 1.0)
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


def pade22(dt: float) -> TransferFunction:
    """The (2,2) Pade approximant of ``e^{-sT}``: ``(T^2 s^2 - 6 T s + 12) / (T^2 s^2 + 6 T s + 12)``."""
    return TransferFunction(np.array([dt**2, -6 * dt, 12.0]), np.array([dt**2, 6 * dt, 12.0]))


def closed_loop_poles(loop: TransferFunction) -> np.ndarray:
    """Poles of ``L / (1 + L)`` for the open loop ``L`` (negative feedback)."""
    n = len(loop.den)
    num = np.concatenate([np.zeros(max(n - len(loop.num), 0)), loop.num])
    return np.roots(np.polyadd(loop.den, num))


def to_control(tf: TransferFunction):  # noqa: ANN201 - python-control is optional
    """A ``control.TransferFunction`` (needs python-control)."""
    import control

    return control.tf(tf.num, tf.den) if tf.dt is None else control.tf(tf.num, tf.den, tf.dt)
