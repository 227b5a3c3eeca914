"""Stable-Baselines3 agents for Alkylation-v1: training, loading and the shipped models.

The leaderboard's entry points::

    from agents import shipped_agents, load_policy
    for name, run in shipped_agents().items():      # {"sac_load": Path(".../agents/trained/sac_load"), ...}
        policy = load_policy(run)                   # ValueError for a folder that is not a run
        actions, state = policy.predict(obs_batch, state=None, episode_start=None, deterministic=True)

Training is ``python train.py --algo sac --scenario load --seed 0`` (see :mod:`agents.online.training`).
"""

from __future__ import annotations

import agents.env.features
import agents.env.physical  # noqa: F401  (registers the ``physical`` design with DESIGNS)
from agents import moved
from agents.files.policy import AgentPolicy, load_policy, read_run_config
from agents.files.shipped import INDEX_FILE, TRAINED_DIR, shipped_agents

moved.install()  # the flat layout's module paths (agents.training, ...) keep working


def register_shipped() -> None:
    """Register the shipped agents with the leaderboard, and :func:`load_policy` as the loader
    of a model path given on the command line (the provider ``evaluate.py`` names:
    ``"agents:register_shipped"``)."""
    from alkyl_gym.leaderboard import register_agent_loader, register_policy

    register_agent_loader("agents:load_policy")
    for name, run in shipped_agents().items():
        # the challenger (agents/README.md) meets the rival NMPC on every family
        role = "contender" if name == "challenger" else None
        register_policy(name, "agents:load_policy", kind="agent", path=run, role=role)


__all__ = [
    "INDEX_FILE",
    "TRAINED_DIR",
    "AgentPolicy",
    "load_policy",
    "read_run_config",
    "register_shipped",
    "shipped_agents",
]
