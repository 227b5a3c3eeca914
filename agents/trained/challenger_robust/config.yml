name: robust_s0
algo: dagger
student: ppo
env_id: Alkylation-v1
scenario: agents/data/physical_distribution.yaml
split: train
seed: 0
training_seeds: '0..179 (iteration i: 9 plants, episode seeds from 0 + 9 i; plant
  k of iteration i drawn from default_rng([seed, i, k, attempt]))'
validation_seeds: train split 900000..900015 of nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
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
teacher: nmpc
label_budget: 64800
validation_score: ratio
normalize:
  norm_obs: true
  norm_reward: false
hyperparams:
  teacher: nmpc
  oracle_max_delay: 1
  labels: 64800
  n_envs: 9
  beta: 1.0
  beta_decay: 0.0
  n_updates: 500
  batch_size: 256
  learning_rate: 0.001
  design: physical
  design_kwargs:
    scale: 10.0
  history: 8
  eval_every: 2
  eval_episodes: 16
  validation_score: ratio
  validation: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
  resume: true
  torch_threads: 1
  numba_threads: 1
command: 'python train.py --algo dagger --teacher nmpc --labels 64800 --scenario agents/data/physical_distribution.yaml
  --seed 0 --n-envs 9 --history 8 --design physical --out runs/physical --name robust_s0
  --no-progress --hyperparams ''design_kwargs={scale: 10.0}'' eval_episodes=16 eval_every=2
  resume=true oracle_max_delay=1'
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
  commit: 96d264f1f798b2a143bce2ed9746596e67035006
  modified: none
labels_used: 64800
num_timesteps: 64800
iterations: 20
label_clipped_fraction: 0.0108
teacher_wall_s: 424.6
wall_time_s: 634.2
best_validation_ratio: 0.8598164813679997
shipped_model: best (lowest validation mean family ratio to the observer-PI)
shipped_model_timesteps: 51840
