"""The one YAML reader of the project: scenario files, hyperparameters, run configs.

PyYAML implements YAML 1.1, whose float rule needs a dot: ``8e-4`` and ``1e2`` come back as
strings, which every user who writes ``kLaV: 8e-4`` runs into. :func:`load` reads numbers as
YAML 1.2 does (``8e-4``, ``1e2``, ``1.0e3``, ``.5`` are floats) and turns the parser's own
failures (bad syntax, nesting too deep for the parser) into one ``ValueError``.
"""

from __future__ import annotations

import re
from typing import Any

import yaml

# YAML 1.2 core schema floats (plus PyYAML's own forms: underscores, base 60, .inf, .nan)
_FLOAT_12 = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)


class Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with YAML 1.2's floats."""


Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))


def load(text: str, source: str = "YAML") -> Any:
    """``text`` parsed safely with YAML 1.2 floats.

    Args:
        text: the document.
        source: what to call it in an error (a file name, ``--hyperparams lr``).

    Raises:
        ValueError: not valid YAML, or nested deeper than the parser can follow.
    """
    try:
        return yaml.load(text, Loader=Loader)
    except yaml.YAMLError as err:
        raise ValueError(f"{source}: not valid YAML: {err}") from None
    except RecursionError:
        raise ValueError(f"{source}: nested too deeply to read") from None
