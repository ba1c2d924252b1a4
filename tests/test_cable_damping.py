"""baselines.CableDampingController: the paper's command at zero gain, the design's stability across the stroke and
its poles in the implemented controller, clear argument errors, and the batch interface."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy import signal

import gc_env  # noqa: F401
from baselines import CableDampingController, DampingGains, PaperController, default_gains, design_damping
from baselines.damping_design import (
    critical_damping_gain,
    damped_closed_loop_poles,
    damping_filter,
    default_design,
    robust_default_damping,
)
from baselines.design import _butterworth
from gc_env import PlantParams
from gc_env.protocol.evaluation import rollout
from gc_env.sim import linear as lin
from gc_env.sim import scenarios as sc


def _env(**kw: object) -> gym.Env:
    return gym.make("gc_env/GravityCompensation-v0", scenario=sc.step(1.03, start=0.1), max_episode_steps=300, **kw)


def _observations(seed: int = 2) -> np.ndarray:
    env = _env()
    return rollout(env, PaperController(env), seed=seed).observation


def _torques(ctrl: CableDampingController | PaperController, obs: np.ndarray) -> np.ndarray:
    out = []
    for k in range(len(obs)):
        ctrl.predict(obs[k], episode_start=np.array([k == 0]))
        out.append(ctrl._torque_out[0])
    return np.asarray(out)


def test_zero_gain_is_the_papers_command_bit_for_bit() -> None:
    env = _env()
    obs = _observations()
    shape = default_design().gains
    paper = _torques(PaperController(env), obs)
    zero = _torques(CableDampingController(env, shape.with_gain(0.0)), obs)
    np.testing.assert_array_equal(zero, paper)
    damped = _torques(CableDampingController(env), obs)
    assert np.max(np.abs(damped - paper)) > 1e-4  # the designed term does act after the step


@pytest.mark.parametrize("seed", [0, 5])
def test_same_rollout_as_the_paper_with_zero_gain(seed: int) -> None:
    env = _env()
    a = rollout(env, CableDampingController(env, DampingGains(0.0, 0.3, -0.3)), seed=seed).action
    b = rollout(env, PaperController(env), seed=seed).action
    np.testing.assert_array_equal(a, b)


def test_design_is_stable_across_the_stroke_with_its_margin() -> None:
    p = PlantParams()
    design = default_design(p)
    d = design.gains
    assert design.critical_gain / d.kd == pytest.approx(design.gain_margin) and design.gain_margin == 2.0
    for z in np.linspace(-0.95 * p.half_stroke, 0.95 * p.half_stroke, 7):  # also between the checked heights
        assert np.max(np.abs(damped_closed_loop_poles(p, design.pi_gains, d, float(z)))) < 1.0
    # the critical gain is where the locus leaves the unit circle: just below stable everywhere, just above not
    below, above = d.with_gain(0.999 * design.critical_gain), d.with_gain(1.01 * design.critical_gain)
    assert all(np.max(np.abs(damped_closed_loop_poles(p, design.pi_gains, below, z))) < 1.0 for z in design.positions)
    assert any(np.max(np.abs(damped_closed_loop_poles(p, design.pi_gains, above, z))) >= 1.0 for z in design.positions)
    # the damper adds damping: the worst-case step error over the stroke is lower than the paper's loop's
    assert max(design.step_error_rms) < 0.95 * max(design.undamped_step_error_rms)


def test_naive_rate_term_is_limited_by_the_upper_mode() -> None:
    """The finding the lead answers: the plain difference (no lead) goes unstable at a lower gain."""
    p = PlantParams()
    d = default_design(p).gains
    naive = critical_damping_gain(p, default_gains(p), 0.0, 0.0)
    assert naive < critical_damping_gain(p, default_gains(p), d.lead_zero, d.lead_pole)
    assert 5e-5 < naive < 3e-4


def _impulse_response(ctrl: CableDampingController, n: int, size: float = 1e-3) -> np.ndarray:
    """Torque commands (N m, the offset removed) after a tension impulse of ``size`` N at sample 1, per N."""
    p = ctrl.params
    rest = p.payload_mass * p.gravity
    obs = np.zeros((n + 1, 5))
    obs[:, 0] = obs[:, 1] = rest
    obs[1, 0] += size
    torque = _torques(ctrl, obs)
    return (torque[1:] - torque[0]) / size


def test_implemented_controller_has_the_designs_closed_loop_poles() -> None:
    """Identify the implemented controller (fuzzy and offset adaptation off: the linear part) from its impulse
    response, close the loop around the ZOH elastic model with the one-sample delay, and compare the poles with the
    design's root locus at each checked height."""
    env = _env()
    p = PlantParams()
    design = default_design(p)
    # the linear part: the rest gate (a nonlinearity for a resting payload) off too
    ctrl = CableDampingController(env, fuzzy_enabled=False, offset_adaptation=False, rest_gate=False, design="nominal")
    h = _impulse_response(ctrl, 60)
    # the design's controller transfer function, tension -> command: -(PI * Butterworth) + the damping path
    pi, b = design.pi_gains, _butterworth(p.sample_rate)
    num_pi, den_pi = -np.polymul([pi.k2, -pi.k2 * pi.a], b.num), np.polymul([1.0, -1.0], b.den)
    num_d, den_d = damping_filter(design.gains, p.sample_period)
    num = np.polyadd(np.polymul(num_pi, den_d), np.polymul(num_d, den_pi))
    den = np.polymul(den_pi, den_d)
    expected = signal.lfilter(num, den, np.r_[1.0, np.zeros(len(h) - 1)])
    np.testing.assert_allclose(h, expected, rtol=0, atol=1e-9 * np.max(np.abs(expected)))
    # a 5th-order ARX fit of the measured response (exact: it is noise-free), then its closed loop
    order = 5
    rows = np.array([h[k - 1 : k - order - 1 : -1] if k - order - 1 >= 0 else h[k - 1 :: -1] for k in range(order + 1, 40)])
    coef = np.linalg.lstsq(rows, -h[order + 1 : 40], rcond=None)[0]
    den_id = np.r_[1.0, coef]
    num_id = np.convolve(den_id, h)[: order + 1]
    for z in design.positions:
        a, bm, c, d = lin.elastic_state_space(p, z, motor_lag=True)
        g = lin.ss_to_tf(*lin.zoh_state_space(a, bm, c, d, p.sample_period), 0, p.sample_period)
        # T = G u_applied, u_applied = u / z, u = C T:  z Gd Cd - Gn Cn = 0
        char = np.polysub(np.polymul(np.polymul([1.0, 0.0], g.den), den_id), np.polymul(g.num, num_id))
        poles = np.roots(char)
        poles = poles[np.abs(poles - 1.0) > 1e-4]  # the rigid-body position and the integrator's cancelled pair
        want = damped_closed_loop_poles(p, pi, design.gains, z)
        assert len(poles) == len(want)
        got = np.sort_complex(poles)
        for w in want:
            assert np.min(np.abs(got - w)) < 1e-6 * max(1.0, abs(w))
        assert np.max(np.abs(poles)) < 1.0


def test_argument_errors_name_the_argument() -> None:
    env = _env()
    with pytest.raises(ValueError, match=r"kd=-0.0001 must be a finite damping gain"):
        DampingGains(-1e-4)
    with pytest.raises(ValueError, match=r"kd=nan"):
        DampingGains(float("nan"))
    with pytest.raises(ValueError, match=r"kd='1e-4' must be a real number"):
        DampingGains("1e-4")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"kd=True must be a real number"):
        DampingGains(True)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"lead_zero=1.0 must lie in \(-1, 1\)"):
        DampingGains(1e-4, lead_zero=1.0)
    with pytest.raises(ValueError, match=r"lead_pole=-2 must lie in \(-1, 1\)"):
        DampingGains(1e-4, lead_pole=-2)
    with pytest.raises(ValueError, match=r"damping=0.0001 must be a baselines.DampingGains"):
        CableDampingController(env, 1e-4)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"gains=\(0.005, 0.0\) must be a baselines.PIGains"):
        CableDampingController(env, gains=(0.005, 0.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"gain_margin=1.0 must be a number above 1"):
        design_damping(gain_margin=1.0)
    with pytest.raises(ValueError, match="leads"):
        design_damping(leads=())


def test_batch_matches_single_envs_and_reset_restarts() -> None:
    env = _env()
    streams = [_observations(seed) for seed in (1, 2, 3)]
    single = [_torques(CableDampingController(env), s) for s in streams]
    batch = CableDampingController(env)
    out = []
    for k in range(len(streams[0])):
        obs = np.stack([s[k] for s in streams])
        action, _ = batch.predict(obs, episode_start=np.full(3, k == 0))
        assert action.shape == (3, 1) and action.dtype == np.float32
        out.append(batch._torque_out.copy())
    np.testing.assert_allclose(np.asarray(out).T, np.asarray(single), rtol=0, atol=1e-15)
    one = CableDampingController(env)
    action, _ = one.predict(streams[0][0])
    assert action.shape == (1,)
    first = _torques(one, streams[0][:50])
    one.reset()
    again = [one.predict(streams[0][k])[0] for k in range(50)]
    np.testing.assert_array_equal(np.asarray(again)[:, 0], (first / one.max_torque).astype(np.float32))


def test_residual_base_is_the_damped_controller() -> None:
    """With a zero residual, ``base="pi_fuzzy_damped"`` drives the rig with the cable damping controller's commands,
    bit for bit, as that controller alone on the plain env (same rig, motion and seed)."""
    env = gym.make("gc_env/ResidualGravityCompensation-v0", base="pi_fuzzy_damped", scenario=sc.step(1.03, start=0.1))
    plain = _env()
    ctrl = CableDampingController(plain.unwrapped, design="nominal")  # the residual base keeps the nominal design
    env.reset(seed=0)
    obs, _ = plain.reset(seed=0)
    ctrl.reset()
    for _ in range(200):
        action, _ = ctrl.predict(obs)
        obs, _, _, _, info = plain.step(action)
        _, _, _, _, rinfo = env.step(np.zeros(1, dtype=np.float32))
        assert rinfo["base_torque"] == float(action[0]) * ctrl.max_torque
        assert rinfo["payload_vel"] == info["payload_vel"] and rinfo["tension"] == info["tension"]  # the same rig state
    # the shipped agents were trained on the nominal design: their base keeps it; the robust one is a base of its own
    assert env.unwrapped.core.controller.damping == default_design().gains
    robust = gym.make("gc_env/ResidualGravityCompensation-v0", base="pi_fuzzy_damped_robust")
    robust.reset(seed=0)
    robust.step(np.zeros(1, dtype=np.float32))
    assert robust.unwrapped.core.controller.damping == robust_default_damping()


def test_damping_script_refuses_an_agent_that_is_not_shipped(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("torch")
    from experiments import damping

    with pytest.raises(SystemExit) as exc:
        damping.main(["--quick", "--agents", "no_such_agent"])
    assert exc.value.code == 2 and "no shipped agent ['no_such_agent']" in capsys.readouterr().err


def test_the_rest_gate_gives_a_resting_unforced_payload_the_papers_command() -> None:
    """At rest with no force the damping term is zero (the paper's command exactly); once a force moves the payload
    it acts; and with the gate off, the gauge noise's differentiated rate dithers the command at rest."""
    from gc_env.protocol import evaluation as ev
    from gc_env.sim import scenarios as sc

    def commands(cls: type, scenario: sc.Scenario, **kw: object) -> np.ndarray:
        env = gym.make("gc_env/GravityCompensation-v0", scenario=scenario, max_episode_steps=300)
        return ev.rollout(env, cls(env, **kw), seed=3).action[:, 0]

    rest = sc.rest()
    np.testing.assert_array_equal(commands(CableDampingController, rest), commands(PaperController, rest))
    assert not np.array_equal(commands(CableDampingController, rest, rest_gate=False), commands(PaperController, rest))
    push = sc.step(1.03, start=0.1)
    gated, paper = commands(CableDampingController, push), commands(PaperController, push)
    assert np.array_equal(gated[:20], paper[:20]) and np.abs(gated[40:] - paper[40:]).max() > 1e-3  # damps once moving
    with pytest.raises(ValueError, match="rest_gate"):
        CableDampingController(_env(), rest_gate=1)  # type: ignore[arg-type]


def test_both_critical_gains_are_one_search() -> None:
    """``critical_damping_gain`` and ``design.critical_gain`` share ``first_unstable_gain`` (they were twins): on a
    radius known in closed form, r = k / (1 + z), it finds the smallest threshold over the positions, 1 + min z,
    to its relative 1e-4, and returns k_max when nothing is unstable below it."""
    from baselines import damping_design, design

    found = design.first_unstable_gain(lambda k, z: k / (1.0 + z), (0.5, 0.2, 0.9), 1e-6, 10.0)
    assert found == pytest.approx(1.2, rel=1e-4) and found <= 1.2
    assert design.first_unstable_gain(lambda k, z: 0.5, (0.0,), 1e-6, 10.0) == 10.0
    assert damping_design.first_unstable_gain is design.first_unstable_gain


@pytest.mark.parametrize("design", ["robust", "nominal"])
def test_the_margins_loop_is_the_implemented_controller(design: str) -> None:
    """baselines.margins' controller polynomials (tension -> torque, the one-sample delay in, times z - 1 for the
    cancelled integrator) are the implemented controller's linear part: its impulse response, the command applied a
    sample later, times (z - 1), negated (negative feedback)."""
    from baselines.margins import controller_polynomials

    env = _env()
    ctrl = CableDampingController(env, fuzzy_enabled=False, offset_adaptation=False, rest_gate=False, design=design)
    h = _impulse_response(ctrl, 60)
    p = PlantParams()
    cn, cd = controller_polynomials(p, ctrl.gains, ctrl.damping)
    model = signal.lfilter(cn, cd, np.r_[1.0, np.zeros(len(h))])
    implemented = -np.diff(np.r_[0.0, h])  # (z - 1) z^-1 of the response (the loop's delay is the env's), negated
    np.testing.assert_allclose(model[: len(h)], implemented[: len(h)], rtol=0, atol=1e-9 * np.max(np.abs(model)))


def _step_rows(controller: str, errors: list[float], peaks: list[float], terminated: int = -1) -> list[dict]:
    """Raw rows of step cases, one per rig (case ``terminated`` ended early, its peaks unmeasured)."""
    nan = math.nan
    rows = []
    for k, (e, v) in enumerate(zip(errors, peaks, strict=True)):
        ended = k == terminated
        rows.append({"case": "step", "group": "step", "plant": f"rig #{k}", "controller": controller, "kind": "classical",
                     "rms_acc_error": e, "peak_vel_error": nan if ended else v, "peak_pos_error": nan if ended else v,
                     "static_friction": nan, "jolt": 0, "jolt_speed": 0.0, "max_speed": nan, "drift": nan,
                     "terminated": int(ended), "note": "terminated: end_stop" if ended else "",
                     "breakaway_force": 0.7})  # fmt: skip
    return rows


def test_the_damping_table_counts_a_failed_case_as_the_worst_outcome_with_rig_level_intervals() -> None:
    """experiments.damping scores as experiments.compare does: the case that ended early is in the peak columns
    (as the worst of its own and passive's), never left out, and every interval says how many rigs it rests on."""
    from experiments import damping
    from gc_env.protocol import suites

    rigs = 6
    passive = _step_rows("passive", [1.0] * rigs, [0.5] * rigs)
    good = _step_rows("good", [0.3] * rigs, [0.1] * rigs)
    failed = _step_rows("failed", [0.3] * rigs, [0.1] * rigs, terminated=2)
    rows = suites.score_rows(passive + good + failed)
    table = {line.split(" | ")[0].lstrip("| "): line.split(" | ") for line in damping.table(rows).splitlines()[2:]}
    assert all(f"(n={rigs} on {rigs} rigs)" in table[name][7] for name in ("good", "failed"))  # not dropped
    peak = lambda name: float(table[name][7].split()[0])  # noqa: E731  (mm/s)
    assert peak("good") == pytest.approx(100.0) and peak("failed") == pytest.approx((5 * 100.0 + 500.0) / 6, abs=0.1)
    step = lambda name: float(table[name][1].split()[0].rstrip("%"))  # noqa: E731  (the failed step: no reduction)
    assert step("good") == pytest.approx(70.0) and step("failed") == pytest.approx(5 * 70.0 / 6, abs=0.1)
