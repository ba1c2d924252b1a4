"""Pulley friction: Tustin's model (section V of the paper) with true sticking in a fixed-step simulation.

Sliding friction is ``sgn(w) * (Tc + (Ts - Tc) * exp(-|w| / ws))`` plus the viscous ``D * w``.  At rest (or when the
friction available could stop the pulley within the step) the friction torque is whatever holds the pulley at
exactly zero velocity, as long as that torque does not exceed the breakaway torque ``Ts``.  This per-step implicit
force balance (a Karnopp-style stick condition evaluated on the step's momentum) makes the pulley stay put, without
creep, under any load below breakaway; a smoothed ``sgn(w)`` would creep.
"""

from __future__ import annotations

import math

from gc_env._jit import njit

__all__ = ["pulley_velocity_update", "tustin_friction"]


@njit()
def tustin_friction(w: float, static: float, coulomb: float, stribeck: float) -> float:
    """Sliding (non-viscous) friction torque opposing velocity ``w`` (rad/s), N m; 0 at w = 0."""
    if w == 0.0:
        return 0.0
    mag = coulomb + (static - coulomb) * math.exp(-abs(w) / stribeck)
    return mag if w > 0.0 else -mag


@njit()
def pulley_velocity_update(
    w: float, torque: float, inertia: float, damping: float, static: float, coulomb: float, stribeck: float, h: float
) -> tuple[float, float]:
    """Advance the pulley velocity over one substep of length ``h`` under the applied ``torque`` (everything but
    friction, N m).  Returns ``(w_new, friction_torque)``, the friction excluding the viscous part.

    Semi-implicit Euler: ``J (w_new - w) = h (torque - D w - friction)``.
    """
    if w != 0.0:
        tf = tustin_friction(w, static, coulomb, stribeck)
        w_slide = w + h / inertia * (torque - damping * w - tf)
        if w_slide * w > 0.0:
            return w_slide, tf
    # At rest, or sliding friction would stop the pulley within this step: the friction that makes w_new = 0.
    required = torque - damping * w + inertia * w / h
    if abs(required) <= static:
        return 0.0, required
    tf = static if required > 0.0 else -static
    return w + h / inertia * (torque - damping * w - tf), tf
