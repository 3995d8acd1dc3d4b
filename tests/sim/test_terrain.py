import math
import re

import numpy as np
import pytest

from pinhop.errors import ConfigurationError
from pinhop.sim.terrain import FlatTerrain, StepTerrain, Terrain, surface_frame


class Ramp:
    """A sloped terrain h = 0.1 x, to check the frame on a non-flat profile."""

    def height(self, x: float) -> float:
        return 0.1 * x

    def slope(self, x: float) -> float:
        return 0.1


def test_flat_terrain_is_level_with_upward_normal():
    terrain = FlatTerrain(0.25)
    assert isinstance(terrain, Terrain)
    assert terrain.height(-3.0) == terrain.height(7.0) == 0.25
    assert surface_frame(terrain, 1.0) == (0.0, 1.0, 1.0, 0.0)


def test_step_terrain_is_piecewise_constant_right_continuous():
    terrain = StepTerrain(edges=[0.5, 1.0], heights=[0.0, 0.1, -0.05])
    xs = [-1.0, 0.49, 0.5, 0.99, 1.0, 3.0]
    assert [terrain.height(x) for x in xs] == [0.0, 0.0, 0.1, 0.1, -0.05, -0.05]
    assert terrain.slope(0.7) == 0.0


@pytest.mark.parametrize(
    ("edges", "heights", "fragment"),
    [
        ([0.5], [0.0], "len(heights) = len(edges) + 1"),
        ([1.0, 0.5], [0.0, 0.1, 0.2], "increase strictly"),
        ([0.5], [0.0, math.nan], "finite"),
    ],
)
def test_step_terrain_rejects_bad_profiles(edges, heights, fragment):
    with pytest.raises(ConfigurationError, match=re.escape(fragment)):
        StepTerrain(edges, heights)


def test_flat_terrain_rejects_non_finite_level():
    with pytest.raises(ConfigurationError, match="finite"):
        FlatTerrain(math.inf)


def test_surface_frame_of_a_slope_is_orthonormal_and_normal_to_the_surface():
    nx, ny, tx, ty = surface_frame(Ramp(), 2.0)
    n, t = np.array([nx, ny]), np.array([tx, ty])
    # round-off only: the frame is built from one hypot
    np.testing.assert_allclose([n @ n, t @ t, n @ t], [1.0, 1.0, 0.0], atol=1e-15)
    # the tangent follows the surface (dy/dx = slope) and the normal points up
    np.testing.assert_allclose(ty / tx, 0.1, rtol=1e-14)
    assert ny > 0.0


def test_piecewise_linear_terrain_interpolates_and_describes_its_pieces():
    from pinhop.sim.terrain import PiecewiseLinearTerrain

    terrain = PiecewiseLinearTerrain([0.0, 1.0, 2.0], [0.0, 0.1, 0.05], slope_before=-0.02)
    assert terrain.height(0.5) == pytest.approx(0.05)
    assert terrain.height(1.5) == pytest.approx(0.075)
    assert terrain.height(-1.0) == pytest.approx(0.02)  # the slope before the first point
    assert terrain.height(5.0) == pytest.approx(0.05)  # level after the last
    assert terrain.slope(0.5) == pytest.approx(0.1)
    assert terrain.slope(1.0) == pytest.approx(-0.05)  # the right-hand piece at a point
    profile = terrain.profile()
    for x in (-1.0, 0.0, 0.3, 1.0, 1.7, 2.0, 3.0):
        i = sum(edge <= x for edge in profile.edges)
        assert profile.base[i] + profile.slope[i] * (x - profile.ref[i]) == terrain.height(x)
    # flat and step terrains describe themselves with the same pieces
    step = StepTerrain([0.5], [0.0, 0.1]).profile()
    assert step.edges == (0.5,) and step.base == (0.0, 0.1) and step.slope == (0.0, 0.0)
    assert FlatTerrain(0.2).profile().base == (0.2,)


@pytest.mark.parametrize(
    ("xs", "ys", "fragment"),
    [([], [], "as many"), ([0.0, 1.0], [0.0], "as many"), ([1.0, 0.5], [0.0, 0.0], "strictly"),
     ([0.0, math.inf], [0.0, 0.0], "finite")],
)
def test_piecewise_linear_terrain_rejects_bad_points(xs, ys, fragment):
    from pinhop.sim.terrain import PiecewiseLinearTerrain

    with pytest.raises(ConfigurationError, match=fragment):
        PiecewiseLinearTerrain(xs, ys)
