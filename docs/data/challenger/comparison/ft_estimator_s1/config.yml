name: ft_estimator_s1
algo: ppo
env_id: Alkylation-v1
scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
split: train
seed: 1
training_seeds: 1000..1035 (one per sub-env)
validation_seeds: train split 900000..900015
history: 8
design:
  name: estimator
  history: 8
  scale: 5.0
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
  policy: MlpPolicy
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
  design: estimator
  design_kwargs:
    scale: 5.0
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
  validation_score: worst
  reward_balance: true
  critic_warmup: 100000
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
command: 'python train.py --algo ppo --init runs20/dagger_estimator_s1 --scenario
  nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted --seed 1 --timesteps
  600000 --n-envs 36 --out runs20 --name ft_estimator_s1 --no-progress --hyperparams
  critic_warmup=100000 learning_rate=1e-4 ''policy_kwargs={net_arch: [128, 128], log_std_init:
  -2.0}'' eval_freq=100000 eval_episodes=16 validation_score=worst reward_balance=true
  checkpoint_freq=0'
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
  commit: 69ce0356d05fc375d33146a65dc762aa1c4fcdeb
  modified: none
init:
  path: runs20/dagger_estimator_s1
  model: runs20/dagger_estimator_s1/best
  from_name: dagger_estimator_s1
  from_algo: dagger
  from_student: ppo
  from_teacher: nmpc_oracle
  from_label_budget: 32400
  from_labels_used: 32400
  from_seed: 1
  from_num_timesteps: 32400
  from_command: 'python train.py --algo dagger --teacher nmpc_oracle --labels 32400
    --scenario nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
    --seed 1 --n-envs 9 --history 8 --design estimator --out runs20 --name dagger_estimator_s1
    --hyperparams ''design_kwargs={scale: 5.0}'' eval_episodes=16 eval_every=2'
  from_wall_time_s: 346.9
  from_teacher_wall_s: 208.4
num_timesteps: 608256
wall_time_s: 443.8
best_validation_worst: 0.9798841490899343
