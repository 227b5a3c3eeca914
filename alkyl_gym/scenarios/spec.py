"""The :class:`Scenario`: a frozen, validated description of a family of episodes, and its file form.

A scenario is drawn in two stages. :meth:`Scenario.draw` turns every distribution into numbers and
returns them as one JSON-ready dict (the episode's ``values``); :func:`episode_from_values` builds
the :class:`~alkyl_gym.episode.Episode` from that dict alone, with no randomness. So
``Episode.values`` is complete by construction: an episode stored from ``info`` replays exactly.

The plant's parametric uncertainty is :mod:`~alkyl_gym.scenarios.uncertainty`; the second stage of
the draw, values to :class:`~alkyl_gym.episode.Episode`, is :mod:`~alkyl_gym.scenarios.episodes`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from alkyl_gym import yaml_io
from alkyl_gym.episode import Episode
from alkyl_gym.physics.operating import SAFE_BAND, SETPOINT
from alkyl_gym.physics.params import (
    DEFAULT_PARAMS,
    MAX_T_IN,
    NONNEGATIVE,
    ReactorParams,
)
from alkyl_gym.scenarios.distributions import (
    ZERO,
    Dist,
    Fixed,
    Uniform,
    as_dist,
    check_support,
)
from alkyl_gym.scenarios.episodes import check_grid, episode_from_values
from alkyl_gym.scenarios.profiles import Profile, offset_range, profile_from_dict
from alkyl_gym.scenarios.uncertainty import NO_UNCERTAINTY, Uncertainty, check_keys, suggest

SPLITS = ("train", "test", "custom")
FILE_SUFFIXES = (".yaml", ".yml", ".json")

# Bounds that every scenario must respect; wider than any built-in family, narrow enough to
# catch a unit slip (°C for K, ms for s). The initial temperature and the setpoint must lie in the
# env's safe band (SAFE_BAND), lest an episode start terminated or ask to be held outside it.
MAX_NOISE_STD = 10.0  # [K]
MAX_DELAY = 100  # [samples]
MAX_LAG_TAU = 3600.0  # [s]
#: A file's largest parameter as a multiple of its nominal value: times the largest
#: uncertainty factor (``MAX_UNCERTAINTY_FACTOR``) it stays within ReactorParams' MAX_FACTOR.
MAX_PARAM_FACTOR = 1e3
#: A file's smallest positive parameter (all but the concentrations, which may be 0), and
#: the least a profile may take ``theta`` to, as a fraction of nominal: ``theta: 1e-310``
#: hung reset() for minutes, ``kLaV: 5e-324`` underflowed to 0; at this fraction, times the
#: smallest uncertainty factor, every reset still takes milliseconds.
MIN_PARAM_FACTOR = 1e-3
#: A scenario's name names output files and table rows: printable, at most this long.
MAX_NAME_LENGTH = 64
MAX_DESCRIPTION_LENGTH = 1000
#: The largest scenario file read (a scenario is a few kilobytes; a 50 MB file took a minute).
MAX_FILE_BYTES = 1_000_000
#: Draws of a file's scenario whose start is checked at load (the first test seeds, each with
#: the env's own generator and grid): ranges that each pass their limit can together draw a
#: plant without a steady state at the drawn initial temperature. A sample, not every corner
#: of the ranges: 1.5 ms a draw; a file failing 3 of 40 draws passes 64 with odds of 0.7 %.
CHECKED_DRAWS = 64

_SCALAR_PARAMS = tuple(
    f.name for f in fields(ReactorParams) if f.name not in ("A", "E")
)  # overridable in `params`


NOMINAL_INITIAL_TEMPERATURE = Uniform(279.0, 287.0)  # [K] the env's default start
NOMINAL_SETPOINT = Fixed(SETPOINT)  # [K]


@dataclass(frozen=True)
class Scenario:
    """A frozen, validated description of the episodes of one benchmark condition.

    Every numeric field is a distribution (:mod:`~alkyl_gym.scenarios.distributions`): a plain
    number is fixed, ``{uniform: [a, b]}`` etc. are drawn per episode. :meth:`sample` draws one
    :class:`~alkyl_gym.episode.Episode` from the generator it is given and nothing else.

    Attributes:
        name: short name, no ``/`` (the episode is called ``"{name}/{split}"``).
        split: ``"train"``, ``"test"`` or ``"custom"``.
        description: one line for humans.
        params: overrides of the nominal :class:`~alkyl_gym.physics.params.ReactorParams` scalars
            (e.g. ``{"kLaV": 8e-4}``), before uncertainty and profiles.
        initial_temperature: start at the steady state that holds this T [K] (under the drawn
            plant at t = 0, with the coolant that holds it applied before t = 0).
        setpoint: base T_ref [K]; ``setpoint`` profiles add to it.
        profiles: disturbance and setpoint profiles (:mod:`~alkyl_gym.scenarios.profiles`).
        uncertainty: parametric uncertainty of the true plant.
        noise_std: σ [K] of the white Gaussian measurement noise.
        delay: measurement transport delay [samples] (an integer distribution).
        lag_tau: first-order lag of the refrigeration section [s]; 0: the coolant arrives at once.
        rate_limit: largest rate of the requested coolant [K/s]; ``None``: no limit.
    """

    name: str = "custom"
    split: str = "custom"
    description: str = ""
    params: Mapping[str, float] = field(default_factory=dict)
    initial_temperature: Dist = NOMINAL_INITIAL_TEMPERATURE
    setpoint: Dist = NOMINAL_SETPOINT
    profiles: tuple[Profile, ...] = ()
    uncertainty: Uncertainty = NO_UNCERTAINTY
    noise_std: Dist = ZERO
    delay: Dist = ZERO
    lag_tau: Dist = ZERO
    rate_limit: Dist | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if (
            not isinstance(self.name, str)
            or not self.name.strip()
            or "/" in self.name
            or len(self.name) > MAX_NAME_LENGTH
            or not self.name.isprintable()
        ):
            # it names output files and table rows: no control or direction-override characters
            raise ValueError(
                f"`name` must be 1..{MAX_NAME_LENGTH} printable characters without '/', got "
                f"{yaml_io.short_repr(self.name)}"
            )
        if self.split not in SPLITS:
            raise ValueError(
                f"`split` must be one of {', '.join(SPLITS)}, got {self.split!r}"
                f"{suggest(str(self.split), SPLITS)}"
            )
        if (
            not isinstance(self.description, str)
            or len(self.description) > MAX_DESCRIPTION_LENGTH
            or not self.description.replace("\n", " ").isprintable()
        ):
            raise ValueError(
                f"`description` must be a string of at most {MAX_DESCRIPTION_LENGTH} printable "
                f"characters, got {yaml_io.short_repr(self.description)}"
            )
        try:  # a mapping, or the sorted pairs that this class stores itself
            params: dict[str, Any] = dict(
                self.params.items() if isinstance(self.params, Mapping) else self.params
            )
        except (TypeError, ValueError):
            raise ValueError(
                f"`params` must map parameter names to numbers ({{kLaV: 8e-4}}), got {self.params!r}"
            ) from None
        check_keys("params", params, _SCALAR_PARAMS)
        try:
            ReactorParams(**params)
        except ValueError as err:
            raise ValueError(f"`params.{str(err).lstrip('`')}") from None
        for key, value in params.items():
            top = MAX_PARAM_FACTOR * getattr(DEFAULT_PARAMS, key)
            if key != "T_in" and float(value) > top:
                raise ValueError(
                    f"`params.{key}` must be <= {top:.4g} ({MAX_PARAM_FACTOR:g} times nominal), "
                    f"got {value!r}"
                )
            low = MIN_PARAM_FACTOR * getattr(DEFAULT_PARAMS, key)
            if key != "T_in" and key not in NONNEGATIVE and float(value) < low:
                raise ValueError(
                    f"`params.{key}` must be >= {low:.4g} (1/{1 / MIN_PARAM_FACTOR:g} of "
                    f"nominal), got {value!r}"
                )
        # a sorted tuple of pairs keeps the scenario hashable (usable as a cache key)
        set_(self, "params", tuple(sorted((k, float(v)) for k, v in params.items())))
        for name in ("initial_temperature", "setpoint", "noise_std", "delay", "lag_tau"):
            set_(self, name, as_dist(getattr(self, name), name))
        check_support(
            "initial_temperature", self.initial_temperature, ge=SAFE_BAND[0], le=SAFE_BAND[1]
        )
        check_support("setpoint", self.setpoint, ge=SAFE_BAND[0], le=SAFE_BAND[1])
        check_support("noise_std", self.noise_std, ge=0.0, le=MAX_NOISE_STD)
        check_support("delay", self.delay, ge=0.0, le=MAX_DELAY, integer=True)
        check_support("lag_tau", self.lag_tau, ge=0.0, le=MAX_LAG_TAU)
        if self.rate_limit is not None:
            set_(self, "rate_limit", as_dist(self.rate_limit, "rate_limit"))
            check_support("rate_limit", self.rate_limit, gt=0.0)
        if not isinstance(self.uncertainty, Uncertainty):
            set_(self, "uncertainty", Uncertainty.from_dict(self.uncertainty))
        if isinstance(self.profiles, (str, bytes)) or not isinstance(self.profiles, Sequence):
            raise ValueError(f"`profiles` must be a list of profiles, got {self.profiles!r}")
        set_(
            self,
            "profiles",
            tuple(profile_from_dict(p, f"profiles[{i}]") for i, p in enumerate(self.profiles)),
        )
        self._check_profiled_ranges()

    def _check_profiled_ranges(self) -> None:
        """Every value a profiled quantity can reach (its base plus the sum of its profiles'
        extreme offsets) is legal, so that no draw fails at reset or is silently clipped."""
        reach: dict[str, list[float]] = {}
        where: dict[str, list[str]] = {}
        for i, prof in enumerate(self.profiles):
            lo, hi = offset_range(prof)
            r = reach.setdefault(prof.target, [0.0, 0.0])
            r[0] += lo
            r[1] += hi
            where.setdefault(prof.target, []).append(f"profiles[{i}]")
        for target, (lo, hi) in reach.items():
            names = ", ".join(where[target])
            if target == "setpoint":
                s_lo, s_hi = self.setpoint.support
                low, high = s_lo + lo, s_hi + hi
                if low < SAFE_BAND[0] or high > SAFE_BAND[1]:
                    raise ValueError(
                        f"`setpoint` with {names} reaches {low:g}..{high:g} K: it must stay "
                        f"within {SAFE_BAND[0]}..{SAFE_BAND[1]} K (the env's safe band)"
                    )
            elif target == "T_in":
                base = dict(self.params).get("T_in", ReactorParams().T_in)
                if base + lo <= 0.0 or not base + hi <= MAX_T_IN:
                    raise ValueError(
                        f"`params.T_in` with {names} reaches {base + lo:g}..{base + hi:g} K: "
                        f"the feed temperature must stay within 0..{MAX_T_IN:g} K"
                    )
            elif lo <= -1.0:
                raise ValueError(
                    f"the relative offsets of {names} on {target} add up to {lo:g}: they must "
                    "stay > -1 (the parameter would reach zero)"
                )
            else:
                self._check_relative_reach(target, names, lo, hi)

    def _check_relative_reach(self, target: str, names: str, lo: float, hi: float) -> None:
        """A relative target's reach, ``base * (1 + offset)``, stays within the bounds a file's
        parameter has (an upward step of 1e300 made every reset fail)."""
        nominal = getattr(DEFAULT_PARAMS, target)
        base = dict(self.params).get(target, nominal)
        top, low = MAX_PARAM_FACTOR * nominal, MIN_PARAM_FACTOR * nominal
        high = base * (1.0 + hi)
        if not high <= top:
            raise ValueError(
                f"`{target}` with {names} reaches {high:.4g}: it must stay <= {top:.4g} "
                f"({MAX_PARAM_FACTOR:g} times nominal)"
            )
        if target not in NONNEGATIVE and base * (1.0 + lo) < low:
            raise ValueError(
                f"`{target}` with {names} reaches {base * (1.0 + lo):.4g}: it must stay >= "
                f"{low:.4g} (1/{1 / MIN_PARAM_FACTOR:g} of nominal)"
            )

    # ---------------------------------------------------------------- drawing

    @property
    def full_name(self) -> str:
        """``"{name}/{split}"``: what the env reports as ``info["scenario"]``."""
        return f"{self.name}/{self.split}"

    @property
    def nominal_params(self) -> ReactorParams:
        """The plant a controller may know: :attr:`params` applied, before uncertainty and profiles."""
        params: dict[str, Any] = dict(self.params)
        return ReactorParams(**params)

    def draw(self, rng: np.random.Generator, *, n_steps: int, dt: float) -> dict[str, Any]:
        """Every random value of one episode, as a JSON-ready dict (the episode's ``values``)."""
        n_steps, dt = check_grid(n_steps, dt)
        values: dict[str, Any] = {
            "scenario": self.full_name,
            "split": self.split,
            "n_steps": n_steps,
            "dt": dt,
            "params": dict(self.params),
            "uncertainty": self.uncertainty.draw(rng),
            "initial_temperature": self.initial_temperature.sample(rng),
            "setpoint": self.setpoint.sample(rng),
            "profiles": [p.draw(rng, n_steps, dt) for p in self.profiles],
        }
        sigma = self.noise_std.sample(rng)
        values["noise_std"] = sigma
        values["delay"] = int(self.delay.sample(rng))
        values["lag_tau"] = self.lag_tau.sample(rng)
        values["rate_limit"] = None if self.rate_limit is None else self.rate_limit.sample(rng)
        # the noise is drawn last so that σ = 0 leaves every other draw as it was
        values["noise"] = (rng.standard_normal(n_steps + 1) * sigma).tolist() if sigma > 0 else None
        return values

    def sample(self, rng: np.random.Generator, *, n_steps: int, dt: float) -> Episode:
        """One episode of ``n_steps`` control intervals of ``dt`` [s], drawn from ``rng`` only."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"`rng` must be a numpy.random.Generator, got {type(rng).__name__}")
        return episode_from_values(self.draw(rng, n_steps=n_steps, dt=dt))

    # ---------------------------------------------------------------- file form

    def replace(self, **changes: Any) -> Scenario:
        """Shorthand for :func:`dataclasses.replace` (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (numbers, strings, lists, dicts) that :meth:`from_dict` reads back exactly."""
        return {
            "name": self.name,
            "split": self.split,
            "description": self.description,
            "params": dict(self.params),
            "initial_temperature": self.initial_temperature.to_spec(),
            "setpoint": self.setpoint.to_spec(),
            "profiles": [p.to_dict() for p in self.profiles],
            "uncertainty": self.uncertainty.to_dict(),
            "noise_std": self.noise_std.to_spec(),
            "delay": self.delay.to_spec(),
            "lag_tau": self.lag_tau.to_spec(),
            "rate_limit": None if self.rate_limit is None else self.rate_limit.to_spec(),
        }

    @classmethod
    def from_dict(cls, spec: Mapping[str, Any], split: str | None = None) -> Scenario:
        """A scenario from its dict form; every field is optional (defaults: nominal).

        A ``splits: {train: {...}, test: {...}}`` entry holds per-split fields, which replace
        the shared ones whole; ``split`` picks one (default: the ``split`` field, else train).
        Without ``splits`` the scenario keeps its own ``split`` field (default ``"custom"``)
        and ``split`` is ignored.
        """
        if not isinstance(spec, Mapping):
            raise ValueError(f"a scenario must be a mapping of fields, got {type(spec).__name__}")
        spec = dict(spec)
        splits = spec.pop("splits", None)
        if splits is not None:
            if not isinstance(splits, Mapping):
                raise ValueError(f"`splits` must map a split name to fields, got {splits!r}")
            chosen = split or spec.get("split") or "train"
            if chosen not in splits:
                raise ValueError(
                    f"`splits` has no {chosen!r}{suggest(str(chosen), list(splits))}; "
                    f"it has: {', '.join(splits)}"
                )
            if not isinstance(splits[chosen] or {}, Mapping):
                raise ValueError(
                    f"`splits.{chosen}` must be a mapping of fields, got {splits[chosen]!r}"
                )
            spec.update(splits[chosen] or {})
            spec["split"] = chosen
        check_keys("", spec, [f.name for f in fields(cls)])
        if spec.get("params") is None:
            spec.pop("params", None)
        if "uncertainty" in spec:
            spec["uncertainty"] = Uncertainty.from_dict(spec["uncertainty"])
        if "profiles" in spec and spec["profiles"] is None:
            spec["profiles"] = ()
        return cls(**spec)

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as YAML (``.yaml``/``.yml``) or JSON (``.json``)."""
        path = Path(path)
        suffix = _suffix(path)
        text = (
            json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"
            if suffix == ".json"
            else yaml.dump(self.to_dict(), Dumper=_Dumper, sort_keys=False, allow_unicode=True)
        )
        path.write_text(text, encoding="utf-8")
        return path

    @classmethod
    def load(cls, path: str | Path, split: str | None = None) -> Scenario:
        """Read a scenario written by :meth:`save` (or by hand) from YAML or JSON."""
        path = Path(path)
        suffix = _suffix(path)
        try:
            with path.open("rb") as f:  # at most the cap (a FIFO or /dev/zero has no size)
                data = f.read(MAX_FILE_BYTES + 1)
            if len(data) > MAX_FILE_BYTES:
                raise ValueError(
                    f"{path}: larger than {MAX_FILE_BYTES:,} bytes: not a scenario file"
                )
            text = data.decode("utf-8")
        except UnicodeDecodeError as err:
            raise ValueError(
                f"{path}: not a text file in UTF-8 (byte {err.start}: {err.reason})"
            ) from None
        except IsADirectoryError:
            raise ValueError(f"{path}: a folder, not a scenario file") from None
        if suffix == ".json":
            try:
                spec = json.loads(text, object_pairs_hook=_unique_keys, parse_int=_bounded_int)
            except json.JSONDecodeError as err:
                raise ValueError(f"{path}: not valid JSON: {err}") from None
            except ValueError as err:  # a key given twice, an integer too long
                raise ValueError(f"{path}: {err}") from None
            except RecursionError:
                raise ValueError(f"{path}: nested too deeply to read") from None
        else:
            spec = yaml_io.load(text, str(path))
        if not isinstance(spec, Mapping):
            what = (
                "an empty file"
                if spec is None
                else f"{type(spec).__name__} {yaml_io.short_repr(spec)}"
            )
            raise ValueError(
                f"{path}: a scenario file holds a mapping of fields (name: ..., params: ...), "
                f"got {what}"
            )
        try:
            scenario = cls.from_dict(spec, split=split)
        except ValueError as err:
            # one line, however the field's message was built (a list of values, a long key)
            raise ValueError(f"{path}: {yaml_io.one_line(str(err))[:500]}") from None
        scenario._check_starts(path)
        return scenario

    def _check_starts(self, path: Path) -> None:
        """Refuse ranges that draw a plant without a steady state at the drawn initial
        temperature in any of :data:`CHECKED_DRAWS` draws (the first test seeds)."""
        from alkyl_gym.config import EnvConfig
        from alkyl_gym.physics.model import SteadyStateError, coolant_for_temperature
        from alkyl_gym.scenarios.seeds import episode_seeds

        grid = EnvConfig()  # the env's default episode: its draws are the env's
        n_steps, dt = grid.n_steps, grid.dt
        failed: list[tuple[int, str]] = []
        for seed in episode_seeds("test", CHECKED_DRAWS):
            episode = self.sample(np.random.default_rng(seed), n_steps=n_steps, dt=dt)
            if episode.initial_temperature is None:  # a scenario always draws one
                continue
            try:
                coolant_for_temperature(episode.initial_temperature, episode.params)
            except SteadyStateError as err:
                failed.append((seed, str(err)))
        if failed:
            seed, why = failed[0]
            raise ValueError(
                f"{path}: its ranges draw plants without a steady state at the drawn initial "
                f"temperature: {len(failed)} of {CHECKED_DRAWS} draws checked at load (the "
                f"first: test seed {seed}, {yaml_io.one_line(why)[:200]}); narrow them"
            )


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object, refusing a key given twice (``json`` keeps the last silently)."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"key {yaml_io.short_repr(key)} appears twice in one object")
        out[key] = value
    return out


def _bounded_int(digits: str) -> int:
    if len(digits.lstrip("-")) > yaml_io.MAX_INT_DIGITS:
        raise ValueError(
            f"an integer of {len(digits)} digits (at most {yaml_io.MAX_INT_DIGITS}) "
            f"starting {digits[:12]}..."
        )
    return int(digits)


class _Dumper(yaml.SafeDumper):
    """Writes short lists of numbers (a distribution's ``[low, high]``) on one line."""


def _represent_list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    flow = len(data) <= 4 and all(isinstance(v, (int, float)) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _represent_list)


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in FILE_SUFFIXES:
        raise ValueError(f"scenario files end in {', '.join(FILE_SUFFIXES)}, got {path.name!r}")
    return suffix
