"""The classic baseline: a Raibert-style hopping controller on pinhop's robot and interface.

Three decoupled loops (Raibert, *Legged Robots That Balance*, 1986), written for this
articulated leg (the "leg" is the line from the ankle F to the hip H, its length set by the
knee):

* **hopping height** by the stance thrust along the hip-foot line: in stance the knee holds
  its touch-down angle (a stiff virtual spring) while the leg compresses, and once it
  extends again the knee's reference straightens by ``thrust`` [rad], pushing along F-H;
* **forward speed** by foot placement: in flight the foot is placed ahead of the COG by
  ``x_f = xdot T_st / 2 + k (xdot - xdot_d)`` (T_st the last stance's duration), through
  the leg's inverse kinematics at the touch-down leg length;
* **attitude** by the hip in stance: the hip servos the body angle theta3 to ``theta3_d``;
  the ankle gives no torque (a point foot: the ZMP stays at the ankle);
* **step length** through the forward speed (Hodgins & Raibert, "Adjusting step length for
  rough terrain locomotion", 1991): to land the next foot ``lambda`` ahead, the desired
  speed is ``xdot_d = lambda / T_stride`` with the last stride's period.

It sees only :class:`~pinhop.control.interface.Observation` and answers
:class:`~pinhop.control.interface.JointCommand`, as pinhop's controller does, and runs in
the same simulator (called every control period: it hands over no schedules).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from pinhop.control.interface import JointCommand, Observation, joint_positions
from pinhop.errors import ConfigurationError
from pinhop.model.robot import Robot

FLIGHT, STANCE = 0, 1


@dataclass(frozen=True)
class RaibertSettings:
    """Gains and set points of :class:`RaibertController`.

    Attributes:
        speed_gain: k of the foot placement [s].
        thrust: Knee straightening at the bottom of the stance [rad].
        theta3_d: Body angle held in stance [rad].
        leg_length: Leg length F-H at touch-down [m] (None: the first take-off's).
        flight_kp: Knee and hip stiffness in flight [N m/rad].
        flight_kd: Their damping in flight [N m s/rad].
        stance_kp: Knee (leg spring) and hip (attitude) stiffness in stance [N m/rad].
        stance_kd: Their damping [N m s/rad].
        min_phase: Shortest flight or stance before a contact change counts [s].
    """

    speed_gain: float = 0.05
    thrust: float = 0.12
    theta3_d: float = math.radians(85.0)
    leg_length: float | None = None
    flight_kp: float = 2000.0
    flight_kd: float = 40.0
    stance_kp: tuple[float, float] = (4000.0, 600.0)
    stance_kd: tuple[float, float] = (40.0, 40.0)
    min_phase: float = 0.05

    def __post_init__(self) -> None:
        """Reject non-finite numbers."""
        for name in ("speed_gain", "thrust", "theta3_d", "flight_kp", "flight_kd", "min_phase"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigurationError(f"RaibertSettings.{name} must be finite")


@dataclass
class RaibertRecord:
    """One hop of the baseline: take-off and touch-down times, the foothold found."""

    index: int
    takeoff_time: float
    touchdown_time: float | None = None
    foothold: tuple[float, float] | None = None


@dataclass
class RaibertController:
    """Raibert-style hopping toward chosen footholds (module docstring).

    Args:
        robot: The robot.
        footholds: Foothold 0 (the take-off) to K [m]; the run ends at the K-th touch-down.
        q0: Configuration at the first take-off.
        v0: Velocity at the first take-off.
        stance_time: Stance duration assumed before one is measured [s].
        stride_time: Stride period assumed before one is measured [s].
        flight_time: Flight duration assumed before one is measured [s].
        settings: Gains and set points.
    """

    robot: Robot
    footholds: Sequence[tuple[float, float]]
    q0: np.ndarray
    v0: np.ndarray
    stance_time: float = 0.22
    stride_time: float = 0.42
    flight_time: float = 0.2
    settings: RaibertSettings = field(default_factory=RaibertSettings)
    name: str = "raibert"

    def __post_init__(self) -> None:
        """Derive the leg's geometry and the touch-down leg length."""
        if len(self.footholds) < 2:
            raise ConfigurationError("RaibertController needs the start and one foothold")
        p = self.robot.params
        self._l1, self._l2 = p.links[0].length, p.links[1].length
        self._data = self.robot.create_data()
        knee = float(self.q0[4])
        self._leg = self.settings.leg_length or self._leg_length(knee)
        self.records: list[RaibertRecord] = []
        self.done = False
        self.phase = FLIGHT

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The first take-off state (the same as pinhop's, for a fair comparison)."""
        return np.array(self.q0, dtype=float), np.array(self.v0, dtype=float)

    # -- geometry --------------------------------------------------------------------------

    def _leg_length(self, knee: float) -> float:
        l1, l2 = self._l1, self._l2
        return math.sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * math.cos(knee))

    def _ik(self, dx: float, dy: float) -> tuple[float, float]:
        """Absolute angles (theta1, theta2) of lower and upper leg for a hip at (dx, dy).

        (dx, dy) is measured from the foot; the knee is bent as the robot's (theta12 > 0).
        """
        l1, l2 = self._l1, self._l2
        r2 = dx * dx + dy * dy
        c = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        knee = math.acos(min(max(c, -1.0), 1.0))
        phi = math.atan2(dy, dx)
        beta = math.atan2(l2 * math.sin(knee), l1 + l2 * math.cos(knee))
        theta1 = phi - beta
        return theta1, theta1 + knee

    def _cog(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin.centerOfMass(self.robot.model, self._data, q, v)
        return self._data.com[0][:2].copy(), self._data.vcom[0][:2].copy()

    def _hip(self, q: np.ndarray) -> np.ndarray:
        theta1 = math.atan2(q[3], q[2])
        theta2 = theta1 + q[4]
        return np.array([
            q[0] + self._l1 * math.cos(theta1) + self._l2 * math.cos(theta2),
            q[1] + self._l1 * math.sin(theta1) + self._l2 * math.sin(theta2),
        ])

    # -- Controller protocol ---------------------------------------------------------------

    def reset(self, observation: Observation) -> None:
        """Start in the first flight."""
        self.records = [RaibertRecord(0, observation.time)]
        self.done = False
        self.phase = FLIGHT
        self._phase_start = observation.time
        self._last_foot = tuple(float(x) for x in self.footholds[0])
        self._knee_td = float(self.q0[4])
        self._extending = False
        self._last_leg = self._leg
        self._last_touchdown: float | None = None
        self._target: float | None = None

    def _desired_speed(self, k: int) -> float:
        """xdot_d for the stride after touch-down k.

        The step from where the foot will be (the chosen foothold k) to the next chosen one,
        over the last stride's period.
        """
        if k + 1 >= len(self.footholds):
            return (self.footholds[-1][0] - self.footholds[-2][0]) / self.stride_time
        return (self.footholds[k + 1][0] - self.footholds[k][0]) / self.stride_time

    def command(self, observation: Observation) -> JointCommand:
        """The joint command (switches phase on contact changes first)."""
        if not self.records:
            self.reset(observation)
        t = observation.time
        q, v = np.asarray(observation.q), np.asarray(observation.v)
        elapsed = t - self._phase_start
        s = self.settings
        if self.phase == FLIGHT and observation.contact.in_contact and elapsed > s.min_phase:
            record = self.records[-1]
            record.touchdown_time = t
            self.flight_time = t - record.takeoff_time
            record.foothold = (float(observation.contact.foot[0]),
                               float(observation.contact.foot[1]))
            if self._last_touchdown is not None:
                self.stride_time = t - self._last_touchdown
            self._last_touchdown = t
            self.phase, self._phase_start = STANCE, t
            self._knee_td = float(q[4])
            self._extending = False
            self._last_leg = self._leg_length(float(q[4]))
            if len(self.records) >= len(self.footholds) - 1:
                self.done = True
        elif self.phase == STANCE and not observation.contact.in_contact and elapsed > s.min_phase:
            self.stance_time = t - self._phase_start
            self.phase, self._phase_start = FLIGHT, t
            self._target = None
            self.records.append(RaibertRecord(len(self.records), t))
        joints = joint_positions(q)
        theta3 = float(joints[0] + joints[1] + joints[2])
        rates = np.array([v[2], v[3], v[4]])
        theta3_dot = float(rates.sum())
        if self.phase == FLIGHT:
            cog, vcog = self._cog(q, v)
            k = len(self.records)  # this flight lands on chosen foothold k
            xdot_d = self._desired_speed(k)
            x_f = vcog[0] * self.stance_time / 2.0 + s.speed_gain * (vcog[0] - xdot_d)
            hip = self._hip(q)
            if self._target is None and vcog[1] <= 0.0:
                # at the apex: the foot's world target, x_f ahead of where the COG will be at
                # touch-down (half the last flight later), held from here on so that the
                # foot's ground speed is about zero when it lands (no sliding in)
                self._target = cog[0] + vcog[0] * 0.5 * self.flight_time + x_f
            foot_x = self._target if self._target is not None else cog[0] + x_f
            dx = hip[0] - foot_x
            dy = math.sqrt(max(self._leg * self._leg - dx * dx, 1e-6))
            theta1, theta2 = self._ik(dx, dy)
            q_ref = [joints[0], theta2 - theta1, theta3 - theta2]
            return JointCommand(
                q_ref=q_ref, v_ref=[0.0, 0.0, 0.0],
                kp=[0.0, s.flight_kp, s.flight_kp], kd=[0.0, s.flight_kd, s.flight_kd],
            )
        # stance: leg spring + thrust on the knee, attitude on the hip, no ankle torque
        leg = self._leg_length(float(q[4]))
        if not self._extending and leg > self._last_leg + 1e-6:
            self._extending = True  # past the bottom: thrust
        self._last_leg = leg
        knee_ref = self._knee_td - (s.thrust if self._extending else 0.0)
        hip_ref = float(joints[2]) + (s.theta3_d - theta3)
        return JointCommand(
            q_ref=[joints[0], knee_ref, hip_ref],
            v_ref=[0.0, 0.0, float(rates[2]) - theta3_dot],
            kp=[0.0, s.stance_kp[0], s.stance_kp[1]], kd=[0.0, s.stance_kd[0], s.stance_kd[1]],
        )


def raibert_for_schedule(robot: Robot, schedule: object) -> RaibertController:
    """The baseline for a schedule of hops (``schedule.footholds``, ``schedule.hops``).

    It starts from pinhop's first take-off state for its first hop.
    """
    from pinhop.control.hopping import HoppingController

    hops = list(schedule.hops)  # type: ignore[attr-defined]
    footholds = list(schedule.footholds)  # type: ignore[attr-defined]
    first = HoppingController(robot, hops[:1], takeoff_foot=footholds[0])
    q0, v0 = first.initial_state()
    return RaibertController(robot, footholds, q0, v0)
