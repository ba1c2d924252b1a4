"""Identification (``gc_env.identify``): PlantParams' JSON round trip, a rig file as the envs' ``params``, the plan's
limits and safety, the round trip simulate -> fit against the true parameters, and the command line's bad input
(one ``error:`` line, exit 2, nothing written)."""

from __future__ import annotations

import dataclasses
import io
import math
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import baselines  # noqa: F401  (registers the residual env)
import gc_env  # noqa: F401  (registers the envs)
from gc_env import identify as idf
from gc_env.cli import USAGE_ERROR, run_cli
from gc_env.sim.params import PlantParams, Randomization

NOMINAL = PlantParams()
#: the shortest plan (keeps the round trip to seconds)
SHORT = 30.0


# --- PlantParams as JSON ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [None, 0, 1, 2])
def test_to_json_from_json_round_trip_is_exact(seed: int | None) -> None:
    p = NOMINAL if seed is None else Randomization().sample(NOMINAL, np.random.default_rng(seed))
    q = PlantParams.from_json(p.to_json())
    assert q == p
    assert all(type(getattr(q, f)) is type(getattr(p, f)) for f in p.__dataclass_fields__)


@pytest.mark.parametrize(
    ("text", "message"),
    [("{oops", "not valid JSON"), ("[1, 2]", "JSON object"), ('{"friction": 1}', "unknown field"),
     ('{"payload_mass": -1}', "payload_mass=-1"), ('{"payload_mass": NaN}', "payload_mass=nan")],
)  # fmt: skip
def test_from_json_refuses_bad_text(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PlantParams.from_json(text)


@pytest.fixture()
def rig_file(tmp_path: Path) -> tuple[Path, PlantParams]:
    p = NOMINAL.replace(static_friction=8e-3, payload_mass=0.27)
    path = tmp_path / "rig.json"
    path.write_text(p.to_json())
    return path, p


@pytest.mark.parametrize("env_id", ["gc_env/GravityCompensation-v0", "gc_env/ResidualGravityCompensation-v0"])
def test_gym_make_takes_a_rig_file(env_id: str, rig_file: tuple[Path, PlantParams]) -> None:
    path, p = rig_file
    env = gym.make(env_id, params=str(path), true_params=str(path))
    assert env.unwrapped.params == p
    env.reset(seed=0)
    assert env.unwrapped.episode_params == p
    env.close()
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", params=str(path))
    assert vec.unwrapped.params == p
    vec.close()


def test_a_missing_rig_file_is_one_value_error() -> None:
    with pytest.raises(ValueError, match=r"params='nope.json': cannot read"):
        gym.make("gc_env/GravityCompensation-v0", params="nope.json")


# --- the plan -----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("duration", [SHORT, idf.DEFAULT_PLAN_SECONDS, idf.MAX_PLAN_SECONDS])
def test_plan_fits_its_duration_and_the_torque_limit(duration: float) -> None:
    plan = idf.make_plan(NOMINAL, duration)
    assert plan.duration <= duration <= 120.0
    assert np.abs(plan.command).max() < 0.5
    assert {"rest", "breakaway", "steps", "chirp"} <= set(plan.part)


@pytest.mark.parametrize("duration", [10.0, 121.0, math.nan])
def test_plan_refuses_a_duration_outside_its_range(duration: float) -> None:
    with pytest.raises(ValueError, match="duration"):
        idf.make_plan(NOMINAL, duration)


@pytest.mark.parametrize("friction", [0.5, 2.0])
def test_the_default_plan_runs_to_its_end_on_low_and_high_friction(friction: float) -> None:
    """simulate_log raises if the run ends early (end stop, slack cable); the payload stays well inside."""
    p = NOMINAL.replace(
        static_friction=NOMINAL.static_friction * friction,
        coulomb_friction=NOMINAL.coulomb_friction * friction,
        payload_mass=NOMINAL.payload_mass * 1.15,
        servo_offset=1e-3,
    )
    log = idf.simulate_log(idf.make_plan(NOMINAL), p, seed=0)
    travel = log.encoder_counts * p.encoder_resolution * p.pulley_radius
    assert np.abs(travel).max() < 0.5 * p.half_stroke


def test_the_log_records_the_command_sent_centering_included() -> None:
    plan = idf.make_plan(NOMINAL, SHORT)
    log = idf.simulate_log(plan, NOMINAL, seed=0)
    c = log.encoder_counts
    expected = plan.command + np.array([idf.centering(c[k], c[k - 1] if k else c[k], NOMINAL) for k in range(len(c))])
    np.testing.assert_allclose(log.command, np.clip(expected, -1, 1), rtol=0, atol=1e-15)


# --- the round trip -----------------------------------------------------------------------------------------------

#: what the short plan's fit must recover (relative error): looser than the issue's targets, which the benchmark
#: (experiments.identify_bench) measures on the default plan
TOLERANCE = {
    "payload_mass": 0.05, "counterweight_mass": 0.05, "static_friction": 0.10, "coulomb_friction": 0.10,
    "cable_axial_stiffness": 0.10, "pulley_damping": 0.40, "gauge_gain": 0.05, "gauge_offset": 0.02,
}  # fmt: skip


@pytest.fixture(scope="module")
def short_log() -> tuple[PlantParams, idf.Log]:
    true = Randomization().sample(NOMINAL, np.random.default_rng(3))
    return true, idf.simulate_log(idf.make_plan(NOMINAL, SHORT), true, seed=3)


def test_round_trip_recovers_the_true_rig(short_log: tuple[PlantParams, idf.Log]) -> None:
    true, log = short_log
    fit = idf.fit_log(log, NOMINAL, bootstrap=0)
    for name, tol in TOLERANCE.items():
        est = fit.estimate(name)
        assert est.value == pytest.approx(getattr(true, name), rel=tol), name
        assert est.stderr > 0 and est.lo < est.value < est.hi
    assert fit.params.gauge_noise == pytest.approx(true.gauge_noise, rel=0.2)
    assert set(fit.kept) == set(PlantParams.__dataclass_fields__) - {*idf.FITTED, idf.NOISE_FIELD}
    assert {getattr(fit.params, k) for k in fit.kept} == {getattr(NOMINAL, k) for k in fit.kept}


def test_log_csv_round_trip_is_exact(short_log: tuple[PlantParams, idf.Log], tmp_path: Path) -> None:
    _, log = short_log
    idf.write_log(log, tmp_path / "log.csv")
    back = idf.read_log(tmp_path / "log.csv", NOMINAL)
    np.testing.assert_array_equal(back.command, log.command)
    np.testing.assert_array_equal(back.encoder_counts, log.encoder_counts)
    np.testing.assert_allclose(back.gauge_V, log.gauge_V, rtol=0, atol=5e-7)


# --- the command line ---------------------------------------------------------------------------------------------


def run(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    code = run_cli(idf.main, argv, prog="python -m gc_env.identify", stderr=err)
    return code, err.getvalue()


def test_cli_plan_simulate_fit(short_log: tuple[PlantParams, idf.Log], tmp_path: Path) -> None:
    true, _ = short_log
    (tmp_path / "true.json").write_text(true.to_json())
    assert run(["plan", "--out", str(tmp_path / "plan.csv"), "--duration", str(SHORT)]) == (0, "")
    assert run(["simulate", str(tmp_path / "plan.csv"), "--params", str(tmp_path / "true.json"), "--out",
                str(tmp_path / "log.csv"), "--seed", "3"]) == (0, "")  # fmt: skip
    code, err = run(["fit", str(tmp_path / "log.csv"), "--out", str(tmp_path / "rig.json"), "--bootstrap", "0",
                     "--report", str(tmp_path / "report")])  # fmt: skip
    assert code == 0, err
    rig = PlantParams.from_json((tmp_path / "rig.json").read_text())
    assert rig.payload_mass == pytest.approx(true.payload_mass, rel=0.05)
    assert {p.name for p in (tmp_path / "report").iterdir()} == {"report.md", "estimates.csv", "held_back.png"}


def _corrupt(kind: str, text: str) -> str:
    lines = text.splitlines()
    header, rows = lines[0], [r.split(",") for r in lines[1:]]
    if kind == "missing-column":
        return "\n".join(",".join(r[:2] + r[3:]) for r in [header.split(","), *rows])
    if kind == "non-monotonic":
        rows[100][0], rows[101][0] = rows[101][0], rows[100][0]
    elif kind == "sample-rate":
        for i, r in enumerate(rows):
            r[0] = f"{i / 200.0:.6f}"
    elif kind == "nan":
        rows[500][2] = "nan"
    elif kind == "too-short":
        rows = rows[: 230 * 10]
    elif kind == "saturated":
        rows[700][2] = "9.9975"
    return "\n".join([header, *(",".join(r) for r in rows)])


@pytest.mark.parametrize(
    ("kind", "message"),
    [("missing-column", r"lacks column\(s\) \['gauge_V'\]"), ("non-monotonic", "time_s is not increasing"),
     ("sample-rate", "sampled at 200 Hz"), ("nan", "NaN"), ("too-short", "too short"), ("saturated", "saturated")],
)  # fmt: skip
def test_cli_fit_refuses_a_bad_log(kind: str, message: str, short_log: tuple[PlantParams, idf.Log], tmp_path: Path) -> None:
    _, log = short_log
    idf.write_log(log, tmp_path / "good.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text(_corrupt(kind, (tmp_path / "good.csv").read_text()))
    out, report = tmp_path / "rig.json", tmp_path / "report"
    code, err = run(["fit", str(bad), "--out", str(out), "--report", str(report)])
    assert code == USAGE_ERROR
    assert err.count("\n") == 1 and err.startswith("python -m gc_env.identify: error: "), err
    assert re.search(message, err), err
    assert not out.exists() and not report.exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["plan", "--duration", "500"], "duration"), (["fit", "missing.csv"], "no such file"),
     (["simulate", "missing.csv"], "no such file"), (["fit", "log.csv", "--bootstrap", "-1"], "bootstrap")],
)  # fmt: skip
def test_cli_refuses_bad_arguments(argv: list[str], message: str, tmp_path: Path) -> None:
    (tmp_path / "log.csv").write_text("time_s,command,gauge_V,encoder_counts\n")
    argv = [a if a != "log.csv" else str(tmp_path / "log.csv") for a in argv] + ["--out", str(tmp_path / "x")]
    code, err = run(argv)
    assert code == USAGE_ERROR and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "x").exists()


def test_a_still_load_cell_column_changes_nothing(short_log: tuple[PlantParams, idf.Log], tmp_path: Path) -> None:
    """``external_force_N`` read and simulated; a force that never varies cannot calibrate the gauge (the fit then
    splits the payload mass from the gauge gain by the cable modes, as without a load cell)."""
    _, log = short_log
    idf.write_log(dataclasses.replace(log, external_force=np.zeros(len(log))), tmp_path / "cell.csv")
    idf.write_log(log, tmp_path / "plain.csv")
    cell = idf.read_log(tmp_path / "cell.csv", NOMINAL)
    assert cell.external_force is not None and not cell.external_force.any()
    plain = idf.read_log(tmp_path / "plain.csv", NOMINAL)
    assert idf.fit_log(cell, NOMINAL, bootstrap=0).params == idf.fit_log(plain, NOMINAL, bootstrap=0).params
