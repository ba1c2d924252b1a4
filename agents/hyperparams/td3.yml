# rl-baselines3-zoo layout (see sac.yml)
gc_env/ResidualGravityCompensation-v0:
  n_timesteps: !!float 6e4
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 100000
  batch_size: 256
  learning_starts: 100  # a residual starts from the base controller: explore around it, not with uniform torques
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 1
  noise_type: 'normal'
  noise_std: 0.05
  policy_kwargs: "dict(net_arch=[64, 64])"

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
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[64, 64])"
