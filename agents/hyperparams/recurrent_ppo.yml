# RecurrentPPO (sb3-contrib; rl-baselines3-zoo's ppo_lstm) on Alkylation-v1, rl-baselines3-zoo
# style (script keys as in sac.yml). What the LSTM reads each step is the residual design's window
# (measurement, setpoint, last coolant; newest first) and the observer-PI's request and
# heat-generation estimate. The window is kept beside the LSTM's memory: without it (history 0)
# the worst family, `delayed`, drifted to 1.10-1.11x the observer-PI by 100k steps on seeds 0
# and 1 (validation seeds, nine families), with it 1.00 and 1.03 (agents/README.md).
Alkylation-v1:
  n_timesteps: 1000000
  policy: MlpLstmPolicy
  n_envs: 36                 # four per family of the nine-family mixture
  history: 8                 # the generalist's window
  design: residual           # on the tuned observer-PI: offset-free whatever the LSTM does
  normalize: {norm_obs: true, norm_reward: true}
  eval_freq: 100000
  eval_episodes: 16
  checkpoint_freq: 250000
  n_steps: 128               # 36 x 128 = 4608 steps per update; sequences up to 128 steps long
  batch_size: 1152           # steps per minibatch (4 per update)
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {lstm_hidden_size: 64, n_lstm_layers: 1, enable_critic_lstm: true, net_arch: [64], log_std_init: -1.0}
