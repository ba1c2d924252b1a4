# rl-baselines3-zoo layout (see sac.yml); TQC (sb3-contrib): SAC with a distribution of quantiles per critic,
# the top ones dropped to curb overestimation. Same exploration around the base controller as sac.yml.
gc_env/ResidualGravityCompensation-v0:
  n_timesteps: !!float 6e4
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  top_quantiles_to_drop_per_net: 2
  use_sde: True
  use_sde_at_warmup: True
  sde_sample_freq: 8
  policy_kwargs: "dict(log_std_init=-3, net_arch=[64, 64], n_critics=2, n_quantiles=25)"

gc_env/GravityCompensation-v0:
  n_timesteps: !!float 6e4
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  top_quantiles_to_drop_per_net: 2
  policy_kwargs: "dict(net_arch=[64, 64], n_critics=2, n_quantiles=25)"
