"""Learning from a teacher: DAgger (:mod:`~agents.imitation.dagger`: a teacher labels the
student's states), PPO fine-tuning of a student (:mod:`~agents.imitation.finetune`) and the
asymmetric actor-critic whose critic reads the true plant in training
(:mod:`~agents.imitation.privileged`)."""
