"""Validation of the physical challenger's arms: paired intervals on validation seeds only.

``python -m agents.sweep.physical_report --policies challenger runs/physical/nmpc_s0/best ...
--out docs/data/challenger_physical/validation.json`` scores every policy on

- the nine families' train splits at validation seeds (``--start`` 900100 on, ``--episodes``
  per family: beyond the 16 that the runs' ``best/`` was selected on, 900000-900015), and
- held-out plants of ``agents/data/physical_distribution.yaml`` (plant ``k`` drawn from
  ``default_rng([900000 + k])``, its episode at validation seed ``900100 + k``),

each episode's ISEC (with the termination penalty), and reports per family the paired ratio
of mean ISECs to the tuned observer-PI's, to the shipped ``challenger``'s and to the ``nmpc``'s
(built for each env from its declarations), with 95 % paired bootstrap intervals
(:func:`alkyl_gym.metrics.paired_ratio`). ``--gap RUN`` also measures the imitation gap of
RUN's student against its teacher on the held-out plants: the RMS of the student's request
minus the teacher's along the teacher's own trajectories [K], and the closed-loop cost ratio.
No test seed and no ``docs/examples`` file is read.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.env.physical import declared_properties
from agents.imitation.physical import DISTRIBUTION_FILE, draw_plant, load_distribution
from alkyl_gym.env import AlkylationVectorEnv
from alkyl_gym.evaluation import rollout
from alkyl_gym.metrics import paired_ratio
from alkyl_gym.scenarios import SCENARIO_FAMILIES, episode_seeds

#: First validation seed scored here (the runs select ``best/`` on 900000-900015).
START = 900_100
#: Plant ``k`` of the held-out plants is drawn from ``default_rng([PLANT_SEED + k])``.
PLANT_SEED = 900_000
PHYSICAL = "physical"


def ratio_cell(e: Any) -> str:
    """A paired ratio as a table cell: ``value [low, high]`` to three decimals."""
    return f"{e.value:.3f} [{e.ci_low:.3f}, {e.ci_high:.3f}]"


def episode_costs(result: Any) -> np.ndarray:
    tr = result.traces
    return np.nansum(tr["isec"], axis=1) + np.nansum(tr["penalty"], axis=1)


_LOADED: dict[str, Any] = {}


def policy_for(name: str, env: AlkylationVectorEnv) -> Any:
    """A policy by name (a baseline, built for ``env``; a shipped agent) or run folder (loaded
    once; rollout configures it for each env)."""
    from agents.files.policy import load_policy
    from agents.files.shipped import shipped_agents
    from baselines.registry import POLICIES, make_policy

    if name in POLICIES:
        return make_policy(name, env)
    if name not in _LOADED:
        shipped = shipped_agents()
        _LOADED[name] = load_policy(shipped[name] if name in shipped else name)
    return _LOADED[name]


def held_out_plants(n: int, distribution: str | Path = DISTRIBUTION_FILE) -> list[Any]:
    """The ``n`` held-out plants (startable at their validation seed)."""
    from alkyl_gym.physics.model import SteadyStateError

    dist = load_distribution(distribution)
    plants = []
    for k in range(n):
        for attempt in range(20):
            plant = draw_plant(dist, np.random.default_rng([PLANT_SEED + k, attempt]), f"held{k}")
            try:
                AlkylationVectorEnv(num_envs=1, scenario=plant).reset(seed=[START + k])
            except SteadyStateError:
                continue
            plants.append(plant)
            break
    return plants


def score(name: str, episodes: int, plants: list[Any]) -> dict[str, list[float]]:
    """Per-episode costs of policy ``name``: each family's, and the held-out plants'."""
    out: dict[str, list[float]] = {}
    seeds = episode_seeds("train", episodes, start=START)
    for family in SCENARIO_FAMILIES:
        env = AlkylationVectorEnv(num_envs=len(seeds), scenario=family, split="train")
        out[family] = episode_costs(rollout(policy_for(name, env), seeds=seeds, env=env)).tolist()
        env.close()
    costs = []
    for k, plant in enumerate(plants):
        env = AlkylationVectorEnv(num_envs=1, scenario=plant)
        costs.append(
            float(episode_costs(rollout(policy_for(name, env), seeds=[START + k], env=env))[0])
        )
        env.close()
    out[PHYSICAL] = costs
    return out


def imitation_gap(run: str, teacher: str, plants: list[Any]) -> dict[str, Any]:
    """The student against its teacher on the teacher's own state distribution: on each of
    ``plants`` the teacher drives (its request through the design, clipped to the design's
    range, as in DAgger's first iteration), and at every state the student's action is
    compared with the label. Per plant: the RMS of (student − label) [K] and of (student −
    the teacher's unclipped request) [K], the share of clipped labels, and the declarations."""
    from agents.env.designs import design_action
    from agents.files.policy import load_policy
    from baselines.registry import POLICIES, make_policy

    student = load_policy(run)
    rows = []
    for k, plant in enumerate(plants):
        env = AlkylationVectorEnv(num_envs=1, scenario=plant)
        t = make_policy(teacher, env)
        design = student.for_env(env).design
        scale = float(getattr(design, "scale", 1.0))
        obs, info = env.reset(seed=[START + k])
        ts, dstate = None, design.init_state(1)
        fit, full, clipped = [], [], 0
        for step in range(env.config.n_steps):
            fresh = np.full(1, step == 0)
            feats = design.observe(dstate, obs, fresh)
            if student.normalizer is not None:
                feats = student.normalizer.normalize_obs(feats)
            a_s, _ = student.model.predict(feats.astype(np.float32), deterministic=True)
            a_s = np.clip(np.asarray(a_s, dtype=np.float64).reshape(1, 1), -1.0, 1.0)
            if POLICIES[teacher].privileged:
                u, ts = t.predict(obs, ts, fresh, True, info=info)
            else:
                u, ts = t.predict(obs, ts, fresh, True)
            raw = design_action(design, dstate, np.asarray(u).reshape(1, 1))
            label = np.clip(raw, -1.0, 1.0)
            clipped += int(np.abs(raw[0, 0]) > 1.0)
            fit.append(scale * float(a_s[0, 0] - label[0, 0]))
            full.append(scale * float(a_s[0, 0] - raw[0, 0]))
            obs, _, term, trunc, info = env.step(design.act(dstate, label))
            if (term | trunc).any():
                break
        env.close()
        rows.append(
            {
                "plant": k,
                "rms_K": float(np.sqrt(np.mean(np.square(fit)))),
                "rms_unclipped_K": float(np.sqrt(np.mean(np.square(full)))),
                "clipped": clipped / len(fit),
                **declared_properties(plant),
            }
        )
    return {
        "teacher": teacher,
        "plants": rows,
        "rms_K": float(np.sqrt(np.mean([r["rms_K"] ** 2 for r in rows]))),
        "rms_unclipped_K": float(np.sqrt(np.mean([r["rms_unclipped_K"] ** 2 for r in rows]))),
    }


def timing(run: str, family: str = "delayed", steps: int = 360) -> dict[str, float]:
    """Per-step ``predict`` time [ms] of RUN's student and of the ``nmpc`` in this process, on
    one env of ``family`` (the env's own step not counted), each driving its own episode."""
    from agents.files.policy import load_policy
    from alkyl_gym.util import pin_threads
    from baselines.registry import make_policy

    # one thread each, as in training: torch's default thread pool on a shared two-core
    # machine spends ~3 ms per tiny matrix product waiting for its threads
    pin_threads(1, 1)
    out = {}
    for name in ("student", "nmpc"):
        env = AlkylationVectorEnv(num_envs=1, scenario=family, split="train")
        policy = load_policy(run).for_env(env) if name == "student" else make_policy("nmpc", env)
        obs, _ = env.reset(seed=[START])
        state, spent = None, 0.0
        for t in range(steps):
            t0 = time.perf_counter()
            action, state = policy.predict(obs, state, np.full(1, t == 0))
            spent += time.perf_counter() - t0
            obs, *_ = env.step(action)
        env.close()
        out[f"{name}_ms"] = 1e3 * spent / steps
    out["ratio"] = out["student_ms"] / out["nmpc_ms"]
    return out


#: The held-out plants grouped by what they declare (name -> test on the declarations).
GROUPS: dict[str, Any] = {
    "delay 0-2": lambda d: d["delay"] <= 2,
    "delay 3-5": lambda d: 3 <= d["delay"] <= 5,
    "delay 6-8": lambda d: d["delay"] >= 6,
    "lag < 60 s": lambda d: d["lag_tau"] < 60.0,
    "lag >= 60 s": lambda d: d["lag_tau"] >= 60.0,
    "rate limit": lambda d: d["rate_limit"] is not None,
    "no rate limit": lambda d: d["rate_limit"] is None,
    "noise < 0.15 K": lambda d: d["noise_std"] < 0.15,
    "noise >= 0.15 K": lambda d: d["noise_std"] >= 0.15,
}


def breakdown(
    costs: dict[str, dict[str, list[float]]], plants: list[Any], ref: str = "nmpc"
) -> str:
    """Markdown: each policy's paired ratio to ``ref`` on the held-out plants, by declaration."""
    declared = [declared_properties(p) for p in plants]
    names = [n for n in costs if n != ref]
    lines = [
        "| plants | n | " + " | ".join(f"{_short(n)} × {ref}" for n in names) + " |",
        "|" + "---|" * (2 + len(names)),
    ]
    for group, test in GROUPS.items():
        mask = np.array([bool(test(d)) for d in declared])
        cells = []
        for n in names:
            if not mask.any():
                cells.append("–")  # no held-out plant declares this
                continue
            e = paired_ratio(
                np.array(costs[n][PHYSICAL])[mask], np.array(costs[ref][PHYSICAL])[mask]
            )
            cells.append(ratio_cell(e))
        lines.append(f"| {group} | {int(mask.sum())} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table(costs: dict[str, dict[str, list[float]]], names: list[str]) -> str:
    """Markdown: each policy's ratio [95 % CI] to the observer-PI, the challenger, the nmpc."""
    refs = [r for r in ("observer_pi", "challenger", "nmpc") if r in costs]
    head = "| policy | scenario | " + " | ".join(f"× {r}" for r in refs) + " |"
    lines = [head, "|" + "---|" * (2 + len(refs))]
    for name in names:
        for sc in [*SCENARIO_FAMILIES, PHYSICAL]:
            cells = []
            for ref in refs:
                if ref == name:
                    cells.append("1")
                    continue
                e = paired_ratio(np.array(costs[name][sc]), np.array(costs[ref][sc]))
                cells.append(ratio_cell(e))
            lines.append(f"| {name} | {sc} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _short(name: str) -> str:
    return name.removeprefix("runs/physical/").removesuffix("/best")


def per_family(costs: dict[str, dict[str, list[float]]], ref: str, names: list[str]) -> str:
    """Markdown: families (and the held-out plants) down, ``names`` across, × ``ref``."""
    lines = [
        "| family | " + " | ".join(f"{_short(n)} × {ref}" for n in names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for sc in [*SCENARIO_FAMILIES, PHYSICAL]:
        cells = []
        for n in names:
            e = paired_ratio(np.array(costs[n][sc]), np.array(costs[ref][sc]))
            cells.append(ratio_cell(e))
        lines.append(f"| {sc} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def summary(costs: dict[str, dict[str, list[float]]]) -> str:
    """Markdown, one row per policy: the mean over the families of the ratio to the
    observer-PI, the worst family, on how many families the whole 95 % interval against the
    challenger and against the nmpc lies below 1, and the held-out plants' ratios."""
    fams = list(SCENARIO_FAMILIES)
    lines = [
        "| policy | mean over families × observer_pi | worst family | families below "
        "challenger | families below nmpc | held-out plants × observer_pi | × challenger "
        "| × nmpc |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def ratio(n: str, ref: str, sc: str) -> Any:
        return paired_ratio(np.array(costs[n][sc]), np.array(costs[ref][sc]))

    for n in costs:
        r = {f: ratio(n, "observer_pi", f).value for f in fams}
        worst = max(fams, key=lambda f: r[f])
        wins = [
            "–"
            if ref == n or ref not in costs
            else str(sum(ratio(n, ref, f).ci_high < 1 for f in fams))
            for ref in ("challenger", "nmpc")
        ]
        plant = [
            "–" if ref == n or ref not in costs else ratio_cell(ratio(n, ref, PHYSICAL))
            for ref in ("observer_pi", "challenger", "nmpc")
        ]
        lines.append(
            f"| {_short(n)} | {np.mean(list(r.values())):.3f} | {worst} {r[worst]:.3f} "
            f"| {' | '.join(wins)} | {' | '.join(plant)} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policies", nargs="*", default=[])
    p.add_argument(
        "--tables", action="store_true", help="print the tables of the page from --out (no scoring)"
    )
    p.add_argument("--episodes", type=int, default=32, help="per family (default: %(default)s)")
    p.add_argument("--plants", type=int, default=48, help="held-out plants (default: %(default)s)")
    p.add_argument("--out", type=Path, required=True, help="JSON of per-episode costs (merged)")
    p.add_argument("--gap", nargs=2, action="append", default=[], metavar=("RUN", "TEACHER"))
    p.add_argument(
        "--timing",
        nargs="*",
        default=[],
        metavar="RUN",
        help="time RUN's student against the nmpc, per step, in this process",
    )
    args = p.parse_args(argv)
    from alkyl_gym.util import pin_threads

    pin_threads(1, 1)  # one core of the shared two, as training runs
    data: dict[str, Any] = json.loads(args.out.read_text()) if args.out.is_file() else {}
    if args.tables:
        costs = data["costs"]
        arms = [n for n in costs if n not in ("observer_pi", "nmpc", "challenger")]
        print(
            summary(costs),
            per_family(costs, "observer_pi", ["challenger", *arms, "nmpc"]),
            per_family(costs, "nmpc", ["challenger", *arms]),
            per_family(costs, "challenger", arms),
            breakdown(costs, held_out_plants(args.plants)),
            sep="\n\n",
        )
        return
    data.setdefault("costs", {})
    data.setdefault("wall_s", {})
    data["seeds"] = {
        "families": f"train split {START}..{START + args.episodes - 1}",
        "plants": f"plant k from default_rng([{PLANT_SEED} + k, attempt]), "
        f"episode seed {START} + k, k < {args.plants}",
    }
    plants = held_out_plants(args.plants)
    for name in args.policies:
        t0 = time.perf_counter()
        data["costs"][name] = score(name, args.episodes, plants)
        data["wall_s"][name] = round(time.perf_counter() - t0, 1)
        print(f"{name}: {data['wall_s'][name]} s", flush=True)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(data, indent=1) + "\n")
    for run, teacher in args.gap:
        data.setdefault("gap", {})[run] = imitation_gap(run, teacher, plants)
        print(f"gap {run}: {data['gap'][run]['rms_K']:.3f} K", flush=True)
        args.out.write_text(json.dumps(data, indent=1) + "\n")
    for run in args.timing:
        data.setdefault("timing", {})[run] = timing(run)
        print(f"timing {run}: {data['timing'][run]}", flush=True)
        args.out.write_text(json.dumps(data, indent=1) + "\n")
    print(table(data["costs"], list(data["costs"])))
    if "nmpc" in data["costs"]:
        print(breakdown(data["costs"], plants))


if __name__ == "__main__":
    main()
