name: memory_s2
algo: ppo
env_id: Alkylation-v1
scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
split: train
seed: 2
training_seeds: 2000..2035 (one per sub-env)
validation_seeds: train split 900000..900015
history: 16
design:
  name: window
  history: 16
validation_score: ratio
normalize:
  norm_obs: true
  norm_reward: true
hyperparams:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 36
  history: 16
  normalize:
    norm_obs: true
    norm_reward: true
  env_kwargs: {}
  eval_freq: 20000
  eval_episodes: 16
  checkpoint_freq: 0
  noise_type: null
  noise_std: 0.1
  torch_threads: 1
  numba_threads: 1
  design: window
  design_kwargs: {}
  validation_score: ratio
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
command: python train.py --algo ppo --scenario nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
  --design window --history 16 --seed 2 --timesteps 200000 --n-envs 36 --out runs/cmp
  --name memory_s2 --no-progress --hyperparams eval_freq=20000 eval_episodes=16 validation_score=ratio
  checkpoint_freq=0
versions:
  python: 3.11.7
  alkyl_gym: 0.1.0
  stable_baselines3: 2.9.2
  sb3_contrib: 2.9.2
  torch: 2.13.0+cpu
  gymnasium: 1.4.0
  numpy: 2.4.6
  numba: 0.68.1
  machine: x86_64
  torch_cpu_capability: AVX512
  commit: 020158954e0d1bf9e2fa794f86ef053513f0efe5
  modified: none
num_timesteps: 202752
wall_time_s: 146.4
best_validation_ratio: 2.925868288858743
