"""The parsers of the command lines that build theirs inside ``main`` (for the CLI reference).

``python -m agents.datasets`` makes its :class:`argparse.ArgumentParser` inside its ``main``;
sphinx-argparse needs a function that returns it. This one runs that ``main`` up to the point
where it parses its arguments and returns the parser it built, so that the page shows the real
options (their defaults and help included) without a copy of them.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any


class _Parsed(Exception):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        super().__init__("parser captured")
        self.parser = parser


def parser_of(main: Callable[..., Any]) -> argparse.ArgumentParser:
    """The parser that ``main([])`` builds, captured when it parses (``main`` runs no further)."""
    original = argparse.ArgumentParser.parse_args

    def capture(self: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> Any:
        raise _Parsed(self)

    argparse.ArgumentParser.parse_args = capture  # type: ignore[method-assign]
    try:
        main([])
    except _Parsed as parsed:
        return parsed.parser
    finally:
        argparse.ArgumentParser.parse_args = original  # type: ignore[method-assign]
    raise RuntimeError(f"{main.__module__}.main returned without parsing its arguments")


def datasets_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m agents.datasets``."""
    from agents.offline import datasets_cli

    return parser_of(datasets_cli.main)
