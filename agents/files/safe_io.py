"""Agent files whose loading runs no code: weights, a JSON description, normalisation numbers.

SB3's ``model.zip`` stores the policy's classes, spaces and schedules with ``cloudpickle``, and
``vecnormalize.pkl`` is a plain pickle: loading either runs whatever code the file holds (a file
from a stranger can delete or create files before any check sees it). A shipped agent, and every
model ``train.py`` saves, is therefore also written as

- ``policy.pt``: the policy's ``state_dict``, read with ``torch.load(weights_only=True)``
  (tensors only; torch refuses any other object), and
- ``policy.json``: what rebuilds the SB3 policy around those weights: the algorithm, the policy
  class, the observation and action spaces as numbers, the constructor's arguments (a class
  only by a name from a fixed table: SB3's MLP policies, sb3-contrib's LSTM policy, torch's
  activations and optimisers), and the observation normalisation (mean, variance, epsilon,
  clip) as numbers.

:func:`load_safe` rebuilds the policy from the two; nothing in them is executed. The rebuilt
policy's actions are those of the SB3 model it was written from, bit for bit (the same weights
through the same network; ``tests/test_agent_files.py``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

WEIGHTS_FILE = "policy.pt"
SPEC_FILE = "policy.json"
#: ``policy.json``'s ``format`` field, for each kind of agent file (the one table of them: the
#: SB3 agents' here, the offline actors' in :mod:`agents.files.offline_policy`)
FORMATS = {
    "sb3": "alkyl_gym-agent/1",
    "offline_actor": "alkyl_gym offline actor v1: action = tanh(mlp((x - obs_mean) / obs_std))",
}
FORMAT = FORMATS["sb3"]
#: The largest policy.json read (a description of a few kilobytes; a bigger file is not one).
MAX_SPEC_BYTES = 1_000_000
#: The largest network an agent file may describe, checked from the declared shapes before
#: anything is allocated: the widest layer, the most layers of one network, and the
#: parameters of all networks together (the shipped agents have 128 x 2 and about 40,000).
MAX_LAYER_WIDTH = 4096
MAX_LAYERS = 16
MAX_PARAMETERS = 20_000_000


def _allowed_classes() -> dict[str, type]:
    """The classes a policy.json may name: SB3's policies and feature extractors, torch's
    activations and optimisers. A name outside this table is refused, never imported."""
    import torch
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
    from stable_baselines3.common import torch_layers
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    classes: list[type] = [ActorCriticPolicy, SACPolicy, TD3Policy, RecurrentActorCriticPolicy]
    classes += [torch_layers.FlattenExtractor]
    for name in ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Softplus"):
        classes.append(getattr(torch.nn, name))
    for name in ("Adam", "AdamW", "SGD", "RMSprop"):
        classes.append(getattr(torch.optim, name))
    return {f"{c.__module__}.{c.__qualname__}": c for c in classes}


def class_name(cls: type) -> str:
    """``cls`` as policy.json names it (ValueError if it is not an allowed class)."""
    name = f"{cls.__module__}.{cls.__qualname__}"
    if name not in _allowed_classes():
        raise ValueError(
            f"{name} is not a class an agent file may name (allowed: SB3's MLP policies, "
            "sb3-contrib's MlpLstmPolicy, FlattenExtractor, torch's activations and optimisers)"
        )
    return name


def _class(name: object, where: str) -> type:
    allowed = _allowed_classes()
    if not isinstance(name, str) or name not in allowed:
        shown = name[:80] if isinstance(name, str) else type(name).__name__
        raise ValueError(f"{where}: {shown!r} is not a class an agent file may name")
    return allowed[name]


@dataclass(frozen=True)
class ObsNormalizer:
    """SB3's ``VecNormalize`` observation normalisation as plain numbers (no env, no pickle).

    ``normalize_obs`` computes exactly what ``VecNormalize.normalize_obs`` does.
    """

    mean: np.ndarray
    var: np.ndarray
    epsilon: float
    clip_obs: float
    norm_obs: bool = True

    @classmethod
    def from_vecnormalize(cls, vn: Any) -> ObsNormalizer:
        """The numbers of a loaded ``VecNormalize``."""
        rms = vn.obs_rms
        return cls(
            np.array(rms.mean, dtype=np.float64),
            np.array(rms.var, dtype=np.float64),
            float(vn.epsilon),
            float(vn.clip_obs),
            bool(vn.norm_obs),
        )

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        if not self.norm_obs:
            return obs
        return np.clip(
            (obs - self.mean) / np.sqrt(self.var + self.epsilon), -self.clip_obs, self.clip_obs
        ).astype(np.float32)

    def to_json(self) -> dict[str, Any]:
        return {
            "mean": self.mean.tolist(),
            "var": self.var.tolist(),
            "epsilon": self.epsilon,
            "clip_obs": self.clip_obs,
            "norm_obs": self.norm_obs,
        }

    @classmethod
    def from_json(cls, d: object, size: int, where: str) -> ObsNormalizer:
        if not isinstance(d, dict):
            raise ValueError(f"{where}: `normalize` must be a mapping or null")
        mean = _numbers(d.get("mean"), size, f"{where}: `normalize.mean`")
        var = _numbers(d.get("var"), size, f"{where}: `normalize.var`")
        if np.any(var < 0):
            raise ValueError(f"{where}: `normalize.var` must be >= 0")
        eps, clip = d.get("epsilon"), d.get("clip_obs")
        for key, v in (("epsilon", eps), ("clip_obs", clip)):
            if not _real(v) or not 0 < float(v) < math.inf:  # type: ignore[arg-type]
                raise ValueError(f"{where}: `normalize.{key}` must be a positive number")
        return cls(mean, var, float(eps), float(clip), bool(d.get("norm_obs", True)))  # type: ignore[arg-type]


class SavedModel:
    """A policy rebuilt by :func:`load_safe`, with the part of an SB3 algorithm's interface
    that prediction uses: ``policy``, ``algo``, the spaces, and ``predict`` (the policy's)."""

    def __init__(self, algo: str, policy: Any) -> None:
        self.algo = algo
        self.policy = policy
        self.observation_space = policy.observation_space
        self.action_space = policy.action_space
        self._mean_action = _mean_action_path(policy)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        """What ``BaseAlgorithm.predict`` does: the policy's ``predict``.

        A deterministic action of a Gaussian actor-critic (PPO, a DAgger student) is its mean,
        computed by the same torch operations as SB3's but without building the distribution
        or switching the training mode on every call (bit for bit SB3's action, in a quarter of
        its time for one env: ``BENCHMARKS.md``)."""
        if deterministic and self._mean_action is not None:
            obs = np.asarray(observation)
            shape = self.observation_space.shape
            if obs.shape == shape or obs.shape[1:] == shape:
                batch = obs.reshape((-1, *shape))
                with torch.no_grad():
                    mean = self._mean_action(torch.as_tensor(batch)).numpy()
                space = self.action_space
                actions = np.clip(mean.reshape((-1, *space.shape)), space.low, space.high)
                return (actions if obs.shape != shape else actions[0]), state
        return self.policy.predict(observation, state, episode_start, deterministic)


def _mean_action_path(policy: Any) -> Any:
    """``obs tensor -> mean action`` for SB3's ``ActorCriticPolicy`` with a Gaussian head on a
    Box space (no squashing, no recurrent state), else None (SB3's own ``predict`` is used)."""
    from gymnasium import spaces
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy

    if (
        type(policy) is not ActorCriticPolicy
        or not isinstance(policy.action_dist, DiagGaussianDistribution)
        or policy.squash_output
        or not isinstance(policy.observation_space, spaces.Box)
        or not isinstance(policy.action_space, spaces.Box)
    ):
        return None
    policy.set_training_mode(False)

    def mean_action(obs: Any) -> Any:
        features = policy.extract_features(obs, policy.pi_features_extractor)
        assert isinstance(features, torch.Tensor)  # one tensor for a Box space
        return policy.action_net(policy.mlp_extractor.forward_actor(features))

    return mean_action


def _real(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _numbers(v: object, size: int, where: str, finite: bool = True) -> np.ndarray:
    if not isinstance(v, list) or len(v) != size or not all(_real(x) for x in v):
        raise ValueError(f"{where} must be a list of {size} numbers")
    a = np.array(v, dtype=np.float64)
    if finite and not np.isfinite(a).all():
        raise ValueError(f"{where} must be finite")
    return a


def _box_json(space: Any) -> dict[str, Any]:
    return {
        "shape": list(space.shape),
        "low": np.asarray(space.low, dtype=np.float64).reshape(-1).tolist(),
        "high": np.asarray(space.high, dtype=np.float64).reshape(-1).tolist(),
        "dtype": str(space.dtype),
    }


def _box(d: object, where: str) -> Any:
    from gymnasium import spaces

    if not isinstance(d, dict):
        raise ValueError(f"{where} must be a mapping (shape, low, high, dtype)")
    shape = d.get("shape")
    if (
        not isinstance(shape, list)
        or len(shape) != 1
        or not isinstance(shape[0], int)
        or not 1 <= shape[0] <= 100_000
    ):
        raise ValueError(f"{where}.shape must be [n] with n in 1..100000")
    if d.get("dtype") != "float32":
        raise ValueError(f"{where}.dtype must be float32")
    n = shape[0]
    low = _numbers(d.get("low"), n, f"{where}.low", finite=False)
    high = _numbers(d.get("high"), n, f"{where}.high", finite=False)
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), (n,), np.float32)


#: Constructor arguments that are classes (named by :func:`class_name`).
_CLASS_ARGS = ("activation_fn", "optimizer_class", "features_extractor_class")
#: Constructor arguments not written: rebuilt (``lr_schedule``) or given by the spaces.
_SKIP_ARGS = ("observation_space", "action_space", "lr_schedule")


def _plain(value: object, where: str) -> Any:
    """``value`` if it is JSON data (numbers, strings, None, lists and dicts of them)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [_plain(v, where) for v in value]
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        return {k: _plain(v, f"{where}.{k}") for k, v in value.items()}
    raise ValueError(f"{where}: a {type(value).__name__} cannot be written as agent data")


def _recurrent_parameters(policy: Any) -> dict[str, Any]:
    """The LSTM's constructor arguments of sb3-contrib's recurrent policy, which its
    ``_get_constructor_parameters`` leaves out (sb3-contrib 2.9 rebuilds its policies from the
    algorithm's ``policy_kwargs`` instead): without them the policy would be rebuilt with the
    default 256 hidden units and its weights would not fit. Empty for any other policy."""
    lstm = getattr(policy, "lstm_actor", None)
    if lstm is None:
        return {}
    return {
        "lstm_hidden_size": int(lstm.hidden_size),
        "n_lstm_layers": int(lstm.num_layers),
        "shared_lstm": bool(policy.shared_lstm),
        "enable_critic_lstm": bool(policy.enable_critic_lstm),
        "lstm_kwargs": dict(policy.lstm_kwargs),
    }


def describe(policy: Any, algo: str, normalizer: ObsNormalizer | None) -> dict[str, Any]:
    """policy.json's content for an SB3 ``policy`` (``model.policy``) of algorithm ``algo``."""
    kwargs: dict[str, Any] = {}
    params = {**policy._get_constructor_parameters(), **_recurrent_parameters(policy)}
    for key, value in params.items():
        if key in _SKIP_ARGS:
            continue
        if key in _CLASS_ARGS:
            kwargs[key] = class_name(value)
        else:
            kwargs[key] = _plain(value, key)
    return {
        "format": FORMAT,
        "algo": algo,
        "policy_class": class_name(type(policy)),
        "observation_space": _box_json(policy.observation_space),
        "action_space": _box_json(policy.action_space),
        "kwargs": kwargs,
        "normalize": None if normalizer is None else normalizer.to_json(),
    }


def write_safe(
    policy: Any, algo: str, normalizer: ObsNormalizer | None, folder: str | Path
) -> None:
    """Write ``policy.pt`` and ``policy.json`` for an SB3 policy into ``folder``.

    Raises:
        ValueError: the policy holds something that cannot be written as data (a class
            outside the fixed table of :func:`class_name`, a callable argument).
    """
    import torch

    folder = Path(folder)
    spec = describe(policy, algo, normalizer)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / (WEIGHTS_FILE + ".tmp")
    torch.save({k: v.detach().cpu() for k, v in policy.state_dict().items()}, tmp)
    tmp.replace(folder / WEIGHTS_FILE)
    tmp = folder / (SPEC_FILE + ".tmp")
    tmp.write_text(json.dumps(spec, indent=1) + "\n")
    tmp.replace(folder / SPEC_FILE)


def has_safe(folder: str | Path) -> bool:
    """Whether ``folder`` holds an agent in the format that runs no code."""
    folder = Path(folder)
    return (folder / WEIGHTS_FILE).is_file() and (folder / SPEC_FILE).is_file()


def read_spec(folder: str | Path) -> dict[str, Any]:
    """``folder/policy.json``, checked to be one (ValueError naming the file otherwise)."""
    path = Path(folder) / SPEC_FILE
    where = str(path)
    check_spec_file(path)
    try:
        spec = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as err:
        raise ValueError(f"{where}: not JSON ({type(err).__name__})") from None
    if not isinstance(spec, dict) or spec.get("format") != FORMAT:
        raise ValueError(f"{where}: not an agent description (format {FORMAT!r} expected)")
    return spec


def load_safe(folder: str | Path) -> tuple[str, Any, ObsNormalizer | None]:
    """(algorithm, SB3 policy, normaliser) rebuilt from ``folder``'s policy.pt and policy.json.

    Raises:
        ValueError: a file that is missing, malformed, names a class outside the allowed
            table, or holds weights that do not fit the described policy.
    """
    import torch

    folder = Path(folder)
    spec = read_spec(folder)
    where = str(folder / SPEC_FILE)
    algo = spec.get("algo")
    if not isinstance(algo, str):
        raise ValueError(f"{where}: `algo` must be a string")
    policy_class = _class(spec.get("policy_class"), f"{where}: `policy_class`")
    obs_space = _box(spec.get("observation_space"), f"{where}: `observation_space`")
    act_space = _box(spec.get("action_space"), f"{where}: `action_space`")
    raw = spec.get("kwargs")
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: `kwargs` must be a mapping")
    kwargs = {
        k: _class(v, f"{where}: `kwargs.{k}`") if k in _CLASS_ARGS else v for k, v in raw.items()
    }
    norm = spec.get("normalize")
    normalizer = None if norm is None else ObsNormalizer.from_json(norm, obs_space.shape[0], where)
    check_network_size(kwargs, obs_space.shape[0], act_space.shape[0], where)
    try:
        policy = policy_class(obs_space, act_space, lambda _: 0.0, **kwargs)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: cannot build the policy: {str(err)[:200]}") from None
    weights = folder / WEIGHTS_FILE
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as err:
        # weights_only refuses any object that is not a tensor or plain data, before it is built
        msg = " ".join(str(err).split())[:200]
        raise ValueError(f"{weights}: not a weights file ({type(err).__name__}: {msg})") from None
    if not isinstance(state, dict):
        raise ValueError(f"{weights}: not a state_dict")
    try:
        policy.load_state_dict(state)
    except (RuntimeError, TypeError, KeyError) as err:
        msg = " ".join(str(err).split())[:200]
        raise ValueError(f"{weights}: does not fit {where}: {msg}") from None
    check_finite_weights(state, weights)
    policy.set_training_mode(False)
    return algo, policy, normalizer


def check_finite_weights(state: dict[str, Any], weights: str | Path) -> None:
    """ValueError naming ``weights`` and the first tensor that holds NaN or inf (a policy with
    one would fail at its first step, in torch, far from the file)."""
    import torch

    for key, value in state.items():
        if isinstance(value, torch.Tensor) and value.is_floating_point():
            if not bool(torch.isfinite(value).all()):
                raise ValueError(f"{weights}: tensor {key!r} holds NaN or inf")


def _layers(arch: object, where: str) -> list[int]:
    if not isinstance(arch, list) or not all(
        isinstance(h, int) and not isinstance(h, bool) for h in arch
    ):
        raise ValueError(f"{where} must be a list of layer widths (integers)")
    if len(arch) > MAX_LAYERS:
        raise ValueError(f"{where}: {len(arch)} layers, at most {MAX_LAYERS}")
    for h in arch:
        if not 1 <= h <= MAX_LAYER_WIDTH:
            raise ValueError(
                f"{where}: a layer of width {h}, widths must be in 1..{MAX_LAYER_WIDTH}"
            )
    return arch


def _mlp_parameters(n_in: int, hidden: list[int], n_out: int) -> int:
    from itertools import pairwise

    return sum((a + 1) * b for a, b in pairwise([n_in, *hidden, n_out]))


def check_spec_file(path: Path) -> None:
    """ValueError naming ``path`` if it is larger than :data:`MAX_SPEC_BYTES` (the one limit
    of every agent description, online and offline)."""
    if path.stat().st_size > MAX_SPEC_BYTES:
        raise ValueError(f"{path}: larger than {MAX_SPEC_BYTES} bytes: not an agent description")


def check_network_size(kwargs: dict[str, Any], n_obs: int, n_act: int, where: str) -> None:
    """Refuse, from the declared shapes alone, a network wider, deeper or larger than
    :data:`MAX_LAYER_WIDTH`, :data:`MAX_LAYERS` and :data:`MAX_PARAMETERS` (``net_arch`` as a
    list or a ``pi``/``vf``/``qf`` mapping, SAC's and TD3's critics, an LSTM's hidden units and
    layers): a 2 KB policy.json cannot make torch allocate gigabytes.

    Raises:
        ValueError: naming ``where`` and the field.
    """
    arch = kwargs.get("net_arch")
    nets: list[list[int]] = []
    if isinstance(arch, dict):
        for key, value in arch.items():
            nets.append(_layers(value, f"{where}: `kwargs.net_arch.{key}`"))
    elif arch is not None:
        nets.append(_layers(arch, f"{where}: `kwargs.net_arch`"))
    n_in = n_obs
    hidden = kwargs.get("lstm_hidden_size")
    layers = kwargs.get("n_lstm_layers", 1)
    total = 0
    if hidden is not None:
        for key, v in (("lstm_hidden_size", hidden), ("n_lstm_layers", layers)):
            if not isinstance(v, int) or isinstance(v, bool):
                raise ValueError(f"{where}: `kwargs.{key}` must be an integer")
        if not 1 <= hidden <= MAX_LAYER_WIDTH or not 1 <= layers <= MAX_LAYERS:
            raise ValueError(
                f"{where}: an LSTM of {layers} x {hidden}; at most {MAX_LAYERS} layers of "
                f"{MAX_LAYER_WIDTH} units"
            )
        # actor and critic LSTMs: 4 gates of (input + hidden + 2 biases) x hidden per layer
        total += 2 * sum(
            4 * hidden * ((n_obs if k == 0 else hidden) + hidden + 2) for k in range(layers)
        )
        n_in = hidden
    critics = kwargs.get("n_critics", 2)
    if not isinstance(critics, int) or isinstance(critics, bool) or not 1 <= critics <= MAX_LAYERS:
        raise ValueError(f"{where}: `kwargs.n_critics` must be an integer in 1..{MAX_LAYERS}")
    for net in nets or [[64, 64]]:
        # the actor, the critic (SAC, TD3: n_critics Q-networks on obs + action) and targets
        total += (2 + 2 * critics) * _mlp_parameters(n_in + n_act, net, 2 * n_act + 1)
    if total > MAX_PARAMETERS:
        raise ValueError(
            f"{where}: `kwargs.net_arch` describes about {total:,} parameters, at most "
            f"{MAX_PARAMETERS:,}"
        )
