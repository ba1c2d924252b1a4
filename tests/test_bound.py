"""experiments.bound: the least-squares command sequence against a step, checked against its closed form on a rigid
rig, against an independent controller on the elastic rig, and one --quick smoke run."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np
import pytest

import baselines
from experiments import bound
from experiments import compare as cmp
from gc_env import PlantParams
from gc_env.protocol import evaluation as ev
from gc_env.protocol.cases import base_env
from gc_env.sim import scenarios as sc


def _step_case(p: PlantParams, amplitude: float) -> cmp.Case:
    return cmp.Case(
        f"step {amplitude:+.3g} N",
        "step",
        "test",
        p,
        sc.step(amplitude, start=cmp.STEP_START),
        seed=123_456,
        steps=int(1.2 * 230),
        window=(cmp.STEP_START, cmp.STEP_WINDOW),
    )


def test_rigid_rig_bound_is_the_blind_samples_error() -> None:
    """Rigid cable, no servo lag, no friction: once a command can act, it can make the payload move exactly as the
    ideal body (zero sampled error), so the least RMS error is that of the samples the loop is blind to, the step's
    first period and the delay's, where the payload (held at rest before) accelerates as the rigid passive rig
    does, at ``F / M`` with ``M = m1 + m2 + J / R^2``, instead of ``F / m1``."""
    p = PlantParams(cable_model="rigid", motor_time_constant=0.0, static_friction=0.0, coulomb_friction=0.0)
    force = 0.286
    result = bound.step_bound(_step_case(p, force), iterations=3)
    big_m = p.payload_mass + p.counterweight_mass + p.pulley_inertia / p.pulley_radius**2
    blind_error = force / big_m - force / p.payload_mass
    samples = np.count_nonzero((result.time >= cmp.STEP_START) & (result.time < cmp.STEP_START + cmp.STEP_WINDOW))  # 230
    expected = abs(blind_error) * np.sqrt(2 / samples)
    assert result.rms_acc_error == pytest.approx(expected, rel=0.02)
    blind = slice(result.first_free - 1, result.first_free + 1)
    np.testing.assert_allclose(result.acc_error[blind], blind_error, rtol=0.01)
    after = result.acc_error[result.first_free + 1 :]
    assert np.max(np.abs(after)) < 0.01 * abs(blind_error)
    assert not result.slack_limited


def test_bound_lies_below_an_independent_controller_and_the_oracle_above_it() -> None:
    """On the elastic rig without friction, the paper's controller (not the search's starting point) cannot beat the
    bound; the search improves on its start (the damped oracle) by a wide margin after a downward step."""
    p = PlantParams()
    case = _step_case(p, -0.286)
    result = bound.step_bound(case)
    rig = dataclasses.replace(case, true_params=p.replace(static_friction=0.0, coulomb_friction=0.0))
    env = base_env(rig)
    paper = ev.rms_acceleration_error(ev.rollout(env, baselines.PaperController(env), seed=case.seed), *case.window)
    assert result.rms_acc_error < paper
    assert result.rms_acc_error < 0.5 * result.history[0]  # the damped oracle's error, the starting point
    assert all(b <= a + 1e-12 for a, b in zip(result.history, result.history[1:], strict=False))
    assert np.all(np.abs(result.commands) <= 1.0)
    # before the loop can know of the step the commands hold the payload (to 1e-5 N m)
    assert np.ptp(result.commands[: result.first_free]) < 1e-4


def test_bound_rejects_cases_without_a_window_or_bad_iterations() -> None:
    case = _step_case(PlantParams(), 0.286)
    with pytest.raises(ValueError, match="no metric window"):
        bound.step_bound(dataclasses.replace(case, window=None))
    with pytest.raises(ValueError, match="iterations"):
        bound.step_bound(case, iterations=0)


def test_bound_quick_runs(tmp_path: Path) -> None:
    assert bound.main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    assert (tmp_path / "bound.csv").exists() and (tmp_path / "summary.md").exists()
    assert any(tmp_path.glob("bound_*.png"))
    assert "bound" in (tmp_path / "summary.md").read_text()


def test_bound_with_friction_improves_on_the_damped_oracle_of_the_real_rig() -> None:
    """``friction=True`` searches on the rig as the comparison runs it: the result is a real command sequence, at
    least as good as its starting point (the damped oracle on that rig) and far better after a downward step."""
    case = _step_case(PlantParams(), -0.286)
    result = bound.step_bound(case, friction=True, iterations=3)
    env = base_env(case)
    damped = baselines.OracleController(env, cable_damping=cmp.ORACLE_CABLE_DAMPING)
    start = ev.rms_acceleration_error(ev.rollout(env, damped, seed=case.seed), *case.window)
    assert result.history[0] == pytest.approx(start, rel=1e-9)
    assert result.rms_acc_error < 0.6 * start


def test_robust_sequence_on_one_rig_is_that_rigs_optimum() -> None:
    """Fitted on the case's own rig alone, relinearised at every iteration, the plant-robust search is the plain
    bound's, from its start: both end at the one least-squares optimum (no slack after the downward step)."""
    case = _step_case(PlantParams(), -0.286)
    change, history, limited = bound.robust_step_bound(case, [case.true_params], iterations=3, relinearize=True)
    own = bound.step_bound(case, iterations=3)
    rms, ended = bound.robust_rms(case, change)
    assert not limited and not ended
    assert rms == pytest.approx(own.rms_acc_error, rel=1e-3)
    assert history[-1] == pytest.approx(rms, rel=1e-9)
    assert all(b <= a + 1e-12 for a, b in itertools.pairwise(history))


def test_robust_sequence_cannot_beat_a_rigs_own_bound() -> None:
    """Fitted on other rigs, the sequence does worse on this one than this rig's own optimum (the bound's optimality),
    and the fit improves on its start over the rigs it is fitted on."""
    case = _step_case(PlantParams(), -0.286)
    plants = bound.training_plants(3)
    assert len({p.cable_axial_stiffness for p in plants}) == 3  # distinct draws
    assert plants == bound.training_plants(3)  # and reproducible
    change, history, _ = bound.robust_step_bound(case, plants, iterations=1)
    rms, _ = bound.robust_rms(case, change)
    assert rms > bound.step_bound(case, iterations=3).rms_acc_error
    assert history[-1] < history[0]
    with pytest.raises(ValueError, match="no metric window"):
        bound.robust_step_bound(dataclasses.replace(case, window=None), plants)
    with pytest.raises(ValueError, match="iterations"):
        bound.robust_step_bound(case, plants, iterations=0)


def test_where_the_oracles_run_into_an_end_stop_the_search_starts_from_the_paper() -> None:
    """A test-suite step on which both oracles end the episode early (their near-weightless motion reaches an end
    stop within the test): the bound starts from the paper's controller, never ends early and is no worse than it."""
    from gc_env.frequency_response import identification_plant

    suite = [c for c in cmp.build_suite("test", rigs=4) if c.group in ("step", "lunar")]
    ended = []
    for case in suite:
        rig = dataclasses.replace(case, true_params=identification_plant(case.true_params))
        env = base_env(rig)
        if len(ev.rollout(env, baselines.OracleController(env), seed=case.seed)) < case.steps:
            ended.append(case)
    assert ended, "no test step where the oracle reaches an end stop: this test needs another case"
    case = ended[0]
    result = bound.step_bound(case, iterations=1)
    rig = dataclasses.replace(case, true_params=identification_plant(case.true_params))
    env = base_env(rig)
    paper = ev.rms_acceleration_error(ev.rollout(env, baselines.PaperController(env), seed=case.seed), *case.window)
    assert np.isfinite(result.rms_acc_error) and result.rms_acc_error <= paper
