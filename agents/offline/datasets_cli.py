"""``python -m agents.datasets``: build the offline datasets (:mod:`agents.offline.datasets`)."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from agents.offline.dataset_folder import build_lock, check_target
from agents.offline.datasets import (
    DEFAULT_ROOT,
    KINDS,
    REFERENCES_FILE,
    build,
    check_family,
    check_kind,
    dataset_id,
    dataset_seeds,
    folder_size,
    write_references,
)
from alkyl_gym.scenarios import SCENARIO_FAMILIES


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m agents.datasets",
        description="Build offline datasets (Minari format) from the train splits.",
        epilog="example: python -m agents.datasets --kind historian,step-tests --scenario all "
        "--episodes 64 --out datasets/",
    )
    p.add_argument(
        "--kind", default="historian", help=f"{', '.join(KINDS)}, comma-separated, or all"
    )
    p.add_argument("--scenario", default="nominal", help="families, comma-separated, or all")
    p.add_argument("--episodes", type=int, default=64, help="episodes per dataset (default: 64)")
    p.add_argument(
        "--out", default=str(DEFAULT_ROOT), help="the datasets folder (default: datasets)"
    )
    p.add_argument("--seed-start", type=int, default=None, help="first train-split seed index")
    p.add_argument("--overwrite", action="store_true", help="replace existing datasets")
    p.add_argument(
        "--references",
        action="store_true",
        help=f"measure the reference scores (random, nmpc) into {REFERENCES_FILE.name} instead",
    )
    args = p.parse_args(argv)
    families = list(SCENARIO_FAMILIES) if args.scenario == "all" else args.scenario.split(",")
    kinds = list(KINDS) if args.kind == "all" else args.kind.split(",")
    from alkyl_gym.signals import sigterm_as_interrupt

    written: list[str] = []
    try:
        with sigterm_as_interrupt():
            for fam in families:
                check_family(fam)
            for kind in kinds:
                check_kind(kind)
            if args.references:
                write_references(families)
                return 0
            for kind in kinds:
                dataset_seeds(kind, args.episodes, args.seed_start)
            with build_lock(args.out):
                # every dataset's folder checked before the first episode is collected
                for fam in families:
                    for kind in kinds:
                        check_target(args.out, dataset_id(fam, kind), args.overwrite)
                for fam in families:
                    for kind in kinds:
                        t0 = time.perf_counter()
                        path = build(
                            kind, fam, args.episodes, args.out, args.seed_start, args.overwrite
                        )
                        written.append(dataset_id(fam, kind))
                        print(
                            f"{dataset_id(fam, kind)}: {args.episodes} episodes, "
                            f"{folder_size(path) / 1e6:.2f} MB, {time.perf_counter() - t0:.1f} s -> {path}"
                        )
    except (ValueError, ImportError) as exc:
        print(f"agents.datasets: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        kept = f"{len(written)} complete ({', '.join(written)})" if written else "none new"
        print(
            f"agents.datasets: interrupted: datasets written: {kept}; any dataset being "
            "built was not written, and the one it was to replace is unchanged",
            file=sys.stderr,
        )
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
