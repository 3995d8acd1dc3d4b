"""The constraints a hop must satisfy, the limits they are checked against, their margins.

Every constraint has a *normalised margin*: the worst slack along the hop divided by a scale
named below, so that ``margin >= 0`` means satisfied everywhere, ``margin < 0`` violated, and
margins of different kinds compare (the sweep ranks hops by their smallest margin).

=====================  =====================================================  ================
constraint             checked quantity (worst sample)                        scale
=====================  =====================================================  ================
``flight_time``        T_fl > 0: X_G^td - X_G^to (eq. 12)                      lambda
``stance_time``        T_st > 0 (eq. 28)                                       lambda / nu
``zmp_toe``            x_ZMP <= l_F1 in stance (eq. 29)                        l_F1
``zmp_heel``           x_ZMP >= -l_F2 in stance (eq. 30, sign corrected)       l_F2
``friction``           abs(R_x) <= f R_y in stance                             f
``normal_force``       R_y > 0 in stance (R_y / (1 - t/T_st), see limits.py)   M g
``impact_percussion``  P_F^y > 0 at touch-down (the ground pushes)             M nu
``impact_friction``    abs(P_F^x) <= f P_F^y (the foot does not slip at impact) f
``<joint>_torque``     abs(tau) <= effort limit, flight and stance             the limit
``<joint>_speed``      abs(joint rate) <= velocity limit                       the limit
``<joint>_power``      abs(tau * rate) <= power limit                          the limit
``knee_range``         URDF position limits of the knee, flight and stance     half the range
``hip_range``          URDF position limits of the hip                         half the range
``foot_clearance``     the ankle F above the terrain in flight, up to a dip    the dip tolerance
                       of ``ground_tolerance`` (the planner's 1 mm)
``leg_clearance``      knee and hip above the foothold in stance               l_1
=====================  =====================================================  ================

``<joint>`` is ``ankle`` (stance only: the foot is massless and free in flight), ``knee`` and
``hip``. A margin of 1 means "a whole scale away" (e.g. zero torque); the clearance and
range margins are at most 1.

Limits come from the robot: knee and hip torque and speed from the URDF (Pinocchio's
``model.effortLimit`` and ``model.velocityLimit``, the same numbers the simulator saturates
at). The ankle actuator drives the planar root's rotation, which the URDF cannot bound:
its torque limit is :class:`~pinhop.planning.limits.ActuatorLimits`'s 100 N m and its speed
limit the knee's. Power limits are ActuatorLimits' 1 kW per drive.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from pinhop.errors import ConfigurationError
from pinhop.model.robot import Robot
from pinhop.planning.limits import DEFAULT_FRICTION, ActuatorLimits

JOINTS = ("ankle", "knee", "hip")

#: Constraint names in table order (the margin columns are ``margin_<name>``).
CONSTRAINTS: tuple[str, ...] = (
    "flight_time",
    "stance_time",
    "zmp_toe",
    "zmp_heel",
    "friction",
    "normal_force",
    "impact_percussion",
    "impact_friction",
    *(f"{j}_torque" for j in JOINTS),
    *(f"{j}_speed" for j in JOINTS),
    *(f"{j}_power" for j in JOINTS),
    "knee_range",
    "hip_range",
    "foot_clearance",
    "leg_clearance",
)

#: Where along the hop a constraint is checked: the stance before the flight (hop times
#: -T_st..0), the flight (0..T_fl), the touch-down impact (T_fl).
PHASES = ("stance", "flight", "impact")

#: Bigger than any finite limit: the URDF's "no limit" (Pinocchio stores DBL_MAX).
_NO_LIMIT = 1e300


@dataclass(frozen=True)
class FeasibilityLimits:
    """The numbers a hop is checked against. SI units, radians.

    Attributes:
        torque: (ankle, knee, hip) torque limits [N m].
        speed: (ankle, knee, hip) joint speed limits [rad/s].
        power: (ankle, knee, hip) power limits [W].
        knee_range: (lower, upper) knee angle theta12 [rad].
        hip_range: (lower, upper) hip angle theta23 [rad].
        friction: Coulomb coefficient f between foot and ground [-].
        ground_tolerance: Dip of the flying foot below the terrain the clearance tolerates
            [m] (the flight planner's default: with Ydot_F^td = 0 and Yddot_F^td < 0 the foot
            rises into its foothold from ~0.1 mm below).
        edge_setback: Where the terrain steps from the take-off height to the foothold's
            when delta != 0: this far behind the foothold [m] (default the heel length, so
            the whole foot lands on the new level).
    """

    torque: tuple[float, float, float]
    speed: tuple[float, float, float]
    power: tuple[float, float, float]
    knee_range: tuple[float, float]
    hip_range: tuple[float, float]
    friction: float = DEFAULT_FRICTION
    ground_tolerance: float = 1e-3
    edge_setback: float = 0.05

    def __post_init__(self) -> None:
        """Reject non-positive limits and empty ranges."""
        for name in ("torque", "speed", "power"):
            values = getattr(self, name)
            # x > 0 is False for NaN; inf is a drive without that limit
            if len(values) != 3 or not all(x > 0.0 for x in values):
                raise ConfigurationError(
                    f"FeasibilityLimits.{name} must be 3 positive numbers (ankle, knee, hip; "
                    f"inf: no limit), got {values}"
                )
        for name in ("knee_range", "hip_range"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ConfigurationError(f"FeasibilityLimits.{name} must be lo < hi, got {lo, hi}")
        for name in ("friction", "ground_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"FeasibilityLimits.{name} must be positive, got {value}")
        if not (math.isfinite(self.edge_setback) and self.edge_setback >= 0.0):
            raise ConfigurationError(
                f"FeasibilityLimits.edge_setback must be >= 0 m, got {self.edge_setback}"
            )

    @classmethod
    def from_robot(
        cls,
        robot: Robot,
        actuators: ActuatorLimits | None = None,
        friction: float = DEFAULT_FRICTION,
        ground_tolerance: float = 1e-3,
        edge_setback: float | None = None,
    ) -> FeasibilityLimits:
        """The limits of ``robot``: URDF effort, velocity and position limits of knee and hip.

        Args:
            robot: The robot.
            actuators: Ankle torque and the power limits (default :class:`ActuatorLimits`);
                its knee and hip torques are not used (the URDF's are).
            friction: Coulomb coefficient [-].
            ground_tolerance: Tolerated dip of the flying foot below the terrain [m].
            edge_setback: Step edge this far behind the foothold [m] (None: heel length).
        """
        actuators = ActuatorLimits() if actuators is None else actuators
        model = robot.model
        torque, speed, ranges = [actuators.ankle_torque], [], []
        for joint in ("knee", "hip"):
            jmodel = model.joints[model.getJointId(joint)]
            iv, iq = jmodel.idx_v, jmodel.idx_q
            effort, velocity = float(model.effortLimit[iv]), float(model.velocityLimit[iv])
            for label, value in (("effort", effort), ("velocity", velocity)):
                if not value > 0.0:
                    raise ConfigurationError(
                        f"URDF joint '{joint}': {label} limit must be positive for the "
                        f"feasibility checks, got {value}"
                    )
            # Pinocchio's "unset" (the largest double) and inf: no limit, as in the simulator
            effort = math.inf if effort >= _NO_LIMIT else effort
            velocity = math.inf if velocity >= _NO_LIMIT else velocity
            torque.append(effort)
            speed.append(velocity)
            lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            ranges.append((float(lo), float(hi)))
        speed.insert(0, speed[0])  # the ankle drive: no URDF value, the knee's
        return cls(
            torque=(torque[0], torque[1], torque[2]),
            speed=(speed[0], speed[1], speed[2]),
            power=actuators.powers,
            knee_range=ranges[0],
            hip_range=ranges[1],
            friction=friction,
            ground_tolerance=ground_tolerance,
            edge_setback=robot.params.heel_length if edge_setback is None else edge_setback,
        )

    def as_dict(self) -> dict:
        """JSON-ready values."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}
