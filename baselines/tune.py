"""Grid-search the baselines' gains on the training scenarios by mean ISEC; write tuned.json.

``python -m baselines.tune`` (about 10–15 minutes on two cores) evaluates every grid point of
every controller on ``--episodes`` training episodes of each scenario family, at the env's
interval, through :func:`alkyl_gym.evaluation.rollout` (all grid points of a family share one
vector env). The score of a grid point is the mean over families of the mean episode ISEC
(``Σ info["isec"] + info["penalty"]``). The best point of each controller becomes its default
(the one robust setting for all families) in tuned.json, together with the whole table, the
command and the date.

Per family, the grid is widened by :data:`FAMILY_GRID` (a first-order measurement filter for the
PI loops; the declared delay and lag for the NMPC): the best point on each family's own train
split becomes the controller's setting for that family (``per_family``; registered as
``observer_pi@load`` etc.). The robust default is chosen on :data:`GRID` alone, so that the
leaderboard's reference does not move when the per-family options are added. The NMPC
(``--controllers nmpc --merge``, seconds per episode) is tuned apart with fewer episodes and
merged into the same file.

For the observer-PI the table also gives the spectral radius of the sampled loop on the
linearised temperature balance (η held constant), so that an unstable grid point is explained by
the arithmetic as well as shown by its ISEC and by its coolant still swinging at the end of the
nominal episodes.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import itertools
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from alkyl_gym.env import AlkylationVectorEnv, EnvConfig
from alkyl_gym.evaluation import rollout
from alkyl_gym.physics.params import DEFAULT_PARAMS, ReactorParams
from alkyl_gym.scenarios import SCENARIO_FAMILIES, episode_seeds, seed_block
from baselines import analysis
from baselines.controllers import (
    BaselinePolicy,
    ConstantCoolant,
    LinearizingController,
    ObserverPI,
)
from baselines.pi_simc import PIController, identify_fopdt, simc_gains
from baselines.registry import PAPER_SETTINGS, TUNED_PATH

#: The shipped grid (small enough for a few minutes on two cores).
GRID: dict[str, dict[str, list[Any]]] = {
    "observer_pi": {
        "Kc": [-0.01, -0.02, -0.03, -0.04, -0.08],
        "L": [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 2.0, 5.0],
        # 0: the paper's worst case; "nominal": η at the nominal steady state; 1: as in Figs. 4-5
        "eta_hat0": [0.0, "nominal", 1.0],
    },
    "pi_simc": {"tau_c": [2.5, 5.0, 10.0, 20.0, 30.0, 40.0, 60.0, 80.0, 160.0]},
    "linearizing": {"Kc": [-0.005, -0.01, -0.02, -0.03, -0.05, -0.07, -0.1, -0.2]},
    "constant": {},
    "nmpc": {"horizon": [20, 40], "q_d": [1e-4, 3e-4, 1e-3], "r": [0.05, 0.3]},
}

#: Options added for the per-family settings; the first value of each is the robust grid's.
FAMILY_GRID: dict[str, dict[str, list[Any]]] = {
    "observer_pi": {"filter_tau": [0.0, 20.0, 60.0]},
    "pi_simc": {"filter_tau": [0.0, 20.0, 60.0]},
    # "declared": the scenario's declared delay and lag in the NMPC's model (False: none)
    "nmpc": {"declared": [True, False]},
}

#: Controllers too slow for the default run (tuned with ``--controllers nmpc``).
EXPENSIVE = ("nmpc",)

#: Last part of the nominal episodes used to tell a settled loop from a swinging one [s].
TAIL = 600.0


class StackedPolicy:
    """Several policies side by side in one vector env: policy ``j`` drives rows ``j*n:(j+1)*n``."""

    def __init__(self, policies: Sequence[BaselinePolicy], n_each: int) -> None:
        self.policies = list(policies)
        self.n_each = int(n_each)
        self.uses_info = any(p.uses_info for p in self.policies)

    def _slice_info(self, info: dict[str, Any] | None, sl: slice) -> dict[str, Any] | None:
        if info is None:
            return None
        n = len(self.policies) * self.n_each
        return {
            k: (v[sl] if isinstance(v, np.ndarray) and v.ndim and v.shape[0] == n else v)
            for k, v in info.items()
        }

    def predict(self, obs, state=None, episode_start=None, deterministic=True, info=None):
        states = state if state is not None else [None] * len(self.policies)
        actions, new_states = [], []
        for j, (p, s) in enumerate(zip(self.policies, states)):
            sl = slice(j * self.n_each, (j + 1) * self.n_each)
            es = None if episode_start is None else np.asarray(episode_start)[sl]
            if p.uses_info:
                a, s = p.predict(obs[sl], s, es, True, info=self._slice_info(info, sl))
            else:
                a, s = p.predict(obs[sl], s, es, True)
            actions.append(a)
            new_states.append(s)
        return np.concatenate(actions, axis=0), new_states


def sampled_spectral_radius(
    Kc: float, L: float, dt: float, params: ReactorParams = DEFAULT_PARAMS
) -> float:
    """Spectral radius of the observer-PI loop sampled at ``dt`` (> 1: unstable).

    The loop of :func:`baselines.analysis.sampled_loop`: ``dT/dt = θ(T_in−T) + η − γ(T−u)`` with
    η held constant (the feed, not the temperature, sets it), plant and observer integrated
    exactly over each interval with ``(y_k, u_k)`` held, as :class:`ObserverPI` does.
    """
    return analysis.spectral_radius(Kc, L, dt, params)


def _points(name: str, family: bool = False) -> list[dict[str, Any]]:
    """The grid points of ``name``; with ``family``, crossed with :data:`FAMILY_GRID`'s options
    (the robust points, with every option at its first value, come first)."""
    grid = dict(GRID[name])
    if family:
        grid.update(FAMILY_GRID.get(name, {}))
    keys = list(grid)
    points = [dict(zip(keys, vals)) for vals in itertools.product(*(grid[k] for k in keys))]
    points = [p for p in points if not (family and _pruned(name, p))]
    if family:
        robust = [p for p in points if _is_robust(name, p)]
        points = robust + [p for p in points if not _is_robust(name, p)]
    return points


def _is_robust(name: str, point: dict[str, Any]) -> bool:
    """Whether ``point`` is on the robust grid (every per-family option at its first value)."""
    return all(point.get(k, v[0]) == v[0] for k, v in FAMILY_GRID.get(name, {}).items())


def _robust_twin(name: str, point: dict[str, Any]) -> dict[str, Any]:
    """``point`` with every per-family option at its first value (its robust-grid twin)."""
    return {**point, **{k: v[0] for k, v in FAMILY_GRID.get(name, {}).items() if k in point}}


def _pruned(name: str, point: dict[str, Any]) -> bool:
    """Per-family points left out of the search to keep it to minutes: the measurement filter
    of the observer-PI is tried with the nominal initial estimate only (η̂(0) = 0 or 1 are the
    paper's deliberately bad starts, never the best on any family)."""
    return (
        name == "observer_pi"
        and point.get("filter_tau", 0.0) != 0.0
        and point.get("eta_hat0") != "nominal"
    )


def _redundant(name: str, point: dict[str, Any], scenario: Any) -> bool:
    """A per-family option that changes nothing on ``scenario`` (the NMPC told, or not told, a
    delay and a lag that the family does not declare): its score is its robust twin's."""
    if name != "nmpc" or point.get("declared") == FAMILY_GRID["nmpc"]["declared"][0]:
        return False
    from baselines.nmpc import declared_support

    sup = [declared_support(scenario, f) for f in ("delay", "lag_tau")]
    return all(s is None or s[1] == 0 for s in sup)


def _build(
    name: str, point: dict[str, Any], cfg: EnvConfig, model: dict[str, float], env: Any = None
):
    if name == "observer_pi":
        return ObserverPI(config=cfg, **point)
    if name == "pi_simc":
        Kp, tau_i = simc_gains(model["K"], model["tau"], model["delay_total"], point["tau_c"])
        return PIController(
            config=cfg,
            Kp=Kp,
            tau_i=tau_i,
            tau_c=point["tau_c"],
            filter_tau=point.get("filter_tau", 0.0),
        )
    if name == "linearizing":
        return LinearizingController(config=cfg, **point)
    if name == "constant":
        return ConstantCoolant(config=cfg, **point)
    if name == "nmpc":
        from baselines.nmpc import NMPC, settings_from_point

        return NMPC(env, config=cfg, **settings_from_point(point))
    raise ValueError(f"no grid for {name!r}")


def _key(point: dict[str, Any]) -> str:
    return json.dumps(point, sort_keys=True)


@dataclass
class _Grid:
    """Every (controller, point) of a search and its numbers per family, filled family by family."""

    every: list[tuple[str, dict[str, Any]]]
    families: list[str]
    scores: np.ndarray  # (points, families) mean episode ISEC
    failures: np.ndarray  # (points, families) episodes terminated or failed
    tail_std: np.ndarray  # (points,) nominal: the coolant's std over the tail
    tail_err: np.ndarray  # (points,) nominal: the largest error over the tail

    @classmethod
    def of(cls, controllers: Sequence[str], families: list[str]) -> _Grid:
        every = [(c, p) for c in controllers for p in _points(c, family=True)]
        n, k = len(every), len(families)
        return cls(
            every,
            families,
            np.full((n, k), np.nan),
            np.zeros((n, k), dtype=np.int64),
            np.full(n, np.nan),
            np.full(n, np.nan),
        )


def _score_family(
    grid: _Grid,
    f: int,
    seeds: Sequence[int],
    n_episodes: int,
    cfg: EnvConfig,
    model: dict[str, Any],
    bar: Any,
) -> None:
    """Every point of ``grid`` on family ``f``, in one batched rollout: a point that is its robust
    twin on this family is not run again but copied."""
    from alkyl_gym.scenarios import resolve_scenario

    fam, every = grid.families[f], grid.every
    index = {(c, _key(p)): i for i, (c, p) in enumerate(every)}
    n_tail = max(1, round(TAIL / cfg.dt))
    scenario = resolve_scenario(fam, "train")
    run = [i for i, (c, p) in enumerate(every) if not _redundant(c, p, scenario)]
    bar.set_postfix_str(f"{fam}: {len(run)} points x {n_episodes} episodes")
    env = AlkylationVectorEnv(
        num_envs=len(run) * n_episodes, scenario=fam, split="train", config=cfg
    )
    policies = [_build(every[i][0], every[i][1], cfg, model, env) for i in run]
    ro = rollout(StackedPolicy(policies, n_episodes), seeds=list(seeds) * len(run), env=env)
    cost = np.nansum(ro.traces["isec"] + ro.traces["penalty"], axis=1)
    bad = ro.terminated | ro.failed
    grid.scores[run, f] = cost.reshape(len(run), n_episodes).mean(axis=1)
    grid.failures[run, f] = bad.reshape(len(run), n_episodes).sum(axis=1)
    if fam == "nominal":
        u = ro.traces["coolant"][:, -n_tail:].reshape(len(run), n_episodes, n_tail)
        e = np.abs(ro.traces["temperature"] - ro.traces["setpoint"])[:, -n_tail:]
        grid.tail_std[run] = np.nanmean(np.nanstd(u, axis=2), axis=1)
        grid.tail_err[run] = np.nanmax(e.reshape(len(run), n_episodes, n_tail), axis=(1, 2))
    for i, (c, p) in enumerate(every):
        if i not in run:  # the same controller as its robust twin on this family
            j = index[(c, _key(_robust_twin(c, p)))]
            grid.scores[i, f], grid.failures[i, f] = grid.scores[j, f], grid.failures[j, f]
            grid.tail_std[i], grid.tail_err[i] = grid.tail_std[j], grid.tail_err[j]


def _row(grid: _Grid, i: int, cfg: EnvConfig) -> dict[str, Any]:
    """Point ``i``'s row of the tables: its settings and scores per family."""
    c, p = grid.every[i]
    families = grid.families
    r: dict[str, Any] = {
        "params": p,
        "mean_isec": float(grid.scores[i].mean()),
        "isec": {fam: float(grid.scores[i, f]) for f, fam in enumerate(families)},
        "terminated_or_failed": {fam: int(grid.failures[i, f]) for f, fam in enumerate(families)},
    }
    if "nominal" in families:
        r["nominal_tail_coolant_std"] = float(grid.tail_std[i])
        r["nominal_tail_max_abs_error"] = float(grid.tail_err[i])
    if c == "observer_pi":
        r["sampled_spectral_radius"] = sampled_spectral_radius(p["Kc"], p["L"], cfg.dt)
    return r


def _best(
    grid: _Grid, controllers: Sequence[str], cfg: EnvConfig
) -> tuple[dict[str, list[dict[str, Any]]], dict[str, list[dict[str, Any]]], dict[str, Any]]:
    """The robust points' tables, the per-family grids' tables, and what they choose: the best
    robust setting of each controller (``defaults``), the best per family, the paper's row."""
    every, families = grid.every, grid.families
    tables: dict[str, list[dict[str, Any]]] = {c: [] for c in controllers}
    for c in controllers:
        for i, (cc, p) in enumerate(every):
            if cc == c and _is_robust(c, p):
                r = _row(grid, i, cfg)
                r["params"] = {k: v for k, v in r["params"].items() if k in GRID[c]}
                tables[c].append(r)
    family_tables: dict[str, list[dict[str, Any]]] = {
        c: [_row(grid, i, cfg) for i, (cc, _) in enumerate(every) if cc == c]
        for c in controllers
        if c in FAMILY_GRID
    }
    defaults = {
        c: dict(min(tables[c], key=lambda r: r["mean_isec"])["params"]) for c in controllers
    }
    per_family: dict[str, dict[str, dict[str, Any]]] = {}
    for c, rows in family_tables.items():
        per_family[c] = {}
        for fam in families:
            best = min(rows, key=lambda r: r["isec"][fam])
            per_family[c][fam] = {"params": dict(best["params"]), "isec": best["isec"][fam]}
    paper_params = {k: PAPER_SETTINGS[k] for k in ("Kc", "L", "eta_hat0")}
    paper = next((r for r in tables.get("observer_pi", []) if r["params"] == paper_params), None)
    chosen = {"defaults": defaults, "per_family": per_family, "paper_settings": paper}
    return tables, family_tables, chosen


def tune(
    families: Sequence[str] | None = None,
    n_episodes: int = 8,
    controllers: Sequence[str] | None = None,
    config: EnvConfig | None = None,
    progress: bool = True,
    seed_start: int | None = None,
) -> dict[str, Any]:
    """Run the grid search; returns the tuned.json content (without command and date).

    The episodes are the train split's ``tuning`` block of the seed plan
    (:data:`alkyl_gym.scenarios.SEED_PLAN`) from ``seed_start`` (default: the block's first);
    the shipped ``tuned.json`` was made on seeds 0..7, from before the plan (its command says
    ``--seed-start 0``)."""
    from tqdm import tqdm

    cfg = config or EnvConfig()
    families = list(families or SCENARIO_FAMILIES)
    controllers = list(controllers or [c for c in GRID if c not in EXPENSIVE])
    unknown = [c for c in controllers if c not in GRID]
    if unknown:
        raise ValueError(f"unknown controller(s) {unknown}; known: {list(GRID)}")
    start = seed_block("tuning").start if seed_start is None else int(seed_start)
    seeds = episode_seeds("train", n_episodes, start=start)
    model = identify_fopdt(cfg, DEFAULT_PARAMS)
    grid = _Grid.of(controllers, families)
    bar = tqdm(total=len(families), desc="tuning", unit="family", disable=not progress)
    for f in range(len(families)):
        _score_family(grid, f, seeds, n_episodes, cfg, model, bar)
        bar.update()
    bar.close()
    tables, family_tables, chosen = _best(grid, controllers, cfg)
    return {
        "dt": cfg.dt,
        "families": families,
        "n_episodes": n_episodes,
        "seeds": list(seeds),
        "objective": "mean over families of the mean episode ISEC (sum of info isec + penalty)",
        "step_test_model": model,
        "defaults": {k: v for k, v in chosen["defaults"].items() if v},
        "best_mean_isec": {
            c: min(r["mean_isec"] for r in tables[c]) for c in controllers if tables[c]
        },
        "per_family": chosen["per_family"],
        "paper_settings": chosen["paper_settings"],
        "grid": {c: GRID[c] for c in controllers},
        "family_grid": {c: FAMILY_GRID[c] for c in controllers if c in FAMILY_GRID},
        "tables": tables,
        "family_tables": family_tables,
    }


def merge(old: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """``old`` with the controllers of ``new`` replaced (each keeps its own command and budget)."""
    out = dict(old)
    ctrl = list(new["tables"])
    for key in (
        "defaults",
        "best_mean_isec",
        "per_family",
        "grid",
        "family_grid",
        "tables",
        "family_tables",
    ):
        merged = {k: v for k, v in old.get(key, {}).items() if k not in ctrl}
        merged.update(new.get(key, {}))
        out[key] = merged
    runs = {k: v for k, v in old.get("runs", {}).items() if k not in ctrl}
    for c in ctrl:
        runs[c] = {k: new[k] for k in ("command", "date", "n_episodes", "seeds", "families")}
    out["runs"] = runs
    return out


def format_table(result: dict[str, Any]) -> str:
    """A plain-text table of every grid point, best first within each controller."""
    fams = result["families"]
    lines = []
    for c, rows in result["tables"].items():
        lines.append(f"\n== {c} ==")
        head = f"{'params':42s} {'mean':>9s} " + " ".join(f"{f[:9]:>9s}" for f in fams)
        if c == "observer_pi":
            head += f" {'rho_dt':>7s} {'u_std_end':>9s}"
        lines.append(head)
        for r in sorted(rows, key=lambda r: r["mean_isec"]):
            p = ", ".join(f"{k}={v}" for k, v in r["params"].items()) or "-"
            s = f"{p:42s} {r['mean_isec']:9.1f} " + " ".join(f"{r['isec'][f]:9.1f}" for f in fams)
            if c == "observer_pi":
                s += f" {r['sampled_spectral_radius']:7.3f} {r.get('nominal_tail_coolant_std', math.nan):9.3f}"
            lines.append(s)
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m baselines.tune", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--episodes", type=int, default=8, help="training episodes per family")
    ap.add_argument("--families", nargs="*", default=None, help="scenario families (default all)")
    ap.add_argument(
        "--controllers",
        nargs="*",
        default=None,
        help=f"subset of {list(GRID)} (default: all but {', '.join(EXPENSIVE)})",
    )
    ap.add_argument(
        "--seed-start",
        type=int,
        default=None,
        help="the first train-split seed (default: the seed plan's tuning block, "
        f"{seed_block('tuning').start}; the shipped tuned.json: 0)",
    )
    ap.add_argument("--out", type=Path, default=TUNED_PATH, help="output JSON")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument(
        "--merge",
        action="store_true",
        help="replace only these controllers' entries in --out (e.g. the NMPC, tuned apart)",
    )
    args = ap.parse_args(argv)
    result = tune(
        args.families,
        args.episodes,
        args.controllers,
        progress=not args.quiet,
        seed_start=args.seed_start,
    )
    result = {
        "command": " ".join(
            ["python -m baselines.tune", *(sys.argv[1:] if argv is None else argv)]
        ),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        **result,
    }
    print(format_table(result))
    print("\ndefaults:", json.dumps(result["defaults"]))
    print(
        "per family:",
        json.dumps(
            {c: {f: v["params"] for f, v in d.items()} for c, d in result["per_family"].items()}
        ),
    )
    if args.merge and args.out.exists():
        result = merge(json.loads(args.out.read_text()), result)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
