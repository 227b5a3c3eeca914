"""Offline learning: Minari datasets of the plant (:mod:`~agents.offline.datasets`, ``python -m
agents.datasets``), BC and IQL on them (:mod:`~agents.offline.learn`) and the offline agents'
policy files (:mod:`~agents.offline.policy`)."""

from agents.moved import forward_names

# the names of the former module agents.offline (now agents.offline.learn), with a warning
__getattr__ = forward_names("agents.offline", "agents.offline.learn")
