# PPO on Alkylation-v1, rl-baselines3-zoo style (script keys as in sac.yml). Many envs: the
# batched engine makes env steps cheap, so PPO's on-policy appetite costs little.
Alkylation-v1:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 32
  history: 4
  normalize: {norm_obs: true, norm_reward: true}
  eval_freq: 100000
  eval_episodes: 16
  checkpoint_freq: 250000
  n_steps: 256               # 32 x 256 = 8192 steps per update
  batch_size: 512
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: false
  policy_kwargs: {net_arch: [128, 128], log_std_init: -1.0}
  # true: an asymmetric actor-critic (agents/files/privileged.py): the critic also reads the true
  # plant (heat generation, temperature, parameters) in training; the actor, and so the
  # deployed policy, only the design's features
  privileged_critic: false
