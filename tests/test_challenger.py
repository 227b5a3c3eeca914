"""The shipped challenger: trained with what the simulator knows, deployed on what a plant shows.

Its teacher read the plant's hidden state during training; the shipped policy must read exactly
what the non-privileged NMPC reads (the observation), hold the setpoint after sustained upsets
that no training family contains (``agents.sweep.compare.OFFSET_SCENARIOS``), and say in the index
how to repeat it (command, seed, commit, env id, teacher and label budget).
"""

from __future__ import annotations

import pytest

pytest.importorskip("casadi")

from agents import load_policy, shipped_agents
from agents.env.designs import ResidualDesign
from agents.sweep.compare import OFFSET_SCENARIOS, offset_test
from alkyl_gym import yaml_io
from tests.test_features import assert_acts_without_privileged_info
from tests.test_generalist import MAX_OFFSET


@pytest.fixture(scope="module")
def challenger():
    shipped = shipped_agents()
    assert "challenger" in shipped, f"no challenger in {sorted(shipped)}"
    return load_policy(shipped["challenger"])


def test_the_index_says_how_to_repeat_it() -> None:
    from agents import INDEX_FILE

    entry = yaml_io.load(INDEX_FILE.read_text())["agents"]["challenger"]
    for key in ("command", "seed", "commit", "env_id", "teacher", "label_budget", "labels_used"):
        assert entry.get(key) not in (None, "", "unknown"), key
    assert entry["env_id"] == "Alkylation-v1"
    # the teacher is privileged, the labels were spent, the command names both
    assert entry["teacher"] == "nmpc_oracle" and entry["labels_used"] > 0
    assert f"--teacher {entry['teacher']}" in entry["command"]
    assert entry["wall_time_s"] <= 3600  # trained in at most 60 min, labels included


def test_the_challenger_is_offset_free_by_construction(challenger) -> None:
    design = challenger.design
    assert isinstance(design, ResidualDesign) and design.observer_input == "pi_share"


@pytest.mark.parametrize("scenario", ["noisy", "delayed", "shifted"])
def test_the_challenger_reads_nothing_privileged(challenger, scenario) -> None:
    assert_acts_without_privileged_info(challenger, scenario, [900_020, 900_021])


@pytest.mark.parametrize("scenario", list(OFFSET_SCENARIOS))
def test_the_challenger_holds_the_setpoint_after_a_sustained_upset(challenger, scenario) -> None:
    offset = offset_test(challenger)[scenario]
    assert offset <= MAX_OFFSET, f"{scenario}: mean |e| over the last 10 min {offset:.3f} K"
