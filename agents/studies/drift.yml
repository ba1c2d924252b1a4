# Closing the gap to the damped oracle (issue 18): the agents buy their acceleration figure with larger drift than
# the paper's controller (peak velocity and position errors).  The recommended configuration with the reward's
# velocity and position terms three and five times heavier, the same budget, model selection and seeds as the
# gap and algorithms studies; chosen on the validation suite, reported on the test suite.
#
#   python -m agents.study create drift --spec agents/studies/drift.yml
#   python -m agents.study work drift                 # one per core
#   python -m agents.study report drift --suite test --out docs/studies/drift
timesteps: 40000
seeds: [0, 1, 2, 3, 4]
suite: validation
report_suite: test
eval_freq: 8000
eval_episodes: 5
entries:
  - name: heavier_drift
    env_kwargs:
      randomize: true
      base: pi_fuzzy_damped_kick
      smoothness: 0.1
      residual_torque: 0.03
      residual_time_constant: 0.005
      reward_weights: {velocity: 0.3, position: 0.1, acceleration_scale: 0.25}
      scenario: {random: {weights: [0.3, 0.2, 0.5], ramp_period: [0.4, 4.0]}}
