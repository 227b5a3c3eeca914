"""Offline datasets in Minari format: what a plant's historian would hold, from the train splits.

``python -m agents.datasets --kind historian --scenario load --episodes 64 --out datasets/``
writes the Minari dataset ``alkyl_gym/load/historian-v0`` under ``datasets/`` (the folder is
Minari's ``MINARI_DATASETS_PATH``); ``minari.load_dataset`` reads it back with nothing
downloaded (:func:`load_dataset` sets the path). The kinds (:data:`KINDS`):

``historian``
    The tuned observer-PI (the leaderboard's ``observer_pi``) as it runs today, on the
    family's own disturbances, noise and delays: the logs of the loop as it is.
``step-tests``
    The same loop with a plant engineer's identification test on top: a pseudo-random binary
    sequence added to the PI's coolant request (±0.5 to ±1.5 K, one amplitude per episode,
    held 30 to 120 s between switches), the PI's observer fed its own share of the coolant
    (the test signal is a known bias downstream of the controller, as a DCS bias block adds
    it). A 1 K coolant move moves the reactor by a few tenths of a kelvin: a test a refinery
    accepts, and what gives the logs information on how the coolant moves the temperature.
``expert``
    The non-privileged NMPC (``nmpc``, CasADi: the extra ``[optimal]``; about 2 s an episode).
``random``
    A uniformly random coolant each interval: the reference minimum.

Every dataset has the env's own observation and action spaces (``history=0``, normalised
actions), records the env spec of its family's train split, and ``ref_min_score`` /
``ref_max_score``: the mean return of ``random`` and of ``nmpc`` on the family's train seeds
:data:`REFERENCE_SEED_START` on (:data:`REFERENCES_FILE`, made once by ``--references``), so
``minari.get_normalized_score`` works. Each episode's reset is kept in the episode's
``seed`` and ``options["scenario_values"]`` (the drawn scenario as JSON): ``replay`` runs the
recorded actions through a fresh env to the recorded rewards (``tests/test_offline.py``).

Episodes use the train split's seeds from a block per kind (:data:`SEED_STARTS`: the seed
plan's ``dataset.<kind>`` blocks, :data:`alkyl_gym.scenarios.SEED_PLAN`), disjoint from the
online agents' training, validation and reward balance seeds; so a dataset is a pure function
of its arguments and the code.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# the behaviour policies and the step test's PRBS settings (agents/offline/behaviour.py)
from agents.offline.behaviour import (  # noqa: F401  (the policies, also by this module's name)
    KINDS,
    PRBS_AMPLITUDE,
    PRBS_HOLD,
    RandomPolicy,
    StepTestPolicy,
    behaviour_policy,
)
from agents.offline.dataset_folder import check_target, move_into_place
from alkyl_gym import ENV_ID
from alkyl_gym.env import AlkylationEnv, AlkylationVectorEnv
from alkyl_gym.scenarios import SCENARIO_FAMILIES, episode_from_values, episode_seeds, seed_block
from alkyl_gym.util import did_you_mean, require

#: The first train-split seed of each kind's episodes (a block of 20000 each).
SEED_STARTS = {kind: seed_block(f"dataset.{kind}").start for kind in KINDS}
SEED_BLOCK = min(seed_block(f"dataset.{kind}").size for kind in KINDS)
#: The behaviour policy of each kind, as Minari's ``algorithm_name``.
ALGORITHMS = {
    "historian": "observer_pi",
    "step-tests": "observer_pi + PRBS coolant test signal",
    "expert": "nmpc",
    "random": "uniform random coolant",
}
#: Train-split seeds on which the reference scores are measured (random and nmpc).
REFERENCE_SEED_START, REFERENCE_EPISODES = seed_block("dataset.references").start, 16
#: The reference returns per family (``python -m agents.datasets --references`` writes it).
REFERENCES_FILE = Path(__file__).resolve().parents[1] / "data" / "offline_references.json"
#: The Minari namespace of the datasets: ``alkyl_gym/<family>/<kind>-v0``.
NAMESPACE = "alkyl_gym"
VERSION = 0
#: The default folder of the datasets (Minari's ``MINARI_DATASETS_PATH``), beside the checkout.
DEFAULT_ROOT = Path("datasets")


def dataset_id(family: str, kind: str) -> str:
    """``alkyl_gym/<family>/<kind>-v0``, checked."""
    check_family(family)
    check_kind(kind)
    return f"{NAMESPACE}/{family}/{kind}-v{VERSION}"


def parse_dataset_id(ident: str) -> tuple[str, str]:
    """(family, kind) of a dataset id made by :func:`dataset_id`.

    Raises:
        ValueError: not such an id.
    """
    parts = str(ident).split("/")
    if len(parts) != 3 or parts[0] != NAMESPACE or not parts[2].endswith(f"-v{VERSION}"):
        raise ValueError(f"a dataset id is {NAMESPACE}/<family>/<kind>-v{VERSION}, got {ident!r}")
    family, kind = parts[1], parts[2][: -len(f"-v{VERSION}")]
    check_family(family)
    check_kind(kind)
    return family, kind


def check_kind(kind: str) -> None:
    if kind not in KINDS:
        hint = did_you_mean(kind, KINDS)
        raise ValueError(f"unknown dataset kind {kind!r}{hint}; known: {', '.join(KINDS)}")


def check_family(family: str) -> None:
    if family not in SCENARIO_FAMILIES:
        hint = did_you_mean(family, SCENARIO_FAMILIES)
        raise ValueError(
            f"unknown scenario family {family!r}{hint}; known: {', '.join(SCENARIO_FAMILIES)}"
        )


def _minari() -> Any:
    return require("minari", "offline", "the offline datasets")


@contextlib.contextmanager
def minari_root(root: str | Path) -> Iterator[Path]:
    """Point Minari at ``root`` (``MINARI_DATASETS_PATH``) for the duration of the block."""
    root = Path(root).resolve()
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield root
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def load_dataset(ident: str, root: str | Path = DEFAULT_ROOT) -> Any:
    """``minari.load_dataset(ident)`` from the local folder ``root`` (nothing is downloaded).

    Raises:
        ValueError: no such dataset under ``root`` (with the command that builds it).
    """
    family, kind = parse_dataset_id(ident)
    minari = _minari()
    with minari_root(root) as path:
        if not (path / ident / "data" / "metadata.json").is_file():
            raise ValueError(
                f"no dataset {ident!r} under {str(path)!r}; build it with `python -m "
                f"agents.offline.datasets --kind {kind} --scenario {family} --out {root}`"
            )
        check_metadata(ident, path / ident / "data")
        return minari.load_dataset(ident, download=False)


#: The largest metadata.json read (a few kilobytes; a bigger file is not Minari's metadata).
MAX_METADATA_BYTES = 1_000_000
#: The spaces a dataset of this env holds: the observation without history and the action.
OBSERVATION_SHAPE, ACTION_SHAPE = [3], [1]


def _space(meta: dict[str, Any], key: str, shape: list[int], where: str) -> dict[str, Any]:
    try:
        space = json.loads(meta[key]) if isinstance(meta.get(key), str) else meta.get(key)
    except ValueError:
        space = None
    if not isinstance(space, dict) or space.get("type") != "Box" or space.get("shape") != shape:
        got = space.get("shape") if isinstance(space, dict) else space
        raise ValueError(f"{where}: `{key}` must be a Box of shape {shape}, got {got!r}")
    return space


def check_metadata(ident: str, folder: Path) -> dict[str, Any]:
    """``folder/metadata.json`` of dataset ``ident``, checked before Minari reads a byte of it:
    a mapping, a sane episode count whose episode folders are all there, recorded on this env
    (its id and the family's scenario), with its observation and action spaces.

    Raises:
        ValueError: one line naming the file and what is wrong.
    """
    family, _ = parse_dataset_id(ident)
    path = Path(folder) / "metadata.json"
    where = str(path)
    if path.stat().st_size > MAX_METADATA_BYTES:
        raise ValueError(
            f"{where}: larger than {MAX_METADATA_BYTES} bytes: not a dataset's metadata"
        )
    try:
        meta = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as err:
        raise ValueError(f"{where}: not JSON ({type(err).__name__})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{where}: a {type(meta).__name__}, not a mapping of metadata")
    if meta.get("dataset_id") != ident:
        raise ValueError(f"{where}: `dataset_id` is {meta.get('dataset_id')!r}, read as {ident!r}")
    n = meta.get("total_episodes")
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= SEED_BLOCK:
        raise ValueError(
            f"{where}: `total_episodes` must be an integer in 1..{SEED_BLOCK}, got {n!r}"
        )
    try:
        env_spec = json.loads(meta.get("env_spec") or "null")
    except (TypeError, ValueError):
        env_spec = None
    env_id = env_spec.get("id") if isinstance(env_spec, dict) else None
    if env_id != ENV_ID:
        raise ValueError(f"{where}: recorded on {env_id!r}, not {ENV_ID}")
    scenario = (env_spec.get("kwargs") or {}).get("scenario")
    if scenario != family:
        raise ValueError(f"{where}: recorded on scenario {scenario!r}, but the id names {family!r}")
    _space(meta, "observation_space", OBSERVATION_SHAPE, where)
    action = _space(meta, "action_space", ACTION_SHAPE, where)
    if action.get("low") != [-1.0] or action.get("high") != [1.0]:
        raise ValueError(
            f"{where}: `action_space` must be [-1, 1], got {action.get('low')}..{action.get('high')}"
        )
    missing = [i for i in range(n) if not (Path(folder) / str(i)).is_dir()]
    if missing:
        raise ValueError(
            f"{where}: {len(missing)} of {n} episode folders are missing (the first: "
            f"{Path(folder) / str(missing[0])})"
        )
    return meta


# --- collection ------------------------------------------------------------------------------


@dataclass
class EpisodeRecord:
    """One logged episode: the env's observations (n + 1), actions, rewards and its reset."""

    seed: int
    observations: np.ndarray  # (n + 1, obs) float32
    actions: np.ndarray  # (n, 1) float32
    rewards: np.ndarray  # (n,) float64
    terminations: np.ndarray  # (n,) bool
    truncations: np.ndarray  # (n,) bool
    scenario_values: dict[str, Any]


def collect(kind: str, family: str, seeds: Sequence[int], batch: int = 64) -> list[EpisodeRecord]:
    """Run ``kind``'s behaviour policy on ``family``'s train split, one episode per seed.

    The episodes run ``batch`` at a time in one :class:`~alkyl_gym.env.AlkylationVectorEnv`;
    actions are clipped to the action space before the env sees them, so the recorded action
    is the one applied (the env saturates at the same bounds).
    """
    check_family(family)
    out: list[EpisodeRecord] = []
    for lo in range(0, len(seeds), batch):
        chunk = [int(s) for s in seeds[lo : lo + batch]]
        out += _collect_chunk(kind, family, chunk)
    return out


def _collect_chunk(kind: str, family: str, seeds: list[int]) -> list[EpisodeRecord]:
    n = len(seeds)
    env = AlkylationVectorEnv(num_envs=n, scenario=family, split="train")
    policy = behaviour_policy(kind, env, seeds)
    n_steps = env.config.n_steps
    obs, _ = env.reset(seed=seeds)
    values = [dict(ep.values) for ep in env.episodes]  # type: ignore[union-attr]
    observations = np.zeros((n, n_steps + 1, obs.shape[1]), dtype=np.float32)
    observations[:, 0] = obs
    actions = np.zeros((n, n_steps, 1), dtype=np.float32)
    rewards = np.zeros((n, n_steps))
    term = np.zeros((n, n_steps), dtype=bool)
    trunc = np.zeros((n, n_steps), dtype=bool)
    length = np.zeros(n, dtype=int)
    alive = np.ones(n, dtype=bool)
    state: Any = None
    start = np.ones(n, dtype=bool)
    for t in range(n_steps):
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        action = np.clip(np.asarray(action, dtype=np.float32).reshape(n, 1), -1.0, 1.0)
        if not np.all(np.isfinite(action)):
            raise ValueError(f"{kind} policy returned a non-finite action at step {t}")
        obs, reward, te, tr, _ = env.step(action)
        idx = np.nonzero(alive)[0]
        actions[idx, t] = action[idx]
        rewards[idx, t] = reward[idx]
        term[idx, t], trunc[idx, t] = te[idx], tr[idx]
        observations[idx, t + 1] = obs[idx]
        length[idx] += 1
        alive &= ~(te | tr)
        start = np.zeros(n, dtype=bool)
        if not alive.any():
            break
    env.close()
    return [
        EpisodeRecord(
            seeds[i],
            observations[i, : length[i] + 1],
            actions[i, : length[i]],
            rewards[i, : length[i]],
            term[i, : length[i]],
            trunc[i, : length[i]],
            values[i],
        )
        for i in range(n)
    ]


def replay(family: str, actions: np.ndarray, options: dict[str, Any]) -> np.ndarray:
    """The rewards of ``actions`` run through a fresh single env from an episode's recorded
    reset (its ``options["scenario_values"]``)."""
    env = AlkylationEnv(scenario=family, split="train")
    episode = episode_from_values(json.loads(options["scenario_values"]))
    env.reset(options={"episode": episode})
    rewards = []
    for a in np.asarray(actions, dtype=np.float32).reshape(-1, 1):
        _, r, te, tr, _ = env.step(a)
        rewards.append(r)
        if te or tr:
            break
    return np.asarray(rewards, dtype=np.float64)


# --- reference scores ------------------------------------------------------------------------


def reference_returns(family: str, episodes: int = REFERENCE_EPISODES) -> dict[str, float]:
    """Mean undiscounted return of ``random`` and ``nmpc`` on ``family``'s reference seeds."""
    seeds = episode_seeds("train", episodes, start=REFERENCE_SEED_START)
    out = {}
    for kind, key in (("random", "random"), ("expert", "nmpc")):
        recs = collect(kind, family, seeds)
        out[key] = float(np.mean([r.rewards.sum() for r in recs]))
    return out


def read_references() -> dict[str, dict[str, float]]:
    if not REFERENCES_FILE.is_file():
        return {}
    return dict(json.loads(REFERENCES_FILE.read_text()).get("families", {}))


def write_references(families: Sequence[str], episodes: int = REFERENCE_EPISODES) -> None:
    """Measure and store the reference returns of ``families`` (kept for the others)."""
    table = read_references()
    for fam in families:
        t0 = time.perf_counter()
        table[fam] = reference_returns(fam, episodes)
        print(f"references {fam}: {table[fam]} ({time.perf_counter() - t0:.0f} s)")
    REFERENCES_FILE.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "what": "mean undiscounted return (sum of rewards) over train-split seeds "
        f"{REFERENCE_SEED_START}..{REFERENCE_SEED_START + episodes - 1} of each family: "
        "random (uniform coolant) and nmpc (the non-privileged NMPC); Minari's "
        "ref_min_score and ref_max_score",
        "env_id": ENV_ID,
        "command": "python -m agents.datasets --references",
        "families": {k: table[k] for k in sorted(table)},
    }
    REFERENCES_FILE.write_text(json.dumps(doc, indent=1) + "\n")


# --- writing ---------------------------------------------------------------------------------


def dataset_seeds(kind: str, episodes: int, seed_start: int | None = None) -> list[int]:
    """The train-split seeds of a ``kind`` dataset of ``episodes`` episodes from the
    ``seed_start``-th seed on (default: the kind's block's start); a ValueError if they would
    leave the kind's block of the seed plan (``dataset.<kind>``: never training or validation)."""
    block = seed_block(f"dataset.{kind}")
    start = block.start if seed_start is None else seed_start
    if isinstance(start, bool) or not isinstance(start, int):
        raise ValueError(f"`seed_start` must be an integer, got {seed_start!r}")
    if episodes > block.size or not block.start <= start <= block.start + block.size - episodes:
        raise ValueError(
            f"{kind} datasets draw the seed plan's dataset.{kind} block, seeds "
            f"{block.start}..{block.start + block.size - 1} ({block.size:,} episodes at most): "
            f"`--seed-start {start}` with `--episodes {episodes}` asks for "
            f"{start}..{start + episodes - 1}"
        )
    return block.take(episodes, offset=start - block.start)


def build(
    kind: str,
    family: str,
    episodes: int,
    root: str | Path = DEFAULT_ROOT,
    seed_start: int | None = None,
    overwrite: bool = False,
) -> Path:
    """Collect ``episodes`` of ``kind`` on ``family`` and write them as a Minari dataset.

    Args:
        kind: One of :data:`KINDS`.
        family: A scenario family (its train split).
        episodes: Episodes to log (one per seed).
        root: The datasets folder (Minari's ``MINARI_DATASETS_PATH``).
        seed_start: The first seed's index in the train split (default: the kind's block).
        overwrite: Replace an existing dataset of the same id.

    Returns:
        The dataset's folder.

    Raises:
        ValueError: a bad argument, an existing dataset without ``overwrite``, or a family
            without reference scores (run ``--references``).
    """
    minari = _minari()
    ident = dataset_id(family, kind)
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"`episodes` must be a positive integer, got {episodes!r}")
    seeds = dataset_seeds(kind, episodes, seed_start)
    refs = read_references().get(family)
    if refs is None:
        raise ValueError(
            f"no reference scores for {family!r} in {REFERENCES_FILE}; measure them with "
            f"`python -m agents.datasets --references --scenario {family}`"
        )
    target = check_target(root, ident, overwrite)
    t0 = time.perf_counter()
    records = collect(kind, family, seeds)
    wall = time.perf_counter() - t0
    buffers = _buffers(records)
    env = AlkylationEnv(scenario=family, split="train")
    spec = _env_spec(family)
    # Minari writes into a hidden staging folder beside the datasets (Minari lists no hidden
    # folder); the dataset is moved into place only once it is whole, so an interrupt leaves
    # no half-written dataset and an old one is replaced only by a complete new one
    staging = Path(root).resolve() / f".staging-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)  # a killed build's of the same process id
    try:
        with minari_root(staging):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # the missing author_email
                minari.create_dataset_from_buffers(
                    ident,
                    buffers,
                    env=spec,
                    eval_env=spec,
                    algorithm_name=ALGORITHMS[kind],
                    author="alkyl_gym",
                    code_permalink="agents/offline/datasets.py",
                    observation_space=env.observation_space,
                    action_space=env.action_space,
                    ref_min_score=refs["random"],
                    ref_max_score=refs["nmpc"],
                    description=_description(kind, family, seeds, wall),
                    data_format="arrow",
                )
        move_into_place(staging, ident, target, overwrite)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target


def _buffers(records: list[Any]) -> list[Any]:
    """Minari's episode buffers of the collected episodes (each with its seed and the
    scenario's drawn values)."""
    from minari.data_collector.episode_buffer import EpisodeBuffer

    return [
        EpisodeBuffer(
            id=i,
            seed=r.seed,
            options={"scenario_values": json.dumps(r.scenario_values)},
            observations=r.observations,
            actions=r.actions,
            rewards=list(r.rewards),
            terminations=list(r.terminations),
            truncations=list(r.truncations),
        )
        for i, r in enumerate(records)
    ]


def _env_spec(family: str) -> Any:
    """The registered env's spec with the family's train split as its arguments."""
    import dataclasses

    import gymnasium as gym

    return dataclasses.replace(gym.spec(ENV_ID), kwargs={"scenario": family, "split": "train"})


def _description(kind: str, family: str, seeds: Sequence[int], wall: float) -> str:
    return (
        f"{ENV_ID}, scenario family {family!r}, train split, seeds {seeds[0]}..{seeds[-1]}: "
        f"{kind} ({ALGORITHMS[kind]}); collected in {wall:.1f} s. Each episode's reset is its "
        "seed and options['scenario_values'] (the drawn scenario, JSON: "
        "alkyl_gym.scenarios.episode_from_values). Built by python -m agents.datasets."
    )


def folder_size(path: Path) -> int:
    return sum(f.stat().st_size for f in Path(path).rglob("*") if f.is_file())
