name: plain_s1
algo: ppo
env_id: Alkylation-v1
scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
split: train
seed: 1
training_seeds: 1000..1035 (one per sub-env)
validation_seeds: train split 900000..900015
history: 8
design:
  name: physical
  history: 8
  scale: 10.0
  base:
    policy: observer_pi
    Kc: -0.03
    L: 0.01
    eta_hat0: nominal
  observer_input: pi_share
  q_T: 0.01
  q_d: 0.0001
  r: 0.05
  delay: 0
  lag_tau: 0.0
  rate_limit: null
  noise_std: 0.0
validation_score: ratio
reward_scales:
  nominal: 4.019367012241801
  load: 4.8112696831166515
  uncertain: 4.187784632296135
  noisy: 7.812070337343543
  delayed: 3.8785939593362753
  cascade: 8.52584232625605
  startup: 29.152715553778815
  stress: 14.00556893481317
  shifted: 13.606787560817576
normalize:
  norm_obs: true
  norm_reward: true
hyperparams:
  n_timesteps: 300000
  policy: MlpPolicy
  n_envs: 36
  history: 8
  normalize:
    norm_obs: true
    norm_reward: true
  env_kwargs: {}
  eval_freq: 50000
  eval_episodes: 16
  checkpoint_freq: 100000
  noise_type: null
  noise_std: 0.1
  torch_threads: 1
  numba_threads: 1
  design: physical
  design_kwargs:
    scale: 10.0
    base:
      policy: observer_pi
      Kc: -0.03
      L: 0.01
      eta_hat0: nominal
    observer_input: pi_share
    q_T: 0.01
    q_d: 0.0001
    r: 0.05
    delay: 0
    lag_tau: 0.0
    rate_limit: null
    noise_std: 0.0
  validation_score: ratio
  reward_balance: true
  critic_warmup: 50000
  prior_coef: 0.0
  prior_half_life: 0
  actor_ramp: 0
  privileged_critic: false
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: 0.0001
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: false
  policy_kwargs:
    net_arch:
    - 128
    - 128
    log_std_init: -2.0
command: 'python train.py --algo ppo --init runs/physical/robust_s0 --scenario nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
  --timesteps 300000 --n-envs 36 --out runs/ft --no-progress --seed 1 --name plain_s1
  --hyperparams ''policy_kwargs={net_arch: [128, 128], log_std_init: -2.0}'' learning_rate=1e-4
  critic_warmup=50000 eval_freq=50000 eval_episodes=16 validation_score=ratio reward_balance=true
  checkpoint_freq=100000'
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
  commit: 2cedc5b36cdba03d684c2ed9a2729feb493a5dfc
  modified: none
init:
  path: runs/physical/robust_s0
  model: runs/physical/robust_s0/best
  from_name: robust_s0
  from_algo: dagger
  from_student: ppo
  from_teacher: nmpc
  from_label_budget: 64800
  from_labels_used: 64800
  from_seed: 0
  from_num_timesteps: 64800
  from_command: 'python train.py --algo dagger --teacher nmpc --labels 64800 --scenario
    agents/data/physical_distribution.yaml --seed 0 --n-envs 9 --history 8 --design
    physical --out runs/physical --name robust_s0 --no-progress --hyperparams
    ''design_kwargs={scale: 10.0}'' eval_episodes=16 eval_every=2 resume=true oracle_max_delay=1'
  from_wall_time_s: 634.2
  from_teacher_wall_s: 424.6
num_timesteps: 1216512
wall_time_s: 1374.1
best_validation_ratio: 0.8332312292465834
resumes:
- command: python train.py --resume runs/ft/plain_s1 --timesteps 300000 --no-progress
  timesteps: 300000
- command: python train.py --resume runs/ft/plain_s1 --timesteps 600000 --no-progress
  timesteps: 600000
