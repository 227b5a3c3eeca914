"""The cache of the expensive leaderboard rows: per-episode results stored as data.

Some rows of the leaderboard cost seconds per episode rather than milliseconds per batch: the
clairvoyant bound (:mod:`baselines.bound`, an NLP per episode) and the NMPC rows. They are
computed once, on a fixed subset of each family's test seeds (:func:`cache_seeds`, the first
:data:`CACHE_EPISODES` of the leaderboard's own seeds, so that every other row pairs with them
episode by episode), and stored as data with their provenance.

A result is keyed by ``(row name, settings hash, scenario hash, seed, env version)``: change
the settings, the scenario's spec or the env's version and the old entries no longer match
(they are recomputed, never silently reused). Lookup goes to the data shipped with the
package (:data:`SHIPPED_DIR`, ``baselines/data/<name>_<family>.json``) and then to the user
cache (:func:`user_dir`, for scenario files the package has not seen); what is missing is
computed with a progress bar and written to the user cache, one chunk at a time (an
interrupted run keeps what it finished).

A cached row is a :class:`CachedRow`: a name, its settings (hashed) and ``compute(scenario,
seed) -> dict`` for one episode, whose result holds ``"isec"`` (the episode's ISEC as the
leaderboard scores it) and ``"coolant"``, the episode's n_steps coolant requests [K]: the
leaderboard plays them back through the same rollout as every policy (:class:`Playback`) to get
every metric. For a closed-loop policy (the NMPC) that is the ``coolant_requested`` trace of its
own run: the env is deterministic given the seed, so the playback reproduces the run exactly.
Which rows are cached, and the command that builds them, are in :mod:`baselines.cached_rows`.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from alkyl_gym import ENV_ID  # the env version the results were computed on: part of every key
from alkyl_gym.backends import Backend
from alkyl_gym.provenance import git_commit, versions
from alkyl_gym.scenarios import Scenario

#: Test seeds per family in the cache: the first ``CACHE_EPISODES`` of the leaderboard's seeds,
#: the seeds on which every cached row (the bound, the three NMPC rows) pairs with the agents.
#: 100 gives each family's regret and normalised score an interval of a few percent of the
#: observer-PI's headroom and the RL-vs-NMPC ratios an interval of a few percent; building all
#: four rows costs about 2 h of one core per 100 seeds of every family (BENCHMARKS.md).
CACHE_EPISODES = 100
#: The data shipped with the package.
SHIPPED_DIR = Path(__file__).with_name("data")
FORMAT = 1
#: Episodes per job when a backend computes them (a bound episode takes 3–8 s).
DEFAULT_CHUNK = 2


def env_version() -> str:
    return ENV_ID.rsplit("-", 1)[-1]


def user_dir() -> Path:
    """Where results for scenarios the package has not seen go: ``$ALKYL_GYM_CACHE`` or
    ``~/.cache/alkyl_gym/cached_rows``."""
    root = os.environ.get("ALKYL_GYM_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "alkyl_gym" / "cached_rows"


def cache_seeds(n: int | None = None) -> list[int]:
    """The seeds of the cache: the first ``n`` test seeds (the leaderboard's first ``n``), by
    default :data:`CACHE_EPISODES`."""
    from alkyl_gym.scenarios import episode_seeds

    return episode_seeds("test", CACHE_EPISODES if n is None else n)


def settings_hash(settings: Mapping[str, Any]) -> str:
    blob = json.dumps(dict(settings), sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


@dataclass(frozen=True)
class CachedRow:
    """An expensive leaderboard row: ``compute(scenario, seed)`` for one test episode.

    Attributes:
        name: the row's name on the leaderboard (``"clairvoyant"``, ``"nmpc"``).
        settings: everything that changes the result (hashed into the key).
        compute: the result of one episode of a scenario's test split, a JSON-able dict with
            at least ``"isec"``; a module-level function or a ``functools.partial`` of one, so
            that the row pickles to a pool's or Ray's worker.
        privileged: knows what a controller cannot (the bound: the whole episode in advance).
        description: one line for the leaderboard's table of controllers.
        failures: exceptions of ``compute`` that are recorded as ``{"failed": reason}`` (and
            reported) rather than raised: an episode the method cannot solve.
        rebuild: a module-level function that builds this row from the code where it runs:
            a worker (another process, another Ray node) rebuilds it and refuses to compute
            if the settings hash otherwise, so that a node with other code cannot file results
            under this row's key.
    """

    name: str
    settings: Mapping[str, Any]
    compute: Callable[[Scenario, int], dict[str, Any]] = field(compare=False, repr=False)
    privileged: bool = False
    description: str = ""
    failures: tuple[type[Exception], ...] = ()
    rebuild: Callable[[], CachedRow] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            raise ValueError(f"`name` must be a non-empty string without '/', got {self.name!r}")

    @property
    def sha256(self) -> str:
        return settings_hash(self.settings)


def entry_key(row: CachedRow, scenario_sha: str, seed: int) -> str:
    """The key of one result: ``name/settings hash/scenario hash/seed/env version``."""
    return f"{row.name}/{row.sha256}/{scenario_sha}/{int(seed)}/{env_version()}"


def scenario_identity(scenario: str | Path | Scenario) -> tuple[str, str]:
    """``(label, sha)`` of a scenario's test split (a family, a path, or a scenario read
    already): the family name (or the scenario's ``name``, sanitised, with the hash) and the
    leaderboard's hash of its spec."""
    from alkyl_gym.leaderboard import SPLIT, scenario_name, scenario_record
    from alkyl_gym.scenarios import SCENARIO_FAMILIES, resolve_scenario

    if isinstance(scenario, str) and scenario in SCENARIO_FAMILIES:
        return scenario, scenario_record(scenario)["sha256"]
    sc = resolve_scenario(scenario, SPLIT)
    sha = scenario_record(sc)["sha256"]
    return f"{scenario_name(sc.name)}-{sha[:8]}", sha


def _file(root: Path, row: CachedRow, label: str) -> Path:
    return root / f"{row.name}_{label}.json"


def _read(path: Path) -> dict[str, Any]:
    if not path.exists():
        return {}
    try:
        with path.open() as f:
            doc = json.load(f)
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"cache {path} is not readable JSON: {err}") from None
    if doc.get("format") != FORMAT or not isinstance(doc.get("entries"), dict):
        raise ValueError(f"cache {path}: unknown format {doc.get('format')!r}")
    return dict(doc["entries"])


def _write(path: Path, row: CachedRow, label: str, entries: Mapping[str, Any]) -> None:
    """Write atomically (a temporary file, then ``os.replace``), with the provenance."""
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "format": FORMAT,
        "row": row.name,
        "description": row.description,
        "privileged": row.privileged,
        "settings": dict(row.settings),
        "settings_sha256": row.sha256,
        "scenario": label,
        "env_version": env_version(),
        "provenance": {
            "written_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "git_commit": git_commit(),
            "versions": versions(),
            "command": "python -m baselines.cached_rows",
        },
        "entries": dict(sorted(entries.items())),
    }
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(doc, f, indent=None, separators=(",", ":"), allow_nan=False)
            f.write("\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def lookup(
    row: CachedRow,
    scenario: str | Path | Scenario,
    seeds: Sequence[int] | None = None,
    *,
    compute_missing: bool = True,
    write_to: Path | None = None,
    progress: bool = True,
    backend: Backend | None = None,
    chunk: int = DEFAULT_CHUNK,
    retry_failed: bool = False,
) -> dict[int, dict[str, Any]]:
    """The results of ``row`` on ``seeds`` (default :func:`cache_seeds`) of ``scenario``'s test
    split: from the shipped data, the user cache, or computed now (and written to ``write_to``,
    by default the user cache). A seed whose episode the env cannot start maps to
    ``{"skipped": reason}``.

    The missing episodes are computed in this process, or with a ``backend``
    (:mod:`alkyl_gym.backends`: a process pool, Ray) as one job per ``chunk`` of seeds, each
    chunk written to the cache as it finishes. The results do not depend on the backend. With
    ``retry_failed``, entries recorded as failed are computed again (after a fix of the method
    that leaves its solved results as they were, so that its key stays).

    Raises:
        KeyError: with ``compute_missing=False``, the seeds that are not cached.
    """
    from alkyl_gym.leaderboard import SPLIT
    from alkyl_gym.scenarios import SCENARIO_FAMILIES, resolve_scenario

    seeds = cache_seeds() if seeds is None else [int(s) for s in seeds]
    if not (isinstance(scenario, str) and scenario in SCENARIO_FAMILIES):
        scenario = resolve_scenario(scenario, SPLIT)  # a file is read once, here
    label, sha = scenario_identity(scenario)
    keys = {s: entry_key(row, sha, s) for s in seeds}
    target = _file(write_to or user_dir(), row, label)
    found = cached(row, scenario, seeds, also=target.parent)
    missing = [s for s in seeds if s not in found or (retry_failed and "failed" in found[s])]
    if missing and not compute_missing:
        raise KeyError(
            f"{row.name} on {label}: seeds {missing} are not cached (settings {row.sha256}, "
            f"scenario {sha}, env {env_version()})"
        )
    if missing:
        sc = resolve_scenario(scenario, SPLIT)
        entries = _read(target)
        for s, res in _compute(row, label, sc, missing, backend, chunk, progress):
            found[s] = entries[keys[s]] = res
            _write(target, row, label, entries)  # an interrupted run keeps what it finished
    return {s: found[s] for s in seeds}


def cached(
    row: CachedRow, scenario: str | Path | Scenario, seeds: Sequence[int], also: Path | None = None
) -> dict[int, dict[str, Any]]:
    """The entries of ``seeds`` that the shipped data, the user cache (or ``also``) hold for
    ``row`` on ``scenario``, without computing any: ``{seed: entry}``, in ``seeds``' order."""
    label, sha = scenario_identity(scenario)
    keys = {int(s): entry_key(row, sha, int(s)) for s in seeds}
    found: dict[int, dict[str, Any]] = {}
    for root in (SHIPPED_DIR, user_dir(), *([also] if also else [])):
        entries = _read(_file(root, row, label))
        for s, k in keys.items():
            if s not in found and k in entries:
                found[s] = entries[k]
    return {s: found[s] for s in keys if s in found}


def _episode(row: CachedRow, label: str, scenario: Scenario, seed: int) -> dict[str, Any]:
    """One episode's entry: ``row``'s result (checked), or why it has none, and its wall time."""
    from alkyl_gym.physics.model import SteadyStateError

    t0 = time.perf_counter()
    try:
        res = dict(row.compute(scenario, seed))
    except SteadyStateError as err:
        res = {"skipped": str(err)}
    except row.failures as err:
        res = {"failed": f"{type(err).__name__}: {err}"}
    else:
        isec = res.get("isec")
        if not isinstance(isec, (int, float)) or not math.isfinite(isec):
            raise ValueError(f"{row.name} on {label}, seed {seed}: no finite 'isec' in {res}")
    res["wall_s"] = round(time.perf_counter() - t0, 3)
    return res


def compute_chunk(
    row: CachedRow, label: str, scenario: Scenario, seeds: Sequence[int]
) -> list[tuple[int, dict[str, Any]]]:
    """A backend's job: the entries of ``seeds``, after checking that this process's code
    builds the same row (:attr:`CachedRow.rebuild`)."""
    if row.rebuild is not None and (here := row.rebuild()).sha256 != row.sha256:
        raise RuntimeError(
            f"{row.name}: this worker's code builds settings {here.sha256}, the driver's "
            f"{row.sha256}: the same code must be installed on every node"
        )
    return [(int(s), _episode(row, label, scenario, int(s))) for s in seeds]


def _compute(
    row: CachedRow,
    label: str,
    scenario: Scenario,
    seeds: Sequence[int],
    backend: Backend | None,
    chunk: int,
    progress: bool,
) -> Iterator[tuple[int, dict[str, Any]]]:
    """``(seed, entry)`` for ``seeds``, as they are computed (here, or as chunks on ``backend``)."""
    from tqdm.auto import tqdm

    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ValueError(f"`chunk` must be a positive integer, got {chunk!r}")
    bar = tqdm(total=len(seeds), desc=f"{row.name} {label}", unit="episode", disable=not progress)
    try:
        if backend is None:
            for s in seeds:
                res = _episode(row, label, scenario, s)
                bar.update()
                yield s, res
            return
        jobs = [
            (row, label, scenario, list(seeds[i : i + chunk])) for i in range(0, len(seeds), chunk)
        ]
        for _, done in backend.imap_unordered(compute_chunk, jobs):
            bar.update(len(done))
            yield from done
    finally:
        bar.close()


def isec_by_seed(results: Mapping[int, Mapping[str, Any]]) -> dict[int, float]:
    """The seeds with a result (the skipped and the failed ones left out) and their ISEC."""
    return {s: float(r["isec"]) for s, r in results.items() if not unsolved(r)}


def unsolved(result: Mapping[str, Any]) -> str | None:
    """Why an entry has no result (the env cannot start it, or the method failed), else None."""
    why = result.get("skipped", result.get("failed"))
    return None if why is None else str(why)
