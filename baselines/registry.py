"""Baselines by name: ``make_policy("observer_pi", env)``; the tuned defaults come from tuned.json."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from alkyl_gym.util import close_match
from baselines.controllers import (
    BaselinePolicy,
    ConstantCoolant,
    LinearizingController,
    ObserverPI,
)
from baselines.pi_simc import PIController

#: The tuning run's output (``python -m baselines.tune``), shipped with the package.
TUNED_PATH = Path(__file__).with_name("tuned.json")

#: The paper's own settings (Section 5 simulations): Kc = −0.02 1/s, L = 0.5, η̂(0) = 0.
PAPER_SETTINGS: dict[str, Any] = {"Kc": -0.02, "L": 0.5, "eta_hat0": 0.0}

#: Used when tuned.json is absent or lacks a controller (documented fall-backs, not tuned).
FALLBACK_DEFAULTS: dict[str, dict[str, Any]] = {
    "observer_pi": dict(PAPER_SETTINGS),
    "pi_simc": {},
    "linearizing": {"Kc": -0.02},
}


@lru_cache(maxsize=1)
def _tuned_file() -> dict[str, Any]:
    if not TUNED_PATH.exists():
        return {}
    with TUNED_PATH.open() as f:
        return json.load(f)


def tuned_defaults(name: str) -> dict[str, Any]:
    """The tuned settings of controller ``name`` (tuned.json's ``defaults``), else the fall-back."""
    tuned = _tuned_file().get("defaults", {})
    return dict(tuned.get(name, FALLBACK_DEFAULTS.get(name, {})))


def per_family_settings(name: str) -> dict[str, dict[str, Any]]:
    """``{family: settings}`` of controller ``name`` tuned on each family's train split
    (tuned.json's ``per_family``; empty where the file has none)."""
    table = _tuned_file().get("per_family", {}).get(name, {})
    return {fam: dict(rec["params"]) for fam, rec in table.items()}


def _family_of(env: Any) -> str | None:
    """The built-in family the env's scenario is, or None: a scenario file named like one
    (``name: load``) is not that family and gets no tuning made for it."""
    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    scenario = getattr(getattr(env, "unwrapped", env), "scenario", None)
    name = getattr(scenario, "name", None)
    splits = SCENARIO_FAMILIES.get(name) if isinstance(name, str) else None
    return name if splits is not None and scenario in splits.values() else None


def _family_tuned(name: str, build: Callable[..., BaselinePolicy]) -> Callable[..., BaselinePolicy]:
    """A factory that builds ``name`` with the settings tuned for the env's own family (the
    robust ones, ``tuned_for = None``, for a family the tuner has not seen)."""

    def factory(env: Any = None, **kw: Any) -> BaselinePolicy:
        fam = _family_of(env)
        settings = per_family_settings(name).get(fam or "")
        if settings is None:
            return build(env, **kw)
        policy = build(env, **{**settings, **kw})
        policy.tuned_for = fam
        return policy

    return factory


@dataclass(frozen=True)
class PolicyEntry:
    """One registered baseline: what it is and how to build it."""

    description: str
    factory: Callable[..., BaselinePolicy]
    privileged: bool = False  # reads the true state from ``info``
    #: too slow for the leaderboard's default run (seconds per episode): scored when named
    expensive: bool = False


def _observer_pi(env: Any = None, **kw: Any) -> ObserverPI:
    return ObserverPI(env, **{**tuned_defaults("observer_pi"), **kw})


def _observer_pi_paper(env: Any = None, **kw: Any) -> ObserverPI:
    return ObserverPI(env, **{**PAPER_SETTINGS, **kw})


def _pi_simc(env: Any = None, **kw: Any) -> PIController:
    return PIController(env, **{**tuned_defaults("pi_simc"), **kw})


def _linearizing(env: Any = None, **kw: Any) -> LinearizingController:
    return LinearizingController(env, **{**tuned_defaults("linearizing"), **kw})


def _constant(env: Any = None, **kw: Any) -> ConstantCoolant:
    return ConstantCoolant(env, **kw)


def _nmpc(env: Any = None, **kw: Any) -> BaselinePolicy:
    from baselines.nmpc import NMPC, settings_from_point  # CasADi: the extra [optimal]

    return NMPC(env, **settings_from_point({**tuned_defaults("nmpc"), **kw}))


def _nmpc_oracle(env: Any = None, **kw: Any) -> BaselinePolicy:
    from baselines.nmpc import NMPCOracle

    skip = ("r", "delay", "declared")  # the true temperature: no noise, no delay
    settings = {k: v for k, v in tuned_defaults("nmpc").items() if k not in skip}
    return NMPCOracle(env, **{**settings, **kw})


POLICIES: dict[str, PolicyEntry] = {
    "observer_pi": PolicyEntry(
        "the paper's observer-PI (Eqs. 6-7), gains tuned at the env's interval (tuned.json)",
        _observer_pi,
    ),
    "observer_pi_paper": PolicyEntry(
        "the paper's observer-PI with the paper's settings (Kc=-0.02, L=0.5, eta_hat0=0)",
        _observer_pi_paper,
    ),
    "pi_simc": PolicyEntry(
        "PI with back-calculation anti-windup, SIMC-tuned from a step test on the nominal model",
        _pi_simc,
    ),
    "linearizing": PolicyEntry(
        "exact linearising feedback (Eq. 4 + Kc) on the TRUE state with the nominal model "
        "(privileged: reads info['state'])",
        _linearizing,
        privileged=True,
    ),
    "constant": PolicyEntry(
        "constant coolant holding the setpoint under the nominal model", _constant
    ),
    "nmpc": PolicyEntry(
        "nonlinear MPC (CasADi/IPOPT, the env's cost, hard coolant bounds) on the nominal "
        "energy balance, with an EKF offset estimate (offset-free)",
        _nmpc,
        expensive=True,
    ),
    "nmpc_oracle": PolicyEntry(
        "the same NMPC from the true temperature and heat generation (privileged: reads "
        "info['state'], info['heat_generation']); no knowledge of future disturbances",
        _nmpc_oracle,
        privileged=True,
        expensive=True,
    ),
    "observer_pi@family": PolicyEntry(
        "the observer-PI with the setting tuned on each family's own train split "
        "(tuned.json per_family, measurement filter included)",
        _family_tuned("observer_pi", _observer_pi),
    ),
    "pi_simc@family": PolicyEntry(
        "the SIMC PI with the setting tuned on each family's own train split",
        _family_tuned("pi_simc", _pi_simc),
    ),
    "nmpc@family": PolicyEntry(
        "the NMPC with the setting tuned on each family's own train split (the declared delay "
        "and lag where that helped)",
        _family_tuned("nmpc", _nmpc),
        expensive=True,
    ),
}


def available(include_expensive: bool = True) -> list[str]:
    """The registered baseline names (without the ``expensive`` ones if asked)."""
    return [n for n, e in POLICIES.items() if include_expensive or not e.expensive]


def make_policy(name: str, env: Any = None, **overrides: Any) -> BaselinePolicy:
    """Build baseline ``name`` for ``env`` (its config and nominal model), with ``overrides``.

    Raises:
        ValueError: an unknown name (listing the known ones, with a close match if any).
    """
    entry = POLICIES.get(name)
    if entry is None:
        close = close_match(name, POLICIES)
        hint = f"; did you mean {close!r}?" if close else ""
        raise ValueError(f"unknown baseline {name!r}; known: {', '.join(POLICIES)}{hint}")
    return entry.factory(env, **overrides)


#: The parts baselines play in the leaderboard (alkyl_gym.leaderboard.ROLES): every ratio is
#: taken against the tuned observer-PI, a second column against the paper's tuning, and the
#: agents meet the per-family NMPC head to head (its cached row: baselines/cached_rows.py).
LEADERBOARD_ROLES = {
    "observer_pi": "ratio_base",
    "observer_pi_paper": "paper",
    "nmpc@family": "rival",
}


def register_all() -> None:
    """Register every baseline with the leaderboard (the provider ``evaluate.py`` names:
    ``"baselines.registry:register_all"``), each built by :func:`make_policy` in the worker,
    with its role (:data:`LEADERBOARD_ROLES`)."""
    from alkyl_gym.leaderboard import register_policy

    for name, entry in POLICIES.items():
        register_policy(
            name,
            "baselines.registry:make_policy",
            kwargs={"name": name},
            privileged=entry.privileged,
            expensive=entry.expensive,
            description=entry.description,
            role=LEADERBOARD_ROLES.get(name),
            # tuned per built-in family: on a scenario file, the base's settings
            same_on_files=name.removesuffix("@family") if name.endswith("@family") else None,
        )
