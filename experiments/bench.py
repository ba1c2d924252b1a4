"""Speed of the simulation against Gymnasium's own envs, measured side by side in one run.

    python -m experiments.bench            # results/bench/bench.md (minutes: the median of repeated runs)
    python -m experiments.bench --quick    # smoke run, about a minute
    python -m experiments.bench --train    # also section 6, training to a validation win (experiments.train_bench)

Every figure is the median of ``--repeats`` runs (of 4x as many shorter ones for the single envs), and the cases are
interleaved: each repeat runs every case once, the order reversed on odd repeats, so a load spike on a shared
machine hits all of them alike.  Ratios are medians
of the per-repeat ratios of cases measured next to each other.  Episode ends are included everywhere (reset
costs are part of a training loop), and the number of steps per episode during the measurement is reported with
each rate, since the action policy decides it:

* ``hold``: the nominal holding command (``imbalance_torque / max_torque``): the payload follows the random robot
  motion and the episodes run to their 5 s truncation;
* ``random``: uniform commands in [-1, 1], what an RL agent explores with at first: full-scale torque noise rings
  the elastic cable until it goes slack, so those episodes end after a dozen steps and the rate measures resets.

Tables (printed, and written to ``results/bench/bench.md`` with the raw numbers in ``bench.json``):

1. single env steps/s through ``gym.make`` (TimeLimit, OrderEnforcing, PassiveEnvChecker) against ``Pendulum-v1``
   (target ratio >= 1.0), the residual env when registered, and the cost of one ``reset()``;
2. native vector env env-steps/s at 1, 64 and 1024 envs against ``CartPoleVectorEnv`` (target ratio >= 0.2 at
   1024); the ``hold`` figure covers exactly whole episodes (one autoreset of every rig);
3. cost per env-step against substeps and envs (also ``scaling.png``);
4. the fraction of SB3 SAC and PPO training wall time spent inside the env (target < 10%), with the project's
   hyperparameters (``agents/hyperparams``), one torch thread as ``agents.train`` uses;
5. the first step in a fresh process with an empty and with a filled numba cache (compilation happens once per
   machine, not per env).

The benchmark is a script, not a test: its figures depend on the machine and on what else runs on it (the load
average before and after is recorded).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv
from tqdm import tqdm

import gc_env
from gc_env import PlantParams
from gc_env.cli import usable_cores
from gc_env.constants import BASE_ENV_ID, RESIDUAL_ENV_ID
from gc_env.sim import dynamics as dyn
from gc_env.sim.scenarios import RandomMotion

__all__ = ["Args", "main", "run", "single_env_rate", "vector_env_rate"]

EPISODE = gc_env.EPISODE_STEPS
VECTOR_SIZES = (1, 64, 1024)
SUBSTEPS = (2, 4, 8, 16, 32)
TARGET_SINGLE = 1.0
#: the single-env figures take this many short runs per repeat
SINGLE_ROUNDS = 4
TARGET_VECTOR = 0.2
TARGET_ENV_FRACTION = 0.10


@dataclass
class Args:
    out: Path = Path("results/bench")
    """folder for bench.md, bench.json and scaling.png"""
    quick: bool = False
    """smoke run: one repeat, short measurements, tiny training runs"""
    repeats: int = 5
    """runs per figure (the median is reported); --quick sets 1"""
    seed: int = 0
    """env seed of every measurement (each repeat replays the same episodes)"""
    skip_sb3: bool = False
    """leave out the SB3 training measurement"""
    sizes: tuple[int, ...] = field(default=VECTOR_SIZES)
    """vector env sizes"""
    train: bool = False
    """also section 6 (experiments.train_bench): training runs timed to their first validation win (long)"""
    train_seeds: tuple[int, ...] = (0,)
    """training seeds of section 6"""
    install_extra: str | None = None
    """instead of the benchmark: what installing the project's extra of this name adds (experiments.install_bench)"""


# --- measuring ---


def hold_command(params: PlantParams) -> float:
    """The command that holds the masses at rest on the nominal plant."""
    return params.imbalance_torque / params.max_torque


def _actions(policy: str, steps: int, num: int | None, rng: np.random.Generator, hold: float) -> np.ndarray:
    """Pre-drawn float32 commands (steps, [num,] 1): drawing them is not the env's cost."""
    shape = (steps, 1) if num is None else (steps, num, 1)
    if policy == "hold":
        return np.full(shape, hold, dtype=np.float32)
    if policy == "random":
        return rng.uniform(-1.0, 1.0, shape).astype(np.float32)
    raise ValueError(f"policy={policy!r} must be 'hold' or 'random'")


def single_env_rate(env: gym.Env, actions: np.ndarray, seed: int, max_seconds: float = np.inf) -> tuple[float, float]:
    """Steps/s of ``env`` under the pre-drawn ``actions``, resetting at every episode end (reset time included).

    Stops early after ``max_seconds``.  Returns (steps/s, steps per episode)."""
    env.reset(seed=seed)
    episodes = 0
    steps = len(actions)
    step, reset = env.step, env.reset
    start = time.perf_counter()
    done = 0
    for k in range(steps):
        _, _, terminated, truncated, _ = step(actions[k])
        if terminated or truncated:
            reset()
            episodes += 1
        if not k & 63 and time.perf_counter() - start > max_seconds:
            done = k + 1
            break
    else:
        done = steps
    elapsed = time.perf_counter() - start
    return done / elapsed, done / max(episodes, 1)


def vector_env_rate(
    env: gym.vector.VectorEnv, actions: np.ndarray, seed: int, warmup: int = 1, max_seconds: float = np.inf
) -> tuple[float, float]:
    """Env-steps/s of a vector env (its own autoreset included) over ``actions`` (steps, num, ...) after ``warmup``
    untimed steps (to reach the steady rate of episode ends).  Warm-up and measurement each stop early after
    ``max_seconds``.  Returns (env-steps/s, steps per episode)."""
    env.reset(seed=seed)
    start = time.perf_counter()
    for k in range(warmup):
        env.step(actions[k % len(actions)])
        if time.perf_counter() - start > max_seconds:
            break
    num = env.num_envs
    ends = 0
    start = time.perf_counter()
    done = 0
    for k in range(len(actions)):
        _, _, terminated, truncated, _ = env.step(actions[k])
        ends += int(np.count_nonzero(terminated | truncated))
        done = k + 1
        if time.perf_counter() - start > max_seconds:
            break
    elapsed = time.perf_counter() - start
    return done * num / elapsed, done * num / max(ends, 1)


def reset_seconds(env: gym.Env | gym.vector.VectorEnv, count: int, seed: int) -> float:
    """Median wall time of one ``reset()``."""
    env.reset(seed=seed)
    times = []
    for _ in range(count):
        start = time.perf_counter()
        env.reset()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


@dataclass
class Case:
    """One measured figure: ``run()`` returns (rate, steps per episode)."""

    name: str
    run: Callable[[], tuple[float, float]]
    rates: list[float] = field(default_factory=list)
    episode: list[float] = field(default_factory=list)

    @property
    def median(self) -> float:
        return float(np.median(self.rates))


def interleave(cases: list[Case], repeats: int, bar: tqdm) -> None:
    """Run every case once per repeat, alternating the order, so slow phases of a noisy machine hit all alike."""
    for r in range(repeats):
        for case in cases if r % 2 == 0 else cases[::-1]:
            bar.set_postfix_str(case.name)
            rate, per_episode = case.run()
            case.rates.append(rate)
            case.episode.append(per_episode)
            bar.update()


def paired_ratio(a: Case, b: Case) -> float:
    """Median over repeats of a's rate over b's rate in the same repeat."""
    return float(np.median(np.asarray(a.rates) / np.asarray(b.rates)))


# --- the sections ---


def bench_single(args: Args, bar: tqdm, rng: np.random.Generator) -> dict[str, Any]:
    """Table 1: single envs through gym.make, Pendulum-v1 side by side."""
    # short runs, many of them: finer interleaving makes the paired ratios robust to the machine's slow phases
    steps = EPISODE * (2 if args.quick else 4)
    max_seconds = 1.0 if args.quick else 3.0
    base = gym.make(BASE_ENV_ID)
    hold = hold_command(base.unwrapped.params)
    pendulum = gym.make("Pendulum-v1")
    envs: dict[str, gym.Env] = {"Pendulum-v1": pendulum, "GravityCompensation-v0": base}
    if RESIDUAL_ENV_ID in gym.registry:
        envs["ResidualGravityCompensation-v0"] = gym.make(RESIDUAL_ENV_ID)
    # the residual env's action is a residual on the paper's controller: 0 is that controller alone
    hold_of = {"Pendulum-v1": 0.0, "GravityCompensation-v0": hold, "ResidualGravityCompensation-v0": 0.0}
    cases: list[Case] = []
    for name, env in envs.items():
        for policy in ("random",) if name == "Pendulum-v1" else ("hold", "random"):
            acts = _actions(policy, steps, None, rng, hold_of[name])
            cases.append(Case(f"{name} {policy}", partial(single_env_rate, env, acts, args.seed, max_seconds)))
    for env in envs.values():  # compile, fill caches
        single_env_rate(env, _actions("random", 200, None, rng, 0.0), args.seed)
    interleave(cases, SINGLE_ROUNDS * args.repeats, bar)
    resets = {name: reset_seconds(env, 5 if args.quick else 20, args.seed) for name, env in envs.items()}
    pend = cases[0]
    rows = []
    for case in cases:
        name = case.name.split()[0]
        rows.append({
            "case": case.name,
            "steps_per_s": case.median,
            "us_per_step": 1e6 / case.median,
            "ratio_to_pendulum": paired_ratio(case, pend),
            "steps_per_episode": float(np.median(case.episode)),
            "reset_ms": resets[name] * 1e3,
            "rates": case.rates,
        })  # fmt: skip
    for env in envs.values():
        env.close()
    return {"rows": rows, "residual_registered": RESIDUAL_ENV_ID in gym.registry}


def bench_vector(args: Args, bar: tqdm, rng: np.random.Generator) -> dict[str, Any]:
    """Table 2: the native vector env against CartPoleVectorEnv at the same sizes."""
    target = 20_000 if args.quick else 60_000  # env-steps per measurement (at least one whole episode cycle)
    max_seconds = 1.0 if args.quick else 3.0
    hold = hold_command(PlantParams())
    rows = []
    for num in args.sizes:
        ours = gym.make_vec(BASE_ENV_ID, num_envs=num, vectorization_mode="vector_entry_point")
        cart = CartPoleVectorEnv(num_envs=num)
        cycles = max(1, round(target / (num * EPISODE)))
        # "hold": whole episodes, one autoreset of every rig (after 1 warm-up step the window ends on the autoreset)
        hold_acts = _actions("hold", cycles * EPISODE, num, rng, hold)
        steps = max(50, target // num)
        rand_acts = _actions("random", steps, num, rng, hold)
        cart_acts = rng.integers(0, 2, (steps, num))
        cases = [
            Case(f"CartPoleVectorEnv n={num}", partial(vector_env_rate, cart, cart_acts, args.seed, 10, max_seconds)),
            Case(f"gc hold n={num}", partial(vector_env_rate, ours, hold_acts, args.seed, 1)),
            Case(f"gc random n={num}", partial(vector_env_rate, ours, rand_acts, args.seed, 30, max_seconds)),
        ]
        vector_env_rate(ours, rand_acts[:3], args.seed, 1)  # compile, fill caches
        interleave(cases, args.repeats, bar)
        cp, gh, gr = cases
        rows.append({
            "num_envs": num,
            "cartpole_env_steps_per_s": cp.median,
            "hold_env_steps_per_s": gh.median,
            "hold_ratio": paired_ratio(gh, cp),
            "hold_steps_per_episode": float(np.median(gh.episode)),
            "random_env_steps_per_s": gr.median,
            "random_ratio": paired_ratio(gr, cp),
            "random_steps_per_episode": float(np.median(gr.episode)),
            "cartpole_steps_per_episode": float(np.median(cp.episode)),
            "rates": {c.name: c.rates for c in cases},
        })  # fmt: skip
        ours.close()
        cart.close()
    return {"rows": rows}


#: the default random motion, generated for the benchmark's window only: the same per-step cost, a cheap reset
_SHORT_MOTION = RandomMotion(duration=10.0)


def _vector_step_costs(num: int, substeps: int, windows: int, seed: int) -> list[float]:
    """Seconds per vector-env step with the holding command, over ``windows`` windows of a whole signal block
    (one refill per rig in each, as in a long run) without an episode end."""
    from gc_env.sim.plant import BLOCK

    env = gc_env.GravityCompensationVectorEnv(num, params=PlantParams(substeps=substeps), scenario=_SHORT_MOTION)
    acts = np.full((num, 1), hold_command(env.params), dtype=np.float32)
    env.reset(seed=seed)
    env.step(acts)
    costs = []
    for _ in range(windows):
        start = time.perf_counter()
        for _ in range(BLOCK):
            env.step(acts)
        costs.append((time.perf_counter() - start) / BLOCK)
    return costs


def _kernel_cost(num: int, kernel: Callable[..., None], seed: int, calls: int) -> float:
    """Seconds per call of a kernel alone, on plants in motion (a vector env's plants after some steps)."""
    env = gc_env.GravityCompensationVectorEnv(num, scenario=_SHORT_MOTION)
    env.reset(seed=seed)
    acts = np.full((num, 1), hold_command(env.params), dtype=np.float32)
    for _ in range(100):
        env.step(acts)
    p = env.plant
    action = acts[:, 0].astype(np.float64)
    times = []
    for _ in range(calls):
        p.cursor[:] = np.minimum(p.cursor, 200)  # stay inside the signal block
        start = time.perf_counter()
        kernel(p.state, p.params, p.weights, action, p.force, p.support, p.gain, p.noise, p.cursor, p.obs, p.reward, p.code)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def bench_scaling(args: Args, bar: tqdm) -> dict[str, Any]:
    """Table 3: cost per env-step against substeps and the number of envs; the kernels alone at the largest size."""
    table: dict[str, dict[str, float]] = {}
    for n in SUBSTEPS:
        row = {}
        for num in args.sizes:
            costs = _vector_step_costs(num, n, 1 if args.quick else 3, args.seed)
            row[str(num)] = float(np.median(costs)) / num * 1e6  # us per env-step
            bar.update()
        table[str(n)] = row
    big = max(args.sizes)
    calls = 20 if args.quick else 100
    kernels = {
        "serial": _kernel_cost(big, dyn.step_batch, args.seed, calls) / big * 1e6,
        "parallel": _kernel_cost(big, dyn.step_batch_parallel, args.seed, calls) / big * 1e6,
    }
    bar.update()
    return {"us_per_env_step": table, "kernel_us_per_env_step": kernels, "kernel_batch": big, **_signal_costs(args.seed)}


def _signal_costs(seed: int, rigs: int = 8, rounds: int = 3, batch: int = 1024) -> dict[str, float]:
    """What each rig costs besides the kernel, with the default scenario: its share of refilling the precomputed
    signals of ``batch`` rigs at once (every ``BLOCK`` steps; rigs that started together refill together), and one
    episode set-up (``reset_plant``: the plant drawn and validated, the scenario realised, the plant settled)."""
    from gc_env.sim.plant import BLOCK

    env = gc_env.GravityCompensationVectorEnv(rigs, randomize=True)
    env.reset(seed=seed)
    p = env.plant
    resets = []
    for r in range(rounds):
        for b in range(rigs):
            start = time.perf_counter()
            p.reset_plant(b, np.random.default_rng([seed, r, b]), env.scenario)
            resets.append(time.perf_counter() - start)
    big = gc_env.GravityCompensationVectorEnv(batch)
    big.reset(seed=seed)
    fills = []
    for _ in range(rounds):
        start = time.perf_counter()
        big.plant._refill_many(np.arange(batch))
        fills.append((time.perf_counter() - start) / batch)
    return {
        "refill_ms": float(np.median(fills)) * 1e3,
        "reset_ms": float(np.median(resets)) * 1e3,
        "block": BLOCK,
        "batch": batch,
    }


class _EnvClock:
    """Accumulated wall time inside env.step / env.reset of all wrapped envs."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.steps = 0
        self.episodes = 0


def timed(env: gym.Env, clock: _EnvClock) -> gym.Env:
    """``env`` with its step and reset time added to ``clock`` (the innermost SB3-side wrapper)."""

    class Timed(gym.Wrapper):
        def step(self, action: Any) -> Any:
            start = time.perf_counter()
            out = self.env.step(action)
            clock.seconds += time.perf_counter() - start
            clock.steps += 1
            return out

        def reset(self, **kwargs: Any) -> Any:
            start = time.perf_counter()
            out = self.env.reset(**kwargs)
            clock.seconds += time.perf_counter() - start
            clock.episodes += 1
            return out

    return Timed(env)


def _timed_vec(venv: Any, clock: _EnvClock) -> Any:
    """An SB3 VecEnv with its reset and step_wait time added to ``clock``."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class TimedVec(VecEnvWrapper):
        def reset(self) -> Any:
            start = time.perf_counter()
            out = self.venv.reset()
            clock.seconds += time.perf_counter() - start
            clock.episodes += self.num_envs
            return out

        def step_wait(self) -> Any:
            start = time.perf_counter()
            out = self.venv.step_wait()
            clock.seconds += time.perf_counter() - start
            clock.steps += self.num_envs
            clock.episodes += int(out[2].sum())
            return out

    return TimedVec(venv)


def _train_fraction(env_id: str, algo: str, quick: bool, seed: int, native: bool = False) -> dict[str, Any]:
    """Train ``algo`` briefly with the project's hyperparameters; the share of the wall time spent in the env,
    over the whole run and over the part after SAC's random warm-up (``learning_starts``), which is what a long run
    is made of."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    from agents.config import TRAIN_ENV_KWARGS, load_hyperparams
    from agents.train import build_model

    torch.set_num_threads(1)
    hyper = load_hyperparams(algo, env_id)
    n_envs = int(hyper.get("n_envs", 1))
    if algo == "ppo":
        if quick:
            hyper["n_steps"] = 64
            hyper["batch_size"] = 64
        total = 2 * int(hyper["n_steps"]) * n_envs  # two rollouts and updates
        warm = 0
    else:
        if quick:
            hyper["learning_starts"] = 100
        warm = int(hyper.get("learning_starts", 100))
        total = warm + (200 if quick else 2000)
    clock = _EnvClock()
    kwargs = dict(TRAIN_ENV_KWARGS)
    if native:  # one batched env through agents.vec_env (what agents.train uses when n_envs > 1)
        from stable_baselines3.common.vec_env import VecMonitor

        from agents.vec_env import NativeVecEnv

        inner = NativeVecEnv(gym.make_vec(env_id, num_envs=n_envs, **kwargs))
        inner.seed(seed)
        vec = VecMonitor(_timed_vec(inner, clock))
    else:  # n_envs single envs in SB3's DummyVecEnv
        vec = make_vec_env(lambda **kw: timed(gym.make(env_id, **kw), clock), n_envs=n_envs, seed=seed, env_kwargs=kwargs)
    model = build_model(algo, vec, hyper, seed, None)
    mark: dict[str, float] = {}

    class Mark(BaseCallback):
        def _on_step(self) -> bool:
            if not mark and self.num_timesteps >= warm:
                mark.update(wall=time.perf_counter(), env=clock.seconds)
            return True

    start = time.perf_counter()
    model.learn(total_timesteps=total, callback=Mark())
    end = time.perf_counter()
    vec.close()
    if not mark:
        mark.update(wall=start, env=0.0)
    return {
        "env": env_id.split("/")[-1],
        "algo": algo,
        "vec_env": "native" if native else "DummyVecEnv",
        "timesteps": total,
        "n_envs": n_envs,
        "learn_s": end - start,
        "env_s": clock.seconds,
        "fraction": clock.seconds / (end - start),
        "fraction_after_warmup": (clock.seconds - mark["env"]) / (end - mark["wall"]),
        "warmup_steps": warm,
        "steps_per_episode": clock.steps / max(clock.episodes, 1),
    }


SB3_CASES = (("sac", False), ("ppo", False), ("ppo", True))  # (algo, native vector env)
#: short training runs per SB3 case: the first, which loads torch's kernels and the numba cache, is not counted
SB3_RUNS = 4


def bench_sb3(args: Args, bar: tqdm) -> list[dict[str, Any]]:
    """Table 4: SB3 SAC and PPO training, the fraction of wall time inside the env (the median of the runs
    after a first, warm-up one)."""
    ids = [BASE_ENV_ID] + ([RESIDUAL_ENV_ID] if RESIDUAL_ENV_ID in gym.registry else [])
    runs = 1 if args.quick else SB3_RUNS
    rows = []
    for env_id in ids:
        for algo, native in SB3_CASES:
            bar.set_postfix_str(f"{algo} {env_id}")
            trials = [_train_fraction(env_id, algo, args.quick, args.seed, native=native) for _ in range(runs)]
            kept = trials[1:] if len(trials) > 1 else trials
            row = sorted(kept, key=lambda r: r["fraction_after_warmup"])[len(kept) // 2]
            row["fractions_after_warmup"] = [r["fraction_after_warmup"] for r in trials]
            rows.append(row)
            bar.update()
    return rows


_FIRST_STEP = """
import json, sys, time
import gymnasium as gym, numpy as np
import gc_env
out = {}
for num in (None, 256):
    env = gym.make(BASE_ENV_ID) if num is None else gc_env.GravityCompensationVectorEnv(num)
    env.reset(seed=0)
    a = np.zeros(1 if num is None else (num, 1), dtype=np.float32)
    times = []
    for _ in range(3):
        t = time.perf_counter(); env.step(a); times.append(time.perf_counter() - t)
    out["single" if num is None else "vector256"] = times
print(json.dumps(out))
"""


def bench_jit(bar: tqdm) -> dict[str, Any]:
    """Table 5: first steps in a fresh process, with an empty numba cache (compiles) and with the filled one."""
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as cache:
        for label in ("empty cache", "filled cache"):
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            run = subprocess.run([sys.executable, "-c", _FIRST_STEP], env=env, capture_output=True, text=True, timeout=600)
            if run.returncode != 0:
                raise RuntimeError(f"the first-step probe failed: {run.stderr.strip()[-500:]}")
            out[label] = json.loads(run.stdout.strip().splitlines()[-1])
            bar.update()
    return out


# --- the report ---


def machine() -> dict[str, Any]:
    """What the figures depend on."""
    import numba

    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        layer = numba.config.THREADING_LAYER
    return {
        "cores": os.cpu_count(),
        "usable_cores": usable_cores(),
        "numba_threads": numba.config.NUMBA_NUM_THREADS,
        "numba_threading_layer": layer,
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "gymnasium": gym.__version__,
    }


def _fmt(x: float) -> str:
    return f"{x:,.0f}" if x >= 100 else f"{x:.3g}"


def report(res: dict[str, Any]) -> str:
    """The markdown tables."""
    m = res["machine"]
    lines = [
        "# gc-env speed benchmark",
        "",
        f"{m['cores']} cores ({m['usable_cores']} usable), {m['processor']}, {m['platform']}; numba {m['numba']} "
        f"({m['numba_threading_layer']}, {m['numba_threads']} threads), numpy {m['numpy']}, gymnasium {m['gymnasium']}.",
        f"Load average before / after: {res['load_before']:.2f} / {res['load_after']:.2f}. "
        f"Medians of {res['args']['repeats']} interleaved repeats ({SINGLE_ROUNDS * res['args']['repeats']} shorter ones "
        f"for the single envs); wall time {res['wall_s']:.0f} s.",
        "",
        "## 1. Single env, through gym.make (wrappers included), episode ends included",
        "",
        "| case | steps/s | us/step | ratio to Pendulum-v1 | steps/episode | reset() ms |",
        "|---|---|---|---|---|---|",
    ]
    for r in res["single"]["rows"]:
        lines.append(
            f"| {r['case']} | {_fmt(r['steps_per_s'])} | {r['us_per_step']:.1f} | {r['ratio_to_pendulum']:.2f} | "
            f"{r['steps_per_episode']:.0f} | {r['reset_ms']:.3f} |"
        )
    if not res["single"]["residual_registered"]:
        lines.append(f"\n({RESIDUAL_ENV_ID} is not registered: skipped.)")
    lines += [
        "",
        "## 2. Native vector env against CartPoleVectorEnv (env-steps/s, autoresets included)",
        "",
        "| envs | CartPoleVectorEnv | gc hold | ratio | gc random | ratio | steps/episode (CartPole / hold / random) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in res["vector"]["rows"]:
        lines.append(
            f"| {r['num_envs']} | {_fmt(r['cartpole_env_steps_per_s'])} | {_fmt(r['hold_env_steps_per_s'])} | "
            f"{r['hold_ratio']:.3f} | {_fmt(r['random_env_steps_per_s'])} | {r['random_ratio']:.3f} | "
            f"{r['cartpole_steps_per_episode']:.0f} / {r['hold_steps_per_episode']:.0f} / {r['random_steps_per_episode']:.0f} |"
        )
    sc = res["scaling"]
    sizes = sorted({int(k) for row in sc["us_per_env_step"].values() for k in row})
    lines += [
        "",
        "## 3. Cost per env-step (us) against substeps and envs (vector env, holding command, no episode end,",
        "refills of the scenario signals included)",
        "",
        "| substeps | " + " | ".join(f"{n} envs" for n in sizes) + " |",
        "|---|" + "---|" * len(sizes),
    ]
    for n, row in sc["us_per_env_step"].items():
        lines.append(f"| {n} | " + " | ".join(f"{row[str(k)]:.2f}" if str(k) in row else "-" for k in sizes) + " |")
    k = sc["kernel_us_per_env_step"]
    lines += [
        "",
        f"Where an env-step's time goes (8 substeps): the kernel alone at {sc['kernel_batch']} envs takes "
        f"{k['serial']:.3f} us serial, {k['parallel']:.3f} us threaded (the env steps with the faster of the two); "
        f"refilling a rig's "
        f"scenario signals takes {sc['refill_ms']:.3f} ms every {sc['block']} steps ({sc['batch']} refilled together) "
        f"({sc['refill_ms'] * 1e3 / sc['block']:.2f} us per env-step); setting up an episode (a randomised plant "
        f"drawn and validated, the scenario realised, the plant settled) {sc['reset_ms']:.2f} ms "
        f"({sc['reset_ms'] * 1e3 / EPISODE:.2f} us per env-step over a {EPISODE}-step episode).",
    ]
    if res.get("sb3"):
        lines += [
            "",
            "## 4. Share of SB3 training wall time spent inside the env (randomize=True, project hyperparameters)",
            "",
            "| env | algo | vec env | timesteps | learn s | in env s | fraction | after warm-up | steps/episode |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in res["sb3"]:
            lines.append(
                f"| {r['env']} | {r['algo']} | {r.get('vec_env', 'DummyVecEnv')} | {r['timesteps']} | {r['learn_s']:.1f} | "
                f"{r['env_s']:.2f} | "
                f"{r['fraction']:.1%} | {r['fraction_after_warmup']:.1%} | {r['steps_per_episode']:.0f} |"
            )
        lines.append(
            f"\n(median of {SB3_RUNS - 1} runs after a first, uncounted one.  "
            "After warm-up: past SAC's `learning_starts` random steps; PPO has no warm-up.  vec env: `DummyVecEnv` "
            "of single envs, or `native`, the batched env through `agents.vec_env.NativeVecEnv`, which "
            "`agents.train` uses when `n_envs > 1`.)"
        )
    lines += ["", "## 5. First steps in a fresh process (s): JIT compile vs numba cache", ""]
    lines += ["| cache | single env steps 1, 2, 3 | vector env (256) steps 1, 2, 3 |", "|---|---|---|"]
    note = "(the vector env's first two steps run the serial kernel, its third the first threaded call)"
    for label, t in res["jit"].items():
        lines.append(
            f"| {label} | {', '.join(f'{x:.3g}' for x in t['single'])} | {', '.join(f'{x:.3g}' for x in t['vector256'])} |"
        )
    lines += ["", note]
    if res.get("training"):
        from experiments import train_bench

        lines += ["", train_bench.report([train_bench.RaceResult(**r) for r in res["training"]])]
    lines += ["", "## Targets (of issue 4; informational: a benchmark, not a test)", ""]
    for name, ok, measured in res["checks"]:
        lines.append(f"- [{'PASS' if ok else 'MISS'}] {name}: {measured}")
    return "\n".join(lines) + "\n"


def checks(res: dict[str, Any]) -> list[tuple[str, bool, str]]:
    """The issue's targets against the measured medians."""
    out = []
    single = {r["case"]: r for r in res["single"]["rows"]}
    r = single["GravityCompensation-v0 hold"]["ratio_to_pendulum"]
    out.append((f"single env / Pendulum-v1 >= {TARGET_SINGLE} (hold)", r >= TARGET_SINGLE, f"{r:.2f}"))
    r = single["GravityCompensation-v0 random"]["ratio_to_pendulum"]
    out.append((f"single env / Pendulum-v1 >= {TARGET_SINGLE} (random commands: reset-bound)", r >= TARGET_SINGLE, f"{r:.2f}"))
    vec = {row["num_envs"]: row for row in res["vector"]["rows"]}
    if 1024 in vec:
        r = vec[1024]["hold_ratio"]
        out.append((f"vector env / CartPoleVectorEnv >= {TARGET_VECTOR} at 1024 (hold)", r >= TARGET_VECTOR, f"{r:.3f}"))
        r = vec[1024]["random_ratio"]
        name = f"vector env / CartPoleVectorEnv >= {TARGET_VECTOR} at 1024 (random: reset-bound)"
        out.append((name, r >= TARGET_VECTOR, f"{r:.3f}"))
    for row in res.get("sb3") or []:
        f = row["fraction_after_warmup"]
        vec_env = row.get("vec_env", "DummyVecEnv")
        name = f"{row['algo']} on {row['env']} ({vec_env}): time in env < {TARGET_ENV_FRACTION:.0%}"
        notes = []
        if row["steps_per_episode"] < 100:
            notes.append(f"reset-bound: {row['steps_per_episode']:.0f} steps per episode")
        if row["algo"] == "ppo" and vec_env == "DummyVecEnv":
            notes.append("agents.train runs PPO on the native vector env")
        out.append((name + (f" ({'; '.join(notes)})" if notes else ""), f < TARGET_ENV_FRACTION, f"{f:.1%}"))
    return out


def scaling_plot(res: dict[str, Any], path: Path) -> None:
    """us per env-step against substeps, one line per number of envs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = res["scaling"]["us_per_env_step"]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    sizes = sorted({int(k) for row in table.values() for k in row})
    for num in sizes:
        xs = [int(n) for n, row in table.items() if str(num) in row]
        ys = [row[str(num)] for row in table.values() if str(num) in row]
        ax.plot(xs, ys, "o-", label=f"{num} envs")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("substeps per control step")
    ax.set_ylabel("us per env-step")
    ax.set_title("gc-env vector env cost")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(args: Args) -> dict[str, Any]:
    """All sections; writes bench.md, bench.json and scaling.png into ``args.out``."""
    if args.quick:
        args.repeats = 1
    if args.repeats < 1:
        raise ValueError(f"--repeats {args.repeats} must be at least 1")
    if any(n < 1 for n in args.sizes):
        raise ValueError(f"--sizes {args.sizes} must be positive")
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    res: dict[str, Any] = {"args": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(args).items()}}
    res["load_before"] = os.getloadavg()[0]
    start = time.perf_counter()
    n_single = SINGLE_ROUNDS * args.repeats * (5 if RESIDUAL_ENV_ID in gym.registry else 3)
    n_vector = args.repeats * 3 * len(args.sizes)
    n_scaling = len(SUBSTEPS) * len(args.sizes) + 1
    n_sb3 = 0 if args.skip_sb3 else len(SB3_CASES) * (2 if RESIDUAL_ENV_ID in gym.registry else 1)
    with tqdm(total=n_single + n_vector + n_scaling + n_sb3 + 2, desc="bench", unit="run") as bar:
        res["single"] = bench_single(args, bar, rng)
        res["vector"] = bench_vector(args, bar, rng)
        res["scaling"] = bench_scaling(args, bar)
        res["sb3"] = None if args.skip_sb3 else bench_sb3(args, bar)
        res["jit"] = bench_jit(bar)
    if args.train:  # after the speed sections: its runs take minutes each
        from experiments import train_bench

        res["training"] = [r.__dict__ for r in train_bench.run(list(args.train_seeds))]
    res["wall_s"] = time.perf_counter() - start
    res["load_after"] = os.getloadavg()[0]
    res["machine"] = machine()
    res["checks"] = checks(res)
    (args.out / "bench.json").write_text(json.dumps(res, indent=2, default=float))
    (args.out / "bench.md").write_text(report(res))
    scaling_plot(res, args.out / "scaling.png")
    return res


def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(
        prog="python -m experiments.bench",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", type=Path, default=Args.out, help="output folder (default %(default)s)")
    parser.add_argument("--quick", action="store_true", help="smoke run: one repeat, short measurements")
    parser.add_argument("--repeats", type=int, default=Args.repeats, help="runs per figure (default %(default)s)")
    parser.add_argument("--seed", type=int, default=Args.seed, help="env seed (default %(default)s)")
    parser.add_argument("--skip-sb3", action="store_true", help="leave out the SB3 training measurement")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(VECTOR_SIZES), help="vector env sizes (default 1 64 1024)")
    parser.add_argument(
        "--train", action="store_true",
        help="also time training to its first validation win, shipped vs recommended configuration (long; default off)",
    )  # fmt: skip
    parser.add_argument("--train-seeds", type=int, nargs="+", default=[0], help="seeds of --train (default 0)")
    parser.add_argument(
        "--install-extra", default=None, metavar="EXTRA",
        help="instead: what pip installing the project's extra EXTRA (e.g. jax) adds, its size and time, into "
        "results/install/ (needs the package index; default: not)",
    )  # fmt: skip
    ns = parser.parse_args(argv)
    return Args(out=ns.out, quick=ns.quick, repeats=ns.repeats, seed=ns.seed, skip_sb3=ns.skip_sb3, sizes=tuple(ns.sizes),
                train=ns.train, train_seeds=tuple(ns.train_seeds), install_extra=ns.install_extra)  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.install_extra is not None:
        from experiments import install_bench

        print(install_bench.run(args.install_extra, Path("results/install")))
        return 0
    res = run(args)
    print()
    print(report(res))
    print(f"wrote {args.out}/bench.md, bench.json, scaling.png")
    return 0


if __name__ == "__main__":
    from gc_env.cli import run_cli

    sys.exit(run_cli(main))
