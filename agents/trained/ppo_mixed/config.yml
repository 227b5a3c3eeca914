name: ppo_nominal-load-uncertain-startup_s0
algo: ppo
env_id: Alkylation-v0
scenario: nominal,load,uncertain,startup
split: train
seed: 0
training_seeds: 0..31 (one per sub-env)
validation_seeds: train split 900000..900015
history: 4
normalize:
  norm_obs: true
  norm_reward: true
hyperparams:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 32
  history: 4
  normalize:
    norm_obs: true
    norm_reward: true
  env_kwargs: {}
  eval_freq: 100000
  eval_episodes: 16
  checkpoint_freq: 250000
  noise_type: null
  noise_std: 0.1
  torch_threads: 1
  numba_threads: 1
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: false
  policy_kwargs:
    net_arch:
    - 128
    - 128
    log_std_init: -1.0
command: python train.py --algo ppo --scenario nominal,load,uncertain,startup --seed
  0 --timesteps 1000000 --out runs/ --no-progress
versions:
  python: 3.11.7
  alkyl_gym: 0.1.0
  stable_baselines3: 2.9.2
  sb3_contrib: 2.9.2
  torch: 2.13.0+cpu
  gymnasium: 1.4.0
  numpy: 2.4.6
  numba: 0.68.1
  commit: 6caad8dcb5ed4607a4c7f22a8cb84cc037009be0
num_timesteps: 1007616
wall_time_s: 501.4
best_validation_isec: 364.5706332575547
shipped_model: best (lowest validation ISEC)
shipped_model_timesteps: 400000
