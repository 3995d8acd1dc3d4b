"""Small result records of the flight planner: passes, boundary states, grid samples."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from pinhop.planning.polynomials import BoundaryState


class FlightPass(NamedTuple):
    """One pass of the theta3dot_td iteration.

    Attributes:
        theta3dot_td: Touch-down body rate the pass planned with [rad/s].
        residual: theta3_real(T_fl) - theta3_td of that pass's plan [rad].
        mu_G: Angular momentum about the COG of that pass [kg m^2/s].
    """

    theta3dot_td: float
    residual: float
    mu_G: float


@dataclass(frozen=True)
class FlightBoundary:
    """The planned state at take-off (t = 0) or touch-down (t = T_fl), paper coordinates.

    Attributes:
        time: 0 or T_fl [s].
        theta12: Knee angle, rate, acceleration [rad, rad/s, rad/s^2].
        theta23: Hip angle, rate, acceleration.
        theta3: Body angle, rate, acceleration (at touch-down: the integrated, real value).
        foot_position: (X_F, Y_F) [m].
        foot_velocity: (Xdot_F, Ydot_F) [m/s].
        foot_acceleration: (Xddot_F, Yddot_F) [m/s^2].
        cog_position: (X_G, Y_G) [m].
        cog_velocity: (Xdot_G, Ydot_G) [m/s].
    """

    time: float
    theta12: BoundaryState
    theta23: BoundaryState
    theta3: BoundaryState
    foot_position: tuple[float, float]
    foot_velocity: tuple[float, float]
    foot_acceleration: tuple[float, float]
    cog_position: tuple[float, float]
    cog_velocity: tuple[float, float]


class FlightSamples(NamedTuple):
    """A flight plan sampled on a grid (:meth:`FlightPlan.sample`).

    Attributes:
        times: The grid [s], shape (n,).
        angles: For each derivative order asked: rows (zeta12, zeta23, theta3), shape (3, n)
            [rad, rad/s, rad/s^2].
        foot: For each foot derivative order asked: (X_F, Y_F) or their derivatives, each
            shape (n,) [m, m/s, m/s^2].
    """

    times: np.ndarray
    angles: tuple[np.ndarray, ...]
    foot: tuple[tuple[np.ndarray, np.ndarray], ...]
