"""Distributions of the scalar values a scenario draws: fixed, uniform, log-uniform, integer, mixture.

Every distribution is a frozen dataclass that draws from a :class:`numpy.random.Generator` it is
given (never the global RNG) and writes itself in a compact, human-editable form::

    0.1                                   # Fixed(0.1)
    {uniform: [279.0, 287.0]}             # Uniform(279, 287)
    {loguniform: [0.5, 2.0]}              # LogUniform(0.5, 2)
    {randint: [1, 3]}                     # RandInt(1, 3): 1, 2 or 3
    {mixture: [{uniform: [274, 277]}, {uniform: [289, 292]}]}   # one component, equally likely

A :class:`Fixed` value consumes no random numbers, so fixing one field never shifts the draws of
the others.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

#: The largest bound of a ``randint`` (every integer up to it is exact as a float, and numpy
#: draws it as an int64)
MAX_RANDINT = 2**53


def _real(path: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"`{path}` must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"`{path}` must be finite, got {value!r}")
    return value


def _pair(path: str, kind: str, spec: object) -> tuple[float, float]:
    if not isinstance(spec, (list, tuple)) or len(spec) != 2:
        raise ValueError(f"`{path}`: {kind} expects [low, high], got {spec!r}")
    return _real(f"{path}.low", spec[0]), _real(f"{path}.high", spec[1])


def _check_order(path: str, low: float, high: float) -> None:
    if low > high:
        raise ValueError(f"{path}: low must be <= high, got low={low!r} > high={high!r}")


@dataclass(frozen=True)
class Fixed:
    """Always ``value``; draws nothing."""

    value: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _real("value", self.value))

    def sample(self, rng: np.random.Generator) -> float:
        return self.value

    @property
    def support(self) -> tuple[float, float]:
        return self.value, self.value

    @property
    def is_integer(self) -> bool:
        return self.value == int(self.value)

    def to_spec(self) -> float:
        return self.value


@dataclass(frozen=True)
class Uniform:
    """Uniform on [low, high]."""

    low: float
    high: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "low", _real("low", self.low))
        object.__setattr__(self, "high", _real("high", self.high))
        _check_order("uniform", self.low, self.high)

    def sample(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high))

    @property
    def support(self) -> tuple[float, float]:
        return self.low, self.high

    is_integer = False

    def to_spec(self) -> dict[str, list[float]]:
        return {"uniform": [self.low, self.high]}


@dataclass(frozen=True)
class LogUniform:
    """Log-uniform on [low, high] (both > 0): for factors, where ×2 and ÷2 are equally likely."""

    low: float
    high: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "low", _real("low", self.low))
        object.__setattr__(self, "high", _real("high", self.high))
        if self.low <= 0:
            raise ValueError(f"loguniform: low must be > 0, got {self.low!r}")
        _check_order("loguniform", self.low, self.high)

    def sample(self, rng: np.random.Generator) -> float:
        return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))

    @property
    def support(self) -> tuple[float, float]:
        return self.low, self.high

    is_integer = False

    def to_spec(self) -> dict[str, list[float]]:
        return {"loguniform": [self.low, self.high]}


@dataclass(frozen=True)
class RandInt:
    """An integer in [low, high], both included, equally likely."""

    low: int
    high: int

    def __post_init__(self) -> None:
        for name in ("low", "high"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                if not (isinstance(v, float) and v.is_integer()):
                    raise ValueError(f"randint: {name} must be an integer, got {v!r}")
            if not -MAX_RANDINT <= v <= MAX_RANDINT:  # numpy draws int64 (1e300 failed at reset)
                raise ValueError(f"randint: {name} must be within ±2**53, got {v!r}")
            object.__setattr__(self, name, int(v))
        _check_order("randint", self.low, self.high)

    def sample(self, rng: np.random.Generator) -> float:
        return float(rng.integers(self.low, self.high, endpoint=True))

    @property
    def support(self) -> tuple[float, float]:
        return float(self.low), float(self.high)

    is_integer = True

    def to_spec(self) -> dict[str, list[int]]:
        return {"randint": [self.low, self.high]}


@dataclass(frozen=True)
class Mixture:
    """One of ``components``, each equally likely, then a draw from it."""

    components: tuple[Dist, ...]

    def __post_init__(self) -> None:
        comps = tuple(self.components)
        if not comps:
            raise ValueError("`mixture` needs at least one component")
        object.__setattr__(self, "components", tuple(as_dist(c, "mixture") for c in comps))

    def sample(self, rng: np.random.Generator) -> float:
        i = int(rng.integers(len(self.components)))
        return self.components[i].sample(rng)

    @property
    def support(self) -> tuple[float, float]:
        lows, highs = zip(*(c.support for c in self.components))
        return min(lows), max(highs)

    @property
    def is_integer(self) -> bool:
        return all(c.is_integer for c in self.components)

    def to_spec(self) -> dict[str, list[Any]]:
        return {"mixture": [c.to_spec() for c in self.components]}


Dist = Fixed | Uniform | LogUniform | RandInt | Mixture

# Shared defaults (frozen, so one instance serves every dataclass default).
ZERO = Fixed(0.0)
ONE = Fixed(1.0)

# RandInt takes the float pair too: it checks the values are whole and converts them
_KINDS: dict[str, Callable[..., Dist]] = {
    "uniform": Uniform,
    "loguniform": LogUniform,
    "randint": RandInt,
}


def as_dist(spec: object, path: str) -> Dist:
    """A distribution from its compact form (a number or ``{kind: args}``), or itself.

    Raises ``ValueError`` naming ``path`` if ``spec`` is not a valid distribution.
    """
    if isinstance(spec, (Fixed, Uniform, LogUniform, RandInt, Mixture)):
        return spec
    if isinstance(spec, dict):
        if len(spec) != 1:
            raise ValueError(
                f"`{path}` must be a number or one of {{uniform|loguniform|randint|mixture: ...}}, "
                f"got {spec!r}"
            )
        ((kind, args),) = spec.items()
        try:
            if kind == "mixture":
                if not isinstance(args, (list, tuple)):
                    raise ValueError(f"mixture expects a list of distributions, got {args!r}")
                return Mixture(
                    tuple(as_dist(a, f"{path}.mixture[{i}]") for i, a in enumerate(args))
                )
            if kind not in _KINDS:
                raise ValueError(
                    f"unknown distribution {kind!r}; known: fixed number, {', '.join(_KINDS)}, mixture"
                )
            return _KINDS[kind](*_pair(path, kind, args))
        except ValueError as err:
            msg = str(err)
            raise ValueError(msg if msg.startswith(f"`{path}") else f"`{path}`: {msg}") from None
    try:
        return Fixed(_real(path, spec))
    except ValueError:
        raise ValueError(
            f"`{path}` must be a number or one of {{uniform|loguniform|randint|mixture: ...}}, "
            f"got {spec!r}"
        ) from None


def check_support(
    path: str,
    dist: Dist,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    integer: bool = False,
) -> None:
    """Raise ``ValueError`` naming ``path`` and the bound if ``dist`` can draw outside it."""
    lo, hi = dist.support
    if ge is not None and lo < ge:
        raise ValueError(f"`{path}` must be >= {ge!r}, but its distribution reaches {lo!r}")
    if gt is not None and lo <= gt:
        raise ValueError(f"`{path}` must be > {gt!r}, but its distribution reaches {lo!r}")
    if le is not None and hi > le:
        raise ValueError(f"`{path}` must be <= {le!r}, but its distribution reaches {hi!r}")
    if lt is not None and hi >= lt:
        raise ValueError(f"`{path}` must be < {lt!r}, but its distribution reaches {hi!r}")
    if integer and not dist.is_integer:
        raise ValueError(
            f"`{path}` must be an integer: a whole number or {{randint: [low, high]}}, got {dist.to_spec()!r}"
        )
