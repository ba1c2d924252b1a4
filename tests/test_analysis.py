"""experiments.analysis: identification on the simulated rig against the linearisation, the root loci at the chosen
gain, the step-disturbance simulations against their closed forms and against the env; one --quick smoke run."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from experiments import analysis as an
from gc_env import PlantParams
from gc_env.sim import linear as lin

P = PlantParams()
PID = an.identification_plant(P)


@pytest.fixture(scope="module")
def sweep() -> an.SineSweep:
    """A short stepped sine (1 Hz grid, 1 s settle, 0.5 s read) at two heights."""
    return an.sine_sweep(PID, np.arange(10.0, 50.01, 1.0), positions=(-1.0, 0.0), settle=1.0, measure=0.5)


@pytest.fixture(scope="module")
def fits(sweep: an.SineSweep) -> list[lin.ModalFit]:
    return an.fit_sweep(sweep)


def test_identification_plant_only_drops_sliding_friction() -> None:
    assert PID.static_friction == 0 and PID.coulomb_friction == 0
    assert PID.replace(static_friction=P.static_friction, coulomb_friction=P.coulomb_friction) == P


def test_sine_sweep_measures_the_linearised_response(sweep: an.SineSweep) -> None:
    """Away from the resonance peaks (where 1.5 s of a 3%-damped mode is not quite steady) the measured response
    is the ZOH linearisation to within a few percent, magnitude and phase."""
    for z, h in zip(sweep.positions, sweep.response, strict=True):
        expected = an.linearised_response(PID, float(z), sweep.freq_hz)
        ratio = h / expected
        assert np.median(np.abs(np.log(np.abs(ratio)))) < 0.02
        assert np.median(np.abs(np.angle(ratio))) < 0.02
    assert np.all(sweep.drift < 0.05)  # the payload stays where the modes were linearised


def test_identified_modal_frequencies_match_the_linearisation(sweep: an.SineSweep, fits: list[lin.ModalFit]) -> None:
    for z, fit in zip(sweep.positions, fits, strict=True):
        m = lin.modes(lin.elastic_state_space(PID, float(z))[0])
        assert fit.frequency == pytest.approx(m.frequency, rel=0.01)
        assert fit.damping == pytest.approx(m.damping, rel=0.1)
        assert fit.gain == pytest.approx(1.0, rel=0.03)  # the rigid G(s) holds below the modes
        assert fit.rms_log_error < 0.05


def test_modes_move_with_height_as_identified(fits: list[lin.ModalFit]) -> None:
    """Lower payload (longer payload cable, shorter counterweight cable): the second mode rises far above the
    first, as the linearisation says (the modes come together towards the top of the stroke)."""
    low, mid = fits
    assert low.frequency[1] - low.frequency[0] > 1.5 * (mid.frequency[1] - mid.frequency[0])


def test_torque_step_fft_shows_the_cable_modes() -> None:
    test = an.torque_step_test(PID, n_steps=8, amplitude=1e-3, segment=0.6)
    assert test.responses.shape == (8, round(0.6 * PID.sample_rate))
    assert test.positions[1] - test.positions[0] < 0.2
    _, _, peaks = an.spectrum_peaks(np.diff(test.mean), PID.sample_period)
    expected = lin.modes(lin.elastic_state_space(PID, 0.5 * sum(test.positions))[0]).frequency
    assert peaks == pytest.approx(expected, rel=0.03)
    # once the ringing has died the tension holds about G's high-frequency gain times the step (21 N/(N m))
    g, _ = lin.rigid_transfer_functions(PID)
    assert np.mean(test.mean[-40:]) / test.amplitude == pytest.approx(g.num[0], rel=0.1)


def test_root_loci_at_the_chosen_gain_are_inside_the_unit_circle() -> None:
    k2, a = an.chosen_gains(P)
    loops = an.discrete_loops(P, a, filtered=True)  # the PIController filters, as the design assumed
    for name, loop in loops.items():
        cl = lin.closed_loop_poles(lin.TransferFunction(k2 * loop.num, loop.den, loop.dt))
        assert np.all(np.abs(cl) < 1.0), name
        assert lin.stability_limit(loop) > k2, name
    # the cable modes, not the rigid model, limit the gain (section IV)
    assert lin.stability_limit(loops["elastic"]) < lin.stability_limit(loops["rigid"])


def test_passive_linear_step_is_d_of_s() -> None:
    """The rigid D(s) = k (s + c)/(s + p) under a unit step at t0: k [c/p + (1 - c/p) e^{-p (t - t0)}]."""
    r = an.disturbance_linear(P, None, force=1.0, start=0.1, duration=1.0)
    _, d = lin.rigid_transfer_functions(P)
    k, c, p = d.num[0], d.num[1] / d.num[0], d.den[1]
    after = r.time >= 0.1 + 1e-9
    tau = r.time[after] - 0.1
    np.testing.assert_allclose(r.tension[after], k * (c / p + (1 - c / p) * np.exp(-p * tau)), atol=2e-3)
    assert np.all(np.abs(r.tension[r.time < 0.1 - 1e-9]) < 1e-12)


def test_controlled_linear_step_rejects_the_disturbance() -> None:
    """Type I: the PI drives the tension deviation back to zero (the paper's figure 8)."""
    gains = an.chosen_gains(P)
    r = an.disturbance_linear(P, gains, force=1.0, duration=2.0)
    assert r.tension[np.searchsorted(r.time, 0.1 + 1e-3)] == pytest.approx(-0.8, abs=0.02)
    assert abs(r.tension[-1]) < 0.01
    passive = an.disturbance_linear(P, None, force=1.0, duration=2.0)
    assert np.mean(np.abs(r.tension[r.time > 0.5])) < 0.1 * np.mean(np.abs(passive.tension[passive.time > 0.5]))


def test_elastic_linear_step_matches_the_frictionless_env() -> None:
    """The linear design model with the cable modes against the nonlinear env (friction off), under the PI."""
    gains = an.chosen_gains(P)
    lin_r = an.disturbance_elastic(P, gains, duration=0.6)
    env_r = an.disturbance_env(P, an._pi_factory(gains), duration=0.6, true_params=PID)
    on_env = np.interp(env_r.time, lin_r.time, lin_r.tension)
    scale = np.sqrt(np.mean(env_r.tension**2))
    assert np.sqrt(np.mean((env_r.tension - on_env) ** 2)) < 0.1 * scale


def test_figures_are_made() -> None:
    for fig in (an.figure_15(P), an.figure_model(P)):
        assert fig.axes
        plt.close(fig)


def test_quick_command_writes_every_figure(tmp_path: Path) -> None:
    an.main(["--quick", "--out", str(tmp_path)])
    names = {f.name for f in tmp_path.iterdir()}
    for expected in ("fig05_root_locus_s.png", "fig06_root_locus_z.png", "fig07_uncontrolled_step.png",
                     "fig08_controlled_step.png", "fig09_step_fft.png", "fig10_bode.png", "fig10_modes_vs_position.png",
                     "fig11_model_comparison.png", "fig15_fuzzy_surface.png", "summary.md"):  # fmt: skip
        assert expected in names
    assert "identified f1, f2" in (tmp_path / "summary.md").read_text()


def test_the_tools_live_in_the_library_and_stay_importable_from_the_script() -> None:
    from gc_env import frequency_response as ident

    for name in ident.__all__:
        if hasattr(an, name):
            assert getattr(an, name) is getattr(ident, name), name
    for name in ("sine_sweep", "fit_sweep", "torque_step_test", "spectrum_peaks", "disturbance_linear", "disturbance_env"):
        assert getattr(an, name) is getattr(ident, name)


def test_the_library_tools_import_without_matplotlib() -> None:
    """A user identifying their own rig needs numpy and scipy, not the figures' plotting stack."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "sys.modules['matplotlib'] = None\n"  # any import of matplotlib now raises ImportError
        "import gc_env.frequency_response as ident\n"
        "assert ident.spectrum_peaks\n"
        "print('baselines' in sys.modules, 'experiments' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


def test_the_passive_disturbance_response_is_the_passive_controller() -> None:
    """``disturbance_env(policy=None)`` holds the mass-imbalance torque: the same rollout as baselines' passive rig."""
    from baselines import PassiveController

    own = an.disturbance_env(P, None, duration=0.4)
    ref = an.disturbance_env(P, PassiveController, duration=0.4)
    np.testing.assert_array_equal(own.tension, ref.tension)
    np.testing.assert_array_equal(own.extras["trajectory"].action, ref.extras["trajectory"].action)
