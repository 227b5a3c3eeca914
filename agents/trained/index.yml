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
    env_id: Alkylation-v0
    commit: 6caad8dcb5ed4607a4c7f22a8cb84cc037009be0
    modified: unknown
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
    env_id: Alkylation-v0
    commit: f43d93ba42237b126d9bd91ce8498932f3d8c428
    modified: unknown
  sac_mixed:
    path: sac_mixed
    algo: sac
    scenario: nominal,load,uncertain,startup
    seed: 0
    timesteps: 150000
    model_timesteps: 100000
    wall_time_s: 242.3
    best_validation_isec: 343.5
    command: python train.py --algo sac --scenario nominal,load,uncertain,startup
      --seed 0 --timesteps 150000 --hyperparams gradient_steps=1 eval_freq=10000 --name
      sac_mixed_150k_s0 --out runs/ --no-progress
    env_id: Alkylation-v0
    commit: 232c3a0a5566dab51a3b10e8b447e762ec5cd4da
    modified: alkyl_gym/leaderboard.py
  generalist:
    path: generalist
    algo: ppo
    scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
    seed: 1
    timesteps: 1502208
    model_timesteps: 100008
    wall_time_s: 698.2
    best_validation_worst: 0.9787
    design: residual
    command: python train.py --algo ppo --scenario nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
      --design residual --history 8 --seed 1 --timesteps 1500000 --n-envs 36 --name
      generalist_h8_s1 --out runs/ --no-progress --hyperparams eval_freq=100000 eval_episodes=32
      validation_score=worst reward_balance=true checkpoint_freq=500000
    env_id: Alkylation-v1
    commit: f1dfbe80b2979697f8e5c174ab656ba780b6549f
    modified: none
  iql_historian:
    path: iql_historian
    algo: iql
    scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
    seed: 0
    timesteps: 0
    model_timesteps: 0
    wall_time_s: 878.6
    best_validation_ratio: 0.9893
    design: residual
    datasets:
    - alkyl_gym/nominal/historian-v0
    - alkyl_gym/load/historian-v0
    - alkyl_gym/uncertain/historian-v0
    - alkyl_gym/noisy/historian-v0
    - alkyl_gym/delayed/historian-v0
    - alkyl_gym/cascade/historian-v0
    - alkyl_gym/startup/historian-v0
    - alkyl_gym/stress/historian-v0
    - alkyl_gym/shifted/historian-v0
    updates: 10000
    model_updates: 10000
    command: python train.py --algo iql --scenario all --dataset historian --dataset-root
      datasets --seed 0 --out runs22 --name iql_historian_s0
    env_id: Alkylation-v1
    commit: c13d46232f3e6b345c560454f231cd96dd95c8b1
    modified: none
  iql_historian_steptests:
    path: iql_historian_steptests
    algo: iql
    scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
    seed: 0
    timesteps: 0
    model_timesteps: 0
    wall_time_s: 894.6
    best_validation_ratio: 0.9657
    design: residual
    datasets:
    - alkyl_gym/nominal/historian-v0
    - alkyl_gym/load/historian-v0
    - alkyl_gym/uncertain/historian-v0
    - alkyl_gym/noisy/historian-v0
    - alkyl_gym/delayed/historian-v0
    - alkyl_gym/cascade/historian-v0
    - alkyl_gym/startup/historian-v0
    - alkyl_gym/stress/historian-v0
    - alkyl_gym/shifted/historian-v0
    - alkyl_gym/nominal/step-tests-v0
    - alkyl_gym/load/step-tests-v0
    - alkyl_gym/uncertain/step-tests-v0
    - alkyl_gym/noisy/step-tests-v0
    - alkyl_gym/delayed/step-tests-v0
    - alkyl_gym/cascade/step-tests-v0
    - alkyl_gym/startup/step-tests-v0
    - alkyl_gym/stress/step-tests-v0
    - alkyl_gym/shifted/step-tests-v0
    updates: 10000
    model_updates: 2500
    command: python train.py --algo iql --scenario all --dataset historian step-tests
      --dataset-root datasets --seed 0 --out runs22 --name iql_hist_steps_s0
    env_id: Alkylation-v1
    commit: c13d46232f3e6b345c560454f231cd96dd95c8b1
    modified: none
  challenger:
    path: challenger
    algo: dagger
    scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
    seed: 0
    timesteps: 97200
    model_timesteps: 97200
    wall_time_s: 996.2
    best_validation_ratio: 0.8111
    design: estimator
    teacher: nmpc_oracle
    label_budget: 97200
    labels_used: 97200
    teacher_wall_s: 716.9
    command: 'python train.py --algo dagger --teacher nmpc_oracle --labels 97200 --scenario
      nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted --seed 0
      --n-envs 9 --history 8 --design estimator --out runs --name challenger_s0 --no-progress
      --hyperparams ''design_kwargs={scale: 5.0}'' eval_episodes=16 eval_every=2'
    env_id: Alkylation-v1
    commit: 3add2426b26c25682f5f80291b7a57a2a2c923ff
    modified: agents/compare.py, agents/training.py
  challenger_robust:
    path: challenger_robust
    algo: dagger
    scenario: agents/data/physical_distribution.yaml
    seed: 0
    timesteps: 64800
    model_timesteps: 51840
    wall_time_s: 634.2
    best_validation_ratio: 0.8598
    design: physical
    teacher: nmpc
    label_budget: 64800
    labels_used: 64800
    teacher_wall_s: 424.6
    command: 'python train.py --algo dagger --teacher nmpc --labels 64800 --scenario
      agents/data/physical_distribution.yaml --seed 0 --n-envs 9 --history 8 --design
      physical --out runs/physical --name robust_s0 --no-progress --hyperparams ''design_kwargs={scale:
      10.0}'' eval_episodes=16 eval_every=2 resume=true oracle_max_delay=1'
    env_id: Alkylation-v1
    commit: 96d264f1f798b2a143bce2ed9746596e67035006
    modified: none
  challenger_finetuned:
    path: challenger_finetuned
    algo: ppo
    scenario: nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
    seed: 1
    timesteps: 1216512
    model_timesteps: 1058292
    wall_time_s: 2462.0
    best_validation_ratio: 0.8275
    design: physical
    teacher: nmpc
    label_budget: 64800
    labels_used: 64800
    teacher_wall_s: 424.6
    fine_tuned_from: robust_s0
    command: 'python train.py --algo dagger --teacher nmpc --labels 64800 --scenario
      agents/data/physical_distribution.yaml --seed 0 --n-envs 9 --history 8 --design
      physical --out runs/physical --name robust_s0 --no-progress --hyperparams ''design_kwargs={scale:
      10.0}'' eval_episodes=16 eval_every=2 resume=true oracle_max_delay=1 && python
      train.py --algo ppo --init runs/physical/robust_s0 --scenario nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted
      --timesteps 300000 --n-envs 36 --out runs/ft --no-progress --seed 1 --name kl_s1
      --hyperparams ''policy_kwargs={net_arch: [128, 128], log_std_init: -2.0}'' learning_rate=1e-4
      critic_warmup=50000 eval_freq=50000 eval_episodes=16 validation_score=ratio
      reward_balance=true checkpoint_freq=100000 actor_ramp=50000 prior_coef=10 prior_half_life=100000
      && python train.py --resume runs/ft/kl_s1 --timesteps 300000 --no-progress &&
      python train.py --resume runs/ft/kl_s1 --timesteps 600000 --no-progress'
    env_id: Alkylation-v1
    commit: 2cedc5b36cdba03d684c2ed9a2729feb493a5dfc
    modified: none
