"""What a controller sees: the observation, the contact sensing, the actuated joints."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Names of the actuated joints, in the order of every array of a ``JointCommand``.
JOINT_NAMES = ("ankle", "knee", "hip")
ANKLE, KNEE, HIP = 0, 1, 2
#: Index in Pinocchio's ``v`` (and ``tau``) of each actuated joint (ankle, knee, hip).
VELOCITY_INDICES = (2, 3, 4)


def joint_positions(q: np.ndarray) -> np.ndarray:
    """Actuated joint angles (theta1, theta12, theta23) [rad] from a Pinocchio ``q``."""
    return np.array([math.atan2(q[3], q[2]), q[4], q[5]])


def joint_velocities(v: np.ndarray) -> np.ndarray:
    """Actuated joint rates (theta1dot, theta12dot, theta23dot) [rad/s] from a Pinocchio ``v``."""
    return np.array([v[2], v[3], v[4]])


def wrap_angle(angle: float) -> float:
    """An angle difference brought into [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class ContactInfo:
    """What the foot senses of the ground at one instant.

    Attributes:
        in_contact: True while the ground carries the foot (stance), False in flight.
        foot: World position (X_F, Y_F) of the ankle point F [m], shape (2,).
        force: Ground reaction force R = (R_x, R_y) on the foot, world axes [N], shape (2,);
            zero in flight. A simulator reports the force of the current state.
        zmp: Zero-moment point ahead of the ankle along the ground, ``tau_A / R_y`` [m] for
            the last ankle torque applied; None in flight or while R_y vanishes.
    """

    in_contact: bool
    foot: np.ndarray
    force: np.ndarray
    zmp: float | None = None


@dataclass(frozen=True, slots=True)
class Observation:
    """The controller's input.

    Attributes:
        time: Time [s].
        q: Pinocchio configuration ``(X_F, Y_F, cos theta1, sin theta1, theta12, theta23)``
            (nq = 6). Read-only: a backend may hand over its own buffer.
        v: Pinocchio velocity ``(vx, vy, theta1dot, theta12dot, theta23dot)`` (nv = 5),
            ``(vx, vy)`` the ankle velocity in the lower-leg frame. Read-only.
        contact: Contact information of the foot.
    """

    time: float
    q: np.ndarray
    v: np.ndarray
    contact: ContactInfo
