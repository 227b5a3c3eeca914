"""The asymmetric actor-critic: a PPO critic that reads what the plant hides, an actor that cannot.

In simulation the truth is free at training time. With the PPO hyperparameter
``privileged_critic: true`` the training env (:class:`~agents.env.vec_env.AlkylationSB3VecEnv`)
appends :data:`~agents.env.signals.SIGNALS` to every observation row, after the design's features, and the policy
is a :class:`PrivilegedCriticPolicy`: separate feature extractors for the two heads
(``share_features_extractor=False``), of which the critic's reads every column and the actor's
passes on the design's columns and **zeros in place of the privileged ones**: the actor's
output is a function of the design's features alone, whatever the privileged columns hold. A
better value estimate (the critic knows the load that the actor has to infer) lowers the
variance of the advantages; the policy it trains still reads only what a controller can see.

What is deployed is the actor alone: :func:`actor_only` rebuilds it as SB3's plain
``ActorCriticPolicy`` over the design's columns (the privileged columns of its first layer,
which only ever multiplied zeros, dropped), with the normalisation statistics of just those
columns. Validation during training scores that policy, and every ``policy.pt`` +
``policy.json`` a run writes holds it, so a loaded agent runs on an env whose ``info`` carries
no privileged key (``tests/test_privileged_critic.py``). SB3's ``model.zip`` +
``vecnormalize.pkl`` keep the whole model, for ``train.py --resume``.

The signals themselves, and the table of what each is: :mod:`agents.env.signals` (the
training env appends them; loading a policy needs only this module).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor

from agents import registry
from agents.files.safe_io import ObsNormalizer, SavedModel


class _ActorFeatures(FlattenExtractor):
    """The actor's features: the first ``n_actor`` columns, zeros for the rest.

    Zeros rather than the columns times a mask: ``0 * inf`` is NaN, a zero is a zero. The width
    stays the observation's, so SB3's one ``MlpExtractor`` serves both heads.
    """

    def __init__(self, observation_space: spaces.Box, n_actor: int) -> None:
        super().__init__(observation_space)
        self.n_actor = int(n_actor)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        flat = self.flatten(observations)
        return th.nn.functional.pad(flat[:, : self.n_actor], (0, flat.shape[1] - self.n_actor))


class PrivilegedCriticPolicy(ActorCriticPolicy):
    """SB3's ``ActorCriticPolicy`` whose actor reads only the first ``n_actor`` columns.

    Args:
        n_actor: The design's features (``Design.obs_size``), the columns before the
            privileged ones.
        share_features_extractor: Must be False (the two heads read different columns).
        **kwargs: As ``ActorCriticPolicy`` (``net_arch``, ``log_std_init``, ...).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Any,
        n_actor: int = 0,
        share_features_extractor: bool = False,
        **kwargs: Any,
    ) -> None:
        if share_features_extractor:
            raise ValueError("a privileged critic needs share_features_extractor=False")
        if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
            raise ValueError(f"a privileged critic needs a flat Box, got {observation_space!r}")
        width = int(observation_space.shape[0])
        if isinstance(n_actor, bool) or not isinstance(n_actor, int) or not 0 < n_actor < width:
            raise ValueError(
                f"`n_actor` must be an integer in 1..{width - 1} (the design's columns before "
                f"the privileged ones), got {n_actor!r}"
            )
        self.n_actor = n_actor
        super().__init__(
            observation_space, action_space, lr_schedule, share_features_extractor=False, **kwargs
        )
        # the actor's extractor (the base built a plain one; it has no weights to lose)
        self.features_extractor = _ActorFeatures(observation_space, n_actor)
        self.pi_features_extractor = self.features_extractor

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(n_actor=self.n_actor, share_features_extractor=False)
        return data


def actor_only(
    policy: PrivilegedCriticPolicy, normalizer: ObsNormalizer | None
) -> tuple[ActorCriticPolicy, ObsNormalizer | None]:
    """The deployable actor of ``policy``: SB3's plain ``ActorCriticPolicy`` over the design's
    ``policy.n_actor`` columns, and ``normalizer`` cut to those columns.

    The actor's weights are copied (its first layer without the privileged columns, which only
    ever multiplied zeros), so its actions are the training actor's. Its value head is the
    critic's with the privileged inputs at 0, i.e. at their training mean under observation
    normalisation: a starting point for fine-tuning, not used to act.
    """
    n = policy.n_actor
    box = policy.observation_space
    assert isinstance(box, spaces.Box)
    space = spaces.Box(box.low[:n], box.high[:n], (n,), np.float32)
    kwargs = {
        k: v
        for k, v in policy._get_constructor_parameters().items()
        if k not in ("observation_space", "action_space", "lr_schedule", "n_actor")
    }
    kwargs["share_features_extractor"] = True
    actor = ActorCriticPolicy(space, policy.action_space, lambda _: 0.0, **kwargs)
    target = actor.state_dict()
    cut = {}
    for key, value in policy.state_dict().items():
        if key not in target:
            continue  # none in practice: the extractors (flatten) hold no weights
        # the first layer of each head reads the whole row; the actor's reads the design's
        cut[key] = value.detach().clone()[..., : target[key].shape[-1]]
        if cut[key].shape != target[key].shape:
            raise ValueError(f"cannot cut {key} of shape {tuple(value.shape)} to the actor's")
    actor.load_state_dict(cut)
    actor.set_training_mode(False)
    if normalizer is not None:
        normalizer = dataclasses.replace(
            normalizer, mean=normalizer.mean[:n], var=normalizer.var[:n]
        )
    return actor, normalizer


def deployable(
    policy: Any, algo: str, normalizer: ObsNormalizer | None
) -> tuple[Any, ObsNormalizer | None]:
    """(the SB3 policy to write or score, its normaliser): ``policy`` as it is, or for a
    :class:`PrivilegedCriticPolicy` its :func:`actor_only`."""
    if isinstance(policy, PrivilegedCriticPolicy):
        if not registry.get(algo).privileged_critic:
            raise ValueError(f"a privileged critic is a PPO policy, not {algo}'s")
        return actor_only(policy, normalizer)
    return policy, normalizer


def deployable_model(model: Any, normalizer: ObsNormalizer | None) -> tuple[Any, Any]:
    """An SB3 model (or :class:`~agents.files.safe_io.SavedModel`) and its normaliser as
    :class:`~agents.files.policy.AgentPolicy` takes them: a privileged model's actor, else as given."""
    if not isinstance(model.policy, PrivilegedCriticPolicy):
        return model, normalizer
    actor, normalizer = actor_only(model.policy, normalizer)
    return SavedModel("ppo", actor), normalizer


__all__ = ["PrivilegedCriticPolicy", "actor_only", "deployable", "deployable_model"]
