"""The results table of a sweep: one row per trial, best first, with its ``train.py`` command
(``sweep_results.csv`` and ``sweep_results.md``, written by ``agents.sweep.tune``)."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from agents.sweep.space import command_line, trial_argv, trial_hyperparams
from alkyl_gym.util import jsonable

#: What a trial reports at each validation point, and what ASHA minimises: the score train.py
#: selects its best model by (``validation_score``: the mean ISEC by default).
METRIC = "validation_score"
#: The columns of ``sweep_results.csv``.
COLUMNS = (
    "rank",
    "trial",
    "status",
    "best_validation_score",
    "last_validation_score",
    "validations",
    "timesteps",
    "algo",
    "scenario",
    "seed",
    "history",
    "hyperparams",
    "run",
    "command",
)


def result_rows(grid: Any, runs: Path, timesteps: int) -> list[dict[str, Any]]:
    rows = []
    for result in grid:
        config = jsonable(result.config)
        trial_id = trial_id_of(result)
        name = f"trial_{trial_id}"
        history = result.metrics_dataframe
        scores = [] if history is None or METRIC not in history else list(history[METRIC])
        reached = int((result.metrics or {}).get("timesteps", 0))
        if result.error is not None:
            status = f"error: {type(result.error).__name__}"
        elif reached >= timesteps:
            status = "completed"
        else:
            status = f"stopped by ASHA at {reached} steps"
        rows.append(
            {
                "trial": name,
                "status": status,
                "best_validation_score": min(scores) if scores else float("nan"),
                "last_validation_score": scores[-1] if scores else float("nan"),
                "validations": len(scores),
                "timesteps": reached,
                "algo": config["algo"],
                "scenario": config.get("scenario", "nominal"),
                "seed": config.get("seed", 0),
                "history": config.get("history"),
                "hyperparams": json.dumps(trial_hyperparams(config), sort_keys=True),
                "run": str(runs / name),
                "command": command_line(trial_argv(config, runs, name)),
            }
        )
    rows.sort(key=lambda r: (math.isnan(r["best_validation_score"]), r["best_validation_score"]))
    for i, row in enumerate(rows, 1):
        row["rank"] = i
    return rows


def trial_id_of(result: Any) -> str:
    """The Tune trial id of a result (what the trial named its run folder after)."""
    trial_id = (result.metrics or {}).get("trial_id")
    if trial_id:
        return str(trial_id)
    return str(result.config.get("trial_id", Path(result.path).name))


def to_csv(rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(COLUMNS), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: row[c] for c in COLUMNS})
    return buf.getvalue()


def _fmt(x: Any) -> str:
    return f"{x:.1f}" if isinstance(x, float) and math.isfinite(x) else str(x)


def to_markdown(rows: Sequence[dict[str, Any]], space: Path | None = None) -> str:
    stopped = sum(r["status"].startswith("stopped") for r in rows)
    lines = [
        "# Sweep results",
        "",
        f"{len(rows)} trials{f' of `{space}`' if space else ''}, best validation score first "
        f"(the mean ISEC unless the space sets `validation_score`; train split, held-out seeds; "
        f"lower is better); ASHA stopped {stopped}. Each trial's "
        "command reruns it through train.py alone.",
        "",
        "| # | trial | status | best score | last score | validations | algo | scenario | seed | "
        "history | hyperparams |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['rank']} | {r['trial']} | {r['status']} | {_fmt(r['best_validation_score'])} | "
            f"{_fmt(r['last_validation_score'])} | {r['validations']} | {r['algo']} | "
            f"{r['scenario']} | {r['seed']} | {r['history']} | `{r['hyperparams']}` |"
        )
    lines += ["", "## Commands", ""]
    lines += [f"{r['rank']}. `{r['command']}`" for r in rows]
    return "\n".join(lines) + "\n"


def write_tables(rows: Sequence[dict[str, Any]], out: Path, space: Path | None = None) -> None:
    """``sweep_results.csv`` and ``sweep_results.md`` in ``out`` (each written atomically)."""
    for name, text in (
        ("sweep_results.csv", to_csv(rows)),
        ("sweep_results.md", to_markdown(rows, space)),
    ):
        tmp = out / f".{name}.tmp"
        tmp.write_text(text)
        tmp.replace(out / name)
