"""The algorithms a run may name (``config.yml``'s ``algo``), by name: SB3's and sb3-contrib's."""

from __future__ import annotations

import difflib

from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "td3": TD3}


def check_algo(algo: str) -> None:
    """Raises ValueError for an algorithm not in :data:`ALGOS` (with a close match if any)."""
    if algo not in ALGOS:
        close = difflib.get_close_matches(algo, list(ALGOS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"unknown algorithm {algo!r}{hint}; known: {', '.join(ALGOS)}")
