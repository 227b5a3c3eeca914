"""PPO fine-tuning of a distilled student (agents/online/finetune.py, ``train.py --algo ppo --init``):
the warm start is exact, the critic warm-up holds the actor still, the student's input
statistics stay frozen, and bad requests are refused before any folder is written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from agents import load_policy
from agents.cli import main
from agents.files.policy import read_run_config
from agents.online.finetune import ACTOR_PREFIXES, FrozenRunningMeanStd

#: Two families, so the mixture paths are exercised; cheap teacher and design.
SCENARIO = "nominal,load"


@pytest.fixture(scope="module")
def student(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-iteration DAgger student of the observer-PI (2 envs x 360 steps)."""
    out = tmp_path_factory.mktemp("student")
    argv = [
        "--algo",
        "dagger",
        "--teacher",
        "observer_pi",
        "--labels",
        "500",
        "--scenario",
        SCENARIO,
        "--n-envs",
        "2",
        "--design",
        "residual",
        "--history",
        "2",
        "--out",
        str(out),
        "--name",
        "s",
        "--no-progress",
        "--verbose",
        "0",
        "--hyperparams",
        "n_updates=30",
        "eval_episodes=1",
    ]
    assert main(argv) == 0
    return out / "s"


def _finetune(student: Path, out: Path, name: str, *extra: str) -> Path:
    argv = [
        "--algo",
        "ppo",
        "--init",
        str(student),
        "--scenario",
        SCENARIO,
        "--seed",
        "3",
        "--timesteps",
        "1024",
        "--n-envs",
        "4",
        "--out",
        str(out),
        "--name",
        name,
        "--no-progress",
        "--verbose",
        "0",
        "--hyperparams",
        "n_steps=128",
        "batch_size=128",
        "n_epochs=2",
        "eval_freq=100000",
        "eval_episodes=1",
        "checkpoint_freq=0",
        *extra,
    ]
    assert main(argv) == 0
    return out / name


def _actor(policy: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in policy.state_dict().items() if k.startswith(ACTOR_PREFIXES)}


def test_the_warm_start_acts_as_the_student(student: Path, tmp_path: Path) -> None:
    """With the critic warm-up longer than the run, the fine-tuned policy is the student:
    the same actions on the same observations, the same first validation row."""
    run = _finetune(student, tmp_path, "warm", "critic_warmup=100000")
    config = read_run_config(run)
    assert config["design"]["name"] == "residual" and config["history"] == 2
    assert config["init"]["from_algo"] == "dagger"
    assert config["init"]["from_teacher"] == "observer_pi"
    a, b = load_policy(student, best=True), load_policy(run)
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, size=(64, a.design.obs_size)).astype(np.float32)
    # the design's input normalisation and the actor's weights: equal at the end of the run
    assert a.normalizer is not None and b.normalizer is not None
    np.testing.assert_array_equal(a.normalizer.mean, b.normalizer.mean)
    np.testing.assert_array_equal(a.normalizer.var, b.normalizer.var)
    with torch.no_grad():
        ya = a.model.predict(obs, deterministic=True)[0]
        yb = b.model.predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(ya, yb)
    # the student's own validation is the run's first row, at step 0
    rows = (run / "logs" / "validation.csv").read_text().splitlines()
    first = rows[1].split(",")
    student_rows = (student / "logs" / "validation.csv").read_text().splitlines()
    assert first[0] == "0" and first[6] == student_rows[-1].split(",")[6]


def test_without_warm_up_the_actor_moves(student: Path, tmp_path: Path) -> None:
    run = _finetune(student, tmp_path, "moves")
    a, b = load_policy(student, best=True), load_policy(run)
    sa, sb = _actor(a.model.policy), _actor(b.model.policy)
    moved = [k for k in sa if k != "log_std" and not torch.equal(sa[k], sb[k])]
    assert moved, "PPO did not update the actor"
    # the input statistics never update: the actor reads what it was trained on
    assert a.normalizer is not None and b.normalizer is not None
    np.testing.assert_array_equal(a.normalizer.mean, b.normalizer.mean)


def test_frozen_statistics_do_not_update() -> None:
    rms = FrozenRunningMeanStd(shape=(3,))
    rms.mean, rms.var = np.ones(3), 2 * np.ones(3)
    rms.update(np.zeros((10, 3)))
    np.testing.assert_array_equal(rms.mean, np.ones(3))
    np.testing.assert_array_equal(rms.var, 2 * np.ones(3))


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--algo", "sac"], "--init fine-tunes with ppo"),
        (["--algo", "ppo", "--design", "window"], "fixes `design`"),
        (["--algo", "ppo", "--history", "5"], "fixes `history`"),
        (["--algo", "dagger"], "--init"),
        (["--algo", "ppo", "--hyperparams", "privileged_critic=true"], "privileged_critic"),
    ],
)
def test_bad_init_requests_are_refused(
    student: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    message: str,
) -> None:
    out = tmp_path / "out"
    code = main([*argv, "--init", str(student), "--scenario", SCENARIO, "--out", str(out)])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_init_needs_a_run_and_warm_up_needs_init(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["--algo", "ppo", "--init", str(tmp_path / "nope"), "--out", str(tmp_path)]) == 2
    assert "--init" in capsys.readouterr().err
    out = tmp_path / "out"
    assert main(["--algo", "ppo", "--hyperparams", "critic_warmup=10", "--out", str(out)]) == 2
    assert "critic_warmup" in capsys.readouterr().err
    assert not out.exists()


def test_the_comparison_counts_a_fine_tuning_on_top_of_its_student(
    student: Path, tmp_path: Path
) -> None:
    from agents.sweep.compare import read_curves

    run = _finetune(student, tmp_path, "ft_s0", "critic_warmup=100000")
    curves = read_curves(tmp_path)["ft"][0]
    config = read_run_config(student)
    # the first row is the student itself, at the student's cost
    assert curves["steps"][0] == config["num_timesteps"]
    assert curves["labels"][0] == config["labels_used"] > 0
    assert curves["wall"][0] >= config["wall_time_s"]
    assert read_run_config(run)["init"]["from_num_timesteps"] == config["num_timesteps"]
