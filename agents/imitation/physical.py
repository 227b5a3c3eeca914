"""The challenger on a declared physical distribution: DAgger over plants drawn from it.

The policy's design is ``physical`` (:mod:`agents.env.physical`: the estimator's features with
its filter configured from each env's declared properties, as the ``nmpc`` configures its own;
the feature vector is listed there).

**The training distribution** is ``agents/data/physical_distribution.yaml``: a ``plant``
level (each training plant's datasheet: declared delay, lag, rate limit and noise ranges) that
:func:`draw_plant` draws into one :class:`~alkyl_gym.scenarios.Scenario`, over a ``scenario``
level in the scenario schema (disturbances, setpoint moves, kinetics) that the env draws per
episode. :func:`train_physical` runs DAgger (:mod:`agents.imitation.dagger`'s pieces) over fresh plants
every iteration, the teacher built for each plant's env (``nmpc``: it reads what the student
reads; ``nmpc_oracle``: it reads the truth).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from stable_baselines3.common.logger import configure
from stable_baselines3.common.running_mean_std import RunningMeanStd

from agents.env.designs import make_design
from agents.env.physical import DELAY_SCALE, LAG_SCALE, declared_properties
from agents.online.hyperparams import SEED_STRIDE, VALIDATION_SEED_START, TrainingError, best_key
from alkyl_gym import ENV_ID, yaml_io
from alkyl_gym.env import EnvConfig
from alkyl_gym.scenarios import Scenario
from alkyl_gym.scenarios.distributions import as_dist
from alkyl_gym.util import jsonable, pin_threads

#: The declared training distribution (written before any held-out score; see its comments).
DISTRIBUTION_FILE = Path(__file__).resolve().parents[1] / "data" / "physical_distribution.yaml"
#: The validation families: their train splits at seeds 900000+ (never a test seed).
VALIDATION_FAMILIES = "nominal,load,uncertain,noisy,delayed,cascade,startup,stress,shifted"
#: Plant draws tried per sub-env before a run gives up (a draw whose start has no steady state).
MAX_DRAWS = 20


# --- the distribution ----------------------------------------------------------------------
def load_distribution(path: str | Path = DISTRIBUTION_FILE) -> dict[str, Any]:
    """The distribution file's ``plant`` and ``scenario`` levels, checked (a ValueError names
    the field)."""
    spec = yaml_io.load(Path(path).read_text()) or {}
    if not isinstance(spec, dict) or set(spec) - {"name", "description", "plant", "scenario"}:
        raise ValueError(f"{path}: expected the keys name, description, plant, scenario")
    plant = dict(spec.get("plant") or {})
    need = {
        "delay_low",
        "delay_width",
        "lag_low",
        "lag_width",
        "rate_limit_none",
        "rate_limit_low",
        "rate_limit_ratio",
        "noise_std",
    }
    if set(plant) != need:
        raise ValueError(
            f"{path}: `plant` must hold exactly {sorted(need)}; missing "
            f"{sorted(need - set(plant))}, unknown {sorted(set(plant) - need)}"
        )
    share = plant["rate_limit_none"]
    if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0 <= share <= 1:
        raise ValueError(f"{path}: `plant.rate_limit_none` must be in [0, 1], got {share!r}")
    out: dict[str, Any] = {
        k: as_dist(v, f"plant.{k}") for k, v in plant.items() if k != "rate_limit_none"
    }
    out["rate_limit_none"] = float(share)
    template = dict(spec.get("scenario") or {})
    for key in ("delay", "lag_tau", "rate_limit", "noise_std"):
        if key in template:
            raise ValueError(f"{path}: `scenario.{key}` is declared per plant (`plant`)")
    Scenario.from_dict({"name": "physical", **template})  # refuse a bad template up front
    return {"name": str(spec.get("name", "physical")), "plant": out, "scenario": template}


def draw_plant(dist: dict[str, Any], rng: np.random.Generator, name: str = "plant") -> Scenario:
    """One training plant: its declared ranges drawn from ``dist["plant"]``, over the
    ``scenario`` template (drawn per episode by the env)."""
    p = dist["plant"]
    d_lo = int(p["delay_low"].sample(rng))
    d_hi = min(int(DELAY_SCALE), d_lo + int(p["delay_width"].sample(rng)))
    l_lo = float(p["lag_low"].sample(rng))
    l_hi = min(LAG_SCALE, l_lo + float(p["lag_width"].sample(rng)))
    rate: dict[str, list[float]] | None = None
    if rng.random() >= p["rate_limit_none"]:
        r_lo = float(p["rate_limit_low"].sample(rng))
        rate = {"uniform": [r_lo, r_lo * float(p["rate_limit_ratio"].sample(rng))]}
    spec = {
        **dist["scenario"],
        "name": name,
        "delay": {"randint": [d_lo, d_hi]},
        "lag_tau": {"uniform": [l_lo, l_hi]},
        "rate_limit": rate,
        "noise_std": float(p["noise_std"].sample(rng)),
    }
    return Scenario.from_dict(spec)


def is_distribution(scenario: Any) -> bool:
    """Whether ``train.py --scenario`` names a plant distribution (a YAML with a ``plant``
    level) rather than a scenario."""
    if not isinstance(scenario, (str, Path)) or not str(scenario).endswith((".yaml", ".yml")):
        return False
    from alkyl_gym.scenarios.spec import MAX_FILE_BYTES

    path = Path(scenario)
    if not path.is_file():
        return False
    # a peek at most as long as a scenario file may be: a file too long, not text or not
    # YAML is no distribution, and the scenario loader refuses it in one line
    with path.open("rb") as f:
        data = f.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        return False
    try:
        spec = yaml_io.load(data.decode("utf-8"), str(path))
    except (ValueError, UnicodeDecodeError):
        return False
    return isinstance(spec, dict) and "plant" in spec


# --- DAgger over the distribution ----------------------------------------------------------
#: Defaults of :func:`train_physical` (``--hyperparams key=value`` overrides any of them).
DEFAULTS: dict[str, Any] = {
    "teacher": "nmpc",  # built for every plant's env; nmpc_oracle reads the truth
    # a teacher per plant: nmpc_oracle on plants that declare at most this delay [samples]
    # (where the truth it reads is nearly what the student's filter can estimate), `teacher`
    # on the others; -1: `teacher` everywhere
    "oracle_max_delay": -1,
    "labels": 64_800,
    "n_envs": 9,  # plants per iteration, one env each
    "beta": 1.0,
    "beta_decay": 0.0,
    "n_updates": 500,
    "batch_size": 256,
    "learning_rate": 1e-3,
    "design": "physical",
    "design_kwargs": {"scale": 5.0},
    "history": 8,
    "eval_every": 2,
    "eval_episodes": 16,
    "validation_score": "ratio",
    "validation": VALIDATION_FAMILIES,
    "resume": False,  # continue the run folder `out/name` from its last iteration
    "torch_threads": 1,
    "numba_threads": 1,
}
CHECKPOINT = "checkpoint"


def _plants(
    dist: dict[str, Any],
    seed: int,
    it: int,
    n: int,
    design: Any,
    teacher: str,
    oracle_max_delay: int = -1,
) -> tuple[list[Any], list[list[int]], list[dict[str, Any]]]:
    """Iteration ``it``'s parts: ``n`` plants, one env each, with the design and the teacher
    built for each; the episode seeds; the plants' declarations (for the log)."""
    from agents.imitation.dagger import TaughtPart
    from alkyl_gym.physics.model import SteadyStateError

    parts, seeds, record = [], [], []
    for k in range(n):
        episode_seed = seed * SEED_STRIDE + it * n + k
        for attempt in range(MAX_DRAWS):
            rng = np.random.default_rng([seed, it, k, attempt])
            plant = draw_plant(dist, rng, name=f"plant{it}_{k}")
            delay = int(declared_properties(plant)["delay"])
            chosen = "nmpc_oracle" if delay <= oracle_max_delay else teacher
            part = TaughtPart(plant, 1, make_design(design.describe()), chosen)
            try:
                part.env.reset(seed=[episode_seed])
            except SteadyStateError:
                part.env.close()
                continue
            # the physical design is configured from the plant's declarations; any other
            # (the ablation: `estimator`, its filter fixed at training time) is copied as it is
            configure = getattr(design, "for_env", None)
            part.design = configure(part.env) if callable(configure) else part.design
            parts.append(part)
            seeds.append([episode_seed])
            record.append({"plant": plant.name, "teacher": chosen, **declared_properties(part.env)})
            break
        else:
            raise TrainingError(f"no startable plant in {MAX_DRAWS} draws (iteration {it})")
    return parts, seeds, record


def _set_statistics(vn: Any, X: np.ndarray) -> None:
    """The aggregate's statistics into the student's input normalisation (VecNormalize's
    numbers, as :func:`agents.imitation.dagger.train_dagger` sets them)."""
    rms = cast(RunningMeanStd, vn.obs_rms)
    rms.mean = X.mean(axis=0).astype(np.float64)
    rms.var = X.var(axis=0).astype(np.float64)
    rms.count = float(len(X))


def train_physical(
    distribution: str | Path = DISTRIBUTION_FILE,
    seed: int = 0,
    out: str | Path = "runs",
    name: str | None = None,
    hyperparams: dict[str, Any] | None = None,
    verbose: int = 1,
    command: str | None = None,
) -> Path:
    """DAgger over fresh plants from ``distribution`` each iteration; returns the run folder.

    The run folder is :func:`agents.imitation.dagger.train_dagger`'s (``config.yml``, ``logs/``,
    ``policy.pt`` + ``policy.json``, ``best/``) plus ``logs/plants.jsonl`` (every plant's
    declarations) and ``checkpoint/`` (the aggregate and the optimiser after the last
    iteration: ``resume=true`` continues from it, also with a larger label budget).
    """
    from agents.env.callbacks import ValidationCallback, save_model
    from agents.files.runs import append_command, new_run_folder, versions, write_config
    from agents.imitation.dagger import dagger_rollout, fit_student, student_model

    hp = {**DEFAULTS, **dict(hyperparams or {})}
    unknown = sorted(set(hp) - set(DEFAULTS))
    if unknown:
        raise TrainingError(
            f"the physical DAgger does not take {unknown}; its settings: {', '.join(DEFAULTS)}"
        )
    from agents.imitation.dagger import check_settings

    check_settings(
        {k: v for k, v in hp.items() if k not in ("validation", "resume", "oracle_max_delay")}
    )
    omd = hp["oracle_max_delay"]
    if isinstance(omd, bool) or not isinstance(omd, int) or omd < -1:
        raise TrainingError(f"`oracle_max_delay` must be an integer >= -1, got {omd!r}")
    if isinstance(seed, bool) or not 0 <= seed < VALIDATION_SEED_START // SEED_STRIDE:
        raise TrainingError(
            f"`seed` must be an integer in 0..{VALIDATION_SEED_START // SEED_STRIDE - 1}, got {seed!r}"
        )
    dist = load_distribution(distribution)
    n_envs = int(hp["n_envs"])
    pin_threads(int(hp["numba_threads"]), int(hp["torch_threads"]))
    torch.manual_seed(seed)
    design = make_design(
        {"name": hp["design"], **dict(hp["design_kwargs"] or {})}, history=int(hp["history"])
    )
    n_steps = EnvConfig().n_steps
    iterations = math.ceil(int(hp["labels"]) / (n_envs * n_steps))
    if iterations * n_envs > SEED_STRIDE:
        raise TrainingError(
            f"{iterations} iterations x {n_envs} plants pass the {SEED_STRIDE} "
            "training seeds of a run"
        )
    model = student_model("nominal", design, seed, n_envs)
    vn = model.get_vec_normalize_env()
    assert vn is not None
    label = name or f"dagger_physical_{hp['teacher']}_s{seed}"
    run = Path(out) / label
    ckpt = run / CHECKPOINT
    resume = bool(hp["resume"]) and (ckpt / "state.json").is_file()
    if not resume:
        run = new_run_folder(Path(out), label)
        ckpt = run / CHECKPOINT
    config: dict[str, Any] = {
        "name": run.name,
        "algo": "dagger",
        "student": "ppo",
        "env_id": ENV_ID,
        "scenario": str(distribution),
        "split": "train",
        "seed": int(seed),
        "training_seeds": f"{seed * SEED_STRIDE}..{seed * SEED_STRIDE + iterations * n_envs - 1} (iteration i: {n_envs} plants, episode seeds from {seed * SEED_STRIDE} + {n_envs} i; plant k of iteration i drawn from default_rng([seed, i, k, attempt]))",
        "validation_seeds": f"train split {VALIDATION_SEED_START}..{VALIDATION_SEED_START + int(hp['eval_episodes']) - 1} of {hp['validation']}",
        "history": int(hp["history"]),
        "design": jsonable(design.describe()),
        "teacher": hp["teacher"],
        "label_budget": int(hp["labels"]),
        "validation_score": hp["validation_score"],
        "normalize": {"norm_obs": True, "norm_reward": False},
        "hyperparams": jsonable(hp),
        "command": command or "",
        "versions": versions(),
    }
    write_config(run, config)
    append_command(run, command)
    progress = run / "logs" / "progress.csv"
    if resume and progress.is_file():
        # SB3's CSV logger starts its file afresh: the rows so far move to progress_<k>.csv
        k = 1 + len(list(progress.parent.glob("progress_*.csv")))
        progress.replace(progress.parent / f"progress_{k}.csv")
    logger = configure(str(run / "logs"), ["csv"])
    model.set_logger(logger)
    validation = ValidationCallback(
        run, str(hp["validation"]), {**hp, "eval_freq": 0}, design=design
    )
    validation.verbose = verbose
    validation.init_callback(model)
    optimizer = torch.optim.Adam(model.policy.parameters(), lr=float(hp["learning_rate"]))
    X_all: list[np.ndarray] = []
    Y_all: list[np.ndarray] = []
    counts = {"it": 0, "used": 0, "steps": 0, "clipped": 0, "teacher_s": 0.0, "wall_s": 0.0}
    if resume:
        state = json.loads((ckpt / "state.json").read_text())
        counts.update(state["counts"])
        validation.best = float(state["best"])
        data = np.load(ckpt / "aggregate.npz")
        X_all, Y_all = [data["X"]], [data["Y"]]
        _set_statistics(vn, data["X"])  # the next rollout's student reads them
        model.policy.load_state_dict(torch.load(ckpt / "policy.pt", weights_only=True))
        optimizer.load_state_dict(torch.load(ckpt / "optimizer.pt", weights_only=True))
        if verbose:
            print(f"resuming {run} at iteration {counts['it']}")
    t0 = time.perf_counter() - float(counts["wall_s"])
    plants_log = run / "logs" / "plants.jsonl"
    for it in range(int(counts["it"]), iterations):
        beta = float(hp["beta"]) * float(hp["beta_decay"]) ** it if it else float(hp["beta"])
        parts, seeds, record = _plants(
            dist, seed, it, n_envs, design, str(hp["teacher"]), int(hp["oracle_max_delay"])
        )
        with plants_log.open("a") as fh:
            for row in record:
                fh.write(json.dumps({"iteration": it, **jsonable(row)}) + "\n")
        X, Y, st = dagger_rollout(
            parts, model, vn, beta, np.random.default_rng([seed, 2, it]), seeds
        )
        for part in parts:
            part.env.close()
        X_all.append(X)
        Y_all.append(Y)
        counts["used"] += int(st["labels"])
        counts["steps"] += int(st["kept"])
        counts["clipped"] += int(st["clipped"])
        counts["teacher_s"] += float(st["teacher_s"])
        Xa, Ya = np.concatenate(X_all), np.concatenate(Y_all)
        X_all, Y_all = [Xa], [Ya]
        _set_statistics(vn, Xa)
        Xn = np.asarray(vn.normalize_obs(Xa), dtype=np.float32)
        loss = fit_student(model, optimizer, Xn, Ya, hp, np.random.default_rng([seed, 1, it]))
        steps = int(counts["steps"])
        model.num_timesteps = steps
        wall = time.perf_counter() - t0
        for key, value in (
            ("dagger/iteration", it),
            ("dagger/beta", beta),
            ("dagger/loss", loss),
            ("dagger/labels", counts["used"]),
            ("dagger/aggregate", len(Xa)),
            ("dagger/label_clipped", counts["clipped"] / max(steps, 1)),
            ("dagger/teacher_s", counts["teacher_s"]),
            ("time/wall_s", wall),
            ("time/total_timesteps", steps),
        ):
            logger.record(key, value)
        logger.dump(steps)
        if verbose:
            print(
                f"dagger {it + 1}/{iterations}: {counts['used']} labels, beta {beta:.2f}, "
                f"loss {loss:.4g}, {wall:.0f} s",
                flush=True,
            )
        validation.num_timesteps = steps
        if int(hp["eval_every"]) and (
            (it + 1) % int(hp["eval_every"]) == 0 or it == iterations - 1
        ):
            validation.evaluate()
        counts["it"] = it + 1
        counts["wall_s"] = time.perf_counter() - t0
        ckpt.mkdir(exist_ok=True)
        np.savez(ckpt / "aggregate.npz", X=Xa, Y=Ya)
        torch.save(model.policy.state_dict(), ckpt / "policy.pt")
        torch.save(optimizer.state_dict(), ckpt / "optimizer.pt")
        (ckpt / "state.json").write_text(json.dumps({"counts": counts, "best": validation.best}))
    logger.close()
    wall = time.perf_counter() - t0
    save_model(model, run)
    if validation.best == np.inf:
        save_model(model, run / "best")
    steps = int(counts["steps"])
    config.update(
        {
            "labels_used": int(counts["used"]),
            "num_timesteps": steps,
            "iterations": iterations,
            "label_clipped_fraction": round(counts["clipped"] / max(steps, 1), 4),
            "teacher_wall_s": round(float(counts["teacher_s"]), 1),
            "wall_time_s": round(wall, 1),
            best_key(hp): float(validation.best),
        }
    )
    write_config(run, config)
    if verbose:
        print(
            f"{run}: {counts['used']} labels in {wall:.0f} s (teacher "
            f"{counts['teacher_s']:.0f} s); best validation {validation.best:.4g}"
        )
    return run


__all__ = [
    "DEFAULTS",
    "DISTRIBUTION_FILE",
    "draw_plant",
    "is_distribution",
    "load_distribution",
    "train_physical",
]
