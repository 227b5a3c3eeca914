"""Online RL with Stable-Baselines3 and sb3-contrib: the training loop
(:mod:`~agents.online.training`: :func:`~agents.online.training.train` and ``resume``) and PPO
fine-tuning of a student (:mod:`~agents.online.finetune`); the hyperparameter tables are
shared with the other learners (:mod:`~agents.common.hyperparams`)."""
