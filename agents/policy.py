"""A trained run as a controller: SB3's ``predict`` on the plain env's observations.

:func:`load_policy` turns a run folder (``config.yml`` + ``model.zip`` + ``vecnormalize.pkl``, as
``train.py`` writes them) into an :class:`AgentPolicy`. The policy keeps the agent's observation
window in the ``state`` of ``predict`` and applies the saved VecNormalize statistics, so
:func:`alkyl_gym.evaluation.rollout` scores it exactly as it scores the baselines.
"""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path
from typing import Any, cast

import numpy as np

from agents.vec_env import FRAME_SIZE, ObservationWindow
from alkyl_gym import yaml_io

CONFIG_FILE = "config.yml"
MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
BEST_DIR = "best"


class AgentPolicy:
    """A Stable-Baselines3 model behind the project's policy interface.

    Args:
        model: The SB3 model (PPO, SAC, TD3).
        history: Older frames in the observation window the model was trained on.
        obs_mean, obs_var: VecNormalize observation statistics (None: no normalisation).
        clip_obs, epsilon: VecNormalize's clipping bound and variance floor.
        name: A label for reports.

    ``predict(obs, state, episode_start, deterministic)`` takes the env's observations (N, >=3)
    and returns actions (N, 1) and the window (N, history + 1, 3) as the new state; pass the state
    back on the next call, as :func:`~alkyl_gym.evaluation.rollout` does. A ``None`` state or an
    ``episode_start`` of True starts the window afresh.
    """

    uses_info = False

    def __init__(
        self,
        model: Any,
        history: int = 0,
        obs_mean: np.ndarray | None = None,
        obs_var: np.ndarray | None = None,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
        name: str = "agent",
    ) -> None:
        self.model = model
        self.history = int(history)
        size = (self.history + 1) * FRAME_SIZE
        if obs_mean is not None:
            obs_mean = np.asarray(obs_mean, dtype=np.float64)
            obs_var = np.asarray(obs_var, dtype=np.float64)
            if obs_mean.shape != (size,) or obs_var.shape != (size,):
                raise ValueError(
                    f"normalisation statistics of shape {obs_mean.shape} do not fit a window of "
                    f"{self.history} past frames ({size} features)"
                )
        self.obs_mean = obs_mean
        self.obs_var = obs_var
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)
        self.name = name

    def normalize(self, window: np.ndarray) -> np.ndarray:
        if self.obs_mean is None:
            return window.astype(np.float32)
        obs_var = cast(np.ndarray, self.obs_var)  # given together with obs_mean
        z = (window - self.obs_mean) / np.sqrt(obs_var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        obs = np.atleast_2d(np.asarray(observation, dtype=np.float32))
        n = obs.shape[0]
        win = ObservationWindow(n, self.history)
        if state is None or np.shape(state) != win.frames.shape:
            window = win.reset(obs)
        else:
            win.frames[:] = state
            window = win.push(obs)
            if episode_start is not None:
                start = np.asarray(episode_start, dtype=bool).reshape(n)
                if start.any():
                    window = win.reset(obs, mask=start)
        action, _ = self.model.predict(self.normalize(window), deterministic=deterministic)
        return np.asarray(action, dtype=np.float32).reshape(n, -1), win.frames.copy()


def read_run_config(run: str | Path) -> dict[str, Any]:
    """The ``config.yml`` of a run folder, or a ValueError saying why ``run`` is not a run."""
    run = Path(run)
    if not run.is_dir():
        raise ValueError(f"{str(run)!r} is not a run folder (no such directory)")
    path = run / CONFIG_FILE
    if not path.is_file():
        raise ValueError(
            f"{str(run)!r} is not a run folder: it has no {CONFIG_FILE} (train.py writes one)"
        )
    config = yaml_io.load(path.read_text(), repr(str(path)))
    if not isinstance(config, dict) or "algo" not in config:
        raise ValueError(f"{str(path)!r} does not describe a run (no `algo` field)")
    return config


def model_files(path: str | Path, best: bool = False) -> tuple[Path, Path]:
    """(run folder, model file) that :func:`load_policy` reads for ``path``: the one place that
    says which model a path means.

    A run folder means its final ``model.zip`` (``best=True``: ``best/model.zip``); a run's
    ``best/`` folder, the model validation kept; a ``.zip``, itself. A shipped agent
    (``agents/trained/<name>``) is a folder whose ``model.zip`` was exported from a run's
    ``best/`` (its ``config.yml`` says so in ``shipped_model``).
    """
    path = Path(path)
    if path.is_file() and path.suffix == ".zip":
        run = path.parent
        if run.name == BEST_DIR and not (run / CONFIG_FILE).is_file():
            run = run.parent
        return run, path
    if path.name == BEST_DIR and not (path / CONFIG_FILE).is_file():
        # a run's best/ folder: the model validation kept, with the run's config one level up
        return path.parent, path / MODEL_FILE
    return path, (path / BEST_DIR / MODEL_FILE if best else path / MODEL_FILE)


def load_policy(path: str | Path, best: bool = False) -> AgentPolicy:
    """Load a run folder written by ``train.py`` as a policy.

    Args:
        path: The run folder, its ``best/`` folder, or either's ``model.zip``.
        best: Load the best model kept by validation (``best/``) instead of the final one.

    Raises:
        ValueError: ``path`` is not a run folder, or its model or statistics file is missing
            or corrupt.
    """
    from agents.training import ALGOS  # the SB3 classes, imported lazily

    run, model_path = model_files(path, best)
    config = read_run_config(run)
    algo = str(config["algo"])
    if algo not in ALGOS:
        raise ValueError(f"{str(run)!r}: unknown algorithm {algo!r}; known: {', '.join(ALGOS)}")
    if not model_path.is_file():
        raise ValueError(f"{str(run)!r} has no model file {model_path.name!r}")
    try:
        if not zipfile.is_zipfile(model_path):
            raise ValueError("not a zip archive")
        model = ALGOS[algo].load(
            model_path,
            device="cpu",
            custom_objects={"learning_rate": 0.0, "lr_schedule": lambda _: 0.0},
        )
    except Exception as exc:
        raise ValueError(f"corrupt model file {str(model_path)!r}: {exc}") from exc
    stats_path = model_path.parent / VECNORMALIZE_FILE
    mean = var = None
    clip_obs, epsilon = 10.0, 1e-8
    if config.get("normalize", {}).get("norm_obs", False):
        if not stats_path.is_file():
            raise ValueError(
                f"{str(run)!r} was trained with VecNormalize but has no {VECNORMALIZE_FILE}"
            )
        try:
            with stats_path.open("rb") as f:
                vn = pickle.load(f)
            mean, var = vn.obs_rms.mean, vn.obs_rms.var
            clip_obs, epsilon = vn.clip_obs, vn.epsilon
        except Exception as exc:
            raise ValueError(f"corrupt normalisation file {str(stats_path)!r}: {exc}") from exc
    history = int(config.get("history", 0))
    expected = (history + 1) * FRAME_SIZE
    got = model.observation_space.shape
    if got != (expected,):
        raise ValueError(
            f"{str(model_path)!r} expects observations of shape {got}, but the run's window of "
            f"{history} past frames gives ({expected},)"
        )
    return AgentPolicy(
        model, history=history, obs_mean=mean, obs_var=var, clip_obs=clip_obs,
        epsilon=epsilon, name=str(config.get("name", run.name)),
    )  # fmt: skip
