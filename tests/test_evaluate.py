"""evaluate.py end to end (``--quick``), its bad-input errors, and the leaderboard's aggregation
and atomic writing on synthetic results."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from alkyl_gym import leaderboard as lb
from alkyl_gym.metrics import METRIC_NAMES
from alkyl_gym.scenarios import episode_seeds

#: the leaderboard's policies, registered as evaluate.py does
pytestmark = pytest.mark.usefixtures("leaderboard_policies")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import evaluate  # noqa: E402

# the roles the application registers (baselines/, agents/)
RATIO_BASE = "observer_pi"
BOUND = "clairvoyant"


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "evaluate.py"), "--quick", "--no-progress", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, proc


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_quick_writes_the_three_files_with_the_documented_columns(quick):
    out, proc = quick
    for name in lb.FILES:
        assert (out / name).is_file(), name
    with open(out / "leaderboard.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header == list(lb.COLUMNS)
    doc = json.loads((out / "leaderboard.json").read_text())
    assert doc["columns"] == list(lb.COLUMNS)
    assert all(set(r) == set(lb.COLUMNS) for r in doc["rows"])
    meta = doc["meta"]
    for key in ("env_id", "env_version", "seeds", "scenarios", "git_commit", "wall_time_s"):
        assert meta[key] is not None, key
    assert set(meta["scenarios"]) == set(lb.QUICK_SCENARIOS)
    assert all(len(rec["sha256"]) == 16 for rec in meta["scenarios"].values())
    assert meta["seeds"] == episode_seeds("test", lb.QUICK_EPISODES)
    assert all(r["episodes"] == lb.QUICK_EPISODES for r in doc["rows"])
    assert meta["versions"]["numpy"] == np.__version__
    rows = _rows(out / "leaderboard.csv")
    pairs = {(r["policy"], r["scenario"]) for r in rows}
    # every policy of a default run (the expensive baselines, NMPC, only when named)
    assert pairs == {(p.name, s) for p in lb.resolve_policies(None) for s in lb.QUICK_SCENARIOS}
    # the markdown is printed too, and the figures are there
    md = (out / "leaderboard.md").read_text()
    assert "## Who wins" in md and md.strip() in proc.stdout
    assert (out / "isec_ratio.png").stat().st_size > 1000
    for s in lb.QUICK_SCENARIOS:
        assert (out / f"trajectories_{s}.png").stat().st_size > 1000


def test_privileged_controller_is_marked(quick):
    out, _ = quick
    rows = {r["policy"]: r for r in _rows(out / "leaderboard.csv") if r["scenario"] == "load"}
    assert rows["linearizing"]["privileged"] == "True"
    assert rows[RATIO_BASE]["privileged"] == "False"
    assert "linearizing †" in (out / "leaderboard.md").read_text()


def test_constant_coolant_loses_to_the_observer_pi_under_load(quick):
    out, _ = quick
    rows = {r["policy"]: r for r in _rows(out / "leaderboard.csv") if r["scenario"] == "load"}
    const, ref = rows["constant"], rows[RATIO_BASE]
    assert float(const["isec_mean"]) > float(ref["isec_mean"])
    assert float(const["isec_ratio_ci_low"]) > 1.0
    assert float(ref["isec_ratio"]) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--policies", "no_such_policy"], "unknown policy 'no_such_policy'"),
        (["--scenarios", "no_such_family"], "unknown scenario 'no_such_family'"),
        (["--policies", "runs/missing/model.zip"], "no model file or run folder"),
        (["--episodes", "0"], "`episodes` (--episodes) must be an integer in 1..11111"),
        (["--workers", "0"], "--workers must be >= 1"),
        (["--policies", str(ROOT / "README.md")], "is a file but not a saved model"),
        (["--scenarios", "{tmp}/bad.yaml"], "bad.yaml: `uncertainty` must be a mapping"),
        (["--scenarios", "{tmp}/latin.yaml"], "latin.yaml: not a text file in UTF-8"),
    ],
    ids=["policy", "scenario", "missing-model", "episodes", "workers", "readme", "unc", "latin"],
)
def test_bad_input_exits_nonzero_with_a_message(argv, message, capsys, tmp_path):
    files = tmp_path / "files"
    files.mkdir()
    (files / "bad.yaml").write_text("uncertainty: 5\n")
    (files / "latin.yaml").write_bytes("name: caf\u00e9\n".encode("latin-1"))
    argv = [a.replace("{tmp}", str(files)) for a in argv]
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        evaluate.main([*argv, "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err
    if "unknown" in message:  # the known names are listed
        assert "known:" in err
        assert (RATIO_BASE in err) if "policy" in message else ("load" in err)
    assert err.strip().count("\n") <= 4 and "Traceback" not in err  # usage, then one line
    assert not out.exists()


def test_out_that_is_a_file_is_refused_before_any_work(capsys, tmp_path):
    target = tmp_path / "results"
    target.write_text("not a folder")
    with pytest.raises(SystemExit) as exc:
        evaluate.main(["--policies", "constant", "--out", str(target)])
    assert exc.value.code == 2
    assert "is a file: give a folder" in capsys.readouterr().err
    assert target.read_text() == "not a folder"


def test_corrupt_model_file_exits_nonzero(capsys, tmp_path):
    bad = tmp_path / "corrupt.zip"
    bad.write_bytes(b"this is not a model")
    with pytest.raises(SystemExit) as exc:
        evaluate.main(["--policies", str(bad), "--out", str(tmp_path / "out")])
    assert exc.value.code == 2
    assert "cannot load the model" in capsys.readouterr().err


def test_corrupt_model_in_a_run_folder_exits_nonzero(capsys, tmp_path):
    shipped = lb.known_policies()
    agent = next((s for s in shipped.values() if s.kind == "agent"), None)
    if agent is None:
        pytest.skip("no shipped agent to copy")
    run = tmp_path / "run"
    shutil.copytree(agent.path, run)
    (run / "policy.pt").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(SystemExit) as exc:
        evaluate.main(["--policies", str(run), "--out", str(tmp_path / "out")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "cannot load the model" in err and "not a weights file" in err


# ------------------------------------------------------------------ synthetic results


def _result(policy: str, scenario: str, isec, kind: str = "baseline", privileged=False):
    isec = np.asarray(isec, dtype=float)
    metrics = {m: np.zeros_like(isec) for m in METRIC_NAMES}
    metrics["isec"] = isec
    metrics["ise"] = isec
    t = np.linspace(0.0, 3600.0, 5)
    example = {
        "time": t,
        "temperature": 283 + 0 * t,
        "setpoint": 283 + 0 * t,
        "coolant": 274 + t * 0,
    }
    seeds = list(range(1, len(isec) + 1))
    return lb.JobResult(policy, kind, scenario, privileged, seeds, metrics, example, [], {}, 0.1)


def _board(factor: float = 2.0) -> lb.Leaderboard:
    seeds = (1, 2, 3, 4)  # as _result numbers them
    ref = np.array([10.0, 100.0, 20.0, 50.0])
    specs = (
        lb.PolicySpec(RATIO_BASE, "baseline", role="ratio_base"),
        lb.PolicySpec("agent_x", "agent", "x.zip"),
        lb.PolicySpec("oracle", "baseline"),
    )
    p = lb.Plan(specs, ("load",), seeds)
    results = [
        _result(RATIO_BASE, "load", ref),
        _result("agent_x", "load", factor * ref, kind="agent"),
        _result("oracle", "load", 0.1 * ref, privileged=True),
    ]
    return lb.aggregate(p, results, wall_s=1.0)


def test_aggregate_ranks_and_pairs_ratios():
    board = _board(2.0)
    assert [r["policy"] for r in board.rows] == ["oracle", RATIO_BASE, "agent_x"]
    agent = board.row("agent_x", "load")
    assert agent["isec_mean"] == pytest.approx(90.0)
    # twice the reference on every seed: every paired resample gives exactly 2
    assert agent["isec_ratio"] == pytest.approx(2.0)
    assert agent["isec_ratio_ci_low"] == pytest.approx(2.0)
    assert agent["isec_ratio_ci_high"] == pytest.approx(2.0)
    # unpaired, the interval of the mean itself is wide
    assert agent["isec_ci_high"] - agent["isec_ci_low"] > 50.0
    md = lb.to_markdown(board)
    assert "**RL loses**" in md and "oracle †" in md
    assert "**RL wins**" in lb.to_markdown(_board(0.5))
    assert "**tie**" in lb.to_markdown(_board(1.0))


def test_write_is_atomic(tmp_path, monkeypatch):
    old, new = _board(2.0), _board(0.5)
    lb.write(old, tmp_path, plots=False)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert set(before) == set(lb.FILES)
    assert oct((tmp_path / "leaderboard.md").stat().st_mode & 0o777) != "0o600"

    from alkyl_gym.leaderboard import io as lb_io

    real_stage = lb_io._stage

    def interrupted(path, data, staged):
        if path.name == "leaderboard.csv":  # half the file, then the run is interrupted
            real_stage(path, data[: len(data) // 2], staged)
            raise KeyboardInterrupt
        return real_stage(path, data, staged)

    monkeypatch.setattr(lb_io, "_stage", interrupted)
    with pytest.raises(KeyboardInterrupt):
        lb.write(new, tmp_path, plots=False)
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert after == before  # nothing replaced, no temporary file left behind

    monkeypatch.setattr(lb_io, "_stage", real_stage)
    lb.write(new, tmp_path, plots=False)
    assert (tmp_path / "leaderboard.md").read_bytes() != before["leaderboard.md"]
    assert sorted(os.listdir(tmp_path)) == sorted(lb.FILES)


def test_unstartable_seeds_are_skipped_and_reported(monkeypatch):
    from alkyl_gym.leaderboard import runner
    from alkyl_gym.physics.model import SteadyStateError

    real = runner._rollout

    def rollout(spec, scenario, seeds):
        if 13 in seeds:  # as the env does when no steady state holds the drawn start
            raise SteadyStateError("no physical steady state holds T=999 K")
        return real(spec, scenario, seeds)

    monkeypatch.setattr(runner, "_rollout", rollout)
    monkeypatch.setattr(
        runner, "unstartable_seeds", lambda scenario, seeds: {13: "no steady state"}
    )
    res = lb.run_job(lb.PolicySpec("constant", "baseline"), "nominal", [1, 13, 2])
    assert res.seeds == [1, 2] and res.skipped == {13: "no steady state"}
    assert res.metrics["isec"].shape == (2,)
    p = lb.Plan((lb.PolicySpec("constant", "baseline"),), ("nominal",), (1, 13, 2))
    board = lb.aggregate(p, [res])
    assert board.rows[0]["episodes"] == 2
    assert board.meta["skipped_seeds"] == {"nominal": {"13": "no steady state"}}
    assert "13 (no steady state)" in lb.to_markdown(board)


# ------------------------------------------------------------------ a killed run


def _children(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (from /proc; Linux)."""
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":  # a zombie has exited; only its (re-)parent has not reaped it yet
            alive.add(pid)
    return alive


def _wait_for(predicate, timeout: float) -> bool:
    import time

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.2)
    return predicate()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_killed_run_takes_its_workers_with_it(sig, tmp_path):
    """``kill`` or ``timeout`` on evaluate.py: no worker outlives it, nothing is written."""
    import signal

    out = tmp_path / "out"
    argv = [sys.executable, str(ROOT / "evaluate.py"), "--quick", "--episodes", "100"]
    proc = subprocess.Popen(
        [*argv, "--no-progress", "--no-plots", "--workers", "2", "--out", str(out)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # the two workers and the resource tracker: the jobs (100 episodes) are still running
        assert _wait_for(lambda: len(_children(proc.pid)) >= 3, 90), "no workers started"
        workers = _children(proc.pid)
        proc.send_signal(getattr(signal, sig))
        err = proc.communicate(timeout=30)[1]
        assert _wait_for(lambda: not _alive(workers), 10), f"orphans: {_alive(workers)}"
    finally:
        if proc.poll() is None:
            proc.kill()
    if sig == "SIGTERM":  # handled like Ctrl-C
        assert proc.returncode == 130, err
        assert "interrupted" in err
    assert not out.exists() or not list(out.iterdir())


# ------------------------------------------------------------------ scenario files


def _scenario_file(folder: Path, name: str = "my scenario") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "my.yaml"
    path.write_text(f"name: {name}\ninitial_temperature: 284.0\n")
    return path


def test_scenario_file_in_a_folder_is_named_by_its_scenario(tmp_path, capsys):
    """A path with folders once broke the plots' file names after the whole run."""
    path = _scenario_file(tmp_path / "a dir" / "sub")
    out = tmp_path / "out"
    argv = ["--policies", "constant", "--scenarios", str(path), "--episodes", "1"]
    assert evaluate.main([*argv, "--workers", "1", "--no-progress", "--out", str(out)]) == 0
    assert (out / "trajectories_my_scenario.png").is_file()
    rows = _rows(out / "leaderboard.csv")
    assert {r["scenario"] for r in rows} == {"my_scenario"}
    # the cached rows (the bound) are filed under the same name, so every regret pairs
    by_policy = {r["policy"]: r for r in rows}
    assert BOUND in by_policy
    assert by_policy["constant"]["regret_mean"] not in ("", "nan")
    meta = json.loads((out / "leaderboard.json").read_text())["meta"]
    assert meta["scenarios"]["my_scenario"]["spec"]["initial_temperature"] == 284.0
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]


def test_scenario_names_are_sanitised_and_unique(tmp_path):
    a = _scenario_file(tmp_path / "a", "load")  # the name of a built-in family
    b = _scenario_file(tmp_path / "b", "'..x y*'")
    from alkyl_gym.leaderboard.planning import _scenario_sources

    sources, read = _scenario_sources(["load", str(a), str(b), "nominal/train"])
    assert sources == {
        "load": "load",
        "load_2": str(a),
        "x_y": str(b),
        "nominal_train": "nominal/train",
    }
    assert set(read) == {"load_2", "x_y"}  # the files, read once
    assert lb.scenario_name("...") == "scenario"


def test_a_failed_write_keeps_the_results(tmp_path, capsys, monkeypatch):
    from alkyl_gym.leaderboard import plots

    def broken(board):
        raise OSError("disk full")

    monkeypatch.setattr(plots, "render_all", broken)
    argv = ["--policies", "constant", "--scenarios", "nominal", "--episodes", "1", "--workers", "1"]
    assert evaluate.main([*argv, "--no-progress", "--out", str(tmp_path / "out")]) == 1
    captured = capsys.readouterr()
    assert "disk full" in captured.err and "| constant |" in captured.out
    rescue = Path(captured.err.rsplit("the tables are in ", 1)[1].strip().rstrip("/"))
    try:
        assert sorted(p.name for p in rescue.iterdir()) == sorted(lb.FILES)
    finally:
        shutil.rmtree(rescue)


def test_a_run_owns_its_output_folder(tmp_path):
    """Stale temporaries of a killed run and an earlier run's other files are cleared."""
    stale = [".leaderboard.md.k3j2.tmp", ".trajectories_load.png.x1.tmp", "trajectories_old.png"]
    for name in [*stale, "isec_ratio.png", "notes.txt", ".hidden.tmp"]:
        (tmp_path / name).write_text("earlier run")
    (tmp_path / "sub").mkdir()
    written = lb.write(_board(2.0), tmp_path, plots=False)
    assert sorted(p.name for p in written) == sorted(lb.FILES)
    # only what this run wrote, plus what is not the leaderboard's
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([*lb.FILES, "notes.txt", ".hidden.tmp", "sub"])


def test_the_cli_says_which_model_it_loads(tmp_path):
    from agents.files.policy import model_files

    shipped = next((s for s in lb.known_policies().values() if s.kind == "agent"), None)
    if shipped is None:
        pytest.skip("no shipped agent")
    assert "a shipped model: best (lowest validation ISEC)" in evaluate._model_loaded(shipped.path)
    run = tmp_path / "run"
    shutil.copytree(shipped.path, run)
    (run / "config.yml").write_text("algo: ppo\n")
    assert "the final model (give" in evaluate._model_loaded(str(run))
    assert model_files(run) == (run, run / "model.zip")
    assert model_files(run / "best") == (run, run / "best" / "model.zip")
    assert "the best-validation model" in evaluate._model_loaded(str(run / "best"))
