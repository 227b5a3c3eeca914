"""Offline learning: Minari datasets of the plant (:mod:`~agents.offline.datasets`, ``python -m
agents.datasets``), BC and IQL on them (:mod:`~agents.offline.learn`) and the offline agents'
policy files (:mod:`~agents.files.offline_policy`)."""

# the names of the former module agents.offline (now agents.offline.learn) are given by
# agents/moved.py, with a warning
