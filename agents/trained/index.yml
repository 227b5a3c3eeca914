agents:
  ppo_mixed:
    path: ppo_mixed
    algo: ppo
    scenario: nominal,load,uncertain,startup
    seed: 0
    timesteps: 1007616
    model_timesteps: 400000
    wall_time_s: 501.4
    best_validation_isec: 364.57
    command: python train.py --algo ppo --scenario nominal,load,uncertain,startup
      --seed 0 --timesteps 1000000 --out runs/ --no-progress
  ppo_all:
    path: ppo_all
    algo: ppo
    scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress
    seed: 0
    timesteps: 1007616
    model_timesteps: 600000
    wall_time_s: 297.0
    best_validation_isec: 363.54
    command: python train.py --algo ppo --scenario nominal,load,uncertain,noisy,delayed,cascade,startup,stress
      --seed 0 --timesteps 1000000 --history 8 --name ppo_all_h8_s0 --out runs/ --no-progress
