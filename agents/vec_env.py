"""The batched reactor as a Stable-Baselines3 ``VecEnv``, and the observation window agents read.

:class:`AlkylationSB3VecEnv` steps N reactors in one call of the batched engine
(:class:`~alkyl_gym.env.AlkylationVectorEnv`) and converts Gymnasium's next-step autoreset into
SB3's same-step autoreset: an env that ends is reset in the same call, its last observation goes to
``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` says whether it was cut short
(time limit or integrator failure) rather than terminated (left the safe band).

The agents see a window of the env's default observation (measurement, setpoint, last coolant),
the newest frame first and ``history`` older frames after it (:class:`ObservationWindow`): the
past measurements and past coolants are what a controller needs to infer the unknown heat of
reaction and act integrally. The window is built from the plain ``history=0`` observation, so a
trained policy runs on the env as the leaderboard makes it, keeping its window in the ``state`` of
``predict``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from alkyl_gym.env import MAX_HISTORY, OBS_HISTORY, AlkylationVectorEnv, EnvConfig

#: Features per frame of the window: measurement, setpoint and last coolant (the env's first three).
FRAME_SIZE = OBS_HISTORY


class ObservationWindow:
    """The last ``history + 1`` frames of a batch of observations, newest first, flattened.

    At an episode start every slot is filled with the first frame, as the env fills its own
    measurement history, so the window never holds another episode's data.
    """

    def __init__(self, n: int, history: int) -> None:
        if (
            isinstance(history, bool)
            or not isinstance(history, (int, np.integer))
            or not 0 <= history <= MAX_HISTORY
        ):
            raise ValueError(f"`history` must be an integer in 0..{MAX_HISTORY}, got {history!r}")
        self.n = int(n)
        self.history = int(history)
        self.frames = np.zeros((self.n, self.history + 1, FRAME_SIZE), dtype=np.float32)

    @property
    def size(self) -> int:
        return (self.history + 1) * FRAME_SIZE

    def reset(self, obs: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """Start the window afresh for the envs in ``mask`` (all if None) from ``obs`` (N, >=3)."""
        frame = _frame(obs, self.n)
        if mask is None:
            self.frames[:] = frame[:, None, :]
        else:
            mask = np.asarray(mask, dtype=bool)
            self.frames[mask] = frame[mask][:, None, :]
        return self.value()

    def push(self, obs: np.ndarray) -> np.ndarray:
        """Append the newest observation (N, >=3) and return the window (N, size)."""
        frame = _frame(obs, self.n)
        if self.history:
            self.frames[:, 1:] = self.frames[:, :-1]
        self.frames[:, 0] = frame
        return self.value()

    def value(self) -> np.ndarray:
        return self.frames.reshape(self.n, self.size).copy()


def _frame(obs: np.ndarray, n: int) -> np.ndarray:
    o = np.asarray(obs, dtype=np.float32).reshape(n, -1)
    if o.shape[1] < FRAME_SIZE:
        raise ValueError(
            f"an observation needs at least {FRAME_SIZE} entries (measurement, setpoint, "
            f"last coolant), got shape {np.shape(obs)}"
        )
    return o[:, :FRAME_SIZE]


def split_scenarios(scenario: Any) -> list[Any]:
    """``"nominal,load"`` or a list -> the scenarios of a mixture; anything else -> ``[scenario]``."""
    if isinstance(scenario, str) and "," in scenario:
        return [s.strip() for s in scenario.split(",") if s.strip()]
    if isinstance(scenario, (list, tuple)):
        return list(scenario)
    return [scenario]


def window_space(config: EnvConfig, history: int) -> spaces.Box:
    """The observation space of a window of ``history + 1`` frames of ``config``'s observation."""
    single = config.observation_space()
    low = np.tile(single.low[:FRAME_SIZE], history + 1)
    high = np.tile(single.high[:FRAME_SIZE], history + 1)
    return spaces.Box(low, high, dtype=np.float32)


class AlkylationSB3VecEnv(VecEnv):
    """N alkylation reactors as one SB3 ``VecEnv`` (same-step autoreset), observed through a window.

    Args:
        num_envs: Number of reactors stepped together.
        scenario: Scenario name, object or file (see :func:`~alkyl_gym.scenarios.resolve_scenario`),
            or a mixture: a list or a comma-separated string (``"nominal,load"``); the sub-envs
            are then shared out in blocks, one block per scenario, in order.
        split: ``"train"`` or ``"test"``.
        history: Older frames in the observation window (0: the env's own observation).
        env_kwargs: Further :class:`~alkyl_gym.env.EnvConfig` fields (``reward_scale``, ...);
            ``history`` of the env itself is always 0, the window replaces it.

    Sub-env ``i`` (over all blocks) is seeded with ``seed + i`` by ``seed(seed)`` and the following ``reset()``,
    as in SB3's ``DummyVecEnv``; later episodes continue each sub-env's random stream.
    """

    def __init__(
        self,
        num_envs: int,
        scenario: Any = None,
        split: str = "train",
        history: int = 0,
        **env_kwargs: Any,
    ) -> None:
        env_kwargs = dict(env_kwargs)
        if env_kwargs.pop("history", 0):
            raise ValueError("pass the window length as `history` of the adapter, not of the env")
        scenarios = split_scenarios(scenario)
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
        self.parts = [
            AlkylationVectorEnv(num_envs=m, scenario=sc, split=split, history=0, **env_kwargs)
            for sc, m in zip(scenarios, sizes)
        ]
        self.offsets = np.cumsum([0, *sizes])
        self.scenarios = scenarios
        self.venv = self.parts[0]
        self.config = self.venv.config
        self.window = ObservationWindow(num_envs, history)
        self.history = int(history)
        self.render_mode = None
        super().__init__(
            num_envs, window_space(self.config, self.history), self.venv.single_action_space
        )
        self._actions: np.ndarray | None = None

    # --- VecEnv API --------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        if seeds is not None and any(s is None for s in seeds):
            raise ValueError(f"seed all sub-envs or none, got {seeds!r}")
        obs = []
        self.reset_infos = []
        for part, a, b in zip(self.parts, self.offsets[:-1], self.offsets[1:]):
            # all seeded or none (checked above)
            o, info = part.reset(seed=None if seeds is None else cast("list[int]", seeds[a:b]))
            obs.append(o)
            self.reset_infos += [{"scenario": str(s)} for s in info["scenario"]]
        self._reset_seeds()
        self._reset_options()
        return self.window.reset(np.concatenate(obs))

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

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
        for part, a, b in zip(self.parts, self.offsets[:-1], self.offsets[1:]):
            o, r, te, tr, info = part.step(self._actions[a:b])
            obs[a:b], rewards[a:b], terminated[a:b], truncated[a:b] = o, r, te, tr
            isec[a:b] = info["isec"]
            if "failure" in info:
                failure[a:b] = info["failure"]
        self._actions = None
        dones = terminated | truncated
        window = self.window.push(obs)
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
            for part, a, b in zip(self.parts, self.offsets[:-1], self.offsets[1:]):
                mask = dones[a:b]
                if mask.any():
                    # Same-step autoreset: reset the ended reactors now rather than on the next
                    # call (AlkylationVectorEnv's next-step mode), so SB3 sees fresh observations.
                    obs[a:b] = part.reset_done(mask)
            window = self.window.reset(obs, mask=dones)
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
