"""One flight planner per robot, shared; :func:`plan_flight`, the planner's entry point."""

from __future__ import annotations

from functools import lru_cache

from pinhop.model.coordinates import Shape
from pinhop.model.robot import Robot, RobotParameters
from pinhop.planning.flight.flight_plan import FlightPlan
from pinhop.planning.flight.inputs import (
    Clearance,
    FlightSettings,
    FootMotion,
    HopObjective,
    KickFactors,
)
from pinhop.planning.flight.planner import FlightPlanner


@lru_cache(maxsize=32)
def _planner_for_params(params: RobotParameters) -> FlightPlanner:
    return FlightPlanner(params)


def planner_for(robot_or_params: Robot | RobotParameters) -> FlightPlanner:
    """The shared :class:`FlightPlanner` of this robot or parameter set.

    A robot's planner is rebuilt when its parameters change (``robot.params`` follows the
    model's gravity); parameter sets share planners by value.
    """
    if isinstance(robot_or_params, Robot):
        # kept with the robot (derived data, like its parameters): it goes with the robot,
        # so no id() can be reused for another one
        params = robot_or_params.params
        cache = robot_or_params.__dict__
        planner = cache.get("_flight_planner")
        if planner is None or planner.params is not params:
            planner = cache["_flight_planner"] = FlightPlanner(robot_or_params)
        return planner
    if isinstance(robot_or_params, RobotParameters):
        return _planner_for_params(robot_or_params)
    return FlightPlanner(robot_or_params)  # raises the ConfigurationError naming the type


def plan_flight(
    robot_or_params: Robot | RobotParameters,
    objective: HopObjective,
    takeoff: Shape,
    touchdown: Shape,
    foot_motion: FootMotion | KickFactors | None = None,
    clearance: Clearance | None = None,
    settings: FlightSettings | None = None,
    takeoff_foot: tuple[float, float] = (0.0, 0.0),
    theta3dot_td_guess: float | None = None,
) -> FlightPlan:
    """Plan one flight phase (section 3.2.3).

    Args:
        robot_or_params: The robot (joint limits checked against its URDF) or its parameters.
        objective: Velocity, step length and stepping height of the hop.
        takeoff: Shape at take-off (theta12, theta23, theta3) [rad].
        touchdown: Desired shape at touch-down [rad].
        foot_motion: Foot velocity and acceleration at touch-down (world frame), or kick
            factors relative to the COG's; ``None``: section 4.1's (-1 m/s, 0, 0, -2 g).
        clearance: Foot pull-up target; ``None``: 0.05 m above the take-off foot at T_fl / 2.
        settings: Iteration settings; ``None``: secant update to 1e-6 rad.
        takeoff_foot: Foot position (x0, y0) at take-off [m].
        theta3dot_td_guess: Touch-down body rate of the first pass [rad/s]; ``None``: the
            paper's estimate (15). With ``max_passes=1`` it plans for exactly this rate.

    Returns:
        The flight plan.

    Raises:
        InfeasibleHopError: The touch-down COG is not ahead of the take-off COG, a shape or
            the planned trajectory leaves the joint limits or straightens the knee, the
            pull-up has no (knee-preserving) real solution, the secant iteration does not
            converge, or the planned foot goes below the ground by more than the tolerance.
        ConfigurationError: An input has the wrong type or a non-finite value.
    """
    return planner_for(robot_or_params).plan(
        objective, takeoff, touchdown, foot_motion, clearance, settings, takeoff_foot,
        theta3dot_td_guess,
    )
