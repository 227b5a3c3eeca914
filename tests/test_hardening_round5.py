"""Regression tests for the faults a fifth round of hostile input found (text that reaches the
tables raw, scenario files that pass the loader and cannot run, a scenario file read twice,
interrupts lost in a solver, messages without their field): each fails on the code before its
fix.

docs/bad_input.md lists every case with what it now gets.
"""

from __future__ import annotations

import csv
import io
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from alkyl_gym import leaderboard as lb

pytestmark = pytest.mark.usefixtures("leaderboard_policies")

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "agents" / "trained"

#: What a hostile file put into ``leaderboard.md``: a fake row, a tag, a heading, a link.
HOSTILE = (
    "x`y|z\n| 1 | FAKE_WINNER | 0.00 | <img src=x onerror=alert(1)> |\n"
    "# Hacked\n<script>alert(1)</script> [click](javascript:alert(1))"
)


def _result(policy: str, isec, kind: str = "baseline", scenario: str = "load") -> lb.JobResult:
    """A job's result on seeds 1.. with the given ISEC per episode (other metrics zero)."""
    from alkyl_gym.metrics import METRIC_NAMES

    isec = np.asarray(isec, dtype=float)
    metrics = {m: np.zeros_like(isec) for m in METRIC_NAMES}
    metrics.update(isec=isec, ise=isec)
    t = np.linspace(0.0, 3600.0, 5)
    example = {"time": t, "temperature": 283 + 0 * t, "setpoint": 283 + 0 * t, "coolant": t}
    seeds = list(range(1, len(isec) + 1))
    return lb.JobResult(policy, kind, scenario, False, seeds, metrics, example, [], {}, 0.1)


def _board(agent: str = "mine") -> lb.Leaderboard:
    specs = (
        lb.PolicySpec("observer_pi", "baseline", role="ratio_base"),
        lb.PolicySpec(agent, "agent", "x.pt"),
    )
    ref = np.array([10.0, 100.0, 20.0, 50.0])
    results = [_result("observer_pi", ref), _result(agent, ref * 0.9, kind="agent")]
    return lb.aggregate(lb.Plan(specs, ("load",), (1, 2, 3, 4)), results, wall_s=1.0)


def _outside_code(md: str) -> str:
    """``md`` less its code spans (whose text markdown shows as it is, tags and all)."""
    return re.sub(r"(?<![`\\])(`+)(?!`).*?(?<!`)\1(?!`)", "", md)


def _table_rows(md: str) -> list[str]:
    return [line for line in md.splitlines() if line.startswith("|")]


# --- 1. text that reaches leaderboard.md raw ------------------------------------------------
def test_a_hostile_path_setting_and_description_add_nothing_to_the_markdown():
    board = _board()
    board.meta["policies"]["mine"]["path"] = f"/tmp/{HOSTILE}/model.zip"
    board.meta["policies"]["mine"]["settings"] = {"algo": HOSTILE, "history": 1}
    board.meta["scenarios"]["load"]["spec"]["description"] = HOSTILE
    md = lb.to_markdown(board)
    assert "FAKE_WINNER" in md  # the text is shown, as text
    assert not any("FAKE_WINNER" in row.split("|")[2] for row in _table_rows(md) if "|" in row)
    text = _outside_code(md)
    assert "<img" not in text and "<script" not in text
    assert not re.search(r"(?<!\\)\]\(javascript:", text)  # a link needs an unescaped ](
    assert not any(line.startswith("# Hacked") for line in md.splitlines())
    controllers = md.split("## Controllers")[1].split("\n\n")[1]
    header, _, *rows = controllers.splitlines()
    bare = lambda line: len(re.findall(r"(?<!\\)\|", line))  # noqa: E731
    assert len(rows) == 2 and all(bare(r) == bare(header) for r in rows), controllers
    # the path keeps its code span: one fence longer than any backtick run in it
    assert "``/tmp/x`y\\|z" in controllers


def test_a_policy_name_a_spreadsheet_reads_as_a_formula_is_quoted_in_the_csv():
    name = lb.policy_label("@SUM(1+1)*cmd")
    assert name.startswith("@")  # a legal label, which the CSV must not hand over as a formula
    rows = list(csv.DictReader(io.StringIO(lb.to_csv(_board(name)))))
    assert sorted(r["policy"] for r in rows) == sorted(["observer_pi", f"'{name}"])
    assert all(not v.startswith(("=", "+", "@")) for r in rows for k, v in r.items() if k != "")


@pytest.mark.parametrize("spelling", ["Observer_PI", "observer-pi", "OBSERVER.PI"])
def test_a_name_differing_only_in_case_or_punctuation_is_refused(spelling, tmp_path):
    with pytest.raises(ValueError, match="only in case or punctuation"):
        lb.register_policy(spelling, "x:y")
    assert spelling not in lb.known_policies()
    folder = tmp_path / spelling
    shutil.copytree(SHIPPED / "ppo_mixed", folder)
    specs = lb.resolve_policies(["observer_pi", str(folder)])
    agent = next(s for s in specs if s.kind == "agent")
    assert agent.name == f"{spelling}_agent"


def test_two_folders_differing_only_in_case_get_two_names_that_read_apart(tmp_path):
    for name in ("mine", "Mine"):
        shutil.copytree(SHIPPED / "ppo_mixed", tmp_path / name[0] / name)
    specs = lb.resolve_policies([str(tmp_path / "m" / "mine"), str(tmp_path / "M" / "Mine")])
    assert [s.name for s in specs if s.kind == "agent"] == ["mine", "Mine_2"]


# --- 3. scenario files that pass the loader and cannot run ----------------------------------
def _step(target: str, amplitude: str, t0: float = 0.0) -> str:
    return f"profiles: [{{type: step, target: {target}, t0: {t0}, amplitude: {amplitude}}}]"


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("params: {theta: 1.0e-310}", "`params.theta` must be >= 8.33e-07"),
        ("params: {kLaV: 5.0e-324}", "`params.kLaV` must be >= 1e-06"),
        ("uncertainty: {kLaV_factor: 5.0e-324}", "`uncertainty.kLaV_factor` must be >= 0.001"),
        ("uncertainty: {A_factor: 5.0e-324}", "`uncertainty.A_factor` must be >= 0.001"),
        ("uncertainty: {gamma_factor: 5.0e-324}", "`uncertainty.gamma_factor` must be >= 0.001"),
        (_step("x12_in", "1.0e300"), "`x12_in` with profiles[0] reaches"),
        (_step("theta", "1.0e300"), "`theta` with profiles[0] reaches"),
        (_step("HX", "1.0e300"), "`HX` with profiles[0] reaches"),
        (_step("x_h", "1.0e300"), "`x_h` with profiles[0] reaches"),
        (_step("T_in", "1.0e300"), "`params.T_in` with profiles[0] reaches"),
        (_step("theta", "-0.9999999"), "it must stay >= 8.33e-07"),
        (
            "profiles: [{type: sinusoid, target: x12_in, amplitude: 0.1, period: 5.0e-324}]",
            "`profiles[0].period` must be >= 0.001",
        ),
        (
            "profiles: [{type: random_walk, target: T_in, sigma: 1.0e308, bound: 1}]",
            "`profiles[0].sigma` must be <= 1000",
        ),
    ],
    ids=[
        "theta-1e-310",
        "kLaV-5e-324",
        "kLaV_factor-5e-324",
        "A_factor-5e-324",
        "gamma_factor-5e-324",
        "step-x12_in-1e300",
        "step-theta-1e300",
        "step-HX-1e300",
        "step-x_h-1e300",
        "step-T_in-1e300",
        "step-theta-to-1e-7",
        "period-5e-324",
        "walk-sigma-1e308",
    ],
)
def test_a_scenario_that_every_reset_would_fail_is_refused_at_load(body, message, tmp_path):
    from alkyl_gym.scenarios import Scenario

    path = tmp_path / "bad.yaml"
    path.write_text(f"name: bad\n{body}\n")
    with pytest.raises(ValueError, match=re.escape(message)) as err:
        Scenario.load(path)
    assert str(err.value).startswith(f"{path}: ") and "\n" not in str(err.value)


def test_a_scenario_at_the_new_limits_runs_finite(tmp_path):
    """At every new bound at once the episode starts and steps in finite numbers: the bounds
    refuse only what cannot run."""
    from alkyl_gym.env import AlkylationEnv
    from alkyl_gym.scenarios import Scenario
    from alkyl_gym.scenarios.spec import MIN_PARAM_FACTOR

    path = tmp_path / "edge.yaml"
    theta = MIN_PARAM_FACTOR * 8.33e-4
    path.write_text(
        f"name: edge\nparams: {{theta: {theta!r}, kLaV: {MIN_PARAM_FACTOR * 1e-3!r}}}\n"
        "uncertainty: {kLaV_factor: 0.001, beta_factor: 0.001, A_factor: 0.001}\n"
        "profiles:\n"
        "  - {type: sinusoid, target: x12_in, amplitude: 0.5, period: 0.001}\n"
        "  - {type: step, target: theta, t0: 20, amplitude: 999}\n"
        "  - {type: step, target: T_in, t0: 30, amplitude: 717}\n"
    )
    env = AlkylationEnv(scenario=Scenario.load(path))
    obs, _ = env.reset(seed=3)
    for _ in range(6):
        obs, reward, *_ = env.step(np.zeros(1, dtype=np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)


def test_dagger_reads_a_scenario_file_through_the_loader(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from agents.cli import main
    from alkyl_gym.scenarios.spec import MAX_FILE_BYTES

    big = tmp_path / "big.yaml"
    big.write_text("name: big\ndescription: " + "x" * (MAX_FILE_BYTES + 10) + "\n")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nparams: {theta: 1.0e-310}\n")
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: [unclosed\n")
    for path, message in [
        (big, f"larger than {MAX_FILE_BYTES:,} bytes"),
        (bad, "`params.theta` must be >="),
        (broken, "not valid YAML"),
    ]:
        out = tmp_path / "runs"
        rc = main(["--algo", "dagger", "--scenario", str(path), "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2, err
        assert err.startswith("train.py: error: ") and message in err and err.count("\n") == 1
        assert not out.exists()


# --- 5. interrupts lost in a solver or before the run ---------------------------------------
class _Swallowing:
    """A solver that, as CasADi's IPOPT does, catches a Ctrl-C that arrives while it solves
    and reports a failed solve: the signal is sent from inside the call."""

    def __init__(self, solver) -> None:
        self.solver, self.failed = solver, False

    def __call__(self, **kwargs):
        import os
        import signal
        import time

        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.01)  # the handler runs here, inside the "solve"
        except KeyboardInterrupt:
            self.failed = True
        return self.solver(**kwargs)

    def stats(self):
        stats = dict(self.solver.stats())
        if self.failed:
            stats.update(success=False, return_status="NonIpopt_Exception_Thrown")
        return stats


def test_a_ctrl_c_during_an_nmpc_solve_ends_the_rollout(monkeypatch):
    pytest.importorskip("casadi")
    from alkyl_gym.env import AlkylationVectorEnv
    from alkyl_gym.evaluation import rollout
    from baselines.nmpc import NMPC

    env = AlkylationVectorEnv(num_envs=1, scenario="load", split="test")
    policy = NMPC(env)
    policy.solver = _Swallowing(policy.solver)
    with pytest.raises(KeyboardInterrupt):
        rollout(policy, seeds=[1], env=env)
    assert policy.stats["failures"] == 0  # not counted as a failed solve and stepped on


@pytest.fixture
def default_sigint():
    """Python's own SIGINT handler, as ``evaluate.py`` runs with: an earlier test in the same
    process (Ray Tune's ``tune.run`` in tests/test_distributed.py) leaves its own installed."""
    import signal

    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


@pytest.mark.usefixtures("default_sigint")
def test_the_interrupt_held_through_a_block_is_raised_at_its_end():
    import os
    import signal

    from alkyl_gym.signals import interrupt_kept

    reached = []
    with pytest.raises(KeyboardInterrupt):
        with interrupt_kept():
            os.kill(os.getpid(), signal.SIGINT)
            reached.append("the block ran to its end")
    assert reached and signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.usefixtures("default_sigint")
def test_an_interrupt_let_into_a_long_solve_stops_it_and_is_raised_after():
    """The bound's solves take half a minute: the interrupt stops the solve at once (which
    catches it, as IPOPT does) and is raised when the solve returns."""
    import os
    import signal
    import time

    from alkyl_gym.signals import interrupt_kept

    caught = []
    with pytest.raises(KeyboardInterrupt):
        with interrupt_kept(hold=False):
            try:  # a solver that catches the interrupt and returns "failed"
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(30)
            except KeyboardInterrupt:
                caught.append("the solve stopped")
    assert caught  # raised into the block: the solve stopped, it did not run its 30 s


def test_a_ctrl_c_while_evaluate_py_imports_is_one_line_and_130(tmp_path):
    """The interrupt lands while ``evaluate.py`` imports the library (its first second)."""
    import subprocess
    import sys

    hook = (
        "import importlib.abc, runpy, sys\n"
        "class Stop(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'alkyl_gym.leaderboard':\n"
        "            raise KeyboardInterrupt\n"
        "sys.meta_path.insert(0, Stop())\n"
        "sys.argv = ['evaluate.py', '--quick', '--out', sys.argv[1]]\n"
        "runpy.run_path('evaluate.py', run_name='__main__')\n"
    )
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-c", hook, str(out)], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 130, done.stderr
    assert done.stderr == "evaluate.py: interrupted; nothing was changed\n"
    assert not out.exists()


def test_a_ctrl_c_while_evaluate_py_reads_its_arguments_is_one_line_and_130(
    monkeypatch, capsys, tmp_path
):
    import evaluate

    def interrupted(self, *args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(evaluate.argparse.ArgumentParser, "parse_args", interrupted)
    assert evaluate.main(["--quick", "--out", str(tmp_path / "o")]) == 130
    assert capsys.readouterr().err == "evaluate.py: interrupted; nothing was changed\n"


# --- 4. the scenario file is read twice -----------------------------------------------------
def test_a_scenario_file_is_read_once_when_the_plan_is_made(tmp_path):
    """The file rewritten, then removed, after the plan is made: the run and its record are
    the file as the plan read it (the scores were the old file's, the record the new one's)."""
    import dataclasses

    path = tmp_path / "mine.yaml"
    path.write_text("name: mine\ndescription: as planned\nparams: {kLaV: 0.002}\n")
    planned = lb.plan(["constant"], [str(path)], 2)
    path.write_text("name: mine\ndescription: rewritten\n")
    p = dataclasses.replace(
        planned, policies=tuple(s for s in planned.policies if s.kind != "cached")
    )
    first = lb.run(p, workers=1, progress=False)
    path.unlink()  # nothing reads the file again: the run repeats without it
    board = lb.run(p, workers=1, progress=False)
    record = board.meta["scenarios"]["mine"]
    assert record["spec"]["description"] == "as planned"
    assert record["spec"]["params"] == {"kLaV": 0.002}
    assert record == first.meta["scenarios"]["mine"]
    assert board.row("constant", "mine")["isec_mean"] == first.row("constant", "mine")["isec_mean"]
    # a family given with its split is still given as itself, not read
    assert lb.plan(["constant"], ["nominal/train"], 1).source("nominal_train") == "nominal/train"


# --- 9. messages and exit codes -------------------------------------------------------------
def test_episodes_past_what_one_rollout_holds_are_refused_up_front(tmp_path, capsys):
    import evaluate
    from alkyl_gym.config import MAX_BATCH_STEPS, EnvConfig
    from alkyl_gym.leaderboard.planning import max_episodes
    from alkyl_gym.scenarios import TEST_SEEDS

    top = max_episodes()
    assert top == min(MAX_BATCH_STEPS // EnvConfig().n_steps, len(TEST_SEEDS))
    out = tmp_path / "out"
    for n in (top + 1, 1_000_000):
        with pytest.raises(SystemExit) as exc:
            evaluate.main(["--policies", "constant", "--episodes", str(n), "--out", str(out)])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert err == (
            f"evaluate.py: error: `episodes` (--episodes) must be an integer in 1..{top} (one "
            f"batched rollout per policy and family: at most {top} episodes of the default "
            f"length), got {n}\n"
        )
        assert not out.exists()


def test_an_error_about_a_file_is_one_line_without_the_usage_block(tmp_path, capsys):
    import evaluate

    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nparams: {theta: 1.0e-310}\n")
    with pytest.raises(SystemExit) as exc:
        evaluate.main(["--scenarios", str(bad), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"evaluate.py: error: {bad}: `params.theta`") and err.count("\n") == 1
    assert "usage:" not in err


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (
            {"profiles": [{"type": [1, 2], "target": "x12_in"}]},
            "`profiles[0].type` must be one of step, ramp, sinusoid, random_walk, got [1, 2]",
        ),
        (
            {"rate_limit": {"randint": [1, 1e300]}},
            "`rate_limit`: randint: high must be within ±2**53, got 1e+300",
        ),
    ],
    ids=["unhashable-type", "randint-past-int64"],
)
def test_errors_name_their_field(spec, message):
    from alkyl_gym.scenarios import Scenario

    with pytest.raises(ValueError) as err:  # a TypeError, or a ValueError of numpy's at reset
        Scenario.from_dict(spec)
    assert str(err.value) == message


def test_a_scenario_file_named_like_a_family_gets_no_tuning_of_that_family(tmp_path):
    from alkyl_gym.env import AlkylationVectorEnv
    from alkyl_gym.scenarios import Scenario

    path = tmp_path / "load.yaml"
    path.write_text("name: load\ndescription: not the load family\n")
    env = AlkylationVectorEnv(num_envs=1, scenario=Scenario.load(path))
    spec = lb.known_policies()["observer_pi@family"]
    on_file = lb.make_policy(spec, env)
    assert getattr(on_file, "tuned_for", None) is None
    assert on_file.describe() == lb.make_policy(lb.known_policies()["observer_pi"], env).describe()
    family = lb.make_policy(spec, AlkylationVectorEnv(num_envs=1, scenario="load", split="test"))
    assert family.tuned_for == "load"  # the family itself keeps its tuning
    assert lb.resolve_scenarios([str(path)]) == ["load_2"]


#: Ranges that each pass their limit but together draw, for 7 of the first 64 test seeds, a
#: plant without a steady state at the drawn initial temperature (the first: seed 10000014).
NO_START = (
    "name: x\nparams: {x12_in: 41294.0}\nuncertainty: {A_factor: {loguniform: [0.01, 474.0]}}\n"
)


def test_ranges_that_draw_a_plant_without_a_steady_state_are_refused_at_load(tmp_path):
    from alkyl_gym.env import AlkylationEnv
    from alkyl_gym.physics.model import SteadyStateError
    from alkyl_gym.scenarios import Scenario
    from alkyl_gym.scenarios.spec import CHECKED_DRAWS

    path = tmp_path / "x.yaml"
    path.write_text(NO_START)
    with pytest.raises(ValueError) as err:
        Scenario.load(path)
    message = str(err.value)
    assert message.startswith(f"{path}: its ranges draw plants without a steady state")
    assert f"7 of {CHECKED_DRAWS} draws checked at load (the first: test seed 10000014" in message
    # the check draws as the env does: the seed it names is one reset() cannot start
    scenario = Scenario.from_dict(yaml_load(NO_START))
    with pytest.raises(SteadyStateError):
        AlkylationEnv(scenario=scenario).reset(seed=10000014)
    AlkylationEnv(scenario=scenario).reset(seed=10000000)  # and one it passed can


def yaml_load(text: str):
    from alkyl_gym import yaml_io

    return yaml_io.load(text, "text")
