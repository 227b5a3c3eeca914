"""The module paths of the flat ``agents/`` layout, kept working for old imports and commands.

Until 0.2 every module of ``agents/`` sat in one folder; each now lives in the folder of its
concept (docs/architecture.md). ``import agents.training`` still works and gives the module
at its new path (:data:`MOVED`), with one :class:`DeprecationWarning` per old name. The short
command names of the documented CLIs (:data:`COMMANDS`: ``python -m agents.datasets``,
``python -m agents.export``, ``python -m agents.compare``) are kept on purpose and do not warn.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import warnings
from collections.abc import Callable
from types import CodeType, ModuleType
from typing import Any

#: old module path -> new module path
MOVED: dict[str, str] = {
    "agents.algos": "agents.registry",
    "agents.callbacks": "agents.env.callbacks",
    "agents.compare": "agents.sweep.compare",
    "agents.dagger": "agents.imitation.dagger",
    "agents.datasets": "agents.offline.datasets",
    "agents.designs": "agents.env.designs",
    "agents.export": "agents.files.export",
    "agents.features": "agents.env.features",
    "agents.finetune": "agents.imitation.finetune",
    "agents.hyperparams": "agents.online.hyperparams",
    "agents.offline_policy": "agents.offline.policy",
    "agents.policy": "agents.files.policy",
    "agents.privileged": "agents.imitation.privileged",
    "agents.runs": "agents.files.runs",
    "agents.safe_io": "agents.files.safe_io",
    "agents.sweep_report": "agents.sweep.report",
    "agents.sweep_space": "agents.sweep.space",
    "agents.training": "agents.online.training",
    "agents.vec_env": "agents.env.vec_env",
}

#: ``python -m <name>`` commands that run a module at another path (documented, no warning);
#: imported, the name gives the module of :data:`MOVED`
COMMANDS: dict[str, str] = {
    "agents.compare": "agents.sweep.compare",
    "agents.datasets": "agents.offline.datasets_cli",
    "agents.export": "agents.files.export",
}

_warned: set[str] = set()


class MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds an old module path and loads the module at its new path in its place."""

    def find_spec(
        self, fullname: str, path: object = None, target: object = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, self, origin=MOVED[fullname])

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        if spec.name not in COMMANDS and spec.name not in _warned:
            _warned.add(spec.name)
            warnings.warn(
                f"{spec.name} moved to {MOVED[spec.name]}; import it from there",
                DeprecationWarning,
                stacklevel=2,
            )
        return importlib.import_module(MOVED[spec.name])

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the module at the new path is already imported."""

    def get_code(self, fullname: str) -> CodeType | None:
        """``python -m <old name>`` runs the code of the module at the new path."""
        spec = importlib.util.find_spec(COMMANDS.get(fullname, MOVED[fullname]))
        if spec is None or not isinstance(spec.loader, importlib.abc.InspectLoader):
            return None
        return spec.loader.get_code(spec.name)


def forward_names(package: str, module: str) -> Callable[[str], Any]:
    """A package's ``__getattr__`` that gives the names of the former module of the package's
    name (``agents.sweep``, ``agents.offline``) from the module they moved to, with a warning."""

    def __getattr__(name: str) -> Any:
        target = importlib.import_module(module)
        if name.startswith("__") or not hasattr(target, name):
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        warnings.warn(
            f"{package}.{name} moved to {module}.{name}", DeprecationWarning, stacklevel=2
        )
        return getattr(target, name)

    return __getattr__


def install() -> None:
    """Put :class:`MovedModuleFinder` on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, MovedModuleFinder())
