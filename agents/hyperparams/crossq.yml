# rl-baselines3-zoo layout (see sac.yml); CrossQ (sb3-contrib): SAC without target networks, batch-normalised
# critics and a wider critic; its paper and the zoo use a lower Adam beta1 and no Polyak averaging.
gc_env/ResidualGravityCompensation-v0:
  n_timesteps: !!float 6e4
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.98
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_delay: 3
  use_sde: True
  use_sde_at_warmup: True
  sde_sample_freq: 8
  policy_kwargs: "dict(log_std_init=-3, net_arch={'pi': [64, 64], 'qf': [256, 256]}, optimizer_kwargs={'betas': (0.5, 0.999)})"

gc_env/GravityCompensation-v0:
  n_timesteps: !!float 6e4
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.98
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_delay: 3
  policy_kwargs: "dict(net_arch={'pi': [64, 64], 'qf': [256, 256]}, optimizer_kwargs={'betas': (0.5, 0.999)})"
