"""Numba threads under oversubscription: the batched env step with 1 and 2 threads, idle and loaded.

Why: with the machine busy, ``AlkylationVectorEnv.step`` at 128 reactors ran 10× slower with
2 numba threads than with 1. Each configuration (threading layer, OpenMP wait policy, thread
count) runs in its own process, since numba fixes the layer at the first parallel call; the
"loaded" rows run beside CPU hogs, one per core, started for the measurement and stopped after.
Every time is printed as a ratio to 1 thread in the same condition (the reference, measured in
the same run, interleaved round by round).

    python benchmarks/bench_threads.py           # about a minute on 2 cores
    python benchmarks/bench_threads.py --quick
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

CHILD = r"""
import json, os, sys, time
import numba, numpy as np
numba.config.THREADING_LAYER = sys.argv[1]
if sys.argv[5] == "preinit":  # libgomp loaded before alkyl_gym can ask for passive waits
    numba.njit(parallel=True)(lambda x: x.sum())(np.ones(4))
from alkyl_gym.env import AlkylationVectorEnv
n, steps, threads = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
env = AlkylationVectorEnv(num_envs=n)
numba.set_num_threads(threads)
env.reset(seed=0)
rng = np.random.default_rng(0)
a = rng.uniform(-0.6, 0.2, (steps, n, 1))
for k in range(20):
    env.step(a[k])
env.reset(seed=0)
t0 = time.perf_counter()
for k in range(steps):
    env.step(a[k])
dt = (time.perf_counter() - t0) / steps
print(json.dumps({"ms": dt * 1e3, "layer": numba.threading_layer()}))
"""

#: (label, threading layer, extra environment, how the child starts)
CONFIGS = (
    ("omp, libgomp's default wait (before)", "omp", {}, "preinit"),
    ("omp, alkyl_gym's passive wait (now)", "omp", {}, "plain"),
    ("omp, OMP_WAIT_POLICY=ACTIVE", "omp", {"OMP_WAIT_POLICY": "ACTIVE"}, "plain"),
    ("workqueue", "workqueue", {}, "plain"),
)


def _measure(cfg: tuple, n: int, steps: int, threads: int) -> float:
    _, layer, env, start = cfg
    e = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    e.update(env, NUMBA_NUM_THREADS="2")
    out = subprocess.run(
        [sys.executable, "-c", CHILD, layer, str(n), str(steps), str(threads), start],
        env=e,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    return float(json.loads(out.stdout.strip().splitlines()[-1])["ms"])


def _hogs(k: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(k)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--n", type=int, default=128, help="reactors (default %(default)s)")
    args = ap.parse_args()
    steps, rounds = (100, 1) if args.quick else (300, 3)
    cores = os.cpu_count() or 2
    results: dict[tuple[str, str, int], list[float]] = {}
    for _ in range(rounds):
        for cond in ("idle", "loaded"):
            hogs = _hogs(cores) if cond == "loaded" else []
            try:
                time.sleep(0.5 if hogs else 0.0)
                for cfg in CONFIGS:
                    for threads in (1, 2):
                        ms = _measure(cfg, args.n, steps, threads)
                        results.setdefault((cfg[0], cond, threads), []).append(ms)
            finally:
                for h in hogs:
                    h.kill()
                    h.wait()
    print(
        f"N = {args.n} reactors, {steps} steps, {rounds} rounds, {cores} cores; ms per step "
        "(median) and ratio 2 threads / 1 thread in the same condition"
    )
    print("| configuration | condition | 1 thread [ms] | 2 threads [ms] | 2 / 1 |")
    print("|---|---|---|---|---|")
    for label, *_ in CONFIGS:
        for cond in ("idle", "loaded"):
            one = sorted(results[(label, cond, 1)])[len(results[(label, cond, 1)]) // 2]
            two = sorted(results[(label, cond, 2)])[len(results[(label, cond, 2)]) // 2]
            print(f"| {label} | {cond} | {one:.2f} | {two:.2f} | {two / one:.2f} |")


if __name__ == "__main__":
    main()
