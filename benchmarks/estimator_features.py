"""What the ``estimator`` design's filter costs per env step: batched against row by row.

The design runs the NMPC's extended Kalman filter for every sub-env at every step. Row by row
(the NMPC's own loop: one CasADi call and a few 3x3 products per env) it was the slowest part
of a DAgger run outside the teacher and made PPO on the design ~4x slower than on ``residual``;
the design now filters all rows at once (``EKF.predict_batch``/``correct_batch``: one mapped
CasADi call, batched products). This times both on the same random stream, in this run, and
prints microseconds per env step and their ratio; the two results agree to 1e-12
(``tests/test_features.py``).

Run (from the repository root; a few seconds)::

    python -m benchmarks.estimator_features
"""

from __future__ import annotations

import argparse
import platform
import time
from functools import partial

import numpy as np

from agents.env.designs import make_design
from agents.env.features import EstimatorDesign


def row_by_row(ekf, rows, u, y, q) -> None:
    """The NMPC's loop: one filter row at a time."""
    for i in range(rows.shape[0]):
        ekf.predict(rows[i], float(u[i]), q)
        ekf.correct(rows[i], float(y[i]))


def batched(ekf, rows, u, y, q) -> None:
    """The design's: every row at once."""
    ekf.predict_batch(rows, u, q)
    ekf.correct_batch(rows, y)


def _time(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, nargs="+", default=[9, 36])
    p.add_argument("--steps", type=int, default=200)
    args = p.parse_args()
    design = make_design("estimator")
    assert isinstance(design, EstimatorDesign)
    ekf, q = design.ekf, design.model.nominal.vector()
    print(
        f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}"
    )
    print("| envs | row by row [µs/env-step] | batched [µs/env-step] | speed-up |")
    print("|---|---|---|---|")
    rng = np.random.default_rng(0)
    for n in args.envs:
        rows = np.zeros((n, ekf.width))
        for i in range(n):
            ekf.init(rows[i], 283.0, 278.0)
        u = 275.0 + rng.uniform(-5, 5, n)
        y = 283.0 + rng.normal(0, 0.3, n)

        a = _time(partial(row_by_row, ekf, rows, u, y, q), args.steps) / n * 1e6
        b = _time(partial(batched, ekf, rows, u, y, q), args.steps) / n * 1e6
        print(f"| {n} | {a:.1f} | {b:.1f} | {a / b:.1f}x |")


if __name__ == "__main__":
    main()
