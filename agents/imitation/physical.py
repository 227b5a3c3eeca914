"""The challenger on a declared physical distribution: DAgger over plants drawn from it.

The policy's design is ``physical`` (:mod:`agents.env.physical`: the estimator's features with
its filter configured from each env's declared properties, as the ``nmpc`` configures its own;
the feature vector is listed there).

**The training distribution** is ``agents/data/physical_distribution.yaml``: a ``plant``
level (each training plant's datasheet: declared delay, lag, rate limit and noise ranges) that
:func:`draw_plant` draws into one :class:`~alkyl_gym.scenarios.Scenario`, over a ``scenario``
level in the scenario schema (disturbances, setpoint moves, kinetics) that the env draws per
episode. :func:`train_physical` runs the one DAgger loop (:func:`agents.imitation.loop.run_dagger`)
over fresh plants every iteration (:class:`PhysicalPlants`, its source of plants), the teacher
built for each plant's env (``nmpc``: it reads what the student reads; ``nmpc_oracle``: it
reads the truth).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.common.hyperparams import (
    SEED_STRIDE,
    VALIDATION_SEED_START,
    TrainingError,
    check_run_seed,
)
from agents.env.designs import make_design
from agents.env.mixture import Mixture
from agents.env.physical import DELAY_SCALE, LAG_SCALE, declared_properties
from agents.files.runs import append_command, new_run_folder, versions, write_config
from agents.imitation.dagger import check_settings
from agents.imitation.loop import TaughtPart, count_iterations, run_dagger, student_model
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


class PhysicalPlants:
    """Fresh plants from the distribution every iteration, one env each (:func:`_plants`), their
    declarations appended to ``log``; the envs closed after the iteration's rollouts; the
    rollouts' and the fit's generators from ``(seed, iteration)``."""

    def __init__(
        self,
        dist: dict[str, Any],
        seed: int,
        hp: dict[str, Any],
        design: Any,
        log: Path,
    ) -> None:
        self.dist, self.seed, self.design, self.log = dist, seed, design, log
        self.n_envs, self.teacher = int(hp["n_envs"]), str(hp["teacher"])
        self.oracle_max_delay = int(hp["oracle_max_delay"])

    def parts(self, it: int) -> tuple[list[TaughtPart], list[list[int]]]:
        parts, seeds, record = _plants(
            self.dist, self.seed, it, self.n_envs, self.design, self.teacher, self.oracle_max_delay
        )
        with self.log.open("a") as fh:
            for row in record:
                fh.write(json.dumps({"iteration": it, **jsonable(row)}) + "\n")
        return parts, seeds

    def done(self, parts: list[TaughtPart]) -> None:
        for part in parts:
            part.env.close()

    def rngs(self, it: int) -> tuple[np.random.Generator, np.random.Generator]:
        return np.random.default_rng([self.seed, 2, it]), np.random.default_rng([self.seed, 1, it])

    def close(self) -> None:
        """Each iteration's envs are closed already."""


def check_physical_settings(hp: dict[str, Any], seed: Any) -> None:
    """A TrainingError for a setting out of range, before anything is built or written."""
    unknown = sorted(set(hp) - set(DEFAULTS))
    if unknown:
        raise TrainingError(
            f"the physical DAgger does not take {unknown}; its settings: {', '.join(DEFAULTS)}"
        )
    check_settings(
        {k: v for k, v in hp.items() if k not in ("validation", "resume", "oracle_max_delay")}
    )
    omd = hp["oracle_max_delay"]
    if isinstance(omd, bool) or not isinstance(omd, int) or omd < -1:
        raise TrainingError(f"`oracle_max_delay` must be an integer >= -1, got {omd!r}")
    check_run_seed(seed)  # the plain DAgger's and train.py's: the training block alone


def _physical_config(
    run: Path,
    distribution: str | Path,
    seed: int,
    hp: dict[str, Any],
    design: Any,
    iterations: int,
    command: str | None,
) -> dict[str, Any]:
    """The run's ``config.yml`` before training (the totals are added at the end)."""
    n_envs, first = int(hp["n_envs"]), seed * SEED_STRIDE
    return {
        "name": run.name,
        "algo": "dagger",
        "student": "ppo",
        "env_id": ENV_ID,
        "scenario": str(distribution),
        "split": "train",
        "seed": int(seed),
        "training_seeds": f"{first}..{first + iterations * n_envs - 1} (iteration i: {n_envs} plants, episode seeds from {first} + {n_envs} i; plant k of iteration i drawn from default_rng([seed, i, k, attempt]))",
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


def _run_folder(out: Path, label: str, resume: bool) -> tuple[Path, bool]:
    """The run folder (a new one, or ``out/label`` to resume if its checkpoint is there) and
    whether the run resumes. Resumed, SB3's CSV logger starts ``progress.csv`` afresh: the rows
    so far move to ``progress_<k>.csv``."""
    run = out / label
    if not (resume and (run / CHECKPOINT / "state.json").is_file()):
        return new_run_folder(out, label), False
    progress = run / "logs" / "progress.csv"
    if progress.is_file():
        k = 1 + len(list(progress.parent.glob("progress_*.csv")))
        progress.replace(progress.parent / f"progress_{k}.csv")
    return run, True


def train_physical(
    distribution: str | Path = DISTRIBUTION_FILE,
    seed: int = 0,
    out: str | Path = "runs",
    name: str | None = None,
    hyperparams: dict[str, Any] | None = None,
    verbose: int = 1,
    command: str | None = None,
) -> Path:
    """DAgger (:func:`agents.imitation.loop.run_dagger`) over fresh plants from
    ``distribution`` each iteration; returns the run folder.

    The run folder is :func:`agents.imitation.dagger.train_dagger`'s (``config.yml``, ``logs/``,
    ``policy.pt`` + ``policy.json``, ``best/``) plus ``logs/plants.jsonl`` (every plant's
    declarations) and ``checkpoint/`` (the aggregate and the optimiser after the last
    iteration: ``resume=true`` continues from it, also with a larger label budget).
    """
    hp = {**DEFAULTS, **dict(hyperparams or {})}
    check_physical_settings(hp, seed)
    dist = load_distribution(distribution)
    pin_threads(int(hp["numba_threads"]), int(hp["torch_threads"]))
    torch.manual_seed(seed)
    try:
        design = make_design(
            {"name": hp["design"], **dict(hp["design_kwargs"] or {})}, history=int(hp["history"])
        )
    except (TypeError, ValueError) as exc:
        raise TrainingError(f"cannot build the run: {exc}") from exc
    iterations = count_iterations(hp, EnvConfig().n_steps, "plants")
    model = student_model(Mixture.parse("nominal"), design, seed, int(hp["n_envs"]))
    label = name or f"dagger_physical_{hp['teacher']}_s{seed}"
    run, resume = _run_folder(Path(out), label, bool(hp["resume"]))
    config = _physical_config(run, distribution, seed, hp, design, iterations, command)
    write_config(run, config)
    append_command(run, command)
    source = PhysicalPlants(dist, seed, hp, design, run / "logs" / "plants.jsonl")
    validation_on = Mixture.parse(str(hp["validation"]))
    return run_dagger(
        source,
        run,
        config,
        model,
        design,
        hp,
        iterations,
        validation_on,
        verbose,
        checkpoint=run / CHECKPOINT,
        resume=resume,
    )


__all__ = [
    "DEFAULTS",
    "DISTRIBUTION_FILE",
    "draw_plant",
    "is_distribution",
    "load_distribution",
    "train_physical",
]
