name: rppo_residual_s2
algo: recurrent_ppo
env_id: Alkylation-v1
scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
split: train
seed: 2
training_seeds: 2000..2035 (one per sub-env)
validation_seeds: train split 900000..900015
history: 8
design:
  name: residual
  history: 8
  scale: 5.0
  base:
    policy: observer_pi
    Kc: -0.03
    L: 0.01
    eta_hat0: nominal
  observer_input: pi_share
validation_score: worst
reward_scales:
  nominal: 4.01936701228637
  load: 4.811269683184014
  uncertain: 4.187784632342624
  noisy: 7.812070337430267
  delayed: 3.878593959379333
  cascade: 8.5258423263507
  startup: 29.152715554102432
  stress: 14.005568934123009
  shifted: 13.60678756080126
normalize:
  norm_obs: true
  norm_reward: true
hyperparams:
  n_timesteps: 600000
  policy: MlpLstmPolicy
  n_envs: 36
  history: 8
  normalize:
    norm_obs: true
    norm_reward: true
  env_kwargs: {}
  eval_freq: 100000
  eval_episodes: 16
  checkpoint_freq: 0
  noise_type: null
  noise_std: 0.1
  torch_threads: 1
  numba_threads: 1
  design: residual
  design_kwargs:
    scale: 5.0
  validation_score: worst
  reward_balance: true
  critic_warmup: 0
  privileged_critic: false
  n_steps: 128
  batch_size: 1152
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    lstm_hidden_size: 64
    n_lstm_layers: 1
    enable_critic_lstm: true
    net_arch:
    - 64
    log_std_init: -1.0
command: 'python train.py --algo recurrent_ppo --scenario nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
  --seed 2 --timesteps 600000 --n-envs 36 --history 8 --design residual --out runs20
  --name rppo_residual_s2 --no-progress --hyperparams ''design_kwargs={scale: 5.0}''
  eval_freq=100000 eval_episodes=16 validation_score=worst reward_balance=true checkpoint_freq=0'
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
  commit: 1cb43e6e2af14720fc8be0385bde667f64de5afd
  modified: none
num_timesteps: 603648
wall_time_s: 183.0
best_validation_worst: 1.0087450518411765
