"""What an agent sees and how it is trained on it: the vectorised training env
(:mod:`~agents.env.vec_env`), the agents' designs (:mod:`~agents.env.designs`: the observation
an agent reads and the action it gives, e.g. a residual on the observer-PI), the estimator
features (:mod:`~agents.env.features`) and the validation callback
(:mod:`~agents.env.callbacks`)."""
