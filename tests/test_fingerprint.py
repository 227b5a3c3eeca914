"""Training fingerprint: short seeded SAC, PPO and PPO-residual runs repeat their stored numbers.

The shipped agents are reproducible from their recorded commands only while nothing under them
changes behaviour. These tiny runs (``tests/make_fingerprint.py``: one thread, 16-unit nets,
1,500 and 2,048 steps) catch such a change when it is made: a new env version, scenario draw,
observation, reward, penalty, integrator result, training default or dependency all move the
validation ISEC or the trained policy's first coolant moves.
"""

from __future__ import annotations

import json
from pathlib import Path

import make_fingerprint as fp
import numpy as np
import pytest

from agents.training import versions as fp_versions

STORED = json.loads(fp.FINGERPRINT_PATH.read_text())

ADVICE = (
    "a short seeded {algo} run no longer repeats tests/data/training_fingerprint.json: {what}. "
    "The behaviour under the agents changed (env, scenarios, observation, reward, training code "
    "or a dependency), so the shipped agents' recorded commands no longer reproduce them. "
    "Retrain and re-ship the agents that change affects (agents/trained/index.yml), or, if the "
    "change is meant, regenerate on purpose with `python tests/make_fingerprint.py` and say why "
    "in the commit (stored at commit {commit}, versions {versions}). If nothing changed but the "
    "machine (this one: {here}), the CPU's floating-point paths can move a run as well: "
    "sac_mixed's command at its own commit gives 923.194 here against its recorded 927.898."
)


@pytest.mark.parametrize("algo", list(fp.RUNS))
def test_short_seeded_training_run_repeats_its_fingerprint(algo: str, tmp_path: Path) -> None:
    stored = STORED["runs"][algo]
    made_on = STORED["versions"].get("torch_cpu_capability")
    here_cpu = fp_versions().get("torch_cpu_capability")
    if made_on != here_cpu:
        # torch picks its kernels by instruction set, and a seeded run moves with them: the
        # stored numbers say nothing about another CPU class (regenerate them there)
        pytest.skip(f"fingerprint stored on a {made_on} CPU, this one is {here_cpu}")
    got = fp.fingerprint(algo, tmp_path)

    def advice(what: str) -> str:
        here = {k: v for k, v in fp_versions().items() if k in ("machine", "torch_cpu_capability")}
        return ADVICE.format(
            algo=algo, what=what, commit=STORED["made_at_commit"], versions=STORED["versions"],
            here=here,
        )  # fmt: skip

    assert got["timesteps"] == stored["timesteps"], advice(
        f"{got['timesteps']} steps, stored {stored['timesteps']}"
    )
    # the same machine and versions repeat a seeded run bit for bit; the tolerances only allow
    # for the validation log's six digits and another BLAS's round-off
    isec, ref = got["validation_mean_isec"], stored["validation_mean_isec"]
    assert isec == pytest.approx(ref, rel=1e-5), advice(f"validation ISEC {isec}, stored {ref}")
    moves, ref_moves = np.asarray(got["coolant"]), np.asarray(stored["coolant"])
    worst = int(np.argmax(np.abs(moves - ref_moves)))
    assert np.allclose(moves, ref_moves, rtol=0.0, atol=1e-6), advice(
        f"coolant move {worst} is {moves[worst]:.6f} K, stored {ref_moves[worst]:.6f} K"
    )


def test_the_fingerprint_can_fail(tmp_path: Path) -> None:
    """Another seed is another run: the comparison is not blind."""
    got = fp.fingerprint("ppo", tmp_path, seed=fp.SEED + 1)
    assert not np.allclose(got["coolant"], STORED["runs"]["ppo"]["coolant"], rtol=0.0, atol=1e-6)
