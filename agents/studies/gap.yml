# Closing the gap to the damped oracle (issue 18): candidates for the residual agent, each with agents.train's
# recommended choices (SB3 SAC of agents/hyperparams/sac.yml, the best-acc checkpoint, 40 000 env steps: the
# default budget when the study ran) and the same five seeds; only the env differs.  Chosen on the validation
# suite, reported on the test suite.
#
#   python -m agents.study create gap --spec agents/studies/gap.yml
#   python -m agents.study work gap                 # one per core
#   python -m agents.study report gap --suite test --out results/studies/gap
#
# Entries:
#   recommended    agents.train's default: the cable damping and the breakaway kick as the base
#   damped         the cable damping alone as the base (sac_damped's configuration)
#   damped_hist12  that, with 12 past samples of tension error and velocity in the observation instead of 4 (one
#                  period of the 18-28 Hz cable modes at 230 Hz)
#   damped_unsat   that, with the acceleration term's scale 1 m/s^2 instead of 0.25: the bounded reward saturates
#                  far less where the RMS acceleration error is made
timesteps: 40000
seeds: [0, 1, 2, 3, 4]
suite: validation
report_suite: test
eval_freq: 8000
eval_episodes: 5
entries:
  - name: recommended
  - name: damped
    env_kwargs: &damped
      randomize: true
      base: pi_fuzzy_damped
      smoothness: 0.1
      residual_torque: 0.03
      residual_time_constant: 0.005
      reward_weights: {velocity: 0.1, position: 0.02, acceleration_scale: 0.25}
      scenario: {random: {weights: [0.3, 0.2, 0.5], ramp_period: [0.4, 4.0]}}
  - name: damped_hist12
    env_kwargs:
      <<: *damped
      history: 12
  - name: damped_unsat
    env_kwargs:
      <<: *damped
      reward_weights: {velocity: 0.1, position: 0.02, acceleration_scale: 1.0}
