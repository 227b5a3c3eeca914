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
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from alkyl_gym.env import OBS_HISTORY, AlkylationVectorEnv, EnvConfig

#: Features per frame of the window: measurement, setpoint and last coolant (the env's first three).
FRAME_SIZE = OBS_HISTORY


class ObservationWindow:
    """The last ``history + 1`` frames of a batch of observations, newest first, flattened.

    At an episode start every slot is filled with the first frame, as the env fills its own
    measurement history, so the window never holds another episode's data.
    """

    def __init__(self, n: int, history: int) -> None:
        if int(history) != history or history < 0:
            raise ValueError(f"`history` must be a non-negative integer, got {history!r}")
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
        scenario: Scenario name, object or file (see :func:`~alkyl_gym.scenarios.resolve_scenario`).
        split: ``"train"`` or ``"test"``.
        history: Older frames in the observation window (0: the env's own observation).
        env_kwargs: Further :class:`~alkyl_gym.env.EnvConfig` fields (``reward_scale``, ...);
            ``history`` of the env itself is always 0, the window replaces it.

    Sub-env ``i`` is seeded with ``seed + i`` by ``seed(seed)`` and the following ``reset()``,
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
        self.venv = AlkylationVectorEnv(
            num_envs=num_envs, scenario=scenario, split=split, history=0, **env_kwargs
        )
        self.config = self.venv.config
        self.window = ObservationWindow(num_envs, history)
        self.history = int(history)
        self.render_mode = None
        super().__init__(
            num_envs, window_space(self.config, self.history), self.venv.single_action_space
        )
        self._actions: np.ndarray | None = None
        self._obs: np.ndarray | None = None

    # --- VecEnv API --------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        if seeds is not None and any(s is None for s in seeds):
            raise ValueError(f"seed all sub-envs or none, got {seeds!r}")
        obs, info = self.venv.reset(seed=seeds)
        self.reset_infos = [{"scenario": str(info["scenario"][i])} for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        self._obs = self.window.reset(obs)
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        venv = self.venv
        obs, rewards, terminated, truncated, info = venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        window = self.window.push(obs)
        isec = np.asarray(info["isec"], dtype=np.float64)
        infos: list[dict[str, Any]] = [
            {
                "isec": float(isec[i]),
                "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
            }
            for i in range(self.num_envs)
        ]
        if dones.any():
            failure = info.get("failure")
            for i in np.nonzero(dones)[0]:
                infos[i]["terminal_observation"] = window[i].copy()
                if failure is not None and failure[i]:
                    infos[i]["failure"] = str(failure[i])
                # Same-step autoreset: reset the ended reactor now rather than on the next call
                # (AlkylationVectorEnv's next-step mode) so that SB3 sees a fresh observation.
                venv._reset_index(int(i))
            venv._autoreset[dones] = False
            window = self.window.reset(venv._plant.observation(), mask=dones)
        self._obs = window
        return window, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        if seed is None:
            self._seeds = [None] * self.num_envs
        else:
            self._seeds = [int(seed) + i for i in range(self.num_envs)]
        return list(self._seeds)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = (
            getattr(self, attr_name)
            if attr_name == "render_mode"
            else getattr(self.venv, attr_name)
        )
        return [value for _ in self._get_indices(indices)]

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
