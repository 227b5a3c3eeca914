"""Offline learning: Minari datasets of the plant (:mod:`~agents.offline.datasets`, ``python -m
agents.datasets``), BC and IQL on them (:mod:`~agents.offline.learn`) and the offline agents'
policy files (:mod:`~agents.offline.policy`)."""

from typing import Any


def __getattr__(name: str) -> Any:
    """The names of the former module ``agents.offline`` (now :mod:`agents.offline.learn`)."""
    import importlib
    import warnings

    learn = importlib.import_module("agents.offline.learn")
    if name.startswith("__") or not hasattr(learn, name):
        raise AttributeError(f"module 'agents.offline' has no attribute {name!r}")
    warnings.warn(
        f"agents.offline.{name} moved to agents.offline.learn.{name}",
        DeprecationWarning,
        stacklevel=2,
    )
    return getattr(learn, name)
