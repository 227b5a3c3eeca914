"""Validation during training: the current policy on held-out train-split seeds.

:class:`ValidationCallback` runs the policy through :func:`alkyl_gym.evaluation.rollout`, the
leaderboard's own path, on the default env, every ``eval_freq`` steps; it logs
``logs/validation.csv`` and keeps the best model in ``best/``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from agents.env.designs import Design, make_design
from agents.env.mixture import Mixture, split_scenarios
from agents.files.logs import append_row
from agents.files.policy import BEST_DIR, MODEL_FILE, VECNORMALIZE_FILE, AgentPolicy
from agents.files.safe_io import ObsNormalizer, write_safe
from agents.imitation.privileged import deployable, deployable_model
from agents.online.hyperparams import VALIDATION_SEED_START, design_spec
from agents.registry import ALGOS
from alkyl_gym.evaluation import rollout
from alkyl_gym.scenarios import episode_seeds

#: The columns of an online or distilled run's ``logs/validation.csv``.
VALIDATION_HEADER = (
    "timesteps", "mean_isec", "median_isec", "max_isec", "terminated", "best", "mean_ratio",
    "wall_s", "worst_ratio", "family_ratios",
)  # fmt: skip


def validation_seeds(n: int) -> list[int]:
    return episode_seeds("train", n, start=VALIDATION_SEED_START)


def policy_of(model: BaseAlgorithm, design: Design, name: str = "agent") -> AgentPolicy:
    """The model with a frozen copy of its env's VecNormalize statistics, as the leaderboard
    will see it (a privileged critic's actor alone, on the design's columns)."""
    vn = model.get_vec_normalize_env()
    frozen = ObsNormalizer.from_vecnormalize(vn) if vn is not None and vn.norm_obs else None
    deployed, frozen = deployable_model(model, frozen)
    return AgentPolicy(deployed, design, frozen, name=name)


def episode_costs(policy: Any, scenario: str, seeds: Sequence[int], split: str = "train") -> dict:
    """Mean ISEC (with the termination penalty) and related numbers over one episode per seed."""
    r = rollout(policy, scenario, split, seeds)
    isec = np.nansum(r.traces["isec"], axis=1) + np.nansum(r.traces["penalty"], axis=1)
    return {
        "mean_isec": float(np.mean(isec)),
        "median_isec": float(np.median(isec)),
        "max_isec": float(np.max(isec)),
        "terminated": int(r.terminated.sum()),
        "isec": isec,
    }


def ratio_base_costs(scenarios: Sequence[Any], seeds: Sequence[int]) -> list[np.ndarray]:
    """The ratio base's (the tuned observer-PI's) episode ISECs on each scenario's train split."""
    from baselines.registry import make_policy

    return [episode_costs(make_policy("observer_pi"), sc, seeds)["isec"] for sc in scenarios]


class ValidationCallback(BaseCallback):
    """Scores the policy on held-out seeds every ``eval_freq`` steps and keeps the best model.

    Each validation writes a row of ``logs/validation.csv``: the mean ISEC (averaged over a
    mixture's families), its median and max, the terminations, ``mean_ratio``, the mean over
    the families of the policy's mean ISEC over the tuned observer-PI's on the same seeds,
    ``wall_s`` (the run's wall time so far), ``worst_ratio`` (the largest family ratio) and
    ``family_ratios`` (each family's). The best model is the lowest ``hp["validation_score"]``
    (``isec``, ``ratio`` or ``worst``). ``at_start``: validate once before the first step too
    (a run that starts from a trained policy, whose score is then the first row).

    Attributes:
        last_score: The score of the latest validation (``inf`` before the first).
        n_validations: How many validations have run in this ``learn`` call.
        best: The best score so far (carried over a ``--resume``).
    """

    def __init__(
        self,
        run: Path,
        scenario: Mixture | str,
        hp: dict[str, Any],
        best: float = np.inf,
        design: Design | None = None,
        at_start: bool = False,
    ) -> None:
        super().__init__()
        self.at_start = at_start
        self.run = run
        self.scenario = scenario
        self.design = design if design is not None else make_design(design_spec(hp))
        self.eval_freq = int(hp["eval_freq"])
        self.seeds = validation_seeds(int(hp["eval_episodes"]))
        self.score_by = str(hp.get("validation_score", "isec"))
        self.best = best
        self.last_score = np.inf
        self.n_validations = 0
        self.path = run / "logs" / "validation.csv"
        self._last = 0
        self._base_costs: list[np.ndarray] | None = None
        self._t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        self._last = self.num_timesteps
        self._t0 = time.perf_counter()
        if self.at_start:
            # a fine-tuning run: the policy it starts from is the first row (and best candidate)
            self.evaluate()

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.num_timesteps - self._last >= self.eval_freq:
            self._last = self.num_timesteps
            self.evaluate()
        return True

    def _on_training_end(self) -> None:
        if self.num_timesteps != self._last or self.best == np.inf:
            self.evaluate()

    def evaluate(self) -> float:
        t0 = time.perf_counter()
        wall = t0 - self._t0  # training wall time so far, validations included
        policy = policy_of(self.model, self.design)
        scenarios = split_scenarios(self.scenario)
        if self._base_costs is None:
            self._base_costs = ratio_base_costs(scenarios, self.seeds)
        # a mixture is scored by the mean over its scenarios, each on the same held-out seeds
        results = [episode_costs(policy, sc, self.seeds) for sc in scenarios]
        ratios = [r["mean_isec"] / float(np.mean(ref)) for r, ref in zip(results, self._base_costs)]
        ratio = float(np.mean(ratios))
        worst = float(np.max(ratios))
        by_family = " ".join(f"{sc}:{q:.4g}" for sc, q in zip(scenarios, ratios))
        res = {
            "mean_isec": float(np.mean([r["mean_isec"] for r in results])),
            "median_isec": float(np.mean([r["median_isec"] for r in results])),
            "max_isec": float(np.max([r["max_isec"] for r in results])),
            "terminated": int(sum(r["terminated"] for r in results)),
        }
        mean = res["mean_isec"]
        score = {"isec": mean, "ratio": ratio, "worst": worst}[self.score_by]
        self.last_score = score
        self.n_validations += 1
        improved = score < self.best
        if improved:
            self.best = score
            save_model(self.model, self.run / BEST_DIR)
        self.logger.record("eval/mean_isec", mean)
        self.logger.record("eval/mean_ratio", ratio)
        self.logger.record("eval/best", self.best)
        self.logger.record("eval/terminated", res["terminated"])
        append_row(
            self.path,
            VALIDATION_HEADER,
            [
                self.num_timesteps,
                f"{mean:.6g}",
                f"{res['median_isec']:.6g}",
                f"{res['max_isec']:.6g}",
                res["terminated"],
                int(improved),
                f"{ratio:.6g}",
                f"{wall:.1f}",
                f"{worst:.6g}",
                by_family,
            ],
        )
        if self.verbose:
            print(
                f"validation @ {self.num_timesteps}: mean ISEC {mean:.1f}, ratio to the "
                f"observer-PI {ratio:.3f} ({time.perf_counter() - t0:.1f} s)"
            )
        return score


def algo_name(model: BaseAlgorithm) -> str:
    """The :data:`~agents.registry.ALGOS` key of ``model``'s algorithm (a subclass, such as
    :class:`~agents.imitation.regularised.PriorRegularisedPPO`, saves as its base: its policy and
    files are the base's)."""
    for name, cls in ALGOS.items():
        if type(model) is cls:
            return name
    for name, cls in ALGOS.items():
        if isinstance(model, cls):
            return name
    raise ValueError(f"{type(model).__name__} is not one of {', '.join(ALGOS)}")


def save_model(model: BaseAlgorithm, folder: Path) -> None:
    """Save ``model`` into ``folder`` twice: SB3's own ``model.zip`` + ``vecnormalize.pkl``
    (pickles, for ``train.py --resume``) and ``policy.pt`` + ``policy.json``, the files that
    load without running code (:mod:`agents.files.safe_io`), which evaluation reads. Of a privileged
    critic (:mod:`agents.imitation.privileged`) these hold the actor alone, on the design's columns."""
    folder.mkdir(parents=True, exist_ok=True)
    model.save(folder / MODEL_FILE)
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.save(str(folder / VECNORMALIZE_FILE))
    normalizer = ObsNormalizer.from_vecnormalize(vn) if vn is not None and vn.norm_obs else None
    algo = algo_name(model)
    policy, normalizer = deployable(model.policy, algo, normalizer)
    write_safe(policy, algo, normalizer, folder)
