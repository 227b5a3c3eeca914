"""The vector env: N reactors stepped in one call of the batched engine, with Gymnasium's
autoreset (``gymnasium.make_vec("Alkylation-v1", num_envs=N,
vectorization_mode="vector_entry_point")``)."""

from __future__ import annotations

import numbers
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space

from alkyl_gym.config import (
    MAX_BATCH_STEPS,
    MAX_NUM_ENVS,
    EnvConfig,
    coolant_requests,
    count_arg,
    make_config,
)
from alkyl_gym.episode import Episode
from alkyl_gym.physics.params import ReactorParams
from alkyl_gym.plant import (
    R_FAILED,
    R_ISEC,
    R_PENALTY,
    R_TERMINATED,
    REC_KEYS,
    PlantBatch,
    nominal_params,
)
from alkyl_gym.scenarios import Scenario, resolve_scenario

#: The vector env's ``_key`` masks (every key is set for every env; ``_failure`` is its own).
_MASK_KEYS = tuple("_" + key for key in ("state", *REC_KEYS, "scenario"))
_AUTORESET_MODES = tuple(gym.vector.AutoresetMode)


class AlkylationVectorEnv(gym.vector.VectorEnv):
    """N reactors stepped in one call of the batched engine, with Gymnasium's autoreset.

    ``gymnasium.make_vec("Alkylation-v1", num_envs=N, vectorization_mode="vector_entry_point")``.
    Sub-env ``i`` seeded with ``seed + i`` behaves exactly as ``AlkylationEnv`` reset with that seed.
    Episodes are truncated internally at ``episode_length``. ``autoreset_mode``: ``NEXT_STEP``
    (default: the step after an episode's end resets it) or ``SAME_STEP`` (the ending step
    returns the new episode's first observation, the last one in ``info["final_obs"]`` and its
    info in ``info["final_info"]``, as Gymnasium's own vector envs do) or ``DISABLED`` (no
    autoreset: ``reset(options={"reset_mask": mask})`` starts new episodes in the masked
    sub-envs, from their own RNG streams; stepping an ended sub-env raises; what TorchRL's
    ``GymWrapper`` prefers).

    Args:
        num_envs: the number of reactors.
        scenario: what :func:`~alkyl_gym.scenarios.resolve_scenario` takes: ``None`` (nominal),
            a family's name, a :class:`~alkyl_gym.scenarios.Scenario` or a scenario file's path.
        split: the family's ``"train"`` or ``"test"`` split.
        config: the control problem's settings; or pass its fields as keywords.
        render_mode: ignored (the batched env does not render; Gymnasium passes it).
        max_episode_steps: must equal ``episode_length / dt`` if given; set ``episode_length``.
        autoreset_mode: ``"NextStep"``, ``"SameStep"`` or ``"Disabled"``, as above.
        **kwargs: the fields of :class:`~alkyl_gym.EnvConfig`.
    """

    metadata = {"render_modes": [], "autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Scenario | None = None,
        split: str = "train",
        config: EnvConfig | None = None,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: gym.vector.AutoresetMode | str = gym.vector.AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        try:
            mode = gym.vector.AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in _AUTORESET_MODES:
            raise ValueError(
                f"`autoreset_mode` must be one of {', '.join(m.value for m in _AUTORESET_MODES)}, "
                f"got {autoreset_mode!r}"
            )
        self.config = make_config(config, kwargs, type(self).__name__)
        if max_episode_steps is not None and max_episode_steps != self.config.n_steps:
            raise ValueError(
                f"`max_episode_steps` ({max_episode_steps}) must equal episode_length / dt "
                f"({self.config.n_steps}); set `episode_length` instead"
            )
        n = count_arg("num_envs", num_envs, 1, MAX_NUM_ENVS)
        if n * self.config.n_steps > MAX_BATCH_STEPS:
            raise ValueError(
                f"`num_envs` × intervals per episode must be at most {MAX_BATCH_STEPS:,}, got "
                f"{n} × {self.config.n_steps}: use fewer reactors or a shorter episode"
            )
        self.num_envs = int(n)
        self.scenario = resolve_scenario(scenario, split)
        self.dt = self.config.dt
        self.single_observation_space = self.config.observation_space()
        self.single_action_space = self.config.action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        # Gymnasium's own vector envs carry it as an attribute as well (TorchRL reads that)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self._plant = PlantBatch(self.num_envs, self.config)
        self._rngs: list[np.random.Generator] = []
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._ended = np.zeros(self.num_envs, dtype=bool)  # DISABLED: ended, not yet reset

    @property
    def nominal_params(self) -> ReactorParams:
        """The model a controller may know: the scenario's nominal plant (before uncertainty)."""
        return nominal_params(self.scenario)

    @property
    def episodes(self) -> list[Episode | None]:
        """The episode each sub-env is running (its drawn scenario instance)."""
        return list(self._plant.episodes)

    def _reset_index(self, i: int) -> None:
        ep = self.scenario.sample(self._rngs[i], n_steps=self.config.n_steps, dt=self.dt)
        self._plant.reset_one(i, ep)

    def reset_done(self, mask: np.ndarray) -> np.ndarray:
        """Reset the sub-envs in ``mask`` now (same-step autoreset), from their own RNG streams.

        For adapters with SB3's semantics (reset in the step that ended the episode): call it
        after a ``step`` whose ``terminated | truncated`` is ``mask``. Those sub-envs are then not
        reset again on the next step. Returns the batch observation.
        """
        mask = np.asarray(mask, dtype=bool).reshape(self.num_envs)
        if not self._rngs:
            raise RuntimeError("call reset() before reset_done()")
        for i in np.nonzero(mask)[0]:
            self._reset_index(int(i))
        self._autoreset[mask] = False
        return self._plant.observation()

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        mask = (options or {}).get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != bool or mask.shape != (self.num_envs,):
                raise ValueError(
                    f'`options["reset_mask"]` must be a bool array of shape ({self.num_envs},), '
                    f"got {mask.dtype} {mask.shape}"
                )
            if seed is not None:
                raise ValueError("give `seed` or `reset_mask`, not both")
            self.reset_done(mask)
            self._ended[mask] = False
            return self._plant.observation(), self._vector_info()
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, numbers.Integral):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            # a sequence: mypy does not narrow ``int`` out through ``numbers.Integral``
            seeds = list(cast("list[int]", seed))
            if len(seeds) != self.num_envs:
                raise ValueError(f"need {self.num_envs} seeds, got {len(seeds)}")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        for i in range(self.num_envs):
            self._reset_index(i)
        self._autoreset[:] = False
        self._ended[:] = False
        return self._plant.observation(), self._vector_info()

    def _vector_info(self) -> dict[str, Any]:
        """Gymnasium's vector info: arrays with ``_key`` masks (every key set for every env)."""
        plant = self._plant
        info: dict[str, Any] = plant.batch_info()
        info["scenario"] = plant._scenarios.copy()
        failed = plant.failed()
        if failed.any():
            info["failure"] = np.array(
                [plant.failure(i) if f else "" for i, f in enumerate(failed)], dtype=object
            )
            info["_failure"] = failed
        everywhere = np.ones(self.num_envs, dtype=bool)
        for key in _MASK_KEYS:
            info[key] = everywhere
        return info

    def step(self, actions):
        if not self._rngs:
            raise RuntimeError("call reset() before step()")
        plant = self._plant
        u_req = coolant_requests(actions, self.num_envs, self.config)
        if self._ended.any():
            raise RuntimeError(
                f"sub-envs {np.nonzero(self._ended)[0].tolist()} have ended: with autoreset_mode "
                "DISABLED, call reset(options={'reset_mask': mask}) first"
            )
        resetting = self._autoreset.copy()
        # envs that finished last step are reset now and not stepped (next-step autoreset); they
        # still pass through the batch with a dummy step whose results the reset overwrites
        u = np.where(resetting, plant.u_prev, u_req) if resetting.any() else u_req
        plant.step(u, checked=True)  # finite: coolant_requests checked them
        rec = plant.rec
        rewards = -(rec[:, R_ISEC] + rec[:, R_PENALTY]) / self.config.reward_scale
        terminated = rec[:, R_TERMINATED] != 0.0
        truncated = (rec[:, R_FAILED] != 0.0) | (plant.k >= self.config.n_steps)
        if resetting.any():
            for i in np.nonzero(resetting)[0]:
                self._reset_index(i)
            rewards[resetting] = 0.0
            terminated[resetting] = False
            truncated[resetting] = False
        done = terminated | truncated
        if self.autoreset_mode == gym.vector.AutoresetMode.SAME_STEP and done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_info = np.full(self.num_envs, None, dtype=object)
            for i in np.nonzero(done)[0]:
                final_obs[i] = plant.obs[i].copy()
                final_info[i] = plant.info(int(i))
                if rec[i, R_FAILED] != 0.0:
                    final_info[i]["failure"] = plant.failure(int(i))
                self._reset_index(int(i))
            infos = self._vector_info()
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
            return plant.observation(), rewards, terminated, truncated, infos
        infos = self._vector_info()
        if self.autoreset_mode == gym.vector.AutoresetMode.NEXT_STEP:
            self._autoreset = done
        elif self.autoreset_mode == gym.vector.AutoresetMode.DISABLED:
            self._ended = done
        return plant.observation(), rewards, terminated, truncated, infos
