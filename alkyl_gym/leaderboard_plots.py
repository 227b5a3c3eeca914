"""The leaderboard's figures: trajectory panels per family (T and coolant, several controllers on
one seed, like the paper's Figs. 4–6) and ISEC relative to the observer-PI with intervals.

Figures are built on :class:`matplotlib.figure.Figure` (no pyplot state) and returned as PNG bytes,
so the caller decides where and how (atomically) they are written.
"""

from __future__ import annotations

import io
import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from alkyl_gym.leaderboard import Leaderboard

#: At most this many controllers overlaid in one trajectory panel (the best by ISEC, plus the
#: reference and the paper's tuning, which are always shown).
MAX_TRACES = 6
U_BOUNDS = (263.15, 288.15)  # [K] the env's default coolant bounds


def _figure(width: float, height: float) -> Figure:
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=110)


def _png(fig: Figure) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _colors(lb: Leaderboard) -> dict[str, str]:
    """One colour per policy, the same in every figure."""
    return {pol: f"C{i % 10}" for i, pol in enumerate(lb.meta["policies"])}


def _traced_policies(lb: Leaderboard, scenario: str) -> list[str]:
    from alkyl_gym.leaderboard import PAPER, REFERENCE

    ranked = [r["policy"] for r in lb.rows if r["scenario"] == scenario]
    keep = [p for p in (REFERENCE, PAPER) if p in ranked]
    for p in ranked:
        if len(keep) >= MAX_TRACES:
            break
        if p not in keep:
            keep.append(p)
    return keep


def trajectory_figure(lb: Leaderboard, scenario: str) -> Figure:
    """T and coolant against time for several controllers on the first test seed of ``scenario``."""
    fig = _figure(7.5, 5.5)
    ax_t, ax_u = fig.subplots(2, 1, sharex=True)
    seed = lb.meta["seeds"][0]
    privileged = {r["policy"]: r["privileged"] for r in lb.rows if r["scenario"] == scenario}
    colors = _colors(lb)
    setpoint_drawn = False
    for pol in _traced_policies(lb, scenario):
        ex = lb.examples.get((pol, scenario))
        if ex is None:
            continue
        t = np.asarray(ex["time"]) / 60.0
        label = f"{pol} †" if privileged.get(pol) else pol
        style = {
            "color": colors.get(pol, "0.5"),
            "lw": 1.3,
            "ls": "--" if privileged.get(pol) else "-",
        }
        ax_t.plot(t, ex["temperature"], label=label, **style)
        ax_u.step(t, ex["coolant"], where="post", **style)
        if not setpoint_drawn:
            sp = np.asarray(ex["setpoint"])
            ax_t.plot(t, sp, color="k", lw=0.8, ls=":", label="T_ref")
            ax_t.fill_between(t, sp - 1.0, sp + 1.0, color="0.92", lw=0, label="±1 K")
            setpoint_drawn = True
    for bound in U_BOUNDS:
        ax_u.axhline(bound, color="0.6", lw=0.8)
    ax_t.set_ylabel("reactor T [K]")
    ax_u.set_ylabel("coolant u [K]")
    ax_u.set_xlabel("time [min]")
    ax_t.set_title(f"{scenario} (test), seed {seed}", fontsize=10)
    ax_t.legend(loc="best", fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def isec_ratio_figure(lb: Leaderboard) -> Figure:
    """Mean ISEC / the observer-PI's, per family and policy, with 95 % intervals, log scale."""
    from alkyl_gym.leaderboard import REFERENCE

    scenarios = list(lb.meta["scenarios"])
    policies = [p for p in dict.fromkeys(r["policy"] for r in lb.rows) if p != REFERENCE]
    privileged = {r["policy"]: r["privileged"] for r in lb.rows}
    n_pol = max(len(policies), 1)
    fig = _figure(7.5, 1.0 + 0.32 * n_pol * len(scenarios) + 0.4)
    ax = fig.subplots()
    height = 0.8 / n_pol
    by_key = {(r["policy"], r["scenario"]): r for r in lb.rows}
    colors = _colors(lb)
    for j, pol in enumerate(policies):
        ys, xs, lo, hi = [], [], [], []
        for i, scen in enumerate(scenarios):
            r = by_key.get((pol, scen))
            if r is None or not _finite(r["isec_ratio"]):
                continue
            ys.append(i - 0.4 + height * (j + 0.5))
            xs.append(r["isec_ratio"])
            lo.append(r["isec_ratio"] - _or(r["isec_ratio_ci_low"], r["isec_ratio"]))
            hi.append(_or(r["isec_ratio_ci_high"], r["isec_ratio"]) - r["isec_ratio"])
        if not xs:
            continue
        label = f"{pol} †" if privileged.get(pol) else pol
        ax.errorbar(
            xs,
            ys,
            xerr=[lo, hi],
            fmt="s" if privileged.get(pol) else "o",
            ms=4,
            capsize=2,
            color=colors.get(pol, "0.5"),
            label=label,
        )
    ax.axvline(1.0, color="k", lw=1.0, label=f"{REFERENCE} (= 1)")
    ax.set_xscale("log")
    from matplotlib.ticker import FuncFormatter

    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
    ax.set_yticks(range(len(scenarios)), scenarios)
    ax.set_ylim(len(scenarios) - 0.5, -0.5)
    ax.set_xlabel(f"mean ISEC / {REFERENCE}'s (95 % paired bootstrap interval), log scale")
    ax.grid(axis="x", which="both", color="0.9")
    ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    return fig


def _finite(x: Any) -> bool:
    return x is not None and math.isfinite(x) and x > 0


def _or(x: Any, default: float) -> float:
    return float(x) if x is not None and math.isfinite(x) else default


def render_all(lb: Leaderboard) -> dict[str, bytes]:
    """Every figure as ``{file name: PNG bytes}``: ``trajectories_<family>.png``, ``isec_ratio.png``."""
    out = {f"trajectories_{s}.png": _png(trajectory_figure(lb, s)) for s in lb.meta["scenarios"]}
    out["isec_ratio.png"] = _png(isec_ratio_figure(lb))
    return out
