"""Disjoint episode seeds for training and testing, and the seed plan that divides them.

The env draws an episode from its ``np_random`` (seeded by ``reset(seed=s)``), so train and test
episodes are disjoint by construction only if their seeds are: training uses
:data:`TRAIN_SEEDS` and evaluation on the ``test`` split uses :data:`TEST_SEEDS`.

Within the train split, every use of episodes has its own named block (:data:`SEED_PLAN`), so
that no two uses draw the same episodes: a run's training sub-envs, validation, the reward
balance, each offline dataset kind, the baselines' tuning. ``tests/test_seeds.py`` proves the
blocks disjoint over every value the command lines allow.
"""

from __future__ import annotations

from dataclasses import dataclass

TRAIN_SEEDS = range(0, 1_000_000)
TEST_SEEDS = range(10_000_000, 11_000_000)
_RANGES = {"train": TRAIN_SEEDS, "test": TEST_SEEDS}


@dataclass(frozen=True)
class SeedBlock:
    """``size`` consecutive seeds of ``split`` from its ``start``-th on, for one use."""

    name: str
    split: str
    start: int
    size: int
    purpose: str

    @property
    def seeds(self) -> range:
        """The block's seeds (the values given to ``reset(seed=...)``)."""
        first = _RANGES[self.split][self.start]
        return range(first, first + self.size)

    def take(self, n: int, offset: int = 0) -> list[int]:
        """``n`` seeds of the block from its ``offset``-th on; ValueError past its end."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"`n` must be a non-negative integer, got {n!r}")
        if (
            isinstance(offset, bool)
            or not isinstance(offset, int)
            or not 0 <= offset <= self.size - n
        ):
            raise ValueError(
                f"the {self.name} block has {self.size} seeds; asked for {offset}..{offset + n - 1}"
            )
        return episode_seeds(self.split, n, start=self.start + offset)


#: A run's seed ``s`` trains its sub-env ``i`` on the train split's seed ``s * RUN_SEED_STRIDE + i``.
RUN_SEED_STRIDE = 1000
#: The run seeds that ``train.py --seed`` accepts: their sub-envs fill the ``training`` block.
RUN_SEEDS = range(0, 500)

#: Every use of episode seeds, by name; the train split's blocks are disjoint from one another.
SEED_PLAN: dict[str, SeedBlock] = {
    b.name: b
    for b in (
        SeedBlock(
            "training",
            "train",
            0,
            len(RUN_SEEDS) * RUN_SEED_STRIDE,
            "a run's training sub-envs (run seed s, sub-env i: s * 1000 + i)",
        ),
        SeedBlock("dataset.historian", "train", 500_000, 20_000, "offline dataset: historian"),
        SeedBlock("dataset.step-tests", "train", 520_000, 20_000, "offline dataset: step tests"),
        SeedBlock("dataset.expert", "train", 540_000, 20_000, "offline dataset: expert"),
        SeedBlock("dataset.random", "train", 560_000, 20_000, "offline dataset: random"),
        SeedBlock(
            "dataset.references",
            "train",
            580_000,
            20_000,
            "the offline datasets' normalised-score references",
        ),
        SeedBlock(
            "tuning", "train", 600_000, 100_000, "the baselines' grid search (baselines.tune)"
        ),
        SeedBlock(
            "reward_balance",
            "train",
            800_000,
            50_000,
            "each family's observer-PI cost for reward_balance",
        ),
        SeedBlock(
            "teacher_labels",
            "train",
            850_000,
            50_000,
            "the teacher-label benchmark (benchmarks/teacher_labels.py)",
        ),
        SeedBlock(
            "validation",
            "train",
            900_000,
            100_000,
            "agents' validation during training (train.py's eval_episodes)",
        ),
        SeedBlock("test", "test", 0, len(TEST_SEEDS), "the leaderboard's held-out test split"),
    )
}


def seed_block(name: str) -> SeedBlock:
    """The block :data:`SEED_PLAN` names ``name``; ValueError naming the blocks otherwise."""
    if name not in SEED_PLAN:
        raise ValueError(f"no seed block {name!r}; the plan has {', '.join(SEED_PLAN)}")
    return SEED_PLAN[name]


def run_seeds(seed: int, n: int) -> list[int]:
    """The training seeds of run seed ``seed`` for ``n`` sub-envs (or episodes, DAgger's)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed not in RUN_SEEDS:
        raise ValueError(
            f"`seed` must be an integer in {RUN_SEEDS.start}..{RUN_SEEDS.stop - 1}, got {seed!r}"
        )
    if not 0 <= n <= RUN_SEED_STRIDE:
        raise ValueError(f"a run has {RUN_SEED_STRIDE} training seeds; asked for {n}")
    return seed_block("training").take(n, offset=seed * RUN_SEED_STRIDE)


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
