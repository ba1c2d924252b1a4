"""Bad input gets a clear error, nothing silent: parameters, env kwargs, scenarios, actions, call order and the
command-line tools.

A ``ValueError`` names the offending field, its value and what is allowed; the command-line tools turn such errors
(and usage errors, missing or corrupt files) into one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import io
import json
import math
import re
import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import registry
from gymnasium.error import ResetNeeded

import baselines  # noqa: F401  (registers the residual env)
import gc_env
from gc_env import PlantParams, Randomization, RewardWeights
from gc_env.cli import USAGE_ERROR, existing_file, one_line, run_cli
from gc_env.sim import dynamics as dyn
from gc_env.sim import scenarios as sc
from gc_env.sim.plant import PlantBatch

ENV_ID = "gc_env/GravityCompensation-v0"
RESIDUAL_ID = "gc_env/ResidualGravityCompensation-v0"
FIELDS = {f.name: f for f in dataclasses.fields(PlantParams)}
NUMERIC = [name for name in FIELDS if name != "cable_model"]


# --- PlantParams: every field ---


def _outside(name: str) -> list[object]:
    """Values just outside a field's range, non-finite values and wrong types."""
    meta = FIELDS[name].metadata
    lo, hi = meta["lo"], meta["hi"]
    integer = isinstance(FIELDS[name].default, int)
    below = lo if meta["lo_open"] else (lo - 1 if integer else lo - abs(lo) * 1e-3 - 1e-9)
    above = hi if meta["hi_open"] else (hi + 1 if integer else hi + abs(hi) * 1e-3 + 1e-9)
    return [below, above, "1", True, None] + ([2.5] if integer else [math.nan, math.inf, -math.inf])


@pytest.mark.parametrize(("name", "value"), [(n, v) for n in NUMERIC for v in _outside(n)])
def test_every_field_out_of_range_names_field_value_and_range(name: str, value: object) -> None:
    with pytest.raises(ValueError) as err:
        PlantParams(**{name: value})
    message = str(err.value)
    meta = FIELDS[name].metadata
    assert message.startswith(f"{name}={value!r}")
    assert f"{meta['lo']}, {meta['hi']}" in message  # the allowed range


def test_unknown_cable_model_lists_the_models() -> None:
    with pytest.raises(ValueError, match=r"cable_model='stiff' must be 'elastic' or 'rigid'"):
        PlantParams(cable_model="stiff")


def test_every_default_and_numpy_scalars_are_accepted() -> None:
    p = PlantParams()
    PlantParams(payload_mass=np.float32(0.3), adc_bits=np.int64(12), substeps=np.int32(8))
    assert p.replace() == p


@pytest.mark.parametrize(
    ("changes", "pattern"),
    [
        ({"coulomb_friction": 7e-3}, r"coulomb_friction=0.007 must not exceed static_friction=0.00665"),
        ({"half_stroke": 4.2}, r"half_stroke=4.2 must be shorter than payload_cable_length=4.15"),
        ({"half_stroke": 1.9}, r"half_stroke=1.9 must be shorter than counterweight_cable_length=1.85"),
        ({"cable_axial_stiffness": 100.0}, r"cable_axial_stiffness=100.0 N is too soft .* allowed range \[141.6, 1e7\] N"),
        ({"cable_loss_time": 0.1}, r"substeps=8 is too few for this cable .* allowed range \[68, 1000\]"),
        ({"cable_axial_stiffness": 1e7, "cable_loss_time": 0.1}, r"no substeps up to 1000 integrate this cable stably"),
        ({"pulley_damping": 0.5}, r"pulley_damping=0.5 N m s/rad .* allowed range \[0, 0.1196\]"),
        ({"adc_range": 1.0}, r"adc_range=1.0 V cannot hold the strain-gauge output at 1 N"),
    ],
)
def test_physical_limits_name_the_field_and_the_allowed_range(changes: dict, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        PlantParams(**changes)


def test_limits_that_only_concern_the_elastic_cable_do_not_bind_the_rigid_one() -> None:
    PlantParams(cable_model="rigid", half_stroke=1.9, cable_loss_time=0.1, cable_axial_stiffness=100.0)
    assert PlantParams(cable_model="rigid").min_substeps == 1


def test_the_substep_limit_is_real_the_integrator_blows_up_below_it() -> None:
    """A plant with too few substeps (8, the default), forced past the validation into the kernel, goes unstable
    at rest near the end of the stroke (where the counterweight cable is short and stiff); at the minimum substeps
    the validation asks for it stays at rest.  (The limit keeps a margin: this plant goes unstable below about 14.)"""
    slow = PlantParams(cable_loss_time=0.1, substeps=68, gauge_noise=0.0)
    assert slow.min_substeps == 68

    def peak_speed(substeps: int) -> float:
        plant = PlantBatch(1, slow, target_gravity=0.0, reward_weights=RewardWeights(), randomization=None,
                           initial_position=-1.4)  # fmt: skip
        plant.reset_plant(0, np.random.default_rng(0), sc.rest())
        plant.params[0, dyn.P_NSUB] = substeps  # what PlantParams would refuse
        plant.state[0, dyn.S_VZ] = 1e-3  # a tiny disturbance
        peak = 0.0
        for _ in range(230):
            plant.step(np.array([slow.imbalance_torque / slow.max_torque]))
            if not np.all(np.isfinite(plant.state[0])):
                return math.inf
            peak = max(peak, abs(plant.state[0, dyn.S_VZ]))
        return peak

    assert peak_speed(68) < 2e-3
    assert peak_speed(8) > 1.0  # exponential growth from a 1 mm/s disturbance


def test_randomization_and_reward_weights_ranges() -> None:
    with pytest.raises(ValueError, match=r"Randomization.friction=\(1.6, 0.5\) must be a finite range with lo <= hi"):
        Randomization(friction=(1.6, 0.5))
    with pytest.raises(ValueError, match=r"Randomization.payload_mass=\(0.0, 1.0\) must be positive factors"):
        Randomization(payload_mass=(0.0, 1.0))
    with pytest.raises(ValueError, match=r"RewardWeights.acceleration_scale=0.0 must be a finite number > 0"):
        RewardWeights(acceleration_scale=0.0)
    with pytest.raises(ValueError, match=r"RewardWeights.effort=nan"):
        RewardWeights(effort=math.nan)


# --- env kwargs, single and vector env ---


def make_single(**kwargs: Any) -> gym.Env:
    return gym.make(ENV_ID, **kwargs)


def make_vector(**kwargs: Any) -> Any:
    return gym.make_vec(ENV_ID, num_envs=2, **kwargs)


MAKERS = [pytest.param(make_single, id="single"), pytest.param(make_vector, id="vector")]

BAD_KWARGS = [
    ({"params": [0.3]}, r"params=\[0.3\] must be a gc_env.PlantParams, a mapping of its fields or None"),
    ({"params": {"mass": 0.3}}, r"params has unknown field\(s\) \['mass'\]; known: \['payload_mass'"),
    ({"params": {"payload_mass": "heavy"}}, r"params: payload_mass='heavy' must be a real number in \(0"),
    ({"params": {"payload_mass": -1.0}}, r"params: payload_mass=-1.0 is outside the allowed range"),
    ({"randomization": (0.5, 1.5), "randomize": True}, r"randomization=\(0.5, 1.5\) must be a gc_env.Randomization"),
    ({"randomization": {"friction": 0.5}, "randomize": True}, r"Randomization.friction=0.5 must be a pair of numbers"),
    ({"randomization": {"friction": [2.0, 0.5]}, "randomize": True}, r"Randomization.friction=\(2.0, 0.5\) must be a finite"),
    ({"randomization": {"frict": [0.5, 2]}, "randomize": True}, r"randomization has unknown field\(s\) \['frict'\]"),
    ({"reward_weights": [1.0]}, r"reward_weights=.* must be a gc_env.RewardWeights, a mapping of its fields or None"),
    ({"reward_weights": {"vel": 1.0}}, r"reward_weights has unknown field\(s\) \['vel'\]; known: \['acceleration'"),
    ({"reward_weights": {"velocity": -1.0}}, r"RewardWeights.velocity=-1.0 must be a finite number >= 0"),
    ({"initial_position": 1.5}, r"initial_position=1.5 must be a number in \(-1.5, 1.5\) m"),
    ({"initial_position": math.nan}, r"initial_position=nan must be a number in \(-1.5, 1.5\) m"),
    ({"initial_position": True}, r"initial_position=True must be a number"),
    ({"initial_position": "0.1"}, r"initial_position='0.1' must be a number"),
    ({"target_gravity": "jupiter"}, r"target_gravity='jupiter' is not a known preset; known: \['lunar', 'mars'"),
    ({"target_gravity": -1.0}, r"target_gravity=-1.0 must be a finite number in \[0, 9\) m/s\^2"),
    ({"target_gravity": True}, r"target_gravity=True must be a number in \[0, 9\) m/s\^2 or a preset"),
    ({"target_gravity": "mars", "params": PlantParams(gravity=3.0)}, r"target_gravity=3.71 m/s\^2 must be below .*gravity=3.0"),
    ({"scenario": "stairs"}, r"unknown scenario 'stairs'; known scenarios: random, rest, step_1.03"),
    ({"scenario": 3}, r"scenario=3 must be a gc_env.sim.scenarios.Scenario, one of \['random'"),
    ({"scenario": {}}, r"scenario=\{\} must be a gc_env.sim.scenarios.Scenario, one of"),
    ({"scenario": {"stairs": {}}}, r"scenario \{'stairs': ...\}: unknown kind; configurable kinds: random, rest, step"),
    ({"scenario": {"random": 0.5}}, r"scenario \{'random': 0.5\}: the value must be a mapping of keyword arguments"),
    ({"scenario": {"random": {"rests": [1, 2]}}}, r"unexpected keyword argument 'rests'; RandomMotion takes \['max_force'"),
    ({"scenario": {"random": {"rest": [2, 1]}}}, r"rest=\(2, 1\) must satisfy 0 < lo <= hi"),
    ({"true_params": [0.3]}, r"true_params=.* must be a gc_env.PlantParams, a mapping of its fields or None"),
    ({"true_params": {"payload_mass": 0}}, r"true_params: payload_mass=0 is outside the allowed range"),
    ({"true_params": PlantParams(), "randomize": True}, r"true_params fixes the simulated plant"),
]


@pytest.mark.parametrize("make", MAKERS)
@pytest.mark.parametrize(("kwargs", "pattern"), BAD_KWARGS)
def test_bad_env_kwargs_raise_clear_value_errors(make: Callable[..., Any], kwargs: dict, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        make(**kwargs)


@pytest.mark.parametrize(
    "make",
    [
        make_single,
        make_vector,
    ],
)
def test_randomize_must_be_a_bool(make: Callable[..., Any]) -> None:
    with pytest.raises(ValueError, match=r"randomize='yes' must be True or False"):
        make(randomize="yes")


def test_single_env_render_mode_and_vector_env_arguments() -> None:
    with pytest.raises(ValueError, match=r"render_mode='video' must be None or one of \['human', 'rgb_array'\]"):
        gc_env.GravityCompensationEnv(render_mode="video")
    with pytest.raises(ValueError, match=r"num_envs=0 must be a positive integer"):
        gc_env.GravityCompensationVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match=r"max_episode_steps=0 must be a positive integer or None"):
        gc_env.GravityCompensationVectorEnv(num_envs=2, max_episode_steps=0)


@pytest.mark.parametrize("make", MAKERS)
def test_unknown_reset_options_are_refused(make: Callable[..., Any]) -> None:
    env = make()
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['scenaro'\]; known:"):
        env.reset(seed=0, options={"scenaro": "rest"})
    with pytest.raises(ValueError, match=r"unknown scenario 'nope'; known scenarios:"):
        env.reset(seed=0, options={"scenario": "nope"})


# --- scenarios ---


@pytest.mark.parametrize(
    ("build", "pattern"),
    [
        (lambda: sc.step(math.nan), r"amplitude=nan must be a finite number in \[-100, 100\]"),
        (lambda: sc.step(1.0, start=-1.0), r"start=-1.0 must be a finite number in \[0, inf\]"),
        (lambda: sc.step(1.0, duration=0.0), r"duration=0.0 must be > 0 s"),
        (lambda: sc.ramp(math.inf), r"rate=inf must be a finite number"),
        (lambda: sc.truss_share(mean=0.9, amplitude=0.2), r"mean \+/- amplitude = 0.9 \+/- 0.2 must stay within \[0, 1\)"),
        (lambda: sc.power_loss(at=-0.5), r"at=-0.5 must be a finite number in \[0, inf\]"),
        (lambda: sc.sensor_fault("gauge_melted"), r"sensor fault kind='gauge_melted' is unknown; known: \['gauge_stuck'"),
        (lambda: sc.sensor_fault("gauge_spikes", rate=1.5), r"rate=1.5 must be a finite number in \[0, 1\]"),
        (lambda: sc.overload(extra_mass=-1.0), r"extra_mass=-1.0 must be a finite number in \[0, 100\]"),
        (lambda: sc.overload(ramp_time=math.nan), r"ramp_time=nan must be a finite number"),
        (lambda: sc.RandomMotion(max_force=0.0), r"max_force=0.0 must be a finite number in \(0, 100\]"),
        (lambda: sc.RandomMotion(rest=(1.0, 0.5)), r"rest=\(1.0, 0.5\) must satisfy 0 < lo <= hi"),
    ],
)
def test_bad_scenario_arguments_raise_clear_value_errors(build: Callable[[], object], pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        build()


def test_every_named_scenario_builds_and_runs() -> None:
    env = gym.make(ENV_ID)
    for name in sc.SCENARIO_NAMES:
        own = gym.make(ENV_ID, scenario=name)  # the name as the env's own scenario: the reset option must match it
        env.reset(seed=0, options={"scenario": name})
        own.reset(seed=0)
        for _ in range(30):
            a = env.step(np.zeros(1, np.float32))
            b = own.step(np.zeros(1, np.float32))
            assert np.isfinite(a[0]).all() and -1.0 <= a[1] <= 0.0 and not a[2], name
            assert np.array_equal(a[0], b[0]) and a[4] == b[4], name


# --- actions ---


BAD_ACTIONS = [
    (np.array([np.nan], np.float32), r"action must be finite"),
    (np.array([np.inf]), r"action must be finite"),
    (np.array([-np.inf]), r"action must be finite"),
    ([None], r"action must be real numbers .* got list of dtype object"),
    ("0.5", r"action must be real numbers .* got str: '0.5'"),
    (b"1", r"action must be real numbers .* got bytes"),
    (np.array(["0.5"]), r"action must be real numbers .* got ndarray of dtype <U3"),
    (0.5 + 0.1j, r"action must be real numbers .* got complex of dtype complex128"),
    (np.array([0.5 + 0j]), r"action must be real numbers .* of dtype complex128"),
    (object(), r"action must be real numbers .* got object of dtype object"),
    (np.array([0.5], dtype=object), r"action must be real numbers .* of dtype object"),
    (True, r"action must be real numbers .* got bool of dtype bool"),
    (np.zeros(2), r"action has shape \(2,\); expected 1 value"),
    (np.zeros((1, 2)), r"action has shape \(1, 2\); expected 1 value"),
    (np.zeros(0), r"action has shape \(0,\); expected 1 value"),
]


@pytest.mark.parametrize(("action", "pattern"), BAD_ACTIONS)
def test_bad_actions_raise_value_errors(action: object, pattern: str) -> None:
    env = gc_env.GravityCompensationEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=pattern):
        env.step(action)


def test_bad_vector_actions_raise_value_errors() -> None:
    env = make_vector()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be finite"):
        env.step(np.array([[0.0], [np.nan]]))
    with pytest.raises(ValueError, match=r"action has shape \(3, 1\); expected 2 value"):
        env.step(np.zeros((3, 1)))


@pytest.mark.parametrize("command", [5.0, -3.0, 1e30, -1e30])
def test_out_of_range_actions_are_clipped_to_full_torque(command: float) -> None:
    env = gc_env.GravityCompensationEnv(params=PlantParams(motor_time_constant=0.0), scenario="rest")
    env.reset(seed=0)
    obs, *_ = env.step(np.array([command]))
    assert obs[4] == math.copysign(1.0, command)  # the pending command, as the motor will apply it
    _, _, _, _, info = env.step(np.array([0.0]))
    assert info["motor_torque"] == pytest.approx(math.copysign(env.params.max_torque, command), rel=1e-12)


# --- call order ---


def test_step_before_reset_is_refused() -> None:
    with pytest.raises(ResetNeeded):  # gym.make keeps Gymnasium's OrderEnforcing wrapper
        gym.make(ENV_ID).step(np.zeros(1, np.float32))
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        gc_env.GravityCompensationEnv().step(np.zeros(1))
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        make_vector().step(np.zeros((2, 1)))


@pytest.mark.skipif(RESIDUAL_ID not in registry, reason=f"{RESIDUAL_ID} is not registered")
def test_residual_env_step_before_reset_is_refused() -> None:
    with pytest.raises(ResetNeeded):
        gym.make(RESIDUAL_ID).step(np.zeros(1, np.float32))


# --- command-line tools ---


def dummy_main(argv: list[str] | None = None) -> int:
    """A small script in the shape every entry point has."""
    parser = argparse.ArgumentParser(prog="dummy")
    parser.add_argument("--steps", type=int, required=True)
    parser.add_argument("--agent", type=existing_file)
    parser.add_argument("--crash", action="store_true")
    args = parser.parse_args(argv)
    if args.steps < 1:
        raise ValueError(f"--steps {args.steps} must be >= 1")
    if args.agent is not None:
        if args.agent.suffix == ".zip":
            zipfile.ZipFile(args.agent)
        else:
            json.loads(args.agent.read_text())
    if args.crash:
        raise TypeError("a bug keeps its traceback")
    return 0


def run(main: Callable[[list[str] | None], int | None], argv: list[str]) -> tuple[int, list[str]]:
    err = io.StringIO()
    code = run_cli(main, argv, prog="dummy", stderr=err)
    return code, err.getvalue().splitlines()


@pytest.mark.parametrize(
    ("argv", "pattern"),
    [
        (["--steps", "ten"], r"^dummy: error: argument --steps: invalid int value: 'ten' \(see dummy --help\)$"),
        ([], r"^dummy: error: the following arguments are required: --steps"),
        (["--steps", "1", "--bogus"], r"^dummy: error: unrecognized arguments: --bogus"),
        (["--steps", "0"], r"^dummy: error: --steps 0 must be >= 1$"),
        (["--steps", "1", "--agent", "/no/such/a.json"], r"^dummy: error: argument --agent: no such file: '/no/such/a.json'"),
    ],
)
def test_cli_errors_are_one_line_and_exit_2(argv: list[str], pattern: str) -> None:
    code, lines = run(dummy_main, argv)
    assert code == USAGE_ERROR
    assert len(lines) == 1 and re.match(pattern, lines[0]), lines


def test_cli_corrupt_files_are_one_line_errors(tmp_path: Path) -> None:
    bad_json = tmp_path / "agent.json"
    bad_json.write_text('{"algo": "sac", ')
    bad_zip = tmp_path / "model.zip"
    bad_zip.write_bytes(b"not a zip archive")
    for path, pattern in ((bad_json, r"Expecting property name"), (bad_zip, r"File is not a zip file")):
        code, lines = run(dummy_main, ["--steps", "1", "--agent", str(path)])
        assert code == USAGE_ERROR
        assert len(lines) == 1 and re.search(pattern, lines[0]), lines


def test_cli_success_help_and_bugs() -> None:
    assert run(dummy_main, ["--steps", "3"]) == (0, [])
    assert run_cli(dummy_main, ["--help"], stderr=io.StringIO()) == 0
    with pytest.raises(TypeError, match="a bug keeps its traceback"):
        run(dummy_main, ["--steps", "1", "--crash"])

    def interrupted(argv: list[str] | None) -> int:
        raise KeyboardInterrupt

    assert run(interrupted, []) == (130, ["dummy: interrupted"])
    assert argparse.ArgumentParser.error.__name__ == "error"  # the patch is undone
    with pytest.raises(SystemExit):
        argparse.ArgumentParser(prog="x").parse_args(["--nope"])


def test_one_line_collapses_multi_line_messages() -> None:
    assert one_line(ValueError("corrupt:\n  unexpected key\n  'fc.0'")) == "corrupt: unexpected key 'fc.0'"
    assert one_line(KeyError("algo")) == "KeyError: 'algo'"


CLI_MODULES = ["experiments.reproduce_paper", "experiments.compare", "experiments.analysis", "experiments.bench", "agents.train"]


@pytest.mark.parametrize("module", CLI_MODULES)
def test_project_clis_reject_unknown_options_in_one_line(module: str) -> None:
    """Every entry point's ``main`` run through ``run_cli``: an unknown option is one line and exit code 2."""
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name == module:
            pytest.skip(f"{module} does not exist yet")
        raise
    code, lines = run(mod.main, ["--no-such-option"])
    assert code == USAGE_ERROR
    assert len(lines) == 1 and "unrecognized arguments: --no-such-option" in lines[0], lines


def test_a_script_run_from_the_shell_prints_one_line_and_exits_2() -> None:
    """The real thing: ``python -m experiments.faults`` with a bad argument, no traceback."""
    proc = subprocess.run(
        [sys.executable, "-m", "experiments.faults", "--episodes", "zero"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == USAGE_ERROR
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m experiments.faults: error: argument --episodes"), proc.stderr
    assert "Traceback" not in proc.stderr


def test_missing_and_corrupt_agent_files_give_clear_errors(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    from agents.pretrained import load_pretrained

    with pytest.raises(FileNotFoundError, match=r"no shipped agent 'ghost' in .* \(need ghost.json and ghost.pt\)"):
        load_pretrained("ghost", directory=tmp_path)
    (tmp_path / "broken.json").write_text("{ not json")
    (tmp_path / "broken.pt").write_bytes(b"\x00" * 16)
    with pytest.raises(ValueError, match=r"agent metadata .*broken.json is corrupt"):
        load_pretrained("broken", directory=tmp_path)
    (tmp_path / "broken.json").write_text(json.dumps({"algo": "sac", "env_id": ENV_ID}))
    with pytest.raises(ValueError, match=r"agent weights .*broken.pt \(16 bytes\) are truncated or corrupt"):
        load_pretrained("broken", directory=tmp_path)

    def main(argv: list[str] | None) -> int:
        load_pretrained("broken", directory=tmp_path)
        return 0

    code, lines = run(main, [])
    assert code == USAGE_ERROR and len(lines) == 1 and "are truncated or corrupt" in lines[0]


ROUND_TRIP = [
    pytest.param({"params": PlantParams(static_friction=0.008)}, id="params"),
    pytest.param(
        {"params": {"static_friction": 0.008}, "randomize": True, "randomization": {"friction": [0.5, 2.0]}}, id="mappings"
    ),
    pytest.param({"randomize": True, "randomization": gc_env.Randomization(friction=(0.5, 2.0))}, id="randomization"),
    pytest.param({"scenario": sc.RandomMotion(weights=(0.3, 0.2, 0.5)) + sc.Ramp(0.2, start=1.0)}, id="scenario"),
    pytest.param({"scenario": sc.Step(1.0) + sc.Step(-1.0, start=2.0)}, id="same-kind-twice"),
    pytest.param({"true_params": PlantParams(static_friction=0.01), "reward_weights": RewardWeights(velocity=0.1)}, id="true"),
]


@pytest.mark.parametrize("env_id", [ENV_ID, "gc_env/ResidualGravityCompensation-v0"])
@pytest.mark.parametrize("kwargs", ROUND_TRIP)
def test_spec_json_round_trip_makes_the_same_env(env_id: str, kwargs: dict) -> None:
    from gymnasium.envs.registration import EnvSpec

    env = gym.make(env_id, **kwargs)
    again = gym.make(EnvSpec.from_json(env.spec.to_json()))
    assert again.unwrapped.params == env.unwrapped.params
    assert again.spec.to_json() == env.spec.to_json()
    traj = []
    for e in (env, again):
        obs, _ = e.reset(seed=5)
        rows = [obs]
        for k in range(60):
            rows.append(e.step(np.array([0.02 * np.sin(k)], dtype=np.float32))[0])
        traj.append(np.array(rows))
    np.testing.assert_array_equal(traj[0], traj[1])


def test_vector_env_accepts_mappings_and_keeps_a_json_spec() -> None:
    venv = gym.make_vec(ENV_ID, num_envs=2, params={"static_friction": 0.008}, scenario=sc.Step(1.0) + sc.Step(-1.0, start=2.0))
    assert venv.unwrapped.params.static_friction == 0.008
    assert sc.as_scenario(venv.spec.kwargs["scenario"]) == sc.Step(1.0) + sc.Step(-1.0, start=2.0)



def test_a_truncated_weights_file_is_named_as_such_and_a_directory_may_be_a_str(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    from agents import PRETRAINED
    from agents.pretrained import PRETRAINED_DIR, available, load_pretrained

    name = PRETRAINED[0]
    assert load_pretrained(name, directory=str(PRETRAINED_DIR)).name == name  # a str, as a user types it
    assert available(str(PRETRAINED_DIR)) == PRETRAINED
    (tmp_path / f"{name}.json").write_bytes((PRETRAINED_DIR / f"{name}.json").read_bytes())
    whole = (PRETRAINED_DIR / f"{name}.pt").read_bytes()
    (tmp_path / f"{name}.pt").write_bytes(whole[: len(whole) // 2])  # an interrupted copy
    with pytest.raises(ValueError, match=rf"agent weights .*{name}.pt \({len(whole) // 2} bytes\) are truncated or corrupt"):
        load_pretrained(name, directory=str(tmp_path))


# --- more nonsense that must not pass silently ---


@pytest.mark.parametrize(("action", "pattern"), BAD_ACTIONS)
def test_bad_actions_raise_value_errors_in_the_vector_and_residual_envs(action: object, pattern: str) -> None:
    venv = gym.make_vec(ENV_ID, num_envs=1)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=pattern):
        venv.step(action)
    res = gym.make(RESIDUAL_ID).unwrapped
    res.reset(seed=0)
    with pytest.raises(ValueError, match=pattern):
        res.step(action)


def _run_into_the_end_stop(env: Any) -> dict:
    env.reset(seed=0)
    for _ in range(2000):
        _, _, terminated, _, info = env.step(np.array([0.5], np.float32))
        if terminated:
            return info
    raise AssertionError("never terminated")


@pytest.mark.parametrize(
    "make", [lambda: gc_env.GravityCompensationEnv(scenario="rest"), lambda: gym.make(ENV_ID, scenario="rest")]
)
def test_step_after_termination_without_reset_is_refused(make: Callable[[], Any]) -> None:
    env = make()
    info = _run_into_the_end_stop(env)
    assert info["termination_reason"] == "end_stop"
    with pytest.raises(RuntimeError, match=r"the episode has terminated \(end_stop\): call reset\(\) before step\(\)"):
        env.step(np.zeros(1, np.float32))
    env.reset(seed=1)  # a reset clears it
    env.step(np.zeros(1, np.float32))


@pytest.mark.parametrize("env_id", [ENV_ID, RESIDUAL_ID])
@pytest.mark.parametrize(
    "mask",
    [
        np.ones(3, dtype=bool),
        np.ones(1, dtype=bool),
        np.ones((2, 1), dtype=bool),
        np.array([1, 0]),
        [True],
        np.array([0.0, 1.0]),
    ],
)
def test_a_reset_mask_of_the_wrong_length_or_type_is_refused(env_id: str, mask: object) -> None:
    venv = gym.make_vec(env_id, num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"reset_mask must be a boolean array of shape \(2,\), one entry per env"):
        venv.reset(options={"reset_mask": mask})
    venv.reset(options={"reset_mask": np.array([True, False])})  # the right one passes


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"residual_torque": 0.2}, r"residual_torque=0.2 N m exceeds the motor's limit, params.max_torque=0.104 N m"),
        ({"residual_torque": 0.025, "params": PlantParams(max_current=0.2)}, r"residual_torque=0.025 N m exceeds .*=0.0104 N m"),
    ],
)
@pytest.mark.parametrize("vector", [False, True])
def test_a_residual_torque_above_the_motor_limit_is_refused(kwargs: dict, pattern: str, vector: bool) -> None:
    with pytest.raises(ValueError, match=pattern):
        gym.make_vec(RESIDUAL_ID, num_envs=2, **kwargs) if vector else gym.make(RESIDUAL_ID, **kwargs)


def test_the_residual_torque_may_reach_the_motor_limit() -> None:
    p = PlantParams()
    env = gym.make(RESIDUAL_ID, residual_torque=p.max_torque, scenario="rest")
    env.reset(seed=0)
    for _ in range(40):  # 8 residual time constants: the low-passed residual reaches its full scale
        _, _, terminated, _, info = env.step(np.ones(1, np.float32))
        if terminated:
            break
    assert info["residual_torque"] == pytest.approx(p.max_torque, rel=1e-3)
    # the sum saturates at the motor limit
    assert env.unwrapped.core.applied_torque[0] <= p.max_torque + 1e-12


@pytest.mark.parametrize(
    ("value", "shown"),
    [
        (1.0, "1.0"), ("ab", "'ab'"), ((1.0, 2.0, 3.0), r"\(1.0, 2.0, 3.0\)"), (("a", "b"), r"\('a', 'b'\)"), (None, "None"),
        ((True, 2.0), r"\(True, 2.0\)"),
    ],
)
def test_a_randomization_range_that_is_not_a_pair_names_the_field(value: object, shown: str) -> None:
    pattern = rf"Randomization.friction={shown} must be a pair of numbers \(lo, hi\)"
    with pytest.raises(ValueError, match=pattern):
        Randomization(friction=value)


def test_a_randomization_accepts_numpy_numbers() -> None:
    assert Randomization(friction=(np.float32(0.5), np.int64(2))).friction[1] == 2


@pytest.mark.parametrize(
    ("build", "pattern"),
    [
        (lambda: sc.step("1.0"), r"Step.amplitude='1.0' must be a number"),
        (lambda: sc.Step(None), r"Step.amplitude=None must be a number"),
        (lambda: sc.step(1.0, start="now"), r"Step.start='now' must be a number"),
        (lambda: sc.rest(initial_position="top"), r"Rest.initial_position='top' must be a number or None"),
        (lambda: sc.ramp(0.1, limit=[3.0]), r"Ramp.limit=\[3.0\] must be a number"),
        (lambda: sc.RandomMotion(rest=0.5), r"RandomMotion.rest=0.5 must be a \(low, high\) pair of numbers"),
        (lambda: sc.RandomMotion(weights=(1.0, 1.0)), r"RandomMotion.weights=\(1.0, 1.0\) must be a tuple of 3 numbers"),
        (lambda: sc.SensorFault(3), r"SensorFault.kind=3 must be a string"),
        (lambda: sc.TrussShare(phase="zero"), r"TrussShare.phase='zero' must be a number or None"),
        (lambda: sc.Overload(extra_mass=True), r"Overload.extra_mass=True must be a number"),
        (lambda: sc.as_scenario({"step": {"amplitude": "big"}}), r"Step.amplitude='big' must be a number"),
        (lambda: sc.as_scenario({"random": {"rest": [0.1, "x"]}}), r"RandomMotion.rest=\(0.1, 'x'\) must be a \(low, high"),
        (lambda: sc.Combined((sc.rest(), "step")), r"Combined.parts=.* must be a tuple of scenarios"),
    ],
)
def test_a_scenario_field_of_the_wrong_type_is_named(build: Callable[[], object], pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        build()


def test_every_scenario_field_annotation_is_checked() -> None:
    """Each field type of every scenario class is one the type check knows (a new one must be added to it)."""
    def subclasses(cls: type) -> list[type]:
        return [c for s in cls.__subclasses__() for c in (s, *subclasses(s))]

    for cls in subclasses(sc.Scenario):
        for f in dataclasses.fields(cls):
            assert str(f.type) in sc._FIELD_TYPES, f"{cls.__name__}.{f.name}: {f.type}"


def test_the_residual_env_refuses_a_step_after_termination_too() -> None:
    env = gym.make(RESIDUAL_ID, scenario=sc.step(8.0, start=0.0, initial_position=0.0))  # the cable goes slack
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.ones(1, np.float32))
    assert terminated and info["termination_reason"] == "cable_slack"
    with pytest.raises(RuntimeError, match=r"the episode has terminated \(cable_slack\): call reset\(\) before step\(\)"):
        env.step(np.zeros(1, np.float32))
