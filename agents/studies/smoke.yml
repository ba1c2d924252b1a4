# A smoke study: every part of the engine in a few minutes on one machine (quick suite, tiny budget); a search entry
# shows the `search:` section (Optuna's TPE sampler draws its hyperparameters when a worker starts the trial).
#
#   python -m agents.study create smoke --spec agents/studies/smoke.yml
#   python -m agents.study work smoke
#   python -m agents.study report smoke --out runs/studies/smoke/report
timesteps: 600
seeds: [0, 1]
suite: quick
eval_freq: 200
eval_episodes: 1
entries:
  - name: sac
    algo: sac
    hyperparams: {learning_starts: 100}
  - name: td3
    algo: td3
  - name: sac_search
    algo: sac
    hyperparams: {learning_starts: 100}
    search:
      n_trials: 2
      params:
        learning_rate: {low: 1.0e-4, high: 3.0e-3, log: true}
        batch_size: {choices: [64, 256]}
        tau: {low: 0.005, high: 0.05}
