"""The paper's coordinates and Pinocchio's ``q, v, a``, both ways.

Paper: foot point F = (X_F, Y_F), shape (theta12, theta23, theta3) with
theta1 = theta3 - theta23 - theta12 (absolute lower-leg angle) and theta2 = theta3 - theta23;
angles counter-clockwise from +X, X forward, Y up.

Pinocchio (planar root at F): ``q = (X_F, Y_F, cos theta1, sin theta1, theta12, theta23)``,
``v = (vx, vy, theta1dot, theta12dot, theta23dot)`` where ``(vx, vy) = R(theta1)^T (Xdot_F,
Ydot_F)`` is the ankle velocity in the lower-leg frame, and ``a = dv/dt`` component-wise.
Differentiating ``R^T pdot`` gives ``(ax, ay) = R^T pddot - theta1dot S (vx, vy)`` with S the
90-degree rotation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from pinhop.errors import ConfigurationError
from pinhop.model.robot import Robot, RobotParameters
from pinhop.validation import check_fields


@dataclass(frozen=True)
class Shape:
    """A shape of the robot in the paper's angles [rad].

    Attributes:
        theta12: Knee angle theta2 - theta1 [rad].
        theta23: Hip angle theta3 - theta2 [rad].
        theta3: Absolute body angle from +X, counter-clockwise [rad].
    """

    theta12: float
    theta23: float
    theta3: float

    def __post_init__(self) -> None:
        """Reject non-finite angles."""
        check_fields(self)  # numbers (pinhop.validation)
        for name in ("theta12", "theta23", "theta3"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ConfigurationError(f"Shape.{name} must be finite, got {value}")

    @classmethod
    def from_degrees(cls, theta12: float, theta23: float, theta3: float) -> Shape:
        """Build a shape from angles in degrees (the user-facing unit)."""
        return cls(math.radians(theta12), math.radians(theta23), math.radians(theta3))

    @property
    def theta1(self) -> float:
        """Absolute lower-leg angle theta3 - theta23 - theta12 [rad]."""
        return self.theta3 - self.theta23 - self.theta12

    @property
    def theta2(self) -> float:
        """Absolute upper-leg angle theta3 - theta23 [rad]."""
        return self.theta3 - self.theta23

    def degrees(self) -> tuple[float, float, float]:
        """(theta12, theta23, theta3) in degrees."""
        return (math.degrees(self.theta12), math.degrees(self.theta23), math.degrees(self.theta3))


class PaperCoordinates(NamedTuple):
    """Foot point and shape, or their first or second time derivatives (SI units, rad)."""

    x_foot: float
    y_foot: float
    theta12: float
    theta23: float
    theta3: float


def _rotation(c: float, s: float) -> np.ndarray:
    return np.array([[c, -s], [s, c]])


def paper_to_q(
    theta12: float, theta23: float, theta3: float, x_foot: float = 0.0, y_foot: float = 0.0
) -> np.ndarray:
    """Pinocchio configuration from the foot point and the paper's shape."""
    theta1 = theta3 - theta23 - theta12
    return np.array([x_foot, y_foot, math.cos(theta1), math.sin(theta1), theta12, theta23])


def q_to_paper(q: np.ndarray) -> PaperCoordinates:
    """Foot point and shape from a Pinocchio configuration."""
    theta1 = math.atan2(q[3], q[2])
    theta3 = theta1 + q[4] + q[5]
    return PaperCoordinates(float(q[0]), float(q[1]), float(q[4]), float(q[5]), theta3)


def paper_to_v(
    q: np.ndarray,
    xdot_foot: float,
    ydot_foot: float,
    theta12dot: float,
    theta23dot: float,
    theta3dot: float,
) -> np.ndarray:
    """Pinocchio velocity from the paper's rates at configuration ``q``."""
    vxy = _rotation(q[2], q[3]).T @ np.array([xdot_foot, ydot_foot])
    theta1dot = theta3dot - theta23dot - theta12dot
    return np.array([vxy[0], vxy[1], theta1dot, theta12dot, theta23dot])


def v_to_paper(q: np.ndarray, v: np.ndarray) -> PaperCoordinates:
    """The paper's rates (Xdot_F, Ydot_F, theta12dot, theta23dot, theta3dot) from ``q, v``."""
    pdot = _rotation(q[2], q[3]) @ v[:2]
    return PaperCoordinates(
        float(pdot[0]), float(pdot[1]), float(v[3]), float(v[4]), float(v[2] + v[3] + v[4])
    )


def paper_to_a(
    q: np.ndarray,
    v: np.ndarray,
    xddot_foot: float,
    yddot_foot: float,
    theta12ddot: float,
    theta23ddot: float,
    theta3ddot: float,
) -> np.ndarray:
    """Pinocchio acceleration ``a = dv/dt`` from the paper's second derivatives."""
    axy = _rotation(q[2], q[3]).T @ np.array([xddot_foot, yddot_foot])
    # d/dt (R^T pdot) = R^T pddot - theta1dot * S * (R^T pdot), S = [[0, -1], [1, 0]]
    axy += v[2] * np.array([v[1], -v[0]])
    theta1ddot = theta3ddot - theta23ddot - theta12ddot
    return np.array([axy[0], axy[1], theta1ddot, theta12ddot, theta23ddot])


def a_to_paper(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> PaperCoordinates:
    """The paper's second derivatives from ``q, v, a``."""
    local = a[:2] - v[2] * np.array([v[1], -v[0]])
    pddot = _rotation(q[2], q[3]) @ local
    return PaperCoordinates(
        float(pddot[0]), float(pddot[1]), float(a[3]), float(a[4]), float(a[2] + a[3] + a[4])
    )


def cog_pose_to_q(
    params: RobotParameters, x_cog: float, y_cog: float, shape: Shape
) -> np.ndarray:
    """Pinocchio configuration that puts the global COG at ``(x_cog, y_cog)``, eqs. (1)-(2)."""
    from pinhop.model.analytic import cog_offset

    dx, dy = cog_offset(params, shape.theta12, shape.theta23, shape.theta3)
    return paper_to_q(
        shape.theta12, shape.theta23, shape.theta3, float(x_cog - dx), float(y_cog - dy)
    )


def check_configuration(robot: Robot, q: np.ndarray, v: np.ndarray | None = None) -> None:
    """Raise :class:`ConfigurationError` if ``q`` (or ``v``) is not a valid state of ``robot``.

    Checks: shapes, finite values, a unit (cos, sin) pair, joints within the URDF limits.
    """
    model = robot.model
    q = np.asarray(q, dtype=float)
    if q.shape != (model.nq,):
        raise ConfigurationError(f"q must have shape ({model.nq},), got {q.shape}")
    if not np.isfinite(q).all():
        raise ConfigurationError(f"q contains NaN or infinity: {q}")
    norm = math.hypot(q[2], q[3])
    if abs(norm - 1.0) > 1e-9:
        raise ConfigurationError(
            f"q[2:4] = (cos theta1, sin theta1) must be a unit pair, its norm is {norm:.12g}; "
            "update planar configurations with pinocchio.integrate"
        )
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    for joint, iq in robot.limited_joints:
        lo, hi = lower[iq], upper[iq]
        if not lo <= q[iq] <= hi:
            excess = q[iq] - hi if q[iq] > hi else lo - q[iq]
            raise ConfigurationError(
                f"{joint} angle {math.degrees(q[iq]):.3f} deg is outside its limits "
                f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg by "
                f"{math.degrees(excess):.3f} deg"
            )
    if v is not None:
        v = np.asarray(v, dtype=float)
        if v.shape != (model.nv,):
            raise ConfigurationError(f"v must have shape ({model.nv},), got {v.shape}")
        if not np.isfinite(v).all():
            raise ConfigurationError(f"v contains NaN or infinity: {v}")


def integrate(robot: Robot, q: np.ndarray, v_dt: np.ndarray) -> np.ndarray:
    """``pin.integrate`` on the robot's model (keeps the planar (cos, sin) pair unit)."""
    return pin.integrate(robot.model, q, v_dt)
