"""What an agent sees and does: the agents' designs (:mod:`~agents.env.designs`: the observation
an agent reads and the action it gives, e.g. a residual on the observer-PI), the estimator and
physical designs (:mod:`~agents.env.features`, :mod:`~agents.env.physical`), the training
mixture (:mod:`~agents.env.mixture`), the vectorised training env (:mod:`~agents.env.vec_env`)
and the privileged signals it can append (:mod:`~agents.env.signals`)."""
