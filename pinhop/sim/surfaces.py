"""Irregular terrain: straight surfaces (flat, sloped, stepping stones) with gaps between them.

A :class:`SurfaceTerrain` is a list of :class:`Surface` segments along X, in order and not
overlapping. Two surfaces that touch (``a.x1 == b.x0``) make a step (or a kink where the
heights agree); between surfaces that do not touch is a **gap**: no foothold, the ground
drops :attr:`SurfaceTerrain.gap_depth` below the lowest surface (a foot that reaches a
stone's side there hits a riser, which the simulator reports as a failure). Before the
first surface and after the last is a gap too.

The terrain describes itself as a piecewise-linear
:class:`~pinhop.sim.terrain.TerrainProfile`, so the compiled step evaluates it in C++
(flat pieces, slopes, the gap floors). The simulated sole meets the ground where it is
(:func:`pinhop.sim.terrain.sole_support`, docs/foot_contact.md): a foot half over a gap is
carried by its stone up to the edge and, when its ankle torque leaves what that part holds,
turns about the edge and tips in the simulation. :meth:`SurfaceTerrain.support` is the part
of the foot (heel ``l_F2`` behind F, toe ``l_F1`` ahead) over the surface F is on, which
pinhop.experiments.course checks the ZMP against along every stance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pinhop.errors import ConfigurationError
from pinhop.sim.terrain import TerrainProfile

#: Default depth of a gap below the lowest surface [m].
GAP_DEPTH = 0.5


@dataclass(frozen=True)
class Surface:
    """A straight piece of ground from ``(x0, y0)`` to ``(x1, y1)`` (flat when y0 == y1).

    Attributes:
        x0: Start abscissa [m].
        x1: End abscissa [m], > x0.
        y0: Height at x0 [m].
        y1: Height at x1 [m].
        name: Optional label ("stone 3", "tread 2", ...).
    """

    x0: float
    x1: float
    y0: float
    y1: float
    name: str = ""

    def __post_init__(self) -> None:
        """Reject a non-finite or empty surface."""
        for attr in ("x0", "x1", "y0", "y1"):
            value = getattr(self, attr)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ConfigurationError(
                    f"surface {self.label}: {attr} must be a finite number [m], got {value!r}"
                )
        if not self.x1 > self.x0:
            raise ConfigurationError(
                f"surface {self.label}: x1 = {self.x1} m must be greater than x0 = {self.x0} m"
            )

    @property
    def label(self) -> str:
        """The name, or the extent when unnamed."""
        return self.name or f"[{self.x0:g}, {self.x1:g}] m"

    @property
    def slope(self) -> float:
        """dh/dx [-]."""
        return (self.y1 - self.y0) / (self.x1 - self.x0)

    @property
    def length(self) -> float:
        """x1 - x0 [m]."""
        return self.x1 - self.x0

    def height(self, x: float) -> float:
        """Height at ``x`` [m] (extrapolated outside the surface)."""
        return self.y0 + self.slope * (x - self.x0)


@dataclass(frozen=True)
class SurfaceTerrain:
    """Surfaces in order along X with gaps between those that do not touch.

    Attributes:
        surfaces: The surfaces, increasing in X, not overlapping.
        gap_depth: How far below the lowest surface the gaps' floor is [m].
    """

    surfaces: tuple[Surface, ...]
    gap_depth: float = GAP_DEPTH
    _profile: TerrainProfile = field(init=False, repr=False, compare=False)
    _index: tuple[int | None, ...] = field(init=False, repr=False, compare=False)

    def __init__(self, surfaces: Sequence[Surface], gap_depth: float = GAP_DEPTH) -> None:
        """Validate (raises :class:`ConfigurationError`) and build the profile."""
        items = tuple(surfaces)
        if not items:
            raise ConfigurationError("a terrain needs at least one surface")
        for k, s in enumerate(items):
            if not isinstance(s, Surface):
                raise ConfigurationError(
                    f"surfaces[{k}] must be a Surface, got {type(s).__name__}"
                )
        if not (isinstance(gap_depth, int | float) and math.isfinite(gap_depth) and gap_depth > 0):
            raise ConfigurationError(f"gap_depth must be a positive number [m], got {gap_depth!r}")
        for k, (a, b) in enumerate(zip(items, items[1:], strict=False)):
            if b.x0 < a.x1 - 1e-12:
                if b.x0 < a.x0:
                    raise ConfigurationError(
                        f"surfaces {k} ({a.label}) and {k + 1} ({b.label}) are out of order: "
                        "give them by increasing x"
                    )
                raise ConfigurationError(
                    f"surfaces {k} ({a.label}) and {k + 1} ({b.label}) overlap by "
                    f"{a.x1 - b.x0:.4g} m"
                )
        floor = min(min(s.y0, s.y1) for s in items) - float(gap_depth)
        edges: list[float] = []
        ref: list[float] = []
        base: list[float] = []
        slope: list[float] = []
        index: list[int | None] = []

        def piece(r: float, b: float, s: float, i: int | None) -> None:
            ref.append(r)
            base.append(b)
            slope.append(s)
            index.append(i)

        piece(items[0].x0, floor, 0.0, None)  # the gap before the first surface
        for k, s in enumerate(items):
            if k > 0 and s.x0 > items[k - 1].x1 + 1e-12:  # a gap before this surface
                edges.append(items[k - 1].x1)
                piece(items[k - 1].x1, floor, 0.0, None)
            edges.append(s.x0)
            piece(s.x0, s.y0, s.slope, k)
        edges.append(items[-1].x1)
        piece(items[-1].x1, floor, 0.0, None)
        object.__setattr__(self, "surfaces", items)
        object.__setattr__(self, "gap_depth", float(gap_depth))
        object.__setattr__(self, "_profile", TerrainProfile(tuple(edges), tuple(ref),
                                                            tuple(base), tuple(slope)))
        object.__setattr__(self, "_index", tuple(index))

    @property
    def floor(self) -> float:
        """Height of the gaps' floor [m]."""
        return self._profile.base[0]

    def height(self, x: float) -> float:
        """Ground height at ``x`` [m] (the gap floor in a gap)."""
        return self._profile.height_at(x)

    def slope(self, x: float) -> float:
        """Slope at ``x`` [-] (0 in a gap)."""
        return self._profile.slope_at(x)

    def profile(self) -> TerrainProfile:
        """The pieces, for the compiled step."""
        return self._profile

    def surface_at(self, x: float) -> int | None:
        """Index of the surface under ``x``, or None over a gap."""
        return self._index[self._profile.piece(x)]

    def support(self, x: float, toe: float, heel: float) -> tuple[float, float]:
        """How far the ground carries a foot with its ankle at ``x`` [m].

        Args:
            x: Ankle abscissa [m].
            toe: Foot length ahead of the ankle, l_F1 [m].
            heel: Foot length behind the ankle, l_F2 [m].

        Returns:
            ``(behind, ahead)``: the supported length behind and ahead of the ankle, at most
            ``heel`` and ``toe``; (0, 0) over a gap. A foot half over a gap, or beyond a
            step down, has less than its length.
        """
        k = self.surface_at(x)
        if k is None:
            return 0.0, 0.0
        s = self.surfaces[k]
        return min(heel, x - s.x0), min(toe, s.x1 - x)

    def outline(self, x_lo: float, x_hi: float) -> tuple[np.ndarray, np.ndarray]:
        """The exact profile between ``x_lo`` and ``x_hi`` for drawing, as (x, y) points.

        A step or a gap's edge repeats its x.
        """
        xs: list[float] = [x_lo]
        ys: list[float] = [self.height(x_lo)]
        p = self._profile
        for i, e in enumerate(p.edges):
            if x_lo < e < x_hi:
                left = p.base[i] + p.slope[i] * (e - p.ref[i])
                xs += [e, e]
                ys += [left, self.height(e)]
        xs.append(x_hi)
        ys.append(self.height(x_hi))
        return np.array(xs), np.array(ys)

    def stones(self) -> list[tuple[float, float, float, float]]:
        """Every surface as ``(x0, x1, y0, y1)`` [m]."""
        return [(s.x0, s.x1, s.y0, s.y1) for s in self.surfaces]
