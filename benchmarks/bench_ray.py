"""The Ray backend against the process pool: ``python evaluate.py`` with each, end to end.

The target: the default leaderboard on Ray at most 10 % slower than on the process pool
at 2 workers. Each run is a fresh ``python evaluate.py --no-plots`` process (so Ray's import,
start and shutdown are in the time, as a user sees them), in ABBA rounds (process, ray, ray,
process, ...) so that a drift in the machine's load falls on both; the ratio is ray / process
over the same rounds. The tables of every run must be identical (the script checks).

    python benchmarks/bench_ray.py                 # the default leaderboard, 2 rounds: ~10 min
    python benchmarks/bench_ray.py --episodes 30 --rounds 1
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(backend: str, workers: int, episodes: int | None, out: Path) -> dict[str, float]:
    cmd = [sys.executable, "evaluate.py", "--no-plots", "--no-progress", "--out", str(out)]
    cmd += ["--backend", backend, "--workers", str(workers)]
    if episodes is not None:
        cmd += ["--episodes", str(episodes)]
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    meta = json.loads((out / "leaderboard.json").read_text())["meta"]
    return {"wall_s": wall, "jobs_s": float(meta["wall_time_s"]), "load": load}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=None, help="default: the leaderboard's")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2, help="ABBA rounds (%(default)s)")
    args = ap.parse_args(argv)
    times: dict[str, list[dict[str, float]]] = {"process": [], "ray": []}
    tables: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            order = ("process", "ray") if r % 2 == 0 else ("ray", "process")
            for backend in (*order, *reversed(order)):
                out = Path(tmp) / f"{backend}_{len(tables)}"
                t = _run(backend, args.workers, args.episodes, out)
                times[backend].append(t)
                tables.append((out / "leaderboard.csv").read_text())
                print(
                    f"round {r + 1} {backend:8s}: {t['wall_s']:6.1f} s end to end, "
                    f"{t['jobs_s']:6.1f} s in the jobs (load {t['load']:.2f})",
                    flush=True,
                )
    identical = all(t == tables[0] for t in tables)
    mean = {b: sum(t["wall_s"] for t in ts) / len(ts) for b, ts in times.items()}
    jobs = {b: sum(t["jobs_s"] for t in ts) / len(ts) for b, ts in times.items()}
    print(
        f"\nevaluate.py, {args.episodes or 'default'} episodes, {args.workers} workers, "
        f"{args.rounds} ABBA rounds ({len(times['ray'])} runs each)"
    )
    print("| backend | end to end [s] | in the jobs [s] | ratio to process (end to end) |")
    print("|---|---|---|---|")
    for b in ("process", "ray"):
        print(f"| {b} | {mean[b]:.1f} | {jobs[b]:.1f} | {mean[b] / mean['process']:.3f} |")
    print(f"\ntables identical across all {len(tables)} runs: {identical}")
    print(
        f"target (ray <= 1.10 x process): {'PASS' if mean['ray'] <= 1.1 * mean['process'] else 'FAIL'}"
    )
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
