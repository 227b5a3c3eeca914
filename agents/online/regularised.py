"""PPO that fine-tunes a distilled student without forgetting it: a penalty toward the prior.

PPO from a DAgger student (:mod:`agents.online.finetune`) starts where imitation stopped,
but its first policy updates follow advantages from a critic that has seen a few rollouts, and
they can undo in a few updates what the student learnt from thousands of teacher labels (the
earlier fine-tuning runs fell from 0.83 to 0.85–0.91 on validation right after the warm-up).
:class:`PriorRegularisedPPO` adds two safeguards on top of the critic warm-up:

1. **a penalty toward the frozen prior**: PPO's loss gains
   ``w(t) · E_s[ KL(π_θ(·|s) ‖ π_prior(·|s)) ]`` over the rollout's states, where the prior is
   the student as loaded (its own ``policy.pt``), frozen. Both are Gaussians with the fine-tuned
   policy's standard deviation σ (held fixed inside the penalty), so the KL is
   ``Σ (μ_θ − μ_prior)² / (2 σ²)``: a behaviour-cloning loss toward the prior's mean, scaled by
   the exploration noise. The weight starts at ``prior_coef`` and halves every
   ``prior_half_life`` env steps after the warm-up (0: it never decays), so the prior holds the
   policy while the critic is still poor and lets go as it improves;
2. **an actor learning rate that ramps up from zero**: after ``critic_warmup`` steps the actor's
   parameter group gets ``lr · min(1, (t − warmup) / actor_ramp)``, the critic's the full
   ``lr`` throughout.

With ``prior_coef = 0`` and ``actor_ramp = 0`` the class is SB3's PPO, update for update. The
prior is not saved in ``model.zip``: :func:`attach_prior` reads it again from the student's
safe files when a run is resumed. The actor alone is deployed, as for any PPO run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F

from agents.common.hyperparams import TrainingError
from agents.online.finetune import ACTOR_PREFIXES, student_folder

#: The hyperparameters (script keys) that make a PPO run a :class:`PriorRegularisedPPO` run.
PRIOR_KEYS = ("prior_coef", "prior_half_life", "actor_ramp")


def uses_prior(hp: dict[str, Any]) -> bool:
    """Whether ``hp`` asks for the penalty or the actor's ramp (a PPO run from ``--init``)."""
    return float(hp.get("prior_coef", 0.0) or 0.0) > 0 or int(hp.get("actor_ramp", 0) or 0) > 0


def _actor_mean(policy: ActorCriticPolicy, obs: th.Tensor) -> th.Tensor:
    """The mean action of ``policy``'s Gaussian at ``obs`` (normalised observations)."""
    features = policy.extract_features(obs, policy.pi_features_extractor)
    assert isinstance(features, th.Tensor)  # separate or shared, one tensor for a Box space
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


class PriorRegularisedPPO(PPO):
    """PPO with a decaying KL penalty toward a frozen prior and an actor learning-rate ramp.

    Args:
        prior_coef: The penalty's initial weight ``w(0)`` (0: no penalty).
        prior_half_life: Env steps after the warm-up over which the weight halves (0: constant).
        actor_ramp: Env steps after the warm-up over which the actor's learning rate rises
            linearly from 0 to the run's (0: the full rate at once).
        critic_warmup: The env steps of the critic warm-up (the actor is held still by
            :class:`~agents.online.finetune.CriticWarmup`; here it only starts the clocks).
        *args, **kwargs: SB3's :class:`~stable_baselines3.PPO`.
    """

    def __init__(
        self,
        *args: Any,
        prior_coef: float = 0.0,
        prior_half_life: int = 0,
        actor_ramp: int = 0,
        critic_warmup: int = 0,
        **kwargs: Any,
    ) -> None:
        if prior_coef < 0 or prior_half_life < 0 or actor_ramp < 0 or critic_warmup < 0:
            raise ValueError(
                "prior_coef, prior_half_life, actor_ramp and critic_warmup must be >= 0, got "
                f"{prior_coef!r}, {prior_half_life!r}, {actor_ramp!r}, {critic_warmup!r}"
            )
        self.prior_coef = float(prior_coef)
        self.prior_half_life = int(prior_half_life)
        self.actor_ramp = int(actor_ramp)
        self.critic_warmup = int(critic_warmup)
        self.prior: ActorCriticPolicy | None = None
        super().__init__(*args, **kwargs)

    # --- the schedules ------------------------------------------------------------------------
    def prior_weight(self) -> float:
        """The penalty's weight now: ``prior_coef``, halved every ``prior_half_life`` steps
        after the warm-up."""
        if self.prior_coef == 0 or self.prior_half_life == 0:
            return self.prior_coef
        elapsed = max(0, self.num_timesteps - self.critic_warmup)
        return self.prior_coef * 0.5 ** (elapsed / self.prior_half_life)

    def actor_lr_scale(self) -> float:
        """The actor's share of the learning rate now: 0 in the warm-up, then a linear ramp."""
        elapsed = self.num_timesteps - self.critic_warmup
        if elapsed < 0:
            return 0.0
        if self.actor_ramp == 0:
            return 1.0
        return float(min(1.0, elapsed / self.actor_ramp))

    # --- the optimiser: the actor and the critic in two groups -------------------------------
    def _setup_model(self) -> None:
        super()._setup_model()
        named = list(self.policy.named_parameters())
        actor = [p for n, p in named if n.startswith(ACTOR_PREFIXES)]
        rest = [p for n, p in named if not n.startswith(ACTOR_PREFIXES)]
        policy = self.policy
        policy.optimizer = policy.optimizer_class(  # type: ignore[call-arg]
            [{"params": actor, "name": "actor"}, {"params": rest, "name": "critic"}],
            lr=self.lr_schedule(1),
            **policy.optimizer_kwargs,
        )

    def _update_learning_rate(self, optimizers: Any) -> None:
        super()._update_learning_rate(optimizers)
        scale = self.actor_lr_scale()
        for group in self.policy.optimizer.param_groups:
            if group.get("name") == "actor":
                group["lr"] *= scale
        self.logger.record("train/actor_lr_scale", scale)
        self.logger.record("train/prior_weight", self.prior_weight())

    def _excluded_save_params(self) -> list[str]:
        # the prior is the student's own files; attach_prior reads them again on resume
        return [*super()._excluded_save_params(), "prior"]

    # --- the update: SB3's PPO.train with the penalty added ----------------------------------
    def train(self) -> None:
        """One PPO update over the rollout buffer, SB3's, plus ``w · KL(π_θ ‖ π_prior)``."""
        weight = self.prior_weight()
        if weight > 0 and self.prior is None:
            raise RuntimeError("prior_coef > 0 needs the prior: call attach_prior(model, init)")
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = (
            None
            if self.clip_range_vf is None
            else self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
        )
        logs: dict[str, list[float]] = {
            k: [] for k in ("entropy", "pg", "value", "clip", "kl", "prior_kl")
        }
        loss = th.zeros(())
        continue_training = True
        for _epoch in range(self.n_epochs):
            approx_kl_divs = []
            for data in self.rollout_buffer.get(self.batch_size):
                actions = data.actions
                if isinstance(self.action_space, spaces.Discrete):
                    actions = data.actions.long().flatten()
                values, log_prob, entropy = self.policy.evaluate_actions(data.observations, actions)
                values = values.flatten()
                advantages = data.advantages
                if self.normalize_advantage and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                ratio = th.exp(log_prob - data.old_log_prob)
                policy_loss = -th.min(
                    advantages * ratio, advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
                ).mean()
                logs["pg"].append(policy_loss.item())
                logs["clip"].append(th.mean((th.abs(ratio - 1) > clip_range).float()).item())
                if clip_range_vf is None:
                    values_pred = values
                else:
                    values_pred = data.old_values + th.clamp(
                        values - data.old_values, -clip_range_vf, clip_range_vf
                    )
                value_loss = F.mse_loss(data.returns, values_pred)
                logs["value"].append(value_loss.item())
                entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
                logs["entropy"].append(entropy_loss.item())
                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
                if weight > 0:
                    prior_kl = self._prior_kl(data.observations)
                    logs["prior_kl"].append(prior_kl.item())
                    loss = loss + weight * prior_kl
                with th.no_grad():
                    log_ratio = log_prob - data.old_log_prob
                    approx_kl = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                    approx_kl_divs.append(approx_kl)
                if self.target_kl is not None and approx_kl > 1.5 * self.target_kl:
                    continue_training = False
                    break
                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()
            logs["kl"].extend(float(k) for k in approx_kl_divs)
            self._n_updates += 1
            if not continue_training:
                break
        self._record(logs, loss, clip_range)

    def _prior_kl(self, obs: th.Tensor) -> th.Tensor:
        """``KL(π_θ ‖ π_prior)`` at ``obs`` for two Gaussians of the fine-tuned policy's σ."""
        assert self.prior is not None
        mean = _actor_mean(self.policy, obs)
        with th.no_grad():
            target = _actor_mean(self.prior, obs)
            var = th.exp(2 * self.policy.log_std.detach())
        return (((mean - target) ** 2) / (2 * var)).sum(dim=1).mean()

    def _record(self, logs: dict[str, list[float]], loss: th.Tensor, clip_range: float) -> None:
        buffer = self.rollout_buffer
        self.logger.record("train/entropy_loss", np.mean(logs["entropy"]))
        self.logger.record("train/policy_gradient_loss", np.mean(logs["pg"]))
        self.logger.record("train/value_loss", np.mean(logs["value"]))
        self.logger.record("train/approx_kl", np.mean(logs["kl"]) if logs["kl"] else 0.0)
        self.logger.record("train/clip_fraction", np.mean(logs["clip"]))
        if logs["prior_kl"]:
            self.logger.record("train/prior_kl", np.mean(logs["prior_kl"]))
        self.logger.record("train/loss", loss.item())
        self.logger.record(
            "train/explained_variance",
            explained_variance(buffer.values.flatten(), buffer.returns.flatten()),
        )
        self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)


def attach_prior(model: Any, init: str | Path) -> None:
    """Give ``model`` its frozen prior: the student of the run ``init``, read from its safe
    ``policy.pt`` + ``policy.json`` (the same files :func:`~agents.online.finetune.warm_start`
    read). No-op for a model that is not a :class:`PriorRegularisedPPO`.

    Raises:
        TrainingError: the student's files cannot be read, or its network is not the model's.
    """
    if not isinstance(model, PriorRegularisedPPO):
        return
    from agents.files.safe_io import load_safe

    folder = student_folder(Path(init))
    try:
        _, prior, _ = load_safe(folder)
    except ValueError as exc:
        raise TrainingError(f"the prior of {str(init)!r}: {exc}") from exc
    if not isinstance(prior, ActorCriticPolicy):
        raise TrainingError(f"the prior of {str(init)!r} is not an actor-critic policy")
    prior.set_training_mode(False)
    for p in prior.parameters():
        p.requires_grad_(False)
    with th.no_grad():
        probe = th.zeros((1, *tuple(model.observation_space.shape or ())))
        if _actor_mean(prior, probe).shape != _actor_mean(model.policy, probe).shape:
            raise TrainingError(f"the prior of {str(init)!r} acts in another space")
    model.prior = prior


__all__ = ["PRIOR_KEYS", "PriorRegularisedPPO", "attach_prior", "uses_prior"]
