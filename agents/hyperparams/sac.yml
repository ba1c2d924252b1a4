# Hyperparameters in the layout of rl-baselines3-zoo (usable with: python -m rl_zoo3.train --algo sac
#   --env gc_env/ResidualGravityCompensation-v0 --gym-packages gc_env --conf-file agents/hyperparams/sac.yml
#   --env-kwargs randomize:True)
gc_env/ResidualGravityCompensation-v0:
  # the recommended configuration (issue 16; the agents shipped before it used sac_v1.yml): four rigs on the native
  # vector env feed one gradient step per vector step (4 transitions per update: more plants and motions for the
  # same compute), 7 000 updates, and a terminated step's reward capped at -1/(1 - gamma) during training
  # (agents.vec_env.CapTerminalPenalty).  A residual starts from the base controller: gSDE exploration from a
  # near-zero policy (also during warm-up) instead of uniform random torques, which ring the cable and fill the
  # buffer with useless chatter.
  # The budget is a number of env steps, not a wall time (issue 28): the same seed gives the same agent on a fast
  # machine and a slow one.  28 000 steps fit in the 120 s the issue allows on our 2 cores, the whole process
  # included (docs/training.md: the seeds' measured times and the command that wrote them); a wall-time cap is
  # opt-in (agents.train --time-limit).
  n_timesteps: 28000
  n_envs: 4
  terminal_penalty_cap: 50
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
  # torch's fused Adam on the CPU: the same update, one kernel for all of a network's tensors (25% less time per
  # gradient step than the per-tensor loop, measured; ignored by --lib sbx, whose optimiser is optax's)
  policy_kwargs: "dict(log_std_init=-3, net_arch=[64, 64], optimizer_kwargs={'fused': True})"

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
