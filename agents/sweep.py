"""Ray Tune sweeps of train.py runs: ``python -m agents.sweep [--space agents/hyperparams/sweep.yml]``.

Each trial is one ``python train.py ...`` run, with the same run folder, validation and seeds;
the search space (:data:`SPACE_FILE`, documented in the file) samples the algorithm, its
hyperparameters, the observation history, the scenario mixture and the seed. ASHA
(``ray.tune.schedulers.ASHAScheduler``) stops the trials whose validation score (the mean ISEC,
or what ``hyperparams.validation_score`` names), reported at
every validation point, lies behind the others' at the same point. Every trial declares as
many CPUs as it runs threads (:func:`trial_cpus`: one, as torch and numba run one thread each
by train.py's defaults), so trials never fight for cores; Ray runs as many at once as it has CPUs (``--cpus`` locally, a cluster's with
``--address``).

After every validation a trial checkpoints its model, its observation statistics and (SAC,
TD3) its replay buffer; a trial whose process dies is restarted by Tune from its last
checkpoint, and continues its own run folder through :func:`agents.training.resume` (its
``command.txt`` then records the ``--resume`` line). ``--resume`` continues an interrupted
sweep.

Written to ``--out`` (default ``runs/sweep``)::

    runs/sweep/
        sweep_results.csv, sweep_results.md   one row per trial, best first, with its command
        space.yml                             the space the sweep ran (a copy)
        runs/<trial>/                         each trial's train.py run folder
        tune/                                 Ray Tune's experiment state and checkpoints

The best trial reproduces through ``train.py`` alone: its recorded command, rerun, writes a
run folder with the same validation scores (a trial that was restarted from a checkpoint
continues from there and is not bit-identical to one uninterrupted run).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import shlex
import shutil
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback

from agents.callbacks import save_model
from agents.cli import build_parser
from agents.hyperparams import (
    HYPERPARAMS_DIR,
    TrainingError,
    best_key,
    check_algo,
    check_scenario,
    parse_overrides,
)
from agents.policy import MODEL_FILE, VECNORMALIZE_FILE, read_run_config
from agents.runs import REPLAY_BUFFER_FILE, _write_config
from agents.training import resume, train
from alkyl_gym import yaml_io
from alkyl_gym.backends import RayBackend

#: The default search space.
SPACE_FILE = HYPERPARAMS_DIR / "sweep.yml"
#: What a trial reports at each validation point, and what ASHA minimises: the score train.py
#: selects its best model by (``validation_score``: the mean ISEC by default).
METRIC = "validation_score"
#: The keys of a space file.
SPACE_KEYS = (
    "algo",
    "scenario",
    "seed",
    "history",
    "n_envs",
    "timesteps",
    "hyperparams",
    "per_algo",
    "samples",
    "scheduler",
)
#: Samplers of a space file: name -> how many bounds/values it takes (None: a list).
SAMPLERS = {"choice": None, "grid": None, "uniform": 2, "loguniform": 2, "randint": 2}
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
STATE_FILE = "trial_state.json"


class SweepError(ValueError):
    """A bad search space or sweep request (naming the key and what is expected)."""


# --- the search space --------------------------------------------------------------------------
def _is_sampler(value: Any) -> bool:
    return isinstance(value, dict) and len(value) == 1 and next(iter(value)) in SAMPLERS


def _check_sampler(where: str, value: Any) -> None:
    ((kind, arg),) = value.items()
    n = SAMPLERS[kind]
    if not isinstance(arg, list) or not arg or (n is not None and len(arg) != n):
        want = "a non-empty list" if n is None else "[low, high]"
        raise SweepError(f"`{where}`: {kind} takes {want}, got {arg!r}")
    if n is not None and not all(isinstance(a, (int, float)) for a in arg):
        raise SweepError(f"`{where}`: {kind} bounds must be numbers, got {arg!r}")
    if n is not None and not arg[0] < arg[1]:
        raise SweepError(f"`{where}`: {kind} needs low < high, got {arg!r}")
    if kind == "loguniform" and arg[0] <= 0:
        raise SweepError(f"`{where}`: loguniform needs low > 0, got {arg!r}")


def _walk(space: Any, where: str) -> None:
    """Check every sampler of ``space`` (nested dicts)."""
    if _is_sampler(space):
        _check_sampler(where, space)
    elif isinstance(space, dict):
        for key, value in space.items():
            _walk(value, f"{where}.{key}" if where else str(key))


def load_space(path: str | Path = SPACE_FILE) -> dict[str, Any]:
    """The search space in ``path``, checked (unknown keys, samplers, fixed budgets).

    Raises:
        SweepError: naming the key and what is expected.
        FileNotFoundError: no such file.
    """
    path = Path(path)
    space = yaml_io.load(path.read_text(), str(path)) or {}
    if not isinstance(space, dict):
        raise SweepError(f"{path}: a search space is a mapping, got {type(space).__name__}")
    unknown = sorted(set(space) - set(SPACE_KEYS))
    if unknown:
        raise SweepError(f"{path}: unknown keys {unknown}; known: {', '.join(SPACE_KEYS)}")
    for key in ("algo", "timesteps"):
        if key not in space:
            raise SweepError(f"{path}: `{key}` is required")
    for key in ("hyperparams", "per_algo", "scheduler"):
        if not isinstance(space.get(key) or {}, dict):
            raise SweepError(f"{path}: `{key}` must be a mapping, got {space[key]!r}")
    _walk({k: v for k, v in space.items() if k != "scheduler"}, "")
    eval_freq = (space.get("hyperparams") or {}).get("eval_freq")
    for key, value in (("timesteps", space["timesteps"]), ("hyperparams.eval_freq", eval_freq)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise SweepError(
                f"{path}: `{key}` must be a fixed positive integer (ASHA compares trials at the "
                f"same validation points), got {value!r}"
            )
    samples = space.get("samples", 1)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise SweepError(f"{path}: `samples` must be a positive integer, got {samples!r}")
    algos = _values(space["algo"])
    for algo in algos:
        try:
            check_algo(str(algo))
        except TrainingError as err:
            raise SweepError(f"{path}: `algo`: {err}") from None
    for algo in space.get("per_algo") or {}:
        if algo not in algos:
            raise SweepError(f"{path}: `per_algo.{algo}`: not among the algorithms {algos}")
    for scenario in _values(space.get("scenario", "nominal")):
        try:
            check_scenario(str(scenario))
        except TrainingError as err:
            raise SweepError(f"{path}: `scenario`: {err}") from None
    sched = dict(space.get("scheduler") or {})
    unknown = sorted(set(sched) - {"grace_period", "reduction_factor"})
    if unknown:
        raise SweepError(f"{path}: unknown scheduler keys {unknown}")
    return space


def _values(value: Any) -> list[Any]:
    """The values a fixed value or a choice/grid may take (for the checks)."""
    if _is_sampler(value) and next(iter(value)) in ("choice", "grid"):
        return list(next(iter(value.values())))
    return [value]


def _to_tune(space: Any) -> Any:
    """The space as Tune's ``param_space`` (samplers -> ``tune.choice`` ...)."""
    from ray import tune

    if _is_sampler(space):
        ((kind, arg),) = space.items()
        if kind == "choice":
            return tune.choice(arg)
        if kind == "grid":
            return tune.grid_search(arg)
        return getattr(tune, kind)(*arg)
    if isinstance(space, dict):
        return {k: _to_tune(v) for k, v in space.items()}
    return space


def _plain(x: Any) -> Any:
    """numpy scalars from the samplers as Python numbers (for YAML and the command line)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    return x


# --- one trial ---------------------------------------------------------------------------------
def trial_hyperparams(config: dict[str, Any]) -> dict[str, Any]:
    """The ``--hyperparams`` of a trial: the common ones, then its algorithm's."""
    per_algo = (config.get("per_algo") or {}).get(config["algo"]) or {}
    return _plain({**(config.get("hyperparams") or {}), **per_algo})


def trial_argv(config: dict[str, Any], out: str | Path, name: str) -> list[str]:
    """The ``train.py`` arguments of the trial ``config`` (a sample of the space)."""
    c = _plain(config)
    argv = ["--algo", str(c["algo"]), "--scenario", str(c.get("scenario", "nominal"))]
    argv += ["--seed", str(int(c.get("seed", 0))), "--timesteps", str(int(c["timesteps"]))]
    argv += ["--out", str(out), "--name", name]
    for key, flag in (("n_envs", "--n-envs"), ("history", "--history")):
        if c.get(key) is not None:
            argv += [flag, str(int(c[key]))]
    hp = trial_hyperparams(c)
    if hp:
        # JSON is YAML 1.2: every value reads back as what was sampled (floats by their repr)
        argv += ["--hyperparams", *(f"{k}={json.dumps(v)}" for k, v in hp.items())]
    return [*argv, "--no-progress", "--verbose", "0"]


def trial_cpus(config: dict[str, Any]) -> int:
    """The CPUs a trial declares: its torch or numba threads, whichever is more (train.py's
    default: one each), so that Ray never puts more threads on a node than it has cores."""
    hp = trial_hyperparams(config)
    return max(1, int(hp.get("torch_threads", 1)), int(hp.get("numba_threads", 1)))


def command_line(argv: Sequence[str]) -> str:
    """``python train.py ...``, as train.py records it in ``command.txt``."""
    return "python train.py " + " ".join(shlex.quote(a) for a in argv)


class TuneReport(BaseCallback):
    """After each validation, reports its score to Tune with a checkpoint of the run.

    The validation callback is the first of the list SB3 calls (:func:`agents.training.train`);
    this one runs after it and reads its ``n_validations`` and ``last_score``.
    """

    def __init__(self, run: Path, offset: int = 0) -> None:
        super().__init__()
        self.run = run
        self.offset = offset  # validations before a restart from a checkpoint
        self._seen = 0

    def _validation(self) -> Any:
        return self.locals["callback"].callbacks[0]

    def _on_step(self) -> bool:
        self._report_new()
        return True

    def _on_training_end(self) -> None:
        self._report_new()

    def _report_new(self) -> None:
        from ray import tune

        validation = self._validation()
        if validation.n_validations == self._seen:
            return
        self._seen = validation.n_validations
        n = self.offset + self._seen
        state = {
            "run": str(self.run),
            "num_timesteps": int(self.model.num_timesteps),
            "best": float(validation.best),
            "validations": n,
        }
        metrics = {METRIC: float(validation.last_score), "timesteps": state["num_timesteps"]}
        metrics["best_validation_score"] = state["best"]
        with tempfile.TemporaryDirectory(prefix="alkyl_gym_ckpt_") as tmp:
            save_model(self.model, Path(tmp))
            if getattr(self.model, "replay_buffer", None) is not None:
                self.model.save_replay_buffer(Path(tmp) / REPLAY_BUFFER_FILE)  # type: ignore[attr-defined]
            (Path(tmp) / STATE_FILE).write_text(json.dumps(state))
            tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(tmp))


def _restore(run: Path, folder: Path) -> dict[str, Any]:
    """Put a checkpoint back into its run folder, as ``resume`` reads it; returns its state."""
    state = json.loads((folder / STATE_FILE).read_text())
    for name in (MODEL_FILE, VECNORMALIZE_FILE, REPLAY_BUFFER_FILE):
        if (folder / name).is_file():
            shutil.copy2(folder / name, run / name)
    config = read_run_config(run)
    config[best_key(config["hyperparams"])] = float(state["best"])
    _write_config(run, config)
    # the validations the dead attempt made after this checkpoint are not part of the run
    log = run / "logs" / "validation.csv"
    if log.is_file():
        rows = list(csv.reader(log.open()))
        kept = [rows[0], *(r for r in rows[1:] if int(r[0]) <= state["num_timesteps"])]
        with log.open("w", newline="") as f:
            csv.writer(f).writerows(kept)
    return state


def run_trial(
    config: dict[str, Any],
    runs: str,
    callbacks: Sequence[Callable[[], BaseCallback]] = (),
) -> None:
    """A Tune trainable: train (or, restored by Tune, resume) one train.py run in ``runs``."""
    from ray import tune

    name = f"trial_{tune.get_context().get_trial_id()}"
    argv = trial_argv(config, runs, name)
    run = Path(runs) / name
    extra = [make() for make in callbacks]
    checkpoint = tune.get_checkpoint()
    if checkpoint is None:
        if run.exists():  # an attempt of this trial that died before its first checkpoint
            shutil.rmtree(run)
        args = build_parser().parse_args(argv)
        train(
            args.algo, args.scenario, args.seed, args.timesteps, args.out, args.n_envs,
            args.history, parse_overrides(args.hyperparams), args.name,
            not args.no_progress, args.verbose, command_line(argv),
            callbacks=[TuneReport(run), *extra], design=args.design,
        )  # fmt: skip
        return
    with checkpoint.as_directory() as folder:
        state = _restore(run, Path(folder))
    remaining = int(config["timesteps"]) - int(state["num_timesteps"])
    if remaining <= 0:
        return
    again = ["--resume", str(run), "--timesteps", str(remaining), "--no-progress", "--verbose", "0"]
    resume(
        run, remaining, False, 0, command_line(again),
        callbacks=[TuneReport(run, offset=int(state["validations"])), *extra],
    )  # fmt: skip


# --- the sweep ---------------------------------------------------------------------------------
def run_sweep(
    space: str | Path | dict[str, Any] = SPACE_FILE,
    out: str | Path = "runs/sweep",
    *,
    samples: int | None = None,
    cpus: int = 2,
    address: str | None = None,
    search_seed: int = 0,
    max_failures: int = 2,
    resume_sweep: bool = False,
    callbacks: Sequence[Callable[[], BaseCallback]] = (),
    verbose: int = 1,
) -> list[dict[str, Any]]:
    """Run the sweep of ``space`` (a file or a loaded space) and write its results table.

    Args:
        space: the search space (:func:`load_space`).
        out: the sweep's folder (run folders, Tune's state, the tables).
        samples: trials (default: the space's ``samples``).
        cpus: CPUs of a local Ray (one trial each); ignored with ``address``.
        address: a Ray cluster to join (``auto``, ``HOST:6379``); default: Ray runs locally.
        search_seed: the seed of the sampler (the same seed, the same trials).
        max_failures: restarts (from the last checkpoint) of a trial whose process dies.
        resume_sweep: continue the interrupted sweep in ``out`` (Tune's ``Tuner.restore``).
        callbacks: factories of further SB3 callbacks for every trial.
        verbose: Tune's verbosity (0 silent).

    Returns:
        The table's rows, best first.
    """
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search import BasicVariantGenerator

    path = None if isinstance(space, dict) else Path(space)
    space = dict(space) if isinstance(space, dict) else load_space(space)
    out = Path(out).resolve()
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    (out / "space.yml").write_text(yaml.safe_dump(space, sort_keys=False))
    n = int(samples if samples is not None else space.get("samples", 1))
    if n < 1:
        raise SweepError(f"`samples` must be a positive integer, got {n!r}")
    sched = dict(space.get("scheduler") or {})
    eval_freq = int(space["hyperparams"]["eval_freq"])
    max_t = max(1, math.ceil(int(space["timesteps"]) / eval_freq))
    param_space = _to_tune({k: v for k, v in space.items() if k not in ("samples", "scheduler")})
    trainable = tune.with_resources(
        tune.with_parameters(run_trial, runs=str(runs), callbacks=tuple(callbacks)),
        lambda config: tune.PlacementGroupFactory([{"CPU": trial_cpus(config)}]),
    )
    ray_backend = RayBackend(cpus, address)
    with ray_backend:
        ray_backend.connect()
        tune_dir = out / "tune"
        if resume_sweep:
            if not tune.Tuner.can_restore(str(tune_dir / "sweep")):
                raise SweepError(f"no sweep to resume in {tune_dir / 'sweep'}")
            tuner = tune.Tuner.restore(
                str(tune_dir / "sweep"), trainable, resume_errored=True, param_space=param_space
            )
        else:
            tuner = tune.Tuner(
                trainable,
                param_space=param_space,
                tune_config=tune.TuneConfig(
                    metric=METRIC,
                    mode="min",
                    num_samples=n,
                    scheduler=ASHAScheduler(
                        max_t=max_t,
                        grace_period=int(sched.get("grace_period", 1)),
                        reduction_factor=float(sched.get("reduction_factor", 2)),
                    ),
                    search_alg=BasicVariantGenerator(random_state=search_seed),
                ),
                run_config=tune.RunConfig(
                    name="sweep",
                    storage_path=str(tune_dir),
                    failure_config=tune.FailureConfig(max_failures=max_failures),
                    checkpoint_config=tune.CheckpointConfig(num_to_keep=1),
                    verbose=verbose,
                ),
            )
        grid = tuner.fit()
        rows = _rows(grid, runs, int(space["timesteps"]))
    write_tables(rows, out, path)
    return rows


def _rows(grid: Any, runs: Path, timesteps: int) -> list[dict[str, Any]]:
    rows = []
    for result in grid:
        config = _plain(result.config)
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


# --- command line ------------------------------------------------------------------------------
def build_sweep_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m agents.sweep",
        description="A Ray Tune sweep (ASHA) of train.py runs.",
    )
    p.add_argument("--space", type=Path, default=SPACE_FILE, help="search space (%(default)s)")
    p.add_argument("--out", type=Path, default=Path("runs/sweep"), help="folder (%(default)s)")
    p.add_argument("--samples", type=int, default=None, help="trials (default: the space's)")
    p.add_argument("--cpus", type=int, default=2, help="CPUs of a local Ray (%(default)s)")
    p.add_argument("--address", default=None, help="a Ray cluster to join (auto, HOST:6379)")
    p.add_argument("--search-seed", type=int, default=0, help="the sampler's seed (%(default)s)")
    p.add_argument("--resume", action="store_true", help="continue the sweep in --out")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_sweep_parser()
    args = parser.parse_args(argv)
    if args.cpus < 1:
        parser.error(f"--cpus must be >= 1, got {args.cpus}")
    if args.samples is not None and args.samples < 1:
        parser.error(f"--samples must be >= 1, got {args.samples}")
    try:
        from alkyl_gym.backends import import_ray

        import_ray()
        load_space(args.space)  # before Ray starts
    except (ImportError, SweepError, FileNotFoundError, ValueError) as err:
        parser.error(str(err))
    try:
        rows = run_sweep(
            args.space, args.out, samples=args.samples, cpus=args.cpus, address=args.address,
            search_seed=args.search_seed, resume_sweep=args.resume,
        )  # fmt: skip
    except (SweepError, ConnectionError) as err:
        print(f"agents.sweep: error: {err}", file=sys.stderr)
        return 2
    print(to_markdown(rows, args.space))
    print(f"wrote {args.out}/sweep_results.csv and .md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
