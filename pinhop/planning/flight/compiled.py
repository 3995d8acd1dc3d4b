"""Flight plans for the compiled kernels (``pinhop/native/src/tables.cpp``): their layouts.

The robot vector (:func:`robot_vector`) and the flight vector (:func:`flight_vector`) are what
the kernels read: the controller's tables (:mod:`pinhop.control.tables`), the plan's
take-off state (:func:`takeoff_angles`, behind :meth:`FlightPlan.takeoff_state_q_v_a`) and
its foot heights (:func:`foot_heights`, the controller's landing dip). Each caller keeps its
Python evaluation as the reference and the fallback.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Protocol

import numpy as np

from pinhop.errors import ConfigurationError
from pinhop.model.analytic import momentum_constants
from pinhop.model.coordinates import Shape
from pinhop.model.robot import RobotParameters
from pinhop.native import tables as native
from pinhop.planning.flight.grids import (
    DENSE_NODES,
    DENSE_WEIGHTS,
    PIECE_UNIT_NODES,
    PIECE_UNIT_WEIGHTS,
)
from pinhop.planning.flight.inputs import HopObjective
from pinhop.planning.polynomials import QuinticPolynomial


class FlightPlan(Protocol):
    """What the kernels read of a :class:`~pinhop.planning.flight.FlightPlan`.

    (A protocol: the plan's module calls this one, so this one does not import it.)
    """

    theta12_polynomial: QuinticPolynomial
    theta23_polynomial: QuinticPolynomial
    K12: float
    K23: float
    T_fl: float
    t_star: float
    mu_G: float
    takeoff_shape: Shape
    objective: HopObjective
    Ydot_G_to: float
    cog_takeoff: tuple[float, float]
    params: RobotParameters

_PIECE_RULE = tuple(float(x) for x in (*PIECE_UNIT_NODES, *PIECE_UNIT_WEIGHTS))
if len(_PIECE_RULE) != 6:
    raise ImportError("the compiled flight table integrates eq. (16) with 3 nodes per piece")
#: FlightPlan.theta3's rule (nodes, then weights), for the kernels.
_DENSE_RULE = np.concatenate((DENSE_NODES, DENSE_WEIGHTS))
_DENSE_RULE.flags.writeable = False


@lru_cache(maxsize=32)
def robot_vector(params: RobotParameters) -> np.ndarray:
    """``params`` in the kernels' robot layout (read-only; cached per parameter set)."""
    k = momentum_constants(params)
    values = [x for link in params.links
              for x in (link.length, link.mass, link.inertia, link.com_ratio)]
    values += [params.gravity, params.cog_lever_a, params.cog_lever_b, params.cog_lever_c,
               k.d1, k.d2, k.d3, k.e12, k.e13, k.e23]
    out = np.array(values, dtype=float)
    out.flags.writeable = False
    return out


#: (id, id) -> (plan parameters, dynamics parameters, their two robot vectors). Found by
#: identity (each entry holds its keys alive, so an id is not reused while cached): hashing
#: a RobotParameters costs more than a compiled call's Python side.
_PAIRS: dict[tuple[int, int], tuple[RobotParameters, RobotParameters, np.ndarray]] = {}


def robot_pair(plan_params: RobotParameters, params: RobotParameters) -> np.ndarray:
    """The robot vectors of ``plan_params`` and ``params``, one after the other (read-only)."""
    entry = _PAIRS.get((id(plan_params), id(params)))
    if entry is not None and entry[0] is plan_params and entry[1] is params:
        return entry[2]
    if len(_PAIRS) >= 32:
        _PAIRS.clear()
    out = np.concatenate((robot_vector(plan_params), robot_vector(params)))
    out.flags.writeable = False
    _PAIRS[(id(plan_params), id(params))] = (plan_params, params, out)
    return out


def flight_vector(plan: FlightPlan) -> tuple[float, ...]:
    """``plan`` in the kernels' flight layout."""
    knee, hip = plan.theta12_polynomial, plan.theta23_polynomial
    if knee.duration != hip.duration:
        raise ConfigurationError("a flight plan's knee and hip quintics must share a duration")
    return (
        knee.duration, *knee.coefficients, *hip.coefficients, plan.K12, plan.K23,
        plan.T_fl, plan.t_star, plan.mu_G, plan.takeoff_shape.theta3,
        plan.objective.velocity, plan.Ydot_G_to, *plan.cog_takeoff,
        *_PIECE_RULE,
    )


def takeoff_angles(plan: FlightPlan) -> tuple[float, ...] | None:
    """The take-off's (z12, z12dot, z12ddot, z23, ..., theta3, ...), or None if not built.

    The same bits as the plan's Python evaluators (tests/control/test_tables.py).
    """
    return native.takeoff_angles(robot_pair(plan.params, plan.params), flight_vector(plan))


def foot_heights(plan: FlightPlan, start: float, n: int) -> np.ndarray | None:
    """The foot heights on ``numpy.linspace(start, T_fl, n)``, or None if not built.

    ``plan.sample_grid(times, orders=(), foot=(0,)).foot[0][1]`` on that grid, to round-off
    (tests/control/test_tables.py).
    """
    return native.foot_heights(robot_pair(plan.params, plan.params), flight_vector(plan),
                               _DENSE_RULE, start, plan.T_fl, n)
