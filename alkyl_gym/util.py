"""Small helpers the library and its applications share, each written once.

- :data:`ENV_ID`: the registered id of the current env version.
- :func:`close_match`: the "did you mean ...?" candidate of an unknown name.
- :func:`jsonable`: a nested result (numpy scalars and arrays, tuples, NaN) as plain JSON values.
- :func:`pin_threads`: one numba (and torch) thread per process, for a pool over two cores.
- :func:`require`: an optional dependency, or a one-line error naming the extra to install.
"""

from __future__ import annotations

import contextlib
import difflib
import importlib
import math
from collections.abc import Iterable
from types import ModuleType
from typing import Any

import numpy as np

#: The id of the current env version (``gymnasium.make(ENV_ID)``); registered by ``alkyl_gym``.
ENV_ID = "Alkylation-v1"
#: The previous version, kept so that results and agents made on it reproduce.
ENV_ID_V0 = "Alkylation-v0"


def close_match(word: object, options: Iterable[str], *, prefix: bool = False) -> str | None:
    """The option closest to ``word`` (difflib's ratio, cutoff 0.6), or ``None``.

    With ``prefix``, an option that starts with ``word`` counts as close when none is similar.
    """
    options = list(options)
    close = difflib.get_close_matches(str(word), options, n=1, cutoff=0.6)
    if not close and prefix and word:
        close = [o for o in options if o.startswith(str(word))][:1]
    return close[0] if close else None


def did_you_mean(word: object, options: Iterable[str], *, prefix: bool = False) -> str:
    """``" (did you mean 'x'?)"`` for the :func:`close_match` of ``word``, else ``""``: the
    hint an error message for an unknown name ends with."""
    close = close_match(word, options, prefix=prefix)
    return f" (did you mean {close!r}?)" if close else ""


def jsonable(x: Any) -> Any:
    """``x`` as JSON-serialisable values: dict keys as strings, tuples and arrays as lists,
    numpy scalars as Python ones, a non-finite float as ``None``, anything else as ``str``."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if x is None or isinstance(x, (str, int)):
        return x
    return str(x)


def pin_threads(numba_threads: int = 1, torch_threads: int | None = 1) -> None:
    """Set numba's (and, where torch is installed, torch's) thread count for this process.

    Workers of a process pool take one thread each, so that two workers keep two cores busy
    instead of oversubscribing them. Each library is set only if it imports; ``torch_threads``
    ``None`` leaves torch alone.
    """
    with contextlib.suppress(Exception):
        import numba

        from alkyl_gym.physics import kernels

        kernels.prepare_parallel()  # before numba loads its OpenMP runtime
        # numba.config sets NUMBA_NUM_THREADS at import (from the environment)
        most: int = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
        numba.set_num_threads(min(int(numba_threads), most))
    if torch_threads is not None:
        with contextlib.suppress(Exception):
            import torch

            torch.set_num_threads(int(torch_threads))


def require(module: str, extra: str, feature: str, hint: str = "") -> ModuleType:
    """Import the optional dependency ``module`` that ``feature`` needs.

    Raises:
        ImportError: ``module`` is not installed: one line naming the extra that installs it
            (and ``hint``, another way out).
    """
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name != module.split(".")[0]:
            raise
        raise ImportError(
            f"{feature} needs {module}, which is not installed: pip install 'alkyl_gym[{extra}]' "
            f"(from a checkout: pip install -e '.[{extra}]'){hint}"
        ) from None
