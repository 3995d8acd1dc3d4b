"""What a sweep evaluates: :class:`SweepSpec`, parsed from its TOML file.

A sweep is described by a small TOML file (or :class:`SweepSpec` in Python)::

    mode = "grid"            # or "random" (uniform in each range, seeded)
    samples = 100000         # random mode: how many candidates
    seed = 42                # random mode
    chunk_size = 1024        # candidates per task (default 1024)

    [axes.velocity]          # grid: a range with a count, or explicit values
    range = [0.6, 1.6]
    count = 11
    unit = "m/s"
    [axes.takeoff_theta12]
    values = [38, 42, 46]
    unit = "deg"

    [fixed]                  # inputs that do not vary (default: section 4.1's hop)
    touchdown_theta3 = { value = 80, unit = "deg" }

    [limits]                 # checked against (default: the robot's, see constraints.py)
    friction = 0.8

Axis and fixed names are the table's input columns (:data:`INPUT_COLUMNS`); units are
converted to SI at this edge (angles "deg" or "rad", lengths "m", "cm", "mm", ...).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.errors import ConfigurationError
from pinhop.feasibility.candidate import INPUT_COLUMNS, Candidate, candidate_columns
from pinhop.planning.sequence import HopSpec

#: Candidates per chunk by default: ~0.3-1 s of work, so that sending a task and its
#: result (~0.5 MB) costs well under 1 % of it.
DEFAULT_CHUNK_SIZE = 1024

_ANGLE = {"rad": 1.0, "deg": math.pi / 180.0}
_LENGTH = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
_UNITS: dict[str, tuple[str, dict[str, float]]] = {
    "velocity": ("m/s", {"m/s": 1.0}),
    "step_length": ("m", _LENGTH),
    "step_height": ("m", _LENGTH),
    **{
        f"{w}_theta{j}": ("rad", _ANGLE)
        for w in ("takeoff", "touchdown")
        for j in ("12", "23", "3")
    },
    "foot_xdot": ("m/s", {"m/s": 1.0}),
    "foot_ydot": ("m/s", {"m/s": 1.0}),
    "foot_xddot": ("m/s^2", {"m/s^2": 1.0}),
    "foot_yddot": ("m/s^2", {"m/s^2": 1.0, "g": 9.81}),
    "clearance_height": ("m", _LENGTH),
    "clearance_time": ("-", {"-": 1.0}),
    "previous_velocity": ("m/s", {"m/s": 1.0}),
    "previous_step_length": ("m", _LENGTH),
    "previous_step_height": ("m", _LENGTH),
}
_LIMIT_KEYS = ("friction", "ground_tolerance", "edge_setback")


def _convert(name: str, value: Any, unit: str | None, where: str) -> float:
    if name not in _UNITS:
        raise ConfigurationError(
            f"{where}: unknown input {name!r}; known: {', '.join(INPUT_COLUMNS)}"
        )
    si, table = _UNITS[name]
    unit = si if unit is None else unit
    if unit not in table:
        raise ConfigurationError(
            f"{where}: unit {unit!r} does not fit {name} (use one of {', '.join(table)})"
        )
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigurationError(f"{where}: {name} needs finite numbers, got {value!r}")
    return float(value) * table[unit]


@dataclass(frozen=True)
class Axis:
    """One swept input.

    Attributes:
        name: An input column name.
        values: Grid values in SI units (grid mode).
        low: Lower end of the range in SI units (random mode).
        high: Upper end (random mode).
    """

    name: str
    values: tuple[float, ...] = ()
    low: float = math.nan
    high: float = math.nan


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep evaluates.

    Attributes:
        axes: The swept inputs, in order (grid rows are in C order over them).
        mode: "grid" or "random".
        samples: Random mode: number of candidates.
        seed: Random mode: seed (chunk c draws from ``default_rng([seed, c])``).
        chunk_size: Candidates per chunk.
        fixed: Values of the inputs that are not swept (SI units); the others default to
            section 4.1's hop.
        limits: Overrides of :class:`FeasibilityLimits` (friction, ground_tolerance,
            edge_setback).
        urdf: The robot description (None: the shipped one).
    """

    axes: tuple[Axis, ...]
    mode: str = "grid"
    samples: int = 0
    seed: int = 0
    chunk_size: int = DEFAULT_CHUNK_SIZE
    fixed: dict[str, float] = field(default_factory=dict)
    limits: dict[str, float] = field(default_factory=dict)
    urdf: str | None = None

    def __post_init__(self) -> None:
        """Validate."""
        if self.mode not in ("grid", "random"):
            raise ConfigurationError(f"sweep mode must be 'grid' or 'random', got {self.mode!r}")
        if not self.axes:
            raise ConfigurationError("a sweep needs at least one axis")
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise ConfigurationError(f"sweep axes repeat a name: {names}")
        for axis in self.axes:
            if axis.name not in INPUT_COLUMNS:
                raise ConfigurationError(f"unknown sweep axis {axis.name!r}")
            if self.mode == "grid" and not axis.values:
                raise ConfigurationError(f"grid axis {axis.name} needs values or range + count")
            if self.mode == "random" and not (axis.low <= axis.high):
                raise ConfigurationError(f"random axis {axis.name} needs a range [low, high]")
        both = set(names) & set(self.fixed)
        if both:
            raise ConfigurationError(f"inputs both swept and fixed: {', '.join(sorted(both))}")
        if self.mode == "random" and not (isinstance(self.samples, int) and self.samples > 0):
            raise ConfigurationError(f"random sweeps need samples > 0, got {self.samples!r}")
        if not (isinstance(self.chunk_size, int) and self.chunk_size > 0):
            raise ConfigurationError(
                f"chunk_size must be a positive integer, got {self.chunk_size!r}"
            )
        unknown = set(self.limits) - set(_LIMIT_KEYS)
        if unknown:
            raise ConfigurationError(
                f"unknown [limits] key(s) {', '.join(sorted(unknown))}; "
                f"known: {', '.join(_LIMIT_KEYS)}"
            )

    # -- construction ----------------------------------------------------------------------

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> SweepSpec:
        """Parse a sweep file (see the module docstring)."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except OSError as exc:
            raise ConfigurationError(f"cannot read {path}: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigurationError(f"{path} is not valid TOML: {exc}") from None
        urdf = data.get("urdf")
        if isinstance(urdf, str) and not Path(urdf).is_absolute():
            data["urdf"] = str((path.parent / urdf).resolve())  # relative to the sweep file
        return cls.from_dict(data, where=str(path))

    @classmethod
    def from_dict(cls, data: dict, where: str = "sweep") -> SweepSpec:
        """Parse the TOML's content (units converted to SI)."""
        known = {"mode", "samples", "seed", "chunk_size", "axes", "fixed", "limits", "urdf"}
        unknown = set(data) - known
        if unknown:
            raise ConfigurationError(
                f"{where}: unknown key(s) {', '.join(sorted(unknown))}; "
                f"known: {', '.join(sorted(known))}"
            )
        mode = data.get("mode", "grid")
        axes = [
            _parse_axis(name, item, mode, f"{where}: axes.{name}")
            for name, item in (data.get("axes") or {}).items()
        ]
        fixed = _parse_fixed(data.get("fixed") or {}, where)
        limits = _parse_limits(data.get("limits") or {}, where)
        return cls(
            axes=tuple(axes),
            mode=mode,
            samples=int(data.get("samples", 0)),
            seed=int(data.get("seed", 0)),
            chunk_size=int(data.get("chunk_size", DEFAULT_CHUNK_SIZE)),
            fixed=fixed,
            limits=limits,
            urdf=data.get("urdf"),
        )

    def to_dict(self) -> dict:
        """JSON-ready settings (SI units), stored in the table's metadata."""
        return {
            "mode": self.mode,
            "samples": self.samples,
            "seed": self.seed,
            "chunk_size": self.chunk_size,
            "axes": [
                {"name": a.name, "values": list(a.values), "low": a.low, "high": a.high}
                if self.mode == "grid" else {"name": a.name, "low": a.low, "high": a.high}
                for a in self.axes
            ],
            "fixed": dict(self.fixed),
            "limits": dict(self.limits),
            "urdf": self.urdf,
        }

    @classmethod
    def from_settings(cls, data: dict) -> SweepSpec:
        """The inverse of :meth:`to_dict`."""
        axes = tuple(
            Axis(a["name"], tuple(a.get("values", ())), a["low"], a["high"]) for a in data["axes"]
        )
        return cls(axes, data["mode"], data["samples"], data["seed"], data["chunk_size"],
                   dict(data["fixed"]), dict(data["limits"]), data.get("urdf"))

    # -- rows ------------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape (grid mode)."""
        return tuple(len(a.values) for a in self.axes)

    @property
    def size(self) -> int:
        """Number of candidates."""
        return int(np.prod(self.shape)) if self.mode == "grid" else self.samples

    @property
    def chunk_count(self) -> int:
        """Number of chunks."""
        return -(-self.size // self.chunk_size)

    def chunk_columns(self, chunk: int, gravity: float = 9.81) -> dict[str, np.ndarray]:
        """The input columns (and ``index``) of chunk ``chunk``."""
        if not 0 <= chunk < self.chunk_count:
            raise ConfigurationError(f"chunk {chunk} out of range 0..{self.chunk_count - 1}")
        lo = chunk * self.chunk_size
        hi = min(lo + self.chunk_size, self.size)
        index = np.arange(lo, hi, dtype=np.int64)
        base = candidate_columns([Candidate.from_spec(_paper_hop())], gravity)
        cols = {k: np.repeat(v, index.size) for k, v in base.items()}
        for name, value in self.fixed.items():
            cols[name] = np.full(index.size, value)
        if self.mode == "grid":
            where = np.unravel_index(index, self.shape)
            for axis, k in zip(self.axes, where, strict=True):
                cols[axis.name] = np.asarray(axis.values, dtype=float)[k]
        else:
            rng = np.random.default_rng([self.seed, chunk])
            draws = rng.random((index.size, len(self.axes)))
            for j, axis in enumerate(self.axes):
                cols[axis.name] = axis.low + (axis.high - axis.low) * draws[:, j]
        cols["index"] = index
        return cols

    def digest(self) -> str:
        """A short hash of the settings (a chunk folder belongs to one sweep)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def _parse_axis(name: str, item: Any, mode: str, at: str) -> Axis:
    """One ``[axes.NAME]`` table: values, or a range (with a count in grid mode)."""
    if not isinstance(item, dict):
        raise ConfigurationError(f"{at} must be a table (range/count/values/unit)")
    extra = set(item) - {"range", "count", "values", "unit"}
    if extra:
        raise ConfigurationError(f"{at}: unknown key(s) {', '.join(sorted(extra))}")
    unit = item.get("unit")
    if "values" in item:
        raw = item["values"]
        if not isinstance(raw, list) or not raw:
            raise ConfigurationError(f"{at}.values must be a non-empty list")
        values = tuple(_convert(name, v, unit, at) for v in raw)
        return Axis(name, values, min(values), max(values))
    rng = item.get("range")
    if not (isinstance(rng, list) and len(rng) == 2):
        raise ConfigurationError(f"{at} needs range = [low, high] or values = [...]")
    low, high = (_convert(name, v, unit, at) for v in rng)
    if not low <= high:
        raise ConfigurationError(f"{at}: range low {rng[0]} > high {rng[1]}")
    if mode != "grid":
        return Axis(name, (), low, high)
    count = item.get("count")
    if not (isinstance(count, int) and not isinstance(count, bool) and count >= 1):
        raise ConfigurationError(f"{at}: a grid range needs count >= 1, got {count!r}")
    values = tuple(np.linspace(low, high, count).tolist()) if count > 1 else (low,)
    return Axis(name, values, low, high)


def _parse_fixed(table: dict, where: str) -> dict[str, float]:
    """The ``[fixed]`` table: a number (SI) or ``{ value = ..., unit = ... }`` per input."""
    fixed = {}
    for name, item in table.items():
        at = f"{where}: fixed.{name}"
        if isinstance(item, dict):
            fixed[name] = _convert(name, item.get("value"), item.get("unit"), at)
        else:
            fixed[name] = _convert(name, item, None, at)
    return fixed


def _parse_limits(table: dict, where: str) -> dict[str, float]:
    """The ``[limits]`` table: numbers (the keys are checked by :class:`SweepSpec`)."""
    limits = {}
    for name, value in table.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigurationError(f"{where}: limits.{name} must be a number")
        limits[name] = float(value)
    return limits


def _paper_hop() -> HopSpec:
    from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN

    return HopSpec(PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)


__all__ = ["DEFAULT_CHUNK_SIZE", "Axis", "SweepSpec"]
