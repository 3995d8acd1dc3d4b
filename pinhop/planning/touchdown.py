"""The touch-down pipeline: impact -> held torques -> eq. (28) -> stance (sections 3.3-3.4).

One function, :func:`plan_touchdown`, used by the hop sequencer (on the planned touch-down
state) and by the hopping controller (on the measured one, the foot put on its foothold):

1. the impact (section 3.3) gives the post-impact velocity;
2. the torques are held at their touch-down values (the flight's last inverse dynamics, plus
   the chosen ankle torque), which with the foot fixed gives the post-impact accelerations
   (docs/ERRATA.md, "Initial stance accelerations");
3. eq. (28) gives the stance time from the COG positions at touch-down and at the next
   take-off and the two flights' velocities;
4. the stance quintics join the post-impact state to the next flight's take-off state.

Steps 1-3's numbers (the Newton-Euler impact, the foot-fixed accelerations, eq. (28)'s COG
abscissas) come from one compiled call when the kernels are built
(:func:`pinhop.planning.touchdown_kernels.touchdown`); otherwise, for another impact model
or a robot that is not the paper's chain, from the Python functions, which stay the
reference (they agree to round-off, tests/planning/test_touchdown_kernels.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.model.coordinates import check_configuration, q_to_paper
from pinhop.model.robot import Robot, RobotParameters
from pinhop.planning import touchdown_kernels
from pinhop.planning.flight import FlightPlan
from pinhop.planning.impact import (
    ImpactMethod,
    ImpactResult,
    impact_of_checked,
    newton_euler_result,
    touchdown_torques,
)
from pinhop.planning.stance import (
    StancePlan,
    checked_generalized_force,
    foot_fixed_dynamics,
    planned_stance,
    stance_time,
)


@dataclass(frozen=True)
class Touchdown:
    """What happens at one touch-down and the stance that follows it.

    Attributes:
        impact: The impact (post-impact velocity, percussions).
        held_torques: Generalized forces held at impact ``(0, 0, tau_A, knee, hip)`` [N m].
        post_impact_acceleration: Pinocchio acceleration right after impact.
        stance_time: T_st from eq. (28) [s]; ``None`` without a next flight.
        stance: Stance to the next flight's take-off; ``None`` without a next flight.
    """

    impact: ImpactResult
    held_torques: np.ndarray
    post_impact_acceleration: np.ndarray
    stance_time: float | None
    stance: StancePlan | None


def cog_x(params: RobotParameters, q: np.ndarray) -> float:
    """X_G of a Pinocchio configuration, eq. (1) [m]."""
    pose = q_to_paper(q)
    # cog_position's X_G in math on floats (its numpy on scalars costs more than the sum)
    theta2 = pose.theta3 - pose.theta23
    theta1 = theta2 - pose.theta12
    offset = (
        params.cog_lever_a * math.cos(theta1)
        + params.cog_lever_b * math.cos(theta2)
        + params.cog_lever_c * math.cos(pose.theta3)
    )
    return pose.x_foot + offset


def plan_touchdown(
    robot: Robot,
    q: np.ndarray,
    v: np.ndarray,
    flight: FlightPlan,
    next_flight: FlightPlan | None = None,
    *,
    impact_method: ImpactMethod | str = ImpactMethod.NEWTON_EULER,
    ankle_torque: float = 0.0,
    require_compression: bool = True,
    held_torques: np.ndarray | None = None,
    cog_speed: float | None = None,
) -> Touchdown:
    """Impact, held torques, post-impact accelerations and the stance to ``next_flight``.

    Args:
        robot: The robot.
        q: Configuration at touch-down, the foot on its foothold.
        v: Velocity just before the impact.
        flight: The flight that ends here (its touch-down state gives the held torques).
        next_flight: The flight the stance leads to; ``None``: no stance (the last hop).
        impact_method: The impact model.
        ankle_torque: Ankle torque held after impact [N m] (the ankle is idle in flight).
        require_compression: Raise :class:`~pinhop.errors.ContactError` unless the ground
            pushes (P_F^y > 0).
        held_torques: The held generalized forces if the caller has them already (a
            controller's last flight feed-forward, the same inverse dynamics); ``None``:
            computed from ``flight``'s touch-down state and ``ankle_torque``.
        cog_speed: Xdot_G of the flight that ended, for eq. (28) [m/s]; ``None``: its
            planned velocity (the paper). A controller passes the measured speed when the
            flight went wrong (a wrong model, a push).

    Returns:
        The :class:`Touchdown`.

    Raises:
        ConfigurationError: A malformed or non-finite state, impact method or held torques
            (checked first).
        InfeasibleHopError: T_st <= 0 or the stance cannot reach the next take-off.
        ContactError: ``require_compression`` and the ground would have to pull.
    """
    # the inputs are checked here once; the steps below trust them and each other's results
    method = ImpactMethod.parse(impact_method, "impact method")
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    check_configuration(robot, q, v)
    if held_torques is None:
        held_torques = touchdown_torques(robot, *flight.touchdown_state_q_v_a(), ankle_torque)
    else:
        held_torques = checked_generalized_force(robot, held_torques)
    takeoff = None if next_flight is None else next_flight.takeoff_state_q_v_a()
    compiled = (
        touchdown_kernels.touchdown(robot, q, v, held_torques, q if takeoff is None else takeoff[0])
        if method == ImpactMethod.NEWTON_EULER
        else None
    )
    if compiled is None:  # the Python path (the reference of the compiled one)
        impact = impact_of_checked(robot, q, v, method, require_compression)
        a_plus, _ = foot_fixed_dynamics(robot, q, impact.v_plus, held_torques)
    else:  # the same steps in one compiled call
        x, before, after, a_plus, x_cog, x_cog_takeoff = compiled
        impact = newton_euler_result(robot, q, v, x, (before, after), require_compression)
    if takeoff is None or next_flight is None:
        return Touchdown(impact, held_torques, a_plus, None, None)
    if compiled is None:
        params = robot.params
        x_cog, x_cog_takeoff = cog_x(params, q), cog_x(params, takeoff[0])
    duration = stance_time(  # eq. (28)
        x_cog,
        x_cog_takeoff,
        flight.objective.velocity if cog_speed is None else cog_speed,
        next_flight.objective.velocity,
    )
    stance = planned_stance(robot, (q, impact.v_plus, a_plus), takeoff, duration)
    return Touchdown(impact, held_torques, a_plus, duration, stance)
