# The shipped study: which residual RL algorithm, trained on top of the paper's controller, beats it, by how much and
# how reliably.  Five algorithms (Stable-Baselines3 and sb3-contrib), the same env, residual base and budget, five
# seeds each; agents.train's recommended configuration alongside.  Select on the validation suite; report on test.
#
#   python -m agents.study create algorithms --spec agents/studies/algorithms.yml
#   python -m agents.study work algorithms            # on every machine (see docs/studies.md)
#   python -m agents.study report algorithms --out results/studies/algorithms
#
# The env: sac_residual_fuzzy_fast's (a residual of 0.03 N m at most with a 5 ms low-pass on the paper's PI + fuzzy
# controller, acceleration-scaled reward, ramp-rich random motion on randomised plants).  The hyperparameters are
# agents/hyperparams/<algo>.yml's with the overrides below; the learning curves plateau at about 15 000 steps.  Every
# entry explores around the base controller from the first step (gSDE at warm-up for SAC, TQC and CrossQ; TD3 starts
# learning after 100 steps): uniform random residual torques during a long warm-up ring the cable.
timesteps: 30000
seeds: [0, 1, 2, 3, 4]
suite: validation
eval_freq: 3000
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
  - name: td3
    algo: td3
    lib: sb3
    env_kwargs: *residual_on_paper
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
    # 3e4 steps: shorter rollouts on fewer envs, so PPO gets ~30 updates instead of 7
    hyperparams: {n_envs: 4, n_steps: 256, batch_size: 128}
  - name: recommended  # only a name: agents.train's recommended configuration, env and all
