"""Fine-tuning that keeps its prior (agents/online/regularised.py) and the training env that
configures a declaration-reading design per scenario (agents/env/vec_env.py).

The penalty must pull the fine-tuned actor toward the frozen student (a run with a large weight
stays closer to it than the same run without), the actor's learning rate must ramp from zero
after the warm-up, a resumed run must find its prior again, and PPO on a mixture must feed the
``physical`` design the declarations of each block's scenario, as deployment does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from agents import load_policy
from agents.env.designs import make_design
from agents.env.mixture import Mixture
from agents.env.vec_env import AlkylationSB3VecEnv
from agents.files.policy import read_run_config
from agents.online.regularised import PriorRegularisedPPO
from alkyl_gym.env import AlkylationVectorEnv
from tests.test_finetune import _finetune, student  # noqa: F401  (the module's fixture)


def _action_gap(a: Path, b: Path) -> float:
    """Mean squared difference of two policies' deterministic actions on shared inputs."""
    pa, pb = load_policy(a, best=a.name == "s"), load_policy(b)
    obs = np.random.default_rng(0).normal(size=(256, pa.design.obs_size)).astype(np.float32)
    with torch.no_grad():
        ya = pa.model.predict(obs, deterministic=True)[0]
        yb = pb.model.predict(obs, deterministic=True)[0]
    return float(np.mean((ya - yb) ** 2))


def test_the_penalty_holds_the_actor_near_its_prior(student: Path, tmp_path: Path) -> None:  # noqa: F811
    """Same seed and budget: a large KL weight keeps the actor closer to the student."""
    free = _finetune(student, tmp_path, "free", "learning_rate=0.003")
    held = _finetune(
        student, tmp_path, "held", "learning_rate=0.003", "prior_coef=1000", "prior_half_life=0"
    )
    gap_free, gap_held = _action_gap(student, free), _action_gap(student, held)
    assert gap_free > 0 and gap_held < 0.5 * gap_free, (gap_free, gap_held)
    config = read_run_config(held)
    assert config["hyperparams"]["prior_coef"] == 1000


def test_the_actor_ramps_from_zero_after_the_warm_up(student: Path, tmp_path: Path) -> None:  # noqa: F811
    """With the ramp longer than the run after a warm-up, the actor has barely moved, and the
    schedules say 0 before the warm-up ends and rise linearly after it."""
    model = PriorRegularisedPPO(
        "MlpPolicy", "Pendulum-v1", n_steps=64, batch_size=64, actor_ramp=100, critic_warmup=50
    )
    model.num_timesteps = 40
    assert model.actor_lr_scale() == 0.0
    model.num_timesteps = 100
    assert model.actor_lr_scale() == pytest.approx(0.5)
    model.num_timesteps = 1000
    assert model.actor_lr_scale() == 1.0
    groups = {g["name"]: g for g in model.policy.optimizer.param_groups}
    assert set(groups) == {"actor", "critic"}
    n_params = sum(p.numel() for p in model.policy.parameters())
    assert sum(p.numel() for g in groups.values() for p in g["params"]) == n_params
    decay = PriorRegularisedPPO(
        "MlpPolicy", "Pendulum-v1", n_steps=64, prior_coef=8.0, prior_half_life=10, critic_warmup=5
    )
    decay.num_timesteps = 25
    assert decay.prior_weight() == pytest.approx(2.0)


def test_a_resumed_run_finds_its_prior(student: Path, tmp_path: Path) -> None:  # noqa: F811
    from agents.cli import main

    run = _finetune(student, tmp_path, "res", "prior_coef=10", "actor_ramp=512")
    argv = ["--resume", str(run), "--timesteps", "512", "--no-progress", "--verbose", "0"]
    assert main(argv) == 0
    assert read_run_config(run)["num_timesteps"] >= 1536


def test_bad_prior_settings_are_refused(student: Path, tmp_path: Path) -> None:  # noqa: F811
    from agents.cli import main

    base = ["--algo", "ppo", "--scenario", "nominal", "--out", str(tmp_path), "--no-progress"]
    assert main([*base, "--hyperparams", "prior_coef=1.0"]) == 2  # no --init
    assert main([*base, "--init", str(student), "--hyperparams", "prior_coef=-1"]) == 2
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("family", ["delayed", "cascade"])
def test_ppo_configures_the_physical_design_per_scenario(family: str) -> None:
    """The training env's rows for a block equal those of the design configured for that
    block's env (as deployment configures it); the unconfigured design's rows differ."""
    pytest.importorskip("casadi")
    spec = {"name": "physical", "scale": 5.0}
    venv = AlkylationSB3VecEnv(
        4, scenario=Mixture.parse(f"nominal,{family}"), design=spec, history=2
    )
    venv.seed(7)
    rows = [venv.reset()]
    ref_env = AlkylationVectorEnv(num_envs=2, scenario=family, split="train", history=0)
    obs, _ = ref_env.reset(seed=[9, 10])
    configured = make_design(spec, history=2).for_env(ref_env)  # type: ignore[attr-defined]
    plain = make_design(spec, history=2)
    st, st0 = configured.init_state(2), plain.init_state(2)
    ref, ref0 = [configured.observe(st, obs)], [plain.observe(st0, obs)]
    rng = np.random.default_rng(0)
    for _ in range(12):
        a = rng.uniform(-0.3, 0.3, size=(4, 1)).astype(np.float32)
        window, *_ = venv.step(a)
        rows.append(window)
        obs, *_ = ref_env.step(configured.act(st, a[2:]))
        plain.act(st0, a[2:])
        ref.append(configured.observe(st, obs, np.zeros(2, dtype=bool)))
        ref0.append(plain.observe(st0, obs, np.zeros(2, dtype=bool)))
    got = np.stack([r[2:] for r in rows])
    np.testing.assert_array_equal(got, np.stack(ref))
    assert not np.array_equal(got, np.stack(ref0)), "the declarations change nothing here"


@pytest.mark.parametrize("name", ["challenger_robust", "challenger", "ppo_mixed", "sac_mixed"])
def test_the_fast_deterministic_action_is_sb3s_bit_for_bit(name: str) -> None:
    """``SavedModel.predict``'s shortcut for Gaussian actor-critics gives SB3's own action,
    for one observation and for a batch; other policies (SAC) keep SB3's path."""
    from agents import shipped_agents

    model = load_policy(shipped_agents()[name]).model
    size = model.observation_space.shape[0]
    obs = np.random.default_rng(1).normal(scale=3.0, size=(64, size)).astype(np.float32)
    fast, _ = model.predict(obs, deterministic=True)
    slow, _ = model.policy.predict(obs, deterministic=True)
    np.testing.assert_array_equal(fast, slow)
    for row in obs[:8]:  # one env, as a controller is deployed (its own BLAS path)
        one, _ = model.predict(row, deterministic=True)
        np.testing.assert_array_equal(one, model.policy.predict(row, deterministic=True)[0])
    assert (model._mean_action is None) == (name == "sac_mixed")
