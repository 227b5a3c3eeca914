"""The algorithms a run may name (``train.py --algo``, ``config.yml``'s ``algo``), in one registry.

Each :class:`Algorithm` says what kind of learner it is (``online``: an SB3 or sb3-contrib
algorithm trained on the env; ``offline``: learnt from Minari datasets alone; ``distill``: a
student labelled by a teacher) and what it can do; the trainer of each kind is
:data:`agents.cli.TRAINERS`. ``train.py``'s parser and dispatch, the policy loader, export,
sweeps and the docs read this table; nothing else names an algorithm. Adding an SB3 one is one :func:`register` call (and its
``hyperparams/<name>.yml``); a new kind of learner is its module plus its trainer in
:data:`agents.cli.TRAINERS`::

    register(Algorithm("a2c", "online", sb3_class="stable_baselines3:A2C", policy="MlpPolicy"))

``recurrent_ppo`` is sb3-contrib's ``RecurrentPPO`` (rl-baselines3-zoo calls it ``ppo_lstm``):
PPO with an LSTM before the actor's and the critic's heads. Its memory is carried from step to
step by the caller (the policy's ``predict`` takes and returns the LSTM state), so a deployed
recurrent agent keeps it in ``predict``'s ``state`` beside the design's
(:class:`agents.files.policy.AgentPolicy`).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from alkyl_gym.util import did_you_mean

#: The kinds of learner, and what each one learns from.
KINDS = {
    "online": "an SB3 algorithm trained on the env (train.py --algo NAME)",
    "offline": "learnt from Minari datasets alone (train.py --algo NAME --dataset ...)",
    "distill": "a student labelled by a teacher on its own states (train.py --algo NAME --teacher ...)",
}


@dataclass(frozen=True)
class Algorithm:
    """One algorithm: its name, kind and abilities.

    Attributes:
        name: what ``--algo`` and ``config.yml`` call it.
        kind: one of :data:`KINDS`.
        sb3_class: ``"module:Class"`` of an online algorithm (loaded on first use).
        policy: its MLP policy's name (what ``hyperparams/<algo>.yml``'s ``policy`` holds).
        finetune: ``--init RUN`` can start it from a student's or a run's policy.
        privileged_critic: it can train an asymmetric critic (``privileged_critic=true``).
        summary: one line for ``--help`` and the docs.
    """

    name: str
    kind: str
    sb3_class: str | None = None
    policy: str | None = None
    finetune: bool = False
    privileged_critic: bool = False
    summary: str = ""

    def load_class(self) -> Any:
        """The SB3 class of an online algorithm (``PPO``, ``SAC``, ...)."""
        if self.sb3_class is None:
            raise ValueError(f"{self.name} is an {self.kind} algorithm, not an SB3 class")
        return _load(self.sb3_class)


def _load(target: str) -> Any:
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


#: Every registered algorithm, by name (registration order: the order ``--help`` lists them).
ALGORITHMS: dict[str, Algorithm] = {}


def register(algo: Algorithm) -> Algorithm:
    """Add ``algo`` to the registry; ValueError for a clash or an unknown kind."""
    if algo.kind not in KINDS:
        raise ValueError(f"{algo.name}: kind must be one of {', '.join(KINDS)}, got {algo.kind!r}")
    if algo.name in ALGORITHMS:
        raise ValueError(f"an algorithm named {algo.name!r} is registered already")
    if algo.kind == "online" and (algo.sb3_class is None or algo.policy is None):
        raise ValueError(f"{algo.name}: an online algorithm needs sb3_class and policy")
    ALGORITHMS[algo.name] = algo
    return algo


def get(name: str, kind: str | None = None) -> Algorithm:
    """The algorithm registered as ``name`` (of ``kind``, if given).

    Raises:
        ValueError: naming the registered ones (with a close match if any).
    """
    known = names(kind)
    if name not in known:
        hint = did_you_mean(name, known)
        raise ValueError(f"unknown algorithm {name!r}{hint}; known: {', '.join(known)}")
    return ALGORITHMS[name]


def names(kind: str | None = None) -> list[str]:
    """The registered names (of one kind, if given)."""
    return [n for n, a in ALGORITHMS.items() if kind is None or a.kind == kind]


def check_algo(algo: str) -> None:
    """Raises ValueError for a name that is not a registered online algorithm."""
    get(algo, "online")


def lstm_of(policy: Any) -> Any:
    """The actor's ``torch.nn.LSTM`` of a recurrent SB3 policy, or None for a feed-forward one."""
    return getattr(policy, "lstm_actor", None)


for _algo in (
    Algorithm(
        "ppo",
        "online",
        "stable_baselines3:PPO",
        "MlpPolicy",
        finetune=True,
        privileged_critic=True,
        summary="PPO (on-policy actor-critic)",
    ),
    Algorithm(
        "recurrent_ppo",
        "online",
        "sb3_contrib:RecurrentPPO",
        "MlpLstmPolicy",
        summary="sb3-contrib's RecurrentPPO (PPO with an LSTM)",
    ),
    Algorithm(
        "sac",
        "online",
        "stable_baselines3:SAC",
        "MlpPolicy",
        summary="SAC (off-policy, entropy-regularised)",
    ),
    Algorithm(
        "td3",
        "online",
        "stable_baselines3:TD3",
        "MlpPolicy",
        summary="TD3 (off-policy, deterministic)",
    ),
    Algorithm("bc", "offline", summary="behaviour cloning of a dataset's actions"),
    Algorithm("iql", "offline", summary="implicit Q-learning (TorchRL's loss)"),
    Algorithm("dagger", "distill", summary="DAgger: a teacher labels the student's states"),
):
    register(_algo)


class _OnlineClasses(Mapping[str, Any]):
    """``ALGOS[name]``: the SB3 class of each registered online algorithm, imported on first use."""

    def __getitem__(self, key: str) -> Any:
        if key not in names("online"):
            raise KeyError(key)
        return get(key, "online").load_class()

    def __iter__(self) -> Iterator[str]:
        return iter(names("online"))

    def __len__(self) -> int:
        return len(names("online"))


#: The online algorithms' SB3 classes by name (read from the registry).
ALGOS: Mapping[str, Any] = _OnlineClasses()

#: Each online algorithm's MLP policy name (read from the registry).
MLP_POLICY = {a.name: a.policy for a in ALGORITHMS.values() if a.kind == "online"}


def algo_name(model: Any) -> str:
    """The :data:`ALGOS` key of ``model``'s algorithm (an SB3 model; a subclass, such as
    :class:`~agents.online.regularised.PriorRegularisedPPO`, saves as its base: its policy and
    files are the base's)."""
    for name, cls in ALGOS.items():
        if type(model) is cls:
            return name
    for name, cls in ALGOS.items():
        if isinstance(model, cls):
            return name
    raise ValueError(f"{type(model).__name__} is not one of {', '.join(ALGOS)}")
