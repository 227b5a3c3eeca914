"""An offline agent's actor as a controller, saved and loaded without running code.

The actor (:mod:`agents.offline.learn` trains it) is ``tanh(mlp((x - mean) / std))`` on the features
of the run's design. It is saved as ``actor.pt``, a torch ``state_dict`` of tensors loaded
with ``torch.load(weights_only=True)``, and ``policy.json``, its layout and normalisation as
numbers: nothing in either file is executed when it is read, so a shipped offline agent needs
no pickle and no re-export.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.env.designs import Design
from agents.files.safe_io import FORMATS, SPEC_FILE

ACTOR_FILE = "actor.pt"
POLICY_FILE = SPEC_FILE  # the one name of policy.json (agents.files.safe_io)
#: The files of an offline model (what export copies).
MODEL_FILES = (ACTOR_FILE, POLICY_FILE)


def mlp(n_in: int, hidden: Sequence[int], n_out: int) -> nn.Sequential:
    """Linear layers with ReLU between them."""
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(n_in, int(h)), nn.ReLU()]
        n_in = int(h)
    layers.append(nn.Linear(n_in, n_out))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """The deployed actor: ``tanh(mlp((x - mean) / std))``, the normalisation inside."""

    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, n_in: int, hidden: Sequence[int], mean: np.ndarray, std: np.ndarray):
        super().__init__()
        self.net = mlp(n_in, hidden, 1)
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net((x - self.mean) / self.std))


def save_actor(actor: Actor, folder: Path, hidden: Sequence[int]) -> None:
    """``actor.pt`` (a state_dict of tensors) and ``policy.json`` (its layout, the
    normalisation as numbers): files whose loading runs no code."""
    folder.mkdir(parents=True, exist_ok=True)
    torch.save(
        {k: v.detach().clone() for k, v in actor.net.state_dict().items()}, folder / ACTOR_FILE
    )
    doc = {
        "format": FORMATS["offline_actor"],
        "n_in": int(actor.mean.numel()),
        "hidden": [int(h) for h in hidden],
        "obs_mean": [float(x) for x in actor.mean],
        "obs_std": [float(x) for x in actor.std],
    }
    (folder / POLICY_FILE).write_text(json.dumps(doc, indent=1) + "\n")


class OfflinePolicy:
    """An offline actor behind the policy interface: the design, then the actor (batched).

    ``predict`` keeps the design's state in ``state``, as :class:`agents.files.policy.AgentPolicy`.
    """

    uses_info = False

    def __init__(self, actor: Actor, design: Design, name: str = "offline") -> None:
        self.actor = actor.eval()
        self.design = design
        self.name = name

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        design = self.design
        features, state = design.step_features(observation, state, episode_start)
        n = state.shape[0]
        with torch.no_grad():
            a = self.actor(torch.as_tensor(features)).numpy().astype(np.float64)
        return design.act(state, a.reshape(n, -1)), state


def read_actor(folder: Path) -> Actor:
    """The actor saved by :func:`save_actor` (``weights_only`` torch load and JSON).

    Raises:
        ValueError: a missing or corrupt file, or weights that do not fit the layout.
    """
    from agents.files.safe_io import check_finite_weights, check_network_size, check_spec_file

    try:
        # the size first, from the file system: a 200 MB policy.json is not read
        check_spec_file(folder / POLICY_FILE)
        doc = json.loads((folder / POLICY_FILE).read_text())
        if not isinstance(doc, dict):
            raise ValueError(f"a {type(doc).__name__}, not a mapping")
        mean = np.asarray(doc["obs_mean"], dtype=np.float32)
        std = np.asarray(doc["obs_std"], dtype=np.float32)
        n_in = doc["n_in"]
        if not isinstance(n_in, int) or not 1 <= n_in <= 100_000 or mean.shape != (n_in,):
            raise ValueError(f"`n_in` must be the length of `obs_mean`, got {n_in!r}")
        check_network_size({"net_arch": doc["hidden"], "n_critics": 1}, n_in, 1, POLICY_FILE)
        actor = Actor(n_in, list(doc["hidden"]), mean, std)
        state = torch.load(folder / ACTOR_FILE, weights_only=True, map_location="cpu")
        actor.net.load_state_dict(state)
        check_finite_weights(state, ACTOR_FILE)
    except FileNotFoundError as exc:
        raise ValueError(
            f"{str(folder)!r} has no offline model file {Path(exc.filename).name!r}"
        ) from exc
    except Exception as exc:
        raise ValueError(
            f"corrupt offline model in {str(folder)!r}: {type(exc).__name__}: {exc}"
        ) from exc
    if not (np.all(np.isfinite(mean)) and np.all(std > 0)):
        raise ValueError(f"{str(folder / POLICY_FILE)!r}: bad normalisation statistics")
    return actor


def load_offline(folder: Path, design: Design, name: str = "offline") -> OfflinePolicy:
    """The offline actor in ``folder`` behind ``design`` (the run's, from its ``config.yml``):
    what :func:`agents.load_policy` returns for a run whose ``config.yml`` says ``offline``.

    Raises:
        ValueError: a missing or corrupt model, or one that does not fit the design.
    """
    actor = read_actor(Path(folder))
    if int(actor.mean.numel()) != design.obs_size:
        raise ValueError(
            f"{str(folder)!r}: the actor takes {actor.mean.numel()} features, but the run's "
            f"design {design!r} gives {design.obs_size}"
        )
    return OfflinePolicy(actor, design, name=name)
