"""The native vector env against the single env, and the compiled kernels against each other and the Python fallback.

The vector env and the single env drive the same kernel through the same :class:`gc_env.sim.plant.PlantBatch`, so rig
``i`` of a vector env reset with seed ``s`` must reproduce a single env reset with seed ``s + i`` to the bit,
episode ends included: with ``NEXT_STEP`` autoreset the step after an episode end returns the new episode's first
observation (reward 0, the action ignored), which for the single env is a ``reset()`` without a seed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gc_env
from gc_env.sim import dynamics as dyn
from gc_env.sim import plant as plant_mod
from gc_env.sim import scenarios as sc

ENV_ID = "gc_env/GravityCompensation-v0"
ROOT = Path(__file__).resolve().parents[1]

FAULTS = (
    sc.RandomMotion()
    + sc.sensor_fault("gauge_spikes", at=0.02, magnitude=0.5, rate=0.3)
    + sc.sensor_fault("encoder_missed_counts", at=0.02, rate=0.3)
    + sc.sensor_fault("gauge_stuck", at=0.06)
)


def commands(steps: int, num: int, seed: int) -> np.ndarray:
    """(steps, num, 1) float32 commands: full-scale noise on even rigs (the cable goes slack within a few dozen
    steps: terminations) and small noise around the holding command on odd rigs (episodes run to truncation)."""
    rng = np.random.default_rng(seed)
    hold = gc_env.PlantParams().imbalance_torque / gc_env.PlantParams().max_torque
    wild = rng.uniform(-1.0, 1.0, (steps, num, 1))
    calm = hold + rng.uniform(-0.02, 0.02, (steps, num, 1))
    return np.where((np.arange(num) % 2 == 0)[None, :, None], wild, calm).astype(np.float32)


def single_run(seed: int, actions: np.ndarray, max_steps: int, **kwargs: Any) -> list[tuple]:
    """What rig ``i`` of the vector env must return at each step: a single env seeded ``seed``, reset without a seed
    on the step after an episode end (that step's action discarded)."""
    env = gym.make(ENV_ID, max_episode_steps=max_steps, **kwargs)
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    ended = False
    for a in actions:
        if ended:
            obs, info = env.reset()
            reward, terminated, truncated = 0.0, False, False
        else:
            obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, terminated, truncated, info))
        ended = terminated or truncated
    return out


def rig_info(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Rig ``i``'s entries of a vector info dict (keys with a ``_key`` mask only where the mask is set)."""
    out = {}
    for key, values in info.items():
        if key.startswith("_"):
            continue
        mask = info.get("_" + key)
        if mask is None or mask[i]:
            value = values[i]
            out[key] = value.item() if isinstance(value, np.generic) else value
    return out


def vector_run(num: int, seed: int, actions: np.ndarray, max_steps: int, **kwargs: Any) -> list[tuple]:
    vec = gym.make_vec(ENV_ID, num_envs=num, vectorization_mode="vector_entry_point", max_episode_steps=max_steps, **kwargs)
    assert isinstance(vec, gc_env.GravityCompensationVectorEnv)
    obs, info = vec.reset(seed=seed)
    out = [(obs, np.zeros(num), np.zeros(num, bool), np.zeros(num, bool), info)]
    for a in actions:
        out.append(vec.step(a))
    return out


CASES = {
    "nominal": (3, {}),
    "randomized": (3, {"randomize": True}),
    "sensor faults": (3, {"scenario": FAULTS}),
    "rigid cable": (3, {"params": gc_env.PlantParams(cable_model="rigid")}),
    # at and above the threshold the batch may step with the threaded kernel (both run in the first steps)
    "large batch": (plant_mod.PARALLEL_THRESHOLD + 4, {"randomize": True}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_vector_env_rig_i_is_the_single_env_seeded_s_plus_i(case: str) -> None:
    num, kwargs = CASES[case]
    steps, max_steps, seed = 60, 25, 7
    actions = commands(steps, num, seed=1)
    vec = vector_run(num, seed, actions, max_steps, **kwargs)
    rigs = range(num) if num <= 3 else (0, 1, 2, num // 2, num - 2, num - 1)
    ends = {"terminated": 0, "truncated": 0}
    for i in rigs:
        single = single_run(seed + i, actions[:, i], max_steps, **kwargs)
        for k, ((obs, r, term, trunc, info), (obs_v, r_v, term_v, trunc_v, info_v)) in enumerate(zip(single, vec, strict=True)):
            where = f"rig {i}, step {k}"
            np.testing.assert_array_equal(obs_v[i], obs, err_msg=where)
            assert obs_v.dtype == obs.dtype == np.float32
            assert r_v[i] == r, where
            assert (bool(term_v[i]), bool(trunc_v[i])) == (term, trunc), where
            assert rig_info(info_v, i) == info, where
            ends["terminated"] += term
            ends["truncated"] += trunc
    # the comparison crossed episode ends of both kinds (the rigid cable does not go slack under these commands)
    assert ends["truncated"] > 0 and (ends["terminated"] > 0 or case == "rigid cable"), ends


def test_vector_env_reset_seed_list_matches_single_envs() -> None:
    """An explicit seed list seeds rig i with seeds[i]."""
    seeds = [11, 3, 11]
    vec = gc_env.GravityCompensationVectorEnv(3)
    obs_v, _ = vec.reset(seed=seeds)
    for i, s in enumerate(seeds):
        obs, _ = gym.make(ENV_ID).reset(seed=s)
        np.testing.assert_array_equal(obs_v[i], obs)
    np.testing.assert_array_equal(obs_v[0], obs_v[2])


def _batch_in_motion(num: int, seed: int) -> dict[str, np.ndarray]:
    """The kernel inputs of ``num`` randomised rigs part-way through a random-motion episode."""
    vec = gc_env.GravityCompensationVectorEnv(num, randomize=True)
    vec.reset(seed=seed)
    acts = commands(40, num, seed)
    for a in acts[:, :, :]:
        vec.step(np.abs(a) * 0.05)  # gentle: no rig ends its episode
    p = vec.plant
    return {
        "state": p.state, "params": p.params, "weights": p.weights, "action": np.zeros(num), "force": p.force,
        "support": p.support, "motor_gain": p.gain, "noise": p.noise, "cursor": p.cursor, "obs": p.obs,
        "reward": p.reward, "code": p.code,
    }  # fmt: skip


def _run_kernel(kernel: Any, inputs: dict[str, np.ndarray], actions: np.ndarray) -> dict[str, np.ndarray]:
    io = {k: v.copy() for k, v in inputs.items()}
    trace = []
    for a in actions:
        io["action"][:] = a
        kernel(*io.values())
        trace.append(np.concatenate([io["state"].ravel(), io["obs"].ravel(), io["reward"], io["code"]]))
    return {"trace": np.asarray(trace), **io}


def test_serial_and_threaded_kernels_compute_the_same_numbers() -> None:
    inputs = _batch_in_motion(300, seed=5)
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (60, 300))
    serial = _run_kernel(dyn.step_batch, inputs, actions)
    threaded = _run_kernel(dyn.step_batch_parallel, inputs, actions)
    np.testing.assert_array_equal(serial["trace"], threaded["trace"])
    assert np.all(serial["cursor"] == inputs["cursor"] + len(actions))


def test_interpreted_batch_loop_matches_the_compiled_one() -> None:
    """``step_batch.py_func`` (the batch loop interpreted, the per-plant step still compiled)."""
    inputs = _batch_in_motion(4, seed=8)
    actions = np.random.default_rng(1).uniform(-0.3, 0.3, (80, 4))
    compiled = _run_kernel(dyn.step_batch, inputs, actions)
    for kernel in (dyn.step_batch.py_func, dyn.step_batch_parallel.py_func):
        interpreted = _run_kernel(kernel, inputs, actions)
        np.testing.assert_allclose(interpreted["trace"], compiled["trace"], rtol=1e-9, atol=1e-9)


_PURE_RUN = """
import json, sys
import gymnasium as gym
import numpy as np
import gc_env
from gc_env import _jit
from gc_env.sim import dynamics as dyn

pure = sys.argv[2] == "pure"
assert _jit.HAVE_NUMBA != pure and hasattr(dyn.step_batch, "py_func") != pure, "JIT state"
out = {}
for name, kwargs in json.loads(sys.argv[1]).items():
    if "cable_model" in kwargs:
        kwargs = {"params": gc_env.PlantParams(cable_model=kwargs.pop("cable_model")), **kwargs}
    env = gym.make("gc_env/GravityCompensation-v0", max_episode_steps=120, **kwargs)
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=4)
    rows = [[*obs.tolist(), 0.0, *(info[k] for k in dyn.INFO_KEYS)]]
    for _ in range(300):
        a = np.array([-0.0588 + rng.uniform(-0.05, 0.05)], dtype=np.float32)
        obs, r, term, trunc, info = env.step(a)
        rows.append([*obs.tolist(), r, *(info[k] for k in dyn.INFO_KEYS)])
        if term or trunc:
            obs, info = env.reset()
            rows.append([*obs.tolist(), 0.0, *(info[k] for k in dyn.INFO_KEYS)])
    out[name] = rows
print(json.dumps(out))
"""

PURE_CASES = {"elastic, randomized": {"randomize": True}, "rigid": {"cable_model": "rigid"}}


def test_pure_python_fallback_matches_the_compiled_kernel() -> None:
    """GC_ENV_DISABLE_JIT=1 runs every kernel function interpreted (a fresh process): same trajectories, episode
    ends included, within 1e-9."""
    runs = {}
    for mode, jit in (("pure", "1"), ("compiled", "0")):
        env = dict(os.environ, GC_ENV_DISABLE_JIT=jit, PYTHONPATH=str(ROOT))
        cmd = [sys.executable, "-c", _PURE_RUN, json.dumps(PURE_CASES), mode]
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        runs[mode] = json.loads(proc.stdout.strip().splitlines()[-1])
    pure, compiled = runs["pure"], runs["compiled"]
    for name in PURE_CASES:
        a, b = np.asarray(pure[name]), np.asarray(compiled[name])
        assert a.shape == b.shape and a.shape[0] > 300, (name, a.shape, b.shape)  # an episode end was crossed
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=name)


class _FakeClock:
    """Stands in for the ``time`` module inside gc_env.sim.plant: fake kernels advance it by their cost."""

    def __init__(self) -> None:
        self.now = 0.0

    def perf_counter(self) -> float:
        return self.now


def test_faster_kernel_runs_the_cheaper_kernel_and_follows_a_change(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = _FakeClock()
    monkeypatch.setattr(plant_mod, "time", clock)
    cost = {"serial": 1.0, "threaded": 5.0}
    ran: list[str] = []

    def fake(name: str) -> Any:
        def kernel(*args: Any) -> None:
            ran.append(name)
            clock.now += cost[name]

        return kernel

    chooser = plant_mod._FasterKernel()
    chooser._kernels = (fake("serial"), fake("threaded"))
    every = chooser.PROBE_EVERY
    for _ in range(3 * every):
        chooser()
    # start-up: the serial kernel (a first, untimed call and three timed ones), then a probe of the threaded kernel
    # (untimed first call; its first timed call is clearly slower, which ends the probe), then probes of two calls
    # (the first untimed: the threads wake up) every PROBE_EVERY calls
    assert ran[:6] == ["serial"] * 4 + ["threaded"] * 2
    assert ran[6:].count("threaded") == 2 * (len(ran[6:]) // (every + 2))
    # a one-off slow call of the kernel in use changes nothing (the median of its recent calls judges it)
    ran.clear()
    chooser._since_probe = 0  # (right after a probe: no scheduled one in the next calls)
    cost["serial"] = 50.0
    chooser()
    cost["serial"] = 1.0
    for _ in range(10):
        chooser()
    assert ran == ["serial"] * 11
    # the threaded kernel becomes the cheap one (the load went away): taken at the next probe
    cost.update(serial=4.0, threaded=1.0)
    ran.clear()
    for _ in range(every + 10):
        chooser()
    switch = ran.index("threaded")
    assert set(ran[switch:]) == {"threaded"} and ran[switch:].count("threaded") >= 10
    # and back once the threaded kernel slows down: clearly slower than the serial kernel was, it probes at once
    cost.update(threaded=20.0)
    ran.clear()
    for _ in range(10):
        chooser()
    assert ran[-1] == "serial" and ran.count("threaded") <= 3 and ran.count("serial") >= 5
