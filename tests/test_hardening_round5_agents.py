"""Regression tests for the faults a fifth round of hostile input found in the agents' side
(agent configs without bounds, interrupts half-handled, holes in the seed plan, datasets
checked too late): each fails on the code before its fix.

docs/bad_input.md ("Round 5 (agents, train.py, datasets)") lists every case with what it now gets.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
import yaml

import agents
from agents import cli
from agents.files.policy import MAX_CONFIG_BYTES

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "agents" / "trained"
DISTRIBUTION = str(ROOT / "agents" / "data" / "physical_distribution.yaml")


def _agent_folder(where: Path, source: str = "challenger", **config_changes) -> Path:
    """A copy of a shipped agent at ``where`` with ``config.yml``'s top-level fields changed
    (a mapping value is merged into the field's mapping)."""
    shutil.copytree(SHIPPED / source, where)
    path = where / "config.yml"
    config = yaml.safe_load(path.read_text())
    for key, value in config_changes.items():
        if isinstance(value, dict) and isinstance(config.get(key), dict):
            config[key] = {**config[key], **value}
        else:
            config[key] = value
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return where


# --- 2. agent configs without bounds ----------------------------------------------------------
@pytest.mark.parametrize(
    ("design", "message"),
    [
        ({"delay": 2000}, r"`delay` must be an integer in 0\.\.100 \[samples\], got 2000"),
        ({"lag_tau": 1e9}, r"`lag_tau` must be a number in 0\.\.3600 \[s\], got 1000000000\.0"),
        ({"q_d": 1e300}, r"`q_d` must be a number in 1e-12\.\.1e\+06, got 1e\+300"),
        ({"scale": 1e300}, r"`scale` must be a number in 0\.\.25 \[K\], got 1e\+300"),
        ({"bank": [{"q_d": 1e-3}] * 9}, r"`bank` must be a list of at most 8 filter settings"),
        ({"bank": [{"q_d": 0.0}]}, r"`bank\[0\]\.q_d` must be a number in 1e-12"),
        ({"base": {"Kc": -1e300}}, r"`base\.Kc` must be a number in -10000\.\.10000, got -1e\+300"),
    ],
    ids=["delay", "lag", "noise", "scale", "bank-size", "bank-noise", "observer-gain"],
)
def test_a_design_setting_out_of_its_range_is_refused_at_load(design, message, tmp_path):
    folder = _agent_folder(tmp_path / "agent", design=design)
    with pytest.raises(ValueError, match=message):
        agents.load_policy(folder)


@pytest.mark.parametrize(
    ("name", "setting", "message"),
    [
        ("physical", {"noise_std": 50.0}, r"`noise_std` must be a number in 0\.\.10 \[K\]"),
        ("physical", {"rate_limit": 1e-300}, r"`rate_limit` must be a number in 1e-06\.\.1e\+06"),
        ("integral", {"i_scale": 1e-300}, r"`i_scale` must be a number in 0\.001\.\.1e\+06"),
        ("integral", {"i_max": 1e300}, r"`i_max` must be a number in 0\.\.1e\+06"),
        ("incremental", {"du_max": 1e300}, r"`du_max` must be a number in 0\.\.25 \[K\]"),
    ],
)
def test_every_design_bounds_its_settings(name, setting, message):
    from agents.env.designs import make_design

    with pytest.raises(ValueError, match=message):
        make_design(name, **setting)


@pytest.mark.parametrize("scenario", ["nominal", DISTRIBUTION], ids=["dagger", "physical-dagger"])
def test_a_design_setting_out_of_its_range_is_one_line_from_train_py(scenario, tmp_path, capsys):
    argv = ["--algo", "dagger", "--labels", "360", "--scenario", scenario, "--out", str(tmp_path)]
    argv += ["--design", "physical", "--hyperparams", "design_kwargs={bank: [{q_d: 0}]}"]
    assert cli.main(argv) == 2
    assert capsys.readouterr().err == (
        "train.py: error: cannot build the run: `bank[0].q_d` must be a number in "
        "1e-12..1e+06, got 0\n"
    )
    assert not any(tmp_path.iterdir())


def test_a_config_over_the_size_limit_is_refused_unread(tmp_path, monkeypatch):
    folder = _agent_folder(tmp_path / "agent")
    path = folder / "config.yml"
    with path.open("a") as f:
        f.write("# " + "x" * MAX_CONFIG_BYTES + "\n")
    read = []
    monkeypatch.setattr(Path, "read_text", lambda self, *a, **k: read.append(self) or "")
    with pytest.raises(ValueError, match=r"larger than a run's config can be \(1,000,000\)"):
        agents.load_policy(folder)
    assert path not in read


@pytest.mark.parametrize(
    "env_kwargs",
    [{"action_units": "kelvin"}, {"u_low": 250.0}, {"dt": 5.0}],
    ids=["kelvin", "coolant-bound", "interval"],
)
def test_env_kwargs_that_change_the_contract_are_refused_at_load(env_kwargs, tmp_path):
    folder = _agent_folder(tmp_path / "agent", hyperparams={"env_kwargs": env_kwargs})
    key = next(iter(env_kwargs))
    with pytest.raises(ValueError, match=rf"`{key}: .*` changes what the agent's observations"):
        agents.load_policy(folder)


def test_env_kwargs_that_change_the_contract_are_refused_by_train_py(tmp_path, capsys):
    argv = ["--algo", "ppo", "--timesteps", "64", "--out", str(tmp_path), "--no-progress"]
    code = cli.main([*argv, "--hyperparams", "env_kwargs={action_units: kelvin}"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("train.py: error: `env_kwargs`: `action_units: 'kelvin'` changes")
    assert len(err.splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_env_kwargs_that_only_change_the_training_reward_still_load(tmp_path):
    folder = _agent_folder(tmp_path / "agent", hyperparams={"env_kwargs": {"reward_scale": 5.0}})
    assert agents.load_policy(folder).design.name == "estimator"


# --- 6. holes in the seed plan ----------------------------------------------------------------


@pytest.mark.parametrize("seed", [500, 800, 899])
def test_the_physical_dagger_refuses_the_seeds_the_plain_dagger_refuses(seed, tmp_path, capsys):
    argv = ["--algo", "dagger", "--seed", str(seed), "--out", str(tmp_path), "--no-progress"]
    assert cli.main([*argv, "--scenario", "nominal"]) == 2
    plain = capsys.readouterr().err.strip()
    assert cli.main([*argv, "--scenario", DISTRIBUTION]) == 2
    physical = capsys.readouterr().err.strip()
    assert physical == plain == f"train.py: error: `seed` must be an integer in 0..499, got {seed}"
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("start", "episodes"),
    [(0, 4), (900_000, 4), (519_999, 2), (500_000, 1_000_000), (499_999, 1)],
    ids=["training-block", "validation-block", "past-the-end", "past-the-cap", "just-before"],
)
def test_seed_start_stays_inside_the_kinds_block(start, episodes, tmp_path, monkeypatch, capsys):
    from agents.offline import datasets, datasets_cli

    monkeypatch.setattr(datasets, "collect", lambda *a: pytest.fail("collected"))
    argv = ["--episodes", str(episodes), "--seed-start", str(start), "--out", str(tmp_path)]
    assert datasets_cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(
        "agents.datasets: error: historian datasets draw the seed plan's dataset.historian "
        "block, seeds 500000..519999 (20,000 episodes at most)"
    )
    assert f"asks for {start}..{start + episodes - 1}" in err
    assert not any(tmp_path.iterdir())


def test_seed_start_inside_the_block_is_taken():
    from agents.offline.datasets import dataset_seeds

    assert dataset_seeds("historian", 3, 519_997) == [519_997, 519_998, 519_999]
    assert dataset_seeds("random", 2) == [560_000, 560_001]


# --- 7. datasets: the folder checked first, observations inside the space ---------------------
def _fake_collect(calls: list | None = None):
    """``datasets.collect`` without an env: one still episode per seed (a fast stand-in)."""
    import numpy as np

    from agents.offline.datasets import EpisodeRecord

    def collect(kind, family, seeds, batch=64):
        if calls is not None:
            calls.append(list(seeds))
        n = 4
        return [
            EpisodeRecord(
                int(s),
                np.zeros((n + 1, 3), np.float32),
                np.zeros((n, 1), np.float32),
                -np.ones(n),
                np.zeros(n, bool),
                np.r_[np.zeros(n - 1, bool), True],
                {},
            )
            for s in seeds
        ]

    return collect


def _build_cli(root: Path, *flags: str) -> list[str]:
    return ["--scenario", "load", "--episodes", "2", "--out", str(root), *flags]


@pytest.mark.parametrize("out", ["file", "/proc/x", "/dev/full/x"])
def test_a_datasets_folder_that_cannot_be_written_is_refused_before_collecting(
    out, tmp_path, monkeypatch, capsys
):
    pytest.importorskip("minari")
    from agents.offline import datasets, datasets_cli

    if out == "file":
        out = str(tmp_path / "a_file")
        Path(out).write_text("")
    monkeypatch.setattr(datasets, "collect", lambda *a, **k: pytest.fail("collected"))
    assert datasets_cli.main(_build_cli(Path(out))) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"agents.datasets: error: --out {out!r} ")
    assert err.count("\n") == 1 and "Traceback" not in err


def test_an_existing_dataset_is_refused_before_collecting(tmp_path, monkeypatch, capsys):
    pytest.importorskip("minari")
    from agents.offline import datasets, datasets_cli

    monkeypatch.setattr(datasets, "collect", _fake_collect())
    assert datasets_cli.main(_build_cli(tmp_path)) == 0
    monkeypatch.setattr(datasets, "collect", lambda *a, **k: pytest.fail("collected"))
    assert datasets_cli.main(_build_cli(tmp_path)) == 2
    assert "exists (--overwrite replaces it)" in capsys.readouterr().err


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One real historian episode of ``load``, built once for the module."""
    pytest.importorskip("minari")
    pytest.importorskip("torchrl")
    from agents.offline import datasets

    root = tmp_path_factory.mktemp("datasets")
    datasets.build("historian", "load", 1, root)
    return root


def test_observations_outside_the_space_are_refused_naming_the_field(
    dataset_root, tmp_path, capsys
):
    from tests.test_hardening_round4 import _corrupt, _edit_episode

    root = _corrupt(dataset_root, tmp_path, _edit_episode("observations", 3e38))
    out = tmp_path / "runs"
    argv = ["--algo", "bc", "--scenario", "load", "--dataset", "historian"]
    argv += ["--dataset-root", str(root), "--out", str(out), "--hyperparams", "n_updates=2"]
    assert cli.main([*argv, "eval_freq=0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("train.py: error: alkyl_gym/load/historian-v0, episode 0: observation `")
    assert "is 3e+38 at step" in err and "outside the observation space -10..10" in err
    assert err.count("\n") == 1
    assert not out.exists() or not any(out.iterdir())


# --- 5. interrupts: the datasets CLI ------------------------------------------------------------
LOAD_HISTORIAN = "alkyl_gym/load/historian-v0"


def _metadata(root: Path) -> str:
    return (root / LOAD_HISTORIAN / "data" / "metadata.json").read_text()


def _interrupting(signum=None):
    """A ``collect`` that interrupts: raises KeyboardInterrupt, or sends itself ``signum``."""
    import os
    import time

    def collect(*a, **k):
        if signum is None:
            raise KeyboardInterrupt
        os.kill(os.getpid(), signum)
        time.sleep(5)
        pytest.fail(f"signal {signum} did not interrupt the build")

    return collect


def _run(main, argv: list[str]) -> int:
    """``main(argv)``, with an interrupt that escapes it a test failure (not the run's end)."""
    try:
        return main(argv)
    except KeyboardInterrupt:
        pytest.fail("the interrupt escaped main as a traceback")


@pytest.fixture
def sigterm_guard():
    """SIGTERM raises RuntimeError in this process unless the code under test handles it (so
    that a build that does not would fail the test, not end the test run)."""
    import signal

    def unhandled(signum, frame):
        raise RuntimeError("SIGTERM reached the default handler")

    previous = signal.signal(signal.SIGTERM, unhandled)
    yield
    signal.signal(signal.SIGTERM, previous)


@pytest.mark.parametrize("how", ["sigint", "sigterm"])
def test_an_interrupted_overwrite_keeps_the_complete_old_dataset(
    how, tmp_path, monkeypatch, capsys, sigterm_guard
):
    import signal

    pytest.importorskip("minari")
    from agents.offline import datasets, datasets_cli

    monkeypatch.setattr(datasets, "collect", _fake_collect())
    assert datasets_cli.main(_build_cli(tmp_path)) == 0
    old = _metadata(tmp_path)
    capsys.readouterr()
    monkeypatch.setattr(
        datasets, "collect", _interrupting(None if how == "sigint" else signal.SIGTERM)
    )
    assert _run(datasets_cli.main, _build_cli(tmp_path, "--overwrite")) == 130
    err = capsys.readouterr().err
    assert err.startswith("agents.datasets: interrupted: datasets written: none new;")
    assert err.count("\n") == 1 and "Traceback" not in err
    assert _metadata(tmp_path) == old
    assert not list(tmp_path.glob(".staging-*"))


def test_an_interrupt_while_minari_writes_leaves_no_half_written_dataset(
    tmp_path, monkeypatch, capsys
):
    minari = pytest.importorskip("minari")
    from agents.offline import datasets, datasets_cli

    monkeypatch.setattr(datasets, "collect", _fake_collect())
    assert datasets_cli.main(_build_cli(tmp_path)) == 0
    old = _metadata(tmp_path)
    real = minari.create_dataset_from_buffers

    def half(ident, buffers, **kwargs):
        real(ident, buffers[:1], **kwargs)  # one episode on disk, then Ctrl-C
        raise KeyboardInterrupt

    monkeypatch.setattr(minari, "create_dataset_from_buffers", half)
    assert _run(datasets_cli.main, _build_cli(tmp_path, "--overwrite", "--episodes", "3")) == 130
    assert _metadata(tmp_path) == old
    assert not list(tmp_path.glob(".staging-*")) and not list(tmp_path.rglob(".*.old-*"))
    # and a complete overwrite replaces it
    monkeypatch.setattr(minari, "create_dataset_from_buffers", real)
    assert datasets_cli.main(_build_cli(tmp_path, "--overwrite", "--episodes", "3")) == 0
    assert (
        datasets.check_metadata(LOAD_HISTORIAN, tmp_path / LOAD_HISTORIAN / "data")[
            "total_episodes"
        ]
        == 3
    )
    capsys.readouterr()


def test_two_builds_into_one_folder_are_refused_clearly(tmp_path, monkeypatch, capsys):
    pytest.importorskip("minari")
    from agents.offline import dataset_folder, datasets, datasets_cli

    monkeypatch.setattr(datasets, "collect", lambda *a, **k: pytest.fail("collected"))
    with dataset_folder.build_lock(tmp_path):  # the other build, still running
        assert datasets_cli.main(_build_cli(tmp_path)) == 2
    err = capsys.readouterr().err
    assert err.startswith(
        f"agents.datasets: error: another build is writing datasets into '{tmp_path}'"
    )
    assert err.count("\n") == 1


# --- 5. interrupts: train.py, offline training, DAgger --------------------------------------------
def test_ctrl_c_while_train_py_starts_is_one_line(monkeypatch, capsys):
    import runpy
    import sys
    import types

    class Loading(types.ModuleType):
        def __getattr__(self, name):
            if name == "main":
                raise KeyboardInterrupt  # Ctrl-C while `from agents.cli import main` runs
            raise AttributeError(name)

    monkeypatch.setitem(sys.modules, "agents.cli", Loading("agents.cli"))
    try:
        runpy.run_path(str(ROOT / "train.py"), run_name="__main__")
    except SystemExit as end:
        assert end.code == 130
    except KeyboardInterrupt:
        pytest.fail("the interrupt escaped train.py as a traceback")
    err = capsys.readouterr().err
    assert err == "train.py: interrupted while starting: nothing was written\n"


def test_ctrl_c_before_any_trainer_runs_is_one_line(monkeypatch, capsys, tmp_path):
    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert _run(cli.main, ["--out", str(tmp_path)]) == 130
    assert capsys.readouterr().err == "train.py: interrupted before any model was saved\n"


def _interrupt_on_call(monkeypatch, owner, name: str, call: int) -> None:
    """``owner.name`` raises KeyboardInterrupt at its ``call``-th call (1: the first)."""
    real = getattr(owner, name)
    calls = []

    def wrapper(*a, **k):
        calls.append(1)
        if len(calls) == call:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(owner, name, wrapper)


def _offline_argv(root: Path, out: Path) -> list[str]:
    argv = ["--algo", "bc", "--scenario", "load", "--dataset", "historian", "--name", "x"]
    return [*argv, "--dataset-root", str(root), "--out", str(out), "--hyperparams", "n_updates=5"]


def test_an_interrupted_offline_run_keeps_the_actor_it_has(
    dataset_root, tmp_path, monkeypatch, capsys
):
    from agents.offline import learn

    _interrupt_on_call(monkeypatch, learn.Learner, "update", 4)
    out = tmp_path / "runs"
    assert _run(cli.main, [*_offline_argv(dataset_root, out), "eval_freq=0"]) == 130
    err = capsys.readouterr().err
    assert err == f"{out / 'x'}: interrupted: the actor after 3 of 5 updates saved\n"
    config = yaml.safe_load((out / "x" / "config.yml").read_text())
    assert config["interrupted"] == "the actor after 3 of 5 updates"
    assert config["num_updates"] == 3
    agents.load_policy(out / "x")
    agents.load_policy(out / "x", best=True)


def test_an_offline_run_interrupted_before_its_first_update_leaves_no_folder(
    dataset_root, tmp_path, monkeypatch, capsys
):
    from agents.offline import learn

    _interrupt_on_call(monkeypatch, learn.Learner, "update", 1)
    out = tmp_path / "runs"
    assert _run(cli.main, [*_offline_argv(dataset_root, out), "eval_freq=0"]) == 130
    err = capsys.readouterr().err
    assert (
        err
        == f"train.py: interrupted before anything was learnt: {out / 'x'} removed, nothing kept\n"
    )
    assert not (out / "x").exists()


def _dagger_argv(out: Path, teacher: str = "observer_pi", labels: int = 1080) -> list[str]:
    argv = ["--algo", "dagger", "--teacher", teacher, "--labels", str(labels), "--n-envs", "1"]
    argv += ["--design", "window", "--history", "0", "--out", str(out), "--name", "x"]
    return [*argv, "--no-progress", "--verbose", "0", "--hyperparams", "eval_every=0"]


def test_an_interrupted_dagger_run_keeps_the_student_of_its_last_iteration(
    tmp_path, monkeypatch, capsys
):
    from agents.imitation import loop

    _interrupt_on_call(monkeypatch, loop, "fit_student", 3)  # in the third of 3 iterations
    out = tmp_path / "runs"
    assert _run(cli.main, _dagger_argv(out)) == 130
    err = capsys.readouterr().err
    assert err == f"{out / 'x'}: interrupted: the student after 2 of 3 iterations saved\n"
    config = yaml.safe_load((out / "x" / "config.yml").read_text())
    assert config["iterations"] == 2 and config["interrupted"].startswith("the student after 2")
    policy = agents.load_policy(out / "x")
    assert policy.trained_by == "dagger"
    agents.load_policy(out / "x", best=True)


def test_a_dagger_run_interrupted_in_its_first_iteration_leaves_no_folder(
    tmp_path, monkeypatch, capsys
):
    from agents.imitation import loop

    _interrupt_on_call(monkeypatch, loop, "dagger_rollout", 1)
    out = tmp_path / "runs"
    assert _run(cli.main, _dagger_argv(out)) == 130
    assert "interrupted before anything was learnt" in capsys.readouterr().err
    assert not (out / "x").exists()


def _dagger_process(out: Path, teacher: str):
    import subprocess
    import sys

    return subprocess.Popen(
        [sys.executable, str(ROOT / "train.py"), *_dagger_argv(out, teacher, 36000)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _signal_when(proc, ready, signum, timeout: float = 240) -> str:
    """Send ``signum`` to ``proc`` once ``ready()``; its stderr once it has ended (60 s)."""
    import time

    try:
        end = time.monotonic() + timeout
        while not ready() and time.monotonic() < end:
            assert proc.poll() is None, proc.communicate()[1]
            time.sleep(0.2)
        assert ready(), "the run never got there"
        proc.send_signal(signum)
        return proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            proc.kill()


def _iterations_logged(run: Path) -> int:
    progress = run / "logs" / "progress.csv"
    return max(0, len(progress.read_text().splitlines()) - 1) if progress.is_file() else 0


def test_sigterm_ends_dagger_with_one_line_and_keeps_its_student(tmp_path):
    import signal

    out = tmp_path / "runs"
    proc = _dagger_process(out, "observer_pi")
    err = _signal_when(proc, lambda: _iterations_logged(out / "x") >= 1, signal.SIGTERM)
    assert proc.returncode == 130, err
    assert re.fullmatch(
        rf"{re.escape(str(out / 'x'))}: interrupted: the student after \d+ of 100 iterations saved\n",
        err,
    ), err
    agents.load_policy(out / "x")


@pytest.mark.slow
def test_sigterm_stops_dagger_with_the_nmpc_oracle_teacher_promptly(tmp_path):
    """The teacher's solves run in CasADi, which catches a Python interrupt and reports a
    failed solve: the run must still end, with one line and 130 (it went on until SIGKILL).
    Needs :meth:`baselines.nmpc.NMPC.solve` to hold the interrupt through the solve."""
    import signal
    import time

    pytest.importorskip("casadi")
    out = tmp_path / "runs"
    proc = _dagger_process(out, "nmpc_oracle")
    started: list[float] = []

    def solving() -> bool:
        # the run folder is made just before the first rollout; then the teacher solves
        if (out / "x" / "config.yml").is_file() and not started:
            started.append(time.monotonic())
        return bool(started) and time.monotonic() - started[0] > 2.0

    err = _signal_when(proc, solving, signal.SIGTERM)
    assert proc.returncode == 130, err
    assert err.endswith(
        f"train.py: interrupted before anything was learnt: {out / 'x'} removed, nothing kept\n"
    ), err
    assert not (out / "x").exists()


def test_an_interrupted_physical_dagger_run_keeps_its_student_and_resumes(
    tmp_path, monkeypatch, capsys
):
    from agents.imitation import loop

    _interrupt_on_call(monkeypatch, loop, "fit_student", 2)
    out = tmp_path / "runs"
    argv = _dagger_argv(out, labels=720)
    argv[argv.index("--design") + 1] = "physical"
    argv[argv.index("--history") + 1] = "1"
    argv[argv.index("--hyperparams") : argv.index("--hyperparams")] = ["--scenario", DISTRIBUTION]
    assert _run(cli.main, argv) == 130
    err = capsys.readouterr().err
    assert err == (
        f"{out / 'x'}: interrupted: the student after 1 of 2 iterations saved; continue with "
        "the same command and `--hyperparams resume=true`\n"
    )
    assert agents.load_policy(out / "x").design.name == "physical"
    monkeypatch.undo()
    assert _run(cli.main, [*argv, "resume=true"]) == 0
    config = yaml.safe_load((out / "x" / "config.yml").read_text())
    assert config["iterations"] == 2 and "interrupted" not in config


def test_a_config_that_is_not_utf8_is_refused_naming_the_file(tmp_path):
    """A ``config.yml`` of Latin-1 bytes: the message names the file (it named the folder)."""
    from agents.files.policy import read_run_config

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yml").write_bytes("algo: ppo\nname: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ValueError, match=r"config\.yml' is not UTF-8 text \(byte 19"):
        read_run_config(run)
