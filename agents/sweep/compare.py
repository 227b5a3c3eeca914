"""The comparison of agent designs: learning curves, a table and the offset test of each run.

``python -m agents.compare RUNS_DIR --figure docs/figures/designs_curves.png`` reads the run
folders ``RUNS_DIR/<design>_s<seed>`` (their ``logs/validation.csv``), draws the validation score
(the mean over the families of the ratio of mean ISECs to the tuned observer-PI's, on the
train split's validation seeds) against env steps and against wall time, mean and range over
the seeds, and prints a markdown table with each design's best score, its wall time and the
offset test of its best model (:func:`offset_test`). Nothing here reads a test seed.
"""

from __future__ import annotations

import argparse
import csv
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from alkyl_gym.evaluation import rollout
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.scenarios import Scenario

#: Sustained upsets that no design was trained on, built here and nowhere in training (they show
#: which designs hold a steady offset): a +35 % propylene step
#: at 900 s on a plant whose heat transfer is 25 % below the model's, and a -4 K feed step.
OFFSET_SCENARIOS: dict[str, dict[str, Any]] = {
    "propylene+35%_gamma-25%": {
        "name": "propylene_step_fouled",
        "initial_temperature": SETPOINT,
        "setpoint": SETPOINT,
        "profiles": [{"type": "step", "target": "x12_in", "t0": 900.0, "amplitude": 0.35}],
        "uncertainty": {"gamma_factor": 0.75},
    },
    "T_in-4K": {
        "name": "feed_temperature_step",
        "initial_temperature": SETPOINT,
        "setpoint": SETPOINT,
        "profiles": [{"type": "step", "target": "T_in", "t0": 900.0, "amplitude": -4.0}],
    },
}
#: The offset is the mean |T - T_ref| over the last 10 minutes of the hour.
OFFSET_WINDOW_S = 600.0


def offset_test(policy: Any) -> dict[str, float]:
    """Mean |T - T_ref| [K] over the last 10 minutes of each :data:`OFFSET_SCENARIOS` episode."""
    out = {}
    for label, spec in OFFSET_SCENARIOS.items():
        r = rollout(policy, Scenario.from_dict(spec), "custom", [1])
        k = round(OFFSET_WINDOW_S / r.dt)
        e = r.traces["temperature"][0, -k:] - r.traces["setpoint"][0, -k:]
        out[label] = float(np.mean(np.abs(e)))
    return out


def read_curves(runs_dir: Path) -> dict[str, dict[int, dict[str, np.ndarray]]]:
    """``{design: {seed: {"steps", "score", "wall", "worst", "labels"}}}`` from
    ``runs_dir/<design>_s<seed>``.

    A run that started from another run's policy (``train.py --init``: a fine-tuned DAgger
    student) carries that run's cost: its steps and wall time are counted on top of the
    student's, and ``labels`` is the student's teacher labels (0 for a run without teacher).
    """
    from agents.files.policy import read_run_config

    out: dict[str, dict[int, dict[str, np.ndarray]]] = {}
    for log in sorted(runs_dir.glob("*_s*/logs/validation.csv")):
        m = re.fullmatch(r"(.+)_s(\d+)", log.parents[1].name)
        if m is None:
            continue
        rows = list(csv.DictReader(log.open()))
        if not rows or "mean_ratio" not in rows[0]:
            continue
        try:
            config = read_run_config(log.parents[1])
        except ValueError:
            config = {}
        init = dict(config.get("init") or {})
        steps0 = wall0 = 0.0
        labels = float(config.get("labels_used", 0))
        if init:
            student = _student_config(init, runs_dir)
            steps0 = float(student.get("num_timesteps") or init.get("from_num_timesteps") or 0)
            wall0 = float(init.get("from_wall_time_s", 0.0))
            labels = float(init.get("from_labels_used", 0))
        worst = [float(r.get("worst_ratio") or "nan") for r in rows]
        out.setdefault(m.group(1), {})[int(m.group(2))] = {
            "steps": steps0 + np.array([int(r["timesteps"]) for r in rows]),
            "score": np.array([float(r["mean_ratio"]) for r in rows]),
            "worst": np.array(worst),
            "wall": wall0 + _cumulative([float(r["wall_s"]) for r in rows]),
            "labels": np.array([labels]),
        }
    return out


def _cumulative(wall: list[float]) -> np.ndarray:
    """A run's wall clock over its validation rows: each ``--resume`` restarts ``wall_s`` at
    zero, so a drop continues from where the previous part ended."""
    out, offset, last = [], 0.0, 0.0
    for w in wall:
        if w < last:
            offset += last
        out.append(offset + w)
        last = w
    return np.array(out)


def _student_config(init: dict[str, Any], runs_dir: Path) -> dict[str, Any]:
    """The config.yml of the run a fine-tuning run started from: beside it in ``runs_dir``
    (a copied comparison), else where it was trained; {} if it is gone."""
    from agents.files.policy import read_run_config

    for folder in (runs_dir / str(init.get("from_name", "")), Path(str(init.get("path", "")))):
        try:
            return read_run_config(folder)
        except (ValueError, OSError):
            continue
    return {}


def plot(
    curves: dict[str, dict[int, dict[str, np.ndarray]]],
    path: Path,
    title: str = "Agent designs, PPO on all nine families' train splits (validation seeds 900000+)",
    logx: bool = False,
    ylim: tuple[float, float] | None = None,
) -> None:
    """Validation score against env steps and wall time, and the worst family's ratio against
    env steps (where a run drifts), mean and range over the seeds."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 4.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3, sharey=True)
    for design, seeds in sorted(curves.items()):
        n = min(len(c["steps"]) for c in seeds.values())
        steps = np.mean([c["steps"][:n] for c in seeds.values()], axis=0)
        wall = np.mean([c["wall"][:n] for c in seeds.values()], axis=0)
        score = np.array([c["score"][:n] for c in seeds.values()])
        label = f"{design} ({len(seeds)} seeds)"
        worst = np.array([c["worst"][:n] for c in seeds.values()])
        for ax, x, y in zip(axes, (steps, wall, steps), (score, score, worst)):
            (line,) = ax.plot(x, y.mean(axis=0), label=label)
            ax.fill_between(x, y.min(axis=0), y.max(axis=0), alpha=0.2, color=line.get_color())
    xlabels = ("env steps", "wall time [s] (runs sharing 2 cores)", "env steps")
    for ax, xlabel in zip(axes, xlabels):
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_xlabel(xlabel)
        ax.set_yscale("log")
        if logx:
            ax.set_xscale("log")
        if ylim is not None:
            ax.set_ylim(*ylim)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("validation: ISEC / observer-PI's on the same seeds")
    axes[0].set_title("mean over the families", fontsize=10)
    axes[1].set_title("mean over the families", fontsize=10)
    axes[2].set_title("the worst family", fontsize=10)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def table(
    runs_dir: Path, curves: dict[str, dict[int, dict[str, np.ndarray]]], offsets: bool = True
) -> str:
    """A markdown table: best and final validation score (mean [min, max] over the seeds), wall
    time, and the offset test of the best models (the worst over the seeds)."""
    from agents.files.policy import load_policy

    lines = [
        "| design | seeds | best validation score | its worst family | final score | teacher "
        "labels | env steps | wall [s] | offset, propylene +35 % γ −25 % [K] | offset, T_in −4 K [K] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for design, seeds in sorted(
        curves.items(), key=lambda kv: np.mean([c["score"].min() for c in kv[1].values()])
    ):
        best = np.array([c["score"].min() for c in seeds.values()])
        worst_at_best = np.array([c["worst"][np.argmin(c["score"])] for c in seeds.values()])
        final = np.array([c["score"][-1] for c in seeds.values()])
        wall = np.mean([c["wall"][-1] for c in seeds.values()])
        steps = np.mean([c["steps"][-1] for c in seeds.values()])
        labels = np.mean([c["labels"][0] for c in seeds.values()])
        tests = (
            [offset_test(load_policy(runs_dir / f"{design}_s{s}", best=True)) for s in seeds]
            if offsets
            else [dict.fromkeys(OFFSET_SCENARIOS, float("nan"))]
        )
        worst = {k: max(o[k] for o in tests) for k in OFFSET_SCENARIOS}
        fmt = lambda v: f"{v.mean():.3f} [{v.min():.3f}, {v.max():.3f}]"  # noqa: E731
        lines.append(
            f"| {design} | {len(seeds)} | {fmt(best)} | {fmt(worst_at_best)} | {fmt(final)} | "
            f"{labels:,.0f} | {steps:,.0f} | {wall:.0f} | "
            + " | ".join(f"{worst[k]:.3f}" for k in OFFSET_SCENARIOS)
            + " |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m agents.compare", description=__doc__.splitlines()[0]
    )
    p.add_argument("runs", type=Path, help="folder of run folders named <design>_s<seed>")
    p.add_argument("--figure", type=Path, default=None, help="write the learning curves here")
    p.add_argument("--no-offsets", action="store_true", help="skip the table's offset tests")
    p.add_argument("--title", default=None, help="the figure's title")
    p.add_argument("--logx", action="store_true", help="log scale for steps and wall time")
    p.add_argument(
        "--ylim",
        type=float,
        nargs=2,
        default=None,
        metavar=("LOW", "HIGH"),
        help="the score axis' range",
    )
    args = p.parse_args(argv)
    curves = read_curves(args.runs)
    if not curves:
        print(
            f"compare: error: no <design>_s<seed> runs with a validation log in {args.runs}",
            file=sys.stderr,
        )
        return 2
    if args.figure is not None:
        ylim = tuple(args.ylim) if args.ylim else None
        plot(
            curves,
            args.figure,
            **({"title": args.title} if args.title else {}),
            logx=args.logx,
            ylim=ylim,
        )
        print(f"wrote {args.figure}")
    print(table(args.runs, curves, offsets=not args.no_offsets))
    return 0


if __name__ == "__main__":
    sys.exit(main())
