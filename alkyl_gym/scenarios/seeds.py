"""Disjoint episode seeds for training and testing.

The env draws an episode from its ``np_random`` (seeded by ``reset(seed=s)``), so train and test
episodes are disjoint by construction only if their seeds are: training uses
:data:`TRAIN_SEEDS` and evaluation on the ``test`` split uses :data:`TEST_SEEDS`.
"""

from __future__ import annotations

TRAIN_SEEDS = range(0, 1_000_000)
TEST_SEEDS = range(10_000_000, 11_000_000)
_RANGES = {"train": TRAIN_SEEDS, "test": TEST_SEEDS}


def episode_seeds(split: str, n: int, start: int = 0) -> list[int]:
    """``n`` seeds of ``split`` (``"train"`` or ``"test"``), from its ``start``-th seed on.

    >>> episode_seeds("test", 3)
    [10000000, 10000001, 10000002]
    """
    if split not in _RANGES:
        raise ValueError(f"`split` must be one of {', '.join(_RANGES)}, got {split!r}")
    seeds = _RANGES[split]
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise ValueError(f"`n` must be a non-negative integer, got {n!r}")
    if isinstance(start, bool) or not isinstance(start, int) or start < 0:
        raise ValueError(f"`start` must be a non-negative integer, got {start!r}")
    if start + n > len(seeds):
        raise ValueError(
            f"the {split} split has {len(seeds)} seeds; asked for {start}..{start + n - 1}"
        )
    return list(seeds[start : start + n])


def split_of_seed(seed: int) -> str | None:
    """``"train"`` or ``"test"`` if ``seed`` belongs to that split's range, else ``None``."""
    for split, seeds in _RANGES.items():
        if seed in seeds:
            return split
    return None
