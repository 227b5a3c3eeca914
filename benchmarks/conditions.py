"""What a benchmark ran on: the machine and library versions, the commit and the hashes of the
engine's sources, and the share of the CPU that other processes took while it ran."""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import time
from pathlib import Path

import numba
import numpy as np

from alkyl_gym.physics import kernels as _k
from alkyl_gym.provenance import git


def machine() -> dict:
    """The CPU, its count, numba's threads and the versions the timings depend on."""
    cpu = platform.processor() or "?"
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        for line in lscpu.splitlines():
            if line.startswith("Model name"):
                cpu = line.split(":", 1)[1].strip()
    except OSError:
        pass
    return {
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "numba_threads": numba.get_num_threads(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "scipy": __import__("scipy").__version__,
    }


def provenance() -> dict:
    """The commit and the hashes of the engine sources: the figures belong to exactly these."""
    root = Path(_k.__file__).resolve().parent
    files = ("kernels.py", "integrator.py")
    return {
        "git_head": git("rev-parse", "--short", "HEAD", cwd=root) or "?",
        **{f: hashlib.sha256((root / f).read_bytes()).hexdigest()[:12] for f in files},
    }


def cpu_snapshot() -> tuple[float, float, float]:
    """(machine busy CPU seconds, this process's and its children's CPU seconds, wall time)."""
    try:
        with open("/proc/stat", encoding="ascii") as fh:
            fields = [int(v) for v in fh.readline().split()[1:]]
        # user nice system idle iowait irq softirq steal: busy = all but idle and iowait
        busy = (sum(fields[:8]) - fields[3] - fields[4]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError):
        busy = float("nan")
    own = sum(os.times()[:4])
    return busy, own, time.perf_counter()


def foreign_load(before: tuple[float, float, float]) -> float:
    """Fraction of the machine's CPU that other processes used since ``before``."""
    busy, own, wall = cpu_snapshot()
    foreign = (busy - before[0]) - (own - before[1])
    return max(0.0, foreign / ((wall - before[2]) * (os.cpu_count() or 1)))
