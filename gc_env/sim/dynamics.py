"""The plant's equations, written once, on a batch axis: one compiled kernel serves the single and the vector env.

Bodies and signs (Table 1 of the paper, generalised to an elastic cable):

* payload ``m1`` at height ``z`` (up positive), force balance ``m1 z'' = T1 + S + F - m1 g`` where ``T1`` is the
  payload cable tension, ``F`` the external (robot) force and ``S`` the static support (truss share and the
  target-gravity weight, see :mod:`gc_env.sim.scenarios`);
* pulley angle ``theta`` (payload up positive), ``J theta'' = Gamma + R (T2 - T1) - D theta' - friction``;
* counterweight ``m2`` displaced ``y`` downward, ``m2 y'' = m2 g - T2``.

``cable_model="rigid"`` imposes ``z = y = R theta`` and reduces to the paper's three equations exactly.
``cable_model="elastic"`` makes each cable segment a spring of stiffness ``EA / L`` at its current length
(``L1 = L1_0 - z``, ``L2 = L2_0 + y``), with material damping ``c = loss_time * EA / L``.  The spring forces derive
from the strain energy ``EA e^2 / (2 L)``, so the undamped, frictionless plant conserves energy exactly (up to the
integrator); the length dependence adds a force ``EA e^2 / (2 L^2)``, second order in the strain.  A cable only pulls.

Integration: semi-implicit (symplectic) Euler with ``substeps`` substeps per control period, the external force
and the motor command held over each substep; the motor follows its command through a first-order lag.
"""

from __future__ import annotations

import math

import numpy as np

from gc_env._jit import njit, prange
from gc_env.sim.friction import pulley_velocity_update
from gc_env.sim.params import PlantParams

__all__ = [
    "INFO_KEYS",
    "OBS_SIZE",
    "PARAM_SIZE",
    "STATE_SIZE",
    "TERMINATION_REASONS",
    "initial_state",
    "pack_params",
    "step_batch",
    "step_batch_parallel",
]

# --- state layout (float64) ---
S_Z, S_VZ, S_TH, S_W, S_Y, S_VY = 0, 1, 2, 3, 4, 5  # payload, pulley, counterweight
S_TAU = 6  # torque-servo output (after its lag), N m
S_PENDING = 7  # command (in [-1, 1]) issued last step, applied during the next one: the one-sample delay
S_ZI, S_VI = 8, 9  # ideal body
S_COUNTS = 10  # encoder counts at the last sample
S_TH0 = 11  # encoder zero (angle at reset)
S_TIME = 12
S_ACC, S_T1, S_T2, S_TF, S_AI, S_F, S_TREF, S_SUPPORT = 13, 14, 15, 16, 17, 18, 19, 20
S_GAMMA = 21  # motor torque reaching the pulley (zero without power), N m
STATE_SIZE = 22

# --- parameter layout (float64), filled by pack_params ---
(
    P_M1, P_M2, P_J, P_D, P_R, P_G, P_TS, P_TC, P_WS, P_RIGID, P_EA, P_L1, P_L2, P_LOSS,
    P_TMAX, P_TAU_E, P_OFFSET, P_GG, P_GO, P_GN, P_LSB, P_ADC, P_ENC, P_FS, P_NSUB, P_STROKE,
) = range(26)  # fmt: skip
PARAM_SIZE = 26

# --- reward weights layout ---
W_ACC, W_VEL, W_POS, W_EFFORT, W_SACC, W_SVEL, W_SPOS, W_TERM = range(8)
WEIGHT_SIZE = 8

OBS_SIZE = 5
#: the velocity estimate saturates here (m/s), as a decoder's rate register would
VELOCITY_LIMIT = 20.0

#: info keys filled from the state after every step, in order (their state slots: ``_INFO_SLOTS``).
INFO_KEYS = (
    "tension",
    "tension_reference",
    "payload_acc",
    "payload_vel",
    "payload_pos",
    "ideal_acc",
    "ideal_vel",
    "ideal_pos",
    "external_force",
    "motor_torque",
    "counterweight_tension",
    "friction_torque",
    "pulley_velocity",
    "support_force",
)
_INFO_SLOTS = (S_T1, S_TREF, S_ACC, S_VZ, S_Z, S_AI, S_VI, S_ZI, S_F, S_GAMMA, S_T2, S_TF, S_W, S_SUPPORT)

#: termination codes returned by the kernel (0 = running).
TERMINATION_REASONS = {1: "cable_slack", 2: "end_stop", 3: "non_finite"}


def pack_params(p: PlantParams) -> np.ndarray:
    """PlantParams -> the kernel's float64 parameter row."""
    row = np.empty(PARAM_SIZE)
    row[P_M1] = p.payload_mass
    row[P_M2] = p.counterweight_mass
    row[P_J] = p.pulley_inertia
    row[P_D] = p.pulley_damping
    row[P_R] = p.pulley_radius
    row[P_G] = p.gravity
    row[P_TS] = p.static_friction
    row[P_TC] = p.coulomb_friction
    row[P_WS] = p.stribeck_velocity
    row[P_RIGID] = 1.0 if p.cable_model == "rigid" else 0.0
    row[P_EA] = p.cable_axial_stiffness
    row[P_L1] = p.payload_cable_length
    row[P_L2] = p.counterweight_cable_length
    row[P_LOSS] = p.cable_loss_time
    row[P_TMAX] = p.max_torque
    row[P_TAU_E] = p.motor_time_constant
    row[P_OFFSET] = p.servo_offset
    row[P_GG] = p.gauge_gain
    row[P_GO] = p.gauge_offset
    row[P_GN] = p.gauge_noise
    row[P_LSB] = p.adc_lsb
    row[P_ADC] = p.adc_range
    row[P_ENC] = p.encoder_resolution
    row[P_FS] = p.sample_rate
    row[P_NSUB] = p.substeps
    row[P_STROKE] = p.half_stroke
    return row


def static_stretch(tension: float, axial_stiffness: float, length: float) -> float:
    """Stretch of a segment holding ``tension`` at rest: solves ``EA (e/L - e^2 / (2 L^2)) = T`` exactly."""
    ratio = 2.0 * tension / axial_stiffness
    if ratio >= 1.0:
        raise ValueError(f"tension {tension:.3g} N is beyond what a cable of EA={axial_stiffness:.3g} N can hold")
    return length * (1.0 - math.sqrt(1.0 - ratio))


def initial_state(p: PlantParams, z0: float, support: float, force: float, command: float) -> np.ndarray:
    """The plant at rest at height ``z0`` (m) with cables in static equilibrium and the motor holding ``command``
    (in [-1, 1]) as both its applied and its pending command.  The pulley's residual torque is carried by static
    friction (a start at rest that friction cannot hold is simply the start of the motion)."""
    s = np.zeros(STATE_SIZE)
    g = p.gravity
    t1 = p.payload_mass * g - support - force
    t2 = p.counterweight_mass * g
    if p.cable_model == "rigid":
        theta = z0 / p.pulley_radius
        y = z0
    else:
        e1 = static_stretch(max(t1, 0.0), p.cable_axial_stiffness, p.payload_cable_length - z0)
        # the counterweight segment's length depends on its own stretch: L2 = L2_0 + y, y = z0 + e1 + e2, and the
        # strain u = e2 / L2 is fixed by the tension, so e2 = u (L2_0 + z0 + e1) / (1 - u)
        u2 = static_stretch(t2, p.cable_axial_stiffness, 1.0)
        e2 = u2 * (p.counterweight_cable_length + z0 + e1) / (1.0 - u2)
        theta = (z0 + e1) / p.pulley_radius
        y = z0 + e1 + e2
    s[S_Z] = z0
    s[S_TH] = theta
    s[S_Y] = y
    cmd = min(max(command, -1.0), 1.0)
    s[S_PENDING] = cmd
    s[S_TAU] = min(max(cmd * p.max_torque + p.servo_offset, -p.max_torque), p.max_torque)
    s[S_GAMMA] = s[S_TAU]
    s[S_ZI] = z0
    s[S_TH0] = theta
    s[S_T1] = t1
    s[S_T2] = t2
    s[S_F] = force
    s[S_SUPPORT] = support
    s[S_TREF] = p.payload_mass * g - support
    return s


@njit()
def gauge_reading(volts: float, p: np.ndarray) -> float:
    """Tension (N) the controller reads for a strain-gauge output of ``volts``: 12-bit A/D, then calibration."""
    lsb = p[P_LSB]
    levels = round(2.0 * p[P_ADC] / lsb)
    code = math.floor((volts + p[P_ADC]) / lsb)
    code = min(max(code, 0.0), levels - 1.0)
    return (-p[P_ADC] + (code + 0.5) * lsb - p[P_GO]) / p[P_GG]


@njit()
def sense(s: np.ndarray, p: np.ndarray, noise: float, obs: np.ndarray) -> None:
    """Sample the sensors into ``obs``: strain gauge through the A/D, encoder counts and their first difference."""
    obs[0] = gauge_reading(p[P_GG] * s[S_T1] + p[P_GO] + p[P_GN] * noise, p)
    obs[1] = s[S_TREF]
    counts = math.floor((s[S_TH] - s[S_TH0]) / p[P_ENC])
    obs[2] = counts * p[P_ENC] * p[P_R]
    obs[3] = min(max((counts - s[S_COUNTS]) * p[P_ENC] * p[P_R] * p[P_FS], -VELOCITY_LIMIT), VELOCITY_LIMIT)
    s[S_COUNTS] = counts
    obs[4] = s[S_PENDING]


@njit()
def _reward(s: np.ndarray, w: np.ndarray, command: float) -> float:
    """Negative bounded weighted state deviation from the ideal body plus effort: -c / (1 + c) (see gc_env.sim.reward)."""
    ea = (s[S_ACC] - s[S_AI]) / w[W_SACC]
    ev = (s[S_VZ] - s[S_VI]) / w[W_SVEL]
    ep = (s[S_Z] - s[S_ZI]) / w[W_SPOS]
    cost = w[W_ACC] * ea * ea + w[W_VEL] * ev * ev + w[W_POS] * ep * ep + w[W_EFFORT] * command * command
    return -cost / (1.0 + cost)


@njit()
def _step_one(
    s: np.ndarray,
    p: np.ndarray,
    w: np.ndarray,
    action: float,
    force: np.ndarray,
    support: np.ndarray,
    motor_gain: np.ndarray,
    noise: float,
    obs: np.ndarray,
) -> tuple[float, int]:
    """One control period of one plant. Mutates ``s`` and ``obs``; returns (reward, termination code)."""
    m1, m2, J, D, R, g = p[P_M1], p[P_M2], p[P_J], p[P_D], p[P_R], p[P_G]
    ts, tc, ws = p[P_TS], p[P_TC], p[P_WS]
    tmax = p[P_TMAX]
    n = int(p[P_NSUB])
    h = 1.0 / (p[P_FS] * n)
    lag = 1.0 - math.exp(-h / p[P_TAU_E]) if p[P_TAU_E] > 0.0 else 1.0
    # the command issued last step is applied now (one sample of delay); this step's command waits
    applied = s[S_PENDING]
    target = min(max(applied * tmax + p[P_OFFSET], -tmax), tmax)
    cmd = min(max(action, -1.0), 1.0)
    s[S_PENDING] = cmd
    rigid = p[P_RIGID] > 0.5
    slack = False
    z, vz, th, om, y, vy, tau = s[S_Z], s[S_VZ], s[S_TH], s[S_W], s[S_Y], s[S_VY], s[S_TAU]
    zi, vi = s[S_ZI], s[S_VI]
    az = 0.0
    t1 = s[S_T1]
    t2 = s[S_T2]
    tf = 0.0
    gamma = 0.0
    ai = 0.0
    f = 0.0
    sup = 0.0
    for k in range(n):
        f = force[k]
        sup = support[k]
        tau += (target - tau) * lag
        gamma = tau * motor_gain[k]
        if rigid:
            inertia = J + R * R * (m1 + m2)
            torque = gamma + R * ((m2 - m1) * g + f + sup)
            om_new, tf = pulley_velocity_update(om, torque, inertia, D, ts, tc, ws, h)
            az = R * (om_new - om) / h
            om = om_new
            th += h * om
            t1 = m1 * (g + az) - f - sup
            t2 = m2 * (g - az)
            if t1 < 0.0 or t2 < 0.0:
                slack = True
                t1 = max(t1, 0.0)  # a cable cannot push: report the slack cable's tension as zero
                t2 = max(t2, 0.0)
            z = R * th
            y = z
            vz = R * om
            vy = vz
        else:
            ea, l1_0, l2_0, loss = p[P_EA], p[P_L1], p[P_L2], p[P_LOSS]
            l1 = l1_0 - z
            l2 = l2_0 + y
            e1 = R * th - z
            e2 = y - R * th
            if e1 > 0.0:
                k1 = ea / l1
                t1 = max(k1 * e1 + loss * k1 * (R * om - vz), 0.0)
                c1 = 0.5 * ea * e1 * e1 / (l1 * l1)
            else:
                t1 = 0.0
                c1 = 0.0
                slack = True
            if e2 > 0.0:
                k2 = ea / l2
                t2 = max(k2 * e2 + loss * k2 * (vy - R * om), 0.0)
                c2 = 0.5 * ea * e2 * e2 / (l2 * l2)
            else:
                t2 = 0.0
                c2 = 0.0
                slack = True
            om, tf = pulley_velocity_update(om, gamma + R * (t2 - t1), J, D, ts, tc, ws, h)
            # the force each segment exerts on its end body (the strain gauge at the payload reads this one)
            t1 = max(t1 - c1, 0.0)
            t2 = max(t2 - c2, 0.0)
            az = (t1 + sup + f) / m1 - g
            ay = g - t2 / m2
            vz += h * az
            vy += h * ay
            z += h * vz
            y += h * vy
            th += h * om
        # the ideal body: same external force, weightless (the target weight is carried by the support)
        ai = f / m1
        zi += h * vi + 0.5 * ai * h * h
        vi += h * ai
    s[S_Z], s[S_VZ], s[S_TH], s[S_W], s[S_Y], s[S_VY], s[S_TAU] = z, vz, th, om, y, vy, tau
    s[S_ZI], s[S_VI] = zi, vi
    s[S_ACC], s[S_T1], s[S_T2], s[S_TF], s[S_AI], s[S_F] = az, t1, t2, tf + D * om, ai, f
    s[S_SUPPORT] = sup
    s[S_TREF] = m1 * g - sup
    s[S_GAMMA] = gamma
    s[S_TIME] += n * h
    sense(s, p, noise, obs)
    reward = _reward(s, w, cmd)
    code = 0
    if slack:
        code = 1
    elif abs(z) > p[P_STROKE]:
        code = 2
    finite = True
    for i in range(s.shape[0]):
        if not math.isfinite(s[i]):
            finite = False
    if not finite:
        code = 3
    if code != 0:  # ending early must never pay: the worst reward (-1) for each step of the episode left
        reward -= max(w[W_TERM] - s[S_TIME], 0.0) * p[P_FS]
    return reward, code



@njit()
def step_batch(
    state: np.ndarray,
    params: np.ndarray,
    weights: np.ndarray,
    action: np.ndarray,
    force: np.ndarray,
    support: np.ndarray,
    motor_gain: np.ndarray,
    noise: np.ndarray,
    cursor: np.ndarray,
    obs: np.ndarray,
    reward: np.ndarray,
    code: np.ndarray,
) -> None:
    """Advance every plant of the batch by one control period (serial loop: best for small batches).

    Inputs are read from per-plant blocks of precomputed signals at each plant's ``cursor`` (then advanced):
    state (B, STATE_SIZE), params (B, PARAM_SIZE), weights (WEIGHT_SIZE,), action (B,),
    force / support / motor_gain (B, block, substeps), noise (B, block), cursor (B,) int64;
    outputs obs (B, OBS_SIZE), reward (B,), code (B,) int64.
    """
    for b in range(state.shape[0]):
        c = cursor[b]
        r, k = _step_one(
            state[b], params[b], weights, action[b], force[b, c], support[b, c], motor_gain[b, c], noise[b, c], obs[b]
        )
        cursor[b] = c + 1
        reward[b] = r
        code[b] = k


@njit(parallel=True)
def step_batch_parallel(
    state: np.ndarray,
    params: np.ndarray,
    weights: np.ndarray,
    action: np.ndarray,
    force: np.ndarray,
    support: np.ndarray,
    motor_gain: np.ndarray,
    noise: np.ndarray,
    cursor: np.ndarray,
    obs: np.ndarray,
    reward: np.ndarray,
    code: np.ndarray,
) -> None:
    """``step_batch`` with the batch spread over threads (large batches).

    The loop is spelled out twice on purpose: numba fixes ``parallel`` per compiled function, and one Python function
    compiled under both flags would share one on-disk cache entry.  The physics lives once, in ``_step_one``.
    """
    for b in prange(state.shape[0]):
        c = cursor[b]
        r, k = _step_one(
            state[b], params[b], weights, action[b], force[b, c], support[b, c], motor_gain[b, c], noise[b, c], obs[b]
        )
        cursor[b] = c + 1
        reward[b] = r
        code[b] = k
