"""What the learners share, below all three: validation during training and best-model saving
(:mod:`~agents.common.callbacks`) and the hyperparameter tables with the training checks
(:mod:`~agents.common.hyperparams`, ``agents/hyperparams/<algo>.yml``)."""
