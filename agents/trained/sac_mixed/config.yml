name: sac_mixed_150k_s0
algo: sac
env_id: Alkylation-v0
scenario: nominal,load,uncertain,startup
split: train
seed: 0
training_seeds: 0..7 (one per sub-env)
validation_seeds: train split 900000..900015
history: 4
normalize:
  norm_obs: true
  norm_reward: false
hyperparams:
  n_timesteps: 150000
  policy: MlpPolicy
  n_envs: 8
  history: 4
  normalize:
    norm_obs: true
    norm_reward: false
  env_kwargs: {}
  eval_freq: 10000
  eval_episodes: 16
  checkpoint_freq: 50000
  noise_type: null
  noise_std: 0.1
  torch_threads: 1
  numba_threads: 1
  learning_rate: 0.001
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.98
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch:
    - 128
    - 128
command: python train.py --algo sac --scenario nominal,load,uncertain,startup --seed
  0 --timesteps 150000 --hyperparams gradient_steps=1 eval_freq=10000 --name sac_mixed_150k_s0
  --out runs/ --no-progress
versions:
  python: 3.11.7
  alkyl_gym: 0.1.0
  stable_baselines3: 2.9.2
  sb3_contrib: 2.9.2
  torch: 2.13.0+cpu
  gymnasium: 1.4.0
  numpy: 2.4.6
  numba: 0.68.1
  commit: 232c3a0a5566dab51a3b10e8b447e762ec5cd4da
  modified: alkyl_gym/leaderboard.py
num_timesteps: 150000
wall_time_s: 242.3
best_validation_isec: 343.49768349695853
shipped_model: best (lowest validation ISEC)
shipped_model_timesteps: 100000
