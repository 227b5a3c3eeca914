"""Run folders: their provenance (versions, commit), config and command files, and export.

A run folder (``runs/sac_load_s0/``) holds ``config.yml`` (the exact resolved settings, command,
seed, versions, wall time), ``command.txt``, the models and their statistics, ``best/``,
``checkpoints/`` and ``logs/``; :func:`export` copies its model into ``agents/trained/<name>``.
"""

from __future__ import annotations

import csv
import platform
import shutil
from pathlib import Path
from typing import Any

import yaml

from agents.files.policy import (
    BEST_DIR,
    CONFIG_FILE,
    MODEL_FILE,
    VECNORMALIZE_FILE,
    model_files,
    read_run_config,
)
from agents.files.safe_io import SavedModel, has_safe, write_safe
from agents.registry import algo_name
from alkyl_gym import provenance

REPLAY_BUFFER_FILE = "replay_buffer.pkl"
#: What a run's ``validation_score`` selected its best model by, in words (``shipped_model``).
SCORE_NAMES = {
    "isec": "ISEC",
    "ratio": "mean family ratio to the observer-PI",
    "worst": "worst family ratio to the observer-PI",
}


#: The packages a run records the versions of.
PACKAGES = ("alkyl_gym", "stable_baselines3", "sb3_contrib", "torch", "gymnasium", "numpy", "numba")


def versions() -> dict[str, str]:
    """The run's provenance: package versions, the machine, and the commit (with the files that
    differed from it) of the checkout the agents run from."""
    out = {k: str(v) for k, v in provenance.versions(PACKAGES, missing="not installed").items()}
    # the same code and versions need not repeat a run on another machine: torch picks its CPU
    # kernels by the instruction set (sac_mixed's command, rerun here at its own commit, gives
    # 923.194 at the first validation point against its recorded 927.898; agents/README.md)
    out["machine"] = platform.machine()
    try:
        import torch

        out["torch_cpu_capability"] = str(torch.backends.cpu.get_cpu_capability())
    except Exception:
        out["torch_cpu_capability"] = "unknown"
    here = Path(__file__).resolve().parents[1]
    out["commit"] = provenance.git_commit(here) or "unknown"
    # the files that differed from that commit when the run started (others edit this tree)
    modified = provenance.modified_files(here)
    if modified is not None:
        out["modified"] = ", ".join(modified) or "none"
    return out


#: The fields every run's ``config.yml`` holds (online, distilled and offline alike), with
#: their types: the one schema, checked by :func:`write_config` before anything is written.
CONFIG_SCHEMA: dict[str, type | tuple[type, ...]] = {
    "name": str,
    "algo": str,
    "env_id": str,
    "scenario": str,
    "split": str,
    "seed": int,
    "validation_seeds": str,
    "history": int,
    "design": dict,
    "validation_score": str,
    "normalize": dict,
    "hyperparams": dict,
    "command": str,
    "versions": dict,
}


def validation_seeds_record(episodes: int) -> str:
    """What a config says of its validation episodes (the seed plan's ``validation`` block)."""
    from alkyl_gym.scenarios import seed_block

    start = seed_block("validation").start
    return f"train split {start}..{start + int(episodes) - 1}"


def run_config(
    run: Path,
    algo: str,
    scenario: Any,
    seed: int,
    validation_episodes: int,
    command: str | None,
    **fields: Any,
) -> dict[str, Any]:
    """A run's config: the fields every run has (name, algo, env id, scenario, split, seed,
    validation seeds; the command and versions last) around the algorithm's own ``fields``."""
    from alkyl_gym import ENV_ID

    config: dict[str, Any] = {
        "name": run.name,
        "algo": algo,
        "env_id": ENV_ID,
        "scenario": str(scenario),  # a Mixture as its text (nominal,load)
        "split": "train",
        "seed": int(seed),
    }
    training = fields.pop("training_seeds", None)
    if training is not None:
        config["training_seeds"] = training
    config["validation_seeds"] = validation_seeds_record(validation_episodes)
    config.update(fields)
    config["command"] = command or ""
    config["versions"] = versions()
    return config


def check_config(config: dict[str, Any]) -> None:
    """Raises ValueError naming the first field of :data:`CONFIG_SCHEMA` that ``config`` lacks
    or holds with another type."""
    for key, kind in CONFIG_SCHEMA.items():
        if key not in config:
            raise ValueError(f"a run config needs `{key}`; it has {', '.join(config)}")
        value = config[key]
        if isinstance(value, bool) or not isinstance(value, kind):
            raise ValueError(f"a run config's `{key}` must be a {kind}, got {value!r}")


def read_config(run: str | Path) -> dict[str, Any]:
    """A run folder's ``config.yml`` (ValueError saying why ``run`` is not a run)."""
    return read_run_config(run)


def new_run_folder(out: Path, name: str) -> Path:
    """A new folder ``out/name`` (``name_2``, ``name_3``, ... if taken), created."""
    run = out / name
    k = 2
    while run.exists():
        run = out / f"{name}_{k}"
        k += 1
    run.mkdir(parents=True)
    return run


def write_config(run: Path, config: dict[str, Any]) -> None:
    """Check ``config`` against :data:`CONFIG_SCHEMA` and write it as ``run/config.yml``
    (atomically: a reader never sees half a file)."""
    check_config(config)
    tmp = run / (CONFIG_FILE + ".tmp")
    tmp.write_text(yaml.safe_dump(config, sort_keys=False))
    tmp.replace(run / CONFIG_FILE)


def interrupted_run(
    run: Path, config: dict[str, Any], kept: str | None, hint: str = ""
) -> KeyboardInterrupt:
    """The interrupt that ends a run, carrying its one line for ``train.py`` (which prints it
    and exits 130). ``kept`` says what was saved (``"the student after 3 of 5 iterations"``):
    ``config`` then records it as ``interrupted`` and is written again. Without ``kept``
    nothing was learnt, and the run folder is removed: no folder stands as a run without a
    model. ``hint`` ends the line (how to continue the run)."""
    if kept is None:
        shutil.rmtree(run, ignore_errors=True)
        return KeyboardInterrupt(
            f"train.py: interrupted before anything was learnt: {run} removed, nothing kept"
        )
    config["interrupted"] = kept
    write_config(run, config)
    return KeyboardInterrupt(f"{run}: interrupted: {kept} saved{hint}")


def append_command(run: Path, command: str | None) -> None:
    """Append ``command`` (if any) to ``run/command.txt``: one line per train or resume."""
    if command:
        with (run / "command.txt").open("a") as f:
            f.write(command + "\n")


def write_agent(model: str | Path, dest: str | Path, trust: bool = False) -> Path:
    """Load the model at ``model`` (a run folder or model file, as :func:`load_policy` reads
    it) and write it into ``dest`` as ``policy.pt`` + ``policy.json`` (:mod:`agents.files.safe_io`).
    SB3's pickles in another folder ``dest`` (an earlier export's) are removed; converted in
    place, a run keeps them (``train.py --resume`` reads them). ``trust``: the model is a pickle
    you trust."""
    from agents.files.policy import load_policy

    dest = Path(dest)
    source = model_files(model)[1].parent
    policy = load_policy(model, trust=trust)
    # an SB3 algorithm (from a trusted zip) or a SavedModel: either holds its SB3 policy
    loaded = policy.model
    algo = loaded.algo if isinstance(loaded, SavedModel) else algo_name(loaded)
    dest.mkdir(parents=True, exist_ok=True)
    write_safe(loaded.policy, algo, policy.normalizer, dest)
    if dest.resolve() != source.resolve():
        for pickled in (MODEL_FILE, VECNORMALIZE_FILE):
            (dest / pickled).unlink(missing_ok=True)
    return dest


def export(run: str | Path, dest: str | Path, best: bool = True, trust: bool = False) -> Path:
    """Write a run's model (the best one by default) into ``dest`` in the format that runs no
    code when loaded (``policy.pt`` + ``policy.json``, :mod:`agents.files.safe_io`), with its config
    and validation log; SB3's pickles are not copied.

    A run whose folder has only SB3's pickles (an older ``train.py``) is read only with
    ``trust=True`` (loading it runs the code the pickles hold).
    """
    run, dest = Path(run), Path(dest)
    config = read_run_config(run)
    if config.get("offline"):
        # an offline run keeps its actor as actor.pt + policy.json (agents/offline/learn.py): weights
        # and numbers already, copied as they are
        from agents.files.offline_policy import MODEL_FILES

        src = run / BEST_DIR if best and (run / BEST_DIR / MODEL_FILES[0]).is_file() else run
        dest.mkdir(parents=True, exist_ok=True)
        for file in MODEL_FILES:
            shutil.copy2(src / file, dest / file)
    else:
        kept = run / BEST_DIR
        has_best = (kept / MODEL_FILE).is_file() or has_safe(kept)
        src = kept if best and has_best else run
        write_agent(src / MODEL_FILE, dest, trust=trust)
    score = SCORE_NAMES.get(str(config.get("validation_score", "isec")), "score")
    config["shipped_model"] = f"best (lowest validation {score})" if src != run else "final"
    log = run / "logs" / "validation.csv"
    if src != run and log.is_file():
        rows = [r for r in csv.DictReader(log.open()) if r["best"] == "1"]
        # an offline run counts gradient updates, not env steps
        key = "updates" if config.get("offline") else "timesteps"
        if rows:
            config[f"shipped_model_{key}"] = int(rows[-1][key])
    (dest / CONFIG_FILE).write_text(yaml.safe_dump(config, sort_keys=False))
    if (run / "logs" / "validation.csv").is_file():
        shutil.copy2(run / "logs" / "validation.csv", dest / "validation.csv")
    return dest
