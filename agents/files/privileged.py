"""The asymmetric actor-critic: a PPO critic that reads what the plant hides, an actor that cannot.

In simulation the truth is free at training time. With the PPO hyperparameter
``privileged_critic: true`` the training env (:class:`~agents.env.vec_env.AlkylationSB3VecEnv`)
appends :data:`SIGNALS` to every observation row, after the design's features, and the policy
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

The privileged signals, each O(1), from the env's ``info`` (the true plant, over the interval
just simulated) and the nominal model of the scenario (what a controller may know):

==================  =========================================================================
``temperature``     the true temperature error ``(T − T_ref) / TEMP_SCALE`` (no noise, no
                    measurement delay)
``heat_generation`` the true heat generation over the nominal plant's at the setpoint, ``η / η_nom``
``coolant_lag``     the coolant delivered to the jacket minus the command, over ``TEMP_SCALE``
                    (non-zero only under a refrigeration lag)
``theta`` …         the interval's plant parameters relative to the nominal ones,
``kLaV``            ``p / p_nom − 1``: ``theta``, ``x12_in``, ``x_h``, ``HX`` (the feed and the
                    acid: load disturbances), ``beta``, ``gamma``, ``kLaV`` (the uncertain
                    enthalpy, jacket and mass transfer); ``T_in`` as ``(T_in − T_in,nom) /
                    TEMP_SCALE``
``kinetics``        the mean over the reactions of ``ln(k_j / k_j,nom)`` at the setpoint
                    temperature, ``k_j = A_j exp(−E_j / (R T_ref))``: one number for the
                    uncertain kinetics (17 factors and 17 shifts)
==================  =========================================================================

Left out: the 21 concentrations of ``info["state"]`` (their effect on the energy balance is
``η``, which is in), and ``Kd``, ``Ha`` (no scenario family varies them).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor

from agents import registry
from agents.files.safe_io import ObsNormalizer, SavedModel
from alkyl_gym.env import TEMP_SCALE
from alkyl_gym.physics.kinetics import R_GAS
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.physics.params import (
    DEFAULT_PARAMS,
    P_A,
    P_BETA,
    P_E,
    P_GAMMA,
    P_HX,
    P_KLAV,
    P_THETA,
    P_TIN,
    P_X12IN,
    P_XH,
    ReactorParams,
)
from baselines.controllers import nominal_heat_generation

#: The relative parameters, by name and column of ``ReactorParams.packed``.
RELATIVE_PARAMS: dict[str, int] = {
    "theta": P_THETA,
    "x12_in": P_X12IN,
    "x_h": P_XH,
    "HX": P_HX,
    "beta": P_BETA,
    "gamma": P_GAMMA,
    "kLaV": P_KLAV,
}
#: The privileged columns, in order (the module docstring says what each is).
SIGNALS: tuple[str, ...] = (
    "temperature",
    "heat_generation",
    "coolant_lag",
    *RELATIVE_PARAMS,
    "T_in",
    "kinetics",
)
#: The info keys the signals are computed from: what a deployed policy must never need.
INFO_KEYS: tuple[str, ...] = (
    "temperature",
    "setpoint",
    "heat_generation",
    "coolant",
    "coolant_command",
    "params",
)


class PrivilegedSignals:
    """The privileged columns of a batch of reactors of one scenario, from the env's info.

    Args:
        nominal: The scenario's nominal plant (what a controller may know), the reference of
            every relative signal.
    """

    def __init__(self, nominal: ReactorParams = DEFAULT_PARAMS) -> None:
        p = nominal.packed
        self.eta_nom = abs(nominal_heat_generation(nominal)) or 1.0
        default = DEFAULT_PARAMS.packed
        cols = list(RELATIVE_PARAMS.values())
        # a concentration may be 0 in a scenario file's nominal plant: then relative to the default
        self.scale = np.where(p[cols] > 0, p[cols], default[cols])
        self.p_nom = p[cols].copy()
        self.T_in_nom = float(p[P_TIN])
        self.log_k_nom = self._log_k(p[None, :])

    @staticmethod
    def _log_k(params: np.ndarray) -> np.ndarray:
        """``ln k_j`` at the setpoint temperature, (N, reactions)."""
        return np.log(params[:, P_A:P_E]) - params[:, P_E:] / (R_GAS * SETPOINT)

    def __call__(self, info: Mapping[str, Any]) -> np.ndarray:
        """The (N, len(SIGNALS)) float32 signals of the N reactors whose batch info is ``info``.

        Raises:
            KeyError: ``info`` lacks a key of :data:`INFO_KEYS` (a stripped info).
            ValueError: a signal is not finite (the env never reports a NaN; this says if it did).
        """
        missing = [k for k in INFO_KEYS if k not in info]
        if missing:
            raise KeyError(
                f"the privileged signals need info keys {missing}: not in {sorted(info)}"
            )
        params = np.atleast_2d(np.asarray(info["params"], dtype=np.float64))
        T, sp = np.asarray(info["temperature"], float), np.asarray(info["setpoint"], float)
        eta = np.asarray(info["heat_generation"], float)
        lag = np.asarray(info["coolant"], float) - np.asarray(info["coolant_command"], float)
        cols = list(RELATIVE_PARAMS.values())
        out = np.column_stack(
            [
                (T - sp) / TEMP_SCALE,
                eta / self.eta_nom,
                lag / TEMP_SCALE,
                (params[:, cols] - self.p_nom) / self.scale,
                (params[:, P_TIN] - self.T_in_nom) / TEMP_SCALE,
                np.mean(self._log_k(params) - self.log_k_nom, axis=1),
            ]
        )
        if not np.all(np.isfinite(out)):
            bad = sorted({SIGNALS[j] for j in np.nonzero(~np.isfinite(out))[1]})
            raise ValueError(f"privileged signals {bad} are not finite")
        return out.astype(np.float32)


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


__all__ = [
    "INFO_KEYS",
    "SIGNALS",
    "PrivilegedCriticPolicy",
    "PrivilegedSignals",
    "actor_only",
    "deployable",
    "deployable_model",
]
