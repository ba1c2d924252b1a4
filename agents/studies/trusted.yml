# Agents a rig owner can trust (issue 27): still at rest, the whole state deviation, seeds that generalise.  SAC, the
# recommended algorithm, as a residual on three bases with the rest gate (baselines.residual_env: the residual cannot act on
# a payload the sensors say is resting and unforced), five seeds each, at agents.train's default budget and model
# selection.  Select on the validation suite (its 40 held-out rigs); report on test.
#
#   python -m agents.study create trusted --spec agents/studies/trusted.yml
#   python -m agents.study work trusted              # one per core, on every machine (see docs/studies.md)
#   python -m agents.study report trusted --suite test --out results/studies/trusted
#
# state: the paper's controller with the cable damping and the feedback of the estimated velocity and position
#   deviation (baselines.StateFeedbackController), the estimator's outputs in the observation;
# damped: the paper's controller with the cable damping (the former recommended base without the breakaway kick,
#   whose kick moves resting payloads on low-friction rigs);
# paper: the paper's controller itself, so that with the gate the agent holds still wherever the paper's does, by
#   construction (the other bases hold still where the paper's does by their own rest gates).
# Both keep the recommended residual (0.03 N m through a 5 ms low-pass), reward and training motion.
timesteps: 28000       # agents.train's default budget (sac.yml), evaluations every 7000 steps
eval_freq: 7000
eval_episodes: 5
seeds: [0, 1, 2, 3, 4]
suite: validation      # every choice (which entry becomes the recommended configuration, which seed is shipped)
report_suite: test     # every trial is also scored on the test suite, for the README's comparison only
keep: best-acc
entries:
  - name: state
    algo: sac
    env_kwargs: &recommended
      randomize: true
      base: pi_fuzzy_state
      rest_gate: true
      estimator_obs: true
      smoothness: 0.1
      residual_torque: 0.03
      residual_time_constant: 0.005
      reward_weights: {velocity: 0.1, position: 0.02, acceleration_scale: 0.25}
      scenario: {random: {weights: [0.3, 0.2, 0.5], ramp_period: [0.4, 4.0]}}
  - name: damped
    algo: sac
    env_kwargs:
      randomize: true
      base: pi_fuzzy_damped
      rest_gate: true
      smoothness: 0.1
      residual_torque: 0.03
      residual_time_constant: 0.005
      reward_weights: {velocity: 0.1, position: 0.02, acceleration_scale: 0.25}
      scenario: {random: {weights: [0.3, 0.2, 0.5], ramp_period: [0.4, 4.0]}}
  - name: paper
    algo: sac
    env_kwargs:
      randomize: true
      base: pi_fuzzy
      rest_gate: true
      estimator_obs: true
      smoothness: 0.1
      residual_torque: 0.03
      residual_time_constant: 0.005
      reward_weights: {velocity: 0.1, position: 0.02, acceleration_scale: 0.25}
      scenario: {random: {weights: [0.3, 0.2, 0.5], ramp_period: [0.4, 4.0]}}
