# Closing the gap to the damped oracle (issue 18), the algorithms study's follow-up: CrossQ, the algorithm with the
# lowest random-motion error of the study `algorithms` (agents/studies/algorithms.yml), on the cable damping alone as
# the base (sac_damped's env, the study `gap`'s best entry for SAC).  The same budget, data flow, model selection and
# seeds as the algorithms study; chosen on the validation suite, reported on the test suite.
#
#   python -m agents.study create gap_crossq --spec agents/studies/gap_crossq.yml
#   python -m agents.study work gap_crossq            # one per core
#   python -m agents.study report gap_crossq --suite test --out docs/studies/gap_crossq
timesteps: 40000
seeds: [0, 1, 2, 3, 4]
suite: validation
report_suite: test
eval_freq: 8000
eval_episodes: 5
keep: best-acc
entries:
  - name: crossq_damped
    algo: crossq
    hyperparams: {n_envs: 4, terminal_penalty_cap: 50}
    env_kwargs:
      randomize: true
      base: pi_fuzzy_damped
      smoothness: 0.1
      residual_torque: 0.03
      residual_time_constant: 0.005
      reward_weights: {velocity: 0.1, position: 0.02, acceleration_scale: 0.25}
      scenario: {random: {weights: [0.3, 0.2, 0.5], ramp_period: [0.4, 4.0]}}
