"""The evaluation protocol: what every claim of the project is measured with.

* :mod:`gc_env.protocol.evaluation`: rollouts (a policy with ``predict`` on an env, one rig or a batch) into
  :class:`~gc_env.protocol.evaluation.Trajectory` records, and the metrics of a trajectory;
* :mod:`gc_env.protocol.cases`: :class:`~gc_env.protocol.cases.Case`, one rig, one scenario, one seed;
* :mod:`gc_env.protocol.suites`: the validation and test suites of held-out rigs, a case's metrics, the scoring
  against the passive system and the paper's controller, and the rig-level statistics;
* :mod:`gc_env.protocol.offsets`: the offset group (a mistrimmed counterweight, a weight change at rest);
* :mod:`gc_env.protocol.robustness`: the robustness axes (one table), the sweep's cases and its score.
"""
