"""The seed plan: every use of episodes draws its own block, for every value the CLIs allow."""

from __future__ import annotations

import itertools

import pytest

from agents.offline import datasets
from agents.online import hyperparams, training
from alkyl_gym.scenarios import (
    RUN_SEED_STRIDE,
    RUN_SEEDS,
    SEED_PLAN,
    TEST_SEEDS,
    TRAIN_SEEDS,
    run_seeds,
    seed_block,
    split_of_seed,
)


def test_the_blocks_are_disjoint_and_inside_their_split():
    for a, b in itertools.combinations(SEED_PLAN.values(), 2):
        overlap = range(max(a.seeds.start, b.seeds.start), min(a.seeds.stop, b.seeds.stop))
        assert len(overlap) == 0, f"{a.name} and {b.name} share seeds {overlap}"
    for block in SEED_PLAN.values():
        whole = TRAIN_SEEDS if block.split == "train" else TEST_SEEDS
        assert block.seeds.start >= whole.start and block.seeds.stop <= whole.stop, block.name
        assert {split_of_seed(block.seeds.start), split_of_seed(block.seeds.stop - 1)} == {
            block.split
        }


def test_every_allowed_run_seed_trains_inside_the_training_block():
    """The largest run seed with the most sub-envs (n_envs is bounded by the stride) stays in
    the training block; so no run, whatever its --seed, draws a dataset's or validation's
    episodes (seeds 500..580 once drew the datasets' and 800 the reward balance's)."""
    training_seeds = seed_block("training").seeds
    for seed in (RUN_SEEDS.start, RUN_SEEDS.stop - 1):
        got = run_seeds(seed, RUN_SEED_STRIDE)
        assert got[0] in training_seeds and got[-1] in training_seeds
    assert RUN_SEEDS.stop * RUN_SEED_STRIDE == training_seeds.stop
    assert hyperparams.SEED_STRIDE == RUN_SEED_STRIDE


@pytest.mark.parametrize("bad", [-1, RUN_SEEDS.stop, 800, True, 1.5])
def test_a_run_seed_outside_the_plan_is_refused(bad):
    with pytest.raises(ValueError, match="seed"):
        run_seeds(bad, 8)
    with pytest.raises(hyperparams.TrainingError, match=r"0\.\.499"):
        hyperparams.check_run_seed(bad)


def test_the_users_of_seeds_read_the_plan():
    """The constants each module draws from are the plan's blocks, and their sizes fit."""
    assert hyperparams.VALIDATION_SEED_START == seed_block("validation").start
    # eval_episodes is bounded by check_hyperparams at 10,000: inside the validation block
    assert 10_000 <= seed_block("validation").size
    assert training.BALANCE_SEED_START == seed_block("reward_balance").start
    assert training.BALANCE_EPISODES <= seed_block("reward_balance").size
    for kind in datasets.KINDS:
        block = seed_block(f"dataset.{kind}")
        assert datasets.SEED_STARTS[kind] == block.start and datasets.SEED_BLOCK <= block.size
    assert datasets.REFERENCE_SEED_START == seed_block("dataset.references").start


def test_a_block_refuses_to_run_past_its_end():
    block = seed_block("reward_balance")
    assert block.take(3, offset=block.size - 3)[-1] == block.seeds.stop - 1
    with pytest.raises(ValueError, match="reward_balance block"):
        block.take(4, offset=block.size - 3)
    with pytest.raises(ValueError, match="no seed block"):
        seed_block("validaton")
