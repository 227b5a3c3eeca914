"""Ship a run: ``python -m agents.export runs/sac_load_s0 --name sac_load``.

Writes the run's best model (or ``--final``) with its observation statistics into
``agents/trained/<name>/`` as ``policy.pt`` + ``policy.json`` (weights and numbers: loading them
runs no code, :mod:`agents.files.safe_io`), with its config and validation log, and lists it in
``agents/trained/index.yml``, which :func:`agents.files.shipped.shipped_agents` reads.

``python -m agents.export --convert FOLDER --trust`` writes the same two files beside an SB3
``model.zip`` (a run of an older ``train.py``, an agent from elsewhere that you trust), after
which it loads without ``--trust``. A run folder whose only model is a pickle is read only with
``--trust``: unpickling runs any code the file holds.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from agents.files.policy import load_policy, model_files, read_run_config
from agents.files.runs import export, write_agent
from agents.files.shipped import INDEX_FILE, TRAINED_DIR
from alkyl_gym import yaml_io


def index_entry(name: str, config: dict[str, Any]) -> dict[str, Any]:
    """The index's entry for a shipped run from its ``config.yml``: what it is, how good, and how
    to repeat it (the command, the env version and the code's commit it ran at)."""
    versions = config.get("versions") or {}
    init = dict(config.get("init") or {})
    student = init if init else {f"from_{k}": v for k, v in config.items()}
    wall = config.get("wall_time_s")
    command = config["command"]
    # a resumed run is its first command and each continuation, in order
    for resumed in config.get("resumes") or []:
        if resumed.get("command"):
            command = f"{command} && {resumed['command']}"
    if init:
        # the recipe is two runs: the student's, then the fine-tuning that starts from it
        command = f"{init.get('from_command', '?')} && {command}"
        if wall is not None and init.get("from_wall_time_s") is not None:
            wall = round(float(wall) + float(init["from_wall_time_s"]), 1)
    return {
        "path": name,
        "algo": config["algo"],
        "scenario": config["scenario"],
        "seed": config["seed"],
        "timesteps": config.get("num_timesteps"),
        "model_timesteps": config.get("shipped_model_timesteps", config.get("num_timesteps")),
        "wall_time_s": wall,
        # what validation selected the shipped model by (isec, ratio or worst), and its score
        **{
            key: round(float(config[key]), 2 if key.endswith("isec") else 4)
            for key in ("best_validation_isec", "best_validation_ratio", "best_validation_worst")
            if key in config
        },
        "design": (config.get("design") or {}).get("name", "window"),
        # an offline agent: the datasets it learnt from (no env step in training)
        **(
            {
                "datasets": list(config["datasets"]),
                "updates": config.get("num_updates"),
                "model_updates": config.get("shipped_model_updates", config.get("num_updates")),
            }
            if config.get("offline")
            else {}
        ),
        # a distilled agent (DAgger, or PPO fine-tuning of a DAgger student): its teacher and
        # the teacher labels it cost
        **(
            {
                "teacher": student["from_teacher"],
                "label_budget": student.get("from_label_budget"),
                "labels_used": student.get("from_labels_used"),
                "teacher_wall_s": student.get("from_teacher_wall_s"),
                **({"fine_tuned_from": init.get("from_name")} if init else {}),
            }
            if student.get("from_teacher")
            else {}
        ),
        "command": command,
        # the command repeats the run only at this code: the env's version and the git commit
        # (with the files that differed from it when the run started)
        "env_id": config.get("env_id", "unknown"),
        "commit": versions.get("commit", "unknown"),
        "modified": versions.get("modified", "unknown"),
    }


def ship(
    run: str, name: str, best: bool = True, trained_dir: Path = TRAINED_DIR, trust: bool = False
) -> None:
    """Write ``run`` into ``trained_dir/name`` and list it in ``trained_dir``'s ``index.yml``."""
    dest = export(run, trained_dir / name, best=best, trust=trust)
    load_policy(dest)  # refuse to list what does not load
    config = read_run_config(dest)
    index_file = trained_dir / INDEX_FILE.name
    index = yaml_io.load(index_file.read_text()) if index_file.is_file() else None
    index = index or {"agents": {}}
    index["agents"][name] = index_entry(name, config)
    index_file.write_text(yaml.safe_dump(index, sort_keys=False))
    print(f"shipped {run} as {dest}")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.export", description=__doc__.splitlines()[0])
    p.add_argument("run", help="a run folder written by train.py (with --convert: a model)")
    p.add_argument("--name", help="the agent's name on the leaderboard")
    p.add_argument("--final", action="store_true", help="ship the final model, not the best one")
    p.add_argument(
        "--convert",
        action="store_true",
        help="write policy.pt + policy.json beside the model at RUN (a folder or .zip), in place",
    )
    p.add_argument(
        "--trust",
        action="store_true",
        help="read SB3's pickled model.zip / vecnormalize.pkl: runs any code they hold; only "
        "for files you made or whose source you trust",
    )
    args = p.parse_args(argv)
    if not args.convert and not args.name:
        p.error("--name is required (or --convert)")
    try:
        if args.convert:
            dest = write_agent(args.run, model_files(args.run)[1].parent, trust=args.trust)
            print(f"wrote {dest}/policy.pt and policy.json")
        else:
            ship(args.run, args.name, best=not args.final, trust=args.trust)
    except ValueError as exc:
        print(f"export: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
