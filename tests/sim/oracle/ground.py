"""Oracle: the compliant ground in pure Python (the compiled step's ground, slowly).

The model is documented in :mod:`pinhop.sim.ground`; this is the Python implementation the
simulator ran before the physics moved to ``src/ground.h``, kept as the reference the
tests compare the compiled ground with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.sim.ground import GroundParameters
from pinhop.sim.terrain import SOLE_REACH, FlatTerrain, SoleSupport, Terrain, sole_support

#: The Table I robot's foot: toe l_F1, heel l_F2 [m].
TABLE_I_FOOT = (0.15, 0.05)


def line_frame(slope: float) -> tuple[float, float, float, float]:
    """Unit normal and tangent of a line of slope ``slope`` (as terrain.surface_frame)."""
    if slope == 0.0:
        return 0.0, 1.0, 1.0, 0.0
    norm = math.hypot(1.0, slope)
    nx, ny = -slope / norm, 1.0 / norm
    return nx, ny, ny, -nx


@dataclass(frozen=True, slots=True)
class ContactForce:
    """The ground force on the foot at one state, with what its linearisation needs.

    Attributes:
        force: (R_x, R_y) in world axes [N].
        normal: Normal component f_n [N] (>= 0).
        tangential: Tangential component f_t along the terrain tangent [N], within the cap.
        penetration: d [m] (> 0 below the surface).
        normal_trial: ``k d + c d_dot`` before the unilateral clip [N] (< 0: separating).
        tangential_trial: Stick-spring force ``-k_t s - c_t s_dot`` before the cap [N].
        sliding: True when the trial tangential force exceeds the cap ``mu f_n``.
        frame: Terrain normal and tangent at the foot, (n_x, n_y, t_x, t_y).
    """

    force: np.ndarray
    normal: float
    tangential: float
    penetration: float
    normal_trial: float
    tangential_trial: float
    sliding: bool
    frame: tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class ContactLinearization:
    """Ground force linearised about a state, for a linearly implicit step.

    ``F(p + dp, u + du) ~ force - stiffness @ dp - damping @ du`` (world axes).

    Attributes:
        force: Force at the linearisation point [N], shape (2,).
        stiffness: ``-dF/dp`` [N/m], shape (2, 2).
        damping: ``-dF/du`` [N s/m], shape (2, 2).
    """

    force: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray


class GroundModel:
    """The compliant ground on a terrain: forces and their linearisation.

    The foot is flat on the ground under its sole (:func:`pinhop.sim.terrain.sole_support`):
    the penetration is measured from the carrying surface's line at the ankle.

    Args:
        parameters: Ground parameters.
        terrain: Height profile (flat at 0 by default).
        foot: (toe l_F1, heel l_F2) [m].
    """

    def __init__(
        self, parameters: GroundParameters | None = None, terrain: Terrain | None = None,
        foot: tuple[float, float] = TABLE_I_FOOT,
    ) -> None:
        parameters = parameters if parameters is not None else GroundParameters()
        if not parameters.resolved:  # the oracle alone: the Table I robot's mass
            parameters = parameters.for_mass(11.661)
        self.parameters = parameters
        self.terrain: Terrain = terrain if terrain is not None else FlatTerrain()
        self.toe, self.heel = foot
        self.stance = False  # the simulator's mode: which surfaces reach the sole

    def support(self, x: float, y: float) -> SoleSupport:
        """The ground under the sole with the ankle at ``(x, y)``."""
        reach = SOLE_REACH if self.stance else 0.0
        return sole_support(self.terrain, x, self.toe, self.heel, y, reach)

    def _line(self, foot: np.ndarray) -> tuple[float, tuple[float, float, float, float]]:
        """Height of the carrying line at the foot's x and its frame."""
        support = self.support(float(foot[0]), float(foot[1]))
        return support.height, line_frame(support.slope)

    def clearance(self, foot: np.ndarray) -> float:
        """Height of the foot above the carrying line, ``y_F - h(x_F)`` [m]."""
        return float(foot[1]) - self._line(foot)[0]

    def penetration(self, foot: np.ndarray) -> float:
        """Distance d of the foot below the carrying surface line [m] (> 0 when penetrating)."""
        h, (_, ny, _, _) = self._line(foot)
        return (h - float(foot[1])) * ny

    def normal_trial(self, foot: np.ndarray, velocity: np.ndarray) -> float:
        """``k d + c d_dot`` [N] before the unilateral clip (negative: no force)."""
        h, (nx, ny, _, _) = self._line(foot)
        d = (h - float(foot[1])) * ny
        d_dot = -(nx * float(velocity[0]) + ny * float(velocity[1]))
        p = self.parameters
        return p.stiffness * d + p.damping * d_dot

    def psi(self, foot: np.ndarray, velocity: np.ndarray) -> float:
        """Contact function ``psi = k d + min(c d_dot, 0)`` [N].

        Continuous in the state and positive exactly while the ground pushes
        (``d > 0`` and ``k d + c d_dot > 0``): touch-down is psi rising through 0 (at d = 0
        for a foot coming from above), take-off psi falling through 0.
        """
        h, (nx, ny, _, _) = self._line(foot)
        d = (h - float(foot[1])) * ny
        d_dot = -(nx * float(velocity[0]) + ny * float(velocity[1]))
        p = self.parameters
        return p.stiffness * d + min(p.damping * d_dot, 0.0)

    def force(self, foot: np.ndarray, velocity: np.ndarray, anchor: np.ndarray) -> ContactForce:
        """Ground force at a foot state, with the stick spring anchored at ``anchor``.

        Args:
            foot: Foot position (X_F, Y_F) [m].
            velocity: Foot velocity [m/s].
            anchor: Stick point of the tangential spring (world) [m].
        """
        p = self.parameters
        x, y = foot.tolist()
        h, frame = self._line(foot)
        nx, ny, tx, ty = frame
        d = (h - y) * ny
        ux, uy = velocity.tolist()
        trial = p.stiffness * d - p.damping * (nx * ux + ny * uy)
        f_n = trial if (d > 0.0 and trial > 0.0) else 0.0
        ax, ay = anchor.tolist()
        s = tx * (x - ax) + ty * (y - ay)
        f_t_trial = -p.tangential_stiffness * s - p.tangential_damping * (tx * ux + ty * uy)
        cap = p.friction * f_n
        sliding = abs(f_t_trial) > cap
        f_t = math.copysign(cap, f_t_trial) if sliding else f_t_trial
        force = np.array([f_n * nx + f_t * tx, f_n * ny + f_t * ty])
        return ContactForce(force, f_n, f_t, d, trial, f_t_trial, sliding, frame)

    def linearize(self, contact: ContactForce, slide_sign: float = 0.0) -> ContactLinearization:
        """The force of :meth:`force` and its derivatives, in stick or in slip.

        Args:
            contact: The force at the state to linearise about.
            slide_sign: 0 for stick (tangential spring-damper); +1 or -1 for slip with the
                friction force ``slide_sign mu f_n`` along the tangent.

        Returns:
            The linearisation. Its normal force is the unclipped ``k d + c d_dot`` (the
            caller detects separation from the sign of psi at the end of the step).
        """
        p = self.parameters
        nx, ny, tx, ty = contact.frame
        f_n = contact.normal_trial
        if slide_sign == 0.0:
            f_t = contact.tangential_trial
            force = np.array([f_n * nx + f_t * tx, f_n * ny + f_t * ty])
            k, kt, c, ct = p.stiffness, p.tangential_stiffness, p.damping, p.tangential_damping
            kxy = (k - kt) * nx * ny
            cxy = (c - ct) * nx * ny
            stiffness = np.array(
                [[k * nx * nx + kt * tx * tx, kxy], [kxy, k * ny * ny + kt * ty * ty]]
            )
            damping = np.array(
                [[c * nx * nx + ct * tx * tx, cxy], [cxy, c * ny * ny + ct * ty * ty]]
            )
            return ContactLinearization(force, stiffness, damping)
        ax, ay = nx + slide_sign * p.friction * tx, ny + slide_sign * p.friction * ty
        return ContactLinearization(
            np.array([f_n * ax, f_n * ay]),
            p.stiffness * np.array([[ax * nx, ax * ny], [ay * nx, ay * ny]]),
            p.damping * np.array([[ax * nx, ax * ny], [ay * nx, ay * ny]]),
        )

    def dragged_anchor(self, foot: np.ndarray, anchor: np.ndarray, normal: float) -> np.ndarray:
        """Anchor after a sliding step: moved so that the stick spring sits at its cap.

        Args:
            foot: Foot position at the end of the step [m].
            anchor: Anchor before the step [m].
            normal: Normal force at the end of the step [N].

        Returns:
            The new anchor; the old one when the spring is within its cap.
        """
        p = self.parameters
        _, (_, _, tx, ty) = self._line(foot)
        s = tx * (float(foot[0]) - float(anchor[0])) + ty * (float(foot[1]) - float(anchor[1]))
        s_cap = p.friction * max(normal, 0.0) / p.tangential_stiffness
        if abs(s) <= s_cap:
            return anchor
        shift = s - math.copysign(s_cap, s)
        return np.array([float(anchor[0]) + shift * tx, float(anchor[1]) + shift * ty])
