"""What an offline agent learns from: the logged transitions of Minari datasets, seen through a
design (the actor's inputs, and each logged action inverted into the design's action).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.env.designs import Design, design_action


class OfflineError(ValueError):
    """A bad offline run: its message is one line for the command line."""


# --- the dataset, through the design ---------------------------------------------------------


@dataclass
class Transitions:
    """The logged transitions in the design's spaces (float32 arrays, one row per step)."""

    obs: np.ndarray  # (T, F)
    action: np.ndarray  # (T, 1) in [-1, 1]
    reward: np.ndarray  # (T, 1), balanced
    next_obs: np.ndarray  # (T, F)
    terminated: np.ndarray  # (T, 1) bool
    family: np.ndarray  # (T,) index into families
    families: list[str]
    clipped: float  # the fraction of logged actions outside the design's action range

    def __len__(self) -> int:
        return int(self.obs.shape[0])


def episode_features(
    design: Design, observations: np.ndarray, actions: np.ndarray
) -> tuple[np.ndarray, np.ndarray, int]:
    """Logged episodes of one length through the design, all at once.

    Args:
        design: The design (its state is made afresh here).
        observations: (E, n + 1, obs) or (n + 1, obs), the env's observations.
        actions: (E, n, 1) or (n, 1), the env's actions.

    Returns:
        The design's inputs (E, n + 1, F), its actions (E, n, 1) clipped to [-1, 1] (without
        the leading axis for one episode), and how many logged actions lay outside [-1, 1].
    """
    single = np.ndim(observations) == 2
    obs = np.asarray(observations)[None] if single else np.asarray(observations)
    act = np.asarray(actions)[None] if single else np.asarray(actions)
    e, n = act.shape[0], act.shape[1]
    state = design.init_state(e)
    feats = np.zeros((e, n + 1, design.obs_size), dtype=np.float32)
    acts = np.zeros((e, n, 1), dtype=np.float32)
    clipped = 0
    for t in range(n + 1):
        fresh = np.full(e, t == 0)
        feats[:, t] = design.observe(state, obs[:, t], fresh)
        if t == n:
            break
        a = design_action(design, state, act[:, t].reshape(e, 1))
        clipped += int(np.sum(np.abs(a) > 1.0 + 1e-6))
        a = np.clip(a, -1.0, 1.0)
        acts[:, t] = a
        design.act(state, a)  # the design's memory as the deployed policy would leave it
    return (feats[0], acts[0], clipped) if single else (feats, acts, clipped)


def load_transitions(
    dataset_ids: Sequence[str], root: str | Path, design: Design, reward_balance: bool = True
) -> tuple[Transitions, dict[str, Any]]:
    """The transitions of the datasets through ``design``, and a record of what was read.

    With ``reward_balance`` each family's rewards are divided by its mean step cost over the
    data (relative to the families' mean), so a loud family (``startup``) does not outweigh
    a quiet one in the critic's loss, as ``reward_balance`` does for the online agents.
    """
    from agents.offline.datasets import load_dataset, parse_dataset_id

    parts: dict[str, list[tuple[np.ndarray, ...]]] = {}
    record: dict[str, Any] = {"datasets": {}}
    clipped = steps = 0
    for ident in dataset_ids:
        family, _ = parse_dataset_id(ident)
        ds = load_dataset(ident, root)
        env_space = ds.spec.observation_space
        if env_space.shape[0] < 3:
            raise OfflineError(f"{ident}: observations of shape {env_space.shape}, expected (3,)")
        by_length: dict[int, list[Any]] = {}
        for ep in _episodes(ds, ident):
            by_length.setdefault(len(ep.actions), []).append(ep)
        # the episodes of one length go through the design together (one batched call a step)
        for eps in by_length.values():
            feats, acts, c = episode_features(
                design,
                np.stack([ep.observations for ep in eps]),
                np.stack([ep.actions for ep in eps]),
            )
            clipped += c
            for k, ep in enumerate(eps):
                steps += len(ep.actions)
                term = np.zeros((len(ep.actions), 1), dtype=bool)
                term[-1, 0] = bool(ep.terminations[-1])
                parts.setdefault(family, []).append(
                    (feats[k, :-1], acts[k], ep.rewards.reshape(-1, 1), feats[k, 1:], term)
                )
        record["datasets"][ident] = {
            "episodes": int(ds.total_episodes),
            "steps": int(ds.total_steps),
        }
    if not parts:
        raise OfflineError("no datasets given (--dataset)")
    families = list(parts)
    mean_cost = {f: -float(np.mean(np.concatenate([p[2] for p in parts[f]]))) for f in families}
    base = float(np.mean(list(mean_cost.values())))
    scale = {f: (mean_cost[f] / base if reward_balance and base > 0 else 1.0) for f in families}
    cols: list[list[np.ndarray]] = [[], [], [], [], [], []]
    for k, f in enumerate(families):
        for p in parts[f]:
            for j in range(5):
                cols[j].append(p[j] / scale[f] if j == 2 else p[j])
            cols[5].append(np.full(len(p[0]), k))
    obs, act, rew, nxt, term, fam = (np.concatenate(c) for c in cols)
    record["reward_scales"] = {f: round(scale[f], 6) for f in families}
    record["clipped_actions"] = round(clipped / max(steps, 1), 6)
    return (
        Transitions(
            obs.astype(np.float32),
            act.astype(np.float32),
            rew.astype(np.float32),
            nxt.astype(np.float32),
            term,
            fam,
            families,
            clipped / max(steps, 1),
        ),
        record,
    )


def _episodes(ds: Any, ident: str) -> list[Any]:
    """Every episode of ``ds``, checked: finite observations, actions and rewards, actions
    within the action space (a logged action of 1e30 is not clipped without a word).

    Raises:
        OfflineError: one line naming the dataset, the episode and what is wrong (also for a
            file that Minari or Arrow cannot read).
    """
    try:
        episodes = list(ds.iterate_episodes())
    except Exception as exc:  # Arrow, HDF5 and file errors: the data on disk is not one
        msg = " ".join(str(exc).split())[:200]
        raise OfflineError(
            f"{ident}: cannot read the episodes ({type(exc).__name__}: {msg})"
        ) from None
    for ep in episodes:
        where = f"{ident}, episode {ep.id}"
        for key in ("observations", "actions", "rewards"):
            value = np.asarray(getattr(ep, key), dtype=np.float64)
            if not np.all(np.isfinite(value)):
                raise OfflineError(f"{where}: {key} hold NaN or inf")
        _check_observations(np.asarray(ep.observations, dtype=np.float64), where)
        act = np.asarray(ep.actions, dtype=np.float64)
        if np.any(np.abs(act) > 1.0 + 1e-6):
            raise OfflineError(
                f"{where}: actions outside the action space [-1, 1] (up to {np.abs(act).max():.3g})"
            )
    return episodes


#: The env's observation entries a dataset holds (``history=0``), by name.
OBSERVATION_FIELDS = ("measurement", "setpoint", "last_coolant")


def _check_observations(obs: np.ndarray, where: str) -> None:
    """OfflineError naming the field if ``obs`` (steps, 3) leaves the env's observation space
    (an observation of 3e38 is finite, and then overflows the design's features)."""
    from alkyl_gym.env import EnvConfig

    space = EnvConfig().observation_space()
    if obs.ndim != 2 or obs.shape[1] != len(OBSERVATION_FIELDS):
        raise OfflineError(
            f"{where}: observations of shape {obs.shape}, expected (steps, {len(OBSERVATION_FIELDS)})"
        )
    tol = 1e-6
    for j, name in enumerate(OBSERVATION_FIELDS):
        low, high = float(space.low[j]), float(space.high[j])
        col = obs[:, j]
        bad = (col < low - tol) | (col > high + tol)
        if bad.any():
            k = int(np.argmax(bad))
            raise OfflineError(
                f"{where}: observation `{name}` is {col[k]:.3g} at step {k}, outside the "
                f"observation space {low:g}..{high:g}"
            )


# --- networks --------------------------------------------------------------------------------


# --- training --------------------------------------------------------------------------------


def expand_datasets(datasets: Sequence[str], families: Sequence[str] | None = None) -> list[str]:
    """Dataset ids: an id as given, a kind (``historian``) for each of ``families`` (a list of
    family names; None: every family).

    Raises:
        TypeError: ``families`` is a text (the command line parses ``nominal,load`` or ``all``).
    """
    from agents.offline.datasets import dataset_id
    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    if isinstance(families, str):
        raise TypeError(
            f"`families` must be a list of family names or None (every family), got {families!r}"
        )
    fams = list(SCENARIO_FAMILIES) if families is None else [str(f) for f in families]
    out: list[str] = []
    for d in datasets:
        out += [str(d)] if "/" in str(d) else [dataset_id(f, str(d)) for f in fams]
    return list(dict.fromkeys(out))
