"""A candidate hop and its input columns (SI units, radians), the sweep table's inputs."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.errors import ConfigurationError
from pinhop.model.coordinates import Shape
from pinhop.planning.flight import Clearance, FootMotion, HopObjective, KickFactors
from pinhop.planning.sequence import HopSpec

#: The candidate's input columns (SI units, radians). ``clearance_time`` is t*/T_fl;
#: ``previous_*`` NaN means "the same as this hop" (steady state).
INPUT_COLUMNS: tuple[str, ...] = (
    "velocity",
    "step_length",
    "step_height",
    "takeoff_theta12",
    "takeoff_theta23",
    "takeoff_theta3",
    "touchdown_theta12",
    "touchdown_theta23",
    "touchdown_theta3",
    "foot_xdot",
    "foot_ydot",
    "foot_xddot",
    "foot_yddot",
    "clearance_height",
    "clearance_time",
    "previous_velocity",
    "previous_step_length",
    "previous_step_height",
)


@dataclass(frozen=True)
class Candidate:
    """One candidate hop. SI units, radians.

    Attributes:
        objective: nu, lambda, delta of the flight.
        takeoff: Shape at take-off.
        touchdown: Shape at touch-down.
        foot_motion: Touch-down foot velocity and acceleration (None: the planner's default,
            section 4.1's -1 m/s, 0, 0, -2 g).
        clearance: Foot pull-up target (None: 0.05 m at T_fl/2).
        previous: The previous hop's objectives, which set the stance before this flight
            (None: the same as ``objective``, steady state).
    """

    objective: HopObjective
    takeoff: Shape
    touchdown: Shape
    foot_motion: FootMotion | KickFactors | None = None
    clearance: Clearance | None = None
    previous: HopObjective | None = None

    @classmethod
    def from_spec(cls, spec: HopSpec, previous: HopSpec | None = None) -> Candidate:
        """The candidate of a :class:`HopSpec`, with the previous hop's objectives."""
        return cls(
            spec.objective,
            spec.takeoff,
            spec.touchdown,
            spec.foot_motion,
            spec.clearance,
            None if previous is None else previous.objective,
        )


def candidate_columns(candidates: list[Candidate], gravity: float) -> dict[str, np.ndarray]:
    """The input columns of ``candidates`` (see :data:`INPUT_COLUMNS`).

    Kick factors need the plan to resolve; they are refused here (use :class:`FootMotion`).
    """
    rows = []
    for c in candidates:
        motion = c.foot_motion
        if motion is None:
            motion = FootMotion(-1.0, 0.0, 0.0, -2.0 * gravity)
        if not isinstance(motion, FootMotion):
            raise ConfigurationError(
                "feasibility candidates take the foot motion as FootMotion (absolute), "
                f"got {type(motion).__name__}"
            )
        motion = motion.resolved(gravity)  # FootMotion(): -2 g of the robot
        clearance = c.clearance if c.clearance is not None else Clearance()
        when = clearance.time
        if when is None or when == "midpoint":
            frac = 0.5
        elif isinstance(when, str):
            raise ConfigurationError("feasibility candidates take t* as a fraction of T_fl")
        else:
            frac = float(when)
        prev = c.previous
        o = c.objective
        rows.append((
            o.velocity, o.step_length, o.step_height,
            c.takeoff.theta12, c.takeoff.theta23, c.takeoff.theta3,
            c.touchdown.theta12, c.touchdown.theta23, c.touchdown.theta3,
            motion.xdot, motion.ydot, motion.xddot, motion.yddot,
            clearance.foot_height, frac,
            math.nan if prev is None else prev.velocity,
            math.nan if prev is None else prev.step_length,
            math.nan if prev is None else prev.step_height,
        ))
    data = np.array(rows, dtype=float).reshape(len(rows), len(INPUT_COLUMNS))
    return {name: data[:, k].copy() for k, name in enumerate(INPUT_COLUMNS)}


__all__ = ["INPUT_COLUMNS", "Candidate", "candidate_columns"]
