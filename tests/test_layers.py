"""The layers of the house (docs/architecture.md, "The layers"): import-linter's contracts in
pyproject.toml are kept, an import against them breaks them with the contract's message, and no
two modules of the three libraries import each other, even only for type checking."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.test_architecture import _cycles

pytest.importorskip("importlinter")  # import-linter needs Python 3.11, as tomllib does
grimp = pytest.importorskip("grimp")  # import-linter's graph library
tomllib = pytest.importorskip("tomllib")

ROOT = Path(__file__).resolve().parents[1]
LIBRARIES = ("agents", "baselines", "alkyl_gym")
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def _lint_imports(root: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` on the packages under ``root``, with ``root/pyproject.toml``'s contracts
    (the file it reads in the folder it runs in)."""
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache"],
        cwd=root,
        env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_contracts_name_every_package_of_agents() -> None:
    """The agents' layers contract is exhaustive: a new package of agents/ is placed in a layer."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    contracts = {c["id"]: c for c in config["contracts"]}
    assert contracts["agents"]["exhaustive"] is True
    assert contracts["house"]["layers"] == list(LIBRARIES)
    assert contracts["agents"]["layers"][3] == "online | offline | imitation"


def test_the_contracts_are_kept() -> None:
    done = _lint_imports(ROOT)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    assert "Contracts: 3 kept, 0 broken." in done.stdout


#: A deliberate import against the order, where it is written, and what the contract then says.
BACK_IMPORTS = {
    "up": (
        "agents/env/designs.py",
        "import agents.files.policy",
        ["agents/ in layers, the three learners independent BROKEN",
         "agents.env is not allowed to import agents.files"],
    ),
    "between learners": (
        "agents/online/training.py",
        "import agents.imitation.dagger",
        ["agents/ in layers, the three learners independent BROKEN",
         "agents.online is not allowed to import agents.imitation"],
    ),
    "library to application": (
        "alkyl_gym/metrics.py",
        "import baselines.controllers",
        ["agents over baselines over the env library BROKEN",
         "alkyl_gym is not allowed to import baselines"],
    ),
    "module cycle": (
        "agents/files/safe_io.py",
        "import agents.files.policy",
        ["no cycle between the packages or modules of any package BROKEN",
         "No cycles are allowed in agents.files.", "- .safe_io -> .policy (1 import)"],
    ),
}  # fmt: skip


@pytest.fixture(scope="module")
def copy_of_the_house(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The three libraries' Python files and pyproject.toml, copied (the graph is read from the
    sources; nothing is imported)."""
    root = tmp_path_factory.mktemp("house")
    shutil.copy2(ROOT / "pyproject.toml", root / "pyproject.toml")
    for package in LIBRARIES:
        for path in (ROOT / package).rglob("*.py"):
            dest = root / path.relative_to(ROOT)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, dest)
    return root


@pytest.mark.parametrize("case", sorted(BACK_IMPORTS))
def test_an_import_against_the_order_breaks_a_contract(copy_of_the_house: Path, case: str) -> None:
    where, line, messages = BACK_IMPORTS[case]
    path = copy_of_the_house / where
    original = path.read_text()
    try:
        path.write_text(original + f"\n{line}  # against the order\n")
        done = _lint_imports(copy_of_the_house)
    finally:
        path.write_text(original)
    assert done.returncode == 1, done.stdout[-4000:] + done.stderr[-2000:]
    for message in messages:
        assert message in done.stdout, (message, done.stdout[-4000:])


def test_the_copy_of_the_house_keeps_the_contracts(copy_of_the_house: Path) -> None:
    """The copy, as it is, keeps every contract: what breaks one above is the line written."""
    done = _lint_imports(copy_of_the_house)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]


def _module_graph() -> dict[str, set[str]]:
    """Module -> the modules of the three libraries it imports, as grimp reads them: at the top,
    in functions, under ``if TYPE_CHECKING:`` and ``__main__`` guards alike."""
    graph = grimp.build_graph(*LIBRARIES, cache_dir=None)
    modules = set(graph.modules)
    return {m: set(graph.find_modules_directly_imported_by(m)) & modules for m in modules}


def test_no_module_cycle_in_the_libraries() -> None:
    graph = _module_graph()
    assert "alkyl_gym.config" in graph["alkyl_gym.plotting"]  # a TYPE_CHECKING import is seen
    assert _cycles(graph) == []
