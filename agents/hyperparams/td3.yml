# TD3 on Alkylation-v1, rl-baselines3-zoo style (script keys as in sac.yml).
Alkylation-v1:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 8
  history: 4
  normalize: {norm_obs: true, norm_reward: false}
  eval_freq: 20000
  eval_episodes: 16
  checkpoint_freq: 50000
  noise_type: normal
  noise_std: 0.1
  learning_rate: 1.0e-3
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 2
  policy_kwargs: {net_arch: [128, 128]}
