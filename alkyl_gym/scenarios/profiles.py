"""Disturbance and setpoint profiles over time: steps, ramps, sinusoids, bounded random walks.

A profile adds an *offset* to one target. Temperatures take offsets in kelvin; feeds, flow and acid
take relative offsets (0.1 means +10 % of the scenario's base value):

============ ============================ =========================
target       what                         offset
============ ============================ =========================
``T_in``     feed temperature             additive [K]
``x12_in``   propylene feed               relative [-]
``x_h``      isobutane (hydrocarbon)      relative [-]
``theta``    inverse residence time       relative [-]
``HX``       acid strength [HX]           relative [-]
``setpoint`` T_ref                        additive [K]
============ ============================ =========================

Several profiles on one target add their offsets. Time is discretised by zero-order hold on the
control grid: interval ``k`` covers ``[k dt, (k+1) dt)`` and holds the value at its start,
``t = k dt``. A step at ``t0`` lands in the interval that contains it, ``k = floor(t0 / dt)``
(that is, its time is rounded down to the grid); ramps and sinusoids are sampled at ``t = k dt``;
a random walk moves once per interval and starts from zero in interval 0.

Each profile's :meth:`draw` turns distributions into numbers (a JSON-ready dict);
:func:`realise` turns that dict into the offsets per interval without any randomness, so that a
stored episode replays exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from alkyl_gym.scenarios.distributions import Dist, Fixed, Uniform, as_dist, check_support
from alkyl_gym.util import did_you_mean

#: The latest time a profile may name [s] (about 30 years: past any episode, far from overflow)
MAX_TIME = 1e9
#: The shortest ``period`` and ramp ``duration`` [s] (a period of 5e-324 made every value of
#: the schedule NaN: 2π t / period overflowed)
MIN_TIME = 1e-3
#: The largest random-walk ``sigma`` [per √s] (its steps stay finite however long the interval)
MAX_WALK_SIGMA = 1e3

ABSOLUTE_TARGETS = ("T_in", "setpoint")
RELATIVE_TARGETS = ("x12_in", "x_h", "theta", "HX")
TARGETS = ("T_in", "x12_in", "x_h", "theta", "HX", "setpoint")

_EPS = 1e-9  # so that t0 = 600 s with dt = 10 s lands in interval 60, not 59.999...

# Defaults of the profile fields (frozen distributions, shared).
_T0 = Fixed(600.0)  # [s]
_DURATION = Fixed(600.0)  # [s]
_STEP = Fixed(0.1)
_SINE = Fixed(0.05)
_PERIOD = Fixed(1200.0)  # [s]
_PHASE = Uniform(0.0, 2.0 * math.pi)  # [rad]
_SIGMA = Fixed(1e-3)  # [1/sqrt(s)]
_BOUND = Fixed(0.1)


def step_interval(t0: float, dt: float) -> int:
    """The interval in which a step at ``t0`` [s] first acts: ``floor(t0 / dt)``."""
    return math.floor(t0 / dt + _EPS)


def _check_target(path: str, target: object) -> str:
    if target not in TARGETS:
        hint = did_you_mean(target, TARGETS)
        raise ValueError(
            f"`{path}.target` must be one of {', '.join(TARGETS)}, got {target!r}{hint}"
        )
    return target


def _check_amplitude(path: str, target: str, amplitude: Dist, *, signed: bool) -> None:
    """Relative offsets must keep the parameter positive: offset > -1."""
    if target in RELATIVE_TARGETS:
        lo, hi = amplitude.support
        worst = -max(abs(lo), abs(hi)) if signed else lo
        if worst <= -1.0:
            raise ValueError(
                f"`{path}` is a relative offset on {target} and must be > -1 "
                f"(the parameter would reach zero), but it reaches {worst!r}"
            )


@dataclass(frozen=True)
class _Profile:
    kind: ClassVar[str]
    target: str

    def __post_init__(self) -> None:
        self.validate(self.kind)

    def validate(self, path: str) -> None:  # pragma: no cover - every subclass overrides it
        raise NotImplementedError

    def _init(self, path: str) -> None:
        _check_target(path, self.target)
        for f in fields(self):
            if f.name != "target" and f.type in ("Dist", "Dist | None"):
                object.__setattr__(self, f.name, as_dist(getattr(self, f.name), f"{path}.{f.name}"))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": self.kind, "target": self.target}
        for f in fields(self):
            if f.name == "target":
                continue
            v = getattr(self, f.name)
            out[f.name] = v.to_spec() if hasattr(v, "to_spec") else v
        return out


@dataclass(frozen=True)
class Step(_Profile):
    """At ``t0`` [s] the offset jumps by ``amplitude``; with ``random_sign`` its sign is a coin flip."""

    kind: ClassVar[str] = "step"
    t0: Dist = _T0
    amplitude: Dist = _STEP
    random_sign: bool = False

    def validate(self, path: str) -> None:
        self._init(path)
        check_support(f"{path}.t0", self.t0, ge=0.0, le=MAX_TIME)
        _check_amplitude(f"{path}.amplitude", self.target, self.amplitude, signed=self.random_sign)

    def draw(self, rng: np.random.Generator, n_steps: int, dt: float) -> dict[str, Any]:
        t0 = self.t0.sample(rng)
        amp = self.amplitude.sample(rng)
        if self.random_sign and rng.random() < 0.5:
            amp = -amp
        return {"type": "step", "target": self.target, "t0": t0, "amplitude": amp}


@dataclass(frozen=True)
class Ramp(_Profile):
    """From ``t0`` [s] the offset moves linearly by ``amplitude`` over ``duration`` [s], then holds."""

    kind: ClassVar[str] = "ramp"
    t0: Dist = _T0
    duration: Dist = _DURATION
    amplitude: Dist = _STEP
    random_sign: bool = False

    def validate(self, path: str) -> None:
        self._init(path)
        check_support(f"{path}.t0", self.t0, ge=0.0, le=MAX_TIME)
        check_support(f"{path}.duration", self.duration, ge=MIN_TIME, le=MAX_TIME)
        _check_amplitude(f"{path}.amplitude", self.target, self.amplitude, signed=self.random_sign)

    def draw(self, rng: np.random.Generator, n_steps: int, dt: float) -> dict[str, Any]:
        t0 = self.t0.sample(rng)
        duration = self.duration.sample(rng)
        amp = self.amplitude.sample(rng)
        if self.random_sign and rng.random() < 0.5:
            amp = -amp
        return {
            "type": "ramp",
            "target": self.target,
            "t0": t0,
            "duration": duration,
            "amplitude": amp,
        }


@dataclass(frozen=True)
class Sinusoid(_Profile):
    """``amplitude · sin(2π t / period + phase)``, with ``period`` [s] and ``phase`` [rad]."""

    kind: ClassVar[str] = "sinusoid"
    amplitude: Dist = _SINE
    period: Dist = _PERIOD
    phase: Dist = _PHASE

    def validate(self, path: str) -> None:
        self._init(path)
        check_support(f"{path}.period", self.period, ge=MIN_TIME, le=MAX_TIME)
        _check_amplitude(f"{path}.amplitude", self.target, self.amplitude, signed=True)

    def draw(self, rng: np.random.Generator, n_steps: int, dt: float) -> dict[str, Any]:
        return {
            "type": "sinusoid",
            "target": self.target,
            "amplitude": self.amplitude.sample(rng),
            "period": self.period.sample(rng),
            "phase": self.phase.sample(rng),
        }


@dataclass(frozen=True)
class RandomWalk(_Profile):
    """A random walk from 0, ``sigma`` per √s (so ``sigma·√dt`` per interval), clipped to ±``bound``."""

    kind: ClassVar[str] = "random_walk"
    sigma: Dist = _SIGMA
    bound: Dist = _BOUND

    def validate(self, path: str) -> None:
        self._init(path)
        check_support(f"{path}.sigma", self.sigma, ge=0.0, le=MAX_WALK_SIGMA)
        check_support(f"{path}.bound", self.bound, ge=0.0)
        _check_amplitude(f"{path}.bound", self.target, self.bound, signed=True)

    def draw(self, rng: np.random.Generator, n_steps: int, dt: float) -> dict[str, Any]:
        sigma = self.sigma.sample(rng)
        bound = self.bound.sample(rng)
        steps = rng.standard_normal(max(n_steps - 1, 0)) * (sigma * math.sqrt(dt))
        path = np.zeros(n_steps)
        w = 0.0
        for k, dw in enumerate(steps, start=1):
            w = min(max(w + dw, -bound), bound)
            path[k] = w
        return {
            "type": "random_walk",
            "target": self.target,
            "sigma": sigma,
            "bound": bound,
            "path": path.tolist(),
        }


Profile = Step | Ramp | Sinusoid | RandomWalk
PROFILE_TYPES: dict[str, type] = {c.kind: c for c in (Step, Ramp, Sinusoid, RandomWalk)}


def profile_from_dict(spec: object, path: str) -> Profile:
    """A profile from its dict form (``{type: step, target: x12_in, ...}``), validated."""
    if isinstance(spec, (Step, Ramp, Sinusoid, RandomWalk)):
        return spec
    if not isinstance(spec, dict):
        raise ValueError(f"`{path}` must be a mapping with `type` and `target`, got {spec!r}")
    spec = dict(spec)
    kind = spec.pop("type", None)
    if not isinstance(kind, str) or kind not in PROFILE_TYPES:  # a list is no key: no TypeError
        raise ValueError(f"`{path}.type` must be one of {', '.join(PROFILE_TYPES)}, got {kind!r}")
    cls = PROFILE_TYPES[kind]
    allowed = [f.name for f in fields(cls)]
    for key in spec:
        if key not in allowed:
            raise ValueError(
                f"`{path}.{key}` is not a field of a {kind} profile; fields: {', '.join(allowed)}"
            )
    if "target" not in spec:
        raise ValueError(f"`{path}.target` is required; one of {', '.join(TARGETS)}")
    if "random_sign" in spec and not isinstance(spec["random_sign"], bool):
        raise ValueError(f"`{path}.random_sign` must be true or false, got {spec['random_sign']!r}")
    try:
        return cls(**spec)
    except ValueError as err:  # name the field by its place in the scenario, not the class
        raise ValueError(str(err).replace(f"`{kind}", f"`{path}", 1)) from None


def offset_range(profile: Profile) -> tuple[float, float]:
    """The smallest and largest offset that ``profile`` can reach, over every draw and time."""
    if isinstance(profile, RandomWalk):
        b = profile.bound.support[1]
        return -b, b
    lo, hi = profile.amplitude.support
    if isinstance(profile, Sinusoid) or profile.random_sign:
        m = max(abs(lo), abs(hi))
        return -m, m
    return min(0.0, lo), max(0.0, hi)  # 0 before the step or ramp starts


def realise(values: dict[str, Any], n_steps: int, dt: float) -> np.ndarray:
    """The offsets (n_steps,) of one drawn profile on the zero-order-hold grid; no randomness."""
    t = np.arange(n_steps) * dt
    kind = values["type"]
    if kind == "step":
        out = np.zeros(n_steps)
        out[min(step_interval(values["t0"], dt), n_steps) :] = values["amplitude"]
        return out
    if kind == "ramp":
        frac = np.clip((t - values["t0"]) / values["duration"], 0.0, 1.0)
        return values["amplitude"] * frac
    if kind == "sinusoid":
        return values["amplitude"] * np.sin(2.0 * np.pi * t / values["period"] + values["phase"])
    if kind == "random_walk":
        path = np.asarray(values["path"], dtype=np.float64)
        if path.shape != (n_steps,):
            raise ValueError(f"random-walk path has {path.size} values, expected {n_steps}")
        return path
    raise ValueError(f"unknown profile type {kind!r}; known: {', '.join(PROFILE_TYPES)}")
