"""The leaderboard: every controller on the test split of every scenario family, scored, ranked
and written out.

:func:`plan` turns names into a validated :class:`Plan` (policies, scenario families, seeds),
:func:`run` executes it as one job per (policy, scenario), each job one batched
:func:`~alkyl_gym.evaluation.rollout` over all seeds, spread over a process pool, and
:func:`write` renders ``leaderboard.md``, ``leaderboard.csv``, ``leaderboard.json`` and the
plots atomically into a folder. ``evaluate.py`` is the command line over these three.

The library knows no policy: the application registers them by entry strings
(:func:`register_policy`, :func:`use_providers`; see :mod:`~alkyl_gym.leaderboard.policies`).

Every policy runs on the same test seeds (:func:`~alkyl_gym.scenarios.episode_seeds`), so
ratios to the ratio base (the policy the application registers with the role
``ratio_base``, :data:`ROLES`) are paired episode by episode (:mod:`alkyl_gym.metrics`).

Modules: ``policies`` (the registry and specs), ``planning`` (scenarios, seeds, the plan),
``runner`` (jobs, the process pool), ``record`` (aggregation, regret, normalised score,
provenance), ``across`` (the aggregates across families, the head-to-head with the NMPC), ``render``
(md, csv, json), ``io`` (atomic writes), ``plots`` (the figures; matplotlib, the ``plots`` extra).
"""

from __future__ import annotations

from alkyl_gym.leaderboard.io import FILES, write
from alkyl_gym.leaderboard.planning import (
    DEFAULT_EPISODES,
    QUICK_EPISODES,
    QUICK_SCENARIOS,
    SPLIT,
    Plan,
    plan,
    resolve_scenarios,
    scenario_name,
    scenario_record,
)
from alkyl_gym.leaderboard.policies import (
    ROLES,
    CachedEpisodes,
    PolicySpec,
    clear_registry,
    known_policies,
    load_entry,
    make_policy,
    policy_label,
    register_agent_loader,
    register_policy,
    resolve_policies,
    roles_of,
    use_providers,
)
from alkyl_gym.leaderboard.record import (
    COLUMNS,
    ID_COLUMNS,
    REGRET_COLUMNS,
    SCORE_COLUMNS,
    JobResult,
    Leaderboard,
    aggregate,
)
from alkyl_gym.leaderboard.render import to_csv, to_json, to_markdown
from alkyl_gym.leaderboard.runner import (
    DEFAULT_WORKERS,
    run,
    run_job,
    unstartable_seeds,
)
from alkyl_gym.leaderboard.user_policies import is_user_entry, register_user_policy
from alkyl_gym.util import ENV_ID

__all__ = [
    "COLUMNS",
    "DEFAULT_EPISODES",
    "DEFAULT_WORKERS",
    "ENV_ID",
    "FILES",
    "ID_COLUMNS",
    "QUICK_EPISODES",
    "QUICK_SCENARIOS",
    "REGRET_COLUMNS",
    "ROLES",
    "SCORE_COLUMNS",
    "SPLIT",
    "CachedEpisodes",
    "JobResult",
    "Leaderboard",
    "Plan",
    "PolicySpec",
    "aggregate",
    "clear_registry",
    "is_user_entry",
    "known_policies",
    "load_entry",
    "make_policy",
    "plan",
    "policy_label",
    "register_agent_loader",
    "register_policy",
    "register_user_policy",
    "resolve_policies",
    "resolve_scenarios",
    "roles_of",
    "run",
    "run_job",
    "scenario_name",
    "scenario_record",
    "to_csv",
    "to_json",
    "to_markdown",
    "unstartable_seeds",
    "use_providers",
    "write",
]
