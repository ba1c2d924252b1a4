"""The display label of every classical controller and oracle the evaluation compares: one table, read by the
runner, the commands, the figures and the docs.  The strings are in the committed results and the docs: a label
changed here renames a controller everywhere, old results included, so change none lightly.

The keys of :data:`LABELS` are the short names the commands accept (``experiments.robustness --controllers``).
"""

from __future__ import annotations

__all__ = [
    "DAMPED", "DAMPED_NOMINAL", "DAMPED_ORACLE", "KICK", "LABELS", "ORACLE", "PAPER", "PASSIVE", "PI", "STATE",
    "STATE_NOMINAL",
]  # fmt: skip

#: the trimmed passive counterweight (baselines.PassiveController): every reduction is against it
PASSIVE = "passive"
#: the paper's type-I controller alone (baselines.PIController)
PI = "PI"
#: the paper's complete system (baselines.PaperController): the reference every verdict is against
PAPER = "PI + fuzzy (paper)"
#: the paper's controller with the breakaway kick (baselines.kick): not the paper's, a hand rule for static friction
KICK = "PI + fuzzy + breakaway kick"
#: the paper's controller with the cable damping from the sensors (baselines.cable_damping): its closing suggestion
DAMPED = "PI + fuzzy + cable damping"
#: that with the feedback of the estimated velocity and position deviation (baselines.state_feedback): the paper's
#: objective is the whole state deviation
STATE = "PI + fuzzy + state feedback"
#: the same two designed on the nominal linear model alone (their former default; the default designs are robust:
#: kept stable over baselines.margins.DEFAULT_DEPARTURES)
DAMPED_NOMINAL = "PI + fuzzy + cable damping (nominal design)"
STATE_NOMINAL = "PI + fuzzy + state feedback (nominal design)"
#: the paper's ideal torque with the true force and friction (baselines.OracleController): a bound, not a controller
ORACLE = "oracle"
#: the oracle that also damps the cable modes with the true stretch rate
DAMPED_ORACLE = "oracle + cable damping"

#: short name -> label, in table order
LABELS = {
    "passive": PASSIVE, "pi": PI, "paper": PAPER, "kick": KICK, "damped": DAMPED, "state": STATE,
    "damped_nominal": DAMPED_NOMINAL, "state_nominal": STATE_NOMINAL, "oracle": ORACLE, "oracle_damped": DAMPED_ORACLE,
}  # fmt: skip
