"""Oracle: the pivoting foot (PIVOT mode) in pure Python (src/pivot.h's pivot_force).

When the ankle torque tau leaves the window ``[-N behind, N ahead]`` of the sole's support
(:func:`pinhop.sim.terrain.sole_support`), the massless foot turns about the support's end
P: a strut from P to the ankle A. With ``r = A - P``, ``L = |r|``, ``e = r / L``,
``e_perp = (-e_y, e_x)``, the ground force on the ankle is::

    F = f_a e + f_p e_perp,   f_a = max(0, k (L0 - L) - c e . u),   f_p = -tau / L

(the axial force a stiff compliant strut of rest length L0 = |A - P| at the switch, the
cross force the one the ankle torque needs on the massless foot), and the ankle torque acts
on the leg unclipped. P holds by friction, or is dragged along the surface back onto the
friction cone's edge after a step (:func:`dragged_pivot`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinhop.control.interface import wrap_angle
from pinhop.sim.ground import GroundParameters
from pinhop.sim.native.layout import ENUMS
from pinhop.sim.terrain import SoleSupport

from .ground import ContactLinearization, GroundModel, line_frame

LOADED, PIVOT = ENUMS["LOADED"], ENUMS["PIVOT"]


@dataclass(slots=True)
class Pivot:
    """The point a pivoting foot turns about and its strut at the switch.

    Attributes:
        point: P [m].
        normal: The surface normal at P.
        length: The strut's rest length L0 [m].
        angle: The strut's direction at the switch [rad].
        turn: +1: the foot turns counter-clockwise (about its heel side), -1: clockwise.
        tau: The ankle torque of the current step [N m].
    """

    point: np.ndarray
    normal: tuple[float, float]
    length: float
    angle: float
    turn: float
    tau: float

    @classmethod
    def about(cls, foot: np.ndarray, support: SoleSupport, tau: float, normal: float
              ) -> Pivot | None:
        """The pivot when ``tau`` leaves the support's window at normal force ``normal``."""
        if tau > support.ahead * normal + 1e-9:
            turn, arm = -1.0, support.ahead
        elif tau < -support.behind * normal - 1e-9:
            turn, arm = 1.0, -support.behind
        else:
            return None
        nx, ny, tx, ty = line_frame(support.slope)
        x, y = float(foot[0]), float(foot[1])
        px, py = x + arm * tx, support.height + arm * ty
        return cls(np.array([px, py]), (nx, ny), math.hypot(x - px, y - py),
                   math.atan2(y - py, x - px), turn, tau)

    def rotation(self, foot: np.ndarray) -> float:
        """The foot's rotation about P since the switch [rad]."""
        px, py = self.point.tolist()
        return wrap_angle(math.atan2(float(foot[1]) - py, float(foot[0]) - px) - self.angle)

    def event(self, kind: str, foot: np.ndarray, lift_off: float) -> float:
        """PIVOT's events: "flat" (turned back past the switch), "take-off" (lift-off: the
        strut longer than at rest by the clearance, the ankle above the surface at P)."""
        if kind == "flat":
            return -self.turn * self.rotation(foot)
        rx, ry = float(foot[0]) - float(self.point[0]), float(foot[1]) - float(self.point[1])
        above = rx * self.normal[0] + ry * self.normal[1]
        return min(math.hypot(rx, ry) - self.length - lift_off, above)


@dataclass(frozen=True, slots=True)
class PivotContact:
    """The pivoting foot's force (the attributes of oracle.ground.ContactForce and more).

    Attributes:
        force: (F_x, F_y) [N].
        normal: F . n at P [N].
        tangential: F . t at P [N].
        penetration: L0 - L [m].
        normal_trial: The axial trial force k (L0 - L) - c L_dot [N].
        tangential_trial: As ``tangential``.
        sliding: False.
        frame: (n_x, n_y, t_x, t_y) at P.
        e: The strut's direction (A - P) / L.
        length: L [m].
        u_cross: u . e_perp [m/s].
        tau: The ankle torque [N m].
        pushing: True while the axial trial force is positive.
    """

    force: np.ndarray
    normal: float
    tangential: float
    penetration: float
    normal_trial: float
    tangential_trial: float
    sliding: bool
    frame: tuple[float, float, float, float]
    e: tuple[float, float]
    length: float
    u_cross: float
    tau: float
    pushing: bool


def pivot_force(p: GroundParameters, pivot: Pivot, foot: np.ndarray, velocity: np.ndarray
                ) -> PivotContact:
    """The ground force on the ankle of a foot turning about ``pivot``."""
    x, y = foot.tolist()
    ux, uy = velocity.tolist()
    rx, ry = x - float(pivot.point[0]), y - float(pivot.point[1])
    length = math.hypot(rx, ry)
    ex, ey = rx / length, ry / length
    px, py = -ey, ex
    trial = p.stiffness * (pivot.length - length) - p.damping * (ex * ux + ey * uy)
    f_a = trial if trial > 0.0 else 0.0
    f_p = -pivot.tau / length
    fx, fy = f_a * ex + f_p * px, f_a * ey + f_p * py
    nx, ny = pivot.normal
    normal, tangential = fx * nx + fy * ny, fx * ny - fy * nx
    return PivotContact(np.array([fx, fy]), normal, tangential, pivot.length - length, trial,
                        tangential, False, (nx, ny, ny, -nx), (ex, ey), length,
                        px * ux + py * uy, pivot.tau, trial > 0.0)


def pivot_linearize(p: GroundParameters, contact: PivotContact) -> ContactLinearization:
    """``-dF/dp`` and ``-dF/du`` of :func:`pivot_force` (the torque held)::

        -dF/dp = k e e^T - (tau/L^2 - c u.e_perp / L) e e_perp^T - (f_a / L) e_perp e_perp^T
                 - (tau / L^2) e_perp e^T,      -dF/du = c e e^T

    (the axial terms only while the strut pushes).
    """
    ex, ey = contact.e
    e, q = (ex, ey), (-ey, ex)
    length = contact.length
    w = contact.tau / (length * length)
    pushing = contact.pushing
    k = p.stiffness if pushing else 0.0
    c = p.damping if pushing else 0.0
    f_a = contact.normal_trial if pushing else 0.0
    a, b = w - c * contact.u_cross / length, f_a / length
    stiffness = np.array([[k * e[i] * e[j] - a * e[i] * q[j] - b * q[i] * q[j] - w * q[i] * e[j]
                           for j in range(2)] for i in range(2)])
    damping = np.array([[c * e[i] * e[j] for j in range(2)] for i in range(2)])
    return ContactLinearization(np.array(contact.force), stiffness, damping)


def dragged_pivot(p: GroundParameters, pivot: Pivot, contact: PivotContact
                  ) -> tuple[np.ndarray, float] | None:
    """P after a pivoting step: held by friction (None), or (P', d) dragged along the surface when
    the force at P leaves the cone ``|F.t| <= mu F.n``, to where the strut's axial force
    puts it back on the cone's edge::

        f_a* = f_p (s mu e_perp.n - e_perp.t) / (e.t - s mu e.n)    (s: the side)
        |A - P'| = L + (f_a - max(f_a*, 0)) / k,   P' = P + d t
    """
    mu = p.friction
    nx, ny = pivot.normal
    tx, ty = ny, -nx
    if not contact.normal > 0.0 or abs(contact.tangential) <= mu * contact.normal:
        return None
    if not contact.pushing:
        return None
    side = 1.0 if contact.tangential > 0.0 else -1.0
    ex, ey = contact.e
    qx, qy = -ey, ex
    f_p = -contact.tau / contact.length
    et, en = ex * tx + ey * ty, ex * nx + ey * ny
    den = et - side * mu * en
    if abs(den) < 1e-12 or abs(et) < 1e-12:
        return None
    target = f_p * (side * mu * (qx * nx + qy * ny) - (qx * tx + qy * ty)) / den
    shed = contact.normal_trial - max(target, 0.0)
    if not shed > 0.0:
        return None
    rt, grown = contact.length * et, contact.length + shed / p.stiffness
    d = rt - math.copysign(math.sqrt(rt * rt + grown * grown - contact.length**2), rt)
    px, py = pivot.point.tolist()
    return np.array([px + d * tx, py + d * ty]), d


class PivotingRun:
    """The run loop's pivoting-foot hooks (src/pivot.h's pivot_hook), mixed into
    oracle.simulator._Run (which holds mode, ground, contact, foot, velocity, anchor)."""

    mode: int
    ground: GroundModel
    contact: Any
    foot: np.ndarray
    velocity: np.ndarray
    anchor: np.ndarray
    pivot: Pivot | None
    slip: float

    def _drag_pivot(self, foot: np.ndarray, velocity: np.ndarray) -> bool:
        """After a pivoting step: drag P when the force at it leaves the friction cone."""
        if self.mode != PIVOT or self.pivot is None:
            return False
        params = self.ground.parameters
        moved = dragged_pivot(params, self.pivot, pivot_force(params, self.pivot, foot, velocity))
        if moved is None:
            return False
        self.pivot.point, d = moved
        self.slip += abs(d)
        return True

    def _force(self, foot: np.ndarray, velocity: np.ndarray) -> Any:
        """The ground force in the current mode (flat: the stick anchor; PIVOT: the strut)."""
        if self.mode == PIVOT and self.pivot is not None:
            return pivot_force(self.ground.parameters, self.pivot, foot, velocity)
        return self.ground.force(foot, velocity, self.anchor)

    def _linearize(self, contact: Any) -> ContactLinearization:
        if self.mode == PIVOT:
            return pivot_linearize(self.ground.parameters, contact)
        return self.ground.linearize(contact)

    def _pivot_hook(self, tau: float) -> None:
        """At a step's start: enter PIVOT when the ankle torque leaves the support's window,
        or take the step's ankle torque in it."""
        if self.mode == PIVOT and self.pivot is not None:
            self.pivot.tau = tau
        elif self.mode == LOADED and self.contact is not None:
            support = self.ground.support(float(self.foot[0]), float(self.foot[1]))
            pivot = Pivot.about(self.foot, support, tau, self.contact.normal)
            if pivot is None:
                return
            self.pivot, self.mode = pivot, PIVOT
        else:
            return
        self.contact = self._force(self.foot, self.velocity)
