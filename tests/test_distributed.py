"""The Ray backend (alkyl_gym/backends.py) and the Tune sweep (agents/sweep/tune.py).

One local two-node Ray cluster (``ray.cluster_utils.Cluster``, one CPU a node) serves the
whole file. Skipped without Ray (``pip install -e '.[distributed]'``), except the checks of
what happens when it is missing.
"""

from __future__ import annotations

import csv
import math
import os
import re
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from alkyl_gym import backends
from alkyl_gym import leaderboard as lb
from alkyl_gym.leaderboard import runner

try:
    import ray
    from ray.cluster_utils import Cluster
except ImportError:  # the checks of the missing-Ray errors still run
    ray = None

needs_ray = pytest.mark.skipif(ray is None, reason="needs Ray: pip install -e '.[distributed]'")

#: the leaderboard's policies, registered as evaluate.py does
pytestmark = pytest.mark.usefixtures("leaderboard_policies")
POLICIES = ["observer_pi", "constant"]
SCENARIOS = ["nominal", "load"]
EPISODES = 3
MiB = 2**20


@pytest.fixture(scope="module")
def cluster():
    """Two Ray nodes on this machine, one CPU each; this process is connected to the head."""
    # the jobs below are functions of this module: the workers get them by value
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    c = Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 1, "object_store_memory": 80 * MiB},
    )
    c.add_node(num_cpus=1, object_store_memory=80 * MiB)
    ray.init(address=c.address, include_dashboard=False, log_to_driver=False)
    try:
        yield c
    finally:
        ray.shutdown()
        c.shutdown()
        ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


@pytest.fixture(scope="module")
def plan() -> lb.Plan:
    return lb.plan(POLICIES, SCENARIOS, EPISODES)


@pytest.fixture(scope="module")
def pooled(plan: lb.Plan) -> lb.Leaderboard:
    """The leaderboard of the process pool (the default backend), two workers."""
    return lb.run(plan, workers=2, progress=False, backend="process")


def assert_same_leaderboard(a: lb.Leaderboard, b: lb.Leaderboard) -> None:
    """Every row, column by column, and every episode's metrics: equal, not close."""
    assert [(r["policy"], r["scenario"]) for r in a.rows] == [
        (r["policy"], r["scenario"]) for r in b.rows
    ]
    for ra, rb in zip(a.rows, b.rows):
        for col in lb.COLUMNS:
            x, y = ra[col], rb[col]
            same = x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))
            assert same, f"{ra['policy']} on {ra['scenario']}: {col} {x!r} != {y!r}"
    assert a.per_episode.keys() == b.per_episode.keys()
    for key, metrics in a.per_episode.items():
        for name, values in metrics.items():
            np.testing.assert_array_equal(values, b.per_episode[key][name], err_msg=f"{key} {name}")
    for key, example in a.examples.items():
        for name, values in example.items():
            np.testing.assert_array_equal(values, b.examples[key][name], err_msg=f"{key} {name}")


# ------------------------------------------------------------------------------ jobs on Ray


def _node_of(seconds: float) -> str:
    time.sleep(seconds)  # long enough that both nodes take a job
    return ray.get_runtime_context().get_node_id()


def _fails(x: int) -> int:
    if x == 1:
        raise ValueError(f"job {x} refuses")
    return x


def _dies_once(marker: str, fn, *args):
    """``fn(*args)``, except that the first call of all (the one that creates ``marker``)
    kills its own worker process mid-job, as the OOM killer or a lost node would."""
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return fn(*args)
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    os.kill(os.getpid(), 9)


def _sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


@needs_ray
def test_jobs_spread_over_both_nodes(cluster):
    assert sum(n["Alive"] for n in ray.nodes()) == 2
    with backends.make_backend("ray") as backend:
        nodes = backend.map(_node_of, [(1.0,)] * 4)
    assert len(set(nodes)) == 2
    assert ray.is_initialized()  # a Ray the caller started is left running


@needs_ray
def test_ray_leaderboard_is_identical_to_the_process_pool(cluster, plan, pooled):
    board = lb.run(plan, progress=False, backend="ray")
    assert {r["policy"] for r in board.rows} >= set(POLICIES)
    assert_same_leaderboard(pooled, board)


@needs_ray
def test_a_killed_worker_is_retried_and_the_leaderboard_is_unchanged(
    cluster, plan, pooled, tmp_path
):
    marker = tmp_path / "died"
    jobs = [(str(marker), lb.run_job, *job) for job in runner.jobs_of(plan)]
    with backends.make_backend("ray") as backend:
        results = [res for _, res in backend.imap_unordered(_dies_once, jobs)]
    assert marker.exists()  # one job did kill its worker
    assert_same_leaderboard(pooled, lb.aggregate(plan, results))


@needs_ray
def test_without_retries_a_killed_worker_fails_the_run(cluster, tmp_path):
    jobs = [(str(tmp_path / "died"), _sleep, 0.0)]
    with backends.make_backend("ray", max_retries=0) as backend:
        with pytest.raises(RuntimeError, match="worker died"):
            backend.map(_dies_once, jobs)


@needs_ray
def test_a_job_error_is_raised_as_itself(cluster):
    with backends.make_backend("ray") as backend:
        with pytest.raises(ValueError, match="job 1 refuses"):
            backend.map(_fails, [(0,), (1,), (2,)])


@needs_ray
def test_stopping_early_cancels_the_running_jobs(cluster):
    """A consumer that stops (an interrupt, an error) cancels the jobs still running: the
    cluster's two CPUs are free again at once, not after the long jobs."""
    with backends.make_backend("ray") as backend:
        it = backend.imap_unordered(_sleep, [(0.0,), (120.0,), (120.0,)])
        assert next(it) == (0, 0.0)
        it.close()
        ref = ray.remote(num_cpus=1)(_sleep).remote(0.0)
        ready, _ = ray.wait([ref], timeout=60)
    assert ready, "the cancelled jobs still hold the CPUs"


def _toy_row():
    from baselines import cache as rc

    def compute(scenario, seed):  # a closure: only Ray (cloudpickle) can ship it
        return {"isec": float(seed % 11) + 0.5, "scenario": scenario.name}

    return rc.CachedRow("toy_ray", {"k": 1}, compute)


@needs_ray
def test_the_cache_on_ray_equals_the_serial_computation(cluster, tmp_path, monkeypatch):
    from baselines import cache as rc

    seeds = rc.cache_seeds(5)
    monkeypatch.setenv("ALKYL_GYM_CACHE", str(tmp_path / "serial"))
    serial = rc.lookup(_toy_row(), "nominal", seeds, progress=False)
    monkeypatch.setenv("ALKYL_GYM_CACHE", str(tmp_path / "ray"))
    with backends.make_backend("ray") as backend:
        on_ray = rc.lookup(_toy_row(), "nominal", seeds, progress=False, backend=backend, chunk=2)
    strip = lambda d: {s: {k: v for k, v in r.items() if k != "wall_s"} for s, r in d.items()}  # noqa: E731
    assert strip(on_ray) == strip(serial)
    # and it was written to the cache: read back without computing
    again = rc.lookup(_toy_row(), "nominal", seeds, compute_missing=False)
    assert strip(again) == strip(serial)


@pytest.mark.slow
def test_the_bound_on_the_process_pool_equals_the_serial_computation(tmp_path, monkeypatch):
    """A cached row travels to the pool's workers by pickle (its compute a partial of a
    module-level function)."""
    pytest.importorskip("casadi")
    from baselines import cache as rc
    from baselines.cached_rows import get_row

    ref = get_row("clairvoyant")
    seeds = [10_000_900, 10_000_901]  # beyond the shipped cache's seeds: computed
    monkeypatch.setenv("ALKYL_GYM_CACHE", str(tmp_path / "serial"))
    serial = rc.lookup(ref, "nominal", seeds, progress=False)
    monkeypatch.setenv("ALKYL_GYM_CACHE", str(tmp_path / "pool"))
    with backends.make_backend("process", workers=2) as pool:
        pooled = rc.lookup(ref, "nominal", seeds, progress=False, backend=pool, chunk=1)
    for s in seeds:
        assert pooled[s]["isec"] == serial[s]["isec"]
        assert pooled[s]["coolant"] == serial[s]["coolant"]


# ------------------------------------------------------------------------------ the sweep

SPACE = {
    "algo": "sac",
    "scenario": "nominal",
    "seed": {"grid": [0, 1]},
    "n_envs": 4,
    "history": 0,
    "timesteps": 1200,
    "hyperparams": {
        "eval_freq": 400,
        "eval_episodes": 2,
        "learning_starts": 200,
        "buffer_size": 5000,
        "batch_size": 64,
        "gradient_steps": 1,
        "checkpoint_freq": 0,
        "policy_kwargs": {"net_arch": [32, 32]},
        "learning_rate": {"loguniform": [3.0e-4, 3.0e-3]},
    },
    # no stop at the first validation: the trial killed there must come back and resume
    "scheduler": {"grace_period": 2, "reduction_factor": 2},
}


def _killer(marker: str):
    """A callback factory: the first trial to pass a validation kills its own process."""
    from stable_baselines3.common.callbacks import BaseCallback

    class DieAfterFirstCheckpoint(BaseCallback):
        def _on_step(self) -> bool:
            if self.locals["callback"].callbacks[0].n_validations >= 1:
                _dies_once(marker, lambda: None)
            return True

    return DieAfterFirstCheckpoint


@needs_ray
def test_tiny_sweep_writes_its_table_resumes_a_killed_trial_and_reproduces(cluster, tmp_path):
    from agents import cli as training
    from agents.sweep import tune as sweep

    space = sweep.load_space(_write_space(tmp_path))
    marker = tmp_path / "died"
    rows = sweep.run_sweep(
        space, tmp_path / "sweep", callbacks=[_killer(str(marker))], verbose=0, max_failures=2
    )
    assert marker.exists()
    assert len(rows) == 2 and [r["rank"] for r in rows] == [1, 2]
    best = [r["best_validation_score"] for r in rows]
    assert best == sorted(best) and all(math.isfinite(b) for b in best)
    with (tmp_path / "sweep" / "sweep_results.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [r["trial"] for r in table] == [r["trial"] for r in rows]
    assert list(table[0]) == list(sweep.COLUMNS)
    assert rows[0]["command"] in (tmp_path / "sweep" / "sweep_results.md").read_text()
    assert {r["seed"] for r in rows} == {0, 1}
    # the killed trial came back from its checkpoint and continued its own run folder
    resumed = [r for r in rows if "--resume" in (Path(r["run"]) / "command.txt").read_text()]
    assert len(resumed) == 1
    steps = [int(r["timesteps"]) for r in _validations(Path(resumed[0]["run"]))]
    assert steps == sorted(set(steps)) and steps[0] == 400 and len(steps) >= 2
    # a trial that ran through reproduces through train.py alone
    clean = next(r for r in rows if r not in resumed)
    argv = shlex.split(clean["command"])
    assert argv[:2] == ["python", "train.py"]
    assert training.main(argv[2:]) == 0
    original = _validations(Path(clean["run"]))
    rerun = _validations(Path(clean["run"] + "_2"))[: len(original)]
    assert [r["mean_isec"] for r in rerun] == [r["mean_isec"] for r in original]
    assert clean["best_validation_score"] == pytest.approx(
        min(float(r["mean_isec"]) for r in original), rel=1e-5
    )  # the csv keeps 6 digits


def _write_space(tmp_path: Path) -> Path:
    import yaml

    path = tmp_path / "space.yml"
    path.write_text(yaml.safe_dump(SPACE))
    return path


def _validations(run: Path) -> list[dict[str, str]]:
    with (run / "logs" / "validation.csv").open() as f:
        return list(csv.DictReader(f))


# ------------------------------------------------------------------------------ signals


def _descendants(pid: int) -> dict[int, str]:
    """``{pid: command line}`` of every live descendant of ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z":
            children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = {}, [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            try:
                out[child] = (Path("/proc") / str(child) / "cmdline").read_text().replace("\0", " ")
            except OSError:
                continue
            todo.append(child)
    return out


def _wait_for(predicate, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.2)
    return bool(predicate())


@needs_ray
@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGKILL"])
def test_a_killed_ray_run_takes_ray_with_it_and_writes_nothing(sig, tmp_path):
    """``kill`` or ``timeout`` on ``evaluate.py --backend ray`` mid-run: the local Ray (its
    daemons and workers) goes with it, nothing is written; SIGTERM is handled like Ctrl-C."""
    import signal
    import subprocess

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "out"
    argv = [sys.executable, "evaluate.py", "--quick", "--episodes", "100", "--backend", "ray"]
    proc = subprocess.Popen(
        [*argv, "--no-progress", "--no-plots", "--out", str(out)],
        cwd=root,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:

        def running() -> bool:
            return any(c.startswith("ray::_ray_call") for c in _descendants(proc.pid).values())

        assert _wait_for(running, 120), "no job started"
        tree = _descendants(proc.pid)
        proc.send_signal(getattr(signal, sig))
        err = proc.communicate(timeout=60)[1]
        # the workers, the daemons and the raylet's agents (DashboardAgent, RuntimeEnvAgent,
        # which outlived a SIGKILL before the backend's reaper) all go within seconds
        assert any("Agent" in c for c in tree.values()), tree
        assert _wait_for(lambda: not left(tree), 30), f"left running: {left(tree)}"
    finally:
        if proc.poll() is None:
            proc.kill()
    if sig == "SIGTERM":
        assert proc.returncode == 130, err
        assert "interrupted" in err
    assert not out.exists() or not list(out.iterdir())


def left(pids) -> list[int]:
    return [p for p in pids if _alive(p)]


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


# ------------------------------------------------------------------------------ without Ray


def test_a_missing_ray_is_a_clear_error(monkeypatch, capsys):
    import evaluate

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(ImportError, match=r"pip install -e '\.\[distributed\]'"):
        backends.make_backend("ray")
    with pytest.raises(SystemExit) as exc:
        evaluate.main(["--backend", "ray", "--quick"])
    assert exc.value.code == 2
    assert "pip install -e '.[distributed]'" in capsys.readouterr().err


def test_bad_backend_requests_are_refused():
    with pytest.raises(ValueError, match="unknown backend 'dask'"):
        backends.make_backend("dask")
    with pytest.raises(ValueError, match="`address` is for the ray backend"):
        backends.make_backend("process", address="auto")
    with pytest.raises(ValueError, match="`workers` must be a positive integer"):
        backends.make_backend("process", workers=0)


def test_serial_and_process_backends_agree(plan, pooled):
    assert_same_leaderboard(pooled, lb.run(plan, workers=1, progress=False, backend="serial"))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"timesteps": {"choice": [1000, 2000]}}, "`timesteps` must be a fixed positive integer"),
        ({"hyperparams": {"gamma": 0.9}}, "`hyperparams.eval_freq` must be a fixed positive"),
        ({"algo": "ddpg"}, "unknown algorithm 'ddpg'"),
        ({"scenario": "nomnal"}, "scenario"),
        ({"seed": {"uniform": [1]}}, "`seed`: uniform takes [low, high]"),
        ({"hyperparams": {"eval_freq": 400, "learning_rate": {"loguniform": [0, 1]}}}, "low > 0"),
        ({"per_algo": {"td3": {"tau": 0.01}}}, "`per_algo.td3`: not among the algorithms"),
        ({"epochs": 3}, "unknown keys ['epochs']"),
    ],
    ids=[
        "sampled-timesteps",
        "no-eval-freq",
        "algo",
        "scenario",
        "sampler",
        "loguniform",
        "per-algo",
        "key",
    ],
)
def test_bad_search_spaces_are_refused_naming_the_key(tmp_path, change, message):
    import yaml

    from agents import sweep

    path = tmp_path / "space.yml"
    path.write_text(yaml.safe_dump({**SPACE, **change}))
    with pytest.raises(sweep.SweepError, match=re.escape(message)):
        sweep.load_space(path)


def test_the_shipped_space_loads_and_a_trial_is_a_train_py_command(tmp_path):
    from agents import cli as training
    from agents.sweep import tune as sweep

    space = sweep.load_space()
    assert space["samples"] >= 8
    config = {"algo": "td3", "scenario": "nominal,load", "seed": 3, "history": 4, "n_envs": 8}
    config |= {"timesteps": 30000, "hyperparams": {"eval_freq": 5000, "gamma": 0.95}}
    config["per_algo"] = {"sac": {"tau": 0.01}, "td3": {"noise_std": np.float64(0.1234567891234)}}
    argv = sweep.trial_argv(config, tmp_path, "t0")
    args = training.build_parser().parse_args(argv)
    assert (args.algo, args.scenario, args.seed, args.history) == ("td3", "nominal,load", 3, 4)
    hp = training.parse_overrides(args.hyperparams)
    assert hp == {"eval_freq": 5000, "gamma": 0.95, "noise_std": 0.1234567891234}  # no tau: sac's
