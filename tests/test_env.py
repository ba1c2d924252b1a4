"""The Gymnasium API of gc_env/GravityCompensation-v0."""

from __future__ import annotations

import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import baselines  # noqa: F401  (registers the residual env)
import gc_env
from gc_env import PlantParams
from gc_env.sim import scenarios as sc
from gc_env.sim.dynamics import INFO_KEYS, S_TIME

ENV_ID = "gc_env/GravityCompensation-v0"


def rollout_obs(env: gym.Env, seed: int, steps: int, action_seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out, rewards = [obs], []
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(rng.uniform(-0.1, 0.1, size=1).astype(np.float32))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.asarray(out), np.asarray(rewards)


def test_gymnasium_check_env_passes_without_warnings() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(ENV_ID).unwrapped)
        check_env(gym.make(ENV_ID, randomize=True).unwrapped)


def test_sb3_check_env_passes_without_warnings() -> None:
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(gc_env.GravityCompensationEnv(), warn=True)


def test_registration_and_spaces() -> None:
    env = gym.make(ENV_ID)
    assert env.spec.max_episode_steps == gc_env.EPISODE_STEPS == 1150
    assert env.action_space == gym.spaces.Box(-1, 1, (1,), np.float32)
    space = env.observation_space
    assert space.dtype == np.float32 and np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    assert space.shape == (len(gc_env.OBS_NAMES),)
    assert isinstance(env.unwrapped.params, PlantParams)


def test_same_seed_same_rollout_exactly() -> None:
    a = rollout_obs(gym.make(ENV_ID, randomize=True), seed=11, steps=600)
    b = rollout_obs(gym.make(ENV_ID, randomize=True), seed=11, steps=600)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_different_seeds_differ() -> None:
    a, _ = rollout_obs(gym.make(ENV_ID), seed=1, steps=300)
    b, _ = rollout_obs(gym.make(ENV_ID), seed=2, steps=300)
    n = min(len(a), len(b))
    assert not np.array_equal(a[:n], b[:n])


def test_info_keys_are_si_floats_every_step() -> None:
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=0)
    for key in ("tension", "tension_reference", "payload_acc", "payload_vel", "payload_pos", "ideal_acc",
                "ideal_vel", "ideal_pos", "external_force", "motor_torque"):  # fmt: skip
        assert key in info
    for _ in range(5):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
        assert set(INFO_KEYS) <= set(info)
        assert all(isinstance(info[k], float) for k in INFO_KEYS)


def test_action_validation() -> None:
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    for bad in (np.array([np.nan]), np.array([np.inf]), np.zeros(2), np.zeros((1, 2))):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)


def test_out_of_range_actions_are_clipped() -> None:
    a = gym.make(ENV_ID, scenario="rest").unwrapped
    b = gym.make(ENV_ID, scenario="rest").unwrapped
    a.reset(seed=0)
    b.reset(seed=0)
    for _ in range(3):
        oa, _ra, *_ , ia = a.step(np.array([7.0]))
        ob, _rb, *_ , ib = b.step(np.array([1.0]))
    np.testing.assert_array_equal(oa, ob)
    assert ia["motor_torque"] == ib["motor_torque"] == pytest.approx(a.params.max_torque, rel=1e-3)  # servo lag


def test_step_before_reset_is_refused() -> None:
    env = gym.make(ENV_ID)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(1, np.float32))
    with pytest.raises(RuntimeError):
        gc_env.GravityCompensationEnv().step(np.zeros(1))


def test_one_sample_delay_between_command_and_torque() -> None:
    env = gym.make(ENV_ID, scenario="rest", params=PlantParams(motor_time_constant=0.0)).unwrapped
    obs, info = env.reset(seed=0)
    hold = obs[4]
    _, _, _, _, info = env.step(np.array([0.5]))
    assert info["motor_torque"] == pytest.approx(hold * env.params.max_torque)  # the previous command
    obs, _, _, _, info = env.step(np.array([0.5]))
    assert info["motor_torque"] == pytest.approx(0.5 * env.params.max_torque)
    assert obs[4] == pytest.approx(0.5)


def test_end_stop_terminates_with_reason() -> None:
    env = gym.make(ENV_ID, scenario="rest")
    env.reset(seed=0)
    for _ in range(2000):
        _, _, term, _trunc, info = env.step(np.array([0.5], np.float32))
        if term:
            break
    assert term and info["termination_reason"] == "end_stop"
    assert abs(info["payload_pos"]) > env.unwrapped.params.half_stroke


def test_cable_slack_terminates_with_reason() -> None:
    # push the payload up much harder than its weight: the payload cable goes slack
    env = gym.make(ENV_ID, scenario=sc.step(8.0, start=0.0, initial_position=0.0))
    env.reset(seed=0)
    for _ in range(200):
        _, _, term, _, info = env.step(np.array([-0.05], np.float32))
        if term:
            break
    assert term and info["termination_reason"] == "cable_slack"


def test_truncation_after_five_seconds() -> None:
    env = gym.make(ENV_ID, scenario="rest")
    obs, _ = env.reset(seed=0)
    n = 0
    trunc = False
    while not trunc:
        obs, _, term, trunc, _ = env.step(obs[4:5])
        n += 1
        assert not term
    assert n == 1150


@pytest.mark.parametrize(("gravity", "value"), [(0.0, 0.0), ("lunar", 1.62), ("mars", 3.71), (1.0, 1.0)])
def test_target_gravity_sets_the_tension_reference(gravity: float | str, value: float) -> None:
    env = gym.make(ENV_ID, scenario="rest", target_gravity=gravity)
    obs, info = env.reset(seed=0)
    p = env.unwrapped.params
    assert info["tension_reference"] == pytest.approx(p.payload_mass * (p.gravity - value))
    assert obs[1] == pytest.approx(p.payload_mass * (p.gravity - value), rel=1e-6)


def test_target_gravity_presets_and_errors() -> None:
    assert gc_env.resolve_gravity("lunar") == 1.62
    assert gc_env.resolve_gravity("Mars") == 3.71
    with pytest.raises(ValueError, match="known"):
        gc_env.resolve_gravity("jupiter")
    with pytest.raises(ValueError, match="target_gravity"):
        gym.make(ENV_ID, target_gravity=-1.0)


def test_truss_share_varies_the_reference() -> None:
    env = gym.make(ENV_ID, scenario=sc.rest() + sc.truss_share(0.3, 0.2, period=1.0, phase=0.0))
    env.reset(seed=0)
    refs = [env.step(np.zeros(1, np.float32))[4]["tension_reference"] for _ in range(230)]
    p = env.unwrapped.params
    w = p.payload_mass * p.gravity
    assert min(refs) == pytest.approx(w * (1 - 0.5), rel=1e-3)
    assert max(refs) == pytest.approx(w * (1 - 0.1), rel=1e-3)


def test_scenario_per_episode_via_reset_options() -> None:
    env = gym.make(ENV_ID)
    env.reset(seed=0, options={"scenario": sc.step(0.5, start=0.0)})
    _, _, _, _, info = env.step(np.zeros(1, np.float32))
    assert info["external_force"] == 0.5
    env.reset(seed=0, options={"scenario": "rest"})
    assert env.step(np.zeros(1, np.float32))[4]["external_force"] == 0.0


def test_a_scenario_mapping_is_the_json_form_of_the_scenario_objects() -> None:
    # what `--env-kwargs '{"scenario": {...}}'` gives: lists for tuples, several kinds combined as with +
    kw = {"weights": [0.3, 0.2, 0.5], "ramp_period": [0.4, 4.0]}
    assert sc.as_scenario({"random": kw}) == sc.RandomMotion(weights=(0.3, 0.2, 0.5), ramp_period=(0.4, 4.0))
    both = sc.as_scenario({"step": {"amplitude": 0.5, "start": 0.0}, "truss_share": {"phase": 0.0}})
    assert both == sc.step(0.5, start=0.0) + sc.truss_share(phase=0.0)
    runs = []
    for scenario in ({"random": kw}, sc.RandomMotion(weights=(0.3, 0.2, 0.5), ramp_period=(0.4, 4.0))):
        env = gym.make(ENV_ID, scenario=scenario)
        env.reset(seed=4)
        runs.append([env.step(np.zeros(1, np.float32))[4]["external_force"] for _ in range(600)])
    assert runs[0] == runs[1] and np.ptp(runs[0]) > 0.1


def test_unknown_scenario_lists_the_known_ones() -> None:
    with pytest.raises(ValueError, match="known scenarios: random"):
        gym.make(ENV_ID, scenario="earthquake")


def test_randomize_draws_plants_around_the_nominal() -> None:
    env = gym.make(ENV_ID, randomize=True)
    draws = []
    for seed in range(5):
        env.reset(seed=seed)
        draws.append(env.unwrapped.episode_params)
    assert env.unwrapped.params == PlantParams()
    frictions = {d.static_friction for d in draws}
    assert len(frictions) == 5
    nominal = PlantParams().static_friction
    assert all(0.5 * nominal <= f <= 1.6 * nominal for f in frictions)


def test_ideal_body_integrates_the_external_force() -> None:
    """Ideal body: a = F/m1 exactly, so after a step held for t the ideal velocity is F t / m1."""
    env = gym.make(ENV_ID, scenario=sc.step(0.4, start=0.0, initial_position=0.0))
    env.reset(seed=0)
    for _ in range(115):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
    m1 = env.unwrapped.params.payload_mass
    t = 115 / 230
    assert info["ideal_acc"] == pytest.approx(0.4 / m1)
    assert info["ideal_vel"] == pytest.approx(0.4 / m1 * t, rel=1e-9)
    assert info["ideal_pos"] == pytest.approx(0.5 * 0.4 / m1 * t * t, rel=1e-9)


def test_random_motion_keeps_the_ideal_body_in_the_workspace() -> None:
    p = PlantParams()
    rng = np.random.default_rng(0)
    for _ in range(8):
        profile = sc.RandomMotion().realize(rng, p)
        dt = 1e-5  # fine enough that segment edges cost < 0.1 mm of drift
        t = np.arange(0, 15, dt)
        f = profile.force(t)
        assert np.max(np.abs(f)) <= 1.5 + 1e-9
        v = np.cumsum(f) * dt / p.payload_mass
        x = np.cumsum(v) * dt
        assert np.max(np.abs(x)) < 0.8 + 0.02
        assert np.any(f == 0.0) and np.any(np.abs(f) > 0.1)  # rests and motion


@pytest.mark.parametrize("mode", ["rgb_array"])
def test_render_rgb_array(mode: str) -> None:
    pytest.importorskip("matplotlib")
    env = gym.make(ENV_ID, render_mode=mode)
    env.reset(seed=0)
    env.step(np.zeros(1, np.float32))
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.std() > 0
    env.close()


def test_vector_env_declares_autoreset_mode() -> None:
    venv = gym.make_vec(ENV_ID, num_envs=4)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, info = venv.reset(seed=0)
    assert obs.shape == (4, 5)
    obs, r, _term, _trunc, info = venv.step(np.zeros((4, 1), np.float32))
    assert r.shape == (4,) and info["tension"].shape == (4,)


def test_reward_is_the_documented_function_of_the_errors() -> None:
    from gc_env.sim.reward import RewardWeights, reward

    env = gym.make(ENV_ID, randomize=True)
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    for _ in range(200):
        action = rng.uniform(-0.2, 0.2, size=1)
        _, r, term, _, info = env.step(action)
        assert not term
        expected = reward(info["payload_acc"] - info["ideal_acc"], info["payload_vel"] - info["ideal_vel"],
                          info["payload_pos"] - info["ideal_pos"], float(action[0]), RewardWeights())  # fmt: skip
        assert r == pytest.approx(float(expected), rel=1e-12, abs=1e-15)
        assert -1.0 < r <= 0.0


def test_terminating_costs_the_rest_of_the_episode() -> None:
    env = gym.make(ENV_ID, scenario="rest")
    env.reset(seed=0)
    n = 0
    while True:
        _, r, term, _, info = env.step(np.array([0.5], np.float32))
        n += 1
        if term:
            break
    assert info["termination_reason"] == "end_stop"
    assert r == pytest.approx(-(1150 - n), abs=1.0)  # plus the last step's own reward in (-1, 0]


def test_random_motion_is_drawn_lazily_and_the_same_whatever_is_asked_first() -> None:
    """The motion is generated as the episode reaches it (a reset costs what the episode uses), from its own
    generator: asking for the force in blocks, in one go, or out of order gives the same numbers."""
    p = PlantParams()
    t = np.arange(0.0, 40.0, 1e-4)
    whole = sc.RandomMotion().realize(np.random.default_rng(3), p).force(t)
    blocks = sc.RandomMotion().realize(np.random.default_rng(3), p)
    assert blocks.force.known < 10.0  # nothing drawn far beyond what was asked for
    np.testing.assert_array_equal(np.concatenate([blocks.force(c) for c in np.array_split(t, 301)]), whole)
    backwards = sc.RandomMotion().realize(np.random.default_rng(3), p)
    np.testing.assert_array_equal(backwards.force(t[::-1])[::-1], whole)
    short = sc.RandomMotion(duration=12.0).realize(np.random.default_rng(3), p).force(t)
    cut = t > 12.0 + 3.0  # the last segment drawn may start before 12 s and run on a little
    np.testing.assert_array_equal(short[~cut & (t < 11.0)], whole[~cut & (t < 11.0)])
    assert np.all(short[cut] == 0.0)


@pytest.mark.parametrize("env_id", [ENV_ID, "gc_env/ResidualGravityCompensation-v0"])
def test_pickle_and_deepcopy_after_rendering_started(env_id: str) -> None:
    """The renderer holds a matplotlib figure and module: a copy drops them and opens its own at its next frame,
    keeping the error history, and steps exactly as the original."""
    import copy
    import pickle

    pytest.importorskip("matplotlib")
    env = gym.make(env_id, render_mode="rgb_array", scenario="step_1.03")
    env.reset(seed=3)
    for _ in range(5):
        env.step(np.full(1, 0.1, np.float32))
    frame = env.render()
    for twin in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        action = np.full(1, -0.2, np.float32)
        a, b = env.step(action), twin.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
        twin_frame = twin.render()
        assert twin_frame.shape == frame.shape and twin_frame.dtype == np.uint8 and twin_frame.std() > 0
        twin.close()
        env.reset(seed=3)
        for _ in range(5):
            env.step(np.full(1, 0.1, np.float32))
    env.close()


@pytest.mark.parametrize("env_id", [ENV_ID, "gc_env/ResidualGravityCompensation-v0"])
@pytest.mark.parametrize("sample_rate", [230.0, 100.0])
def test_video_plays_in_real_time(env_id: str, sample_rate: float) -> None:
    """One frame per control step, and render_fps (what RecordVideo writes the video at) is the control rate: a
    video's duration is the simulated time it shows."""
    pytest.importorskip("matplotlib")
    env = gym.make(env_id, render_mode="rgb_array", params=PlantParams(sample_rate=sample_rate), scenario="rest")
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(9):
        env.step(np.zeros(1, np.float32))
        frames.append(env.render())
    simulated = float(env.unwrapped.plant.state[0, S_TIME])  # the first frame shows t = 0, the last this
    env.close()
    assert env.metadata["render_fps"] == sample_rate == env.unwrapped.metadata["render_fps"]
    assert (len(frames) - 1) / env.metadata["render_fps"] == pytest.approx(simulated, rel=1e-9)


@pytest.mark.slow
def test_record_video_writes_a_real_time_video(tmp_path: Path) -> None:
    pytest.importorskip("moviepy")  # the [render] extra
    from gymnasium.wrappers import RecordVideo
    from moviepy import VideoFileClip

    folder = tmp_path / "videos"
    env = RecordVideo(
        gym.make(ENV_ID, render_mode="rgb_array", scenario="rest"), str(folder), episode_trigger=lambda _: True,
        disable_logger=True,
    )  # fmt: skip
    assert env.frames_per_sec == env.unwrapped.params.sample_rate
    env.reset(seed=0)
    for _ in range(46):  # 0.2 s
        env.step(np.zeros(1, np.float32))
    env.close()
    (video,) = folder.glob("*.mp4")
    clip = VideoFileClip(str(video))
    assert clip.duration == pytest.approx(47 / 230, abs=1.5 / 230)  # the reset's frame and one per step
    clip.close()


@pytest.mark.parametrize("name", sc.SCENARIO_NAMES)
def test_an_env_pickles_mid_episode_in_every_named_scenario(name: str) -> None:
    """An episode's profile (its force, share, power and load functions) pickles: the copy steps as the original."""
    import pickle

    env = gym.make(ENV_ID, scenario=name)
    env.reset(seed=5)
    for _ in range(3):
        env.step(np.zeros(1, np.float32))
    twin = pickle.loads(pickle.dumps(env))
    for _ in range(300):  # past the start of every scenario's events (steps, ramps, power loss, load at 1 s)
        a, b = env.step(np.zeros(1, np.float32)), twin.step(np.zeros(1, np.float32))
        np.testing.assert_array_equal(a[0], b[0])
        if a[2]:
            break


def test_a_recording_can_be_slowed_down_to_watch(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """docs/environment.md's advice: RecordVideo's own ``fps`` plays the one-frame-per-step video slower than the
    control rate (the env's ``render_fps``) it defaults to.  (Without the [render] extra, stand-ins for the moviepy
    modules RecordVideo checks for at construction: no frame is written here.)"""
    import importlib.util
    import sys
    import types

    from gymnasium.wrappers import RecordVideo

    if importlib.util.find_spec("moviepy") is None:
        for name in ("moviepy", "moviepy.video", "moviepy.video.io", "moviepy.video.io.ImageSequenceClip"):
            module = types.ModuleType(name)
            module.__path__ = []  # a package, so its submodules import
            module.ImageSequenceClip = object
            monkeypatch.setitem(sys.modules, name, module)
    env = gym.make(ENV_ID, render_mode="rgb_array", scenario="rest")
    assert RecordVideo(env, str(tmp_path / "real"), disable_logger=True).frames_per_sec == 230.0
    slow = RecordVideo(env, str(tmp_path / "slow"), fps=30, disable_logger=True)
    assert slow.frames_per_sec == 30 and 200 / slow.frames_per_sec == pytest.approx(6.67, abs=0.01)
    doc = (Path(__file__).resolve().parent.parent / "docs" / "environment.md").read_text()
    assert 'RecordVideo(env, "videos", fps=30)' in doc


def test_the_render_extra_does_not_downgrade_pillow() -> None:
    """moviepy 2.x pins pillow<12 (pip then replaces matplotlib's pillow 13 with 11): [render] asks for moviepy 1."""
    tomllib = pytest.importorskip("tomllib")
    from packaging.requirements import Requirement

    root = Path(__file__).resolve().parent.parent
    render = tomllib.loads((root / "pyproject.toml").read_text())["project"]["optional-dependencies"]["render"]
    (moviepy,) = [Requirement(r) for r in render if r.startswith("moviepy")]
    assert "1.0.3" in moviepy.specifier and "2.2.1" not in moviepy.specifier and "2.0.0" not in moviepy.specifier
