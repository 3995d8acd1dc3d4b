"""Foothold candidates, their margins to the edges and the cached steady-state speed bands.

Part of :mod:`pinhop.experiments.footholds` (step 1 of its module docstring).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pinhop.experiments.footholds_settings import CourseInfeasibleError, ScheduleSettings
from pinhop.feasibility.evaluation import (
    Candidate,
    Evaluation,
    candidate_columns,
    evaluator_for,
)
from pinhop.model.robot import Robot
from pinhop.planning.flight import HopObjective
from pinhop.sim.surfaces import SurfaceTerrain

#: Rounding of lambda and delta for the cached speed bands [m].
BAND_GRID = 0.005

_BANDS: dict[tuple, dict[float, Evaluation]] = {}


def _evaluate_many(robot: Robot, candidates: list[Candidate]) -> list[Evaluation]:
    evaluator = evaluator_for(robot)
    out = evaluator.evaluate_columns(candidate_columns(candidates, robot.params.gravity))
    n = len(candidates)
    return [Evaluation.from_row({k: v[i] for k, v in out.items()}) for i in range(n)]


def speed_band(
    robot: Robot, step_length: float, step_height: float, settings: ScheduleSettings
) -> dict[float, Evaluation]:
    """Steady-state evaluation of each speed of ``settings.velocities`` for (lambda, delta).

    Both are rounded to :data:`BAND_GRID` (cached): a prefilter, every chosen hop is then
    checked exactly.
    """
    lam = round(step_length / BAND_GRID) * BAND_GRID
    delta = round(step_height / BAND_GRID) * BAND_GRID
    key = (id(robot), lam, delta, settings.velocities, settings.takeoff, settings.touchdown)
    band = _BANDS.get(key)
    if band is None:
        candidates = [
            Candidate(HopObjective(nu, lam, delta), settings.takeoff, settings.touchdown)
            for nu in settings.velocities
        ]
        band = dict(zip(settings.velocities, _evaluate_many(robot, candidates), strict=True))
        if len(_BANDS) > 20000:
            _BANDS.clear()
        _BANDS[key] = band
    return band


def _feasible_speeds(band: dict[float, Evaluation], settings: ScheduleSettings) -> list[float]:
    return [
        nu for nu, e in band.items() if e.feasible and e.binding.margin >= settings.band_margin
    ]


def _foot(robot: Robot) -> tuple[float, float]:
    return robot.params.toe_length, robot.params.heel_length


def foothold_margin(terrain: SurfaceTerrain, x: float, toe: float, heel: float) -> float:
    """Distance of the foot's ends to the edges of the surface under the ankle [m].

    Negative: the foot overhangs; -inf over a gap.
    """
    k = terrain.surface_at(x)
    if k is None:
        return -math.inf
    s = terrain.surfaces[k]
    return min(x - heel - s.x0, s.x1 - toe - x)


def check_footholds(
    terrain: SurfaceTerrain, xs: Sequence[float], robot: Robot, edge_margin: float = 0.0
) -> list[tuple[float, float]]:
    """Validate explicit footholds: each on a surface with the whole foot on it.

    Raises:
        CourseInfeasibleError: A foothold over a gap, or a foot longer than its stone part.
    """
    toe, heel = _foot(robot)
    out = []
    for k, x in enumerate(xs):
        if not (isinstance(x, int | float) and math.isfinite(x)):
            raise CourseInfeasibleError(
                f"foothold {k} must be a finite x [m], got {x!r}", k, "foothold"
            )
        surface = terrain.surface_at(float(x))
        if surface is None:
            raise CourseInfeasibleError(
                f"foothold {k} at x = {x:.3f} m is over a gap (no ground there)", max(k - 1, 0),
                "foothold",
            )
        s = terrain.surfaces[surface]
        if s.length < toe + heel + 2 * edge_margin:
            raise CourseInfeasibleError(
                f"foothold {k}: the foot ({toe + heel:.3f} m, heel {heel} + toe {toe}) is longer "
                f"than surface {s.label} ({s.length:.3f} m) it must stand on",
                max(k - 1, 0), "foothold",
            )
        margin = foothold_margin(terrain, float(x), toe, heel)
        if margin < edge_margin:
            raise CourseInfeasibleError(
                f"foothold {k} at x = {x:.3f} m: the foot overhangs surface {s.label} by "
                f"{-margin:.3f} m (toe and heel must both stand on it)", max(k - 1, 0),
                "foothold",
            )
        out.append((float(x), terrain.height(float(x))))
    return out


def _candidates(
    terrain: SurfaceTerrain, toe: float, heel: float, settings: ScheduleSettings
) -> list[tuple[float, float, int, float]]:
    found = []
    for k, s in enumerate(terrain.surfaces):
        a = s.x0 + heel + settings.edge_margin
        b = s.x1 - toe - settings.edge_margin
        if b < a:
            continue
        n = int(math.floor((b - a) / settings.grid)) + 1
        xs = set(np.linspace(a, b, n).tolist()) if n > 1 else set()
        xs.add(0.5 * (a + b))
        for x in sorted(xs):
            found.append((x, s.height(x), k, foothold_margin(terrain, x, toe, heel)))
    return found


def _highest_between(terrain: SurfaceTerrain, x_a: float, x_b: float) -> float:
    top = -math.inf
    for s in terrain.surfaces:
        lo, hi = max(s.x0, x_a), min(s.x1, x_b)
        if hi > lo:
            top = max(top, s.height(lo), s.height(hi))
    return top
