"""The paper's controller plus active damping of the cable modes from the sensors: the paper's closing suggestion.

``torque = PaperController's torque + u_d``, with ``u_d = -kd H(z) T`` the lead-filtered rate of the raw tension
reading designed in :mod:`baselines.damping_design` (root loci of the PI + damping loop with the Butterworth filter
and the one-sample delay, across the stroke, 6 dB of gain margin on ``kd``).  It reads only the tension (``obs[0]``)
besides what the paper's controller reads, and the nominal parameters.  The damping torque is added outside the PI's
integral, the offset buffer and the fuzzy compensator: at rest the tension does not change and ``u_d`` is zero, so
the friction compensation and the offset adaptation see what they see in the paper's controller; with ``kd = 0`` the
command is the paper controller's exactly.

At rest the tension reading still moves by its noise and its A/D steps, and their differentiated rate would dither
the pulley: on a low-friction rig that dither breaks a resting payload free where the paper's controller holds it
still.  So the damping term has a rest gate (``rest_gate=True``, the default; the residual envs' gate,
``baselines.residual_env``): while the encoder has moved less than ``GATE_SPEED`` on average over the last ``GATE_WINDOW``
samples and the tension error ``|T_ref - T|`` has not exceeded ``GATE_TENSION`` for ``GATE_PERSIST`` samples
running, ``u_d`` is zero (the filter keeps running), so a resting, unforced payload sees the paper's command.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from baselines.residual_env import GATE_PERSIST, GATE_SPEED, GATE_TENSION, GATE_WINDOW, rest_gate_step
from gc_env._jit import njit

from .damping_design import DampingGains, default_damping, robust_default_damping
from .design import PIGains
from .paper import PaperController

__all__ = ["DESIGNS", "CableDampingController"]

#: the designs of the damping term a controller can be built with (``design=``)
DESIGNS = ("robust", "nominal")


class CableDampingController(PaperController):
    """:class:`PaperController` plus the cable damping term of the module docstring.

    Args:
        env: the env (its nominal ``params`` are read).
        damping: the damping term (:class:`baselines.DampingGains`); default the ``design``'s.
        design: ``"robust"`` (default): :func:`baselines.damping_design.robust_default_damping`, the lead and gain
            chosen to keep the loop stable, with 6 dB on ``kd`` and 2 samples of extra delay, on the rigs of the
            departure set where the paper's loop is (``baselines.margins.DEFAULT_DEPARTURES``); ``"nominal"``:
            :func:`baselines.damping_design.default_damping`, the root-locus design on the nominal model alone.
        gains: the PI gains; default the paper design's (:func:`baselines.design.default_gains`).
        **kwargs: :class:`PaperController`'s other arguments.
    """

    def __init__(
        self,
        env: gym.Env | Any,
        damping: DampingGains | None = None,
        *,
        gains: PIGains | None = None,
        rest_gate: bool = True,
        design: str = "robust",
        **kwargs: Any,
    ) -> None:
        if design not in DESIGNS:
            raise ValueError(f"design={design!r} must be one of {', '.join(map(repr, DESIGNS))}")
        if damping is not None and not isinstance(damping, DampingGains):
            raise ValueError(
                f"damping={damping!r} must be a baselines.DampingGains (e.g. DampingGains(kd=8e-5, lead_zero=0.1, "
                "lead_pole=-0.6)) or None for the design's"
            )
        if gains is not None and not isinstance(gains, PIGains):
            raise ValueError(f"gains={gains!r} must be a baselines.PIGains or None for the paper design's")
        if not isinstance(rest_gate, bool):
            raise ValueError(f"rest_gate={rest_gate!r} must be True or False")
        super().__init__(env, gains, **kwargs)
        self.design = design
        if damping is None:
            damping = robust_default_damping(self.params) if design == "robust" else default_damping(self.params)
        self.damping = damping
        self.rest_gate = rest_gate
        self._travel = GATE_SPEED * GATE_WINDOW / self.params.sample_rate
        self._allocate(0)

    def _allocate(self, n: int) -> None:
        super()._allocate(n)
        self._t_prev = np.zeros(n)  # N: the raw tension reading of the last sample
        self._v_prev = np.zeros(n)  # N/s: its backward difference at the last sample
        self._y = np.zeros(n)  # N/s: the lead's output (the filtered tension rate)
        self._encoder = np.zeros((n, GATE_WINDOW))  # the rest gate's window of encoder readings (a ring per env)
        self._slot = np.zeros(n, dtype=np.int64)
        self._forced = np.zeros(n, dtype=np.int64)  # samples running with the tension error above GATE_TENSION
        self._open = np.ones(n, dtype=bool)

    def _start(self, obs: np.ndarray, mask: np.ndarray) -> None:
        super()._start(obs, mask)
        self._t_prev[mask] = obs[mask, 0]
        self._v_prev[mask] = 0.0
        self._y[mask] = 0.0
        self._encoder[mask] = obs[mask, 2][:, None]  # an episode starts at rest
        self._slot[mask] = 0
        self._forced[mask] = 0

    def _state_arrays(self) -> list[tuple[Any, str]]:
        names = ("_t_prev", "_v_prev", "_y", "_encoder", "_slot", "_forced", "_open")
        return super()._state_arrays() + [(self, name) for name in names]

    def damping_torque(self, obs: np.ndarray) -> np.ndarray:
        """One step of the damping term for observations (n, 5): ``u_d`` (n,) in N m (its state advanced)."""
        d = self.damping
        out = np.empty(obs.shape[0])
        _damping_step(
            obs[:, 0], self._t_prev, self._v_prev, self._y, d.kd, d.lead_zero, d.lead_pole, d.lead_gain,
            self.params.sample_rate, out,
        )  # fmt: skip
        return out

    def _torque(self, obs: np.ndarray) -> np.ndarray:
        torque = super()._torque(obs)
        if self.damping.kd == 0.0:  # the paper's command, bit for bit
            return torque
        damping = self.damping_torque(obs)
        if self.rest_gate:
            rest_gate_step(obs, self._encoder, self._slot, self._forced, self._travel, GATE_TENSION, GATE_PERSIST, self._open)
            damping[~self._open] = 0.0
        return torque + damping


@njit()
def _damping_step(
    tension: np.ndarray,
    t_prev: np.ndarray,
    v_prev: np.ndarray,
    y: np.ndarray,
    kd: float,
    zc: float,
    pc: float,
    gain: float,
    rate: float,
    out: np.ndarray,
) -> None:
    """``v = (T - T_prev) fs``, ``y = p_c y + g (v - z_c v_prev)``, ``out = -kd y``; the state in place.  A
    non-finite result (never from finite readings) restarts the filter instead of entering it."""
    for i in range(tension.shape[0]):
        v = (tension[i] - t_prev[i]) * rate
        yi = pc * y[i] + gain * (v - zc * v_prev[i])
        if not np.isfinite(yi):
            v, yi = 0.0, 0.0
        t_prev[i], v_prev[i], y[i] = tension[i], v, yi
        out[i] = -kd * yi

