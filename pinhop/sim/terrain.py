"""Terrain as a height profile ``y = h(x)`` in the robot's plane.

The ground force acts along the terrain's normal at the foot: :meth:`Terrain.height` and
:meth:`Terrain.slope` describe it, :func:`surface_frame` turns the slope into the unit
normal and tangent. The compiled step evaluates terrains that describe themselves as a
piecewise-linear :class:`TerrainProfile` (:meth:`profile`) in C++: :class:`FlatTerrain`,
:class:`StepTerrain` and :class:`PiecewiseLinearTerrain` do. Any other terrain (anything with
``height`` and ``slope``) is called back from C++: measured 7.9 against 2.8 us per step
for a robot standing on it. On a :class:`StepTerrain` the
risers (vertical faces) are not contact surfaces: a foot that reaches one in flight is
reported by the simulator as a failure.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from pinhop.errors import ConfigurationError
from pinhop.validation import check_fields, finite


@runtime_checkable
class Terrain(Protocol):
    """A height profile of the ground along X."""

    def height(self, x: float) -> float:
        """Ground height h(x) [m] at abscissa ``x`` [m]."""
        ...

    def slope(self, x: float) -> float:
        """Slope dh/dx [-] at ``x`` (0 on flat parts)."""
        ...


@dataclass(frozen=True)
class TerrainProfile:
    """A piecewise-linear height profile, what the compiled step evaluates.

    Piece ``i`` covers ``edges[i-1] <= x < edges[i]`` (the right-hand piece at an edge) and
    is ``h(x) = base[i] + slope[i] (x - ref[i])``.

    Attributes:
        edges: Abscissae between the pieces [m], strictly increasing (n - 1 values).
        ref: Reference abscissa of each piece [m] (n).
        base: Height of each piece at its reference abscissa [m] (n).
        slope: Slope of each piece [-] (n).
    """

    edges: tuple[float, ...]
    ref: tuple[float, ...]
    base: tuple[float, ...]
    slope: tuple[float, ...]

    def __post_init__(self) -> None:
        """Reject an inconsistent profile."""
        n = len(self.ref)
        if n < 1 or len(self.edges) != n - 1 or len(self.base) != n or len(self.slope) != n:
            raise ConfigurationError(
                f"TerrainProfile needs n >= 1 pieces with n - 1 edges, got {len(self.edges)} "
                f"edges and {n} pieces"
            )
        values = (*self.edges, *self.ref, *self.base, *self.slope)
        if not all(math.isfinite(v) for v in values):
            raise ConfigurationError("TerrainProfile values must be finite")

    def piece(self, x: float) -> int:
        """Index of the piece that holds ``x`` (the right-hand one at an edge)."""
        return bisect.bisect_right(self.edges, x)

    def height_at(self, x: float) -> float:
        """Height of the profile at ``x`` [m]."""
        i = self.piece(x)
        return self.base[i] + self.slope[i] * (x - self.ref[i])

    def slope_at(self, x: float) -> float:
        """Slope of the piece that holds ``x`` [-]."""
        return self.slope[self.piece(x)]


def surface_frame(terrain: Terrain, x: float) -> tuple[float, float, float, float]:
    """Unit normal (n_x, n_y) and tangent (t_x, t_y) of the terrain at ``x``.

    The normal points out of the ground (+Y on flat ground); the tangent points forward
    (+X on flat ground), ``t = (n_y, -n_x)``.
    """
    slope = terrain.slope(x)
    if slope == 0.0:
        return 0.0, 1.0, 1.0, 0.0
    norm = math.hypot(1.0, slope)
    nx, ny = -slope / norm, 1.0 / norm
    return nx, ny, ny, -nx


@dataclass(frozen=True)
class FlatTerrain:
    """Level ground at a constant height.

    Attributes:
        level: Ground height [m].
    """

    level: float = 0.0

    def __post_init__(self) -> None:
        """Reject a non-finite height."""
        check_fields(self)  # a number (pinhop.validation)
        if not math.isfinite(self.level):
            raise ConfigurationError(f"FlatTerrain.level must be finite, got {self.level}")

    def height(self, x: float) -> float:
        """The constant level [m]."""
        return self.level

    def slope(self, x: float) -> float:
        """Zero."""
        return 0.0

    def profile(self) -> TerrainProfile:
        """One level piece."""
        return TerrainProfile((), (0.0,), (self.level,), (0.0,))


@dataclass(frozen=True)
class StepTerrain:
    """Piecewise-constant ground: ``heights[i]`` between ``edges[i-1]`` and ``edges[i]``.

    ``heights`` has one entry more than ``edges``: ``heights[0]`` before the first edge,
    ``heights[-1]`` after the last. At an edge the height of the right-hand part applies.

    Attributes:
        edges: Abscissae of the risers [m], strictly increasing.
        heights: Heights of the flat parts [m], ``len(edges) + 1`` of them.
    """

    edges: tuple[float, ...]
    heights: tuple[float, ...]
    _edges: list[float] = field(init=False, repr=False, compare=False)

    def __init__(self, edges: Sequence[float], heights: Sequence[float]) -> None:
        """Validate and store the profile (raises :class:`ConfigurationError`)."""
        _ = [finite("StepTerrain edge/height", v) for v in (*edges, *heights)]
        edge_values = tuple(float(e) for e in edges)
        height_values = tuple(float(h) for h in heights)
        if len(height_values) != len(edge_values) + 1:
            raise ConfigurationError(
                f"StepTerrain needs len(heights) = len(edges) + 1, got {len(height_values)} "
                f"heights for {len(edge_values)} edges"
            )
        if not all(math.isfinite(v) for v in (*edge_values, *height_values)):
            raise ConfigurationError("StepTerrain edges and heights must be finite")
        for left, right in zip(edge_values, edge_values[1:], strict=False):
            if not right > left:
                raise ConfigurationError(
                    f"StepTerrain edges must increase strictly, got {left} then {right}"
                )
        object.__setattr__(self, "edges", edge_values)
        object.__setattr__(self, "heights", height_values)
        object.__setattr__(self, "_edges", list(edge_values))

    def height(self, x: float) -> float:
        """Height of the flat part containing ``x`` [m]."""
        return self.heights[bisect.bisect_right(self._edges, x)]

    def slope(self, x: float) -> float:
        """Zero: the flat parts are level, the risers are not contact surfaces."""
        return 0.0

    def profile(self) -> TerrainProfile:
        """One level piece per flat part."""
        n = len(self.heights)
        return TerrainProfile(self.edges, (0.0,) * n, self.heights, (0.0,) * n)


@dataclass(frozen=True)
class PiecewiseLinearTerrain:
    """Ground through the points ``(xs[i], ys[i])``, straight between them.

    Before the first point the ground continues with ``slope_before`` and after the last
    with ``slope_after`` (0: level). At a point the right-hand piece applies (its slope).

    Attributes:
        xs: Abscissae of the points [m], strictly increasing (at least one).
        ys: Heights at the points [m].
        slope_before: Slope before the first point [-].
        slope_after: Slope after the last point [-].
    """

    xs: tuple[float, ...]
    ys: tuple[float, ...]
    slope_before: float = 0.0
    slope_after: float = 0.0
    _profile: TerrainProfile = field(init=False, repr=False, compare=False)

    def __init__(
        self,
        xs: Sequence[float],
        ys: Sequence[float],
        slope_before: float = 0.0,
        slope_after: float = 0.0,
    ) -> None:
        """Validate and store the points (raises :class:`ConfigurationError`)."""
        x = tuple(float(v) for v in xs)
        y = tuple(float(v) for v in ys)
        if len(x) < 1 or len(x) != len(y):
            raise ConfigurationError(
                f"PiecewiseLinearTerrain needs as many xs as ys (>= 1), got {len(x)} and {len(y)}"
            )
        if not all(math.isfinite(v) for v in (*x, *y, slope_before, slope_after)):
            raise ConfigurationError("PiecewiseLinearTerrain points and slopes must be finite")
        for left, right in zip(x, x[1:], strict=False):
            if not right > left:
                raise ConfigurationError(
                    f"PiecewiseLinearTerrain xs must increase strictly, got {left} then {right}"
                )
        slopes = [float(slope_before)]
        slopes += [(y[i + 1] - y[i]) / (x[i + 1] - x[i]) for i in range(len(x) - 1)]
        slopes.append(float(slope_after))
        ref = (x[0], *x)
        base = (y[0], *y)
        object.__setattr__(self, "xs", x)
        object.__setattr__(self, "ys", y)
        object.__setattr__(self, "slope_before", float(slope_before))
        object.__setattr__(self, "slope_after", float(slope_after))
        object.__setattr__(self, "_profile", TerrainProfile(x, ref, base, tuple(slopes)))

    def height(self, x: float) -> float:
        """Height of the ground at ``x`` [m]."""
        return self._profile.height_at(x)

    def slope(self, x: float) -> float:
        """Slope of the piece containing ``x`` [-]."""
        return self._profile.slope_at(x)

    def profile(self) -> TerrainProfile:
        """The pieces."""
        return self._profile


@dataclass(frozen=True)
class SoleSupport:
    """The ground under a flat foot's sole (heel ``l_F2`` behind the ankle, toe ``l_F1`` ahead).

    Attributes:
        height: Height of the carrying surface's line at the ankle's abscissa [m] (extended
            beyond its piece when the ankle is not over it): the simulator's penetration is
            measured from it.
        slope: Slope of that line [-].
        behind: Supported sole length behind the ankle [m], along the sole (``l_F2`` when
            the heel is supported; negative when the support ends ahead of the ankle).
        ahead: Supported sole length ahead of the ankle [m] (``l_F1`` when the toe is).
    """

    height: float
    slope: float
    behind: float
    ahead: float


#: Two pieces whose lines meet within this at their edge are one surface (a kink) [m].
JOIN_TOLERANCE = 1e-9
#: In stance, surfaces up to this above the ankle still carry its sole [m] (the deepest a
#: sole sinks in before the run fails, FailureCriteria.max_penetration's default).
SOLE_REACH = 0.02


def _chains(p: TerrainProfile, lo_x: float, hi_x: float) -> list[list]:
    """The surfaces (chains of joined pieces) under [lo_x, hi_x]: [lo, hi, top, first, last]."""
    edges, n = p.edges, len(p.ref)

    def line(i: int, x: float) -> float:
        return p.base[i] + p.slope[i] * (x - p.ref[i])

    i0 = p.piece(lo_x)
    i1 = bisect.bisect_left(edges, hi_x)
    chains: list[list] = []
    for i in range(i0, i1 + 1):
        lo = max(lo_x, edges[i - 1] if i > 0 else -math.inf)
        hi = min(hi_x, edges[i] if i + 1 < n else math.inf)
        top = max(line(i, lo), line(i, hi))
        joined = i > i0 and abs(line(i - 1, edges[i - 1]) - line(i, edges[i - 1])) <= JOIN_TOLERANCE
        if not joined:
            chains.append([lo, hi, top, i, i])
        c = chains[-1]
        c[1], c[2], c[4] = hi, max(c[2], top), i
    return chains


def sole_support(
    terrain: Terrain, x: float, toe: float, heel: float, y: float = math.inf, reach: float = 0.0
) -> SoleSupport:
    """The part of a flat sole over ground, with the ankle at abscissa ``x``.

    The sole spans ``[x - l_F2, x + l_F1]`` in X. The terrain's pieces under it form
    surfaces (pieces joined without a jump; a step or a gap's edge separates two); the
    highest surfaces (their highest point under the sole) carry the foot: a gap's floor
    does not when a stone is under the sole, at a step edge the upper step does. The support
    runs from the rearmost to the foremost point of the carrying surfaces under the sole,
    and the penetration is measured from the carrying line: the piece under the ankle when
    it carries, else the carrying piece nearest the ankle, extended under it. With the whole
    sole over one surface this is the piece under the ankle and the whole sole, exactly.
    A terrain without a :meth:`profile` is taken at the ankle, with the whole sole.

    Only surfaces whose highest point under the sole is at most ``y + reach`` count (the
    one under the ankle always does): the simulator passes the ankle's height and 0 in
    flight (a free massless foot is caught by ground it comes down on, not by a riser's
    top its toe sweeps past) and :data:`SOLE_REACH` in stance (a standing sole sinks in).

    Args:
        terrain: The terrain.
        x: Ankle abscissa [m].
        toe: l_F1 [m].
        heel: l_F2 [m].
        y: Ankle height [m] (default: every surface counts).
        reach: See above [m].
    """
    profile = getattr(terrain, "profile", None)
    if profile is None:
        return SoleSupport(terrain.height(x), terrain.slope(x), heel, toe)
    p = profile()
    xh, xt = x - heel, x + toe
    ia = p.piece(x)
    chains = _chains(p, xh, xt)
    if len(chains) == 1:
        return SoleSupport(p.base[ia] + p.slope[ia] * (x - p.ref[ia]), p.slope[ia], heel, toe)
    ceiling = y + reach
    best = max(c[2] for c in chains if c[3] <= ia <= c[4] or c[2] <= ceiling)
    lo, hi, gap, carrier, under = math.inf, -math.inf, math.inf, ia, False
    for c_lo, c_hi, top, first, last in chains:
        own = first <= ia <= last
        if top < best - JOIN_TOLERANCE or (not own and top > ceiling):
            continue
        lo, hi = min(lo, c_lo), max(hi, c_hi)
        if own:
            carrier, under = ia, True
            continue
        d = x - c_hi if c_hi <= x else c_lo - x
        if not under and d < gap:
            gap, carrier = d, (last if c_hi <= x else first)
    slope = p.slope[carrier]
    tx = 1.0 / math.hypot(1.0, slope)
    behind = (x - lo) / tx if lo > xh else heel
    ahead = (hi - x) / tx if hi < xt else toe
    return SoleSupport(p.base[carrier] + slope * (x - p.ref[carrier]), slope, behind, ahead)
