"""The module paths of earlier layouts of ``agents/``, kept working for old imports and commands.

Until 0.2 every module of ``agents/`` sat in one folder; each now lives in the folder of its
concept, in the layer it belongs to (docs/architecture.md). ``import agents.training`` still
works: it gives a module of the old name whose every name is the one at the new path
(:data:`MOVED`), and the few names that moved on to another module (:data:`NAMES`) are found
there, with one :class:`DeprecationWarning` per old path. The module at the new path is left
as it is (its name, its spec: ``importlib.reload`` reloads it). The short command names of the
documented CLIs (:data:`COMMANDS`: ``python -m agents.datasets``, ``python -m agents.export``,
``python -m agents.compare``) are kept on purpose and do not warn. The former modules
``agents.offline`` and ``agents.sweep``, packages now, give their old names the same way
(:data:`FORMER_MODULES`). No module of ``agents/`` imports this one; ``agents/__init__.py``
installs it.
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

#: old module path -> new module path (the flat layout's paths, then those of 0.3)
MOVED: dict[str, str] = {
    "agents.algos": "agents.registry",
    "agents.callbacks": "agents.common.callbacks",
    "agents.compare": "agents.sweep.compare",
    "agents.dagger": "agents.imitation.dagger",
    "agents.datasets": "agents.offline.datasets",
    "agents.designs": "agents.env.designs",
    "agents.export": "agents.files.export",
    "agents.features": "agents.env.features",
    "agents.finetune": "agents.online.finetune",
    "agents.hyperparams": "agents.common.hyperparams",
    "agents.offline_policy": "agents.files.offline_policy",
    "agents.policy": "agents.files.policy",
    "agents.privileged": "agents.files.privileged",
    "agents.runs": "agents.files.runs",
    "agents.safe_io": "agents.files.safe_io",
    "agents.sweep_report": "agents.sweep.report",
    "agents.sweep_space": "agents.sweep.space",
    "agents.training": "agents.online.training",
    "agents.vec_env": "agents.env.vec_env",
    # the learners' shared pieces moved below them, what loading needs below loading
    "agents.env.callbacks": "agents.common.callbacks",
    "agents.imitation.finetune": "agents.online.finetune",
    "agents.imitation.privileged": "agents.files.privileged",
    "agents.offline.policy": "agents.files.offline_policy",
    "agents.online.hyperparams": "agents.common.hyperparams",
}

#: the privileged signals, split from the asymmetric actor-critic into the training env's layer
_SIGNALS = {
    name: f"agents.env.signals:{name}"
    for name in ("INFO_KEYS", "RELATIVE_PARAMS", "SIGNALS", "PrivilegedSignals")
}

#: old module path -> {name: "module:name"}: the names that are not in the module at the new
#: path, and where each is now
NAMES: dict[str, dict[str, str]] = {
    "agents.callbacks": {"reference_costs": "agents.common.callbacks:ratio_base_costs"},
    "agents.datasets": {"main": "agents.offline.datasets_cli:main"},
    "agents.imitation.privileged": _SIGNALS,
    "agents.privileged": _SIGNALS,
    "agents.training": {"main": "agents.cli:main"},
}

#: former module -> the module its names are in now (the package took the module's name)
FORMER_MODULES: dict[str, str] = {
    "agents.offline": "agents.offline.learn",
    "agents.sweep": "agents.sweep.tune",
}

#: ``python -m <name>`` commands that run a module at another path (documented, no warning);
#: imported, the name gives the module of :data:`MOVED`
COMMANDS: dict[str, str] = {
    "agents.compare": "agents.sweep.compare",
    "agents.datasets": "agents.offline.datasets_cli",
    "agents.export": "agents.files.export",
}

_warned: set[str] = set()


class OldPath(ModuleType):
    """The module of an old path: each name is looked up where it lives now (:data:`NAMES`,
    else the module at :data:`MOVED`'s new path), and a name set on it is set there."""

    def _target(self, name: str) -> tuple[ModuleType, str]:
        where = NAMES.get(self.__name__, {}).get(name)
        if where is not None:
            module, _, attr = where.partition(":")
            return importlib.import_module(module), attr
        return importlib.import_module(MOVED[self.__name__]), name

    def __getattr__(self, name: str) -> Any:
        if not name.startswith("__"):
            module, attr = self._target(name)
            if hasattr(module, attr):
                return getattr(module, attr)
        raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")

    def __setattr__(self, name: str, value: Any) -> None:
        if name.startswith("__"):  # the import system's own attributes stay on this module
            super().__setattr__(name, value)
        else:
            setattr(*self._target(name), value)

    def __delattr__(self, name: str) -> None:
        if name.startswith("__"):
            super().__delattr__(name)
        else:
            delattr(*self._target(name))

    def __dir__(self) -> list[str]:
        new = importlib.import_module(MOVED[self.__name__])
        return sorted({*dir(new), *NAMES.get(self.__name__, {})})


class MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds an old module path and loads an :class:`OldPath` module for it (``python -m``: the
    code of the module at the new path)."""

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
        importlib.import_module(MOVED[spec.name])  # an import error of the new path shows here
        return OldPath(spec.name)

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the names are looked up at the new path when asked for."""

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
    """Put :class:`MovedModuleFinder` on ``sys.meta_path`` (once), and give the packages of
    :data:`FORMER_MODULES` their former module's names."""
    if not any(isinstance(f, MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, MovedModuleFinder())
    for package, module in FORMER_MODULES.items():
        # the packages' __init__ hold docstrings only: importing them here costs nothing
        vars(importlib.import_module(package)).setdefault(
            "__getattr__", forward_names(package, module)
        )
