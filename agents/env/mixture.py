"""The scenarios a run trains on: one family, one scenario file, or a mixture of them.

``train.py --scenario nominal,load`` is parsed once, at the command line's boundary
(:func:`agents.cli.main`), into a :class:`Mixture`; the run passes that value down (to the
vectorised env, the validation, the reward balance, DAgger) and writes its text into
``config.yml``, so no module splits the string again: the library takes a :class:`Mixture` or
one scenario (:func:`as_mixture`) and refuses a text with commas.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Mixture:
    """The parts of a training mixture, in order: family names, scenario files or
    :class:`~alkyl_gym.scenarios.Scenario` objects (the sub-envs are shared out among them)."""

    parts: tuple[Any, ...]

    @classmethod
    def parse(cls, scenario: Any) -> Mixture:
        """``"nominal,load"``, a list of parts, a single part, or a :class:`Mixture` (as it is).

        Raises:
            ValueError: for a mixture with no part (``""``, ``","``, ``[]``).
        """
        if isinstance(scenario, Mixture):
            return scenario
        if isinstance(scenario, str):
            parts: tuple[Any, ...] = tuple(s.strip() for s in scenario.split(",") if s.strip())
        elif isinstance(scenario, (list, tuple)):
            parts = tuple(scenario)
        else:
            parts = (scenario,)
        if not parts:
            raise ValueError(f"no scenario in {scenario!r}")
        return cls(parts)

    def __iter__(self) -> Iterator[Any]:
        return iter(self.parts)

    def __len__(self) -> int:
        return len(self.parts)

    def __str__(self) -> str:
        """The mixture as ``--scenario`` and ``config.yml`` write it (``nominal,load``)."""
        return ",".join(str(p) for p in self.parts)

    @property
    def label(self) -> str:
        """The run folder's part for it (``nominal-load``; a file by its stem)."""
        return "-".join(Path(str(p)).stem for p in self.parts)


def as_mixture(scenario: Any, what: str = "scenario") -> Mixture:
    """``scenario`` as it is, if a :class:`Mixture`; a single part (a family name, a file, a
    :class:`~alkyl_gym.scenarios.Scenario`) as a mixture of one. A text with commas is the
    command line's to parse (:meth:`Mixture.parse`), never split here.

    Raises:
        TypeError: a text with a comma, or a list (parse it where it enters).
    """
    if isinstance(scenario, Mixture):
        return scenario
    if isinstance(scenario, (list, tuple)) or (isinstance(scenario, str) and "," in scenario):
        raise TypeError(
            f"`{what}` must be a Mixture or one scenario; parse a mixture's text where it "
            f"enters (Mixture.parse({scenario!r})), got {scenario!r}"
        )
    return Mixture((scenario,))


def split_scenarios(scenario: Any) -> list[Any]:
    """The parts of ``scenario`` (a :class:`Mixture` as it is; a string or list parsed)."""
    if isinstance(scenario, Mixture):
        return list(scenario.parts)
    if isinstance(scenario, str) and not scenario.strip(", "):
        return []
    return list(Mixture.parse(scenario).parts)
