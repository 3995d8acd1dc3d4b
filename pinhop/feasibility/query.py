"""Queries on a feasibility table, as the controller asks them.

Given requested objectives (nu, lambda, delta), :meth:`FeasibilityQuery.best` returns the
take-off and touch-down shapes of the feasible steady-state entry with the largest margin
among the entries near the request, or raises :class:`NoFeasibleHopError` naming the
nearest feasible objectives. "Near" is a normalised distance
``sqrt(sum(((x - x_request) / scale)^2))`` over (nu, lambda, delta) of at most ``radius``;
the scales default to the table's grid steps on those axes (or 0.1 m/s, 0.05 m, 0.02 m).

:class:`ShapeSelector` plugs a query into :class:`~pinhop.control.hopping.HoppingController`
(``shape_selector=``): each hop flies the shapes chosen for its objectives. The table's
entries are steady-state hops (the stance before each comes from a hop with the same
shapes), so the selector keeps the previous hop's shapes whenever they are feasible near
the new request, and changes them only when they are not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.feasibility.guard import check_hop
from pinhop.feasibility.table import FeasibilityTable
from pinhop.model.coordinates import Shape
from pinhop.model.robot import STANDARD_GRAVITY, Robot
from pinhop.planning.flight import Clearance, FootMotion, HopObjective
from pinhop.planning.sequence import HopSpec

_OBJECTIVES = ("velocity", "step_length", "step_height")
_DEFAULT_SCALES = (0.1, 0.05, 0.02)
_SHAPES = tuple(f"{w}_theta{j}" for w in ("takeoff", "touchdown") for j in ("12", "23", "3"))


class NoFeasibleHopError(InfeasibleHopError):
    """No feasible entry of the table is near the requested objectives.

    Attributes:
        request: The requested objectives.
        nearest: The nearest feasible objectives in the table (None if it has none).
        distance: Their normalised distance from the request.
    """

    def __init__(
        self, request: HopObjective, nearest: HopObjective | None, distance: float, radius: float
    ) -> None:
        self.request, self.nearest, self.distance = request, nearest, distance
        asked = (f"nu = {request.velocity:g} m/s, lambda = {request.step_length:g} m, "
                 f"delta = {request.step_height:g} m")
        if nearest is None:
            text = f"none feasible near this request ({asked}): the table has no feasible entry"
        else:
            text = (
                f"none feasible near this request ({asked}, radius {radius:g}); nearest "
                f"feasible: nu = {nearest.velocity:.4g} m/s, lambda = {nearest.step_length:.4g}"
                f" m, delta = {nearest.step_height:.4g} m (distance {distance:.3g})"
            )
        super().__init__(text)


@dataclass(frozen=True)
class ShapeChoice:
    """The answer to a query.

    Attributes:
        takeoff: Take-off shape.
        touchdown: Touch-down shape.
        margin: The entry's smallest normalised margin.
        binding: The entry's tightest constraint.
        objective: The entry's objectives (the table's grid point).
        distance: Its normalised distance from the request.
        row: Its row in the table.
    """

    takeoff: Shape
    touchdown: Shape
    margin: float
    binding: str
    objective: HopObjective
    distance: float
    row: int


class FeasibilityQuery:
    """Answers "which shapes for these objectives" from a table.

    Args:
        table: The table (or its path).
        radius: Largest normalised distance of an entry from a request.
        scales: (nu, lambda, delta) scales of the distance; None: the grid steps.
        foot_motion: Only entries with this touch-down foot motion (None: section 4.1's).
        clearance: Only entries with this clearance target (None: the default, 5 cm at
            T_fl/2).
    """

    def __init__(
        self,
        table: FeasibilityTable | str,
        radius: float = 1.0,
        scales: tuple[float, float, float] | None = None,
        foot_motion: FootMotion | None = None,
        clearance: Clearance | None = None,
    ) -> None:
        if not isinstance(table, FeasibilityTable):
            table = FeasibilityTable.read(table)
        if not (math.isfinite(radius) and radius > 0.0):
            raise ConfigurationError(f"query radius must be positive, got {radius}")
        self.table, self.radius = table, radius
        self.scales = np.array(scales if scales is not None else self._grid_scales(table))
        if self.scales.shape != (3,) or not np.all(self.scales > 0.0):
            raise ConfigurationError(f"query scales must be 3 positive numbers, got {scales}")
        # FootMotion() means -2 g of the robot; the table's default rows used standard gravity
        motion = (foot_motion if foot_motion is not None else FootMotion()).resolved(
            STANDARD_GRAVITY
        )
        clear = clearance if clearance is not None else Clearance()
        frac = 0.5 if clear.time in (None, "midpoint") else clear.time
        if isinstance(frac, str):
            raise ConfigurationError("the query takes t* as a fraction of T_fl (or midpoint)")
        wanted = {
            "foot_xdot": motion.xdot, "foot_ydot": motion.ydot, "foot_xddot": motion.xddot,
            "foot_yddot": motion.yddot, "clearance_height": clear.foot_height,
            "clearance_time": frac,
        }
        t = table
        keep = np.isnan(t["previous_velocity"])  # steady-state entries
        for name, value in wanted.items():
            keep &= np.abs(t[name] - value) <= 1e-9 * max(1.0, abs(value))
        if not keep.any():
            raise ConfigurationError(
                "the feasibility table has no steady-state entry with this foot motion and "
                "clearance; build it with the settings the controller flies"
            )
        self._rows = np.flatnonzero(keep)
        self._obj = np.stack([t[name][self._rows] for name in _OBJECTIVES], 1)
        self._feasible = t["feasible"][self._rows].astype(bool)
        self._margin = t["min_margin"][self._rows]
        self._shapes = np.stack([t[name][self._rows] for name in _SHAPES], 1)

    @staticmethod
    def _grid_scales(table: FeasibilityTable) -> tuple[float, float, float]:
        axes = {a["name"]: a for a in table.metadata.get("sweep", {}).get("axes", [])}
        out = []
        for name, default in zip(_OBJECTIVES, _DEFAULT_SCALES, strict=True):
            values = sorted(set(axes.get(name, {}).get("values", [])))
            step = min(np.diff(values)) if len(values) > 1 else default
            out.append(float(step))
        return (out[0], out[1], out[2])

    def _distance(self, objective: HopObjective) -> np.ndarray:
        req = np.array([objective.velocity, objective.step_length, objective.step_height])
        return np.sqrt((((self._obj - req) / self.scales) ** 2).sum(1))

    def nearest_feasible(self, objective: HopObjective) -> tuple[HopObjective | None, float]:
        """The feasible objectives nearest to ``objective`` and their distance."""
        dist = np.where(self._feasible, self._distance(objective), np.inf)
        k = int(np.argmin(dist))
        if not np.isfinite(dist[k]):
            return None, math.inf
        return HopObjective(*(float(x) for x in self._obj[k])), float(dist[k])

    def ranked(
        self, objective: HopObjective, prefer: tuple[Shape, Shape] | None = None
    ) -> list[ShapeChoice]:
        """The feasible entries near ``objective``, largest margin first (nearest on ties).

        Args:
            objective: The requested objectives.
            prefer: Shapes to keep: if feasible entries near the request have them, only
                those are returned.

        Raises:
            NoFeasibleHopError: No feasible entry within the radius.
        """
        dist = self._distance(objective)
        near = self._feasible & (dist <= self.radius)
        if prefer is not None and near.any():
            want = np.array([prefer[0].theta12, prefer[0].theta23, prefer[0].theta3,
                             prefer[1].theta12, prefer[1].theta23, prefer[1].theta3])
            same = near & np.all(np.abs(self._shapes - want) <= 1e-9, axis=1)
            if same.any():
                near = same
        if not near.any():
            nearest, d = self.nearest_feasible(objective)
            raise NoFeasibleHopError(objective, nearest, d, self.radius)
        candidates = np.flatnonzero(near)
        order = candidates[np.lexsort((dist[candidates], -self._margin[candidates]))]
        out = []
        for k in order:
            row = int(self._rows[k])
            s = self._shapes[k]
            out.append(ShapeChoice(
                takeoff=Shape(float(s[0]), float(s[1]), float(s[2])),
                touchdown=Shape(float(s[3]), float(s[4]), float(s[5])),
                margin=float(self._margin[k]),
                binding=str(self.table["binding"][row]),
                objective=HopObjective(*(float(x) for x in self._obj[k])),
                distance=float(dist[k]),
                row=row,
            ))
        return out

    def best(
        self, objective: HopObjective, prefer: tuple[Shape, Shape] | None = None
    ) -> ShapeChoice:
        """The feasible shapes with the largest margin near ``objective`` (see :meth:`ranked`).

        Raises:
            NoFeasibleHopError: No feasible entry within the radius.
        """
        return self.ranked(objective, prefer)[0]


class ShapeSelector:
    """Chooses each hop's shapes from a feasibility table (``HoppingController(shape_selector=)``).

    A table entry is feasible at its own grid point; the request may lie between grid
    points. With ``verify`` (the default) the selector evaluates the chosen shapes at the
    requested objectives (about 1 ms) and takes the next entry until one is feasible there.

    Args:
        query: The query (or a table / path, queried with the defaults).
        keep_shapes: Keep the previous hop's shapes while they are feasible near the request.
        verify: Check the choice at the exact request (with the robot's limits).
        robot: The robot for the check (default :func:`~pinhop.model.robot.load_robot`).
        tries: Most entries tried per hop.
    """

    def __init__(
        self,
        query: FeasibilityQuery | FeasibilityTable | str,
        keep_shapes: bool = True,
        verify: bool = True,
        robot: Robot | None = None,
        tries: int = 8,
    ) -> None:
        self.query = query if isinstance(query, FeasibilityQuery) else FeasibilityQuery(query)
        self.keep_shapes, self.verify, self.robot, self.tries = keep_shapes, verify, robot, tries
        self.choices: dict[int, ShapeChoice] = {}

    def __call__(self, k: int, spec: HopSpec, previous: HopSpec | None) -> HopSpec:
        """The spec of hop ``k`` with the chosen shapes.

        Raises:
            NoFeasibleHopError: No entry near the request (or none verified feasible).
        """
        attempts: list[list[ShapeChoice]] = []
        if self.keep_shapes and previous is not None:
            try:
                attempts.append(self.query.ranked(
                    spec.objective, (previous.takeoff, previous.touchdown)
                ))
            except NoFeasibleHopError:
                pass
        attempts.append(self.query.ranked(spec.objective))
        tried = 0
        for ranked in attempts:
            for choice in ranked:
                chosen = replace(spec, takeoff=choice.takeoff, touchdown=choice.touchdown)
                if not self.verify:
                    self.choices[k] = choice
                    return chosen
                if tried >= self.tries:
                    break
                tried += 1
                if check_hop(self.robot or _default_robot(), chosen, previous).feasible:
                    self.choices[k] = choice
                    return chosen
        nearest, d = self.query.nearest_feasible(spec.objective)
        raise NoFeasibleHopError(spec.objective, nearest, d, self.query.radius)


def _default_robot() -> Robot:
    from pinhop.feasibility.evaluation import evaluator_for

    return evaluator_for(None).robot
