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
checkpoint, and continues its own run folder through :func:`agents.online.training.resume` (its
``command.txt`` then records the ``--resume`` line). ``--resume`` continues an interrupted
sweep.

Written to ``--out`` (default ``runs/sweep``)::

    runs/sweep/
        sweep_results.csv, sweep_results.md   one row per trial, best first, with its command
        space.yml                             the space the sweep ran (a copy)
        runs/<trial>/                         each trial's train.py run folder
        tune/                                 Ray Tune's experiment state and checkpoints

The space (reading, checking, a sample's ``train.py`` command) is :mod:`agents.sweep.space`; the
results table :mod:`agents.sweep.report`; this module runs the trials on Ray Tune.

The best trial reproduces through ``train.py`` alone: its recorded command, rerun, writes a
run folder with the same validation scores (a trial that was restarted from a checkpoint
continues from there and is not bit-identical to one uninterrupted run).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3.common.callbacks import BaseCallback

from agents.cli import build_parser
from agents.common.callbacks import save_model
from agents.common.hyperparams import (
    best_key,
    parse_overrides,
)
from agents.files.policy import MODEL_FILE, VECNORMALIZE_FILE, read_run_config
from agents.files.runs import REPLAY_BUFFER_FILE, write_config
from agents.online.request import TrainRequest
from agents.online.training import resume, train
from agents.sweep.report import (
    COLUMNS,
    METRIC,
    result_rows,
    to_csv,
    to_markdown,
    trial_id_of,
    write_tables,
)
from agents.sweep.space import (
    SAMPLERS,
    SPACE_FILE,
    SPACE_KEYS,
    SweepError,
    command_line,
    load_space,
    to_tune,
    trial_argv,
    trial_cpus,
    trial_hyperparams,
)
from alkyl_gym.backends import RayBackend

__all__ = [
    "COLUMNS",
    "METRIC",
    "SAMPLERS",
    "SPACE_FILE",
    "SPACE_KEYS",
    "SweepError",
    "TuneReport",
    "command_line",
    "load_space",
    "main",
    "run_sweep",
    "run_trial",
    "to_csv",
    "to_markdown",
    "trial_argv",
    "trial_cpus",
    "trial_hyperparams",
    "trial_id_of",
    "write_tables",
]

STATE_FILE = "trial_state.json"


class TuneReport(BaseCallback):
    """After each validation, reports its score to Tune with a checkpoint of the run.

    The validation callback is the first of the list SB3 calls (:func:`agents.online.training.train`);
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
    write_config(run, config)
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
        request = TrainRequest.from_args(
            args, parse_overrides(args.hyperparams), command_line(argv)
        )
        train(
            request,
            progress_bar=not args.no_progress,
            verbose=args.verbose,
            callbacks=[TuneReport(run), *extra],
        )
        return
    with checkpoint.as_directory() as folder:
        state = _restore(run, Path(folder))
    remaining = int(config["timesteps"]) - int(state["num_timesteps"])
    if remaining <= 0:
        return
    again = ["--resume", str(run), "--timesteps", str(remaining), "--no-progress", "--verbose", "0"]
    resume(
        run,
        remaining,
        False,
        0,
        command_line(again),
        callbacks=[TuneReport(run, offset=int(state["validations"])), *extra],
    )


# --- the sweep ---------------------------------------------------------------------------------
def _tuner(
    trainable: Any,
    param_space: dict[str, Any],
    space: dict[str, Any],
    tune_dir: Path,
    resume_sweep: bool,
    settings: dict[str, int],
    verbose: int,
) -> Any:
    """Tune's ``Tuner`` of the sweep: restored from ``tune_dir`` (``resume_sweep``), or a new
    one with ASHA over the validations and the sampler seeded by ``settings["search_seed"]``."""
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search import BasicVariantGenerator

    if resume_sweep:
        if not tune.Tuner.can_restore(str(tune_dir / "sweep")):
            raise SweepError(f"no sweep to resume in {tune_dir / 'sweep'}")
        return tune.Tuner.restore(
            str(tune_dir / "sweep"), trainable, resume_errored=True, param_space=param_space
        )
    sched = dict(space.get("scheduler") or {})
    eval_freq = int(space["hyperparams"]["eval_freq"])
    max_t = max(1, math.ceil(int(space["timesteps"]) / eval_freq))
    return tune.Tuner(
        trainable,
        param_space=param_space,
        tune_config=tune.TuneConfig(
            metric=METRIC,
            mode="min",
            num_samples=settings["samples"],
            scheduler=ASHAScheduler(
                max_t=max_t,
                grace_period=int(sched.get("grace_period", 1)),
                reduction_factor=float(sched.get("reduction_factor", 2)),
            ),
            search_alg=BasicVariantGenerator(random_state=settings["search_seed"]),
        ),
        run_config=tune.RunConfig(
            name="sweep",
            storage_path=str(tune_dir),
            failure_config=tune.FailureConfig(max_failures=settings["max_failures"]),
            checkpoint_config=tune.CheckpointConfig(num_to_keep=1),
            verbose=verbose,
        ),
    )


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

    path = None if isinstance(space, dict) else Path(space)
    space = dict(space) if isinstance(space, dict) else load_space(space)
    out = Path(out).resolve()
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    (out / "space.yml").write_text(yaml.safe_dump(space, sort_keys=False))
    n = int(samples if samples is not None else space.get("samples", 1))
    if n < 1:
        raise SweepError(f"`samples` must be a positive integer, got {n!r}")
    param_space = to_tune({k: v for k, v in space.items() if k not in ("samples", "scheduler")})
    trainable = tune.with_resources(
        tune.with_parameters(run_trial, runs=str(runs), callbacks=tuple(callbacks)),
        lambda config: tune.PlacementGroupFactory([{"CPU": trial_cpus(config)}]),
    )
    ray_backend = RayBackend(cpus, address)
    with ray_backend:
        ray_backend.connect()
        settings = {"samples": n, "search_seed": search_seed, "max_failures": max_failures}
        tuner = _tuner(trainable, param_space, space, out / "tune", resume_sweep, settings, verbose)
        grid = tuner.fit()
        rows = result_rows(grid, runs, int(space["timesteps"]))
    write_tables(rows, out, path)
    return rows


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
            args.space,
            args.out,
            samples=args.samples,
            cpus=args.cpus,
            address=args.address,
            search_seed=args.search_seed,
            resume_sweep=args.resume,
        )
    except (SweepError, ConnectionError) as err:
        print(f"agents.sweep: error: {err}", file=sys.stderr)
        return 2
    print(to_markdown(rows, args.space))
    print(f"wrote {args.out}/sweep_results.csv and .md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
