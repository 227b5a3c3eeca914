"""Training fingerprint: short seeded SAC, PPO and PPO-residual runs repeat their stored numbers.

The shipped agents are reproducible from their recorded commands only while nothing under them
changes behaviour. These tiny runs (``tests/make_fingerprint.py``: one thread, 16-unit nets,
1,500 and 2,048 steps) catch such a change when it is made: a new env version, scenario draw,
observation, reward, penalty, integrator result, training default or dependency all move the
validation ISEC or the trained policy's first coolant moves.

What reproduces how (docs/reproducibility.md): on one machine a seeded run repeats bit for bit
(checked here against a second run in the same session). Against the stored numbers, made on
another machine, the runs are pinned to MKL's cross-CPU code path (``MKL_CBWR=COMPATIBLE``, in
a subprocess) and compared to float32 resolution: the coolant to 16 float32 ulps of the action
scale (the coolant's half-range, 12.5 K: 2.4e-5 K), the validation ISEC to 1e-5 (its log's six
digits). A changed env, reward or training default moves them by orders of magnitude more.
"""

from __future__ import annotations

import json
from pathlib import Path

import make_fingerprint as fp
import numpy as np
import pytest
from numerics import float32_resolution

from agents.online.training import versions as fp_versions
from alkyl_gym.env import EnvConfig

STORED = json.loads(fp.FINGERPRINT_PATH.read_text())

#: the coolant moves' tolerance: 16 float32 ulps of the action's scale (the coolant half-range)
COOLANT_ATOL = float32_resolution(EnvConfig().u_half, ulps=16)


@pytest.fixture(scope="module")
def pinned_runs() -> dict:
    """The tiny runs, made once in a fresh interpreter with MKL pinned (tests/make_fingerprint)."""
    return fp.fingerprint_in_subprocess()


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
def test_short_seeded_training_run_repeats_its_fingerprint(algo: str, pinned_runs: dict) -> None:
    stored = STORED["runs"][algo]
    made_on = STORED["versions"].get("torch_cpu_capability")
    here_cpu = fp_versions().get("torch_cpu_capability")
    if made_on != here_cpu:
        # torch picks its kernels by instruction set, and a seeded run moves with them: the
        # stored numbers say nothing about another CPU class (regenerate them there)
        pytest.skip(f"fingerprint stored on a {made_on} CPU, this one is {here_cpu}")
    assert STORED.get("pinned_env") == fp.PINNED_ENV, "regenerate: python tests/make_fingerprint.py"
    got = pinned_runs[algo]

    def advice(what: str) -> str:
        here = {k: v for k, v in fp_versions().items() if k in ("machine", "torch_cpu_capability")}
        return ADVICE.format(
            algo=algo,
            what=what,
            commit=STORED["made_at_commit"],
            versions=STORED["versions"],
            here=here,
        )

    assert got["timesteps"] == stored["timesteps"], advice(
        f"{got['timesteps']} steps, stored {stored['timesteps']}"
    )
    # the same machine and versions repeat a seeded run bit for bit (the test below); against
    # numbers made on another CPU, the tolerances allow the validation log's six digits and
    # float32 round-off
    isec, ref = got["validation_mean_isec"], stored["validation_mean_isec"]
    assert isec == pytest.approx(ref, rel=1e-5), advice(f"validation ISEC {isec}, stored {ref}")
    moves, ref_moves = np.asarray(got["coolant"]), np.asarray(stored["coolant"])
    worst = int(np.argmax(np.abs(moves - ref_moves)))
    assert np.allclose(moves, ref_moves, rtol=0.0, atol=COOLANT_ATOL), advice(
        f"coolant move {worst} is {moves[worst]:.6f} K, stored {ref_moves[worst]:.6f} K"
    )


def test_the_fingerprint_can_fail(tmp_path: Path) -> None:
    """Another seed is another run: the comparison is not blind at its tolerance."""
    got = fp.fingerprint("ppo", tmp_path, seed=fp.SEED + 1)
    ref = STORED["runs"]["ppo"]["coolant"]
    assert not np.allclose(got["coolant"], ref, rtol=0.0, atol=COOLANT_ATOL)


def test_a_seeded_run_repeats_bit_for_bit_on_the_same_machine(tmp_path: Path) -> None:
    """Where the reference is made on this machine in this run, the check is exact."""
    first = fp.fingerprint("ppo_residual", tmp_path / "a")
    second = fp.fingerprint("ppo_residual", tmp_path / "b")
    assert first == second


def test_the_pinned_runs_do_not_depend_on_mkls_instruction_set(pinned_runs: dict) -> None:
    """The pin is what makes the stored numbers hold on another CPU: MKL restricted to AVX2 (the
    path it takes on many AMD CPUs, and on Intel CPUs without AVX-512) gives the same bits as
    its default path when pinned; unpinned it moved SAC's coolant by 2.2e-6 K on the
    development machine."""
    avx2 = fp.fingerprint_in_subprocess(algos=["sac"], env={"MKL_ENABLE_INSTRUCTIONS": "AVX2"})
    assert avx2["sac"] == pinned_runs["sac"]
