"""What a leaderboard run runs: the scenario families (or scenario files) and seeds, checked,
with the policies, as a :class:`Plan`."""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from alkyl_gym.leaderboard.policies import PolicySpec, resolve_policies, roles_of

if TYPE_CHECKING:
    from alkyl_gym.scenarios import Scenario

SPLIT = "test"
#: Seeds per (policy, family) of the default run: about 70 s for the five baselines and two
#: agents on two cores (a job is one batched rollout, so seeds are cheap); ``--episodes 2000``
#: gives the full statistics (docs/leaderboard.md).
DEFAULT_EPISODES = 300
QUICK_EPISODES = 3
QUICK_SCENARIOS = ("nominal", "load")


def max_episodes() -> int:
    """The most episodes per policy and family: a job is one batched rollout of every seed,
    which the vector env allows up to ``MAX_BATCH_STEPS`` intervals (at the default episode),
    and the test split has so many seeds."""
    from alkyl_gym.config import MAX_BATCH_STEPS, EnvConfig
    from alkyl_gym.scenarios import TEST_SEEDS

    return min(MAX_BATCH_STEPS // EnvConfig().n_steps, len(TEST_SEEDS))


def resolve_scenarios(names: Sequence[str] | None = None) -> list[str]:
    """The scenario families ``names`` (all built-in families for ``None``), checked.

    Raises:
        ValueError: an unknown family, listing the known ones.
        FileNotFoundError: a scenario file that does not exist.
    """
    return list(_scenario_sources(names)[0])


def scenario_name(name: str) -> str:
    """``name`` as it may appear in a file name: letters, digits, ``_``, ``-`` and ``.`` only."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._-")
    return safe or "scenario"


def _scenario_sources(
    names: Sequence[str] | None,
) -> tuple[dict[str, str], dict[str, Scenario]]:
    """``{shown name: the family or path given}`` for ``names``, and ``{shown name: the
    scenario read}`` of those read from a file: a family is shown as itself, a scenario file by
    its ``name`` field, sanitised (:func:`scenario_name`) and made unique, so that a path never
    ends up in a column or an output file name. Each file is read here, once: the run and its
    record use what was read, whatever happens to the file later."""
    from alkyl_gym.scenarios import FILE_SUFFIXES, SCENARIO_FAMILIES, resolve_scenario

    if names is None:
        return {name: name for name in SCENARIO_FAMILIES}, {}
    out: dict[str, str] = {}
    read: dict[str, Scenario] = {}
    seen: set[str] = set()
    for source in names:
        is_file = str(source).lower().endswith(FILE_SUFFIXES)
        # one file under two spellings (./x.yaml, x.yaml, a link) is one scenario
        key = str(Path(source).resolve()) if is_file else str(source)
        if key in seen:
            continue
        seen.add(key)
        scen = resolve_scenario(source, split=SPLIT)
        base = scenario_name(scen.name if is_file else str(source))
        label, k = base, 1
        while label in out or (label in SCENARIO_FAMILIES and label != source):
            k += 1
            label = f"{base}_{k}"
        out[label] = source
        if is_file:
            read[label] = scen
    return out, read


def scenario_record(name: str | Scenario) -> dict[str, Any]:
    """The test split's full spec and a short hash of it, which changes whenever the spec does
    (``name``: a family, a path, or a scenario read already)."""
    from alkyl_gym.scenarios import resolve_scenario

    spec = resolve_scenario(name, split=SPLIT).to_dict()
    blob = json.dumps(spec, sort_keys=True, default=str).encode()
    return {"sha256": hashlib.sha256(blob).hexdigest()[:16], "spec": spec}


@dataclass(frozen=True)
class Plan:
    """What :func:`~alkyl_gym.leaderboard.runner.run` runs: every policy on every scenario's
    test split, on ``seeds``."""

    policies: tuple[PolicySpec, ...]
    scenarios: tuple[str, ...]  # the names shown (a family, or a scenario file's name)
    seeds: tuple[int, ...]
    #: (shown name, path) of the scenarios read from a file
    files: tuple[tuple[str, str], ...] = ()
    #: (shown name, the scenario read from its file, once, when the plan was made)
    read: tuple[tuple[str, Scenario], ...] = ()

    def source(self, scenario: str) -> str | Scenario:
        """What the env is given for the scenario shown as ``scenario``: a family, the
        scenario read from its file, or (in a plan made without reading it) the path."""
        read = dict(self.read)
        return read[scenario] if scenario in read else dict(self.files).get(scenario, scenario)

    @property
    def roles(self) -> dict[str, str]:
        """``{role: policy name}`` of the plan's policies that play one (:data:`~.ROLES`)."""
        return roles_of(self.policies)


def plan(
    policies: Sequence[str] | None = None,
    scenarios: Sequence[str] | None = None,
    episodes: int | None = None,
    quick: bool = False,
    trust: bool = False,
) -> Plan:
    """A validated :class:`Plan`. ``quick``: few episodes of :data:`QUICK_SCENARIOS` unless given.
    ``trust``: model paths may be pickled files (which run any code they hold when loaded).

    Raises:
        ValueError: an unknown policy or scenario, a model that does not load, ``episodes < 1``.
        FileNotFoundError: a model or scenario path that does not exist.
    """
    from alkyl_gym.scenarios import episode_seeds

    if episodes is None:
        episodes = QUICK_EPISODES if quick else DEFAULT_EPISODES
    top = max_episodes()
    if isinstance(episodes, bool) or not isinstance(episodes, int) or not 1 <= episodes <= top:
        # refused now, not at the first rollout (which named `num_envs`)
        raise ValueError(
            f"`episodes` (--episodes) must be an integer in 1..{top} (one batched rollout per "
            f"policy and family: at most {top} episodes of the default length), got {episodes!r}"
        )
    if scenarios is None and quick:
        scenarios = QUICK_SCENARIOS
    scen, read = _scenario_sources(scenarios)
    files = tuple((name, src) for name, src in scen.items() if name != src)
    specs = resolve_policies(policies, trust=trust)
    roles_of(specs)  # two policies claiming one role are refused here, not after the run
    seeds = tuple(episode_seeds(SPLIT, episodes))
    return Plan(tuple(specs), tuple(scen), seeds, files, tuple(read.items()))
