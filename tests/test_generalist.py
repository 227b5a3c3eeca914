"""The shipped generalist: offset-free after sustained upsets it was never trained on.

Two scenarios built here and nowhere in training (``agents.sweep.compare.OFFSET_SCENARIOS``): a +35 %
propylene step at 900 s on a plant whose heat transfer is 25 % below the model's, and a −4 K
feed-temperature step. A controller without integral action settles off the setpoint and stays
there (the window agents: 0.2–2 K, agents/README.md); the generalist must hold the setpoint to
within 0.05 K, on average over the last 10 minutes of the hour.
"""

from __future__ import annotations

import pytest

from agents import load_policy, shipped_agents
from agents.env.designs import ResidualDesign
from agents.sweep.compare import OFFSET_SCENARIOS, offset_test

#: The bound on the mean |T - T_ref| over the last 10 minutes [K]: within it the loop is
#: offset-free in practice (a refinery asks for the temperature within 1 °C).
MAX_OFFSET = 0.05


@pytest.fixture(scope="module")
def generalist():
    shipped = shipped_agents()
    assert "generalist" in shipped, f"no generalist in {sorted(shipped)}"
    return load_policy(shipped["generalist"])


def test_generalist_is_the_offset_free_residual(generalist):
    design = generalist.design
    assert isinstance(design, ResidualDesign) and design.observer_input == "pi_share"


@pytest.mark.parametrize("scenario", list(OFFSET_SCENARIOS))
def test_generalist_holds_the_setpoint_after_a_sustained_upset(generalist, scenario):
    offset = offset_test(generalist)[scenario]
    assert offset <= MAX_OFFSET, f"{scenario}: mean |e| over the last 10 min {offset:.3f} K"
