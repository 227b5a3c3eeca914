"""The leaderboard's policies: a registry of entry strings, as Gymnasium's registry holds envs.

The library names no policy package. An application registers its policies, each with an
``entry_point`` ``"module:attr"`` resolved only when the policy is built (in the worker that
runs it), either directly with :func:`register_policy` or through *providers*: entry strings of
callables that register policies when called (:func:`use_providers`), each with the role it
plays (:data:`ROLES`: the ratio base, the bound, the rival, ...)::

    register_policy("pi", "control.registry:make_policy", kwargs={"name": "pi"}, role="ratio_base")
    use_providers(["baselines.registry:register_all", "agents:register_shipped"])

Three kinds of entry:

- ``"baseline"``: ``entry_point(env=env, **kwargs)`` builds the policy for the job's env.
- ``"agent"``: ``entry_point(Path(path), **kwargs)`` loads a saved model;
  :func:`register_agent_loader` names the loader used for a model path given on the command
  line (with ``trust=True`` in ``kwargs`` when the user allowed pickled files: ``--trust``).
- ``"cached"``: a cached row, per-episode results computed once (a bound, an optimiser):
  ``entry_point(name, scenario, seeds, progress=bool)`` returns its :class:`CachedEpisodes`, which the
  runner plays back through the same rollout as every policy.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from alkyl_gym.util import close_match

if TYPE_CHECKING:
    from alkyl_gym.scenarios import Scenario

#: The roles a policy can play in a leaderboard, each given by the application when it
#: registers the policy (:func:`register_policy`'s ``role``), never by a name the library knows:
#:
#: - ``ratio_base``: every ratio (and the normalised score's 0) is taken against it;
#: - ``paper``: the ratio base with the paper's own tuning (a second ratio column);
#: - ``bound``: every regret (and the normalised score's 1) is taken against it, paired per
#:   episode on its own seeds;
#: - ``rival``: the non-learning controller the agents meet head to head on its seeds;
#: - ``contender``: an agent named in advance to meet the rival on every family, whether or
#:   not it is the best agent.
#:
#: A policy given as a path (a user's model) never plays a role: only registration gives one.
ROLES = ("ratio_base", "paper", "bound", "rival", "contender")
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
        role: the part it plays in the leaderboard (:data:`ROLES`), given at registration;
            ``None`` for every other policy and for any model given as a path.
        same_on_files: the policy this one equals on a scenario read from a file (a setting
            tuned per built-in family falls back there to the base's): its row is reused,
            labelled so, when that policy runs too.
    """

    name: str
    kind: str
    path: str | None = None
    entry_point: str | None = None
    kwargs: Mapping[str, Any] = field(default_factory=dict, hash=False)
    privileged: bool = False
    expensive: bool = False
    description: str = ""
    role: str | None = None
    same_on_files: str | None = None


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
        ms_per_step: the controller's compute per control interval when its episodes were
            computed [ms] (median), NaN where the cache records none.
    """

    settings: Mapping[str, Any]
    settings_sha256: str
    privileged: bool
    coolant: Mapping[int, np.ndarray]
    isec: Mapping[int, float]
    unsolved: Mapping[int, str] = field(default_factory=dict)
    uncached: Sequence[int] = ()
    ms_per_step: float = float("nan")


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
    role: str | None = None,
    same_on_files: str | None = None,
) -> PolicySpec:
    """Register a policy under ``name`` (replacing an entry of the same name and kind).

    ``role`` (one of :data:`ROLES`) is the part the policy plays in every leaderboard: the
    ratio base, the bound, the rival, ... (the last registration of a role holds it).
    ``same_on_files``: the policy this one equals on a scenario file (:class:`PolicySpec`).

    Raises:
        ValueError: a name that is empty or not a plain label (:data:`NAME_CHARS`), an
            unknown kind or role, an entry point that is not ``"module:attr"``, an agent
            without a path, a name registered already as another kind (an agent named like
            a baseline; a baseline and its cached row may share a name).
    """
    if not isinstance(name, str) or not name or policy_label(name) != name:
        raise ValueError(
            f"`name` must be a non-empty label of {NAME_CHARS} (at most {MAX_NAME} "
            f"characters), got {name!r}"
        )
    if kind not in KINDS:
        raise ValueError(f"`kind` must be one of {', '.join(KINDS)}, got {kind!r}")
    alike = next(
        (n for n in (*_POLICIES, *_CACHED) if n != name and folded(n) == folded(name)), None
    )
    if alike is not None:
        raise ValueError(
            f"policy {name!r} differs from the registered {alike!r} only in case or punctuation: "
            "pick a name that reads differently"
        )
    if role is not None and role not in ROLES:
        raise ValueError(f"`role` must be one of {', '.join(ROLES)} or None, got {role!r}")
    have = _POLICIES.get(name)
    shared = kind == "cached" and have is not None and have.kind == "baseline"
    if (have is not None and have.kind != kind and not shared) or (
        kind == "agent" and name in _CACHED
    ):
        other = have.kind if have is not None and have.kind != kind else "cached"
        raise ValueError(f"policy {name!r} is registered already as a {other}: pick another name")
    if not isinstance(entry_point, str) or entry_point.count(":") != 1:
        raise ValueError(f"`entry_point` must be 'module:attr', got {entry_point!r}")
    if kind == "agent" and path is None:
        raise ValueError(f"agent {name!r} needs the `path` of its model or run folder")
    spec = PolicySpec(
        name,
        kind,
        None if path is None else str(path),
        entry_point,
        dict(kwargs or {}),
        bool(privileged),
        bool(expensive),
        description,
        role,
        same_on_files,
    )
    (_CACHED if kind == "cached" else _POLICIES)[name] = spec
    if role is not None:
        # a role has one holder: an earlier one loses it
        for table in (_POLICIES, _CACHED):
            for other, held in list(table.items()):
                if held.role == role and other != name:
                    table[other] = dataclasses.replace(held, role=None)
    return spec


#: The characters of a policy's name (a row label in every table): no separator of the
#: markdown or CSV tables, no control or bidirectional character, no space.
NAME_CHARS = "letters, digits and _ . - @ +"
MAX_NAME = 64
_NOT_NAME = re.compile(r"[^A-Za-z0-9_.@+-]+")


def folded(name: str) -> str:
    """``name`` as a reader tells names apart: lower case, letters and digits only
    (``Gain_PI``, ``gain-pi`` and ``gain_pi`` are one name to a reader)."""
    return re.sub(r"[^a-z0-9]", "", str(name).lower())


def policy_label(name: str) -> str:
    """``name`` as a row label: runs of other characters than :data:`NAME_CHARS` become one
    ``_``, the ends are stripped of ``_ . -``, at most :data:`MAX_NAME` characters (a model's
    folder name may hold a newline, ``|`` or U+202E: none reaches a table)."""
    safe = _NOT_NAME.sub("_", str(name)).strip("._-")[:MAX_NAME].strip("._-")
    return safe or "agent"


def roles_of(specs: Iterable[PolicySpec]) -> dict[str, str]:
    """``{role: policy name}`` of the specs that play one.

    Raises:
        ValueError: two policies claiming the same role.
    """
    out: dict[str, str] = {}
    for spec in specs:
        if spec.role is None:
            continue
        held = out.setdefault(spec.role, spec.name)
        if held != spec.name:
            raise ValueError(f"policies {held!r} and {spec.name!r} both claim the role {spec.role}")
    return out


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
    the cached rows (a bound); an expensive baseline (an optimiser) that has a cached row of
    its name is scored from it."""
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
        spec.name,
        spec.kind,
        spec.path or found.path,
        found.entry_point,
        found.kwargs,
        found.privileged,
        found.expensive,
        found.description,
        spec.role or found.role,
        spec.same_on_files or found.same_on_files,
    )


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
    ``downloads``); as a row label (:func:`policy_label`)."""
    folder = path.resolve()
    if folder.is_file():
        if folder.stem != "model":
            return policy_label(folder.stem)
        folder = folder.parent
    if folder.name == "best":
        return policy_label(f"{folder.parent.name}_best")
    return policy_label(folder.name)


def _unique_label(label: str, registered: set[str], rows: set[str]) -> str:
    """``label``, or one that no registered policy and no other row holds, nor differs from
    one only in case or punctuation (:func:`folded`): a model's folder named like a baseline
    (``some/dir/pi``, ``some/dir/PI``, ``some/dir/p-i``) is shown as ``pi_agent``
    (``PI_agent``, ``p-i_agent``), the second of two folders of the same name as ``..._2``;
    a path never takes a registered policy's row (nor its role), nor a name that reads as one."""
    taken = {folded(n) for n in registered}
    base = label if folded(label) not in taken else policy_label(f"{label}_agent")
    taken |= {folded(n) for n in rows}
    out, k = base, 1
    while folded(out) in taken:
        k += 1
        out = f"{base}_{k}"
    return out


def resolve_policies(names: Sequence[str] | None = None, trust: bool = False) -> list[PolicySpec]:
    """The policies ``names`` refer to (all known ones for ``None``), the ratio base first.

    A name is a registered policy (:func:`known_policies`) or a path to a saved model or run
    folder (loaded by the registered agent loader; ``trust``: passed to it as ``trust=True``,
    allowing pickled model files, which run any code they hold). A path's row is labelled by
    its folder (:func:`policy_label`), made unique against every registered name and every
    other row (:func:`_unique_label`); the same folder given twice (two spellings of one path)
    is one row. The policy registered as the ratio base (role ``ratio_base``) is always
    included, since every ratio needs it, and the bound (role ``bound``), which every regret
    needs. Agents are loaded once here to check them.

    Raises:
        ValueError: an unknown name (listing the known ones) or a model that does not load.
        FileNotFoundError: a path that does not exist.
    """
    known = known_policies()
    roles = {s.role: n for n, s in known.items() if s.role is not None}
    if names is None:
        # expensive baselines (NMPC: seconds per episode) are scored only when named
        cheap = set(_cheap_baselines())
        names = [n for n, s in known.items() if s.kind != "baseline" or n in cheap]
    specs: list[PolicySpec] = []
    paths: set[Path] = set()
    for name in names:
        if name in known:
            spec = known[name]
        elif Path(name).is_file() and Path(name).suffix != ".zip":
            raise ValueError(
                f"policy {name!r} is a file but not a saved model: give a run folder or its "
                "model.zip (or a name: see --help)"
            )
        elif Path(name).exists():
            where = Path(name).resolve()
            if where in paths:
                continue
            paths.add(where)
            loader = _AGENT_LOADER[0] if _AGENT_LOADER else None
            kwargs = {"trust": True} if trust else {}
            label = _unique_label(_agent_label(Path(name)), set(known), {s.name for s in specs})
            spec = PolicySpec(label, "agent", str(name), loader, kwargs)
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
    base, bound = roles.get("ratio_base"), roles.get("bound")
    if base is not None and base not in {s.name for s in specs}:
        specs.insert(0, known[base])
    if bound is not None and bound not in {s.name for s in specs}:
        specs.append(known[bound])  # every regret needs it
    specs.sort(key=lambda s: s.role != "ratio_base")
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


def cached_episodes(
    spec: PolicySpec, scenario: str | Scenario, seeds: Sequence[int], progress: bool = True
) -> CachedEpisodes:
    """The episodes of cached row ``spec`` on the ``seeds`` of ``scenario`` that it covers
    (``progress``: passed on, for the bar of episodes the entry computes)."""
    spec = _registered(spec)
    return load_entry(str(spec.entry_point))(spec.name, scenario, list(seeds), progress=progress)
