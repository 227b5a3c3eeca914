"""Online RL with Stable-Baselines3 and sb3-contrib: the hyperparameter tables
(:mod:`~agents.online.hyperparams`, ``agents/hyperparams/<algo>.yml``) and the training loop
(:mod:`~agents.online.training`: :func:`~agents.online.training.train` and ``resume``)."""
