"""The residual envs' safety options (baselines.safety): off by default; the change-of-error rest gate ignores a
resting offset and opens on a force; the shield leaves a zero residual the base's commands bit for bit; the
departures draw inside their ranges; the action history holds the past actions and base commands."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import baselines  # noqa: F401  (registers the bases)
import baselines.residual_env as R
from baselines.safety import DEPARTURE_RANGES, Departures, rest_gate_change_step
from gc_env import PlantParams
from gc_env.protocol import evaluation as ev
from gc_env.protocol.offsets import low_friction_rigs
from gc_env.sim import scenarios as sc

ENV = "gc_env/ResidualGravityCompensation-v0"
KW = dict(base="pi_fuzzy_damped", residual_torque=0.03, residual_time_constant=0.005)


def _synthetic(offset: float, step_at: int | None, n: int = 690, seed: int = 0) -> np.ndarray:
    """Observations (n, 1, 5) of a resting rig whose tension error holds ``offset`` N plus 3 mN noise, changed by
    40 mN from sample ``step_at`` on; the encoder still."""
    rng = np.random.default_rng(seed)
    e = offset + 3e-3 * rng.standard_normal(n)
    if step_at is not None:
        e[step_at:] += 0.04
    obs = np.zeros((n, 1, 5))
    obs[:, 0, 1] = 2.4
    obs[:, 0, 0] = 2.4 - e
    return obs


def _gates(obs: np.ndarray) -> tuple[list[bool], list[bool]]:
    """The shipped gate's and the change-of-error gate's openings over ``obs``."""
    travel = R.GATE_SPEED * R.GATE_WINDOW / 230.0
    ring, slot, forced, open_ = np.zeros((1, R.GATE_WINDOW)), np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros(1, bool)
    ring2, slot2, forced2, open2 = ring.copy(), slot.copy(), forced.copy(), open_.copy()
    ref, count = np.array([obs[0, 0, 1] - obs[0, 0, 0]]), np.ones(1, np.int64)
    stuck, sign = np.ones(1, bool), np.zeros(1)
    zero, rest = [], []
    for o in obs[1:]:
        R.rest_gate_step(o, ring, slot, forced, travel, R.GATE_TENSION, R.GATE_PERSIST, open_)
        rest_gate_change_step(o, ring2, slot2, forced2, ref, count, travel, R.GATE_TENSION, R.GATE_PERSIST, open2, stuck,
                              sign)  # fmt: skip
        zero.append(bool(open_[0]))
        rest.append(bool(open2[0]))
    return zero, rest


@pytest.mark.parametrize("offset", [0.016, -0.016])
def test_a_resting_offset_opens_the_shipped_gate_and_not_the_change_gate(offset: float) -> None:
    zero, rest = _gates(_synthetic(offset, None))
    assert any(zero)  # 16 mN is above GATE_TENSION: the shipped gate takes it for a force
    assert not any(rest)


def test_a_force_opens_the_change_gate_after_persist_samples() -> None:
    _, rest = _gates(_synthetic(0.016, step_at=300))
    assert not any(rest[: 300 - 1])
    assert rest.index(True) == 300 - 1 + R.GATE_PERSIST - 1  # rest[j] is sample j + 1


def _rest_speed(p: PlantParams, action: str, **kw: object) -> float:
    env = gym.make(ENV, true_params=p, scenario=sc.rest(0.0), max_episode_steps=690, **KW, **kw)
    env.reset(seed=3)
    speed = 0.0
    for k in range(690):
        a = 0.0 if action == "zero" else (1.0 if (k // 29) % 2 == 0 else -1.0)
        *_, terminated, truncated, info = env.step(np.array([a], dtype=np.float32))
        speed = max(speed, abs(info["payload_vel"]))
        if terminated or truncated:
            break
    return speed


@pytest.mark.slow
def test_low_friction_rigs_held_by_the_base_stay_put_under_a_bang_bang_residual() -> None:
    """Low-friction rigs (0.3-0.7x static friction), trim and servo offsets inside the static friction: with the
    change gate and the shield, a bang-bang residual moves no resting payload that the base holds still."""
    held = [p for p in low_friction_rigs(8, 700_001) if _rest_speed(p, "zero", rest_gate=True) <= ev.MOVE_THRESHOLD]
    assert len(held) >= 6
    ungated = sum(_rest_speed(p, "bang") > ev.MOVE_THRESHOLD for p in held)
    assert ungated == len(held)  # without the gate the residual moves every one of them
    for p in held:
        assert _rest_speed(p, "bang", rest_gate=True, gate_reference="rest", shield=True) <= ev.MOVE_THRESHOLD


def _torques(steps: int = 276, **kw: object) -> np.ndarray:
    env = gym.make(ENV, scenario=sc.step(1.03, start=0.1, initial_position=0.0), max_episode_steps=steps,
                   randomize=True, **KW, **kw)  # fmt: skip
    env.reset(seed=5)
    out = []
    for _ in range(steps):
        *_, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        out.append(info["motor_torque"])
        if terminated or truncated:
            break
    return np.asarray(out)


def test_with_a_zero_residual_the_options_give_the_base_commands_bit_for_bit() -> None:
    base = _torques()
    for kw in ({"shield": True}, {"shield": True, "rest_gate": True, "gate_reference": "rest"}, {"action_history": True}):
        np.testing.assert_array_equal(_torques(**kw), base)


def test_the_shield_shrinks_the_residual_when_the_tension_is_low() -> None:
    core = gym.make(ENV, shield=True, **KW).unwrapped.core
    core.applied[:] = 0.0
    core.base_command[:] = 0.0
    core._tension[:] = core._shield_floor  # at the floor: no residual at all
    total = core.command(np.ones(1))
    assert total[0] == 0.0
    core._tension[:] = 2.4
    total = core.command(-np.ones(1))
    bound = (2.4 - core._shield_floor) / (core._shield_gain * core.residual_torque)
    assert 0 < -core.applied[0] <= bound + 1e-12


def test_the_departures_draw_inside_their_ranges() -> None:
    rng = np.random.default_rng(0)
    nominal = PlantParams()
    drawn = [Departures().sample(nominal, rng) for _ in range(200)]
    delays = {p.sensing_delay for p in drawn}
    assert delays == {0, 1, 2}
    for name, (lo, hi, how) in DEPARTURE_RANGES.items():
        v = np.array([getattr(p, name) for p in drawn], dtype=float)
        own = getattr(nominal, name)
        lo_v, hi_v = {"scale": (own * lo, own * hi), "offset": (own + lo, own + hi)}.get(how, (lo, hi))
        assert lo_v <= v.min() and v.max() <= hi_v, name
    env = gym.make(ENV, randomize=True, departures=True, **KW)
    env.reset(seed=0)
    assert isinstance(env.unwrapped.inner.plant.randomization, Departures)
    plain = gym.make(ENV, departures=True, **KW)  # no randomisation: no departures either (the suites' rigs as given)
    assert plain.unwrapped.inner.plant.randomization is None


def test_the_action_history_holds_the_past_actions_and_base_commands() -> None:
    env = gym.make(ENV, action_history=True, history=3, scenario=sc.step(1.03, start=0.05), **KW)
    names = env.unwrapped.core.obs_names
    assert env.observation_space.shape[0] == len(names) == len(R.residual_obs_names(3)) + 6
    obs, _ = env.reset(seed=0)
    actions, bases = [], []
    for k in range(5):
        bases.append(float(env.unwrapped.core.base_command[0]))
        a = np.array([0.1 * (k + 1)], dtype=np.float32)
        actions.append(float(a[0]))
        obs, *_ = env.step(a)
    i = names.index("residual_lag1")
    np.testing.assert_allclose(obs[i : i + 3], np.float32(actions[::-1][:3]))
    j = names.index("base_command_lag1")
    np.testing.assert_allclose(obs[j : j + 3], np.float32(bases[::-1][:3]))


def test_docs_state_the_departure_ranges() -> None:
    """docs/training.md's table of the departures names every field of DEPARTURE_RANGES with its range's ends."""
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "training.md").read_text()
    rows = {line.split("|")[1].strip(): line for line in text.splitlines() if line.startswith("| ") and "|" in line[2:]}
    for name, (lo, hi, _how) in DEPARTURE_RANGES.items():
        assert name in rows, name
        scale = 1e3 if name == "motor_time_constant" else 1.0
        for end in (lo, hi):
            assert f"{scale * end:g}".lstrip("-") in rows[name], (name, end)


def test_the_shield_cuts_a_push_against_the_force_before_breakaway() -> None:
    from baselines.safety import shield_step

    applied = np.array([-0.5, 0.5, -0.5, -0.5])
    tension = np.full(4, 2.4)
    stuck = np.array([True, True, False, True])
    sign = np.array([1.0, 1.0, 1.0, 0.0])  # +1: a force lowers the tension (the error grew)
    shield_step(applied, tension, tension.copy(), np.ones(4), 0.6, 1.0, 0.03, stuck, sign)
    # stuck and against the force: cut; along it, moving, or no force: kept (within the taut-cable bound)
    np.testing.assert_array_equal(applied, [0.0, 0.5, -0.5, -0.5])
    falling = np.array([0.5])
    bound = np.ones(1)
    shield_step(falling, np.array([0.62]), np.array([0.7]), bound, 0.6, 1.0, 0.03, np.zeros(1, bool), np.zeros(1))
    assert falling[0] == 0.0 and bound[0] == 0.0  # a falling tension carried ahead below the floor: no residual
    again = np.array([0.5])  # the tension back up: the bound recovers at SHIELD_RELEASE a sample
    shield_step(again, np.array([2.4]), np.array([2.4]), bound, 0.6, 1.0, 0.03, np.zeros(1, bool), np.zeros(1))
    from baselines.safety import SHIELD_RELEASE

    assert again[0] == bound[0] == SHIELD_RELEASE


def test_the_vector_env_with_every_option_reproduces_the_single_envs() -> None:
    """Rig i of the vector env seeded s is the single env seeded s + i, step for step, with every option on."""
    kw = dict(KW, randomize=True, departures=True, shield=True, rest_gate=True, gate_reference="rest",
              action_history=True, history=6, scenario=sc.step(1.03, start=0.1), max_episode_steps=120)  # fmt: skip
    vec = R.ResidualGravityCompensationVectorEnv(2, **kw)
    singles = [gym.make(ENV, **kw) for _ in range(2)]
    obs_v, _ = vec.reset(seed=7)
    obs_s = [env.reset(seed=7 + i)[0] for i, env in enumerate(singles)]
    rng = np.random.default_rng(0)
    for _ in range(100):
        np.testing.assert_array_equal(obs_v, np.stack(obs_s))
        a = rng.uniform(-1, 1, (2, 1)).astype(np.float32)
        obs_v, *_ = vec.step(a)
        obs_s = [env.step(a[i])[0] for i, env in enumerate(singles)]


def test_each_departure_range_lies_strictly_inside_its_sweep_axis() -> None:
    """The sweep's extreme values stay outside the training departures: the sweep measures extrapolation there."""
    from experiments.safety import _AXIS_OF
    from gc_env.protocol.robustness import AXES

    axes = {a.name: a for a in AXES}
    nominal = PlantParams()
    for name, (lo, hi, how) in DEPARTURE_RANGES.items():
        axis = axes[_AXIS_OF[name]]
        v = np.asarray(axis.values, dtype=float)
        if how == "offset":  # the axis adds to the rig's own value, as the departure does
            assert v.min() < lo and hi < v.max(), name
        elif how == "scale" and axis.kind == "scale":
            assert v.min() < lo and hi < v.max(), name
        else:  # both the value itself; the delay's lower end is the nominal rig's, 0, which training must see
            assert v.min() < lo or (name == "sensing_delay" and lo == v.min() == nominal.sensing_delay), name
            assert hi < v.max(), name
