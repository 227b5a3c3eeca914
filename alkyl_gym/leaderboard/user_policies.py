"""One's own controller on the leaderboard, given by entry string as on ``evaluate.py``'s
command line: ``package.module:factory`` (imported from the current folder or the installed
packages) or ``path/to/file.py:factory``, registered as a baseline like any other row.
"""

from __future__ import annotations

import importlib
import os
import re
import sys
from pathlib import Path

from alkyl_gym.leaderboard.policies import known_policies, load_entry, policy_label, register_policy

#: A controller given by entry string on the command line: ``package.module:factory`` or
#: ``path/to/file.py:factory`` (the factory a dotted name in the module).
_USER_ENTRY = re.compile(r"^(?P<module>[^:]+):(?P<attr>[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)$")
_MODULE_NAME = re.compile(r"^[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*$")


def is_user_entry(text: str) -> bool:
    """Whether ``text`` names a controller by entry string (``module:factory`` or
    ``file.py:factory``) rather than a registered policy or a model path."""
    match = _USER_ENTRY.match(str(text))
    if match is None:
        return False
    module = match["module"]
    return module.endswith(".py") or _MODULE_NAME.match(module) is not None


def register_user_policy(entry: str) -> str:
    """Register one's own controller given as ``module:factory`` or ``file.py:factory`` as a
    baseline (the same rollout, checks and columns as every other row) and return its name.

    The module is imported now (``module:factory`` from the current folder or the installed
    packages, as ``python -m`` finds it; ``file.py:factory`` from the file's folder, which is put
    first on ``sys.path`` so that the workers find it too), and the factory is called as
    ``factory(env=env)`` with each job's vector env; it must return an object with
    ``predict(observation, state=None, episode_start=None, deterministic=True)``. The row is
    named by the module (``my_controller:make`` and ``ctl/my_controller.py:make`` are both
    ``my_controller``) and never takes a registered policy's name.

    Raises:
        ValueError: not an entry string, a module that does not import, no such callable,
            a file shadowed by another module of its name, a name registered already, or a
            factory whose result has no ``predict``.
        FileNotFoundError: a ``.py`` file that does not exist.
    """
    match = _USER_ENTRY.match(str(entry))
    if match is None or not is_user_entry(entry):
        raise ValueError(f"expected 'module:factory' or 'path/to/file.py:factory', got {entry!r}")
    module, attr = match["module"], match["attr"]
    file: Path | None = None
    if module.endswith(".py"):
        file = Path(module).resolve()
        if not file.is_file():
            raise FileNotFoundError(f"no Python file at {module!r}")
        module = file.stem
        if _MODULE_NAME.match(module) is None or "." in module:
            raise ValueError(
                f"{file.name!r} is not importable as a module: name it like my_controller.py"
            )
        folder = str(file.parent)
    else:
        folder = os.getcwd()
    if folder not in sys.path:
        sys.path.insert(0, folder)  # spawned workers and Ray's code search path copy sys.path
    name = policy_label(module.rsplit(".", 1)[-1])
    known = known_policies()
    if name in known:
        raise ValueError(
            f"the controller {entry!r} would be the row {name!r}, which is the registered "
            f"{known[name].kind} {name!r}: rename the module"
        )
    try:
        mod = importlib.import_module(module)
    except ImportError as err:
        raise ValueError(f"cannot import {module!r} for {entry!r}: {err}") from None
    except Exception as err:
        raise ValueError(
            f"importing {module!r} for {entry!r} failed: {type(err).__name__}: {err}"
        ) from None
    if file is not None and Path(str(getattr(mod, "__file__", ""))).resolve() != file:
        raise ValueError(
            f"{module!r} imports {getattr(mod, '__file__', None) or 'a built-in module'}, not "
            f"{str(file)!r}: rename the file"
        )
    try:
        factory = load_entry(f"{module}:{attr}")
    except AttributeError:
        raise ValueError(f"module {module!r} has no {attr!r} (from {entry!r})") from None
    if not callable(factory):
        raise ValueError(f"{module}:{attr} must be callable (a factory of env), got {factory!r}")
    from alkyl_gym.vector import AlkylationVectorEnv

    try:
        policy = factory(env=AlkylationVectorEnv(num_envs=1))
    except Exception as err:
        raise ValueError(f"{module}:{attr}(env=env) failed: {type(err).__name__}: {err}") from None
    if not callable(getattr(policy, "predict", None)):
        raise ValueError(
            f"{module}:{attr}(env=env) must return a controller with predict(observation, "
            f"state=None, episode_start=None, deterministic=True), got {type(policy).__name__}"
        )
    register_policy(name, f"{module}:{attr}", description=f"one's own controller ({entry})")
    return name
