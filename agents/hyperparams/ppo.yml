# rl-baselines3-zoo layout (see sac.yml)
gc_env/ResidualGravityCompensation-v0:
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 256
  gae_lambda: 0.95
  gamma: 0.98
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: !!float 3e-4
  clip_range: 0.2
  use_sde: True
  sde_sample_freq: 8
  policy_kwargs: "dict(log_std_init=-2, net_arch=[64, 64])"

gc_env/GravityCompensation-v0:
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 256
  gae_lambda: 0.95
  gamma: 0.98
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: !!float 3e-4
  clip_range: 0.2
  use_sde: True
  sde_sample_freq: 8
  policy_kwargs: "dict(log_std_init=-2, net_arch=[64, 64])"
