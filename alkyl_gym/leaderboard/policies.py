"""The leaderboard's policies: a registry of entry strings, as Gymnasium's registry holds envs.

The library names no policy package. An application registers its policies, each with an
``entry_point`` ``"module:attr"`` resolved only when the policy is built (in the worker that
runs it), either directly with :func:`register_policy` or through *providers*: entry strings of
callables that register policies when called (:func:`use_providers`)::

    register_policy("observer_pi", "baselines.registry:make_policy", kwargs={"name": "observer_pi"})
    use_providers(["baselines.registry:register_all", "agents:register_shipped"])

Three kinds of entry:

- ``"baseline"``: ``entry_point(env=env, **kwargs)`` builds the policy for the job's env.
- ``"agent"``: ``entry_point(Path(path), **kwargs)`` loads a saved model;
  :func:`register_agent_loader` names the loader used for a model path given on the command
  line (with ``trust=True`` in ``kwargs`` when the user allowed pickled files: ``--trust``).
- ``"cached"``: a cached row, per-episode results computed once (the clairvoyant bound, the NMPC):
  ``entry_point(name, scenario, seeds)`` returns its :class:`CachedEpisodes`, which the
  runner plays back through the same rollout as every policy.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from alkyl_gym.util import close_match

#: The ratio base: the controller every ratio (and the normalised score's 0) is taken against,
#: the paper's observer-PI, tuned at dt = 10 s.
RATIO_BASE = "observer_pi"
#: The paper's controller with the paper's own tuning.
PAPER = "observer_pi_paper"
#: The clairvoyant bound (baselines/bound/): every row's regret is its ISEC above it, paired
#: per episode on the bound's cached seed subset (baselines/cache.py).
BOUND = "clairvoyant"
#: The non-learning rival the agents meet head to head, on the rival's seeds: the NMPC with
#: its setting tuned on each family's train split.
RIVAL = "nmpc@family"
#: The shipped agent trained to beat the rival (agents/README.md, "The challenger"): the
#: leaderboard pairs it with the rival on every family, whether or not it is the best agent.
CHALLENGER = "challenger"
KINDS = ("baseline", "agent", "cached")


@dataclass(frozen=True)
class PolicySpec:
    """How a worker process builds a policy: its entry point and what to call it with.

    Attributes:
        name: the row's name.
        kind: ``"baseline"``, ``"agent"`` or ``"cached"`` (a cached row).
        path: an agent's model file or run folder.
        entry_point: ``"module:attr"`` (see the module docstring); ``None``: the entry
            registered under ``name`` in this process.
        kwargs: a baseline's keyword arguments to its entry point.
        privileged: reads what a controller cannot (the true state); the built policy's
            ``uses_info`` decides the row's mark.
        expensive: too slow for a default run (seconds per episode): scored only when named,
            or from a cached row of the same name.
        description: one line for humans.
    """

    name: str
    kind: str
    path: str | None = None
    entry_point: str | None = None
    kwargs: Mapping[str, Any] = field(default_factory=dict, hash=False)
    privileged: bool = False
    expensive: bool = False
    description: str = ""


@dataclass(frozen=True)
class CachedEpisodes:
    """A cached row's episodes on the seeds it covers, as a cached row's entry returns them.

    Attributes:
        settings: everything that changes the result (shown in the table of controllers).
        settings_sha256: their hash.
        privileged: knows what a controller cannot.
        coolant: ``{seed: the episode's coolant requests [K]}`` of the solved episodes.
        isec: ``{seed: the episode's ISEC}`` (the float64 replay), the same seeds.
        unsolved: ``{seed: why}`` of the covered seeds without a result.
        uncached: the covered seeds the shipped cache does not hold yet (not computed by a
            leaderboard run: the cache is built by its own command).
    """

    settings: Mapping[str, Any]
    settings_sha256: str
    privileged: bool
    coolant: Mapping[int, np.ndarray]
    isec: Mapping[int, float]
    unsolved: Mapping[int, str] = field(default_factory=dict)
    uncached: Sequence[int] = ()


_POLICIES: dict[str, PolicySpec] = {}
_CACHED: dict[str, PolicySpec] = {}
_AGENT_LOADER: list[str] = []  # at most one entry string
_PROVIDED: set[str] = set()


def load_entry(entry_point: str) -> Any:
    """The object an entry string ``"package.module:attr"`` names (imported now).

    Raises:
        ValueError: a string without exactly one ``:``.
        ImportError: the module does not import; AttributeError: it has no ``attr``.
    """
    module, sep, attr = str(entry_point).partition(":")
    if not sep or not module or not attr or ":" in attr:
        raise ValueError(f"an entry point must be 'module:attr', got {entry_point!r}")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def register_policy(
    name: str,
    entry_point: str,
    *,
    kind: str = "baseline",
    path: str | Path | None = None,
    kwargs: Mapping[str, Any] | None = None,
    privileged: bool = False,
    expensive: bool = False,
    description: str = "",
) -> PolicySpec:
    """Register a policy under ``name`` (replacing an entry of the same name and kind).

    Raises:
        ValueError: an empty name, an unknown kind, an entry point that is not
            ``"module:attr"``, an agent without a path.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"`name` must be a non-empty string, got {name!r}")
    if kind not in KINDS:
        raise ValueError(f"`kind` must be one of {', '.join(KINDS)}, got {kind!r}")
    if not isinstance(entry_point, str) or entry_point.count(":") != 1:
        raise ValueError(f"`entry_point` must be 'module:attr', got {entry_point!r}")
    if kind == "agent" and path is None:
        raise ValueError(f"agent {name!r} needs the `path` of its model or run folder")
    spec = PolicySpec(
        name, kind, None if path is None else str(path), entry_point, dict(kwargs or {}),
        bool(privileged), bool(expensive), description,
    )  # fmt: skip
    (_CACHED if kind == "cached" else _POLICIES)[name] = spec
    return spec


def register_agent_loader(entry_point: str) -> None:
    """Name the loader (``entry_point(Path) -> policy``) of a model path given by the user."""
    if not isinstance(entry_point, str) or entry_point.count(":") != 1:
        raise ValueError(f"`entry_point` must be 'module:attr', got {entry_point!r}")
    _AGENT_LOADER[:] = [entry_point]


def use_providers(providers: Iterable[str]) -> None:
    """Call each provider (an entry string of a callable that registers policies) once."""
    for entry in providers:
        if entry in _PROVIDED:
            continue
        load_entry(entry)()
        _PROVIDED.add(entry)


def clear_registry() -> None:
    """Forget every registered policy, cached row, loader and provider (for tests)."""
    _POLICIES.clear()
    _CACHED.clear()
    _AGENT_LOADER.clear()
    _PROVIDED.clear()


def _cheap_baselines() -> list[str]:
    """The baselines of a default run: all but those registered as expensive."""
    return [n for n, s in _POLICIES.items() if s.kind == "baseline" and not s.expensive]


def known_policies() -> dict[str, PolicySpec]:
    """Every policy the leaderboard knows by name: the registered baselines and agents, then
    the cached rows (the clairvoyant bound); an expensive baseline (NMPC) that has a cached
    row of its name is scored from it."""
    known = dict(_POLICIES)
    cheap = set(_cheap_baselines())
    for name, spec in _CACHED.items():
        have = known.get(name)
        if have is None or (have.kind == "baseline" and name not in cheap):
            known[name] = spec
    return known


def _registered(spec: PolicySpec) -> PolicySpec:
    """``spec`` with its entry point: its own, or the one registered under its name."""
    if spec.entry_point is not None:
        return spec
    table = _CACHED if spec.kind == "cached" else _POLICIES
    found = table.get(spec.name)
    if found is None or found.entry_point is None:
        raise ValueError(
            f"policy {spec.name!r} ({spec.kind}) has no entry point and none is registered under "
            "its name in this process (register it, or use the application's providers)"
        )
    return PolicySpec(
        spec.name, spec.kind, spec.path or found.path, found.entry_point, found.kwargs,
        found.privileged, found.expensive, found.description,
    )  # fmt: skip


def load_agent(spec: PolicySpec) -> Any:
    """The saved model of an agent spec, loaded by its entry point."""
    entry = spec.entry_point
    if entry is None:
        found = _POLICIES.get(spec.name)
        entry = found.entry_point if found is not None and found.kind == "agent" else None
    if entry is None and _AGENT_LOADER:
        entry = _AGENT_LOADER[0]
    if entry is None:
        raise ValueError(
            f"policy {spec.name!r}: no agent loader is registered (register_agent_loader)"
        )
    return load_entry(entry)(Path(str(spec.path)), **dict(spec.kwargs))


def _check_agent(spec: PolicySpec) -> None:
    """Load an agent once up front, so a corrupt file fails before an hour of rollouts."""
    try:
        load_agent(spec)
    except FileNotFoundError as err:
        raise FileNotFoundError(f"policy {spec.name!r}: no model at {spec.path}: {err}") from None
    except Exception as err:
        raise ValueError(
            f"policy {spec.name!r}: cannot load the model at {spec.path}: {err}"
        ) from None


def _agent_label(path: Path) -> str:
    """A run's name from its folder or model file: ``runs/sac_load_s0/best/model.zip`` is
    ``sac_load_s0_best``; any other file is its own stem (``downloads/x.zip`` is ``x``, not
    ``downloads``)."""
    folder = path.resolve()
    if folder.is_file():
        if folder.stem != "model":
            return folder.stem
        folder = folder.parent
    if folder.name == "best":
        return f"{folder.parent.name}_best"
    return folder.name


def resolve_policies(names: Sequence[str] | None = None, trust: bool = False) -> list[PolicySpec]:
    """The policies ``names`` refer to (all known ones for ``None``), the ratio base first.

    A name is a registered policy (:func:`known_policies`) or a path to a saved model or run
    folder (loaded by the registered agent loader; ``trust``: passed to it as ``trust=True``,
    allowing pickled model files, which run any code they hold). The ratio base
    :data:`RATIO_BASE` is always
    included, since every ratio needs it, and the bound :data:`BOUND`, which every regret
    needs. Agents are loaded once here to check them.

    Raises:
        ValueError: an unknown name (listing the known ones) or a model that does not load.
        FileNotFoundError: a path that does not exist.
    """
    known = known_policies()
    if names is None:
        # expensive baselines (NMPC: seconds per episode) are scored only when named
        cheap = set(_cheap_baselines())
        names = [n for n, s in known.items() if s.kind != "baseline" or n in cheap]
    specs: list[PolicySpec] = []
    for name in names:
        if name in known:
            spec = known[name]
        elif Path(name).is_file() and Path(name).suffix != ".zip":
            raise ValueError(
                f"policy {name!r} is a file but not a saved model: give a run folder or its "
                "model.zip (or a name: see --help)"
            )
        elif Path(name).exists():
            loader = _AGENT_LOADER[0] if _AGENT_LOADER else None
            kwargs = {"trust": True} if trust else {}
            spec = PolicySpec(_agent_label(Path(name)), "agent", str(name), loader, kwargs)
        elif os.sep in name or name.endswith((".zip", ".pt", ".pkl")):
            raise FileNotFoundError(f"no model file or run folder at {name!r}")
        else:
            close = close_match(name, known)
            hint = f"did you mean {close!r}? " if close else ""
            raise ValueError(
                f"unknown policy {name!r}; {hint}known: {', '.join(known) or '(none)'} "
                "(or a path to a saved model or run folder)"
            )
        if spec.name in {s.name for s in specs}:
            continue
        specs.append(spec)
    if RATIO_BASE in known and RATIO_BASE not in {s.name for s in specs}:
        specs.insert(0, known[RATIO_BASE])
    if BOUND in known and BOUND not in {s.name for s in specs}:
        specs.append(known[BOUND])  # every regret needs it
    specs.sort(key=lambda s: s.name != RATIO_BASE)
    for spec in specs:
        if spec.kind == "agent":
            _check_agent(spec)
    return specs


def make_policy(spec: PolicySpec, env: Any) -> Any:
    """Build the policy of ``spec`` for ``env`` (a baseline reads the env's config and nominal
    plant; an agent is loaded from its path)."""
    if spec.kind == "agent":
        return load_agent(spec)
    if spec.kind != "baseline":
        raise ValueError(f"policy {spec.name!r} is a {spec.kind}: it is not built but replayed")
    spec = _registered(spec)
    return load_entry(str(spec.entry_point))(env=env, **spec.kwargs)


def cached_episodes(spec: PolicySpec, scenario: str, seeds: Sequence[int]) -> CachedEpisodes:
    """The episodes of cached row ``spec`` on the ``seeds`` of ``scenario`` that it covers."""
    spec = _registered(spec)
    return load_entry(str(spec.entry_point))(spec.name, scenario, list(seeds))
