"""A batch of simulated rigs: episode set-up, precomputed scenario signals and the kernel call.

Both :class:`gc_env.GravityCompensationEnv` (a batch of one) and :class:`gc_env.GravityCompensationVectorEnv`
drive their plants through this class, so they run the same code on the same random streams: plant ``b`` of a
vector env seeded ``s`` reproduces a single env seeded ``s + b`` exactly.
"""

from __future__ import annotations

import math
import operator
import statistics
import time
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from gc_env._jit import njit
from gc_env.sim import dynamics as dyn
from gc_env.sim.params import PlantParams, Randomization
from gc_env.sim.reward import RewardWeights
from gc_env.sim.scenarios import Profile, Scenario, SensorFault, _MotionForce, _ones, _zeros, segment_force_blocks

__all__ = ["BLOCK", "PlantBatch"]

#: control steps of scenario signals and noise precomputed at a time, per plant
BLOCK = 256

#: batches at least this large may use the multi-threaded kernel (when it is the faster one, see _FasterKernel)
PARALLEL_THRESHOLD = 256

#: the observation entries that are sensor readings (gauge, encoder position, encoder velocity), which
#: PlantParams.sensing_delay delays
SENSED = np.array([0, 2, 3])
#: the longest sensing delay, samples (PlantParams.sensing_delay's upper bound)
MAX_DELAY = 10

#: the INFO_KEYS entries of a state row given as a list
_info_values = operator.itemgetter(*dyn._INFO_SLOTS)


@njit()
def _write_constant(rows: np.ndarray, plants: np.ndarray, values: np.ndarray) -> None:
    """``rows[:, plants[i], :] = values[i]`` on a step-major block (BLOCK, B, n), without the fancy-indexing
    copy numpy makes (x5 faster for a whole batch)."""
    for k in range(rows.shape[0]):
        for i in range(plants.size):
            rows[k, plants[i], :] = values[i]


class _FasterKernel:
    """Steps a large batch with whichever of the serial and the threaded kernel is currently the faster.

    Threads pay off on idle cores (x2 at 1024 rigs on 2 cores), but when other processes load the cores (a sweep of
    runs, a training job next door) OpenMP's spin-waiting barrier waits for descheduled threads and the threaded
    kernel turns many times slower than the serial loop (x20 measured on 2 cores).  Both compute exactly the same
    numbers, so only the time changes.  Timings are noisy upwards (an interrupt, a page fault), so the kernel in use
    is judged by the median of its last ``WINDOW`` calls, and the other one by the fastest of up to
    ``PROBE_CALLS`` probe calls, made every ``PROBE_EVERY`` calls, or at once when the kernel in use has turned
    clearly slower than the other was.  A probe stops at a call clearly slower than the kernel in use.  The first
    call of each kernel (cache load, thread start-up) and the first call of each probe (idle OpenMP threads wake
    up from sleep) are not timed."""

    PROBE_EVERY = 500
    PROBE_CALLS = 3
    WINDOW = 5
    #: switch only to a kernel at least this much faster (hysteresis against noise)
    SWITCH = 0.9
    #: a probe call (or the kernel in use) this much slower than the other's estimate is "clearly slower"
    SLOWER = 1.5

    def __init__(self) -> None:
        self._kernels = (dyn.step_batch, dyn.step_batch_parallel)
        self._recent: tuple[deque[float], deque[float]] = (deque(maxlen=self.WINDOW), deque(maxlen=self.WINDOW))
        self._estimate = [math.inf, math.inf]  # seconds per call when last judged
        self._warm = [False, False]
        self._best = 0
        self._since_probe = 0
        self._probe_left = 0
        self._waking = False  # the next call is a probe's first: idle threads wake up (not timed)

    def _median(self, k: int) -> float:
        # statistics.median (as np.median, the mean of the middle two of an even count) at 1/20 of np.median's
        # cost on 5 numbers: it runs at every step
        return statistics.median(self._recent[k]) if self._recent[k] else math.inf

    def __call__(self, *args: Any) -> None:
        best, other = self._best, 1 - self._best
        if self._probe_left == 0 and len(self._recent[best]) >= self.PROBE_CALLS:
            due = self._since_probe >= self.PROBE_EVERY or not self._warm[other]
            if due or self._median(best) > self.SLOWER * self._estimate[other]:
                self._probe_left = self.PROBE_CALLS
                self._recent[other].clear()
                self._waking = True
        k = other if self._probe_left else best
        start = time.perf_counter()
        self._kernels[k](*args)
        elapsed = time.perf_counter() - start
        if not self._warm[k] or (k == other and self._waking):  # loading, or threads waking up from sleep
            self._warm[k] = True
            self._waking = False
            return
        self._recent[k].append(elapsed)
        if k == best:
            self._since_probe += 1
            return
        self._probe_left -= 1
        if elapsed > self.SLOWER * self._median(best):  # clearly slower: no need for more calls
            self._probe_left = 0
        if self._probe_left == 0:
            self._since_probe = 0
            self._estimate[other] = min(self._recent[other])
            if self._estimate[other] < self.SWITCH * self._median(best):
                self._estimate[best] = self._median(best)
                self._best = other


class PlantBatch:
    """``num`` rigs sharing nominal parameters and reward weights.  ``target_gravity``: one for every rig, or an
    array with one per rig; ``true_params``: the simulated plant of every rig, or a list with one per rig (an
    evaluation batch of different rigs, e.g. a suite's cases on earth and under lunar gravity in one batch)."""

    def __init__(
        self,
        num: int,
        params: PlantParams,
        *,
        target_gravity: float | np.ndarray,
        reward_weights: RewardWeights | Mapping[str, float] | None,
        randomization: Randomization | None,
        initial_position: float | None,
        true_params: PlantParams | list[PlantParams] | None = None,
    ) -> None:
        # checked here too, so the single and the vector env reject the same inputs with the same messages
        if randomization is not None and not isinstance(randomization, Randomization):
            raise ValueError(f"randomization={randomization!r} must be a gc_env.Randomization or None")
        reward_weights = RewardWeights.coerce(reward_weights)
        if initial_position is not None and (
            isinstance(initial_position, bool)
            or not isinstance(initial_position, (int, float, np.integer, np.floating))
            or not abs(initial_position) < params.half_stroke
        ):
            raise ValueError(
                f"initial_position={initial_position!r} must be a number in (-{params.half_stroke}, {params.half_stroke}) m "
                f"(inside the end stops) or None"
            )
        per_rig = np.ndim(target_gravity) > 0
        gravities = np.asarray(target_gravity, dtype=np.float64).reshape(-1)
        if per_rig and gravities.shape != (num,):
            raise ValueError(f"target_gravity has {gravities.size} values for {num} rigs: give one, or one per rig")
        for g in gravities.tolist():
            if not g < params.gravity:
                raise ValueError(
                    f"target_gravity={g!r} m/s^2 must be below the plant's gravity={params.gravity!r} m/s^2 "
                    f"(the cable must still carry part of the weight)"
                )
        self.num = num
        self.nominal = params
        self.target_gravity = gravities.copy() if per_rig else target_gravity
        #: each rig's target gravity, m/s^2 (Python floats: the support is computed as with a single number)
        self.gravities: list[float] = gravities.tolist() if per_rig else [float(target_gravity)] * num
        self.randomization = randomization
        if isinstance(true_params, list) and len(true_params) != num:
            raise ValueError(f"true_params has {len(true_params)} plants for {num} rigs: give one per rig")
        self.true_params = true_params
        self.initial_position = initial_position
        self.reward_weights = reward_weights
        self.weights = reward_weights.as_array()
        n = params.substeps
        self.dt_sub = params.sample_period / n
        self._offsets = np.arange(BLOCK * n) * self.dt_sub  # substep times within a block, s
        self.state = np.zeros((num, dyn.STATE_SIZE))
        self.params = np.tile(dyn.pack_params(params), (num, 1))
        # The signal blocks, indexed [plant, step, substep], are stored step-major: at each step the kernel reads
        # every plant's next samples from one contiguous stretch of memory instead of one page per plant (28% off
        # the threaded kernel's time at 1024 plants).
        self._force_rows = np.zeros((BLOCK, num, n))
        self.force = self._force_rows.transpose(1, 0, 2)
        self._support_rows = np.zeros((BLOCK, num, n))
        self.support = self._support_rows.transpose(1, 0, 2)
        self._gain_rows = np.ones((BLOCK, num, n))
        self.gain = self._gain_rows.transpose(1, 0, 2)
        self.noise = np.zeros((BLOCK, num)).T
        self.cursor = np.zeros(num, dtype=np.int64)
        self.block_start = np.zeros(num)
        self.obs = np.zeros((num, dyn.OBS_SIZE))
        self.reward = np.zeros(num)
        self.code = np.zeros(num, dtype=np.int64)
        self.episode_params: list[PlantParams] = [params] * num
        self.profiles: list[Profile] = [Profile()] * num
        self.rngs: list[np.random.Generator | None] = [None] * num
        self._faulty = np.zeros(num, dtype=bool)
        self._fault_hold = np.zeros(num)
        self._prev_counts = np.zeros(num)  # encoder counts before the step (faulty plants only)
        self._loaded = np.zeros(num, dtype=bool)  # plants whose payload picks up a load (scenarios.Overload)
        self._any_faulty = self._any_loaded = False  # any of the above (kept at every reset: read at every step)
        self._extra_mass = np.zeros((num, BLOCK))  # the load at each step of the block, kg
        self._own_mass = np.zeros(num)  # the payload's own mass, kg
        self._kernel = _FasterKernel() if num >= PARALLEL_THRESHOLD else dyn.step_batch
        # the extra sensing delay (PlantParams.sensing_delay): the readings of the last MAX_DELAY + 1 samples, newest
        # at index 0 (rigs with no delay skip it)
        self._delay = np.zeros(num, dtype=np.int64)
        self._readings = np.zeros((num, MAX_DELAY + 1, len(SENSED)))
        self._any_delayed = False

    # --- episodes ---

    def reset_plant(self, b: int, rng: np.random.Generator, scenario: Scenario) -> None:
        """Start plant ``b``'s episode: draw its parameters (if randomised), realise the scenario, settle at rest."""
        self.reset_plants([b], [rng], [scenario])

    def reset_plants(self, plants: list[int], rngs: list[np.random.Generator], scenarios: list[Scenario]) -> None:
        """:meth:`reset_plant` for several plants, with one batched precomputation of their signals.  Each plant
        draws from its own generator in the same order as alone, so the result is the same."""
        try:
            self._reset_plants(plants, rngs, scenarios)
        finally:  # even after a bad argument: the flags must describe the plants as they are
            self._any_faulty = bool(self._faulty.any())
            self._any_loaded = bool(self._loaded.any())
            self._any_delayed = bool(self._delay.any())

    def _reset_plants(self, plants: list[int], rngs: list[np.random.Generator], scenarios: list[Scenario]) -> None:
        for b, rng, scenario in zip(plants, rngs, scenarios, strict=True):
            if isinstance(self.true_params, list):
                p = self.true_params[b]
            elif self.true_params is not None:
                p = self.true_params
            elif self.randomization is not None:
                p = self.randomization.sample(self.nominal, rng)
            else:
                p = self.nominal
            profile = scenario.realize(rng, p)
            self.episode_params[b] = p
            self.profiles[b] = profile
            self.rngs[b] = rng
            self.params[b] = dyn.pack_params(p)
            self.block_start[b] = 0.0
            self._loaded[b] = profile.extra_mass is not None
            self._own_mass[b] = p.payload_mass
        self._fill_many(np.asarray(plants, dtype=np.int64))
        command = self.nominal.imbalance_torque / self.nominal.max_torque
        for b in plants:
            p = self.episode_params[b]
            profile = self.profiles[b]
            rng = self.rngs[b]
            z0 = self.initial_position if self.initial_position is not None else profile.initial_position
            z0 = 0.0 if z0 is None else float(z0)
            if not abs(z0) < p.half_stroke:
                raise ValueError(f"initial_position={z0!r} m must lie inside the workspace +/-{p.half_stroke} m")
            start = p
            if self._loaded[b] and self._extra_mass[b, 0] > 0.0:  # loaded from t = 0: settle with the load on
                start = p.replace(payload_mass=p.payload_mass + float(self._extra_mass[b, 0]))
                self.params[b, dyn.P_M1] = start.payload_mass
            self.state[b] = dyn.initial_state(start, z0, self.support[b, 0, 0], self.force[b, 0, 0], command)
            self._faulty[b] = bool(profile.sensor_faults)
            # the first sample: the sensors at rest, before any step
            dyn.sense(self.state[b], self.params[b], float(rng.standard_normal()), self.obs[b])
            # a stuck gauge holds the last good reading: never a stale one from the previous episode
            self._fault_hold[b] = self.obs[b, 0]
            if self._faulty[b]:
                self._prev_counts[b] = self.state[b, dyn.S_COUNTS]
                self._apply_faults(b)  # faults from t = 0 show in the first observation too
            self._delay[b] = p.sensing_delay
            self._readings[b] = self.obs[b, SENSED]  # at rest before the episode: every past reading is the first

    def _fill_many(self, plants: np.ndarray) -> None:
        """Precompute the next BLOCK control steps of the signals of ``plants`` (from their ``block_start``)."""
        n = self.force.shape[2]
        span = (BLOCK * n - 1) * self.dt_sub
        motion = []
        fresh: list[int] = []
        fresh_support: list[float] = []
        fresh_gain: list[int] = []
        for b in plants.tolist():
            profile = self.profiles[b]
            start = self.block_start[b]
            force = profile.force
            t = None
            if isinstance(force, _MotionForce):  # evaluated below, for all such plants at once
                force.ensure(start + span)
                motion.append(b)
            else:
                t = start + self._offsets
                self.force[b] = np.asarray(force(t), dtype=np.float64).reshape(BLOCK, n)
            constant_share = profile.share is _zeros
            constant_gain = profile.motor_gain is _ones
            if t is None and not (constant_share and constant_gain and profile.extra_mass is None):
                t = start + self._offsets
            p = self.episode_params[b]
            if not constant_share:
                share = np.asarray(profile.share(t), dtype=np.float64).reshape(BLOCK, n)
                self.support[b] = share * p.payload_mass * p.gravity + p.payload_mass * self.gravities[b]
            elif start == 0.0:  # a constant support is written once per episode (below, for all at once)
                fresh.append(b)
                fresh_support.append(p.payload_mass * self.gravities[b])
            if not constant_gain:
                self.gain[b] = np.asarray(profile.motor_gain(t), dtype=np.float64).reshape(BLOCK, n)
            elif start == 0.0:
                fresh_gain.append(b)
            if profile.extra_mass is not None:  # held over each control period, from its start
                self._extra_mass[b] = np.asarray(profile.extra_mass(t[::n]), dtype=np.float64)
        # whole-block constants, written step-major in one go (a plant's own block is a strided view)
        if fresh:
            _write_constant(self._support_rows, np.asarray(fresh, dtype=np.int64), np.asarray(fresh_support))
        if fresh_gain:
            _write_constant(self._gain_rows, np.asarray(fresh_gain, dtype=np.int64), np.ones(len(fresh_gain)))
        if motion:
            tables = [self.profiles[b].force.segments for b in motion]
            offsets = np.zeros(len(tables) + 1, dtype=np.int64)
            np.cumsum([len(s) for s in tables], out=offsets[1:])
            idx = np.array(motion, dtype=np.int64)
            table = tables[0] if len(tables) == 1 else np.concatenate(tables)
            segment_force_blocks(self.block_start[idx], self.dt_sub, table, offsets, idx, self._force_rows)
        if len(plants) == 1:
            b = int(plants[0])
            self.noise[b] = self.rngs[b].standard_normal(BLOCK)  # type: ignore[union-attr]
            self.cursor[b] = 0
            return
        noise = np.empty((len(plants), BLOCK))
        rngs = self.rngs
        for i, b in enumerate(plants.tolist()):
            rngs[b].standard_normal(out=noise[i])  # type: ignore[union-attr]
        self.noise[plants] = noise
        self.cursor[plants] = 0

    # --- stepping ---

    def step(self, action: np.ndarray) -> None:
        """Advance every plant one control period with commands ``action`` (B,), already validated."""
        if self.num == 1:
            if self._faulty[0]:
                self._prev_counts[0] = self.state[0, dyn.S_COUNTS]
            if self._loaded[0]:
                self.params[0, dyn.P_M1] = self._own_mass[0] + self._extra_mass[0, self.cursor[0]]
        else:
            faulty = self._any_faulty
            if faulty:
                self._prev_counts[self._faulty] = self.state[self._faulty, dyn.S_COUNTS]
            if self._any_loaded:
                for b in np.flatnonzero(self._loaded):
                    self.params[b, dyn.P_M1] = self._own_mass[b] + self._extra_mass[b, self.cursor[b]]
        self._kernel(
            self.state, self.params, self.weights, action, self.force, self.support, self.gain, self.noise,
            self.cursor, self.obs, self.reward, self.code,
        )  # fmt: skip
        if self.num == 1:
            if self.cursor[0] >= BLOCK:
                self._refill(0)
            if self._faulty[0]:
                self._apply_faults(0)
        else:
            full = self.cursor >= BLOCK
            if full.any():
                self._refill_many(np.flatnonzero(full))
            if faulty:
                for b in np.flatnonzero(self._faulty):
                    self._apply_faults(int(b))
        if self._any_delayed:
            self._delay_readings()

    def _delay_readings(self) -> None:
        """Hand the controller the readings of ``sensing_delay`` samples ago (the reference and its own pending
        command are not sensed: they stay current)."""
        self._readings[:, 1:] = self._readings[:, :-1]
        self._readings[:, 0] = self.obs[:, SENSED]
        rigs = np.flatnonzero(self._delay)
        self.obs[np.ix_(rigs, SENSED)] = self._readings[rigs, self._delay[rigs]]

    def _refill(self, b: int) -> None:
        self._refill_many(np.array([b]))

    def _refill_many(self, plants: np.ndarray) -> None:
        self.block_start[plants] += BLOCK * self.force.shape[2] * self.dt_sub
        self._fill_many(plants)

    def _apply_faults(self, b: int) -> None:
        """Sensor faults corrupt what the controller reads (never the plant)."""
        p = self.episode_params[b]
        s = self.state[b]
        t = s[dyn.S_TIME]
        obs = self.obs[b]
        rng = self.rngs[b]
        assert rng is not None
        fault: SensorFault
        for fault in self.profiles[b].sensor_faults:
            if t < fault.at:
                if fault.kind == "gauge_stuck":
                    self._fault_hold[b] = obs[0]
                continue
            if fault.kind == "gauge_stuck":
                obs[0] = self._fault_hold[b]
            elif fault.kind == "gauge_dropout":
                obs[0] = dyn.gauge_reading(0.0, self.params[b])
            elif fault.kind == "gauge_spikes":
                if rng.uniform() < fault.rate:
                    obs[0] += fault.magnitude * (1.0 if rng.uniform() < 0.5 else -1.0)
            elif fault.kind == "gauge_drift":
                obs[0] += fault.magnitude * (t - fault.at)
            elif fault.kind == "encoder_missed_counts" and rng.uniform() < fault.rate:
                res = p.encoder_resolution
                lost = s[dyn.S_COUNTS] - self._prev_counts[b]  # this sample's increment (obs[3] may be clipped)
                s[dyn.S_TH0] += lost * res
                s[dyn.S_COUNTS] -= lost
                obs[2] -= lost * res * p.pulley_radius
                obs[3] = 0.0

    def termination_reason(self, b: int) -> str | None:
        code = int(self.code[b])
        return dyn.TERMINATION_REASONS.get(code) if code else None

    def info(self, b: int) -> dict[str, float]:
        """The SI info dict of plant ``b`` (see ``gc_env.sim.dynamics.INFO_KEYS``)."""
        # the state's _INFO_SLOTS, without numpy's fancy indexing: built at every step of the env
        return dict(zip(dyn.INFO_KEYS, _info_values(self.state[b].tolist()), strict=True))
