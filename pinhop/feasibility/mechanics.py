"""Planar Newton-Euler of the three-link leg, vectorised over (candidates x samples).

The link COMs relative to the foot, their velocities and accelerations, and the ankle, knee
and hip torques with the ground reaction, for arrays of absolute link angles theta1, theta2,
theta3 (leading axis 3) of any trailing shape.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pinhop.model.robot import RobotParameters


@dataclass(frozen=True)
class LegBody:
    """The leg's inertial data in the form the vectorised dynamics use.

    Attributes:
        L: (3, 3) COM of link i from the foot, sum_j L[i, j] e_j (e_j: unit vector of
            theta_j) [m].
        lengths: Link lengths l1, l2, l3 [m].
        m: Link masses (3,) [kg].
        inertia: Link inertias about their COMs (3,) [kg m^2].
        M: Total mass [kg].
        g: Gravity [m/s^2].
    """

    L: np.ndarray
    lengths: tuple[float, float, float]
    m: np.ndarray
    inertia: np.ndarray
    M: float
    g: float

    @classmethod
    def from_params(cls, p: RobotParameters) -> LegBody:
        """The body of the robot parameters ``p``."""
        l1, l2, l3 = (link.length for link in p.links)
        L = np.array([
            [p.alpha * l1, 0.0, 0.0],
            [l1, p.upper_leg.com_ratio * l2, 0.0],
            [l1, l2, p.body.com_ratio * l3],
        ])
        m = np.array([link.mass for link in p.links])
        inertia = np.array([link.inertia for link in p.links])
        return cls(L, (l1, l2, l3), m, inertia, float(m.sum()), float(p.gravity))


def _cross(rx, ry, fx, fy):  # noqa: ANN001, ANN202
    return rx * fy - ry * fx


def link_motion(body: LegBody, ang: np.ndarray, rate: np.ndarray, acc: np.ndarray) -> tuple:
    """Link COM positions, velocities, accelerations relative to the foot: (3, 2, ...)."""
    c, s = np.cos(ang), np.sin(ang)
    L = body.L
    pos = np.stack((np.einsum("ij,j...->i...", L, c), np.einsum("ij,j...->i...", L, s)), 1)
    vel = np.stack(
        (np.einsum("ij,j...->i...", L, -rate * s), np.einsum("ij,j...->i...", L, rate * c)), 1
    )
    w2 = rate * rate
    accel = np.stack((
        np.einsum("ij,j...->i...", L, -acc * s - w2 * c),
        np.einsum("ij,j...->i...", L, acc * c - w2 * s),
    ), 1)
    return pos, vel, accel


def newton_euler(body: LegBody, ang, acc, rel, rel_a, a_foot):  # noqa: ANN001, ANN201
    """(tau_A, tau_knee, tau_hip) by planar Newton-Euler, and the ground reaction.

    ``a_foot`` (2, ...) is the foot's acceleration (0 in stance). Returns the (3, ...)
    torques and the (2, ...) reaction.
    """
    l1, l2, _ = body.lengths
    m, inertia, g = body.m, body.inertia, body.g
    fx = m[:, None, None] * (a_foot[0][None] + rel_a[:, 0])  # (3, ...) per link
    fy = m[:, None, None] * (a_foot[1][None] + rel_a[:, 1] + g)
    c, s = np.cos(ang), np.sin(ang)
    kx, ky = l1 * c[0], l1 * s[0]
    hx, hy = kx + l2 * c[1], ky + l2 * s[1]
    spin = inertia[:, None, None] * acc
    hip = spin[2] + _cross(rel[2, 0] - hx, rel[2, 1] - hy, fx[2], fy[2])
    knee = hip + spin[1] + _cross(rel[1, 0] - kx, rel[1, 1] - ky, fx[1], fy[1]) + _cross(
        hx - kx, hy - ky, fx[2], fy[2]
    )
    ankle = spin.sum(0) + _cross(rel[:, 0], rel[:, 1], fx, fy).sum(0)
    reaction = np.stack((fx.sum(0), fy.sum(0)))
    return np.stack((ankle, knee, hip)), reaction


__all__ = ["LegBody", "link_motion", "newton_euler"]
