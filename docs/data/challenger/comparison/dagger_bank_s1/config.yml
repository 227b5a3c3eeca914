name: dagger_bank_s1
algo: dagger
student: ppo
env_id: Alkylation-v1
scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
split: train
seed: 1
training_seeds: '1000..1089 (iteration i: 9 episodes from 1000 + 9 i)'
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
  bank:
  - q_d: 0.001
  - r: 0.3
teacher: nmpc_oracle
label_budget: 32400
validation_score: ratio
normalize:
  norm_obs: true
  norm_reward: false
hyperparams:
  teacher: nmpc_oracle
  labels: 32400
  n_envs: 9
  beta: 1.0
  beta_decay: 0.0
  n_updates: 500
  batch_size: 256
  learning_rate: 0.001
  design: estimator
  design_kwargs:
    scale: 5.0
    bank:
    - q_d: 0.001
    - r: 0.3
  history: 8
  eval_every: 2
  eval_episodes: 16
  validation_score: ratio
  torch_threads: 1
  numba_threads: 1
command: 'python train.py --algo dagger --teacher nmpc_oracle --labels 32400 --scenario
  nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted --seed 1 --n-envs
  9 --history 8 --design estimator --out runs20 --name dagger_bank_s1 --hyperparams
  ''design_kwargs={scale: 5.0, bank: [{q_d: 0.001}, {r: 0.3}]}'' eval_episodes=16
  eval_every=2'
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
  commit: 3add2426b26c25682f5f80291b7a57a2a2c923ff
  modified: none
labels_used: 32400
num_timesteps: 32400
iterations: 10
label_clipped_fraction: 0.0022
teacher_wall_s: 232.7
wall_time_s: 371.4
best_validation_ratio: 0.8425413400773399
