"""The algorithms a run may name (``config.yml``'s ``algo``), by name: SB3's and sb3-contrib's."""

from __future__ import annotations

from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

from alkyl_gym._util import close_match

ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "td3": TD3}


def check_algo(algo: str) -> None:
    """Raises ValueError for an algorithm not in :data:`ALGOS` (with a close match if any)."""
    if algo not in ALGOS:
        close = close_match(algo, ALGOS)
        hint = f" (did you mean {close!r}?)" if close else ""
        raise ValueError(f"unknown algorithm {algo!r}{hint}; known: {', '.join(ALGOS)}")
