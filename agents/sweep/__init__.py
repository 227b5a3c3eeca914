"""Many runs at once: Ray Tune sweeps (:mod:`~agents.sweep.tune`, ``python -m agents.sweep``),
their search space (:mod:`~agents.sweep.space`) and results table
(:mod:`~agents.sweep.report`), and the comparison of finished runs
(:mod:`~agents.sweep.compare`, ``python -m agents.compare``)."""

# the names of the former module agents.sweep (now agents.sweep.tune) are given by
# agents/moved.py, with a warning
