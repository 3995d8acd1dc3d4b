"""Hop sequencer: flight, impact and stance, hop after hop (sections 3.2-3.4, 4.1-4.2).

Hop k is planned as: flight k from foothold k; the impact at touch-down; stance k from the
post-impact state to the take-off state that flight k+1 requires, on the foothold where the
foot landed. The flight plans do not depend on the stances (the flight planner chooses its
take-off state from the objectives); each stance adapts to join them, so a change of
objectives from one hop to the next (section 4.2) costs nothing special.

Footholds accumulate: foothold k+1 is foothold k plus (lambda_k, delta_k). The next flight
starts where the foot actually landed (which the flight planner reaches up to its theta3
residual, ~1e-7 m); ``PlannedHop.foothold_error`` records the difference from the nominal
foothold, and :class:`InfeasibleHopError` is raised if it exceeds ``FOOTHOLD_TOLERANCE``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.model.coordinates import Shape
from pinhop.model.robot import Robot
from pinhop.planning.flight import (
    Clearance,
    FlightPlan,
    FlightSettings,
    FootMotion,
    HopObjective,
    KickFactors,
    plan_flight,
)
from pinhop.planning.impact import ImpactMethod, ImpactResult
from pinhop.planning.limits import (
    DEFAULT_FRICTION,
    ActuatorLimits,
    LimitReport,
    check_stance_limits,
)
from pinhop.planning.stance import StancePlan
from pinhop.planning.touchdown import plan_touchdown
from pinhop.validation import check_fields

#: Largest tolerated distance between where the foot lands and the nominal foothold [m].
FOOTHOLD_TOLERANCE = 1e-4


@dataclass(frozen=True)
class HopSpec:
    """What one hop must do: objectives and configurations of its flight.

    Attributes:
        objective: Velocity, step length and stepping height of the flight.
        takeoff: Shape at take-off [rad].
        touchdown: Shape at touch-down [rad].
        foot_motion: Touch-down foot velocity/acceleration (or kick factors); ``None``: the
            flight planner's default (section 4.1's).
        clearance: Foot pull-up target; ``None``: the flight planner's default.
    """

    objective: HopObjective
    takeoff: Shape
    touchdown: Shape
    foot_motion: FootMotion | KickFactors | None = None
    clearance: Clearance | None = None

    def __post_init__(self) -> None:
        """Reject fields of the wrong type."""
        check_fields(self)  # pinhop.validation


@dataclass(frozen=True)
class PlannedHop:
    """One planned hop: its flight, the impact that ends it and the stance that follows.

    Attributes:
        index: Position in the sequence (0-based).
        spec: The hop's specification.
        takeoff_foot: Foot position at this hop's take-off [m].
        foothold: Where the foot lands (and stays during the stance) [m].
        foothold_error: Landing point minus nominal foothold (takeoff_foot + (lambda, delta)) [m].
        flight: The flight plan.
        impact: The touch-down impact.
        touchdown_torques: Generalized forces held at impact ``(0, 0, tau_A, knee, hip)`` [N m].
        post_impact_acceleration: Pinocchio acceleration right after impact.
        stance: Stance to the next hop's take-off; ``None`` for the last hop.
        stance_time: T_st from eq. (28) [s]; ``None`` for the last hop.
        limits: Limit checks of the stance (``None`` if not requested or no stance).
    """

    index: int
    spec: HopSpec
    takeoff_foot: tuple[float, float]
    foothold: tuple[float, float]
    foothold_error: tuple[float, float]
    flight: FlightPlan
    impact: ImpactResult
    touchdown_torques: np.ndarray
    post_impact_acceleration: np.ndarray
    stance: StancePlan | None
    stance_time: float | None
    limits: LimitReport | None


def _plan_flights(
    robot: Robot,
    hops: list[HopSpec],
    foot: tuple[float, float],
    settings: FlightSettings | None,
) -> tuple[list[FlightPlan], list, list, list]:
    """Each flight from where the previous one landed: (plans, starts, landings, errors)."""
    flights: list[FlightPlan] = []
    starts: list[tuple[float, float]] = []
    landings: list[tuple[float, float]] = []
    errors: list[tuple[float, float]] = []
    for k, spec in enumerate(hops):
        flight = plan_flight(
            robot,
            spec.objective,
            spec.takeoff,
            spec.touchdown,
            foot_motion=spec.foot_motion,
            clearance=spec.clearance,
            settings=settings,
            takeoff_foot=foot,
        )
        q_td = flight.touchdown_state_q_v_a()[0]
        landing = (float(q_td[0]), float(q_td[1]))
        nominal = (foot[0] + spec.objective.step_length, foot[1] + spec.objective.step_height)
        error = (landing[0] - nominal[0], landing[1] - nominal[1])
        if math.hypot(*error) > FOOTHOLD_TOLERANCE:
            raise InfeasibleHopError(
                f"hop {k}: the planned foot lands at ({landing[0]:.6f}, {landing[1]:.6f}) m, "
                f"{math.hypot(*error):.3g} m from the foothold ({nominal[0]:.6f}, "
                f"{nominal[1]:.6f}) m (tolerance {FOOTHOLD_TOLERANCE:g} m)"
            )
        flights.append(flight)
        starts.append(foot)
        landings.append(landing)
        errors.append(error)
        foot = landing

    return flights, starts, landings, errors


def plan_hops(
    robot: Robot,
    hops: list[HopSpec],
    takeoff_foot: tuple[float, float] = (0.0, 0.0),
    settings: FlightSettings | None = None,
    impact_method: ImpactMethod | str = ImpactMethod.NEWTON_EULER,
    ankle_torque: float = 0.0,
    check_limits: bool = True,
    actuator_limits: ActuatorLimits | None = None,
    friction: float = DEFAULT_FRICTION,
) -> list[PlannedHop]:
    """Plan a sequence of hops so that stance k ends exactly where flight k+1 starts.

    Args:
        robot: The robot.
        hops: One :class:`HopSpec` per flight, in order (at least one).
        takeoff_foot: Foot position at the first take-off [m].
        settings: Flight iteration settings for every flight (``None``: the planner's).
        impact_method: "newton-euler" (the paper's equations), "kkt-2d" or "proximal-3d".
        ankle_torque: Ankle torque held right after impact [N m] (the ankle is idle in flight).
        check_limits: Run :func:`check_stance_limits` on each stance.
        actuator_limits: Limits for the checks (``None``: defaults).
        friction: Friction coefficient for the checks [-].

    Returns:
        One :class:`PlannedHop` per spec; the last has no stance (there is no next take-off).

    Raises:
        ConfigurationError: Empty ``hops`` or a malformed foothold.
        InfeasibleHopError: A flight cannot be planned, the foot lands off its foothold, a
            stance needs T_st <= 0 or cannot reach the next take-off.
        ContactError: An impact would need the ground to pull (P_F^y <= 0).
    """
    if not hops:
        raise ConfigurationError("plan_hops needs at least one HopSpec")
    foot = tuple(float(x) for x in takeoff_foot)
    if len(foot) != 2 or not all(math.isfinite(x) for x in foot):
        raise ConfigurationError(f"takeoff_foot must be two finite numbers, got {takeoff_foot}")

    # the flights first: each starts where the previous one landed
    flights, starts, landings, errors = _plan_flights(robot, hops, foot, settings)

    planned = []
    for k, (spec, flight) in enumerate(zip(hops, flights, strict=True)):
        q_td, v_td, _ = flight.touchdown_state_q_v_a()
        nxt = flights[k + 1] if k + 1 < len(hops) else None
        try:
            touchdown = plan_touchdown(
                robot, q_td, v_td, flight, nxt, impact_method=impact_method,
                ankle_torque=ankle_torque,
            )
        except InfeasibleHopError as exc:
            raise InfeasibleHopError(f"stance after hop {k}: {exc}") from exc
        report = None
        if check_limits and touchdown.stance is not None:
            report = check_stance_limits(robot, touchdown.stance, actuator_limits, friction)
        planned.append(
            PlannedHop(
                index=k,
                spec=spec,
                takeoff_foot=starts[k],
                foothold=landings[k],
                foothold_error=errors[k],
                flight=flight,
                impact=touchdown.impact,
                touchdown_torques=touchdown.held_torques,
                post_impact_acceleration=touchdown.post_impact_acceleration,
                stance=touchdown.stance,
                stance_time=touchdown.stance_time,
                limits=report,
            )
        )
    return planned


def steady_hops(spec: HopSpec, count: int) -> list[HopSpec]:
    """``count`` identical hops (section 4.1's steady state)."""
    if count < 1:
        raise ConfigurationError(f"count must be at least 1, got {count}")
    return [spec] * count


def transition_hops(
    spec: HopSpec, factor: float = 1.2, before: int = 1, after: int = 2
) -> list[HopSpec]:
    """Section 4.2's change of objectives: step length and velocity scaled in one hop.

    ``before`` hops of ``spec``, then ``after`` hops with step length and velocity multiplied
    by ``factor``; the take-off and touch-down shapes are unchanged (as in the paper).
    """
    if not (math.isfinite(factor) and factor > 0.0):
        raise ConfigurationError(f"factor must be positive, got {factor}")
    if before < 1 or after < 1:
        raise ConfigurationError(f"before and after must be at least 1, got {before}, {after}")
    objective = spec.objective
    changed = HopSpec(
        objective=HopObjective(
            velocity=factor * objective.velocity,
            step_length=factor * objective.step_length,
            step_height=objective.step_height,
        ),
        takeoff=spec.takeoff,
        touchdown=spec.touchdown,
        foot_motion=spec.foot_motion,
        clearance=spec.clearance,
    )
    return [spec] * before + [changed] * after
