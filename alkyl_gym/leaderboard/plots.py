"""The leaderboard's figures: trajectory panels per family (T and coolant, several controllers on
one seed, like the paper's Figs. 4–6), ISEC relative to the observer-PI with intervals, and the
performance profile of the normalised score across families.

Figures are built on :class:`matplotlib.figure.Figure` (no pyplot state) and returned as PNG bytes,
so the caller decides where and how (atomically) they are written.
"""

from __future__ import annotations

import io
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from alkyl_gym.physics.operating import COOLANT_BOUNDS
from alkyl_gym.util import require

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from alkyl_gym.leaderboard.record import Leaderboard

#: At most this many controllers overlaid in one trajectory panel (the best by ISEC, plus the
#: ratio base and the paper's tuning, which are always shown).
MAX_TRACES = 6


def _figure(width: float, height: float) -> Figure:
    require("matplotlib", "plots", "the leaderboard's figures", "; or skip them: --no-plots")
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=110)


def _png(fig: Figure) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


#: Distinct colours for up to 20 policies (matplotlib's tab20, dark shades first, then light):
#: the default cycle has 10, and a leaderboard of more policies gave two of them one colour.
_PALETTE = (
    *("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd"),
    *("#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"),
    *("#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5"),
    *("#c49c94", "#f7b6d2", "#c7c7c7", "#dbdb8d", "#9edae5"),
)


def _colors(lb: Leaderboard) -> dict[str, str]:
    """One colour per policy, the same in every figure (distinct for up to 20 policies)."""
    return {pol: _PALETTE[i % len(_PALETTE)] for i, pol in enumerate(lb.meta["policies"])}


def _traced_policies(lb: Leaderboard, scenario: str) -> list[str]:
    ranked = [r["policy"] for r in lb.rows if r["scenario"] == scenario]
    roles = lb.roles
    keep = [roles[r] for r in ("ratio_base", "paper") if roles.get(r) in ranked]
    for p in ranked:
        if len(keep) >= MAX_TRACES:
            break
        if p not in keep:
            keep.append(p)
    return keep


def trajectory_figure(lb: Leaderboard, scenario: str) -> Figure:
    """T and coolant against time for several controllers on the first test seed of ``scenario``."""
    base_name = lb.roles.get("ratio_base", "the ratio base")
    fig = _figure(7.5, 5.5)
    ax_t, ax_u = fig.subplots(2, 1, sharex=True)
    seed = None
    privileged = {r["policy"]: r["privileged"] for r in lb.rows if r["scenario"] == scenario}
    colors = _colors(lb)
    setpoint_drawn = False
    for pol in _traced_policies(lb, scenario):
        ex = lb.examples.get((pol, scenario))
        if ex is None:
            continue
        t = np.asarray(ex["time"]) / 60.0
        seed = int(ex["seed"]) if seed is None and "seed" in ex else seed
        label = f"{pol} †" if privileged.get(pol) else pol
        style = {
            "color": colors.get(pol, "0.5"),
            "lw": 1.8 if pol == base_name else 1.2,
            "ls": "--" if privileged.get(pol) else "-",
            "zorder": 3 if pol == base_name else 2,
        }
        ax_t.plot(t, ex["temperature"], label=label, **style)
        ax_u.step(t, ex["coolant"], where="post", **style)
        if not setpoint_drawn:
            sp = np.asarray(ex["setpoint"])
            ax_t.plot(t, sp, color="k", lw=0.8, ls=":", label="T_ref")
            ax_t.fill_between(t, sp - 1.0, sp + 1.0, color="0.92", lw=0, label="±1 K")
            setpoint_drawn = True
    for bound in COOLANT_BOUNDS:
        ax_u.axhline(bound, color="0.6", lw=0.8)
    ax_t.set_ylabel("reactor T [K]")
    ax_u.set_ylabel("coolant u [K]")
    ax_u.set_xlabel("time [min]")
    ax_t.set_title(f"{scenario} (test), seed {seed}", fontsize=10)
    ax_t.legend(loc="best", fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def isec_ratio_figure(lb: Leaderboard) -> Figure:
    """Mean ISEC / the observer-PI's with 95 % paired intervals, log scale: one panel per family,
    the policies in the same order in every panel."""
    base_name = lb.roles.get("ratio_base", "the ratio base")
    bound_name = lb.roles.get("bound")
    from matplotlib.ticker import FuncFormatter

    scenarios = list(lb.meta["scenarios"])
    policies = [p for p in lb.meta["policies"] if p != base_name]
    privileged = {r["policy"]: r["privileged"] for r in lb.rows}
    labels = [f"{p} †" if privileged.get(p) else p for p in policies]
    # three panels a row (the policies' names only on the first): nine families in three rows,
    # a page's height rather than two and a half, and type that stays legible at page width
    n_cols = min(len(scenarios), 3)
    n_rows = math.ceil(len(scenarios) / n_cols)
    panel_h = 0.7 + 0.2 * max(len(policies), 1)
    fig = _figure(3.0 + 2.4 * n_cols, 0.6 + panel_h * n_rows)
    axes = np.atleast_1d(fig.subplots(n_rows, n_cols, sharex=True, sharey=True, squeeze=False))
    by_key = {(r["policy"], r["scenario"]): r for r in lb.rows}
    colors = _colors(lb)
    for k, ax in enumerate(axes.flat):
        if k >= len(scenarios):
            ax.set_visible(False)
            continue
        scen = scenarios[k]
        for j, pol in enumerate(policies):
            r = by_key.get((pol, scen))
            if r is None or not _finite(r["isec_ratio"]):
                continue
            x = r["isec_ratio"]
            err = [[x - _or(r["isec_ratio_ci_low"], x)], [_or(r["isec_ratio_ci_high"], x) - x]]
            ax.errorbar(
                [x],
                [j],
                xerr=err,
                fmt="s" if privileged.get(pol) else "o",
                ms=4,
                capsize=2,
                color=colors.get(pol, "0.5"),
            )
            share = r.get("headroom_closed")
            if pol != bound_name and share is not None and math.isfinite(share):
                ax.annotate(
                    f"{100 * share:.0f} %" if share > -1.0 else "< −100 %",
                    (x + err[1][0], j),
                    xytext=(3, 0),
                    textcoords="offset points",
                    va="center",
                    fontsize=7,
                    color="0.3",
                )
        ax.axvline(1.0, color="k", lw=1.0)
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
        ax.grid(axis="x", which="both", color="0.9")
        ax.set_title(scen, fontsize=10)
        ax.set_yticks(range(len(policies)), labels, fontsize=9)
        ax.tick_params(axis="x", labelsize=8)
        ax.set_ylim(len(policies) - 0.5, -0.5)
    lim = axes.flat[0].get_xlim()  # shared by every panel
    for k, scen in enumerate(scenarios):
        b = by_key.get((bound_name, scen))
        if b is not None and _finite(b["isec_ratio"]):
            # below the bound no controller can go: the gap to it is the headroom
            axes.flat[k].axvspan(lim[0], b["isec_ratio"], color="0.9", lw=0, zorder=0)
    axes.flat[0].set_xlim(lim)
    has_bound = any(r["policy"] == bound_name for r in lb.rows)
    fig.supxlabel(
        f"mean ISEC / {base_name}'s (1 = as good), 95 % paired bootstrap interval"
        + (
            f"\ngrey: below the bound; labels: share of {base_name}'s headroom "
            "to the bound that a controller closes"
            if has_bound
            else ""
        ),
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def bound_trajectory_figure(
    traces: dict[str, dict[str, np.ndarray]], title: str, bound_label: str = "bound †"
) -> Figure:
    """Controllers' T and coolant beside the optimum on one episode (docs/figures).

    Args:
        traces: ``{label: {"time" [s], "temperature", "setpoint", "coolant" [K]}}``, t = 0
            first; the entry ``bound_label`` is drawn black and dashed.
        title: the panel's title (family and seed).
        bound_label: which entry is the bound.
    """
    fig = _figure(7.5, 5.0)
    ax_t, ax_u = fig.subplots(2, 1, sharex=True)
    first = next(iter(traces.values()))
    t = np.asarray(first["time"]) / 60.0
    sp = np.asarray(first["setpoint"])
    ax_t.plot(t, sp, color="k", lw=0.8, ls=":", label="T_ref")
    ax_t.fill_between(t, sp - 1.0, sp + 1.0, color="0.92", lw=0, label="±1 K")
    for i, (label, tr) in enumerate(traces.items()):
        tt = np.asarray(tr["time"]) / 60.0
        style: dict[str, Any] = (
            {"color": "k", "lw": 1.6, "ls": "--", "zorder": 4}
            if label == bound_label
            else {"color": f"C{i}", "lw": 1.2, "zorder": 3}
        )
        ax_t.plot(tt, tr["temperature"], label=label, **style)
        ax_u.step(tt, tr["coolant"], where="post", **style)
    for b in COOLANT_BOUNDS:
        ax_u.axhline(b, color="0.6", lw=0.8)
    ax_t.set_ylabel("reactor T [K]")
    ax_u.set_ylabel("delivered coolant [K]")
    ax_u.set_xlabel("time [min]")
    ax_t.set_title(title, fontsize=10)
    ax_t.legend(loc="best", fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


#: The performance profile's thresholds τ of the normalised score (0 the observer-PI, 1 the bound).
PROFILE_TAUS = np.linspace(-1.0, 1.05, 206)
#: At most this many policies in the performance profile (the best by IQM, and the ratio base).
MAX_PROFILES = 8


def performance_profile_figure(lb: Leaderboard) -> Figure:
    """The share of episodes whose normalised score exceeds τ, pooled over the families (each
    weighted equally), one curve per policy of the aggregates (Agarwal et al. 2021, Fig. 5);
    the best :data:`MAX_PROFILES` by IQM and the ratio base."""
    base_name = lb.roles.get("ratio_base", "the ratio base")
    from alkyl_gym.aggregates import performance_profile

    agg = lb.aggregates
    fams = agg["families"]
    names = [r["policy"] for r in agg["policies"]]
    shown = names[:MAX_PROFILES] + ([base_name] if base_name in names[MAX_PROFILES:] else [])
    privileged = {r["policy"]: r["privileged"] for r in lb.rows}
    colors = _colors(lb)
    fig = _figure(7.0, 4.2)
    ax = fig.subplots()
    for pol in shown:
        prof = performance_profile([lb.scores[(pol, s)][1] for s in fams], PROFILE_TAUS)
        ax.plot(
            PROFILE_TAUS,
            prof,
            color=colors.get(pol, "0.5"),
            ls="--" if privileged.get(pol) else "-",
            lw=1.4,
            label=f"{pol} †" if privileged.get(pol) else pol,
        )
    ax.axvline(0.0, color="0.6", lw=0.8)
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_xlim(PROFILE_TAUS[0], PROFILE_TAUS[-1])
    ax.set_ylim(0.0, 1.02)
    ax.grid(color="0.9")
    ax.set_xlabel(
        f"normalised score τ (0 = {base_name}, 1 = the bound), per episode",
        fontsize=8,
    )
    ax.set_ylabel("share of episodes scoring above τ", fontsize=8)
    ax.set_title(f"Performance profile over {len(fams)} families", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return fig


def figure_png(fig: Figure) -> bytes:
    """A figure as PNG bytes."""
    return _png(fig)


def _finite(x: Any) -> bool:
    return x is not None and math.isfinite(x) and x > 0


def _or(x: Any, default: float) -> float:
    return float(x) if x is not None and math.isfinite(x) else default


def render_all(lb: Leaderboard) -> dict[str, bytes]:
    """Every figure as ``{file name: PNG bytes}``: ``trajectories_<family>.png``,
    ``isec_ratio.png`` and, with aggregates across families, ``performance_profile.png``."""
    out = {f"trajectories_{s}.png": _png(trajectory_figure(lb, s)) for s in lb.meta["scenarios"]}
    out["isec_ratio.png"] = _png(isec_ratio_figure(lb))
    if lb.aggregates:
        out["performance_profile.png"] = _png(performance_profile_figure(lb))
    return out
