"""The algorithms a run may name (``config.yml``'s ``algo``), by name: SB3's and sb3-contrib's.

``recurrent_ppo`` is sb3-contrib's ``RecurrentPPO`` (rl-baselines3-zoo calls it ``ppo_lstm``):
PPO with an LSTM before the actor's and the critic's heads. Its memory is carried from step to
step by the caller (the policy's ``predict`` takes and returns the LSTM state), so a deployed
recurrent agent keeps it in ``predict``'s ``state`` beside the design's
(:class:`agents.files.policy.AgentPolicy`).
"""

from __future__ import annotations

from typing import Any

from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

from alkyl_gym._util import did_you_mean

ALGOS: dict[str, type[BaseAlgorithm]] = {
    "ppo": PPO,
    "recurrent_ppo": RecurrentPPO,
    "sac": SAC,
    "td3": TD3,
}

#: Each algorithm's MLP policy name (what ``hyperparams/<algo>.yml``'s ``policy`` holds).
MLP_POLICY = {
    "ppo": "MlpPolicy",
    "recurrent_ppo": "MlpLstmPolicy",
    "sac": "MlpPolicy",
    "td3": "MlpPolicy",
}


def check_algo(algo: str) -> None:
    """Raises ValueError for an algorithm not in :data:`ALGOS` (with a close match if any)."""
    if algo not in ALGOS:
        hint = did_you_mean(algo, ALGOS)
        raise ValueError(f"unknown algorithm {algo!r}{hint}; known: {', '.join(ALGOS)}")


def lstm_of(policy: Any) -> Any:
    """The actor's ``torch.nn.LSTM`` of a recurrent SB3 policy, or None for a feed-forward one."""
    return getattr(policy, "lstm_actor", None)
