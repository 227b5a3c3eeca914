"""The figure of each scenario family's page: one test episode under three controllers.

    python docs/scripts/family_figures.py            # all families -> docs/figures/families/
    python docs/scripts/family_figures.py --families load noisy

For each built-in family, the first test seed of the leaderboard (the first seed of the
NMPC's shipped cache too): what the scenario does to the plant over the episode (its
time-varying parameters and setpoint, and the values it holds fixed), then the reactor temperature
and the delivered coolant under the tuned observer-PI, the NMPC tuned for the family
(``nmpc@family``, its shipped coolant sequence played back through the env, which reproduces its
closed-loop run exactly) and the family's best agent on the shipped leaderboard
(``docs/data/leaderboard/leaderboard.json``). Shipped data only: nothing is trained and no NLP
is solved; a family takes about a second.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:  # the applications (baselines/, agents/) run from the checkout
    sys.path.insert(0, str(ROOT))

LEADERBOARD_JSON = ROOT / "docs" / "data" / "leaderboard" / "leaderboard.json"
OUT = ROOT / "docs" / "figures" / "families"
NMPC_ROW = "nmpc@family"
#: The packed plant parameters a profile can move, by index, and how each is drawn.
SCALARS = ("theta", "T_in", "x12_in", "HX", "beta", "gamma", "Kd", "x_h", "Ha", "kLaV")
LABELS = {
    "theta": "flow θ",
    "T_in": "feed temperature T_in [K]",
    "x12_in": "propylene feed",
    "HX": "acid [HX]",
    "x_h": "isobutane x_h",
}


def best_agents(path: Path = LEADERBOARD_JSON) -> dict[str, str]:
    """Family -> the agent with the lowest mean ISEC on its test split in the shipped leaderboard."""
    rows = json.loads(path.read_text(encoding="utf-8"))["rows"]
    best: dict[str, tuple[float, str]] = {}
    for r in rows:
        if r["kind"] == "agent" and r["isec_mean"] is not None:
            cur = best.get(r["scenario"])
            if cur is None or r["isec_mean"] < cur[0]:
                best[r["scenario"]] = (r["isec_mean"], r["policy"])
    return {fam: name for fam, (_, name) in best.items()}


def run_episode(family: str, agent: str | None) -> dict[str, Any]:
    """The three controllers on the first test seed of ``family``: traces and the episode."""
    import baselines
    from agents import load_policy, shipped_agents
    from alkyl_gym.evaluation import Playback, rollout
    from alkyl_gym.scenarios import episode_from_values, episode_seeds
    from alkyl_gym.vector import AlkylationVectorEnv
    from baselines.cached_rows import leaderboard_episodes

    (seed,) = episode_seeds("test", 1)

    def env() -> AlkylationVectorEnv:
        return AlkylationVectorEnv(num_envs=1, scenario=family, split="test")

    runs: dict[str, Any] = {}
    e = env()
    runs["observer_pi"] = rollout(baselines.make_policy("observer_pi", e), seeds=[seed], env=e)
    cached = leaderboard_episodes(NMPC_ROW, family, [seed])
    e = env()
    runs[NMPC_ROW] = rollout(Playback([cached.coolant[seed]], e.config), seeds=[seed], env=e)
    if agent is not None:
        e = env()
        runs[agent] = rollout(load_policy(shipped_agents()[agent]), seeds=[seed], env=e)
    first = runs["observer_pi"]
    return {
        "seed": seed,
        "runs": runs,
        "episode": episode_from_values(first.scenario_values[0]),
        "values": first.scenario_values[0],
        "initial_temperature": float(first.initial_temperature[0]),
    }


def _fixed_values(values: dict[str, Any], episode: Any) -> str:
    """What the episode holds fixed, one line each (uncertainty, sensor, refrigeration)."""
    lines = []
    u = values.get("uncertainty") or {}
    a = np.asarray(u.get("A_factor", [1.0]), dtype=float)
    if np.any(a != 1.0):
        lines.append(f"A_j × {a.min():.2f}…{a.max():.2f}")
    e = np.asarray(u.get("E_shift", [0.0]), dtype=float)
    if np.any(e != 0.0):
        lines.append(f"E_j {e.min():+.0f}…{e.max():+.0f} J/mol")
    for key, label in (("beta_factor", "β"), ("gamma_factor", "γ"), ("kLaV_factor", "kLaV")):
        if u.get(key, 1.0) != 1.0:
            lines.append(f"{label} × {u[key]:.2f}")
    if values.get("noise_std"):
        lines.append(f"noise σ = {values['noise_std']:.2f} K")
    if episode.delay:
        lines.append(f"delay {episode.delay} samples")
    if episode.lag_tau:
        lines.append(f"refrigeration lag τ = {episode.lag_tau:.0f} s")
    if np.isfinite(episode.rate_limit):
        lines.append(f"rate limit {episode.rate_limit:.2f} K/s")
    return "\n".join(lines)


def figure(family: str, data: dict[str, Any]) -> Any:
    from matplotlib.figure import Figure

    from alkyl_gym.physics.params import P_A

    episode = data["episode"]
    runs = data["runs"]
    first = runs["observer_pi"]
    t_min = first.time / 60.0
    fig = Figure(figsize=(9.5, 7.2), layout="constrained")
    ax_d, ax_t, ax_u = fig.subplots(3, 1, sharex=True, height_ratios=(1.0, 1.6, 1.2))

    # the disturbances: each moving parameter as its offset from t = 0 (relative, or K)
    drawn = False
    if episode.schedule is not None:
        sched = np.asarray(episode.schedule)[:, :P_A]
        for i, name in enumerate(SCALARS):
            col = sched[:, i]
            if np.ptp(col) <= 1e-12 * max(abs(col[0]), 1.0):
                continue
            if name == "T_in":
                ax_d.plot(t_min, col - col[0], label=LABELS[name] + " offset", lw=1.2)
            else:
                label = LABELS.get(name, name) + " [%]"
                ax_d.plot(t_min, 100 * (col / col[0] - 1.0), label=label, lw=1.2)
            drawn = True
    sp = np.asarray(episode.setpoint)
    if np.ptp(sp) > 0:
        ax_d.plot(t_min, sp - sp[0], "k--", label="setpoint offset [K]", lw=1.2)
        drawn = True
    fixed = _fixed_values(data["values"], episode)
    if fixed:
        # in the right margin, beside the coolant, where no trace runs (inside the top panel it
        # covered the steps it sits over: stress's propylene step)
        ax_u.text(
            1.01,
            1.0,
            "held fixed:\n" + fixed,
            transform=ax_u.transAxes,
            ha="left",
            va="top",
            fontsize=8,
            bbox={"boxstyle": "round", "fc": "white", "ec": "0.7"},
        )
    if drawn:
        ax_d.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
        ax_d.axhline(0.0, color="0.8", lw=0.8, zorder=0)
    else:
        quiet = "nothing varies over the episode" if fixed else "no disturbance"
        ax_d.text(0.5, 0.5, quiet, transform=ax_d.transAxes, ha="center", va="center")
    start = f"T0 = {data['initial_temperature']:.1f} K"
    ax_d.set_title(f"{family}/test, seed {data['seed']}: the scenario ({start})", fontsize=10)
    ax_d.set_ylabel("offset")

    colors = {"observer_pi": "C0", NMPC_ROW: "C3"}
    for k, (name, r) in enumerate(runs.items()):
        c = colors.get(name, "C2")
        isec = float(np.nansum(r.traces["isec"][0]))
        ax_t.plot(
            t_min,
            r.traces["temperature"][0],
            color=c,
            lw=1.3,
            label=f"{name} (ISEC {isec:,.0f})",
            zorder=3 - k,
        )
        ax_u.plot(t_min, r.traces["coolant"][0], color=c, lw=1.1, zorder=3 - k)
    ax_t.plot(t_min, first.traces["setpoint"][0], "k--", lw=1.0, label="setpoint")
    sp_trace = first.traces["setpoint"][0]
    ax_t.fill_between(t_min, sp_trace - 1.0, sp_trace + 1.0, color="0.9", zorder=0, label="±1 K")
    ax_t.set_ylabel("reactor T [K]")
    ax_t.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax_u.set_ylabel("coolant [K]")
    ax_u.set_xlabel("time [min]")
    for ax in (ax_d, ax_t, ax_u):
        ax.grid(alpha=0.3)
    return fig


def main(argv: Sequence[str] | None = None) -> int:
    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--families", nargs="+", default=list(SCENARIO_FAMILIES), metavar="FAMILY")
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    unknown = [f for f in args.families if f not in SCENARIO_FAMILIES]
    if unknown:
        p.error(f"unknown families {unknown}; known: {', '.join(SCENARIO_FAMILIES)}")
    agents = best_agents()
    args.out.mkdir(parents=True, exist_ok=True)
    for family in args.families:
        t0 = time.perf_counter()
        data = run_episode(family, agents.get(family))
        path = args.out / f"{family}.png"
        figure(family, data).savefig(path, dpi=110)
        print(f"{path.relative_to(ROOT)}: {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
