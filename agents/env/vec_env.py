"""The batched reactor as a Stable-Baselines3 ``VecEnv``, and the observation window agents read.

:class:`AlkylationSB3VecEnv` steps N reactors in one call of the batched engine
(:class:`~alkyl_gym.env.AlkylationVectorEnv`) and converts Gymnasium's next-step autoreset into
SB3's same-step autoreset: an env that ends is reset in the same call, its last observation goes to
``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` says whether it was cut short
(time limit or integrator failure) rather than terminated (left the safe band).

What the agent sees and what its action does is its design (:mod:`agents.env.designs`): by default
a window of the env's plain observation (measurement, setpoint, last coolant), the newest frame
first and ``history`` older frames after it, and the action is the coolant. The design's state
(the window, an integrator, an observer-PI) is kept here for all sub-envs; the same design,
applied to the plain ``history=0`` observation, runs the trained policy on the env as the
leaderboard makes it (:class:`~agents.files.policy.AgentPolicy`, the state in ``predict``'s ``state``).

With ``privileged=True`` (training an asymmetric actor-critic, :mod:`agents.files.privileged`) every
row also carries the privileged signals of its reactor after the design's features, from the
env's ``info``; only the critic reads them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from agents.env.designs import Design, make_design
from agents.env.mixture import Mixture, as_mixture
from agents.env.signals import SIGNALS, PrivilegedSignals
from alkyl_gym.env import AlkylationVectorEnv, EnvConfig

#: The env's settings that fix what an observation means and what an action does (the coolant
#: bounds, the action units, the interval): an agent is trained and scored on the env's own, so
#: ``env_kwargs`` may not change them (``action_units: kelvin`` once gave an agent that the
#: leaderboard scored 100 % saturated without a word).
CONTRACT_FIELDS = ("action_units", "u_low", "u_high", "dt")


def check_env_kwargs(env_kwargs: Any, where: str = "`env_kwargs`") -> dict[str, Any]:
    """``env_kwargs`` as a dict, or a ValueError (one line) if it is not a mapping or sets one of
    :data:`CONTRACT_FIELDS` to other than the env's default."""
    if env_kwargs is None:
        return {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"{where} must be a mapping of EnvConfig fields, got {env_kwargs!r}")
    default = EnvConfig()
    for key in CONTRACT_FIELDS:
        if key in env_kwargs and env_kwargs[key] != getattr(default, key):
            raise ValueError(
                f"{where}: `{key}: {env_kwargs[key]!r}` changes what the agent's observations "
                f"and actions mean (the env's own is {getattr(default, key)!r}, and agents are "
                "scored on it): drop it"
            )
    return dict(env_kwargs)


class AlkylationSB3VecEnv(VecEnv):
    """N alkylation reactors as one SB3 ``VecEnv`` (same-step autoreset), observed through a window.

    Args:
        num_envs: Number of reactors stepped together.
        scenario: Scenario name, object or file (see :func:`~alkyl_gym.scenarios.resolve_scenario`),
            or a mixture (a :class:`~agents.env.mixture.Mixture`, parsed where its text entered:
            ``Mixture.parse("nominal,load")``); the sub-envs are then shared out in blocks, one
            block per scenario, in order.
        split: ``"train"`` or ``"test"``.
        history: Older frames in the observation window (0: the env's own observation).
        design: The agent's design (:func:`agents.env.designs.make_design`'s name or record, or a
            :class:`~agents.env.designs.Design`); None: the plain window of ``history`` frames.
        reward_scales: One ``reward_scale`` per scenario of a mixture (None: ``env_kwargs``'s
            for all), so that each family's rewards can be put on a common scale.
        privileged: Append :data:`agents.env.signals.SIGNALS` (the true plant, for a
            privileged critic) to each row after the design's features.
        env_kwargs: Further :class:`~alkyl_gym.env.EnvConfig` fields (``reward_scale``, ...);
            ``history`` of the env itself is always 0, the window replaces it.

    Sub-env ``i`` (over all blocks) is seeded with ``seed + i`` by ``seed(seed)`` and the following ``reset()``,
    as in SB3's ``DummyVecEnv``; later episodes continue each sub-env's random stream.
    """

    def __init__(
        self,
        num_envs: int,
        scenario: Mixture | Any = None,
        split: str = "train",
        history: int = 0,
        design: Design | str | dict[str, Any] | None = None,
        reward_scales: Sequence[float] | None = None,
        privileged: bool = False,
        **env_kwargs: Any,
    ) -> None:
        env_kwargs = dict(env_kwargs)
        if env_kwargs.pop("history", 0):
            raise ValueError("pass the window length as `history` of the adapter, not of the env")
        scenarios = list(as_mixture(scenario))
        if num_envs < len(scenarios):
            raise ValueError(
                f"need at least one sub-env per scenario: {num_envs} sub-envs for {len(scenarios)} "
                f"scenarios {scenarios!r}"
            )
        # a mixture trains on several scenarios at once, the sub-envs shared out in blocks
        sizes = [
            num_envs // len(scenarios) + (j < num_envs % len(scenarios))
            for j in range(len(scenarios))
        ]
        if reward_scales is not None and len(reward_scales) != len(scenarios):
            raise ValueError(
                f"`reward_scales` needs one scale per scenario ({len(scenarios)}), "
                f"got {list(reward_scales)!r}"
            )
        scales = [None] * len(scenarios) if reward_scales is None else list(reward_scales)
        self.parts = [
            AlkylationVectorEnv(
                num_envs=m,
                scenario=sc,
                split=split,
                history=0,
                **({**env_kwargs, "reward_scale": float(k)} if k is not None else env_kwargs),
            )
            for sc, m, k in zip(scenarios, sizes, scales)
        ]
        self.offsets = np.cumsum([0, *sizes])
        self.scenarios = scenarios
        self.venv = self.parts[0]
        self.config = self.venv.config
        if not isinstance(design, Design):
            design = make_design(design, self.config, history, self.venv.nominal_params)
        self.design = design
        # a design that configures itself from each env's declarations (``physical``) is
        # configured for each scenario's block, as deployment configures it for its env
        self.part_designs = [_configured(design, part) for part in self.parts]
        if any(d.obs_size != design.obs_size for d in self.part_designs):
            raise ValueError(
                f"design {design.name!r} gives another input size on some scenario of "
                f"{scenarios!r}: the blocks of a mixture must share one observation size"
            )
        self.history = design.history
        self.states = [d.init_state(m) for d, m in zip(self.part_designs, sizes)]
        self.render_mode = None
        # one signal map per part: each relative to its own scenario's nominal plant
        self.signals = (
            [PrivilegedSignals(p.nominal_params) for p in self.parts] if privileged else None
        )
        space = design.observation_space()
        if privileged:
            inf = np.full(len(SIGNALS), np.inf, dtype=np.float32)
            space = gym.spaces.Box(
                np.concatenate([space.low, -inf]),
                np.concatenate([space.high, inf]),
                dtype=np.float32,
            )
        super().__init__(num_envs, space, self.venv.single_action_space)
        self._actions: np.ndarray | None = None

    # --- VecEnv API --------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        if seeds is not None and any(s is None for s in seeds):
            raise ValueError(f"seed all sub-envs or none, got {seeds!r}")
        obs, extra = [], []
        self.reset_infos = []
        for j, (part, a, b) in enumerate(zip(self.parts, self.offsets[:-1], self.offsets[1:])):
            # all seeded or none (checked above)
            o, info = part.reset(seed=None if seeds is None else cast("list[int]", seeds[a:b]))
            obs.append(o)
            self.reset_infos += [{"scenario": str(s)} for s in info["scenario"]]
            if self.signals is not None:
                extra.append(self.signals[j](info))
        self._reset_seeds()
        self._reset_options()
        self.states = [d.init_state(len(o)) for d, o in zip(self.part_designs, obs)]
        rows = np.concatenate(
            [d.observe(st, o) for d, st, o in zip(self.part_designs, self.states, obs)]
        )
        if self.signals is None:
            return rows
        return np.concatenate([rows, np.concatenate(extra)], axis=1)

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        self._actions = np.concatenate(
            [
                d.act(st, a[lo:hi])
                for d, st, lo, hi in zip(
                    self.part_designs, self.states, self.offsets[:-1], self.offsets[1:]
                )
            ]
        )

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        n = self.num_envs
        obs = np.empty((n, self.config.obs_size), dtype=np.float32)
        rewards = np.empty(n, dtype=np.float32)
        terminated = np.empty(n, dtype=bool)
        truncated = np.empty(n, dtype=bool)
        isec = np.empty(n)
        failure = np.full(n, "", dtype=object)
        signals = self.signals
        # the privileged columns (none without a privileged critic)
        extra = np.empty((n, 0 if signals is None else len(SIGNALS)), dtype=np.float32)
        for j, (part, a, b) in enumerate(zip(self.parts, self.offsets[:-1], self.offsets[1:])):
            o, r, te, tr, info = part.step(self._actions[a:b])
            obs[a:b], rewards[a:b], terminated[a:b], truncated[a:b] = o, r, te, tr
            isec[a:b] = info["isec"]
            if "failure" in info:
                failure[a:b] = info["failure"]
            if signals is not None:
                # the interval just simulated, also for the rows that end (their terminal rows)
                extra[a:b] = signals[j](info)
        self._actions = None
        dones = terminated | truncated
        window = np.concatenate(
            [
                d.observe(st, obs[lo:hi], np.zeros(hi - lo, dtype=bool))
                for d, st, lo, hi in zip(
                    self.part_designs, self.states, self.offsets[:-1], self.offsets[1:]
                )
            ]
        )
        if signals is not None:
            window = np.concatenate([window, extra], axis=1)
        infos: list[dict[str, Any]] = [
            {
                "isec": float(isec[i]),
                "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
            }
            for i in range(n)
        ]
        if dones.any():
            for i in np.nonzero(dones)[0]:
                infos[i]["terminal_observation"] = window[i].copy()
                if failure[i]:
                    infos[i]["failure"] = str(failure[i])
            for j, (part, a, b) in enumerate(zip(self.parts, self.offsets[:-1], self.offsets[1:])):
                mask = dones[a:b]
                if mask.any():
                    # Same-step autoreset: reset the ended reactors now rather than on the next
                    # call (AlkylationVectorEnv's next-step mode), so SB3 sees fresh observations.
                    if signals is None:
                        obs[a:b] = part.reset_done(mask)
                    else:
                        # the same reset, with the info of the new episodes' first records
                        obs[a:b], info = part.reset(options={"reset_mask": mask})
                        extra[a:b][mask] = signals[j](info)[mask]
            # the ended rows start afresh from their first observation
            n_design = self.design.obs_size
            for d, st, lo, hi in zip(
                self.part_designs, self.states, self.offsets[:-1], self.offsets[1:]
            ):
                mask = dones[lo:hi]
                if mask.any():
                    sub = st[mask]
                    window[lo:hi][mask, :n_design] = d.observe(sub, obs[lo:hi][mask])
                    st[mask] = sub
            if signals is not None:
                window[dones, n_design:] = extra[dones]
        return window, rewards, dones, infos

    def close(self) -> None:
        for part in self.parts:
            part.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        if seed is None:
            self._seeds = [None] * self.num_envs
        else:
            self._seeds = [int(seed) + i for i in range(self.num_envs)]
        return list(self._seeds)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode":
            return [self.render_mode for _ in self._get_indices(indices)]
        out = []
        for i in self._get_indices(indices):
            j = int(np.searchsorted(self.offsets, i, side="right")) - 1
            out.append(getattr(self.parts[j], attr_name))
        return out

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"the alkylation VecEnv has no settable per-env attribute {attr_name!r}"
        )

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        raise AttributeError(f"the alkylation VecEnv has no per-env method {method_name!r}")

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs


def _configured(design: Design, env: Any) -> Design:
    """``design`` as deployed on ``env``: configured for it if the design has ``for_env``."""
    for_env = getattr(design, "for_env", None)
    return design if for_env is None else cast(Design, for_env(env))
