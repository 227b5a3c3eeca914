"""Learning from a teacher: DAgger (:mod:`~agents.imitation.dagger`: a teacher labels the
student's states) and DAgger over plants drawn from a declared physical distribution
(:mod:`~agents.imitation.physical`)."""
