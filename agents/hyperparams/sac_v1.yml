# The SAC hyperparameters of the agents shipped before issue 16 (sac_residual ... sac_residual_kick), kept so
# their recorded commands reproduce them: python -m agents.train --conf-file sac_v1 ...
# Hyperparameters in the layout of rl-baselines3-zoo (usable with: python -m rl_zoo3.train --algo sac
#   --env gc_env/ResidualGravityCompensation-v0 --gym-packages gc_env --conf-file agents/hyperparams/sac.yml
#   --env-kwargs randomize:True)
gc_env/ResidualGravityCompensation-v0:
  # a residual starts from the base controller: gSDE exploration from a near-zero policy (also during warm-up)
  # instead of uniform random torques, which ring the cable and fill the buffer with useless chatter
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
  use_sde: True
  use_sde_at_warmup: True
  sde_sample_freq: 8
  policy_kwargs: "dict(log_std_init=-3, net_arch=[64, 64])"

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
  policy_kwargs: "dict(net_arch=[64, 64])"
