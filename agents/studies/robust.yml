# Learned residuals that hold up wherever the paper's controller holds up: the ablation ladder at one
# budget.  Each rung adds one technique to the one before, five seeds each, every trial also swept over the
# robustness axes.  Select on the validation suite (and the validation sweep); report on test.
#
#   python -m agents.study create robust --spec agents/studies/robust.yml
#   python -m agents.study work robust               # one per core, on every machine (see docs/studies.md)
#   python -m agents.study report robust --suite test --out results/studies/robust
#
# recommended: today's recommended configuration (agents.config.DEFAULT_ENV_KWARGS, sac.yml);
# shield:      + the change gate (gate_reference: rest, an offset the resting rig holds cannot open it) and the
#              shield (baselines.safety: the cable kept taut, no push against a force before breakaway);
# zero_start:  + the actor's mean head zeroed and the warm-up from the base (agents.techniques);
# departures:  + the sweep's departures drawn per episode (baselines.safety.DEPARTURE_RANGES);
# memory:      + 12 past residual actions and base commands (and tension errors, velocities) in the observation;
# smooth:      + the CAPS temporal and spatial smoothness terms in the actor loss (agents.techniques);
# smooth_damped_robust, smooth_state_robust: the top rung on the robust designs' bases (baselines.margins):
#              the base is chosen on validation too.
# One trial of the first rung took 778 s of wall time on the project's shared 2-core machine (training 316 s, of
# which 65 s of CPU; scoring on both suites and the sweep 447 s): 30 trials are about 6.5 h on one worker there.
timesteps: 28000       # agents.train's default budget (sac.yml), evaluations every 7000 steps
eval_freq: 7000
eval_episodes: 5
seeds: [0, 1, 2, 3, 4]
suite: validation      # every choice (which rung becomes the recommended configuration, which seed is shipped)
report_suite: test     # every trial is also scored on the test suite, for the report only
keep: best-acc
robustness: true
entries:
  - name: recommended
    algo: sac
    env_kwargs: &recommended
      randomize: true
      base: pi_fuzzy_damped
      rest_gate: true
      smoothness: 0.1
      residual_torque: 0.03
      residual_time_constant: 0.005
      reward_weights: {velocity: 0.1, position: 0.02, acceleration_scale: 0.25}
      scenario: {random: {weights: [0.3, 0.2, 0.5], ramp_period: [0.4, 4.0]}}
  - name: shield
    algo: sac
    env_kwargs: &shield
      <<: *recommended
      gate_reference: rest
      shield: true
  - name: zero_start
    algo: sac
    env_kwargs: *shield
    hyperparams: &zero {zero_start: true}
  - name: departures
    algo: sac
    env_kwargs: &departures
      <<: *shield
      departures: true
    hyperparams: *zero
  - name: memory
    algo: sac
    env_kwargs: &memory
      <<: *departures
      history: 12
      action_history: true
    hyperparams: *zero
  - name: smooth
    algo: sac
    env_kwargs: *memory
    hyperparams: {zero_start: true, caps_temporal: 1.0, caps_spatial: 0.5, caps_sigma: 0.05}
  - name: smooth_damped_robust
    algo: sac
    env_kwargs:
      <<: *memory
      base: pi_fuzzy_damped_robust
    hyperparams: {zero_start: true, caps_temporal: 1.0, caps_spatial: 0.5, caps_sigma: 0.05}
  - name: smooth_state_robust
    algo: sac
    env_kwargs:
      <<: *memory
      base: pi_fuzzy_state_robust
    hyperparams: {zero_start: true, caps_temporal: 1.0, caps_spatial: 0.5, caps_sigma: 0.05}
