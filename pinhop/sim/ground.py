"""The "real" ground of the simulations: compliant, unilateral, with elasto-plastic friction.

This is deliberately not the planner's ground (rigid, inelastic impact, no slip): the paper
tests its algorithm on a parallel spring-damper ground (section 4), and so does pinhop.

The force acts at the ankle F; the massless foot's sole (heel ``l_F2`` behind F, toe
``l_F1`` ahead) meets the ground where it really is (docs/foot_contact.md): the surface
that carries the sole (:func:`pinhop.sim.terrain.sole_support`: over a gap the stone under
the heel or toe, at a step edge the higher step) gives the line ``h_c`` the penetration is
measured from and the window ``[-N behind, N ahead]`` of ankle torques the ground holds. A
torque outside it turns the foot about the support's end P (PIVOT mode: a strut from P to
F, ``F = f_a e - (tau / L) e_perp`` with ``f_a = max(0, k (L0 - L) - c L_dot)``), and a
foot turned more than :data:`TIP_LIMIT` has tipped. With ``n, t`` the carrying line's unit
normal and tangent, ``p, u`` the foot's position and velocity, the flat foot's force is:

* **Normal**: penetration ``d = (h_c(x_F) - y_F) n_y`` (the distance below the carrying
  surface line; with the whole sole on one surface, the terrain under the ankle),
  Kelvin-Voigt force ``f_n = max(0, k d + c d_dot)`` for ``d > 0`` and 0 otherwise. The
  ``max`` makes it unilateral: the ground pushes, never pulls, so the foot leaves when the
  force reaches zero (before the spring is fully unloaded, as damping would otherwise pull).
* **Tangential**: elasto-plastic stick. A tangential spring-damper anchored at the stick
  point ``a``, ``f_t = -k_t s - c_t s_dot`` with ``s = t . (p - a)``, capped at ``mu f_n``.
  While ``|f_t| <= mu f_n`` the anchor does not move, so the foot does not creep (a tanh or
  viscous regularisation creeps millimetres per stance); when the cap is reached the foot
  slides (``f_t = -sign(s_dot) mu f_n``) and the anchor is dragged along so that the spring
  stays at the cap.

The force law is computed by the compiled step (``pinhop/sim/native/src/ground.h``; its
slow Python oracle is ``tests/sim/oracle/ground.py``); this module holds its parameters.

Defaults (:class:`GroundParameters`): k = 1e6 N/m with damping critical for the mass of the
robot the simulator carries, ``c = 2 sqrt(k M)`` (the Table I robot's M = 11.661 kg gives
c = 6.83e3 N s/m), resolved by :meth:`GroundParameters.for_mass`. The flight planner lands the
foot tangentially (Ydot_F^td = 0), so a soft ground's rebound at take-off delays the next
touch-down and moves the footfall: an exploration measured 17 mm of step-length error at
k = 1e5 N/m and 1 mm at 1e6 N/m (damping near critical). The static sinkage at 1e6 N/m is
M g / k = 0.11 mm. Friction mu = 0.8 is a rubber sole on a dry floor (0.6-1.0); the paper
gives no value. The tangential spring has the normal's stiffness and damping, so the elastic
tangential deflection stays below mu M g / k_t ~ 0.1 mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from pinhop.errors import ConfigurationError
from pinhop.validation import check_fields

_DEFAULT_STIFFNESS = 1.0e6
#: A pivoting foot that has turned this far about the end of its support has tipped [rad]
#: (checked while the ZMP check, FailureCriteria.zmp_tolerance, is on).
TIP_LIMIT = math.radians(20.0)


def critical_damping(stiffness: float, mass: float) -> float:
    """``2 sqrt(k M)`` [N s/m]: the critical damping of a mass ``M`` on a spring ``k``."""
    return 2.0 * math.sqrt(stiffness * mass)


@dataclass(frozen=True)
class GroundParameters:
    """Parameters of the compliant ground (see the module docstring for the model).

    Attributes:
        stiffness: Normal stiffness k [N/m].
        damping: Normal damping c [N s/m]; None: critical for the robot's mass on k.
        friction: Coulomb friction coefficient mu [-].
        tangential_stiffness: Stiffness k_t of the stick spring [N/m].
        tangential_damping: Damping c_t of the stick spring [N s/m]; None: critical for the
            robot's mass on k_t.
    """

    stiffness: float = _DEFAULT_STIFFNESS
    damping: float | None = None
    friction: float = 0.8
    tangential_stiffness: float = _DEFAULT_STIFFNESS
    tangential_damping: float | None = None

    def __post_init__(self) -> None:
        """Reject non-physical values."""
        check_fields(self)  # types and finiteness (pinhop.validation)
        for name in ("stiffness", "tangential_stiffness"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"GroundParameters.{name} must be > 0, got {value}")
        for name in ("damping", "tangential_damping", "friction"):
            value = getattr(self, name)
            if value is None and name != "friction":
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise ConfigurationError(f"GroundParameters.{name} must be >= 0, got {value}")

    @property
    def resolved(self) -> bool:
        """True when both dampings are numbers (no default left to resolve)."""
        return self.damping is not None and self.tangential_damping is not None

    def for_mass(self, mass: float) -> GroundParameters:
        """These parameters with each unset damping critical for ``mass`` [kg]."""
        if not (math.isfinite(mass) and mass > 0.0):
            raise ConfigurationError(f"mass must be > 0, got {mass}")
        damping = self.damping
        if damping is None:
            damping = critical_damping(self.stiffness, mass)
        tangential = self.tangential_damping
        if tangential is None:
            tangential = critical_damping(self.tangential_stiffness, mass)
        return replace(self, damping=damping, tangential_damping=tangential)

    @classmethod
    def critically_damped(
        cls, stiffness: float, mass: float | None = None, friction: float = 0.8
    ) -> GroundParameters:
        """Ground of stiffness ``k`` with ``c = 2 sqrt(k mass)`` in both directions.

        Args:
            stiffness: k = k_t [N/m].
            mass: The mass [kg]; None leaves the damping to the robot the simulator carries.
            friction: mu [-].
        """
        if not (math.isfinite(stiffness) and stiffness > 0.0):
            raise ConfigurationError(f"stiffness must be > 0, got {stiffness}")
        ground = cls(stiffness, None, friction, stiffness, None)
        return ground if mass is None else ground.for_mass(mass)
