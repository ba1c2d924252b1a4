# The shipped study: which residual RL algorithm, trained on top of the paper's controller, beats it, by how much and
# how reliably.  Five algorithms (Stable-Baselines3 and sb3-contrib), the same env, residual base and budget, five
# seeds each.  Select on the validation suite; report on test.  (agents.train's recommended configuration is an
# entry with only a name: `- name: recommended`; its seeds are measured by experiments.train_bench.)
#
#   python -m agents.study create algorithms --spec agents/studies/algorithms.yml
#   python -m agents.study work algorithms            # on every machine (see docs/studies.md)
#   python -m agents.study report algorithms --out results/studies/algorithms
#
# The env: sac_residual_fuzzy_fast's (a residual of 0.03 N m at most with a 5 ms low-pass on the paper's PI + fuzzy
# controller, acceleration-scaled reward, ramp-rich random motion on randomised plants).  The hyperparameters are
# agents/hyperparams/<algo>.yml's with the overrides below; 1.5e4 steps each (the former agents' learning curves
# plateau at about 15 000 steps).
timesteps: 15000
seeds: [0, 1, 2, 3, 4]
suite: validation      # every choice (which seed of each algorithm is shipped) is made on it
report_suite: test     # every trial is also scored on the test suite, for the README's comparison only
eval_freq: 5000
eval_episodes: 5
entries:
  - name: sac
    algo: sac
    lib: sb3
    env_kwargs: &residual_on_paper
      randomize: true
      base: pi_fuzzy
      smoothness: 0.1
      residual_torque: 0.03
      residual_time_constant: 0.005
      reward_weights: {velocity: 0.1, position: 0.02, acceleration_scale: 0.25}
      scenario: {random: {weights: [0.3, 0.2, 0.5], ramp_period: [0.4, 4.0]}}
    # sac_v1.yml's data flow (one rig, no reward cap), as the other off-policy entries: 1.5e4 updates
    # and its optimiser as this study ran (before sac.yml took torch's fused Adam)
    hyperparams: {n_envs: 1, terminal_penalty_cap: null, policy_kwargs: "dict(log_std_init=-3, net_arch=[64, 64])"}
  - name: td3
    algo: td3
    lib: sb3
    env_kwargs: *residual_on_paper
    # as this spec first ran (a 1000-step warm-up of uniform random torques; td3.yml's own 100 is likely better)
    hyperparams: {learning_starts: 1000, noise_std: 0.1}
  - name: tqc
    algo: tqc
    lib: sb3
    env_kwargs: *residual_on_paper
  - name: crossq
    algo: crossq
    lib: sb3
    env_kwargs: *residual_on_paper
  - name: ppo
    algo: ppo
    lib: sb3
    env_kwargs: *residual_on_paper
    # shorter rollouts on fewer envs: PPO gets ~14 updates in 1.5e4 steps instead of 3
    hyperparams: {n_envs: 4, n_steps: 256, batch_size: 128}
