"""A test case of the evaluation protocol: one rig (its true parameters), one motion or force (a scenario), one seed.

The suites (:mod:`gc_env.protocol.suites`), the offset group (:mod:`gc_env.protocol.offsets`) and the robustness
sweep (:mod:`gc_env.protocol.robustness`) are lists of these; the runner plays each on its rig.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym

from gc_env.constants import BASE_ENV_ID, EPISODE_STEPS, steps
from gc_env.sim import scenarios as sc
from gc_env.sim.params import PlantParams

__all__ = ["RAMP_STEPS", "REST_STEPS", "STEP_STEPS", "Case", "base_env"]

#: the suites' episode lengths by case kind, in control steps at the nominal rate
STEP_STEPS = steps(1.2)  # 1.2 s: 0.1 s at rest, the step, its 1 s window and a margin
RAMP_STEPS = steps(6.5)  # 6.5 s (1.5 N): the passive payload breaks away near 3.3 s, at 1.6x friction near 5 s
REST_STEPS = steps(3.0)


@dataclass(frozen=True)
class Case:
    """One held-out test: a plant, a scenario and a seed."""

    name: str
    group: str  # "step", "ramp", "rest", "random", "lunar", "truss"
    plant: str  # "nominal" or "held-out #k"
    true_params: PlantParams
    scenario: sc.Scenario
    seed: int
    steps: int = EPISODE_STEPS
    window: tuple[float, float] | None = None  # (start, duration) of the metrics, else the whole episode
    target_gravity: float = 0.0
    #: the nominal parameters the controllers are designed on (the env's ``params``); None: the paper's rig
    model: PlantParams | None = None

    @property
    def breakaway_force(self) -> float:
        """The rig's static friction as a force at the payload, N (breakaway torque / pulley radius): what a slow
        push must overcome with no compensation and an exactly trimmed counterweight (0.70 N nominal)."""
        return self.true_params.static_friction / self.true_params.pulley_radius

    def env_kwargs(self) -> dict[str, object]:
        """The keyword arguments of this case's env (plain or residual): its true plant, scenario, gravity and
        length, and the controllers' model (``params``) when the case has one."""
        model = {} if self.model is None else {"params": self.model}
        return dict(randomize=False, true_params=self.true_params, scenario=self.scenario,
                    target_gravity=self.target_gravity, max_episode_steps=self.steps, **model)  # fmt: skip


def base_env(case: Case, **overrides: object) -> gym.Env:
    """The plain env (``gc_env/GravityCompensation-v0``) of ``case``: its true plant, scenario, gravity and length,
    the controllers' model the case's ``model`` (the paper's rig when None)."""
    import gc_env  # noqa: F401  (registers the env)

    return gym.make(BASE_ENV_ID, **{**case.env_kwargs(), **overrides})
