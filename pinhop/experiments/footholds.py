"""Footholds chosen for the user: from a terrain and a goal to a sequence of feasible hops.

:func:`schedule_hops` takes a :class:`~pinhop.sim.surfaces.SurfaceTerrain`, a start, a goal
("cross to x = ...") and a nominal speed, and returns a :class:`HopSchedule`:

1. **Footholds.** Every surface offers footholds where the whole foot (heel ``l_F2``
   behind the ankle, toe ``l_F1`` ahead) stands on it with at least ``edge_margin`` to its
   ends, on a 1 cm grid (a stone's centre, where its margin is largest, always among them).
   A shortest path over (foothold, speed) states (a hop costs 1, plus its distance from the
   nominal step length, plus the lack of margin to the stone's edges, capped at
   ``margin_cap``, plus its speed's distance from the nominal) picks the footholds from the
   start to the first foothold at or beyond the goal. A hop is an edge only if its step
   length is within ``step_range``, its height within ``max_step_height``, nothing between
   its footholds stands higher than both, its speed is one of ``velocities`` that makes it
   feasible in steady state (the feasibility evaluation of :mod:`pinhop.feasibility`,
   batched, cached per 5 mm of lambda and delta) and differs from the previous hop's by at
   most ``max_velocity_change``. So long flat parts get as many hops as they need (a step
   split), and a stone too far for one hop is refused.
2. **Speeds, checked exactly.** Along that path each hop's nu is chosen again from its
   feasible speeds (a Viterbi pass, as close to the nominal as the bounded change allows),
   and every hop is checked exactly with the previous hop's objectives (the stance between
   them) and with its step length ``robustness`` shorter and longer (the controller re-aims
   each hop from where the foot really landed). A pair of speeds refused there is struck
   out; when a hop fails at every pair, the path is searched again without that hop's
   footholds (another place on the stone, another stone). Where no schedule keeps the
   ``robustness`` margin, it is chosen without it, and the notes say so.
3. Where the request cannot be met it **adapts and says so** (``HopSchedule.notes``: a
   speed changed from the nominal, more hops than the nominal step length would need,
   footholds moved, the margin dropped), or **refuses** with :class:`CourseInfeasibleError`,
   naming the hop and the constraint.

Explicit footholds (``footholds=``) skip step 1; they are validated (on a surface, the
whole foot on it) and go through step 2.

The parts live in their own modules, all re-exported here: the settings, schedule and error
(:mod:`~pinhop.experiments.footholds_settings`), the foothold candidates, margins and speed
bands (:mod:`~pinhop.experiments.footholds_candidates`), the graph search for the path
(:mod:`~pinhop.experiments.footholds_path`) and the Viterbi speed assignment with its exact
checks (:mod:`~pinhop.experiments.footholds_speeds`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

from pinhop.experiments.footholds_candidates import _BANDS as _BANDS
from pinhop.experiments.footholds_candidates import (
    BAND_GRID,
    check_footholds,
    foothold_margin,
    speed_band,
)
from pinhop.experiments.footholds_candidates import _candidates as _candidates
from pinhop.experiments.footholds_candidates import _evaluate_many as _evaluate_many
from pinhop.experiments.footholds_candidates import _feasible_speeds as _feasible_speeds
from pinhop.experiments.footholds_candidates import _foot as _foot
from pinhop.experiments.footholds_candidates import _highest_between as _highest_between
from pinhop.experiments.footholds_path import _edge as _edge
from pinhop.experiments.footholds_path import _path as _path
from pinhop.experiments.footholds_settings import (
    DEFAULT_VELOCITIES,
    CourseInfeasibleError,
    HopSchedule,
    ScheduleSettings,
)
from pinhop.experiments.footholds_speeds import _EXACT as _EXACT
from pinhop.experiments.footholds_speeds import (
    MAX_PAIRS,
    landing_motion,
)
from pinhop.experiments.footholds_speeds import _choose_speeds as _choose_speeds
from pinhop.experiments.footholds_speeds import _exact as _exact
from pinhop.experiments.footholds_speeds import _first_jump as _first_jump
from pinhop.experiments.footholds_speeds import _speeds_for as _speeds_for
from pinhop.model.robot import Robot
from pinhop.sim.surfaces import SurfaceTerrain


def schedule_hops(
    robot: Robot,
    terrain: SurfaceTerrain,
    goal_x: float,
    velocity: float = 1.0,
    start_x: float | None = None,
    footholds: Sequence[float] | None = None,
    settings: ScheduleSettings | None = None,
) -> HopSchedule:
    """Choose footholds, objectives and shapes so every hop is feasible (module docstring).

    Args:
        robot: The robot.
        terrain: The terrain.
        goal_x: Cross to this abscissa [m] (the last foothold is at or beyond it).
        velocity: Nominal forward speed [m/s].
        start_x: Ankle abscissa at the first take-off [m] (default: on the first surface,
            0.1 m into its admissible part, or its centre when shorter).
        footholds: Explicit foothold abscissae, the start first [m] (then ``start_x`` and
            ``goal_x`` are not used to place them).
        settings: How to choose.

    Returns:
        The schedule.

    Raises:
        CourseInfeasibleError: No sequence of feasible hops crosses; the message names the
            hop and the constraint.
    """
    settings = settings if settings is not None else ScheduleSettings()
    toe, heel = _foot(robot)
    notes: list[str] = []
    if footholds is not None:
        if len(footholds) < 2:
            raise CourseInfeasibleError("explicit footholds need the start and at least one more",
                                        0, "foothold")
        points = check_footholds(terrain, list(footholds), robot, 0.0)
        path = [(x, y, foothold_margin(terrain, x, toe, heel)) for x, y in points]
        for k in range(len(path) - 1):
            lam = path[k + 1][0] - path[k][0]
            if lam <= 0.0:
                raise CourseInfeasibleError(
                    f"hop {k}: foothold {k + 1} (x = {path[k + 1][0]:.3f} m) is not ahead of "
                    f"foothold {k}", k, "step_length",
                )
    else:
        path = None
        if start_x is None:
            first = terrain.surfaces[0]
            a, b = first.x0 + heel + settings.edge_margin, first.x1 - toe - settings.edge_margin
            start_x = 0.5 * (a + b) if b - a < 0.2 else a + 0.1
    try:
        return _schedule(robot, terrain, goal_x, velocity, start_x, footholds, settings,
                         path, list(notes))
    except CourseInfeasibleError:
        if settings.robustness == 0.0:
            raise
    # without the margin either side of each step length: the hops are re-aimed from where
    # the foot lands, so a hop may come closer to its limits (the guard still checks it)
    relaxed = dataclasses.replace(settings, robustness=0.0)
    notes.append(f"no schedule with every step length feasible +-{1e3 * settings.robustness:.0f}"
                 " mm: chosen without that margin")
    return _schedule(robot, terrain, goal_x, velocity, start_x, footholds, relaxed, path, notes)


def _schedule(
    robot: Robot,
    terrain: SurfaceTerrain,
    goal_x: float,
    velocity: float,
    start_x: float | None,
    footholds: Sequence[float] | None,
    settings: ScheduleSettings,
    path: list[tuple[float, float, float]] | None,
    notes: list[str],
) -> HopSchedule:
    """:func:`schedule_hops` after its validation (``path`` given for explicit footholds)."""
    attempts = 0
    banned: set[tuple[float, float]] = set()
    memo: dict = {}
    last_exc: CourseInfeasibleError | None = None
    while True:
        if footholds is None:
            try:
                path = _path(robot, terrain, float(start_x), float(goal_x), velocity, settings,
                             banned, memo)
            except CourseInfeasibleError:
                if last_exc is not None:  # the other footholds ran out: say what failed first
                    raise last_exc from None
                raise
        try:
            assert path is not None
            hops, speeds, evaluations = _speeds_for(robot, terrain, path, velocity, settings)
            break
        except CourseInfeasibleError as exc:
            attempts += 1
            last_exc = last_exc or exc
            if footholds is not None or attempts > 60 or exc.hop_index >= len(path) - 1:
                raise
            # land hop k elsewhere (another place on its stone, or another stone)
            k = exc.hop_index
            banned.add((round(path[k][0], 6), round(path[k + 1][0], 6)))
    if footholds is None:
        nominal_hops = math.ceil((path[-1][0] - path[0][0]) / settings.step_length - 1e-9)
        if len(path) - 1 > nominal_hops:
            notes.append(
                f"{len(path) - 1} hops instead of the {nominal_hops} the nominal step length "
                f"{settings.step_length:.2f} m would need (the footholds the terrain offers)"
            )
        if attempts:
            notes.append(f"{attempts} foothold sequence(s) rejected by the exact check of the "
                         "stance between hops before this one")
    steps = [h.objective for h in hops]
    for k, nu in enumerate(speeds):
        if abs(nu - velocity) > 1e-9:
            notes.append(
                f"hop {k}: nu = {nu:.2f} m/s instead of {velocity:.2f} (lambda = "
                f"{steps[k].step_length:.3f} m, delta = {steps[k].step_height:+.3f} m)"
            )
    return HopSchedule(
        footholds=tuple((x, y) for x, y, _ in path),
        hops=tuple(hops),
        margins=tuple(m for _, _, m in path),
        evaluations=tuple(evaluations),
        notes=tuple(notes),
    )


__all__ = [
    "BAND_GRID",
    "DEFAULT_VELOCITIES",
    "MAX_PAIRS",
    "CourseInfeasibleError",
    "HopSchedule",
    "ScheduleSettings",
    "check_footholds",
    "foothold_margin",
    "landing_motion",
    "schedule_hops",
    "speed_band",
]
