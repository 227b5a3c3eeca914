# The search space of `python -m agents.sweep` (Ray Tune over train.py runs). Every trial is one
# train.py run; its exact command line is in the results table. A value is fixed, or sampled:
#   {choice: [a, b]}   {grid: [a, b]} (every value, times `samples`)
#   {uniform: [lo, hi]}   {loguniform: [lo, hi]}   {randint: [lo, hi]} (hi excluded)
# `timesteps` and `hyperparams.eval_freq` are fixed: ASHA compares trials at the same
# validation points (its rungs count validations).
algo: {choice: [sac, td3]}
scenario: {choice: [nominal, "nominal,load"]}   # a family, a scenario file, or a mixture
seed: {randint: [0, 100]}
history: {choice: [0, 4]}
n_envs: 8
timesteps: 30000
hyperparams:                 # train.py --hyperparams, for every algorithm
  eval_freq: 5000
  eval_episodes: 8
  learning_starts: 1000
  buffer_size: 100000
  learning_rate: {loguniform: [3.0e-4, 3.0e-3]}
  gamma: {choice: [0.95, 0.98]}
  batch_size: {choice: [128, 256]}
per_algo:                    # ... and only for the trials of that algorithm
  sac:
    tau: {uniform: [0.005, 0.02]}
  td3:
    noise_type: normal
    noise_std: {uniform: [0.05, 0.2]}
samples: 8
# ASHA on the validation score (the mean ISEC; set hyperparams.validation_score: ratio to compare
# families on one scale): a trial may be stopped after grace_period validations, and at
# each rung only the best 1/reduction_factor go on
scheduler: {grace_period: 2, reduction_factor: 2}
