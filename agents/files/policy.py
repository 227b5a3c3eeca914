"""A trained run as a controller: SB3's ``predict`` on the plain env's observations.

:func:`load_policy` turns a run folder (``config.yml`` with ``policy.pt`` + ``policy.json``, as
``train.py`` and ``python -m agents.export`` write them) into an :class:`AgentPolicy`. The
policy keeps the agent's observation window in the ``state`` of ``predict`` and applies the
saved normalisation statistics, so :func:`alkyl_gym.evaluation.rollout` scores it exactly as it
scores the baselines.

Which files load: ``policy.pt`` + ``policy.json`` (:mod:`agents.files.safe_io`) run no code when
read, and load from anywhere. SB3's own ``model.zip`` and ``vecnormalize.pkl`` are pickles:
reading one runs any code it holds, so they load only with ``trust=True`` (``evaluate.py
--trust``), for files you made or whose source you trust; without it they are refused before a
byte of them is unpickled.
"""

from __future__ import annotations

import copy
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from stable_baselines3.common.vec_env import VecNormalize

from agents.env.designs import Design, make_design
from agents.env.vec_env import check_env_kwargs
from agents.files.privileged import PrivilegedCriticPolicy, deployable_model
from agents.files.safe_io import (
    SPEC_FILE,
    WEIGHTS_FILE,
    ObsNormalizer,
    SavedModel,
    has_safe,
    load_safe,
)
from agents.registry import ALGOS, lstm_of
from alkyl_gym import yaml_io
from alkyl_gym.env import EnvConfig

CONFIG_FILE = "config.yml"
#: The largest ``config.yml`` read [bytes]: a run's config is a few kilobytes (a 40 MB one took
#: minutes and gigabytes to parse, deaf to Ctrl-C), so a larger file is refused unread.
MAX_CONFIG_BYTES = 1_000_000
MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
BEST_DIR = "best"
#: An offline agent's model file (agents/files/offline_policy.py's ACTOR_FILE).
OFFLINE_ACTOR_FILE = "actor.pt"


class AgentPolicy:
    """A Stable-Baselines3 model behind the project's policy interface.

    Args:
        model: The SB3 model (PPO, RecurrentPPO, SAC, TD3), or a :class:`SavedModel`.
        design: The run's design (:mod:`agents.env.designs`): what the model sees and what its
            output does; None: the plain window of ``history`` past frames.
        normalizer: The run's observation normalisation: an :class:`ObsNormalizer` or SB3's
            ``VecNormalize`` (its numbers are taken; no env needed), or None for a run without
            observation normalisation.
        name: A label for reports.
        history: The window's past frames when no ``design`` is given.
        trained_by: How the network was trained when that is not its algorithm's own way
            (``"dagger"``: a PPO-shaped student regressed on a teacher's labels); shown by
            :meth:`describe`.

    ``predict(obs, state, episode_start, deterministic)`` takes the env's observations (N, >=3)
    and returns actions (N, 1) and the state (N, :attr:`state_width`): the design's
    (``design.state_width`` columns), then, for a recurrent model (``recurrent_ppo``), the
    actor's LSTM hidden and cell states (:attr:`lstm_width` columns, float32 values held
    exactly in float64). Pass the state back on the next call, as
    :func:`~alkyl_gym.evaluation.rollout` does. A ``None`` state (or one of another shape)
    starts every env afresh, an ``episode_start`` of True that env: its design and its LSTM
    (SB3's own reset, applied by the model's ``predict``), so two episodes of a batch share
    nothing.
    """

    uses_info = False

    def __init__(
        self,
        model: Any,
        design: Design | None = None,
        normalizer: ObsNormalizer | VecNormalize | None = None,
        name: str = "agent",
        history: int = 0,
        trained_by: str | None = None,
    ) -> None:
        self.model = model
        self.trained_by = trained_by
        self.design = design if design is not None else Design(history=history)
        self.history = self.design.history
        if isinstance(normalizer, VecNormalize):
            normalizer = ObsNormalizer.from_vecnormalize(normalizer)
        if normalizer is not None and not normalizer.norm_obs:
            normalizer = None
        if normalizer is not None and normalizer.mean.shape != (self.design.obs_size,):
            raise ValueError(
                f"normalisation statistics of shape {normalizer.mean.shape} do not fit the "
                f"design {self.design!r} ({self.design.obs_size} features)"
            )
        self.normalizer: ObsNormalizer | None = normalizer
        self.name = name
        lstm = lstm_of(getattr(model, "policy", None))  # any object with predict may stand in
        #: (layers, hidden units) of the actor's LSTM; None for a feed-forward model
        self.lstm_shape: tuple[int, int] | None = (
            None if lstm is None else (int(lstm.num_layers), int(lstm.hidden_size))
        )

    @property
    def lstm_width(self) -> int:
        """State columns of the LSTM: hidden and cell state of every layer (0: no LSTM)."""
        return 0 if self.lstm_shape is None else 2 * self.lstm_shape[0] * self.lstm_shape[1]

    @property
    def state_width(self) -> int:
        """Columns of ``predict``'s state: the design's, then the LSTM's."""
        return self.design.state_width + self.lstm_width

    def describe(self) -> dict[str, Any]:
        """The settings a leaderboard shows: the algorithm (SB3's class name, whichever file
        the model came from) and the observation window (and a recurrent model's LSTM)."""
        model = self.model
        algo = ALGOS[model.algo].__name__ if isinstance(model, SavedModel) else type(model).__name__
        out: dict[str, Any] = {"algo": algo, "history": self.history}
        if self.trained_by is not None:
            out["trained_by"] = self.trained_by
        if self.lstm_shape is not None:
            out["lstm"] = f"{self.lstm_shape[0]}x{self.lstm_shape[1]}"
        return out

    def for_env(self, env: Any) -> AgentPolicy:
        """This policy configured for ``env``: a design with ``for_env`` (``physical``) is
        rebuilt from the env's declared properties (:mod:`agents.env.physical`); any other design
        reads nothing of the env, and the policy is returned as it is.
        :func:`alkyl_gym.evaluation.rollout` calls this before the first step."""
        configure = getattr(self.design, "for_env", None)
        if not callable(configure):
            return self
        clone = copy.copy(self)
        clone.design = configure(env)
        return clone

    @property
    def obs_mean(self) -> np.ndarray | None:
        """The observation mean of the normalisation (None without it)."""
        return None if self.normalizer is None else self.normalizer.mean

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        design = self.design
        if self.lstm_shape is None:
            features, state = design.step_features(observation, state, episode_start)
            n = state.shape[0]
            if self.normalizer is not None:
                features = self.normalizer.normalize_obs(features)
            action, _ = self.model.predict(features.astype(np.float32), deterministic=deterministic)
            action = design.act(state, np.asarray(action, dtype=np.float32).reshape(n, -1))
            return action, state
        n = np.atleast_2d(np.asarray(observation)).shape[0]
        width = design.state_width
        if state is None or np.shape(state) != (n, self.state_width):
            # no state of this batch: every env starts afresh, design and LSTM alike
            design_state, lstm = None, self._lstm_init(n)
            fresh = np.ones(n, dtype=bool)
        else:
            state = np.asarray(state, dtype=np.float64)
            design_state, lstm = state[:, :width], self._lstm_unpack(state[:, width:])
            fresh = (
                np.zeros(n, dtype=bool)
                if episode_start is None
                else np.asarray(episode_start, dtype=bool).reshape(n)
            )
        features, design_state = design.step_features(observation, design_state, fresh)
        if self.normalizer is not None:
            features = self.normalizer.normalize_obs(features)
        # the model zeroes the LSTM state of the rows in `fresh` before it steps them
        action, lstm = self.model.predict(
            features.astype(np.float32), lstm, fresh, deterministic=deterministic
        )
        action = design.act(design_state, np.asarray(action, dtype=np.float32).reshape(n, -1))
        return action, np.concatenate([design_state, self._lstm_pack(lstm)], axis=1)

    def _lstm_init(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """SB3's zero LSTM state (hidden, cell), each (layers, n, hidden units)."""
        layers, hidden = cast("tuple[int, int]", self.lstm_shape)
        return np.zeros((layers, n, hidden), np.float32), np.zeros((layers, n, hidden), np.float32)

    def _lstm_pack(self, lstm: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """(hidden, cell), each (layers, n, units) -> (n, 2 layers units), one row per env."""
        n = lstm[0].shape[1]
        rows = [np.swapaxes(np.asarray(a), 0, 1).reshape(n, -1) for a in lstm]
        return np.concatenate(rows, axis=1).astype(np.float64)

    def _lstm_unpack(self, columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The inverse of :meth:`_lstm_pack` (float32, as the model computes)."""
        layers, hidden = cast("tuple[int, int]", self.lstm_shape)
        n, half = columns.shape[0], layers * hidden
        h, c = (
            np.swapaxes(columns[:, k * half : (k + 1) * half].reshape(n, layers, hidden), 0, 1)
            for k in (0, 1)
        )
        return np.ascontiguousarray(h, np.float32), np.ascontiguousarray(c, np.float32)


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
    size = path.stat().st_size
    if size > MAX_CONFIG_BYTES:
        raise ValueError(
            f"{str(path)!r} is {size:,} bytes, larger than a run's config can be "
            f"({MAX_CONFIG_BYTES:,}): not read"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{str(path)!r} is not UTF-8 text (byte {exc.start}: {exc.reason}): not a run's config"
        ) from None
    config = yaml_io.load(text, repr(str(path)))
    if not isinstance(config, dict) or "algo" not in config:
        raise ValueError(f"{str(path)!r} does not describe a run (no `algo` field)")
    return config


def model_files(path: str | Path, best: bool = False) -> tuple[Path, Path]:
    """(run folder, model file) that :func:`load_policy` reads for ``path``: the one place that
    says which model a path means.

    A run folder means its final ``model.zip`` (``best=True``: ``best/model.zip``); a run's
    ``best/`` folder, the model validation kept; a ``.zip``, itself. :func:`load_policy`
    reads a ``model.zip`` from the ``policy.pt`` + ``policy.json`` beside it when they are
    there (the file itself need not exist). A shipped agent (``agents/trained/<name>``) is a
    folder of those two, exported from a run's ``best/`` (its ``config.yml`` says so in
    ``shipped_model``).
    """
    path = Path(path)
    if path.is_file() and path.suffix == ".zip":
        run = path.parent
        if run.name == BEST_DIR and not (run / CONFIG_FILE).is_file():
            run = run.parent
        return run, path
    if path.name == BEST_DIR and not (path / CONFIG_FILE).is_file():
        # a run's best/ folder: the model validation kept, with the run's config one level up
        run, model = path.parent, path / MODEL_FILE
    else:
        run, model = path, (path / BEST_DIR / MODEL_FILE if best else path / MODEL_FILE)
    if not model.is_file() and (model.parent / OFFLINE_ACTOR_FILE).is_file():
        # an offline agent's actor (agents/files/offline_policy.py), beside its policy.json
        model = model.parent / OFFLINE_ACTOR_FILE
    return run, model


class UntrustedFileError(ValueError):
    """A pickled agent file (SB3's ``model.zip``, ``vecnormalize.pkl``) asked for without
    ``trust=True``: reading it would run any code it holds."""


#: How the refusal of a pickled file ends: the risk and the way out, in one line.
TRUST_HINT = (
    "it is a pickle, and loading it runs any code it holds; load it only if you made it or "
    "trust its source (evaluate.py --trust, load_policy(..., trust=True)), or convert it once "
    "(python -m agents.export --convert PATH --trust) and load the result without"
)


@dataclass(frozen=True)
class _Loaded:
    algo: str
    model: Any  # an SB3 algorithm or a SavedModel: both have predict, policy and the spaces
    normalizer: ObsNormalizer | VecNormalize | None


def _load_pickled(model_path: Path, algo: str, norm_obs: bool, run: Path) -> _Loaded:
    """SB3's own files: runs the pickles inside (the caller has been told to trust them)."""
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
    normalizer = None
    if norm_obs:
        if not stats_path.is_file():
            raise ValueError(
                f"{str(run)!r} was trained with VecNormalize but has no {VECNORMALIZE_FILE}"
            )
        try:
            with stats_path.open("rb") as f:
                normalizer = pickle.load(f)
            if not isinstance(normalizer, VecNormalize):
                raise ValueError(f"a {type(normalizer).__name__}, not a VecNormalize")
        except Exception as exc:
            raise ValueError(f"corrupt normalisation file {str(stats_path)!r}: {exc}") from exc
    if isinstance(model.policy, PrivilegedCriticPolicy):
        # the deployed policy is the actor alone, on the design's columns (agents/files/privileged.py)
        frozen = None if normalizer is None else ObsNormalizer.from_vecnormalize(normalizer)
        actor, frozen = deployable_model(model, frozen)
        return _Loaded(algo, actor, frozen)
    return _Loaded(algo, model, normalizer)


def load_policy(path: str | Path, best: bool = False, trust: bool = False) -> AgentPolicy:
    """Load a run folder written by ``train.py`` (or a shipped agent) as a policy.

    The model is read from ``policy.pt`` + ``policy.json`` beside the model file when they are
    there: weights and numbers, nothing executed. SB3's pickled ``model.zip`` and
    ``vecnormalize.pkl`` (a checkpoint, a run of an older ``train.py``, a file from elsewhere)
    are read only with ``trust=True``.

    Args:
        path: The run folder, its ``best/`` folder, or a ``.zip`` model file in either.
        best: Load the best model kept by validation (``best/``) instead of the final one.
        trust: Read pickled SB3 files, which runs any code they hold: only for files you made
            or whose source you trust.

    Raises:
        UntrustedFileError: only pickled files are there and ``trust`` is False (nothing has
            been read from them).
        ValueError: ``path`` is not a run folder, or its model or statistics file is missing
            or corrupt.
    """
    run, model_path = model_files(path, best)
    config = read_run_config(run)
    # a distilled student (agents/imitation/dagger.py) is an SB3 policy of the algorithm in `student`
    algo = str(config.get("student", config["algo"]))
    if config.get("offline"):
        # an offline agent (agents/offline/learn.py): a state_dict and JSON, loaded without pickle
        from agents.files.offline_policy import load_offline

        name = str(config.get("name", run.name))
        return load_offline(model_path.parent, design_of(config), name)  # type: ignore[return-value]
    if algo not in ALGOS:
        raise ValueError(f"{str(run)!r}: unknown algorithm {algo!r}; known: {', '.join(ALGOS)}")
    norm_obs = bool((config.get("normalize") or {}).get("norm_obs", False))
    folder = model_path.parent
    if model_path.name == MODEL_FILE and has_safe(folder):
        saved_algo, sb3_policy, normalizer = load_safe(folder)
        model = SavedModel(saved_algo, sb3_policy)
        if saved_algo != algo:
            raise ValueError(
                f"{str(folder / SPEC_FILE)!r} holds a {saved_algo} policy, but "
                f"{str(run / CONFIG_FILE)!r} says {algo}"
            )
        if norm_obs and normalizer is None:
            raise ValueError(
                f"{str(run)!r} was trained with VecNormalize but {SPEC_FILE} has no statistics"
            )
        if not norm_obs and normalizer is not None and normalizer.norm_obs:
            # ignoring them would feed the network raw observations it never saw
            raise ValueError(
                f"{str(run / CONFIG_FILE)!r} says `normalize.norm_obs: false` but "
                f"{str(folder / SPEC_FILE)!r} holds normalisation statistics: one of the two "
                "is wrong"
            )
        loaded = _Loaded(algo, model, normalizer)
    elif not model_path.is_file():
        raise ValueError(
            f"{str(run)!r} has no model: neither {WEIGHTS_FILE} + {SPEC_FILE} nor "
            f"{model_path.name!r} in {str(folder)!r}"
        )
    elif not trust:
        raise UntrustedFileError(
            f"{str(model_path)!r} is SB3's pickled format (no {WEIGHTS_FILE} + {SPEC_FILE} "
            f"beside it): {TRUST_HINT}"
        )
    else:
        loaded = _load_pickled(model_path, algo, norm_obs, run)
    design = design_of(config)
    got = loaded.model.observation_space.shape
    if got != (design.obs_size,):
        raise ValueError(
            f"{str(model_path)!r} expects observations of shape {got}, but the run's design "
            f"{design!r} gives ({design.obs_size},)"
        )
    return AgentPolicy(
        loaded.model,
        design,
        loaded.normalizer if norm_obs else None,
        name=str(config.get("name", run.name)),
        trained_by=str(config["algo"]) if "student" in config else None,
    )


def design_of(config: dict[str, Any]) -> Design:
    """The design a run was trained with, rebuilt from its ``config.yml`` (the plain window of
    ``history`` frames for runs from before designs were recorded)."""
    hyperparams = config.get("hyperparams") or {}
    if not isinstance(hyperparams, dict):
        raise ValueError(f"a run config's `hyperparams` must be a mapping, got {hyperparams!r}")
    env_kwargs = check_env_kwargs(hyperparams.get("env_kwargs"), "`hyperparams.env_kwargs`")
    try:
        env_config = EnvConfig(**{k: v for k, v in env_kwargs.items() if k != "history"})
    except TypeError as exc:
        raise ValueError(f"`hyperparams.env_kwargs`: {exc}") from exc
    spec = config.get("design") or {"name": "window"}
    if not isinstance(spec, (str, dict)):
        raise ValueError(f"a run config's `design` must be a name or a mapping, got {spec!r}")
    return make_design(spec, env_config, config.get("history", 0))
