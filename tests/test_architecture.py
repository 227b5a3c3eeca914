"""The shape of the house: the env library imports none of its applications, nothing heavy on
``import alkyl_gym``, and no import cycle among the repository's modules."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = "alkyl_gym"
APPLICATIONS = ("baselines", "agents")
#: Code beside the library and the applications that the import graph covers too (not tests/).
TOOLS = ("benchmarks",)
#: What ``import alkyl_gym`` and ``gymnasium.make`` must not load (the extras and the apps).
HEAVY = ("torch", "stable_baselines3", "sb3_contrib", "matplotlib", "casadi", *APPLICATIONS)


def _modules() -> dict[str, Path]:
    """Every module of the library, the applications, the benchmarks and the two scripts, by
    dotted name."""
    out = {"evaluate": ROOT / "evaluate.py", "train": ROOT / "train.py"}
    for pkg in (LIBRARY, *APPLICATIONS, *TOOLS):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _is_main_guard(node: ast.If) -> bool:
    """``if __name__ == "__main__":``: runs only as a script, when the module is ``__main__``
    and not the package's module, so its imports close no cycle of modules."""
    test = node.test
    return (
        isinstance(test, ast.Compare)
        and isinstance(test.left, ast.Name)
        and test.left.id == "__name__"
        and any(isinstance(c, ast.Constant) and c.value == "__main__" for c in test.comparators)
    )


def _imports(path: Path, name: str, known: set[str]) -> set[str]:
    """The repository modules ``path`` imports, at the top or inside functions (lazy imports
    count), leaving out ``if TYPE_CHECKING:`` blocks (never run) and ``__main__`` guards."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and (_is_type_checking(node) or _is_main_guard(node)):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in known else base)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    out = set()
    for mod in found:
        # the deepest repository module the name lies in (``a.b.c`` -> ``a.b`` if ``c`` is a name)
        while mod and mod not in known:
            mod = mod.rpartition(".")[0]
        if mod and mod != name:
            out.add(mod)
    return out


#: An entry string, ``"package.module:attr"``, as resolved by ``importlib`` at run time.
_ENTRY = re.compile(r"^([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*):[A-Za-z_]\w*$")


def _entry_strings(path: Path, name: str, known: set[str]) -> set[str]:
    """The repository modules that ``path`` names in entry strings (providers, factories, entry
    points): imported by ``importlib`` at run time, so they are arrows as real as an import."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            match = _ENTRY.match(node.value)
            if match and match.group(1) in known and match.group(1) != name:
                out.add(match.group(1))
    return out


def _graph() -> dict[str, set[str]]:
    """Module -> the repository modules it imports (top, lazy, or by entry string)."""
    mods = _modules()
    known = set(mods)
    return {
        name: _imports(path, name, known) | _entry_strings(path, name, known)
        for name, path in mods.items()
    }


def _top_level(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph collapsed to the repository's top-level parts (a package or a script)."""
    top: dict[str, set[str]] = {}
    for mod, deps in graph.items():
        top.setdefault(mod.split(".")[0], set()).update(d.split(".")[0] for d in deps)
    for pkg in top:
        top[pkg].discard(pkg)
    return top


def _documented_arrows(text: str) -> dict[str, set[str]]:
    """The arrows of docs/architecture.md's ``text`` block that follows the marker comment."""
    block = re.search(
        r"<!-- the arrows between top-level parts;[^>]*-->\s*```text\n(.*?)```", text, re.S
    )
    assert block, "docs/architecture.md has lost its block of arrows"
    out: dict[str, set[str]] = {}
    for line in block.group(1).strip().splitlines():
        src, arrow, dsts = line.partition("→")
        assert arrow, f"not an arrow: {line!r}"
        deps = {d.strip().removesuffix(".py") for d in dsts.split(",")} - {"(nothing)"}
        out[src.strip().removesuffix(".py")] = deps
    return out


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def test_the_graph_sees_lazy_imports() -> None:
    """The parser finds an import inside a function and resolves relative and ``from`` forms
    (so that the checks below can fail)."""
    graph = _graph()
    assert "alkyl_gym.leaderboard.plots" in graph["alkyl_gym.leaderboard.io"]  # in write()
    assert (
        "alkyl_gym.physics.kernels" in graph["alkyl_gym.plant"]
    )  # ``from alkyl_gym import kernels``
    assert "alkyl_gym.leaderboard" in graph["baselines.registry"]  # in register_all()
    assert "baselines.registry" in graph["evaluate"]  # only by the entry string of a provider
    assert _documented_arrows(
        "<!-- the arrows between top-level parts; x -->\n```text\na.py → b, c\nc → (nothing)\n```"
    ) == {"a": {"b", "c"}, "c": set()}
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_the_library_imports_no_application() -> None:
    graph = _graph()
    wrong = {
        mod: sorted(
            dep for dep in deps if dep.split(".")[0] in (*APPLICATIONS, "evaluate", "train")
        )
        for mod, deps in graph.items()
        if mod.split(".")[0] == LIBRARY
    }
    assert not {m: d for m, d in wrong.items() if d}
    # nor by name in a string (an entry point, a provider, import_module); docstrings aside
    for path in (ROOT / LIBRARY).rglob("*.py"):
        tree = ast.parse(path.read_text())
        docs = {
            id(node.body[0].value)
            for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and node.body
            and isinstance(node.body[0], ast.Expr)
        }
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and id(node) not in docs
            ):
                word = node.value.split(":")[0].split(".")[0]
                assert word not in APPLICATIONS, (path, node.value)


def test_no_import_cycle_in_the_library_and_baselines() -> None:
    graph = _graph()
    part = {m: d for m, d in graph.items() if m.split(".")[0] in (LIBRARY, "baselines")}
    assert _cycles(part) == []


def test_the_top_level_packages_point_one_way() -> None:
    """Collapsed to packages: the scripts over agents over baselines over the library."""
    top = _top_level(_graph())
    assert top[LIBRARY] == set()
    assert _cycles(top) == []


def test_the_documented_arrows_are_the_code_s() -> None:
    """docs/architecture.md's arrows between top-level parts are exactly the import graph's, so
    that the picture cannot drift from the code (an arrow added or dropped fails here)."""
    documented = _documented_arrows((ROOT / "docs" / "architecture.md").read_text())
    assert documented == _top_level(_graph())


def test_no_import_cycle_anywhere() -> None:
    assert _cycles(_graph()) == []


@pytest.mark.parametrize(
    "code",
    [
        "import alkyl_gym",
        "import gymnasium as gym; gym.make('alkyl_gym:Alkylation-v1').reset(seed=0)",
        "import alkyl_gym.leaderboard",
    ],
    ids=["import", "make", "leaderboard"],
)
def test_import_loads_nothing_heavy(code: str) -> None:
    """``import alkyl_gym`` (and making the env, and the leaderboard library) in a fresh
    interpreter loads neither torch, SB3, matplotlib, CasADi nor the applications."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=ROOT
    )
    loaded = set(json.loads(out.stdout.strip().splitlines()[-1]))
    assert "alkyl_gym" in loaded
    assert not sorted(m for m in loaded if m.split(".")[0] in HEAVY)


def test_a_missing_extra_names_what_to_install() -> None:
    code = (
        "import sys; sys.modules['matplotlib'] = None\n"
        "import gymnasium as gym\n"
        "env = gym.make('alkyl_gym:Alkylation-v1', render_mode='rgb_array'); env.reset(seed=0)\n"
        "env.render()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode != 0
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("ImportError: render() needs matplotlib") and "alkyl_gym[plots]" in last


#: What a test of the library must not load: the applications, the scripts, the benchmarks.
_NOT_LIBRARY = (*APPLICATIONS, *TOOLS, "evaluate", "train")


def _library_test_modules() -> list[Path]:
    """The test modules that import (at the top or lazily) nothing but the library."""
    known = set(_modules())
    out = []
    for path in sorted((ROOT / "tests").glob("test_*.py")):
        deps = _imports(path, f"tests.{path.stem}", known)
        if path.name != Path(__file__).name and not any(
            d.split(".")[0] in _NOT_LIBRARY for d in deps
        ):
            out.append(path)
    return out


def test_the_library_tests_load_no_application(tmp_path: Path) -> None:
    """The physics, scenario and env tests, with every fixture they use set up as pytest does it
    (``--setup-only``: conftest's fixtures run, the tests' bodies do not), leave neither the
    applications nor evaluate.py in ``sys.modules``: registering the leaderboard's policies is
    the business of the tests that ask for it, not a session fixture for all."""
    paths = _library_test_modules()
    names = {p.name for p in paths}
    assert {"test_model.py", "test_params.py", "test_integrator.py", "test_env.py"} <= names
    record = tmp_path / "modules.json"
    probe = (
        "import json, sys, pytest\n"
        "class Probe:\n"
        "    def pytest_sessionfinish(self):\n"
        f"        open({str(record)!r}, 'w').write(json.dumps(sorted(sys.modules)))\n"
        f"code = pytest.main(['--setup-only', '-p', 'no:cacheprovider', *{[str(p) for p in paths]!r}],"
        " plugins=[Probe()])\n"
        "sys.exit(int(code))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, timeout=600
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    loaded = json.loads(record.read_text())
    assert not sorted(m for m in loaded if m.split(".")[0] in _NOT_LIBRARY)
    assert "alkyl_gym.physics.model" in loaded  # the probe saw the tests' own imports


def _documented_agents_tree(text: str) -> set[str]:
    """The module paths of docs/architecture.md's block of the agents' tree."""
    block = re.search(r"<!-- the agents' modules;[^>]*-->\s*```text\n(.*?)```", text, re.S)
    assert block, "docs/architecture.md has lost the agents' tree"
    paths, folders = set(), ["agents"]
    for line in block.group(1).splitlines()[1:]:
        depth = (len(line) - len(line.lstrip())) // 2
        name = line.split()[0]
        folders = folders[:depth]
        if name.endswith("/"):
            folders.append(name.rstrip("/"))
        else:
            paths.add("/".join([*folders, name]))
    return paths


def test_the_agents_tree_in_the_docs_is_the_files() -> None:
    """Every module of agents/ is drawn in docs/architecture.md, where it is, and nothing else."""
    documented = _documented_agents_tree((ROOT / "docs" / "architecture.md").read_text())
    on_disk = {p.relative_to(ROOT).as_posix() for p in (ROOT / "agents").rglob("*.py")}
    on_disk -= {p for p in on_disk if p.endswith("__init__.py") and p != "agents/__init__.py"}
    assert documented == on_disk, (
        f"not drawn: {sorted(on_disk - documented)}; drawn but gone: {sorted(documented - on_disk)}"
    )


#: The longest module this repository allows itself (tests/ aside).
MAX_MODULE_LINES = 500


def _python_files() -> list[Path]:
    """Every Python file of the repository but the tests (the docs' extensions and scripts too)."""
    skip = {"tests", ".git", "_build", "_generated", "runs", "results", "datasets"}
    return [
        p
        for p in ROOT.rglob("*.py")
        if not skip & set(p.relative_to(ROOT).parts)
        and not p.relative_to(ROOT).parts[0].startswith(".")
    ]


def test_no_module_is_over_the_line_limit() -> None:
    long = {
        f"{path.relative_to(ROOT)}: {n} lines"
        for path in _python_files()
        if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES
    }
    assert not long, f"over {MAX_MODULE_LINES} lines: {sorted(long)}"


def _private_imports(path: Path, name: str) -> list[str]:
    """``from x import _name`` from another module, and a private module (``a._b``) imported
    from outside its own top-level package."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if not isinstance(node, ast.ImportFrom) or node.level or not node.module:
            continue
        if node.module.split(".")[0] not in (LIBRARY, *APPLICATIONS, *TOOLS, "evaluate", "train"):
            continue
        own = node.module.split(".")[0] == name.split(".")[0]
        private_module = any(
            p.startswith("_") and not p.startswith("__") for p in node.module.split(".")
        )
        if private_module and not own:
            found.append(f"{name}:{node.lineno}: imports the private module {node.module}")
        for alias in node.names:
            if alias.name.startswith("_") and not alias.name.startswith("__"):
                found.append(f"{name}:{node.lineno}: from {node.module} import {alias.name}")
    return found


def test_no_private_name_is_imported_across_modules() -> None:
    found = [f for name, path in _modules().items() for f in _private_imports(path, name)]
    assert not found, "\n".join(found)


def test_the_private_import_check_can_fail(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("from agents.files.runs import _secret\nfrom alkyl_gym._util import x\n")
    assert len(_private_imports(bad, "agents.bad")) == 2
    assert _private_imports(bad, "alkyl_gym.bad") == [
        "alkyl_gym.bad:1: from agents.files.runs import _secret"
    ]
