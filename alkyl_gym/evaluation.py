"""The one evaluation path: every controller, PI loop or PPO agent, is scored by :func:`rollout`.

A policy is anything with Stable-Baselines3's ``predict(obs, state=None, episode_start=None,
deterministic=True) -> (action, state)`` working on a batch of observations. A policy that
declares ``uses_info = True`` (the perfect-knowledge linearising controller) is also handed the
vector env's ``info`` (true states) as ``predict(..., info=info)``; it is marked as privileged on
the leaderboard.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, cast

import numpy as np

from alkyl_gym.env import AlkylationVectorEnv, EnvConfig
from alkyl_gym.episode import Episode
from alkyl_gym.scenarios import Scenario

#: Per-step fields recorded from ``info`` (arrays of shape (n_episodes, n_steps)).
RECORDED = (
    "temperature",
    "measurement",
    "setpoint",
    "coolant",
    "coolant_command",
    "coolant_requested",
    "saturated",
    "heat_generation",
    "ise",
    "isc",
    "isec",
    "penalty",
)


class Policy(Protocol):
    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...


class _InfoPolicy(Protocol):
    """A policy with ``uses_info = True``: ``predict`` also takes the env's info dict."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
        *,
        info: dict[str, Any],
    ) -> tuple[np.ndarray, Any]: ...


@dataclass
class Rollout:
    """Trajectories of a batch of episodes, one per seed.

    ``traces[name]`` is (n_episodes, n_steps); entries after an episode ended (``length``) are
    NaN. ``initial_temperature`` and ``initial_coolant`` are the values at t = 0.
    """

    seeds: list[int]
    dt: float
    traces: dict[str, np.ndarray]
    length: np.ndarray  # (n_episodes,) intervals run
    terminated: np.ndarray  # (n_episodes,) left the safe band
    failed: np.ndarray  # (n_episodes,) integrator failure
    failure: list[str]
    initial_temperature: np.ndarray
    initial_coolant: np.ndarray
    scenario: str
    scenario_values: list[dict[str, Any]]
    #: (steps run,) wall time of each batched ``predict`` call [s] (the policy's compute)
    predict_s: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def ms_per_step(self) -> float:
        """The policy's compute per plant and control interval [ms]: the median over the steps
        of a batched ``predict`` call's wall time divided by the batch size."""
        if self.predict_s.size == 0:
            return float("nan")
        return float(1000.0 * np.median(self.predict_s) / len(self.seeds))

    @property
    def time(self) -> np.ndarray:
        """(n_steps,) end time of each interval [s]."""
        n = next(iter(self.traces.values())).shape[1]
        return self.dt * np.arange(1, n + 1)


def _configured(policy: Policy, env: AlkylationVectorEnv) -> Policy:
    """A policy whose design reads the env's declared properties (a method ``for_env``)
    configured for ``env`` before its first step (it reads the declarations, not the episode);
    any other as it is."""
    configure = getattr(policy, "for_env", None)
    return configure(env) if callable(configure) else policy


def _predict(
    policy: Policy, obs: np.ndarray, state: Any, episode_start: np.ndarray, info: Any
) -> tuple[Any, Any]:
    """The policy's deterministic action and state; ``info`` (not None) given to a policy that
    reads it (``uses_info``)."""
    if info is not None:
        return cast(_InfoPolicy, policy).predict(obs, state, episode_start, True, info=info)
    return policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)


def _rollout_env(
    env: AlkylationVectorEnv | None,
    n: int,
    scenario: Any,
    split: str,
    config: EnvConfig | None,
    env_kwargs: dict[str, Any],
) -> AlkylationVectorEnv:
    """The vector env a rollout of ``n`` seeds runs in: ``env`` if given (one sub-env per
    seed), else a new one."""
    if n == 0:
        raise ValueError("need at least one seed")
    if env is None:
        return AlkylationVectorEnv(
            num_envs=n, scenario=scenario, split=split, config=config, **env_kwargs
        )
    if env.num_envs != n:
        raise ValueError(f"env has {env.num_envs} sub-envs, got {n} seeds")
    return env


def _record_failures(
    info: dict[str, Any], newly: np.ndarray, failed: np.ndarray, failure: list[str]
) -> None:
    """Mark the episodes that ended this step by an integrator failure, with its message."""
    n = len(failure)
    fmask = newly & np.asarray(info.get("_failure", np.zeros(n, dtype=bool)))
    for i in np.nonzero(fmask)[0]:
        failed[i] = True
        failure[i] = str(info["failure"][i])


def rollout(
    policy: Policy,
    scenario: str | Scenario | None = None,
    split: str = "test",
    seeds: Sequence[int] = (0,),
    *,
    config: EnvConfig | None = None,
    env: AlkylationVectorEnv | None = None,
    **env_kwargs: Any,
) -> Rollout:
    """Run one episode per seed, all in one vector env, with the policy acting deterministically.

    Args:
        policy: anything with Stable-Baselines3's ``predict(obs, state, episode_start,
            deterministic) -> (action, state)``, called on the batch of observations.
        scenario: what :func:`~alkyl_gym.scenarios.resolve_scenario` takes: ``None`` (nominal),
            a family's name, a :class:`~alkyl_gym.scenarios.Scenario` or a scenario file's path.
        split: the family's ``"train"`` or ``"test"`` split.
        seeds: the episodes' seeds, one sub-env each.
        config: the control problem's settings (the env's defaults if ``None``).
        env: a vector env with one sub-env per seed to run in, instead of a new one.
        **env_kwargs: the fields of :class:`~alkyl_gym.EnvConfig`, as ``gymnasium.make`` takes
            them.
    """
    seeds = [int(s) for s in seeds]
    env = _rollout_env(env, len(seeds), scenario, split, config, env_kwargs)
    policy = _configured(policy, env)
    n_steps = env.config.n_steps
    n = len(seeds)
    obs, info = env.reset(seed=seeds)
    uses_info = bool(getattr(policy, "uses_info", False))
    traces = {k: np.full((n, n_steps), np.nan) for k in RECORDED}
    alive = np.ones(n, dtype=bool)
    length = np.zeros(n, dtype=np.int64)
    terminated = np.zeros(n, dtype=bool)
    failed = np.zeros(n, dtype=bool)
    failure = [""] * n
    initial_temperature = np.asarray(info["temperature"], dtype=np.float64).copy()
    initial_coolant = np.asarray(info["coolant"], dtype=np.float64).copy()
    # every sub-env runs an episode after reset
    scenario_values = [dict(ep.values) for ep in cast("list[Episode]", env.episodes)]
    scenario_name = str(info["scenario"][0])
    state = None
    episode_start = np.ones(n, dtype=bool)
    predict_s = []
    for t in range(n_steps):
        tick = time.perf_counter()
        action, state = _predict(policy, obs, state, episode_start, info if uses_info else None)
        action = np.asarray(action, dtype=np.float32).reshape(n, -1)
        predict_s.append(time.perf_counter() - tick)
        if not np.all(np.isfinite(action)):
            bad = np.nonzero(~np.all(np.isfinite(action), axis=1))[0].tolist()
            raise ValueError(f"policy returned a non-finite action for episodes {bad} at step {t}")
        obs, _, term, trunc, info = env.step(action)
        for key in RECORDED:
            traces[key][alive, t] = np.asarray(info[key], dtype=np.float64)[alive]
        length[alive] += 1
        newly = alive & (term | trunc)
        terminated |= newly & term
        if "failure" in info:
            _record_failures(info, newly, failed, failure)
        alive &= ~(term | trunc)
        episode_start = np.zeros(n, dtype=bool)
        if not alive.any():
            break
    return Rollout(
        seeds=seeds,
        dt=env.dt,
        traces=traces,
        length=length,
        terminated=terminated,
        failed=failed,
        failure=failure,
        initial_temperature=initial_temperature,
        initial_coolant=initial_coolant,
        scenario=scenario_name,
        scenario_values=scenario_values,
        predict_s=np.asarray(predict_s),
    )


class Playback:
    """An SB3-style policy that plays fixed coolant sequences back, one row per sub-env: how a
    cached reference runs through the leaderboard's rollout (and gets every metric).

    Args:
        coolant: one sequence of requests [K] per episode (all of the episode's length).
        config: the env's config (for the action units).
    """

    def __init__(
        self, coolant: Sequence[Sequence[float]] | Sequence[np.ndarray], config: EnvConfig
    ) -> None:
        self.coolant = np.asarray(coolant, dtype=np.float64)
        if self.coolant.ndim != 2 or self.coolant.shape[1] != config.n_steps:
            raise ValueError(
                f"`coolant` must be (episodes, {config.n_steps}), got {self.coolant.shape}"
            )
        self.config = config

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, int]:
        t = 0 if state is None else int(state)
        n = np.atleast_2d(observation).shape[0]
        if n != self.coolant.shape[0]:
            raise ValueError(f"{self.coolant.shape[0]} sequences for {n} observations")
        u = self.coolant[:, min(t, self.config.n_steps - 1)]
        return self.config.coolant_to_action(u), t + 1
