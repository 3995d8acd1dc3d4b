"""Terrain as a height profile ``y = h(x)`` in the robot's plane.

The ground force acts along the terrain's normal at the foot. The simulator only needs
:meth:`Terrain.height` and :meth:`Terrain.slope`; :func:`surface_frame` turns the slope into
the unit normal and tangent. On a :class:`StepTerrain` the risers (vertical faces) are not
contact surfaces: a foot that reaches one in flight is reported by the simulator as a failure.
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
