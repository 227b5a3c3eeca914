"""Score every controller on the test splits and write the leaderboard.

    python evaluate.py                                  # baselines + shipped agents, all families
    python evaluate.py --quick                          # smoke test: few episodes, two families
    python evaluate.py --policies observer_pi runs/sac_load/best --scenarios load --episodes 200
    python evaluate.py --policies my_controller:make    # one's own: my_controller.py in this folder
    python evaluate.py --backend ray                    # the same jobs as Ray tasks (local)
    python evaluate.py --backend ray --address auto     # ... on the running Ray cluster

Writes ``leaderboard.md`` (also printed), ``leaderboard.csv``, ``leaderboard.json`` and plots to
``--out``. The library behind it is :mod:`alkyl_gym.leaderboard`; docs/leaderboard.md explains
how to read the result.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
from pathlib import Path

#: What an interrupt before the run reads (nothing was written yet, and --out not touched).
INTERRUPTED = "evaluate.py: interrupted; nothing was changed"

try:  # the imports take about a second: a Ctrl-C in it is one line, not an import traceback
    from alkyl_gym import backends, leaderboard
    from alkyl_gym.leaderboard.io import FolderBusyError, claim
    from alkyl_gym.signals import sigterm_as_interrupt
except KeyboardInterrupt:
    if __name__ != "__main__":
        raise
    print(INTERRUPTED, file=sys.stderr)
    sys.exit(130)

#: Where the leaderboard's policies come from (entry strings of functions that register them):
#: the classical baselines, the cached rows (the clairvoyant bound, the NMPC rows) and the
#: shipped agents (which need the ``agents`` extra: skipped with a note without it).
PROVIDERS = (
    "baselines.registry:register_all",
    "agents:register_shipped",
    "baselines.cached_rows:register_cached_rows",
)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="evaluate.py",
        description="Leaderboard of Alkylation-v1 controllers on the test splits.",
    )
    p.add_argument(
        "--policies",
        nargs="+",
        metavar="NAME_OR_PATH",
        help="baseline or shipped agent names, model paths, or one's own controller as "
        "MODULE:FACTORY or FILE.py:FACTORY (FACTORY(env=env) returns an object with SB3's "
        "predict; MODULE is imported from the current folder; the row is named by the module) "
        "(default: all); the ratio base (observer_pi) and the bound (clairvoyant) are always "
        "added; a model folder named like a registered policy is shown as NAME_agent",
    )
    p.add_argument(
        "--scenarios", nargs="+", metavar="FAMILY", help="scenario families (default: all)"
    )
    p.add_argument(
        "--episodes",
        type=int,
        metavar="N",
        help=f"test seeds per policy and family (default {leaderboard.DEFAULT_EPISODES}, "
        f"--quick {leaderboard.QUICK_EPISODES})",
    )
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        default=leaderboard.DEFAULT_WORKERS,
        help="worker processes (default %(default)s; 1 runs in this process)",
    )
    p.add_argument(
        "--backend",
        choices=backends.BACKENDS,
        default="process",
        metavar="NAME",
        help="where the jobs run: process (a process pool on this machine, the default), ray "
        "(needs the extra [distributed]) or serial (in this process)",
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="with --backend ray: the cluster to join (auto, HOST:6379, ray://HOST:10001); "
        "default: start Ray locally with --workers CPUs",
    )
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder (%(default)s)")
    p.add_argument(
        "--quick",
        action="store_true",
        help=f"every policy, {leaderboard.QUICK_EPISODES} episodes of "
        f"{', '.join(leaderboard.QUICK_SCENARIOS)}: a smoke test",
    )
    p.add_argument(
        "--trust",
        action="store_true",
        help="allow model paths in SB3's pickled format (model.zip, vecnormalize.pkl): loading "
        "them runs any code they hold, so only for files you made or whose source you trust "
        "(shipped agents and train.py's policy.pt + policy.json need no --trust)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def register_policies(providers: tuple[str, ...] = PROVIDERS) -> None:
    """Register the leaderboard's policies; a provider whose extra is not installed is skipped
    with a note on stderr."""
    for entry in providers:
        try:
            leaderboard.use_providers([entry])
        except ImportError as err:
            print(
                f"evaluate.py: skipping {entry} ({err}); pip install -e '.[all]'", file=sys.stderr
            )


def _model_loaded(path: str) -> str:
    """Which model file an agent's path means, in words (agents.files.policy.model_files decides)."""
    try:
        from agents.files.policy import BEST_DIR, model_files, read_run_config
        from agents.files.safe_io import WEIGHTS_FILE, has_safe
    except ImportError:
        return path
    run, model = model_files(path)
    if model.suffix == ".zip" and model.stem == "model" and has_safe(model.parent):
        model = model.parent / WEIGHTS_FILE
    try:
        shipped = read_run_config(run).get("shipped_model")
    except ValueError:
        shipped = None
    if model.parent.name == BEST_DIR:
        which = "the best-validation model"
    elif shipped:
        which = f"a shipped model: {shipped}"
    else:
        which = f"the final model (give {Path(path) / BEST_DIR} for the best-validation one)"
    return f"loads {model}: {which}"


def main(argv: list[str] | None = None) -> int:
    # SIGTERM (``kill``, ``timeout``) is handled like Ctrl-C: workers stopped, nothing written
    try:
        with sigterm_as_interrupt():
            return _main(argv)
    except KeyboardInterrupt:  # while the arguments are read, before --out is claimed
        print(INTERRUPTED, file=sys.stderr)
        return 130


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.address is not None and args.backend != "ray":
        parser.error(f"--address is for --backend ray, not --backend {args.backend}")
    if args.backend == "ray":
        try:
            backends.import_ray()
        except ImportError as err:
            parser.error(str(err))
    out: Path = args.out
    if out.exists() and not out.is_dir():
        parser.error(f"--out {str(out)!r} is a file: give a folder (it is created if missing)")
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        parser.error(f"--out {str(out)!r} is not writable")
    # the folder is created and locked before any work: one that cannot be written (/proc/x,
    # /dev/full/x) is refused now, not after the run, and two runs never share it
    # the folders this run creates (out and missing parents), removed again if it fails
    created = [d for d in (out, *out.parents) if not d.exists()]
    lock = contextlib.ExitStack()
    try:
        lock.enter_context(claim(out))
    except FolderBusyError as err:
        parser.error(f"--out: {err}")
    except OSError as err:
        parser.error(f"--out {str(out)!r} cannot be written: {err.strerror or err}")
    rc = 1
    try:
        with lock:
            rc = _run(parser, args)
    except KeyboardInterrupt:
        # Ctrl-C or SIGTERM while the policies register or the agents load (a rollout's
        # interrupt is caught in _run): one line, as there
        print(f"evaluate.py: interrupted; nothing in {args.out}/ was changed", file=sys.stderr)
        rc = 130
    finally:
        # a refused, interrupted or failed run leaves no folder it made (empty ones only)
        for folder in created if rc != 0 else ():
            with contextlib.suppress(OSError):
                folder.rmdir()
    return rc


def register_user_policies(names: list[str] | None) -> list[str] | None:
    """``names`` with each ``module:factory`` or ``file.py:factory`` registered and replaced by
    its row's name (:func:`alkyl_gym.leaderboard.register_user_policy`).

    Raises:
        ValueError, FileNotFoundError: an entry that does not give a controller (the reason).
    """
    if names is None:
        return None
    out = []
    for name in names:
        if leaderboard.is_user_entry(name):
            try:
                name = leaderboard.register_user_policy(name)
            except (ValueError, FileNotFoundError) as err:
                raise type(err)(f"--policies {name}: {err}") from None
        out.append(name)
    return out


def _run(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    register_policies()
    try:
        args.policies = register_user_policies(args.policies)
    except (ValueError, FileNotFoundError) as err:
        # one line, as argparse's own errors end (no usage: the option was well-formed)
        print(f"evaluate.py: error: {err}".replace("\n", " "), file=sys.stderr)
        return 2
    try:
        plan = leaderboard.plan(
            args.policies, args.scenarios, args.episodes, quick=args.quick, trust=args.trust
        )
    except (ValueError, FileNotFoundError, TypeError) as err:
        # about a value or a file's content: the line alone, without the usage block
        print(f"evaluate.py: error: {str(err).replace(chr(10), ' ')}", file=sys.stderr)
        raise SystemExit(2) from None
    for spec in plan.policies:
        if spec.kind == "agent" and spec.path:
            print(f"{spec.name}: {_model_loaded(spec.path)}", file=sys.stderr)
    try:
        board = leaderboard.run(
            plan,
            workers=args.workers,
            progress=not args.no_progress,
            backend=args.backend,
            address=args.address,
        )
    except (RuntimeError, ConnectionError) as err:
        print(f"evaluate.py: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"evaluate.py: interrupted; nothing in {args.out}/ was changed", file=sys.stderr)
        return 130
    print(leaderboard.to_markdown(board))
    try:
        paths = leaderboard.write(board, args.out, plots=not args.no_plots)
    except Exception as err:
        # the run is in memory and may have taken an hour: never lose it to a failed write
        rescue = Path(tempfile.mkdtemp(prefix="alkyl_gym_leaderboard_"))
        leaderboard.write(board, rescue, plots=False)
        print(
            f"evaluate.py: error: cannot write the leaderboard to {args.out}/ "
            f"({type(err).__name__}: {err}); the tables are in {rescue}/",
            file=sys.stderr,
        )
        return 1
    print(f"wrote {len(paths)} files to {args.out}/", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
