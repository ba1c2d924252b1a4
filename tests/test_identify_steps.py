"""The identification package step by step (``gc_env.identify``: plan, log, simulate, regressor, fit, report, cli):
each module's promise to the next one, checked against the equations or an independent computation.  The end-to-end
round trip and the command line's bad input are ``tests/test_identify.py``'s."""

from __future__ import annotations

import ast
import csv
import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gc_env  # noqa: F401  (registers the envs)
from gc_env import identify as idf
from gc_env.identify import fit as ft
from gc_env.identify import plan as pl
from gc_env.identify import regressor as rg
from gc_env.sim.params import PlantParams, Randomization

NOMINAL = PlantParams()
SHORT = 30.0
PACKAGE = Path(idf.__file__).parent
#: the steps in the order they may import each other: a module imports only the ones before it
STEPS = ("tables", "plan", "log", "simulate", "regressor", "fit", "report", "cli", "__main__", "__init__")


@pytest.fixture(scope="module")
def quiet_log() -> tuple[PlantParams, idf.Log]:
    """The short plan on the nominal rig without the gauge's noise."""
    p = NOMINAL.replace(gauge_noise=0.0)
    return p, idf.simulate_log(idf.make_plan(NOMINAL, SHORT), p, seed=0)


@pytest.fixture(scope="module")
def bootstrapped() -> tuple[PlantParams, idf.Log, idf.Fit]:
    """A drawn rig's short log (the one tests/test_identify.py fits), fitted with two bootstrap refits."""
    true = Randomization().sample(NOMINAL, np.random.default_rng(3))
    log = idf.simulate_log(idf.make_plan(NOMINAL, SHORT), true, seed=3)
    return true, log, idf.fit_log(log, NOMINAL, bootstrap=2, seed=5)


# --- the package ---------------------------------------------------------------------------------------------------


def _relative_imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1 and node.module:
                out.add(node.module.split(".")[0])
            elif node.module and node.module.startswith("gc_env.identify."):
                out.add(node.module.split(".")[2])
    return out


def test_each_step_imports_only_the_steps_before_it() -> None:
    assert sorted(p.stem for p in PACKAGE.glob("*.py")) == sorted(STEPS)
    for i, step in enumerate(STEPS):
        later = _relative_imports(PACKAGE / f"{step}.py") - set(STEPS[:i])
        assert not later, f"gc_env/identify/{step}.py imports {sorted(later)}, a later step"


def test_the_package_names_every_public_piece_of_its_modules() -> None:
    assert all(getattr(idf, name) is not None for name in idf.__all__)
    for name in ("make_plan", "simulate_log", "fit_log", "read_log", "write_log", "write_report", "centering", "main"):
        assert name in idf.__all__, name
    assert idf.fit_log is ft.fit_log and idf.make_plan is pl.make_plan and idf.rigid_regressor is rg.rigid_regressor


# --- plan ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("scale", [1.0, 2.0])
def test_the_breakaway_ramps_reach_from_below_to_beyond_the_rigs_static_friction_both_ways(scale: float) -> None:
    """The plan is built around ``base``: its breakaway ramps peak at 0.4x to 2.3x ``base``'s static friction, each
    way, about the torque that holds ``base``'s masses; every part's excitation is its own mirror image."""
    base = NOMINAL.replace(static_friction=NOMINAL.static_friction * scale)
    plan = idf.make_plan(base, SHORT)
    part = np.array(plan.part)
    excitation = plan.command * base.max_torque - base.imbalance_torque
    ramps = excitation[part == "breakaway"]
    ts = base.static_friction
    assert ramps.max() == pytest.approx(2.3 * ts, rel=1e-12) and ramps.min() == pytest.approx(-2.3 * ts, rel=1e-12)
    peaks = ramps[1:-1][(np.abs(ramps[1:-1]) >= np.abs(ramps[:-2])) & (np.abs(ramps[1:-1]) > np.abs(ramps[2:]))]
    assert np.abs(peaks).min() == pytest.approx(0.4 * ts, rel=1e-12)
    for name in ("breakaway", "steps"):
        assert abs(excitation[part == name].sum()) < 1e-9 * ts, name
    np.testing.assert_array_equal(excitation[part == "rest"], np.zeros((part == "rest").sum()) + excitation[0])


def test_the_plan_slides_the_payload_both_ways_in_every_part_inside_the_stroke(quiet_log) -> None:
    p, log = quiet_log
    plan = idf.make_plan(NOMINAL, SHORT)
    part = np.array(plan.part)
    speed = np.gradient(log.encoder_counts * p.encoder_resolution, 1.0 / p.sample_rate)
    for name in ("breakaway", "steps", "chirp"):
        w = speed[part == name]
        assert w.max() > rg.SLIDING_SPEED and w.min() < -rg.SLIDING_SPEED, name
    travel = log.encoder_counts * p.encoder_resolution * p.pulley_radius
    assert np.abs(travel).max() < p.half_stroke


def test_the_centering_loop_is_the_documented_weak_spring_and_damper() -> None:
    """-(K z + C v) / max_torque on the rigid rig, I theta'' = R tau: 2 rad/s, 0.7 damped on Table 2's rig."""
    p = NOMINAL
    inertia = p.pulley_inertia + p.pulley_radius**2 * (p.payload_mass + p.counterweight_mass)
    k, c = pl.CENTERING_STIFFNESS * p.pulley_radius, pl.CENTERING_DAMPING * p.pulley_radius  # per rad, per rad/s
    assert math.sqrt(k / inertia) == pytest.approx(2.0, abs=0.01)
    assert c / (2 * math.sqrt(k * inertia)) == pytest.approx(0.7, abs=0.01)
    step = p.encoder_resolution * p.pulley_radius  # m per count
    u = idf.centering(40.0, 37.0, p)
    assert u == pytest.approx(-(pl.CENTERING_STIFFNESS * 40 * step + pl.CENTERING_DAMPING * 3 * step * p.sample_rate)
                              / p.max_torque, rel=1e-12)  # fmt: skip
    assert idf.centering(0.0, 0.0, p) == 0.0


def test_a_plan_csv_reads_back_exactly(tmp_path: Path) -> None:
    plan = idf.make_plan(NOMINAL, SHORT)
    idf.write_plan(plan, tmp_path / "plan.csv")
    back = idf.read_plan(tmp_path / "plan.csv", NOMINAL.sample_rate)
    np.testing.assert_array_equal(back.command, plan.command)
    assert back.part == plan.part and back.sample_rate == plan.sample_rate
    text = (tmp_path / "plan.csv").read_text().replace(repr(float(plan.command[10])), "1.5", 1)
    (tmp_path / "bad.csv").write_text(text)
    with pytest.raises(ValueError, match=r"commands must lie in \[-1, 1\]"):
        idf.read_plan(tmp_path / "bad.csv", NOMINAL.sample_rate)


# --- simulate ------------------------------------------------------------------------------------------------------


def test_the_fits_kernel_replays_the_envs_log_to_the_ad_step(quiet_log) -> None:
    """simulate_outputs (the fit's batched kernel, noise-free) fed the log's own commands reproduces what the env
    recorded: the gauge to half an A/D step, the encoder's travel to one count; and a batch of rigs is each rig."""
    p, log = quiet_log
    tension, angle, codes = idf.simulate_outputs([p], log, [(0, len(log))])
    assert codes[0] == 0 and not np.isnan(tension).any()
    volts = p.gauge_gain * tension[0] + p.gauge_offset
    assert np.abs(volts - log.gauge_V).max() <= 0.5 * p.adc_lsb * (1 + 1e-6)
    counts = (angle[0] - angle[0, 0]) / p.encoder_resolution
    assert np.abs(counts - log.encoder_counts).max() <= 1.0
    heavy = p.replace(payload_mass=1.2 * p.payload_mass)
    both, _, _ = idf.simulate_outputs([heavy, p], log, [(0, len(log))])
    alone, _, _ = idf.simulate_outputs([heavy], log, [(0, len(log))])
    np.testing.assert_array_equal(both[1], tension[0])
    np.testing.assert_array_equal(both[0], alone[0])
    assert not np.array_equal(both[0], both[1])


def test_simulate_refuses_a_rig_the_log_format_cannot_describe() -> None:
    plan = idf.make_plan(NOMINAL, SHORT)
    with pytest.raises(ValueError, match="sensing_delay=1"):
        idf.simulate_log(plan, NOMINAL.replace(sensing_delay=1))
    with pytest.raises(ValueError, match="the plan runs at 230 Hz"):
        idf.simulate_log(plan, NOMINAL.replace(sample_rate=460.0))


# --- regressor -----------------------------------------------------------------------------------------------------


def test_segments_start_where_the_encoder_has_been_still_for_a_rest() -> None:
    """A segment starts at the first sample the encoder has been still for REST_SECONDS (w samples after its last
    change) and runs to the next such start; a stillness shorter than w is no rest."""
    fs = NOMINAL.sample_rate
    w = round(rg.REST_SECONDS * fs)
    counts = np.concatenate([
        np.zeros(w + 20),           # 0 .. w + 19: still from the start
        np.arange(1, 51),           # w + 20 .. w + 69: moving up, the last change at w + 69
        np.full(w + 30, 50.0),      # still again: a rest from (w + 69) + w
        50 - np.arange(1, 31),      # 2w + 100 .. 2w + 129: moving down
        np.full(w - 5, 20.0),       # still too briefly: no rest
        np.arange(21, 41),          # 3w + 125 .. 3w + 144: moving up
        np.full(w + 10, 40.0),      # a rest from (3w + 144) + w to the end, 4w + 155
    ])  # fmt: skip
    n = len(counts)
    assert n == 4 * w + 155
    log = idf.Log(np.arange(n) / fs, np.zeros(n), np.zeros(n), counts)
    assert rg.find_segments(log, NOMINAL) == [(w, 2 * w + 69), (2 * w + 69, 4 * w + 144), (4 * w + 144, n)]


def test_the_rigid_regressor_recovers_the_rigid_models_lumped_parameters(quiet_log) -> None:
    """The torque balance's and the gauge's regressions on a noise-free log of Table 2's rig: the lumped inertia
    J + R^2 (m1 + m2), the imbalance R g (m2 - m1) + servo offset, the gauge's gain x m1 and its reading at rest."""
    p, log = quiet_log
    reg = rg.rigid_regressor(log, p, rg.find_segments(log, p))
    r, g = p.pulley_radius, p.gravity
    v = reg.values
    assert v["rigid_inertia"] == pytest.approx(p.pulley_inertia + r * r * (p.payload_mass + p.counterweight_mass), rel=0.01)
    assert v["coulomb_friction"] == pytest.approx(p.coulomb_friction, rel=0.03)
    assert v["imbalance"] == pytest.approx(r * g * (p.counterweight_mass - p.payload_mass) + p.servo_offset, rel=0.01)
    assert v["gauge_m1"] == pytest.approx(p.gauge_gain * p.payload_mass, rel=0.005)
    assert v["gauge_at_rest"] == pytest.approx(p.gauge_gain * p.payload_mass * g + p.gauge_offset, rel=1e-3)
    assert reg.sliding.sum() >= 50 and set(reg.covariances) == {
        ("rigid_inertia", "pulley_damping", "coulomb_friction", "imbalance"),
        ("gauge_m1", "gauge_at_rest", "stretch"),
    }


def test_the_cluster_robust_covariance_is_the_sandwich() -> None:
    """Against the textbook sum over clusters of (X_b' e_b)(X_b' e_b)', with the G / (G - 1) correction."""
    rng = np.random.default_rng(0)
    x = np.column_stack([np.ones(60), rng.normal(size=60)])
    e = rng.normal(size=60)
    blocks = rng.integers(0, 7, size=60)
    bread = np.linalg.inv(x.T @ x)
    meat = sum(np.outer(x[blocks == b].T @ e[blocks == b], x[blocks == b].T @ e[blocks == b]) for b in range(7))
    np.testing.assert_allclose(rg.sandwich_covariance(x, e, blocks), 7 / 6 * bread @ meat @ bread, rtol=1e-10)


def test_the_gauge_noise_is_found_below_one_ad_step() -> None:
    """Two quiet rests at two levels with a noise of 0.4 A/D steps: ``std`` of the readings would be biased by the quantisation,
    the quantised-normal likelihood is not (within three of its own standard errors)."""
    p = NOMINAL
    sigma = 0.4 * p.adc_lsb
    rng = np.random.default_rng(1)
    n = 4000
    level = np.repeat([0.3, 0.31], n // 2) + sigma * rng.normal(size=n)
    volts = (np.floor((level + p.adc_range) / p.adc_lsb) + 0.5) * p.adc_lsb - p.adc_range
    counts = np.repeat([0.0, 1.0], n // 2)  # the payload moved between the two rests
    log = idf.Log(np.arange(n) / p.sample_rate, np.zeros(n), volts, counts)
    noise, se = idf.gauge_noise(log, p)
    assert 0 < se < 0.1 * sigma
    assert abs(noise - sigma) < 3 * se


# --- fit -----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1])
def test_the_natural_coordinates_map_back_to_the_rig(seed: int) -> None:
    """fields_of inverts the natural coordinates as its docstring defines them."""
    p = Randomization().sample(NOMINAL, np.random.default_rng(seed)).replace(servo_offset=1e-3)
    r, g = p.pulley_radius, p.gravity
    natural = {
        "gauge_m1": p.gauge_gain * p.payload_mass,
        "gauge_at_rest": p.gauge_gain * p.payload_mass * g + p.gauge_offset,
        "rigid_inertia": p.pulley_inertia + r * r * (p.payload_mass + p.counterweight_mass),
        "imbalance": r * g * (p.counterweight_mass - p.payload_mass) + p.servo_offset,
        **{k: getattr(p, k) for k in ("payload_mass", "pulley_inertia", "pulley_damping", "static_friction",
                                      "coulomb_friction", "stribeck_velocity", "cable_axial_stiffness", "cable_loss_time")},
    }  # fmt: skip
    assert set(natural) == set(ft.NATURAL) | {"payload_mass"}
    fields = ft.fields_of(p, natural)
    assert set(fields) == set(ft.FITTED)
    for name in ft.FITTED:
        assert fields[name] == pytest.approx(getattr(p, name), rel=1e-9, abs=1e-15), name


def test_the_round_trip_lands_inside_its_stated_intervals(bootstrapped) -> None:
    """simulate -> fit: every fitted field's true value lies inside the 95% interval the fit states (the Jacobians'
    covariance widened by the bootstrap refits), and the widening never narrows an interval."""
    true, log, fit = bootstrapped
    bare = idf.fit_log(log, NOMINAL, bootstrap=0)
    assert fit.params == bare.params  # the refits widen the intervals, never move the estimate
    for e in fit.estimates:
        assert e.lo <= getattr(true, e.name) <= e.hi, (e.name, e.lo, getattr(true, e.name), e.hi)
        assert e.stderr >= bare.estimate(e.name).stderr and "bootstrap of 2 refits" in e.method, e.name


def test_the_held_back_segments_are_left_out_of_the_fit_and_checked_after(bootstrapped) -> None:
    """Every fifth segment from the second is held back; shifting the gauge there by ``d`` moves no estimate by a
    standard error (the fit never saw it) and moves the held-back residual as the shift alone would."""
    _, log, fit = bootstrapped
    assert fit.held_back == tuple(range(1, len(fit.segments), ft.HOLDOUT_EVERY)) and 0 not in fit.held_back
    assert [a for a, _ in fit.segments[1:]] == [b for _, b in fit.segments[:-1]]
    assert fit.expected_gauge_rms == pytest.approx(math.sqrt(fit.params.gauge_noise**2 + NOMINAL.adc_lsb**2 / 12))
    bare = idf.fit_log(log, NOMINAL, bootstrap=0)
    d = 10 * NOMINAL.adc_lsb
    held = np.concatenate([np.arange(*fit.segments[i]) for i in fit.held_back])
    gauge = log.gauge_V.copy()
    gauge[held] += d
    shifted = idf.fit_log(dataclasses.replace(log, gauge_V=gauge), NOMINAL, bootstrap=0)
    assert shifted.segments == bare.segments
    for e in bare.estimates[:-1]:  # the noise, from every quiet rest, sees the shift (the last estimate)
        assert abs(shifted.estimate(e.name).value - e.value) < e.stderr, e.name
    tension, _, _ = idf.simulate_outputs([bare.params], log, [(bare.segments[0][0], len(log))], np.array([bare.heights[0]]))
    dv = bare.params.gauge_gain * tension[0, held] + bare.params.gauge_offset - log.gauge_V[held]
    assert math.sqrt(float(np.mean(dv**2))) == pytest.approx(bare.holdout_gauge_rms, rel=1e-9)
    assert shifted.holdout_gauge_rms == pytest.approx(math.sqrt(float(np.mean((dv - d) ** 2))), rel=0.05)


# --- report --------------------------------------------------------------------------------------------------------


def test_the_report_states_the_fits_numbers(bootstrapped, tmp_path: Path) -> None:
    """estimates.csv reads back to the fit's estimates exactly; report.md has one row per estimate; the held-back
    figure's traces are the residuals the fit's held-back RMS is taken over."""
    from gc_env.identify.report import _held_back_traces

    _, log, fit = bootstrapped
    written = idf.write_report(fit, log, tmp_path, command="test")
    assert {p.name for p in written} == {"estimates.csv", "report.md", "held_back.png"}
    with open(tmp_path / "estimates.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["field"] for r in rows] == [e.name for e in fit.estimates]
    for r, e in zip(rows, fit.estimates, strict=True):
        assert (float(r["value"]), float(r["lo95"]), float(r["hi95"]), r["unit"]) == (e.value, e.lo, e.hi, e.unit)
    text = (tmp_path / "report.md").read_text()
    assert sum(line.startswith(f"| {e.name} |") for e in fit.estimates for line in text.splitlines()) == len(rows)
    traces = _held_back_traces(fit, log)
    assert len(traces) == len(fit.held_back)
    volts = np.concatenate([(rec - sim) * fit.params.gauge_gain for _, rec, sim, _, _ in traces])
    assert math.sqrt(float(np.mean(volts**2))) == pytest.approx(fit.holdout_gauge_rms, rel=1e-9)
    travel = np.concatenate([enc - sim for _, _, _, enc, sim in traces])
    assert math.sqrt(float(np.mean(travel**2))) == pytest.approx(fit.holdout_encoder_rms, rel=1e-9)


# --- the command line ----------------------------------------------------------------------------------------------


def test_python_dash_m_runs_the_package(tmp_path: Path) -> None:
    """``python -m gc_env.identify`` is the package's __main__: the plan it writes is make_plan's, byte for byte,
    and bad input is one ``error:`` line with exit status 2."""
    cmd = [sys.executable, "-m", "gc_env.identify"]
    ok = subprocess.run([*cmd, "plan", "--out", str(tmp_path / "a.csv"), "--duration", "30"], capture_output=True,
                        text=True, cwd=tmp_path)  # fmt: skip
    assert ok.returncode == 0 and ok.stdout.startswith(f"wrote {tmp_path / 'a.csv'}: "), ok.stderr
    idf.write_plan(idf.make_plan(NOMINAL, 30.0), tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    bad = subprocess.run([*cmd, "plan", "--out", "x.csv", "--duration", "500"], capture_output=True, text=True,
                         cwd=tmp_path)  # fmt: skip
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1, bad.stderr
    assert bad.stderr.startswith("python -m gc_env.identify: error: duration=500.0 s must lie in [30, 120] s")


# --- the benchmark -------------------------------------------------------------------------------------------------


def test_the_benchmark_scores_controllers_on_the_suites_own_cases() -> None:
    from experiments import identify_bench as ib
    from gc_env.protocol import suites

    p = Randomization().sample(NOMINAL, np.random.default_rng(0))
    cases = ib.bench_cases(p, ib.BENCH_SEED)
    assert [c.name for c in cases] == list(ib.BENCH_CASES)
    assert [c.group for c in cases] == ["step", "step", "ramp", "ramp", "random"]
    assert all(c.true_params is p and c.model is p for c in cases)
    assert [c.steps for c in cases[:4]] == [suites.STEP_STEPS] * 2 + [suites.RAMP_STEPS] * 2
    assert cases[0].window == (suites.STEP_START, suites.STEP_WINDOW)
    assert len({c.seed for c in cases}) == len(cases) and min(c.seed for c in cases) > ib.BENCH_SEED
    with pytest.raises(ValueError, match="--seed=5 must be at least"):
        ib.main(["--seed", "5", "--plants", "1", "--beyond", "0", "--designs", "1"])
