"""The paper's controllers (package ``baselines``): against the paper's equations, not numbers printed once."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy import signal

import gc_env  # noqa: F401
from baselines import (
    RULES,
    FuzzyFrictionCompensator,
    OffsetAdapter,
    OracleController,
    PaperController,
    PassiveController,
    PIController,
    PIGains,
    butterworth_coefficients,
    default_gains,
)
from baselines import design as dsg
from baselines.fuzzy import NB, NS, PB, PS, ZE, trapezoid
from baselines.golden import GOLDEN_PATH, golden_trajectory
from gc_env import PlantParams
from gc_env.protocol import evaluation as ev
from gc_env.sim import linear as lin
from gc_env.sim import scenarios as sc

P = PlantParams()
TREF = P.payload_mass * P.gravity
ENV_ID = "gc_env/GravityCompensation-v0"


@pytest.fixture(scope="module")
def env() -> gym.Env:
    return gym.make("gc_env/GravityCompensation-v0", scenario=sc.step(1.03), max_episode_steps=1500)


def synthetic_obs(tension: np.ndarray, velocity: np.ndarray | float = 0.0) -> np.ndarray:
    """Observations (n, 5) with a given measured tension and velocity, reference m1 g."""
    tension = np.asarray(tension, dtype=float)
    obs = np.zeros((tension.size, 5))
    obs[:, 0] = tension
    obs[:, 1] = TREF
    obs[:, 3] = velocity
    return obs


def drive(ctrl, tensions: np.ndarray, velocity: float = 0.0) -> np.ndarray:
    """Feed one env's tension sequence; return the commanded torques (N m)."""
    out = []
    for k, t in enumerate(tensions):
        action, _ = ctrl.predict(synthetic_obs([t], velocity)[0], episode_start=np.array([k == 0]))
        out.append(float(action[0]) * P.max_torque)
    return np.asarray(out)


# --- PI: the difference equation against C(z) ---


@pytest.mark.parametrize("filtered", [False, True])
def test_pi_impulse_response_matches_transfer_function(filtered: bool) -> None:
    """Controller + the env's one-sample shift = the impulse response of C(z) = K2 (z - a)/(z (z - 1)) (times the
    Butterworth filter when it is on): the applied torque obeys u(n) = K2 (e(n-1) - a e(n-2)) + u(n-1)."""
    gains = PIGains(2e-3, 0.4)
    ctrl = PIController(P, gains, filtered=filtered)
    n = 60
    err = np.zeros(n)
    err[1] = 0.05  # a tension-error impulse (N) at sample 1; sample 0 starts the episode at rest
    commanded = drive(ctrl, TREF - err)
    applied = np.concatenate([[P.imbalance_torque], commanded[:-1]])  # the env applies each command one step later
    c = lin.pi_controller_z(gains.k2, gains.a, P.sample_period)
    num, den = c.num, c.den
    if filtered:
        b, a = butterworth_coefficients(P.sample_rate)
        num, den = np.polymul(num, b), np.polymul(den, a)
    num = np.concatenate([np.zeros(len(den) - len(num)), num])
    expected = signal.lfilter(num, den, err)
    np.testing.assert_allclose(applied - P.imbalance_torque, expected, rtol=1e-5, atol=1e-10)
    # and the paper's time series literally, unfiltered
    if not filtered:
        u = np.zeros(n)
        for k in range(2, n):
            u[k] = gains.k2 * (err[k - 1] - gains.a * err[k - 2]) + u[k - 1]
        u[1] = gains.k2 * err[0]
        np.testing.assert_allclose(applied - P.imbalance_torque, u, rtol=1e-5, atol=1e-10)


def test_bilinear_gains_round_trip() -> None:
    g = PIGains(3e-3, 0.6)
    k, b = g.continuous(P.sample_period)
    k2, a = lin.pi_from_continuous(k, b, P.sample_period)
    assert k2 == pytest.approx(g.k2) and a == pytest.approx(g.a)
    v, va = g.paper_units(P)
    assert v == pytest.approx(g.k2 / (0.077 * 1.06), rel=1e-3) and va == pytest.approx(v * g.a)


def test_butterworth_is_the_papers_filter() -> None:
    """2nd order, unity DC gain, -3 dB at fs/20, 1/sqrt(2) at the cut-off, steady state from settle()."""
    b, a = butterworth_coefficients(P.sample_rate)
    assert len(a) == 3
    _, h = signal.freqz(b, a, worN=[0.0, P.sample_rate / 20], fs=P.sample_rate)
    assert abs(h[0]) == pytest.approx(1.0)
    assert abs(h[1]) == pytest.approx(1 / math.sqrt(2), rel=1e-6)
    from baselines import BatchBiquad

    f = BatchBiquad(b, a, 2)
    f.settle(np.array([2.5, -1.0]))
    np.testing.assert_allclose(f.step(np.array([2.5, -1.0])), [2.5, -1.0])


def test_anti_windup_and_saturation() -> None:
    """A huge error saturates the command at +1, and the integral stops there: the command leaves saturation as
    soon as the error reverses instead of unwinding for as long as it was saturated."""
    ctrl = PIController(P, PIGains(5e-3, 0.0), filtered=False)
    cmds = drive(ctrl, np.concatenate([[TREF], np.full(200, TREF - 5.0), np.full(5, TREF + 0.5)]))
    assert np.all(np.abs(cmds) <= P.max_torque + 1e-12)
    assert cmds[150] == pytest.approx(P.max_torque)
    assert cmds[-1] < P.max_torque - 0.5 * 5e-3 * 0.5  # moved off the limit within a few samples
    no_aw = PIController(P, PIGains(5e-3, 0.0), filtered=False, anti_windup=False)
    cmds2 = drive(no_aw, np.concatenate([[TREF], np.full(200, TREF - 5.0), np.full(5, TREF + 0.5)]))
    assert cmds2[-1] == pytest.approx(P.max_torque)  # still wound up


def test_compiled_clamp_keeps_numpys_min_and_max() -> None:
    """The compiled clamps' min/max (anti-windup, saturation, clipping) are np.minimum/np.maximum: NaN propagates
    from either side and of two zeros of opposite sign the second is returned (so the compiled code computes what
    the numpy equations did)."""
    from gc_env._jit import nan_max, nan_min

    vals = [0.0, -0.0, 1.0, -2.5, math.nan, math.inf, -math.inf]
    for x in vals:
        for y in vals:
            for mine, ref in ((nan_max, np.maximum), (nan_min, np.minimum)):
                got, want = mine(x, y), float(ref(x, y))
                same = got == want and math.copysign(1, got) == math.copysign(1, want)
                assert same or (math.isnan(got) and math.isnan(want)), (mine, x, y)


def test_batches_episode_start_and_nan() -> None:
    """Per-env state: a batch equals separate runs; episode_start resets only its env; NaN never gets out."""
    ctrl = PaperController(P)
    rng = np.random.default_rng(0)
    t = TREF + 0.05 * rng.standard_normal((40, 3))
    v = rng.choice([-0.002, 0.0, 0.002], size=(40, 3))
    batch = []
    for k in range(40):
        o = synthetic_obs(t[k], v[k])
        batch.append(ctrl.predict(o, episode_start=np.full(3, k == 0))[0])
    batch = np.asarray(batch)[:, :, 0]
    for i in range(3):
        single = PaperController(P)
        seq = [single.predict(synthetic_obs([t[k, i]], v[k, i])[0], episode_start=np.array([k == 0]))[0][0] for k in range(40)]
        np.testing.assert_allclose(batch[:, i], seq, rtol=0, atol=1e-7)
    # restart env 1 only
    ctrl.predict(synthetic_obs(t[0], v[0]), episode_start=np.array([False, True, False]))
    after = ctrl.internal_state()
    assert after[1, 2] == pytest.approx(PIGains(ctrl.k2, ctrl.a).k2 * (1 - ctrl.a) * (TREF - t[0, 1]), abs=1e-12)
    bad = synthetic_obs([np.nan, TREF, np.inf])
    bad[0, 3] = np.nan
    action, _ = ctrl.predict(bad)
    assert action.shape == (3, 1) and np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1)


# --- fuzzy ---


def test_rule_table_is_figure_14() -> None:
    expected = np.array([[NS] * 5, [NB, NS, ZE, PS, PB], [PS] * 5])
    np.testing.assert_array_equal(RULES, expected)


def direct_mamdani(fz: FuzzyFrictionCompensator, v: float, tau: float) -> float:
    """A scalar, loop-by-loop Mamdani evaluation of the rule base (the definition, written out)."""
    s = fz.sets
    w = s.velocity_width
    mv = [trapezoid(v, -np.inf, -np.inf, -w, 0.0), trapezoid(v, -w, 0.0, 0.0, w), trapezoid(v, 0.0, w, np.inf, np.inf)]
    mt = [trapezoid(tau, *bp) for bp in s.torque_breakpoints()]
    x = fz.universe
    agg = np.zeros_like(x)
    for i in range(3):
        for j in range(5):
            strength = min(float(mv[i]), float(mt[j]))
            c = s.output_centres()[RULES[i, j]]
            mf = np.maximum(0.0, 1.0 - np.abs(x - c) / s.output_width)
            agg = np.maximum(agg, np.minimum(strength, mf))
    return float(np.sum(agg * x) / np.sum(agg)) if agg.sum() > 0 else 0.0


def test_fuzzy_surface_matches_direct_evaluation() -> None:
    fz = FuzzyFrictionCompensator(P)
    s = fz.sets
    v = np.linspace(-2.5 * s.velocity_width, 2.5 * s.velocity_width, 11)
    tau = np.linspace(-1.5 * s.torque_big, 1.5 * s.torque_big, 13)
    surf = fz.surface(v, tau)
    direct = np.array([[direct_mamdani(fz, vi, ti) for ti in tau] for vi in v])
    np.testing.assert_allclose(surf, direct, atol=1e-12 * P.static_friction)
    # the rule base's meaning: odd symmetry, breakaway and Coulomb levels, a dead band at rest
    np.testing.assert_allclose(fz.surface(-v, -tau), -surf, atol=1e-12)
    assert fz.compensate(0.0, 2 * s.torque_big) == pytest.approx(P.static_friction)
    assert fz.compensate(3 * s.velocity_width, -2 * s.torque_big) == pytest.approx(P.coulomb_friction)
    assert fz.compensate(0.0, 0.5 * s.torque_small[0]) == 0.0
    # a stopped encoder is fully "near zero"; one count per sample is mostly moving
    q = P.encoder_resolution * P.pulley_radius * P.sample_rate
    np.testing.assert_allclose(s.velocity_membership(np.array([0.0, q]))[:, 1], [1.0, 1 / 3])


def test_fuzzy_matches_scikit_fuzzy() -> None:
    skfuzzy = pytest.importorskip("skfuzzy")
    from skfuzzy import control as ctrl

    fz = FuzzyFrictionCompensator(P)
    s = fz.sets
    w = s.velocity_width
    big = 4 * s.torque_big
    vu = np.linspace(-3 * w, 3 * w, 6001)
    tu = np.linspace(-big, big, 8001)
    vel = ctrl.Antecedent(vu, "velocity")
    tor = ctrl.Antecedent(tu, "torque")
    out = ctrl.Consequent(fz.universe, "output")
    vel["negative"] = skfuzzy.trapmf(vu, [vu[0], vu[0], -w, 0.0])
    vel["zero"] = skfuzzy.trimf(vu, [-w, 0.0, w])
    vel["positive"] = skfuzzy.trapmf(vu, [0.0, w, vu[-1], vu[-1]])
    for name, (a, b, c, d) in zip(("NB", "NS", "ZE", "PS", "PB"), s.torque_breakpoints(), strict=True):
        a, d = max(a, tu[0]), min(d, tu[-1])
        b, c = max(b, tu[0]), min(c, tu[-1])
        tor[name] = skfuzzy.trapmf(tu, [a, b, c, d])
    for name, c in zip(("NB", "NS", "ZE", "PS", "PB"), s.output_centres(), strict=True):
        out[name] = skfuzzy.trimf(fz.universe, [c - s.output_width, c, c + s.output_width])
    names_v, names_t = ("negative", "zero", "positive"), ("NB", "NS", "ZE", "PS", "PB")
    rules = [
        ctrl.Rule(vel[names_v[i]] & tor[names_t[j]], out[names_t[RULES[i, j]]]) for i in range(3) for j in range(5)
    ]
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))
    rng = np.random.default_rng(1)
    for v, t in zip(rng.uniform(-2 * w, 2 * w, 12), rng.uniform(-1.5 * s.torque_big, 1.5 * s.torque_big, 12), strict=True):
        sim.input["velocity"] = v
        sim.input["torque"] = t
        sim.compute()
        assert fz.compensate(v, t) == pytest.approx(sim.output["output"], abs=2e-3 * P.static_friction)


# --- offset adaptation ---


def test_offset_transfer_triggers_after_quiet_window() -> None:
    ad = OffsetAdapter(initial=-6e-3, window=100, variance_threshold=1e-8, n=2)
    u = np.array([1e-3, 2e-3])
    for _ in range(99):
        assert not ad.update(u, np.array([True, True])).any()
    shift = ad.update(u, np.array([True, True]))
    np.testing.assert_allclose(shift, u)
    np.testing.assert_allclose(ad.buffer, -6e-3 + u)
    # a non-zero fuzzy output restarts the window
    for k in range(150):
        quiet = np.array([True, k % 120 != 60])
        ad.update(np.zeros(2), quiet)
    assert list(ad.transfers) == [2, 1]


def test_offset_transfer_suppressed_by_variance() -> None:
    """A slowly ramping PI command (a slow acceleration) has a variance above the threshold: no transfer."""
    thr = 1e-8
    ad = OffsetAdapter(initial=0.0, window=100, variance_threshold=thr, n=1)
    ramp = np.linspace(0.0, 2 * math.sqrt(12 * thr), 100)  # variance = (range)^2 / 12 = 4 thr
    for x in ramp:
        shift = ad.update(np.array([x]), np.array([True]))
    assert shift[0] == 0.0 and ad.buffer[0] == 0.0 and ad.suppressed[0] == 1
    steady = np.full(100, 0.3 * math.sqrt(thr))
    for x in steady:
        shift = ad.update(np.array([x]), np.array([True]))
    assert shift[0] == pytest.approx(steady[0]) and ad.transfers[0] == 1


def test_paper_controller_moves_dc_into_the_buffer_and_toggles_fuzzy() -> None:
    """At rest with a DC PI output, 100 quiet cycles move it into the buffer; the total command is unchanged.
    With the fuzzy switched off (the keystroke) the compensation is zero even for a large applied torque."""
    ctrl = PaperController(P)
    drive(ctrl, [TREF])  # cycle 1 of the window, PI output 0
    ctrl._u[:] = 4e-4  # a DC PI output (as after a mistrimmed counterweight)
    total0 = ctrl.internal_state()[0, 3] + 4e-4
    cmds = [ctrl.predict(synthetic_obs([TREF])[0])[0][0] * P.max_torque for _ in range(99)]
    st = ctrl.internal_state()[0]
    assert ctrl.adapter.transfers[0] == 1
    mean = 0.99 * 4e-4  # the window's mean PI command
    assert st[3] == pytest.approx(P.imbalance_torque + mean, abs=1e-9) and st[2] == pytest.approx(4e-4 - mean, abs=1e-9)
    assert cmds[-1] == pytest.approx(total0, abs=1e-6)
    assert ctrl.toggle_fuzzy() is False
    big = synthetic_obs([TREF - 5.0])[0]  # a large tension error, encoder at rest
    ctrl.predict(big)
    assert ctrl.internal_state()[0, 4] == 0.0
    ctrl.toggle_fuzzy()
    ctrl.predict(big)
    assert ctrl.internal_state()[0, 4] == pytest.approx(P.static_friction)


# --- design ---


def test_design_is_stable_with_its_margin_and_the_filter_widens_the_range() -> None:
    design = dsg.design_pi(P)
    g = design.gains
    assert g == default_gains(P)
    for z in design.positions:
        assert dsg._spectral_radius(P, g.k2, g.a, z, True) < 1.0
    kc = design.critical_gain
    assert kc == pytest.approx(design.gain_margin * g.k2)
    assert max(dsg._spectral_radius(P, 1.01 * kc, g.a, z, True) for z in design.positions) >= 1.0
    assert max(dsg._spectral_radius(P, 0.99 * kc, g.a, z, True) for z in design.positions) < 1.0
    assert dsg.critical_gain(P, g.a, filtered=False) < 0.5 * kc
    assert design.step_error_rms < 0.5 * design.passive_step_error_rms


def test_plant_model_is_the_rigid_model_at_low_frequency() -> None:
    """(z - 1) G1(z) of the elastic ZOH model matches the paper's G(s) = 21 s/(s + 0.055) well below the modes."""
    g1, d1 = dsg.plant_models(P, 0.0)
    g_rigid, d_rigid = lin.rigid_transfer_functions(P)
    for f in (0.05, 0.5, 2.0):
        z = np.exp(2j * np.pi * f * P.sample_period)
        assert abs((z - 1) * g1(z)) == pytest.approx(abs(g_rigid(2j * np.pi * f)), rel=0.03)
        assert abs(d1(z)) == pytest.approx(abs(d_rigid(2j * np.pi * f)), rel=0.03)


# --- closed loop on the env ---


def test_closed_loop_against_passive(env: gym.Env) -> None:
    """The issue's headline numbers, on the default plant: >= 65% lower RMS acceleration error after the 1.03 N
    step; the 0.286 N step moves the controlled payload but not the passive one."""
    rms, moved = {}, {}
    for name, c in (("passive", PassiveController(env)), ("paper", PaperController(env)), ("oracle", OracleController(env))):
        tr = ev.rollout(env, c, seed=0, options={"scenario": sc.step(1.03)}, max_steps=260)
        rms[name] = ev.rms_acceleration_error(tr, 0.1, 1.0)
        tr = ev.rollout(env, c, seed=0, options={"scenario": sc.step(0.286)}, max_steps=260)
        moved[name] = np.max(np.abs(tr["payload_pos"] - tr["payload_pos"][0]))
    assert rms["paper"] < 0.35 * rms["passive"]
    assert rms["oracle"] < rms["paper"]
    assert moved["passive"] < 1e-3 and moved["paper"] > 0.1


def test_the_cable_damping_oracle_damps_the_modes_and_is_the_plain_oracle_on_a_rigid_cable() -> None:
    """The damper acts on the payload cable's stretch rate: it shortens the ringing after the 1.03 N step on the
    elastic cable (a wrong sign would pump it up), and a rigid cable has no stretch, so there it changes nothing."""

    def run(cable_damping: float, **params: object) -> ev.Trajectory:
        e = gym.make("gc_env/GravityCompensation-v0", params=PlantParams(**params), scenario=sc.step(1.03))
        return ev.rollout(e, OracleController(e, cable_damping=cable_damping), seed=0, max_steps=260)

    plain, damped = run(0.0), run(20.0)
    assert ev.rms_acceleration_error(damped, 0.1, 1.0) < 0.7 * ev.rms_acceleration_error(plain, 0.1, 1.0)
    # the ringing left after 0.3 s, where the feedforward has long done its work
    assert ev.rms_acceleration_error(damped, 0.4, 0.7) < 0.3 * ev.rms_acceleration_error(plain, 0.4, 0.7)
    rigid_plain, rigid_damped = run(0.0, cable_model="rigid"), run(20.0, cable_model="rigid")
    np.testing.assert_allclose(rigid_damped.acc_error, rigid_plain.acc_error, rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match=r"cable_damping=-1.0 must be a number in \[0, 1e4\) N s/m"):
        OracleController(gym.make("gc_env/GravityCompensation-v0"), cable_damping=-1.0)


def test_vector_env_and_sb3_evaluate_policy() -> None:
    venv = gym.make_vec("gc_env/GravityCompensation-v0", num_envs=2, scenario=sc.step(1.03))
    single = gym.make("gc_env/GravityCompensation-v0", scenario=sc.step(1.03))
    for cls in (PaperController, OracleController):
        c = cls(venv)
        obs, _ = venv.reset(seed=3)
        c1 = cls(single)
        o1, _ = single.reset(seed=4)  # rig 1 of the vector env
        start = np.ones(2, dtype=bool)
        for _ in range(50):
            a, _ = c.predict(obs, episode_start=start)
            a1, _ = c1.predict(o1, episode_start=start[:1])
            start[:] = False
            np.testing.assert_allclose(a[1], a1, atol=1e-7)
            obs, *_ = venv.step(a)
            o1, *_ = single.step(a1)
    venv.close()
    from stable_baselines3.common.evaluation import evaluate_policy

    mean, _ = evaluate_policy(PaperController(single), single, n_eval_episodes=1, deterministic=True)
    assert np.isfinite(mean)


# --- golden trajectory ---


def test_golden_trajectory() -> None:
    """``python -m baselines.golden`` wrote it; tolerance 2e-6 on the commands (float32 actions; 2e-7 N m) and
    1e-9 m on positions: a change beyond that is a change of the controller or the plant."""
    ref = np.load(GOLDEN_PATH)
    now = golden_trajectory()
    assert len(now["action"]) == len(ref["action"])
    np.testing.assert_allclose(now["action"], ref["action"], rtol=0, atol=2e-6)
    np.testing.assert_allclose(now["internal_state"], ref["internal_state"], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(now["payload_pos"], ref["payload_pos"], rtol=0, atol=1e-9)
    assert int(ref["offset_transfers"][0]) >= 1  # the golden run exercises the offset adaptation


# --- the reproduce script (smoke run) ---


def test_reproduce_paper_quick(tmp_path) -> None:
    from experiments import reproduce_paper

    metrics = reproduce_paper.run(reproduce_paper.Args(out=tmp_path, quick=True))
    files = ("summary.md", "metrics.json", "gain_sweep.png", "fig15_fuzzy_surface.png", "fig17_acc_1.03N.png")
    for name in files:
        assert (tmp_path / name).stat().st_size > 0
    assert all(ok for _, ok, _ in metrics["checks"]), metrics["checks"]
    # the gain story: the filtered loop is stable at the design gain, the unfiltered one is not
    sim = metrics["gain_sweep"]["simulated"]
    at_design = {key: next(r for r in rows if r["factor"] == 1.0) for key, rows in sim.items()}
    assert at_design["filtered"]["stable"] == "stable" and at_design["unfiltered"]["stable"] == "unstable"


def test_controllers_accept_a_stable_baselines3_vec_env() -> None:
    """Built on an SB3 ``VecEnv`` (the nominal params through ``get_attr``), a controller runs its batch of envs as it
    runs one env: rig 0 of the batch gets the actions a controller built on a single env gives."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from baselines import PaperController
    from baselines.base import nominal_params

    p = PlantParams(payload_mass=0.3)
    venv = DummyVecEnv([lambda: gym.make(ENV_ID, params=p, scenario="step_0.286") for _ in range(2)])
    assert nominal_params(venv) == p
    batch = PaperController(venv)
    single_env = gym.make(ENV_ID, params=p, scenario="step_0.286")
    single = PaperController(single_env)
    venv.seed(7)
    obs = venv.reset()
    single_obs, _ = single_env.reset(seed=7)
    np.testing.assert_array_equal(obs[0], single_obs)
    for k in range(50):
        actions, _ = batch.predict(obs, episode_start=np.full(2, k == 0))
        action, _ = single.predict(single_obs, episode_start=np.array([k == 0]))
        np.testing.assert_array_equal(actions[0], action)
        obs, _, _, _ = venv.step(actions)
        single_obs, *_ = single_env.step(action)
    venv.close()


def test_a_vec_env_of_different_plants_or_of_no_gc_env_is_refused_with_what_to_pass() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from baselines import PIController

    mixed = DummyVecEnv([lambda m=m: gym.make(ENV_ID, params=PlantParams(payload_mass=m)) for m in (0.3, 0.31)])
    with pytest.raises(ValueError, match=r"the 2 envs of .* have different nominal params: .*build a controller per env"):
        PIController(mixed)
    other = DummyVecEnv([lambda: gym.make("CartPole-v1")])
    with pytest.raises(ValueError, match=r"has no gc_env.PlantParams .*: pass a gc_env env .*a Stable-Baselines3 VecEnv of them"):
        PIController(other)
