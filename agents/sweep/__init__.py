"""Many runs at once: Ray Tune sweeps (:mod:`~agents.sweep.tune`, ``python -m agents.sweep``),
their search space (:mod:`~agents.sweep.space`) and results table
(:mod:`~agents.sweep.report`), and the comparison of finished runs
(:mod:`~agents.sweep.compare`, ``python -m agents.compare``)."""

from typing import Any


def __getattr__(name: str) -> Any:
    """The names of the former module ``agents.sweep`` (now :mod:`agents.sweep.tune`), warning."""
    import importlib
    import warnings

    tune = importlib.import_module("agents.sweep.tune")
    if name.startswith("__") or not hasattr(tune, name):
        raise AttributeError(f"module 'agents.sweep' has no attribute {name!r}")
    warnings.warn(
        f"agents.sweep.{name} moved to agents.sweep.tune.{name}", DeprecationWarning, stacklevel=2
    )
    return getattr(tune, name)
