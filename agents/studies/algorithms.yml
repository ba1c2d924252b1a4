# Which residual RL algorithm, trained the same way on the same base, beats the paper's controller, by how much
# and how reliably: five algorithms (Stable-Baselines3 and sb3-contrib), the recommended configuration of the
# robust study (agents/studies/robust.yml's smooth_damped_robust), its budget and model selection.  Select on the
# validation suite; report on test.
#
#   python -m agents.study create algorithms --spec agents/studies/algorithms.yml
#   python -m agents.study work algorithms            # one per core, on every machine (see docs/studies.md)
#   python -m agents.study report algorithms --suite test --out results/studies/algorithms
#   python -m agents.study ship algorithms --as sac=sac_residual td3=td3_residual tqc=tqc_residual \
#       crossq=crossq_residual ppo=ppo_residual --force
#
# The env: the residual on the robust cable damping base (pi_fuzzy_damped_robust) through a 5 ms low-pass, the
# change gate (gate_reference: rest) and the shield (baselines.safety), trained on the sweep's departures, with 12
# past residual actions and base commands in the observation.  The base: the robust cable damping, not the robust
# state feedback, because the state-feedback base slackens the cable where the paper's controller keeps it taut
# on two of four selection draws of the validation design (docs/training.md).  Training: the actor's mean head
# zeroed and the warm-up from the base (zero_start) for every algorithm; the CAPS smoothness terms for the three
# whose actor loss takes them (SAC, TQC, CrossQ; agents.techniques.CAPS_ALGOS).  Three seeds each, not five: one
# trial is about 3 minutes of the shared 2-core machine, so fifteen trials are about 45 minutes on one worker.
timesteps: 28000
eval_freq: 7000
eval_episodes: 5
seeds: [0, 1, 2]
suite: validation      # every choice (which seed of each algorithm is shipped) is made on it
report_suite: test     # every trial is also scored on the test suite, for the report only
keep: best-acc
entries:
  - name: sac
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
      history: 12
      action_history: true
    hyperparams: &smooth {zero_start: true, caps_temporal: 1.0, caps_spatial: 0.5, caps_sigma: 0.05}
  - name: tqc
    algo: tqc
    env_kwargs: *recommended
    hyperparams: {n_envs: 4, terminal_penalty_cap: 50, zero_start: true, caps_temporal: 1.0, caps_spatial: 0.5, caps_sigma: 0.05}
  - name: crossq
    algo: crossq
    env_kwargs: *recommended
    hyperparams: {n_envs: 4, terminal_penalty_cap: 50, zero_start: true, caps_temporal: 1.0, caps_spatial: 0.5, caps_sigma: 0.05}
  - name: td3
    algo: td3
    env_kwargs: *recommended
    hyperparams: {n_envs: 4, terminal_penalty_cap: 50, zero_start: true}
  - name: ppo
    algo: ppo
    env_kwargs: *recommended
    # four rigs, as the others, and rollouts of 4 x 256 steps: 27 policy updates in 28 000 steps
    hyperparams: {n_envs: 4, n_steps: 256, batch_size: 128, terminal_penalty_cap: 50, zero_start: true}
