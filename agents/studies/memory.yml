# How much memory a feed-forward residual needs under a sensing delay it cannot see: the recommended configuration
# (agents/studies/algorithms.yml's sac entry: trained on departures that include 0-2 samples of extra sensing
# delay) with k = 4, 12 and 32 (baselines.residual_env.MAX_HISTORY) past tension errors, velocities, residual
# actions and base commands in the observation.  Two seeds each.  Chosen on the validation suite; each trial's
# agent is then swept over the sensing delay on the validation draw of the sweep:
#
#   python -m agents.study create memory --spec agents/studies/memory.yml
#   python -m agents.study work memory
#   python -m agents.study report memory --suite test --out results/studies/memory
#   python -m experiments.robustness --suite validation --axes sensing_delay --controllers paper --no-agents \
#       --agents-dir runs/studies/memory/agents --out results/robustness_memory
timesteps: 28000
eval_freq: 7000
eval_episodes: 5
seeds: [0, 1]
suite: validation
report_suite: test
keep: best-acc
entries:
  - name: k4
    algo: sac
    env_kwargs: &recommended
      randomize: true
      base: pi_fuzzy_damped_robust
      rest_gate: true
      smoothness: 0.1
      residual_torque: 0.03
      residual_time_constant: 0.005
      reward_weights: {velocity: 0.1, position: 0.02, acceleration_scale: 0.25}
      scenario: {random: {weights: [0.3, 0.2, 0.5], ramp_period: [0.4, 4.0]}}
      gate_reference: rest
      shield: true
      departures: true
      history: 4
      action_history: true
    hyperparams: &smooth {zero_start: true, caps_temporal: 1.0, caps_spatial: 0.5, caps_sigma: 0.05}
  - name: k12
    algo: sac
    env_kwargs:
      <<: *recommended
      history: 12
    hyperparams: *smooth
  - name: k32
    algo: sac
    env_kwargs:
      <<: *recommended
      history: 32
    hyperparams: *smooth
