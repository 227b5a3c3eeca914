# SAC on Alkylation-v1, rl-baselines3-zoo style (keys consumed by the script: n_timesteps, policy,
# n_envs, history, normalize, env_kwargs, eval_freq, eval_episodes, checkpoint_freq, noise_type,
# noise_std, torch_threads, numba_threads; everything else goes to SB3's SAC).
Alkylation-v1:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 8
  history: 4                 # past frames (measurement, setpoint, coolant) in the observation
  normalize: {norm_obs: true, norm_reward: false}
  eval_freq: 20000
  eval_episodes: 16
  checkpoint_freq: 50000
  learning_rate: 1.0e-3
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.98                # 50 steps = 500 s: several closed-loop time constants
  tau: 0.01
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  policy_kwargs: {net_arch: [128, 128]}
