name: residual_s0
algo: ppo
env_id: Alkylation-v1
scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
split: train
seed: 0
training_seeds: 0..35 (one per sub-env)
validation_seeds: train split 900000..900015
history: 4
design:
  name: residual
  history: 4
  scale: 2.0
  base:
    policy: observer_pi
    Kc: -0.03
    L: 0.01
    eta_hat0: nominal
  observer_input: pi_share
validation_score: ratio
normalize:
  norm_obs: true
  norm_reward: true
hyperparams:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 36
  history: 4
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
  design: residual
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
  --design residual --history 4 --seed 0 --timesteps 200000 --n-envs 36 --out runs/cmp
  --name residual_s0 --no-progress --hyperparams eval_freq=20000 eval_episodes=16
  validation_score=ratio checkpoint_freq=0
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
wall_time_s: 108.7
best_validation_ratio: 0.9042847109981056
