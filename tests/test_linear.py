"""gc_env.sim.linear against the paper's numbers and against closed-form results (no numbers printed once)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from gc_env import PlantParams
from gc_env.sim import linear as lin

P = PlantParams()
T = P.sample_period


def alpha(p: PlantParams) -> float:
    """The rigid rig's inertia about the pulley, J + R^2 (m1 + m2) (section III's alpha)."""
    return p.pulley_inertia + p.pulley_radius**2 * (p.payload_mass + p.counterweight_mass)


# --- the rigid model ---


def test_rigid_transfer_functions_are_the_papers() -> None:
    """Table 2 gives G(s) = 21 s/(s + 0.055) and D(s) = -0.8 (s + 0.0688)/(s + 0.055) (the scan drops the sign)."""
    g, d = lin.rigid_transfer_functions(P)
    assert g.num[0] / g.den[0] == pytest.approx(21.0, rel=2e-3)
    assert g.zeros == pytest.approx([0.0])
    assert g.poles == pytest.approx([-0.055], rel=1e-2)
    assert d.num[0] / d.den[0] == pytest.approx(-0.8, rel=1e-3)
    assert d.zeros == pytest.approx([-0.0688], rel=1e-2)
    assert d.poles == pytest.approx([-0.055], rel=1e-2)


@pytest.mark.parametrize("params", [P, P.replace(payload_mass=0.5, pulley_damping=3e-5, pulley_radius=0.02)])
def test_rigid_transfer_functions_solve_table_1(params: PlantParams) -> None:
    """Table 1 with z = R theta, in Laplace form: alpha s^2 theta + D s theta = Gamma + R F, T1 = m1 R s^2 theta - F,
    so G = m1 R s / (alpha s + D) and D(s) = m1 R^2 s / (alpha s + D) - 1."""
    g, d = lin.rigid_transfer_functions(params)
    s = np.array([0.01j, 0.3 + 1j, 5j, -2.0 + 40j])
    a, damp, m1, r = alpha(params), params.pulley_damping, params.payload_mass, params.pulley_radius
    np.testing.assert_allclose(g(s), m1 * r * s / (a * s + damp), rtol=1e-12)
    np.testing.assert_allclose(d(s), m1 * r**2 * s / (a * s + damp) - 1.0, rtol=1e-12)


def test_matched_pole_zero_of_g_is_the_papers_g_of_z() -> None:
    """Section III: G(z) = (m1 R / alpha) (z - 1)/(z - e^{-D T / alpha}); our gain is matched at z = -1, which
    differs from m1 R / alpha by the factor (1 + e^{-DT/alpha})/2."""
    g, _ = lin.rigid_transfer_functions(P)
    gz = lin.matched_pole_zero(g, T)
    pole = np.exp(-P.pulley_damping * T / alpha(P))
    assert gz.dt == T
    assert gz.zeros == pytest.approx([1.0], abs=1e-15)
    assert gz.poles == pytest.approx([pole], rel=1e-12)
    k = P.payload_mass * P.pulley_radius / alpha(P)
    assert gz.num[0] / gz.den[0] == pytest.approx(k * (1 + pole) / 2, rel=1e-12)


def test_matched_pole_zero_agrees_with_python_control_where_that_works() -> None:
    control = pytest.importorskip("control")
    for tf in (
        lin.TransferFunction(np.array([3.0, 6.0]), np.polymul([1, 1], [1, 5])),
        lin.TransferFunction(np.array([1.0]), np.polymul([1, 1], [1, 5])),
    ):
        ours = lin.matched_pole_zero(tf, T)
        theirs = control.c2d(lin.to_control(tf), T, "matched")
        np.testing.assert_allclose(ours.num, np.ravel(theirs.num[0][0]), rtol=1e-10)
        np.testing.assert_allclose(ours.den, np.ravel(theirs.den[0][0]), rtol=1e-10)


def test_matched_pole_zero_with_a_zero_at_dc_where_python_control_fails() -> None:
    """The elastic G(s) is strictly proper with its zero at s = 0 (DC gain 0): python-control 0.10 returns NaN; we
    match the low-frequency asymptote lim G(s)/s = lim G(z) T/(z - 1)."""
    control = pytest.importorskip("control")
    g, _ = lin.elastic_transfer_functions(P, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = control.c2d(lin.to_control(g), T, "matched")
    assert not np.all(np.isfinite(np.ravel(theirs.num[0][0])))
    gz = lin.matched_pole_zero(g, T)
    assert np.all(np.isfinite(gz.num))
    assert np.min(np.abs(gz.zeros - 1.0)) < 1e-12
    w = 1e-4  # rad/s: far below every pole but the rigid one
    assert gz(np.exp(1j * w * T)) == pytest.approx(g(1j * w), rel=1e-4)
    # below the cable modes the two responses agree (the cable poles and zeros map exactly)
    f = np.array([0.5, 2.0, 5.0])
    np.testing.assert_allclose(np.abs(gz.frequency_response(f)), np.abs(g.frequency_response(f)), rtol=2e-2)


# --- the elastic model ---


@pytest.mark.parametrize("z", [-1.2, 0.0, 1.0])
@pytest.mark.parametrize("motor_lag", [False, True])
def test_elastic_transfer_functions_match_the_state_space(z: float, motor_lag: bool) -> None:
    ss = lin.elastic_state_space(P, z, motor_lag)
    g, d = lin.elastic_transfer_functions(P, z, motor_lag)
    f = np.array([0.01, 1.0, 12.0, 18.0, 22.4, 28.0, 60.0])
    np.testing.assert_allclose(g.frequency_response(f), lin.frequency_response_ss(*ss, f, input_index=0), rtol=1e-7)
    np.testing.assert_allclose(d.frequency_response(f), lin.frequency_response_ss(*ss, f, input_index=1), rtol=1e-7)
    # minimal: the unobservable rigid-body position is gone, the zero at DC is exact
    assert len(g.poles) == ss[0].shape[0] - 1
    assert np.sum(g.zeros == 0) == 1
    ev = np.linalg.eigvals(ss[0])
    ev = ev[np.abs(ev) > 1e-6]
    np.testing.assert_allclose(np.sort_complex(g.poles), np.sort_complex(ev), rtol=1e-9)


def test_elastic_modes_are_the_papers() -> None:
    """Section IV: two lightly damped pairs near 18 Hz and 28 Hz (damping a few percent)."""
    m = lin.modes(lin.elastic_state_space(P, 0.0)[0])
    assert m.frequency == pytest.approx([18.0, 28.0], rel=0.02)
    assert np.all((m.damping > 0.01) & (m.damping < 0.1))


def test_elastic_d_tends_to_the_rigid_d_at_low_frequency() -> None:
    _, d = lin.elastic_transfer_functions(P, 0.0)
    _, dr = lin.rigid_transfer_functions(P)
    f = np.array([0.001, 0.01, 0.1])
    np.testing.assert_allclose(d.frequency_response(f), dr.frequency_response(f), rtol=1e-3)


# --- the PI loop ---


def test_pi_bilinear_round_trip_and_formulas() -> None:
    k, b = 0.01, 40.0
    k2, a = lin.pi_from_continuous(k, b, T)
    assert a == pytest.approx((2 - b * T) / (2 + b * T))
    assert k2 == pytest.approx(k * (1 + b * T / 2))
    assert lin.continuous_from_pi(k2, a, T) == pytest.approx((k, b))


def test_pade22_is_within_the_papers_bound() -> None:
    """Section III: valid to within 5e-3 % for s < 0.5/T."""
    w = np.linspace(0.0, 0.5 / T, 200)
    err = np.abs(lin.pade22(T)(1j * w) - np.exp(-1j * w * T))
    assert err.max() < 5e-5
    assert np.allclose(np.abs(lin.pade22(T)(1j * w)), 1.0)  # all-pass


@pytest.mark.parametrize("delay", [True, False])
def test_pi_continuous_equivalent_is_zoh_times_c_of_e_st(delay: bool) -> None:
    """(1 - e^{-sT})/(sT) C(e^{sT}) with the Pade approximant for e^{-sT}: agrees with the exact expression where
    the approximant is valid, and has the discrete integrator's gain K2 (1 - a)/T."""
    k2, a = 0.02, 0.83
    ceq = lin.pi_continuous_equivalent(k2, a, T, delay=delay)
    cz = lin.pi_controller_z(k2, a, T, delay=delay)
    w = np.linspace(0.5, 0.5 / T, 50)
    exact = (1 - np.exp(-1j * w * T)) / (1j * w * T) * cz(np.exp(1j * w * T))
    np.testing.assert_allclose(ceq(1j * w), exact, rtol=1e-4)
    s = 1e-6j
    assert ceq(s) * s == pytest.approx(k2 * (1 - a) / T, rel=1e-5)


def test_butterworth_s_is_the_prototype_of_butterworth_z() -> None:
    bz, bs = lin.butterworth_z(P.sample_rate), lin.butterworth_s(P.sample_rate)
    w = np.linspace(1.0, 0.9 * np.pi / T, 40)
    np.testing.assert_allclose(bz(np.exp(1j * w * T)), bs(1j * 2 / T * np.tan(w * T / 2)), rtol=1e-9, atol=1e-12)
    assert abs(bz(np.exp(1j * 2 * np.pi * P.sample_rate / 20 * T))) == pytest.approx(2**-0.5, rel=1e-9)


def test_minimal_cancels_the_integrator_against_the_dc_zero() -> None:
    g, _ = lin.rigid_transfer_functions(P)
    loop = lin.minimal(lin.pi_controller_z(1.0, 0.5, T) * lin.matched_pole_zero(g, T), 1e-9)
    assert len(loop.poles) == 2 and np.all(np.abs(loop.poles - 1.0) > 1e-6)
    z = np.exp(1j * np.array([0.1, 1.0, 2.0]))
    np.testing.assert_allclose(loop(z), (lin.pi_controller_z(1.0, 0.5, T) * lin.matched_pole_zero(g, T))(z), rtol=1e-9)


@pytest.mark.parametrize("a", [0.0, 0.3, 0.83])
def test_stability_limit_of_the_rigid_discrete_loop_is_analytic(a: float) -> None:
    """L(z) = K2 c (z - a)/(z (z - p)) (G by matched pole-zero, integrator cancelled): the characteristic
    polynomial z^2 + (g - p) z - g a (g = c K2) first loses stability at z = -1, where g (1 + a) = 1 + p."""
    g, _ = lin.rigid_transfer_functions(P)
    gz = lin.matched_pole_zero(g, T)
    loop = lin.minimal(lin.pi_controller_z(1.0, a, T) * gz, 1e-9)
    c, p = gz.num[0], gz.poles[0]
    k_star = (1 + p) / ((1 + a) * c)
    assert lin.stability_limit(loop) == pytest.approx(k_star, rel=1e-6)
    below = lin.closed_loop_poles(lin.TransferFunction(0.99 * k_star * loop.num, loop.den, T))
    above = lin.closed_loop_poles(lin.TransferFunction(1.01 * k_star * loop.num, loop.den, T))
    assert lin.is_stable(below, T) and not lin.is_stable(above, T)


def test_root_locus_rows_are_the_closed_loop_poles() -> None:
    g, _ = lin.rigid_transfer_functions(P)
    loop = lin.minimal(lin.pi_controller_z(1.0, 0.5, T) * lin.butterworth_z(P.sample_rate) * lin.matched_pole_zero(g, T))
    gains = np.geomspace(1e-4, 1.0, 30)
    loci = lin.root_locus(loop, gains)
    for k, row in zip(gains, loci, strict=True):
        cl = lin.closed_loop_poles(lin.TransferFunction(k * loop.num, loop.den, T))
        np.testing.assert_allclose(np.sort_complex(row), np.sort_complex(cl), atol=1e-9)
    assert np.max(np.abs(np.diff(loci, axis=0))) < 0.5  # branches are continuous


# --- identification on arrays ---


def test_sine_response_reads_gain_and_phase_through_drift() -> None:
    dt = 1 / 230
    t = np.arange(397) * dt  # not a whole number of periods
    f, gain, phase = 17.3, 42.0, -1.1
    u = 0.004 * np.sin(2 * np.pi * f * t)
    y = 2.5 + 0.3 * t + 0.004 * gain * np.sin(2 * np.pi * f * t + phase)
    h = lin.sine_response(u, y, f, dt)
    assert abs(h) == pytest.approx(gain, rel=1e-9)
    assert np.angle(h) == pytest.approx(phase, abs=1e-9)


def test_fit_modal_model_recovers_a_known_model() -> None:
    """Data generated by the fit's own structure (through the ZOH) is fitted back to its parameters."""
    g, _ = lin.rigid_transfer_functions(P)
    fixed = g * lin.TransferFunction(np.array([1.0]), np.array([1e-3, 1.0]))
    truth = lin.ModalFit(
        gain=1.02, frequency=np.array([17.5, 29.0]), damping=np.array([0.03, 0.045]), zero_frequency=np.array([22.0]),
        zero_damping=np.array([0.035]), real_zero=1800.0, fixed=fixed, dt=T, rms_log_error=0.0,
    )  # fmt: skip
    f = np.arange(10.0, 50.01, 1.0)
    fit = lin.fit_modal_model(f, truth.frequency_response(f), fixed, dt=T)
    assert fit.frequency == pytest.approx(truth.frequency, rel=1e-5)
    assert fit.damping == pytest.approx(truth.damping, rel=1e-3)
    assert fit.zero_frequency == pytest.approx(truth.zero_frequency, rel=1e-5)
    assert fit.gain == pytest.approx(truth.gain, rel=1e-4)
    assert fit.real_zero == pytest.approx(truth.real_zero, rel=2e-2)
    assert fit.rms_log_error < 1e-5
    zeros, poles, _ = fit.zpk()
    assert np.sum(zeros == 0) == 1 and len(poles) == len(fixed.poles) + 4
