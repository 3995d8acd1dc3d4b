"""The "real" ground of the simulations: compliant, unilateral, with elasto-plastic friction.

This is deliberately not the planner's ground (rigid, inelastic impact, no slip): the paper
tests its algorithm on a parallel spring-damper ground (section 4), and so does pinhop.

Contact is a point contact at the ankle F (the massless foot transmits the ankle torque;
see :mod:`pinhop.sim.simulator` for the ZMP). With ``n, t`` the terrain's unit normal and
tangent at the foot (:func:`pinhop.sim.terrain.surface_frame`), ``p, u`` the foot's position
and velocity:

* **Normal**: penetration ``d = (h(x_F) - y_F) n_y`` (the distance below the local surface
  line), Kelvin-Voigt force ``f_n = max(0, k d + c d_dot)`` for ``d > 0`` and 0 otherwise. The
  ``max`` makes it unilateral: the ground pushes, never pulls, so the foot leaves when the
  force reaches zero (before the spring is fully unloaded, as damping would otherwise pull).
* **Tangential**: elasto-plastic stick. A tangential spring-damper anchored at the stick
  point ``a``, ``f_t = -k_t s - c_t s_dot`` with ``s = t . (p - a)``, capped at ``mu f_n``.
  While ``|f_t| <= mu f_n`` the anchor does not move, so the foot does not creep (a tanh or
  viscous regularisation creeps millimetres per stance); when the cap is reached the foot
  slides (``f_t = -sign(s_dot) mu f_n``) and the anchor is dragged along so that the spring
  stays at the cap.

Defaults (:class:`GroundParameters`): k = 1e6 N/m with damping near critical for the robot's
mass, ``c = 2 sqrt(k M)`` with M = 11.661 kg (c = 6.83e3 N s/m). The flight planner lands the
foot tangentially (Ydot_F^td = 0), so a soft ground's rebound at take-off delays the next
touch-down and moves the footfall: an exploration measured 17 mm of step-length error at
k = 1e5 N/m and 1 mm at 1e6 N/m (damping near critical). The static sinkage at 1e6 N/m is
M g / k = 0.11 mm. Friction mu = 0.8 is a rubber sole on a dry floor (0.6-1.0); the paper
gives no value. The tangential spring has the normal's stiffness and damping, so the elastic
tangential deflection stays below mu M g / k_t ~ 0.1 mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.errors import ConfigurationError
from pinhop.sim.terrain import FlatTerrain, Terrain, surface_frame
from pinhop.validation import check_fields

#: Total mass of the Table I robot [kg], used only to document the default damping.
_ROBOT_MASS = 11.661
_DEFAULT_STIFFNESS = 1.0e6
_DEFAULT_DAMPING = 2.0 * math.sqrt(_DEFAULT_STIFFNESS * _ROBOT_MASS)  # critical, ~6.83e3


@dataclass(frozen=True)
class GroundParameters:
    """Parameters of the compliant ground (see the module docstring for the model).

    Attributes:
        stiffness: Normal stiffness k [N/m].
        damping: Normal damping c [N s/m]; default critical for M = 11.661 kg on k.
        friction: Coulomb friction coefficient mu [-].
        tangential_stiffness: Stiffness k_t of the stick spring [N/m].
        tangential_damping: Damping c_t of the stick spring [N s/m].
    """

    stiffness: float = _DEFAULT_STIFFNESS
    damping: float = _DEFAULT_DAMPING
    friction: float = 0.8
    tangential_stiffness: float = _DEFAULT_STIFFNESS
    tangential_damping: float = _DEFAULT_DAMPING

    def __post_init__(self) -> None:
        """Reject non-physical values."""
        check_fields(self)  # types and finiteness (pinhop.validation)
        for name in ("stiffness", "tangential_stiffness"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"GroundParameters.{name} must be > 0, got {value}")
        for name in ("damping", "tangential_damping", "friction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigurationError(f"GroundParameters.{name} must be >= 0, got {value}")

    @classmethod
    def critically_damped(
        cls, stiffness: float, mass: float = _ROBOT_MASS, friction: float = 0.8
    ) -> GroundParameters:
        """Ground of stiffness ``k`` with ``c = 2 sqrt(k mass)`` in both directions."""
        if not (math.isfinite(mass) and mass > 0.0):
            raise ConfigurationError(f"mass must be > 0, got {mass}")
        if not (math.isfinite(stiffness) and stiffness > 0.0):
            raise ConfigurationError(f"stiffness must be > 0, got {stiffness}")
        damping = 2.0 * math.sqrt(stiffness * mass)
        return cls(stiffness, damping, friction, stiffness, damping)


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

    Args:
        parameters: Ground parameters.
        terrain: Height profile (flat at 0 by default).
    """

    def __init__(
        self, parameters: GroundParameters | None = None, terrain: Terrain | None = None
    ) -> None:
        self.parameters = parameters if parameters is not None else GroundParameters()
        self.terrain: Terrain = terrain if terrain is not None else FlatTerrain()

    def clearance(self, foot: np.ndarray) -> float:
        """Height of the foot above the terrain under it, ``y_F - h(x_F)`` [m]."""
        return float(foot[1]) - self.terrain.height(float(foot[0]))

    def penetration(self, foot: np.ndarray) -> float:
        """Distance d of the foot below the local surface line [m] (> 0 when penetrating)."""
        x = float(foot[0])
        _, ny, _, _ = surface_frame(self.terrain, x)
        return (self.terrain.height(x) - float(foot[1])) * ny

    def normal_trial(self, foot: np.ndarray, velocity: np.ndarray) -> float:
        """``k d + c d_dot`` [N] before the unilateral clip (negative: no force)."""
        x = float(foot[0])
        nx, ny, _, _ = surface_frame(self.terrain, x)
        d = (self.terrain.height(x) - float(foot[1])) * ny
        d_dot = -(nx * float(velocity[0]) + ny * float(velocity[1]))
        p = self.parameters
        return p.stiffness * d + p.damping * d_dot

    def psi(self, foot: np.ndarray, velocity: np.ndarray) -> float:
        """Contact function ``psi = k d + min(c d_dot, 0)`` [N].

        Continuous in the state and positive exactly while the ground pushes
        (``d > 0`` and ``k d + c d_dot > 0``): touch-down is psi rising through 0 (at d = 0
        for a foot coming from above), take-off psi falling through 0.
        """
        x = float(foot[0])
        nx, ny, _, _ = surface_frame(self.terrain, x)
        d = (self.terrain.height(x) - float(foot[1])) * ny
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
        frame = surface_frame(self.terrain, x)
        nx, ny, tx, ty = frame
        d = (self.terrain.height(x) - y) * ny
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
        x = float(foot[0])
        _, _, tx, ty = surface_frame(self.terrain, x)
        s = tx * (float(foot[0]) - float(anchor[0])) + ty * (float(foot[1]) - float(anchor[1]))
        s_cap = p.friction * max(normal, 0.0) / p.tangential_stiffness
        if abs(s) <= s_cap:
            return anchor
        shift = s - math.copysign(s_cap, s)
        return np.array([float(anchor[0]) + shift * tx, float(anchor[1]) + shift * ty])
