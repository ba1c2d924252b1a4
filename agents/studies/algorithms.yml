# The shipped study: which residual RL algorithm, trained on top of the same base controller, beats the paper's
# controller, by how much and how reliably.  Five algorithms (Stable-Baselines3 and sb3-contrib), the same env,
# residual base, budget and model selection, five seeds each.  Select on the validation suite; report on test.
#
#   python -m agents.study create algorithms --spec agents/studies/algorithms.yml
#   python -m agents.study work algorithms            # one per core, on every machine (see docs/studies.md)
#   python -m agents.study report algorithms --suite test --out results/studies/algorithms
#
# The env: agents.train's recommended one (agents.config.DEFAULT_ENV_KWARGS: a 0.03 N m residual through a 5 ms
# low-pass on the paper's controller with the cable damping and the breakaway kick, acceleration-scaled reward,
# ramp-rich random motion on randomised plants).  The budget: 40 000 env steps (agents.train's default when the
# study ran; 28 000 since issue 28), from four rigs on the native vector env, and the recommended model selection
# (the best-acc evaluation of agents.train) for every entry.  The hyperparameters are
# agents/hyperparams/<algo>.yml's with the recommended data flow (four rigs, one gradient step per vector step, a
# terminated step's reward capped during training), which sac.yml has already.
timesteps: 40000
seeds: [0, 1, 2, 3, 4]
suite: validation      # every choice (which seed of each algorithm is shipped) is made on it
report_suite: test     # every trial is also scored on the test suite, for the README's comparison only
eval_freq: 8000
eval_episodes: 5
keep: best-acc
entries:
  - name: sac
    algo: sac          # sac.yml as it is: the recommended configuration
  - name: td3
    algo: td3
    hyperparams: &recommended_flow {n_envs: 4, terminal_penalty_cap: 50}
  - name: tqc
    algo: tqc
    hyperparams: *recommended_flow
  - name: crossq
    algo: crossq
    hyperparams: *recommended_flow
  - name: ppo
    algo: ppo
    # four rigs, as the others, and rollouts of 4 x 256 steps: 39 policy updates in 40 000 steps (ppo.yml's
    # 8 x 512 gives 9)
    hyperparams: {n_envs: 4, n_steps: 256, batch_size: 128, terminal_penalty_cap: 50}
