"""The flight planner of section 3.2.3: from objective locomotion parameters to joint trajectories.

One concept per module:

* :mod:`~pinhop.planning.flight.inputs`: :class:`HopObjective`, :class:`FootMotion`,
  :class:`KickFactors`, :class:`Clearance`, :class:`FlightSettings` and their option enums;
* :mod:`~pinhop.planning.flight.grids`: the quadrature and check grids (built once);
* :mod:`~pinhop.planning.flight.planner`: :class:`FlightPlanner`, the plan in named steps
  (the boundary systems (7)-(9) and (4)-(6), the quintics, the pull-up, eq. (17), the
  theta3dot_td iteration, the check of the final plan);
* :mod:`~pinhop.planning.flight.flight_plan`: :class:`FlightPlan`, the result, evaluated at
  any time; :mod:`~pinhop.planning.flight.outputs`: its small records;
* :mod:`~pinhop.planning.flight.joint_limits`: :class:`JointLimits` from the URDF;
* :mod:`~pinhop.planning.flight.cache`: :func:`plan_flight` and one planner per robot;
* :mod:`~pinhop.planning.flight.paper`: section 4.1's objectives and shapes.

Every public name is importable from ``pinhop.planning.flight`` as before the split.
"""

from pinhop.planning.flight.cache import plan_flight, planner_for
from pinhop.planning.flight.flight_plan import FlightPlan
from pinhop.planning.flight.grids import CHECK_POINTS, QUADRATURE_NODES, STAR_NODES
from pinhop.planning.flight.inputs import (
    Clearance,
    ClearanceTime,
    FlightSettings,
    FootMotion,
    HopObjective,
    KickFactors,
    Update,
    Zeta3Star,
)
from pinhop.planning.flight.joint_limits import JointLimits
from pinhop.planning.flight.outputs import FlightBoundary, FlightPass, FlightSamples
from pinhop.planning.flight.paper import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN
from pinhop.planning.flight.planner import FlightPlanner

__all__ = [
    "CHECK_POINTS",
    "PAPER_OBJECTIVE",
    "PAPER_TAKEOFF",
    "PAPER_TOUCHDOWN",
    "QUADRATURE_NODES",
    "STAR_NODES",
    "Clearance",
    "ClearanceTime",
    "FlightBoundary",
    "FlightPass",
    "FlightPlan",
    "FlightPlanner",
    "FlightSamples",
    "FlightSettings",
    "FootMotion",
    "HopObjective",
    "JointLimits",
    "KickFactors",
    "Update",
    "Zeta3Star",
    "plan_flight",
    "planner_for",
]
