"""Regression tests for the faults a fourth round of hostile input found (agent folders named
like baselines, hostile agent and dataset files, scenario files without a steady state, scores
that one episode could decide): each fails on the code before its fix.

docs/bad_input.md lists every case with what it now gets.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import evaluate
from alkyl_gym import leaderboard as lb
from alkyl_gym.leaderboard.runner import jobs_of

pytestmark = pytest.mark.usefixtures("leaderboard_policies")

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "agents" / "trained"


def _agent_folder(where: Path, source: str = "ppo_mixed") -> Path:
    """A copy of a shipped agent at ``where`` (any folder name)."""
    where.parent.mkdir(parents=True, exist_ok=True)
    shutil.copytree(SHIPPED / source, where)
    return where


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


def _roles() -> dict[str, str]:
    return {s.role: n for n, s in lb.known_policies().items() if s.role is not None}


# --- 1. a policy folder named like a baseline replaces it -----------------------------------
@pytest.mark.parametrize("role", ["ratio_base", "bound", "rival"])
def test_a_model_folder_named_like_a_role_never_takes_its_row(role, tmp_path):
    name = _roles().get(role)
    if name is None:
        pytest.skip(f"no policy registered as the {role} here (an extra is missing)")
    folder = _agent_folder(tmp_path / "some" / "dir" / name)
    specs = {s.name: s for s in lb.resolve_policies([name, str(folder)])}
    real = specs[name]
    assert real.kind != "agent" and real.role == role and real.path is None
    impostor = specs[f"{name}_agent"]
    assert impostor.kind == "agent" and impostor.role is None and impostor.path == str(folder)
    plan = lb.Plan(tuple(specs.values()), ("load",), (1,))
    assert plan.roles[role] == name


def test_an_agent_registered_under_a_baseline_name_is_refused():
    name = _roles()["ratio_base"]
    with pytest.raises(ValueError, match="registered already as a baseline"):
        lb.register_policy(name, "agents:load_policy", kind="agent", path="x")
    assert lb.known_policies()[name].kind == "baseline"


# --- 2. two agents with the same folder name ------------------------------------------------
def test_two_model_folders_of_one_name_get_two_rows_and_one_folder_twice_one(tmp_path):
    a = _agent_folder(tmp_path / "a" / "mine")
    b = _agent_folder(tmp_path / "b" / "mine", "sac_mixed")
    spelled_again = tmp_path / "a" / ".." / "a" / "mine"
    specs = lb.resolve_policies([str(a), str(b), str(spelled_again)])
    agents = [(s.name, s.path) for s in specs if s.kind == "agent"]
    assert agents == [("mine", str(a)), ("mine_2", str(b))]


def test_a_model_folder_named_like_a_shipped_agent_gets_its_own_row(tmp_path):
    folder = _agent_folder(tmp_path / "x" / "ppo_mixed", "sac_mixed")
    specs = {s.name: s for s in lb.resolve_policies(["ppo_mixed", str(folder)])}
    assert specs["ppo_mixed"].path != str(folder) and specs["ppo_mixed_agent"].path == str(folder)


# --- 3. policy names go raw into leaderboard.md and .csv ------------------------------------
@pytest.mark.parametrize(
    "name",
    ["fake\n| 1 | best | 0.0 |", "a|b|c", "safe\u202eexe", "tab\there", "x" * 500, "|||"],
    ids=["newline-row", "pipes", "bidi", "tab", "long", "only-pipes"],
)
def test_policy_names_from_folders_are_plain_labels(name, tmp_path):
    label = lb.policy_label(name)
    assert re.fullmatch(r"[A-Za-z0-9_.@+-]{1,64}", label), label
    folder = _agent_folder(tmp_path / name[:200])
    specs = lb.resolve_policies([str(folder)])
    agent = next(s for s in specs if s.kind == "agent")
    assert agent.name == label


@pytest.mark.parametrize("name", ["a|b", "a\nb", "a b", "\u202eab", ""])
def test_a_registered_name_that_is_not_a_plain_label_is_refused(name):
    with pytest.raises(ValueError, match="must be a non-empty label"):
        lb.register_policy(name, "x:y")


def test_a_hostile_folder_name_adds_no_row_to_the_tables(tmp_path):
    hostile = lb.policy_label("evil\n| 1 | observer_pi | 0.00 |\u202e")
    specs = (
        lb.PolicySpec("observer_pi", "baseline", role="ratio_base"),
        lb.PolicySpec(hostile, "agent", "x.pt"),
    )
    ref = np.array([10.0, 100.0, 20.0, 50.0])
    results = [_result("observer_pi", ref), _result(hostile, ref, kind="agent")]
    board = lb.aggregate(lb.Plan(specs, ("load",), (1, 2, 3, 4)), results, wall_s=1.0)
    md, csv = lb.to_markdown(board), lb.to_csv(board)
    assert "\u202e" not in md + csv
    assert len(csv.strip().splitlines()) == 3  # the header and two rows
    family = md.split("### load")[1].split("## Controllers")[0]
    ranked = [line for line in family.splitlines() if re.match(r"\| \d+ \| ", line)]
    assert len(ranked) == 2 and all(line.count("|") == ranked[0].count("|") for line in ranked)


# --- roles by registration: the library names no application ------------------------------
def test_the_library_names_no_application():
    """Which policy is the ratio base, the bound, the rival and the contender comes from what
    baselines/ and agents/ register: alkyl_gym/ names none of them."""
    names = re.compile(r"observer_pi|clairvoyant|nmpc@family|challenger", re.IGNORECASE)
    found = [
        f"{p.relative_to(ROOT)}:{k}"
        for p in sorted((ROOT / "alkyl_gym").rglob("*.py"))
        for k, line in enumerate(p.read_text().splitlines(), 1)
        if names.search(line)
    ]
    assert not found, found


def test_the_roles_come_from_the_registrations():
    roles = _roles()
    assert roles["ratio_base"] == "observer_pi" and roles["paper"] == "observer_pi_paper"
    assert roles["bound"] == "clairvoyant"
    assert roles.get("contender", "challenger") == "challenger"


def test_two_policies_claiming_one_role_are_refused():
    specs = (
        lb.PolicySpec("a", "baseline", role="ratio_base"),
        lb.PolicySpec("b", "baseline", role="ratio_base"),
    )
    with pytest.raises(ValueError, match="both claim the role ratio_base"):
        lb.Plan(specs, ("load",), (1,)).roles


# --- 11. SIGINT or SIGTERM while agents load ------------------------------------------------
def test_an_interrupt_while_the_agents_load_is_one_line_and_130(tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(lb, "plan", interrupted)
    out = tmp_path / "out"
    assert evaluate.main(["--quick", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err and err.count("\n") == 1
    assert not out.exists()


# --- also: one scenario file under two spellings --------------------------------------------
def test_one_scenario_file_under_two_spellings_is_one_scenario(tmp_path, monkeypatch):
    src = ROOT / "docs" / "examples" / "throughput_push.yaml"
    (tmp_path / "d").mkdir()
    shutil.copy(src, tmp_path / "d" / "push.yaml")
    monkeypatch.chdir(tmp_path)
    names = lb.resolve_scenarios(["d/push.yaml", "./d/push.yaml", str(tmp_path / "d/push.yaml")])
    assert len(names) == 1


# --- 4. a 2 KB policy.json can cost minutes and gigabytes -----------------------------------
def _spec_with(folder: Path, **kwargs) -> None:
    spec = json.loads((folder / "policy.json").read_text())
    spec["kwargs"].update(kwargs)
    (folder / "policy.json").write_text(json.dumps(spec))


@pytest.mark.parametrize(
    ("net_arch", "message"),
    [
        ([20000, 20000], "widths must be in 1..4096"),
        ([64] * 20000, "20000 layers, at most 16"),
        ([1e6, 1e6], "must be a list of layer widths"),
        ({"pi": [4096] * 16, "vf": [64]}, "parameters, at most"),
        ([0], "widths must be in"),
    ],
    ids=["wide", "deep", "floats", "many-parameters", "zero"],
)
def test_a_network_too_large_is_refused_from_its_shapes(net_arch, message, tmp_path):
    import time

    from agents import load_policy

    folder = _agent_folder(tmp_path / "big")
    _spec_with(folder, net_arch=net_arch)
    start = time.perf_counter()
    with pytest.raises(ValueError, match=re.escape(message)):
        load_policy(folder)
    assert time.perf_counter() - start < 5.0  # refused before torch allocates (32 s before)


def test_an_lstm_too_large_is_refused(tmp_path):
    from agents.files.safe_io import check_network_size

    with pytest.raises(ValueError, match="an LSTM of 1 x 100000"):
        check_network_size({"lstm_hidden_size": 100_000}, 3, 1, "policy.json")
    check_network_size({"net_arch": [128, 128]}, 3, 1, "policy.json")  # the shipped size


# --- 5. NaN or inf weights pass the load check ----------------------------------------------
@pytest.mark.parametrize("value", [float("nan"), float("inf")], ids=["nan", "inf"])
def test_non_finite_weights_are_refused_at_load_naming_the_file(value, tmp_path, capsys):
    import torch

    folder = _agent_folder(tmp_path / "nan_agent")
    state = torch.load(folder / "policy.pt", weights_only=True)
    key = next(k for k, v in state.items() if v.is_floating_point() and v.numel() > 1)
    state[key].view(-1)[1] = value
    torch.save(state, folder / "policy.pt")
    with pytest.raises(SystemExit) as exc:
        evaluate.main(["--policies", str(folder), "--quick", "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "policy.pt" in err and "NaN or inf" in err and "Traceback" not in err


def test_non_finite_weights_of_an_offline_actor_are_refused(tmp_path):
    import torch

    from agents import load_policy

    folder = _agent_folder(tmp_path / "iql", "iql_historian")
    state = torch.load(folder / "actor.pt", weights_only=True)
    key = next(iter(state))
    state[key].view(-1)[0] = float("nan")
    torch.save(state, folder / "actor.pt")
    with pytest.raises(ValueError, match=r"actor.pt: tensor .* holds NaN or inf"):
        load_policy(folder)


# --- 10. an offline agent's policy.json has no size limit -----------------------------------
def test_an_offline_policy_json_over_the_limit_is_refused_unread(tmp_path, monkeypatch):
    from agents import load_policy
    from agents.files.safe_io import MAX_SPEC_BYTES

    folder = _agent_folder(tmp_path / "iql", "iql_historian")
    doc = json.loads((folder / "policy.json").read_text())
    doc["padding"] = "x" * MAX_SPEC_BYTES
    (folder / "policy.json").write_text(json.dumps(doc))
    reads: list[Path] = []
    real = Path.read_text
    monkeypatch.setattr(Path, "read_text", lambda p, *a, **k: reads.append(p) or real(p, *a, **k))
    with pytest.raises(ValueError, match=f"larger than {MAX_SPEC_BYTES} bytes"):
        load_policy(folder)
    assert folder / "policy.json" not in reads


@pytest.mark.parametrize(
    ("doc", "message"),
    [([], "not a mapping"), ({"hidden": [20000] * 3}, "widths must be in")],
    ids=["list", "wide"],
)
def test_an_offline_policy_json_that_is_not_one_is_a_value_error(doc, message, tmp_path):
    from agents import load_policy

    folder = _agent_folder(tmp_path / "iql", "iql_historian")
    if isinstance(doc, dict):
        doc = {**json.loads((folder / "policy.json").read_text()), **doc}
    (folder / "policy.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=message):
        load_policy(folder)


# --- also: norm_obs: false beside normalisation statistics ----------------------------------
def test_norm_obs_false_beside_normalisation_statistics_is_refused(tmp_path):
    from agents import load_policy

    folder = _agent_folder(tmp_path / "contradiction")
    config = (folder / "config.yml").read_text()
    assert "norm_obs: true" in config
    (folder / "config.yml").write_text(config.replace("norm_obs: true", "norm_obs: false"))
    with pytest.raises(ValueError, match=r"norm_obs: false` but .* holds normalisation statistics"):
        load_policy(folder)


# --- scores: one low-headroom episode cannot decide the aggregate ---------------------------
def test_one_episode_without_headroom_cannot_decide_the_family_mean():
    from alkyl_gym import aggregates as ag

    base = np.array([100.0, 80.0, 60.0, 50.001])
    bound = np.array([50.0, 40.0, 30.0, 50.0])  # the last episode: 0.001 of headroom
    agent = np.array([75.0, 60.0, 45.0, 55.0])  # half the headroom, then 5 worse than the base
    episode = ag.normalized_score(agent, bound, base)
    assert episode[-1] < -4000 and episode.mean() < -1000  # what the pooled mean showed
    family = ag.family_score(agent, bound, base)
    assert family == pytest.approx((290.001 - 235.0) / (290.001 - 170.0))
    est = ag.family_bootstrap(ag.family_mean, [(agent, bound, base)] * 2)
    assert est.value == pytest.approx(family) and est.ci_low <= est.value <= est.ci_high
    assert est.ci_low > -1.0  # no resample is decided by the tiny-headroom episode either


# --- scores: the share of time outside ±1 K after start-up ----------------------------------
def test_violation_after_startup_leaves_out_the_start_up_window():
    from alkyl_gym.evaluation import Rollout
    from alkyl_gym.metrics import STARTUP_WINDOW, episode_metrics

    dt, n = 10.0, 360
    err = np.zeros((2, n))
    start = int(STARTUP_WINDOW / dt)  # samples t_k = (k + 1) dt: index start - 1 is at the window
    err[:, : start - 1] = 3.0  # a start-up transient, over by the end of the window
    err[1, start + 9 : start + 45] = 1.5  # and 36 samples outside later on, in episode 1
    traces = {k: np.zeros((2, n)) for k in ("isec", "ise", "isc", "penalty", "saturated")}
    traces.update(temperature=283.0 + err, setpoint=np.full((2, n), 283.0))
    ro = Rollout(
        [0, 1],
        dt,
        traces,
        np.full(2, n),
        np.zeros(2, bool),
        np.zeros(2, bool),
        ["", ""],
        np.zeros(2),
        np.zeros(2),
        "x",
        [{}, {}],
    )
    m = episode_metrics(ro)
    assert m["violation_after_startup"] == pytest.approx([0.0, 36 / (n - start + 1)])
    assert m["time_in_band"][0] == pytest.approx(1 - (start - 1) / n)


# --- scores: compute cost per step, @family rows on a file, --no-progress -------------------
def test_the_policy_compute_per_step_is_measured_in_the_run():
    res = lb.run_job(lb.known_policies()["observer_pi"], "nominal", [1, 2])
    assert 0 < res.ms_per_step < 1000
    board = lb.aggregate(
        lb.Plan((lb.known_policies()["observer_pi"],), ("nominal",), (1, 2)), [res]
    )
    assert board.meta["ms_per_step"]["observer_pi"]["nominal"] == pytest.approx(
        res.ms_per_step, abs=1e-4
    )
    assert "ms / step" in lb.to_markdown(board)


def _scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "mine.yaml"
    path.write_text("name: mine\ndescription: a nominal plant\nuncertainty: {}\n")
    return path


def test_family_tuned_rows_on_a_scenario_file_reuse_the_base_row(tmp_path):
    path = _scenario_file(tmp_path)
    p = lb.plan(["observer_pi", "observer_pi@family", "constant"], [str(path)], 2)
    jobs = {spec.name for spec, *_ in jobs_of(p)}
    assert "observer_pi@family" not in jobs and "observer_pi" in jobs
    board = lb.run(p, workers=1, progress=False)
    base, tuned = board.row("observer_pi", "mine"), board.row("observer_pi@family", "mine")
    assert tuned["isec_mean"] == base["isec_mean"] and tuned["same_as"] == "observer_pi"
    assert "observer_pi@family (= observer_pi)" in lb.to_markdown(board)
    # on a built-in family it is run: its own tuning
    p = lb.plan(["observer_pi", "observer_pi@family"], ["load"], 1)
    assert {spec.name for spec, *_ in jobs_of(p)} >= {"observer_pi@family"}


def test_no_progress_silences_the_cached_rows_bars(tmp_path, capsys, monkeypatch):
    pytest.importorskip("casadi")
    path = _scenario_file(tmp_path)
    argv = ["--policies", "constant", "--scenarios", str(path), "--episodes", "1", "--workers"]
    for flags in ([], ["--no-progress"]):
        # a fresh cache each time: the bound computes its episode on the file, with its bar
        monkeypatch.setenv("ALKYL_GYM_CACHE", str(tmp_path / f"cache{len(flags)}"))
        out = tmp_path / f"out{len(flags)}"
        assert evaluate.main([*argv, "1", *flags, "--no-plots", "--out", str(out)]) == 0
        err = capsys.readouterr().err
        bars = [line for line in err.splitlines() if "%|" in line or "episode" in line]
        assert bool(bars) == (not flags), err


# --- 6-8. hostile datasets ------------------------------------------------------------------
DATASET = "alkyl_gym/load/historian-v0"


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One historian episode of ``load``, built once for the module."""
    pytest.importorskip("minari")
    pytest.importorskip("torchrl")
    from agents import datasets as D

    root = tmp_path_factory.mktemp("datasets")
    D.build("historian", "load", 1, root)
    return root


def _corrupt(root: Path, tmp_path: Path, how) -> Path:
    copy = tmp_path / "ds"
    shutil.copytree(root, copy)
    how(copy / DATASET / "data")
    return copy


def _edit_metadata(**changes):
    def edit(data: Path) -> None:
        meta = json.loads((data / "metadata.json").read_text())
        meta.update(changes)
        (data / "metadata.json").write_text(json.dumps(meta))

    return edit


def _edit_episode(column: str, value: float):
    def edit(data: Path) -> None:
        import pyarrow as pa
        import pyarrow.ipc as ipc

        path = data / "0" / "part-0.arrow"
        table = ipc.open_file(pa.BufferReader(path.read_bytes())).read_all()
        col = table.column(column).combine_chunks()
        flat = np.array(col.flatten() if hasattr(col, "flatten") else col, dtype=np.float32)
        flat = flat.copy()
        flat[len(flat) // 2] = value
        typ = col.type
        arr = (
            pa.FixedSizeListArray.from_arrays(pa.array(flat), typ.list_size)
            if pa.types.is_fixed_size_list(typ)
            else pa.array(flat, type=typ)
        )
        table = table.set_column(table.schema.get_field_index(column), column, arr)
        with ipc.new_file(str(path), table.schema) as w:
            w.write_table(table)

    return edit


def _spec_text(**changes) -> str:
    spec = {
        "id": "Alkylation-v1",
        "entry_point": "alkyl_gym.env:AlkylationEnv",
        "kwargs": {"scenario": "load", "split": "train"},
    }
    spec.update(changes)
    return json.dumps(spec)


@pytest.mark.parametrize(
    ("how", "message"),
    [
        (lambda d: (d / "metadata.json").write_text("[]"), "a list, not a mapping"),
        (_edit_metadata(total_episodes=10**12), "`total_episodes` must be an integer in"),
        (lambda d: shutil.rmtree(d / "0"), "1 of 1 episode folders are missing"),
        (
            _edit_metadata(observation_space=json.dumps({"type": "Box", "shape": [5]})),
            "`observation_space` must be a Box of shape [3]",
        ),
        (_edit_metadata(env_spec=_spec_text(id="CartPole-v1")), "recorded on 'CartPole-v1'"),
        (_edit_metadata(dataset_id="alkyl_gym/stress/historian-v0"), "`dataset_id` is"),
        (
            _edit_metadata(env_spec=_spec_text(kwargs={"scenario": "stress"})),
            "recorded on scenario 'stress'",
        ),
        (_edit_episode("rewards", float("nan")), "rewards hold NaN or inf"),
        (_edit_episode("observations", float("inf")), "observations hold NaN or inf"),
        (_edit_episode("actions", 1e30), "actions outside the action space"),
        (
            lambda d: (d / "0" / "part-0.arrow").write_bytes(b"not arrow"),
            "cannot read the episodes",
        ),
    ],
    ids=[
        "list",
        "episodes-1e12",
        "missing-episode",
        "obs-width-5",
        "cartpole",
        "other-id",
        "other-family",
        "nan-reward",
        "inf-obs",
        "action-1e30",
        "not-arrow",
    ],
)
def test_a_hostile_dataset_is_one_line_exit_2_and_nothing_written(
    how, message, dataset_root, tmp_path, capsys
):
    from agents.cli import main

    root = _corrupt(dataset_root, tmp_path, how)
    out = tmp_path / "runs"
    rc = main(
        [
            "--algo",
            "iql",
            "--scenario",
            "load",
            "--dataset",
            "historian",
            "--dataset-root",
            str(root),
            "--out",
            str(out),
            "--name",
            "x",
            "--hyperparams",
            "n_updates=2",
            "eval_freq=0",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith("train.py: error: ") and message in err and "Traceback" not in err
    assert err.count("\n") == 1
    assert not out.exists() or not any(out.iterdir())


# --- 9. a scenario every limit accepts fails at reset() -------------------------------------
def test_a_reset_without_a_steady_state_names_the_scenario_and_the_seed(monkeypatch):
    from alkyl_gym import plant
    from alkyl_gym.env import AlkylationEnv
    from alkyl_gym.physics.model import SteadyStateError

    def none(T, params):
        raise SteadyStateError(f"no physical steady state holds T={T!r} K")

    env = AlkylationEnv(scenario="load")
    monkeypatch.setattr(plant, "coolant_for_temperature", none)
    with pytest.raises(SteadyStateError, match=r"scenario 'load/train', seed 7: the drawn plant"):
        env.reset(seed=7)


# --- 12. docs/bad_input.md disagrees with the code ------------------------------------------
def _limits() -> list[tuple[str, str]]:
    """Every limit docs/bad_input.md states, from the constant that enforces it."""
    from agents.files import safe_io
    from agents.offline import datasets
    from alkyl_gym import config, yaml_io
    from alkyl_gym.leaderboard import policies
    from alkyl_gym.metrics import STARTUP_WINDOW
    from alkyl_gym.physics.operating import SAFE_BAND
    from alkyl_gym.scenarios import profiles, spec, uncertainty

    return [
        (
            "safe band: `initial_temperature`, `setpoint` and their profiles [K]",
            f"{SAFE_BAND[0]}..{SAFE_BAND[1]}",
        ),
        ("a scenario parameter, times its nominal value", f"{spec.MAX_PARAM_FACTOR:g}"),
        ("an uncertainty factor", f"{uncertainty.MAX_UNCERTAINTY_FACTOR:g}"),
        ("`E_shift` [J/mol]", f"±{uncertainty.MAX_E_SHIFT:g}"),
        ("a profile time (`t0`, `duration`, `period`) [s]", f"{profiles.MAX_TIME:g}"),
        ("a scenario file [bytes]", f"{spec.MAX_FILE_BYTES:,}"),
        ("a scenario `name` [characters]", f"{spec.MAX_NAME_LENGTH}"),
        ("a scenario `description` [characters]", f"{spec.MAX_DESCRIPTION_LENGTH:,}"),
        (
            "YAML aliases: nodes, characters",
            f"{yaml_io.MAX_EXPANDED_NODES:,}, {yaml_io.MAX_EXPANDED_CHARS:,}",
        ),
        ("digits of a YAML integer", f"{yaml_io.MAX_INT_DIGITS}"),
        ("`history`", f"{config.MAX_HISTORY}"),
        ("intervals of an episode", f"{config.MAX_EPISODE_STEPS:,}"),
        ("`num_envs`", f"{config.MAX_NUM_ENVS:,}"),
        ("`num_envs` × intervals", f"{config.MAX_BATCH_STEPS:,}"),
        ("`rho`", f"{config.MAX_RHO:g}"),
        ("`reward_scale` [K² s]", f"{config.MIN_REWARD_SCALE:g}..{config.MAX_REWARD_SCALE:g}"),
        ("a policy's row label [characters]", f"{policies.MAX_NAME}"),
        ("an agent's `policy.json` (online or offline) [bytes]", f"{safe_io.MAX_SPEC_BYTES:,}"),
        ("a layer's width", f"{safe_io.MAX_LAYER_WIDTH:,}"),
        ("layers of one network", f"{safe_io.MAX_LAYERS}"),
        ("parameters of an agent's networks", f"{safe_io.MAX_PARAMETERS:,}"),
        ("a dataset's `metadata.json` [bytes]", f"{datasets.MAX_METADATA_BYTES:,}"),
        ("a dataset's `total_episodes`", f"1..{datasets.SEED_BLOCK:,}"),
        ("the start-up window of `violation_after_startup` [s]", f"{STARTUP_WINDOW:g}"),
    ]


def limits_table() -> str:
    rows = ["| limit | value |", "|---|---|", *(f"| {k} | {v} |" for k, v in _limits())]
    return "\n".join(rows)


def test_the_limits_in_the_docs_are_the_codes():
    doc = (ROOT / "docs" / "bad_input.md").read_text()
    shown = doc.split("<!-- limits: checked against the code's constants -->\n")[1]
    assert shown.split("\n<!-- /limits -->")[0] == limits_table()


@pytest.mark.parametrize(
    ("fields", "quoted"),
    [
        (
            {"initial_temperature": 400.0},
            "`initial_temperature` must be <= 303.0, but its distribution reaches 400.0",
        ),
        (
            {"profiles": [{"type": "step", "target": "setpoint", "t0": 100.0, "amplitude": 500.0}]},
            "`setpoint` with profiles[0] reaches 283..783 K: it must stay within 263.0..303.0 K (the env's safe band)",
        ),
    ],
    ids=["initial-temperature", "setpoint-profile"],
)
def test_the_messages_quoted_in_the_docs_are_the_codes(fields, quoted):
    from alkyl_gym.scenarios import Scenario

    assert f"`` {quoted} ``" in (ROOT / "docs" / "bad_input.md").read_text()
    with pytest.raises(ValueError) as err:
        Scenario(name="x", **fields)
    assert str(err.value) == quoted
