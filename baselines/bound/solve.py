"""Solving the bound's NLP for an episode: the starts in turn until one converges, the check by
replay through the env (the discretisation refined while it disagrees), and a scenario's seeds."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from alkyl_gym.env import EnvConfig
from alkyl_gym.scenarios import Scenario, resolve_scenario
from alkyl_gym.signals import interrupt_kept
from baselines.bound.episode import BoundError, EpisodeData, episode_data, replay, start_sequence
from baselines.bound.nlp import BoundSettings, bounds, layout, pack, problem

#: Name under which the bound's results are stored in the reference cache.
NAME = "clairvoyant"
#: The starts, in order: the tuned observer-PI's trajectory, then (with ``multistart``, only
#: when the ones before did not converge) the privileged linearising controller's and the
#: constant coolant's.
STARTS = ("observer_pi", "linearizing", "constant")
#: Relative agreement required between the NLP objective and the env's replay.
REPLAY_TOLERANCE = 1e-3
#: Refinements of the discretisation (each doubling the elements) while the replay disagrees.
MAX_REFINEMENTS = 2
#: A refinement that moves the NLP's optimum by less than this (relative) shows its
#: discretisation converged: a replay gap left then is the env's own integration error on a
#: small ISEC (stress 10000037 and 10000049, ISEC 48 and 15: the same gap, 1.1e-3 and 2.0e-3,
#: with 2 and 4 elements), and the replay, the env's score, is kept up to ENV_TOLERANCE.
DISCRETISATION_TOLERANCE = 1e-4
ENV_TOLERANCE = 1e-2


def _solve(data: EpisodeData, settings: BoundSettings) -> dict[str, Any]:
    """The starts of :data:`STARTS` through IPOPT until one converges; it, replayed.

    The first converged start is kept, not the best of all: on the 26 ``startup`` and
    ``stress`` episodes where all three were solved (the first method's cache), the three
    optima agreed to 4 decimals every time, so the further starts are a fallback.
    """
    cfg = data.config
    prob = problem(cfg.n_steps, cfg.dt, settings)
    ix = layout(settings, cfg.n_steps)
    box = bounds(data, prob)
    starts = []
    best: dict[str, Any] | None = None
    for name in STARTS if settings.multistart else STARTS[:1]:
        u_start = start_sequence(data, name)
        w0, par = pack(data, prob, u_start)
        ts = time.perf_counter()
        # CasADi catches a Ctrl-C inside IPOPT and reports a failed solve (which the cache
        # would keep as unsolved): the solve stops, and the interrupt is raised after it
        with interrupt_kept(hold=False):
            sol = prob.solver(x0=w0, p=par, **box)
            st = prob.solver.stats()
        u = np.asarray(sol["x"]).reshape(-1)[ix["u"] : ix["u"] + cfg.n_steps]
        it = st.get("iterations", {})
        rec = {
            "start": name,
            "start_isec": replay(data, u_start)["isec"],
            "objective": float(sol["f"]),
            "status": st["return_status"],
            "success": bool(st["success"]),
            "iterations": int(st["iter_count"]),
            # the last iterate's primal and dual infeasibility (unscaled), the KKT residuals
            "inf_pr": float(it["inf_pr"][-1]) if it.get("inf_pr") else None,
            "inf_du": float(it["inf_du"][-1]) if it.get("inf_du") else None,
            "wall_s": round(time.perf_counter() - ts, 3),
        }
        starts.append(rec)
        if rec["success"]:
            best = {**rec, "u": u}
            break
    if best is None:
        raise BoundError(
            f"seed {data.seed}: IPOPT converged from no start: "
            + "; ".join(f"{r['start']}: {r['status']}" for r in starts)
        )
    u = np.clip(best["u"], cfg.u_low, cfg.u_high)
    rp = replay(data, u)
    gap = (best["objective"] - rp["isec"]) / rp["isec"]
    return {"best": best, "u": u, "replay": rp, "gap": gap, "starts": starts, "prob": prob}


def solve_episode(data: EpisodeData, settings: BoundSettings | None = None) -> dict[str, Any]:
    """The bound of one episode: ``{"seed", "isec", "coolant", "solver"}`` (see the module doc).

    If the replay disagrees with the NLP beyond :data:`REPLAY_TOLERANCE`, the discretisation is
    refined (twice the elements per interval, up to :data:`MAX_REFINEMENTS` times) and the
    episode solved again, until the replay agrees or a refinement leaves the NLP's optimum
    (:data:`DISCRETISATION_TOLERANCE`): then the gap is the env's and the replay is kept up to
    :data:`ENV_TOLERANCE`.

    Raises:
        BoundError: no start converged, the optimum leaves the safe band in the replay, or the
            replay still disagrees with the NLP after the refinements.
    """
    settings = settings or BoundSettings()
    t0 = time.perf_counter()
    used = settings
    res = _solve(data, used)
    converged = False  # the discretisation, shown by a refinement that left the optimum
    for _ in range(MAX_REFINEMENTS):
        if abs(res["gap"]) <= REPLAY_TOLERANCE:
            break
        coarse = res["best"]["objective"]
        used = dataclasses.replace(used, elements=2 * used.elements)
        res = _solve(data, used)
        fine = res["best"]["objective"]
        converged = abs(fine - coarse) <= DISCRETISATION_TOLERANCE * abs(fine)
        if converged:
            break
    rp, gap, best, prob = res["replay"], res["gap"], res["best"], res["prob"]
    tol = ENV_TOLERANCE if converged else REPLAY_TOLERANCE
    if rp["terminated"] or rp["failed"] or not abs(gap) <= tol:
        raise BoundError(
            f"seed {data.seed}: the replay of the optimum scores {rp['isec']:.6g} against the "
            f"NLP's {best['objective']:.6g} (relative gap {gap:.2e}, terminated "
            f"{rp['terminated']}, failed {rp['failed']}) with {used.elements} element(s) per "
            "interval"
        )
    return {
        "seed": data.seed,
        "isec": rp["isec"],
        "coolant": res["u"].tolist(),
        "solver": {
            "method": f"direct collocation, Radau IIA degree {used.degree}, "
            f"{used.elements} element(s) per interval; IPOPT ({used.linear_solver}), "
            "exact Hessian",
            "status": best["status"],
            "tol": used.tol,
            "iterations": best["iterations"],
            "inf_pr": best["inf_pr"],
            "inf_du": best["inf_du"],
            "objective": best["objective"],
            "replay_rel_gap": gap,
            "elements": used.elements,
            **({"discretisation_converged": True} if converged else {}),
            "start": best["start"],
            "starts": res["starts"],
            "variables": prob.n_w,
            "constraints": prob.n_g,
            "build_s": round(prob.build_s, 3),
            "wall_s": round(time.perf_counter() - t0, 3),
        },
    }


def solve(
    scenario: str | Scenario,
    seeds: Sequence[int],
    split: str = "test",
    settings: BoundSettings | None = None,
    config: EnvConfig | None = None,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """The bound of every seed's episode of ``scenario`` (a family name, file or Scenario).

    Raises:
        ValueError: an unknown scenario or split, or a seed that is not a non-negative integer.
        FileNotFoundError: a scenario file that does not exist.
        alkyl_gym.physics.model.SteadyStateError: a seed whose episode the env cannot start.
        BoundError: see :func:`solve_episode`.
    """
    sc = resolve_scenario(scenario, split)
    checked = []
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise ValueError(f"seeds must be non-negative integers, got {s!r}")
        checked.append(int(s))
    if not checked:
        raise ValueError("need at least one seed")
    from tqdm.auto import tqdm

    out = []
    for s in tqdm(checked, desc=f"bound {sc.name}", unit="episode", disable=not progress):
        out.append(solve_episode(episode_data(sc, s, config), settings))
    return out
