"""Run pinhop's unchanged hopping controller in MuJoCo, through the controller interface.

The robot is built here as an MJCF model from the parameters pinhop loads from its URDF
(link lengths, masses, COM positions and inertias, the foot's toe and heel lengths, the
actuator efforts), with what pinhop's own model leaves out: a **foot that has mass** (by
default 1 % of the robot's, a uniform bar from the heel to the toe, on an ankle hinge, its
mass taken out of the lower leg as if it sat at the ankle, see :func:`build_mjcf`) touching
the ground through **two contacts, a toe and a heel sphere**. The controller is
:class:`pinhop.control.hopping.HoppingController` with section 4.1's hops and its default
settings, keeping pinhop's nominal (massless-foot) model; it sees MuJoCo only through
:class:`~pinhop.control.interface.Observation` in and
:class:`~pinhop.control.interface.JointCommand` out. Nothing from ``pinhop.sim`` is imported.

The adapter (:class:`MujocoHopper`), i.e. what the interface needed on this engine:

* **Coordinates.** The model lives in MuJoCo's x-y plane with gravity along -y, so the
  paper's X-Y plane is MuJoCo's: a planar base of two slide joints (x, y) and a hinge
  (z) at the ankle F carries the lower leg, then the knee and hip hinges. MuJoCo's
  ``qpos = (X_F, Y_F, theta1, ankle, theta12, theta23)`` maps to Pinocchio's
  ``q = (X_F, Y_F, cos theta1, sin theta1, theta12, theta23)``; MuJoCo's world-frame
  ankle velocity is rotated into the lower-leg frame for Pinocchio's ``v``.
* **The ankle torque.** :class:`JointCommand`'s ankle torque acts on ``theta1``: the torque
  the foot, standing on the ground, exerts on the lower leg. MuJoCo's ankle motor turns
  the foot relative to the lower leg, so it applies the opposite, ``-tau_A`` (the lower
  leg then feels ``+tau_A``), clipped by the command's ZMP window with the measured
  normal force (:meth:`JointCommand.clip_ankle`).
* **The foot in flight.** pinhop's foot is massless: the controller commands no ankle
  torque in flight, and its plan assumes the foot lands flat. A foot with mass on a limp
  ankle would swing about its hinge as the leg moves, so in flight the adapter holds the
  foot level (absolute angle 0, the flat ground's slope) with a stiff PD servo of its
  own (:data:`FOOT_SERVO_BANDWIDTH`; from each lift-off it eases the foot to level over
  :data:`FOOT_LEVELLING_TIME`); its small reaction on the leg is a disturbance the
  controller does not model. In stance the ankle takes the controller's torque.
* **Contact and phases.** The foot is in contact while MuJoCo reports a toe or heel contact
  with the floor (the collision pass of the current state, ``mj_step1``); the ground
  reaction ``R`` is the sum of those contacts' forces on the foot, from the last solve (one
  step old: MuJoCo solves forces together with the step). The controller takes the first
  contact of a flight as the touch-down (its observation carries the velocity before any
  contact force acted) and ends the stance at its own planned take-off time; the adapter
  only switches the ankle between the foot servo (no contact) and the commanded torque
  (contact).
* **Control.** The command is evaluated at every MuJoCo step, as a servo drive would;
  knee and hip torques saturate at the URDF efforts.

Two contact settings (:data:`CONTACTS`): ``default``, MuJoCo's own soft contact (solref
(0.02, 1), solimp (0.9, 0.95, 0.001), pyramidal cone, friction 1); and ``stiff``, solref
(0.002, 1), solimp (0.95, 0.99, 0.001), elliptic cone. Both use the implicitfast integrator
at a 0.1 ms step (:data:`TIMESTEP`). MuJoCo's default 2 ms step is far too coarse for servo
gains of 1500 N m/rad on links of 0.01 kg m^2; and the hop-to-hop scatter of the steps
shrinks with the step (the touch-down is found on the step grid while the foot moves at up
to 0.9 m/s, and the soft contact is discretised with it): the default contact's last 10
steps scatter by 0.98 mm at 0.25 ms, 0.69 mm at 0.2 ms, 0.41 mm at 0.1 ms, 0.18 mm at
0.05 ms.

With issue 13's one robust profile (``--profile combined``,
:func:`pinhop.control.robust.combined_settings`) the default contact's soft take-off (the
COG leaves 0.06 - 0.10 m/s faster upward than planned, so every flight landed 17 - 18 ms
late) is caught by the take-off check of :mod:`pinhop.control.recovery`, which replans each
such flight to its own foothold from the averaged measured state.

Run it: ``python examples/mujoco_hopper.py [--contact default|stiff|both] [--hops 20]
[--profile default|combined] [--json]``. Headless; prints the step lengths between
successive touch-down footholds.
Needs the ``mujoco`` extra (``pip install -e ".[mujoco]"``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from pinhop.control.hopping import ControllerSettings, HoppingController
from pinhop.control.interface import (
    ContactInfo,
    Observation,
    joint_positions,
    joint_velocities,
)
from pinhop.control.robust import combined_settings
from pinhop.errors import ConfigurationError, ModelError, PinhopError
from pinhop.model.robot import Robot, load_robot
from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN
from pinhop.planning.sequence import HopSpec

#: Section 4.1's hop (the same spec as ``pinhop.experiments.paper.PAPER_HOP``).
PAPER_HOP = HopSpec(objective=PAPER_OBJECTIVE, takeoff=PAPER_TAKEOFF, touchdown=PAPER_TOUCHDOWN)
#: Foot mass as a fraction of the robot's (links 1-3) [-]; by default taken out of the lower leg.
FOOT_MASS_FRACTION = 0.01
#: Radius of the toe and heel contact spheres [m]; their lowest points lie on the sole,
#: the line through the ankle F along the foot, so F is at ground level in stance.
CONTACT_RADIUS = 0.005
#: Bandwidth of the adapter's foot servo in flight [rad/s] (critically damped).
FOOT_SERVO_BANDWIDTH = 1000.0
#: Time over which the foot servo brings a foot that lifted off tilted back to level [s].
FOOT_LEVELLING_TIME = 0.05
#: Integrator step [s].
TIMESTEP = 1e-4
#: Lowest COG height [m] before the run counts as a fall.
MIN_COG_HEIGHT = 0.3


@dataclass(frozen=True)
class ContactSetting:
    """MuJoCo contact parameters of the foot-floor contacts (None: MuJoCo's default).

    Attributes:
        name: Short name.
        solref: (timeconst [s], dampratio [-]) of the soft constraint.
        solimp: (dmin, dmax, width [m]) impedance.
        cone: Friction cone, "pyramidal" or "elliptic".
        friction: Sliding friction coefficient [-].
    """

    name: str
    solref: tuple[float, float] | None = None
    solimp: tuple[float, float, float] | None = None
    cone: str | None = None
    friction: float | None = None


#: The two contact settings: MuJoCo's defaults, and a stiff contact.
CONTACTS = {
    "default": ContactSetting("default"),
    "stiff": ContactSetting(
        "stiff", solref=(0.002, 1.0), solimp=(0.95, 0.99, 0.001), cone="elliptic"
    ),
}


def _numbers(values: object) -> str:
    return " ".join(f"{float(x):.12g}" for x in values)  # type: ignore[attr-defined]


def _inertial(model: pin.Model, joint_id: int, point_mass_at_origin: float = 0.0) -> str:
    """An MJCF <inertial> from the Pinocchio inertia of ``joint_id``'s body.

    With ``point_mass_at_origin`` > 0, that much mass is taken out at the body's origin (the
    joint): the rest, plus a point of that mass at the origin, is the Pinocchio body exactly
    (mass, COM and rotational inertia about any axis).
    """
    inertia = model.inertias[joint_id]
    mass, lever = float(inertia.mass), np.asarray(inertia.lever, dtype=float)
    tensor = np.asarray(inertia.inertia, dtype=float)
    if point_mass_at_origin > 0.0:
        # about the origin: I_O = I_G + m (|c|^2 E - c c^T); a point at O adds nothing there
        about_origin = tensor + mass * (lever @ lever * np.eye(3) - np.outer(lever, lever))
        mass = mass - point_mass_at_origin
        lever = lever * (mass + point_mass_at_origin) / mass
        tensor = about_origin - mass * (lever @ lever * np.eye(3) - np.outer(lever, lever))
        if mass <= 0.0 or np.linalg.eigvalsh(tensor).min() <= 0.0:
            raise ModelError(
                f"a foot of {point_mass_at_origin:.4g} kg cannot be taken out of the lower leg "
                "(its remaining inertia would not be positive): choose a lighter foot"
            )
    full = (tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2])
    return (
        f'<inertial pos="{_numbers(lever)}" mass="{mass:.12g}" '
        f'fullinertia="{_numbers(full)}"/>'
    )


def build_mjcf(
    robot: Robot,
    contact: ContactSetting,
    foot_mass_fraction: float = FOOT_MASS_FRACTION,
    timestep: float = TIMESTEP,
    foot_from_lower_leg: bool = True,
) -> str:
    """The MJCF text of the planar hopper with a massful foot.

    Args:
        robot: pinhop's robot; every length, mass, COM and inertia is read from it.
        contact: Contact parameters of the toe and heel spheres and the floor.
        foot_mass_fraction: Foot mass over the mass of links 1-3 [-], > 0.
        timestep: Integrator step [s].
        foot_from_lower_leg: Take the foot's mass out of the lower leg, as if it sat at the
            ankle F, so that the lower leg and foot weigh what Table I's link 1 weighs (the
            robot's mass stays the model's); False adds the foot to the robot.

    Returns:
        The model as MJCF XML.
    """
    if not (math.isfinite(foot_mass_fraction) and 0.0 < foot_mass_fraction < 0.2):
        raise ConfigurationError(
            f"foot_mass_fraction must be in (0, 0.2), got {foot_mass_fraction}"
        )
    params, model = robot.params, robot.model
    l_f1, l_f2 = params.toe_length, params.heel_length
    foot_mass = foot_mass_fraction * params.total_mass
    foot_length = l_f1 + l_f2
    # a uniform bar from the heel to the toe, 2 cm high and 6 cm wide (as the URDF's visual)
    foot_izz = foot_mass * (foot_length**2 + 0.02**2) / 12.0
    foot_iyy = foot_mass * (foot_length**2 + 0.06**2) / 12.0
    foot_ixx = foot_mass * (0.02**2 + 0.06**2) / 12.0
    knee, hip = model.getJointId("knee"), model.getJointId("hip")
    effort = model.effortLimit
    knee_effort, hip_effort = float(effort[model.idx_vs[knee]]), float(effort[model.idx_vs[hip]])
    contact_attrs = ""
    if contact.solref is not None:
        contact_attrs += f' solref="{_numbers(contact.solref)}"'
    if contact.solimp is not None:
        contact_attrs += f' solimp="{_numbers(contact.solimp)}"'
    if contact.friction is not None:
        contact_attrs += f' friction="{contact.friction:.12g} 0.005 0.0001"'
    cone = f' cone="{contact.cone}"' if contact.cone is not None else ""
    r = CONTACT_RADIUS
    return f"""<mujoco model="pinhop_planar_hopper">
  <compiler angle="radian"/>
  <option timestep="{timestep:.12g}" integrator="implicitfast"
          gravity="0 {-params.gravity:.12g} 0"{cone}/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" zaxis="0 1 0"
          contype="1" conaffinity="1"{contact_attrs}/>
    <body name="lower_leg">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_y" type="slide" axis="0 1 0"/>
      <joint name="theta1" type="hinge" axis="0 0 1"/>
      {_inertial(model, 1, foot_mass if foot_from_lower_leg else 0.0)}
      <body name="foot" euler="0 0 {-math.pi / 2:.17g}">
        <joint name="ankle" type="hinge" axis="0 0 1"/>
        <inertial pos="{(l_f1 - l_f2) / 2:.12g} 0 0" mass="{foot_mass:.12g}"
                  diaginertia="{foot_ixx:.12g} {foot_iyy:.12g} {foot_izz:.12g}"/>
        <geom name="toe" type="sphere" size="{r}" pos="{l_f1:.12g} {r} 0"
              contype="1" conaffinity="1"{contact_attrs}/>
        <geom name="heel" type="sphere" size="{r}" pos="{-l_f2:.12g} {r} 0"
              contype="1" conaffinity="1"{contact_attrs}/>
      </body>
      <body name="upper_leg" pos="{params.lower_leg.length:.12g} 0 0">
        <joint name="knee" type="hinge" axis="0 0 1"/>
        {_inertial(model, knee)}
        <body name="body" pos="{params.upper_leg.length:.12g} 0 0">
          <joint name="hip" type="hinge" axis="0 0 1"/>
          {_inertial(model, hip)}
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="ankle" joint="ankle"/>
    <motor name="knee" joint="knee" ctrllimited="true"
           ctrlrange="{-knee_effort:.12g} {knee_effort:.12g}"/>
    <motor name="hip" joint="hip" ctrllimited="true"
           ctrlrange="{-hip_effort:.12g} {hip_effort:.12g}"/>
  </actuator>
</mujoco>
"""


@dataclass
class MujocoRunResult:
    """What the MuJoCo run measured.

    Attributes:
        contact: Name of the contact setting.
        footholds: Ankle position (X_F, Y_F) at each touch-down, the first contact step of a
            flight [m].
        touchdown_times: Time of each touch-down [s].
        theta3_touchdown: Body angle at each touch-down [rad].
        foot_tilt_touchdown: Foot angle at each touch-down [rad] (0: level; the adapter's
            servo holds it there in flight).
        takeoff_foot: Ankle position at the first take-off [m].
        max_foot_tilt: Largest |foot angle| in stance [rad] (0: flat on the ground).
        max_sinkage: Deepest ankle position below the ground in stance [m].
        slides: How far the ankle moved along the ground from each touch-down to the
            following lift-off [m] (MuJoCo's soft friction lets a loaded foot creep).
        steps: MuJoCo steps taken.
        failure: Why the run stopped early, None if it completed.
    """

    contact: str
    footholds: list[tuple[float, float]] = field(default_factory=list)
    touchdown_times: list[float] = field(default_factory=list)
    theta3_touchdown: list[float] = field(default_factory=list)
    foot_tilt_touchdown: list[float] = field(default_factory=list)
    takeoff_foot: tuple[float, float] = (0.0, 0.0)
    max_foot_tilt: float = 0.0
    max_sinkage: float = 0.0
    slides: list[float] = field(default_factory=list)
    steps: int = 0
    failure: str | None = None

    @property
    def step_lengths(self) -> list[float]:
        """Horizontal distance between consecutive footholds [m], the first from take-off."""
        xs = [self.takeoff_foot[0]] + [f[0] for f in self.footholds]
        return [b - a for a, b in zip(xs[:-1], xs[1:], strict=True)]


class MujocoHopper:
    """The MuJoCo model and data, and the mapping to and from pinhop's interface.

    Args:
        robot: pinhop's robot (the parameters of the MJCF model).
        contact: Contact setting.
        foot_mass_fraction: Foot mass over the robot's [-].
        timestep: Integrator step [s].
        foot_from_lower_leg: See :func:`build_mjcf`.
    """

    def __init__(
        self,
        robot: Robot,
        contact: ContactSetting,
        foot_mass_fraction: float = FOOT_MASS_FRACTION,
        timestep: float = TIMESTEP,
        foot_from_lower_leg: bool = True,
    ) -> None:
        self.xml = build_mjcf(robot, contact, foot_mass_fraction, timestep, foot_from_lower_leg)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qpos = {
            name: int(m.jnt_qposadr[m.joint(name).id])
            for name in ("root_x", "root_y", "theta1", "ankle", "knee", "hip")
        }
        self._qvel = {
            name: int(m.jnt_dofadr[m.joint(name).id]) for name in self._qpos
        }
        self._foot_geoms = {m.geom("toe").id, m.geom("heel").id}
        self._root_body = m.body("lower_leg").id
        self.actuators = [m.actuator(name).id for name in ("ankle", "knee", "hip")]
        # critically damped servo of the foot's absolute angle, about the ankle hinge
        foot = m.body("foot").id
        lever = float(np.linalg.norm(m.body_ipos[foot]))
        inertia = float(m.body_inertia[foot][2]) + float(m.body_mass[foot]) * lever**2
        self.foot_inertia = inertia
        self.foot_kp = inertia * FOOT_SERVO_BANDWIDTH**2
        self.foot_kd = 2.0 * inertia * FOOT_SERVO_BANDWIDTH
        # the levelling reference: a quintic from the foot's state at lift-off to level
        self._levelling: tuple[float, float, float] = (0.0, 0.0, 0.0)  # t0, angle0, rate0
        self.reaction = np.zeros(2)  # ground reaction on the foot (world x, y), last solve
        self._force = np.zeros(6)

    # -- state -----------------------------------------------------------------------------

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Set MuJoCo's state from Pinocchio's ``(q, v)``, the foot level and not turning."""
        d, i, j = self.data, self._qpos, self._qvel
        theta1 = math.atan2(q[3], q[2])
        c, s = math.cos(theta1), math.sin(theta1)
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qpos[i["root_x"]], d.qpos[i["root_y"]] = q[0], q[1]
        d.qpos[i["theta1"]] = theta1
        d.qpos[i["ankle"]] = math.pi / 2 - theta1  # foot angle theta1 - pi/2 + ankle = 0
        d.qpos[i["knee"]], d.qpos[i["hip"]] = q[4], q[5]
        # Pinocchio's (vx, vy) is the ankle velocity in the lower-leg frame
        d.qvel[j["root_x"]] = c * v[0] - s * v[1]
        d.qvel[j["root_y"]] = s * v[0] + c * v[1]
        d.qvel[j["theta1"]] = v[2]
        d.qvel[j["ankle"]] = -v[2]
        d.qvel[j["knee"]], d.qvel[j["hip"]] = v[3], v[4]
        d.time = 0.0
        mujoco.mj_forward(self.model, d)

    def pinocchio_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio's ``(q, v)`` of the current MuJoCo state (the foot left out)."""
        d, i, j = self.data, self._qpos, self._qvel
        theta1 = float(d.qpos[i["theta1"]])
        c, s = math.cos(theta1), math.sin(theta1)
        xd, yd = float(d.qvel[j["root_x"]]), float(d.qvel[j["root_y"]])
        q = np.array([
            d.qpos[i["root_x"]], d.qpos[i["root_y"]], c, s, d.qpos[i["knee"]], d.qpos[i["hip"]]
        ])
        v = np.array([
            c * xd + s * yd, -s * xd + c * yd, d.qvel[j["theta1"]], d.qvel[j["knee"]],
            d.qvel[j["hip"]],
        ])
        return q, v

    def foot_angle(self) -> tuple[float, float]:
        """Absolute foot angle [rad] (0: level) and its rate [rad/s]."""
        d, i, j = self.data, self._qpos, self._qvel
        angle = d.qpos[i["theta1"]] - math.pi / 2 + d.qpos[i["ankle"]]
        rate = d.qvel[j["theta1"]] + d.qvel[j["ankle"]]
        return float(angle), float(rate)

    def lift_off(self) -> None:
        """Start levelling the foot from its current angle and rate (at each lift-off)."""
        angle, rate = self.foot_angle()
        self._levelling = (float(self.data.time), angle, rate)

    def foot_servo_torque(self) -> float:
        """The ankle motor's torque that keeps the flying foot level [N m].

        A critically damped PD on the foot's absolute angle about a reference that brings
        the foot from its state at lift-off to level (0 rad, at rest) in
        :data:`FOOT_LEVELLING_TIME` along a quintic, plus the reference's inertial torque:
        a step to level at lift-off would kick the leg (the kp of a 1000 rad/s servo
        turns a 2 degree tilt into 24 N m).
        """
        t0, angle0, rate0 = self._levelling
        duration = FOOT_LEVELLING_TIME
        s = min(max((float(self.data.time) - t0) / duration, 0.0), 1.0)
        # quintic with value angle0, slope rate0 at s = 0 and value, slope, curvature 0 at 1
        # (zero curvature at 0 too): p(s) = angle0 h0(s) + rate0 duration h1(s)
        h0 = 1 - 10 * s**3 + 15 * s**4 - 6 * s**5
        h1 = s - 6 * s**3 + 8 * s**4 - 3 * s**5
        dh0 = -30 * s**2 + 60 * s**3 - 30 * s**4
        dh1 = 1 - 18 * s**2 + 32 * s**3 - 15 * s**4
        ddh0 = -60 * s + 180 * s**2 - 120 * s**3
        ddh1 = -36 * s + 96 * s**2 - 60 * s**3
        ref = angle0 * h0 + rate0 * duration * h1
        ref_rate = angle0 * dh0 / duration + rate0 * dh1
        ref_acc = angle0 * ddh0 / duration**2 + rate0 * ddh1 / duration
        angle, rate = self.foot_angle()
        return (
            self.foot_kp * (ref - angle)
            + self.foot_kd * (ref_rate - rate)
            + self.foot_inertia * ref_acc
        )

    def in_contact(self) -> bool:
        """True while a toe or heel sphere touches the floor (after the collision pass)."""
        # only the floor and the two foot spheres collide (contype/conaffinity), so every
        # contact MuJoCo reports is a foot contact
        return self.data.ncon > 0

    def measure_reaction(self) -> None:
        """Store the ground reaction on the foot, world (x, y) [N], of the last solve."""
        d, total = self.data, np.zeros(3)
        for k in range(d.ncon):
            contact = d.contact[k]
            mujoco.mj_contactForce(self.model, d, k, self._force)
            # contact frame rows: normal first, pointing from geom1 to geom2; the force is
            # the one geom1 exerts on geom2
            world = contact.frame.reshape(3, 3).T @ self._force[:3]
            total += world if int(contact.geom[1]) in self._foot_geoms else -world
        self.reaction = total[:2]

    def observe(self, in_contact: bool, ankle_torque: float) -> Observation:
        """The controller's observation of the current state."""
        q, v = self.pinocchio_state()
        r_y = float(self.reaction[1])
        zmp = ankle_torque / r_y if in_contact and r_y > 1e-9 else None
        contact = ContactInfo(in_contact, q[0:2].copy(), self.reaction.copy(), zmp)
        return Observation(float(self.data.time), q, v, contact)

    def cog(self) -> np.ndarray:
        """World COG of the whole MuJoCo robot (foot included) [m]."""
        return np.asarray(self.data.subtree_com[self._root_body][:2])


def run_mujoco(
    contact: str | ContactSetting = "stiff",
    hops: int = 20,
    robot: Robot | None = None,
    foot_mass_fraction: float = FOOT_MASS_FRACTION,
    timestep: float = TIMESTEP,
    foot_from_lower_leg: bool = True,
    settings: ControllerSettings | None = None,
) -> MujocoRunResult:
    """Run ``hops`` hops of section 4.1 in MuJoCo with the unchanged HoppingController.

    Args:
        contact: A name of :data:`CONTACTS` or a :class:`ContactSetting`.
        hops: Number of flights (the run ends at the last touch-down).
        robot: pinhop's robot; default :func:`pinhop.model.robot.load_robot`.
        foot_mass_fraction: Foot mass over the robot's [-].
        timestep: Integrator step [s].
        foot_from_lower_leg: See :func:`build_mjcf`.
        settings: The controller's settings (default ``ControllerSettings()``).

    Returns:
        Footholds, touch-down times, body angles, and the failure if any.
    """
    setting = CONTACTS[contact] if isinstance(contact, str) else contact
    robot = robot if robot is not None else load_robot()
    controller = HoppingController(robot, [PAPER_HOP] * hops, settings)
    sim = MujocoHopper(robot, setting, foot_mass_fraction, timestep, foot_from_lower_leg)
    m, d = sim.model, sim.data
    q0, v0 = controller.initial_state()
    sim.set_state(q0, v0)
    result = MujocoRunResult(setting.name, takeoff_foot=(float(q0[0]), float(q0[1])))
    ankle, knee, hip = sim.actuators
    t_end = 3.0 * hops * PAPER_OBJECTIVE.step_length / PAPER_OBJECTIVE.velocity + 0.5
    min_flight = 0.05  # s airborne before a contact counts as a new touch-down
    airborne_since = 0.0
    was_in_contact = False
    ankle_torque = 0.0
    controller.reset(sim.observe(False, 0.0))
    while d.time < t_end:
        mujoco.mj_step1(m, d)  # kinematics and collisions of the current state
        touching = sim.in_contact()
        observation = sim.observe(touching, ankle_torque)
        if touching and not was_in_contact and d.time - airborne_since >= min_flight:
            result.footholds.append((float(observation.q[0]), float(observation.q[1])))
            result.touchdown_times.append(float(d.time))
            q = observation.q
            result.theta3_touchdown.append(math.atan2(q[3], q[2]) + q[4] + q[5])
            result.foot_tilt_touchdown.append(sim.foot_angle()[0])
        if not touching and was_in_contact:
            airborne_since = float(d.time)
            sim.lift_off()
            if result.footholds:
                result.slides.append(float(observation.q[0]) - result.footholds[-1][0])
        was_in_contact = touching
        try:
            command = controller.command(observation)
        except PinhopError as exc:
            result.failure = f"controller gave up at t = {d.time:.3f} s: {exc}"
            break
        if controller.done:
            break
        q_joint = joint_positions(observation.q)
        v_joint = joint_velocities(observation.v)
        tau = command.unclipped_torque(q_joint, v_joint)
        if touching:
            # the foot on the ground passes the ankle torque on to the lower leg
            ankle_torque = command.clip_ankle(float(tau[0]), float(sim.reaction[1]))
            d.ctrl[ankle] = -ankle_torque
            angle, _ = sim.foot_angle()
            result.max_foot_tilt = max(result.max_foot_tilt, abs(angle))
            result.max_sinkage = max(result.max_sinkage, -float(observation.q[1]))
        else:
            # the foot in flight: the adapter's servo keeps it level
            ankle_torque = 0.0
            d.ctrl[ankle] = sim.foot_servo_torque()
        d.ctrl[knee], d.ctrl[hip] = tau[1], tau[2]
        mujoco.mj_step2(m, d)  # forces, constraint solve, integration
        result.steps += 1
        sim.measure_reaction()
        if not np.isfinite(d.qpos).all():
            result.failure = f"MuJoCo state not finite at t = {d.time:.3f} s"
            break
        if sim.cog()[1] < MIN_COG_HEIGHT:
            result.failure = f"fell at t = {d.time:.3f} s (COG {sim.cog()[1]:.3f} m high)"
            break
    else:
        result.failure = f"did not finish {hops} hops in {t_end:.2f} s"
    if result.failure is None and len(result.footholds) != hops:
        result.failure = (
            f"{len(result.footholds)} touch-downs for {hops} flights (the foot bounced)"
        )
    return result


def main(argv: list[str] | None = None) -> int:
    """Command line: run the contact settings, print the step lengths."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument(
        "--contact", choices=(*CONTACTS, "both"), default="both", help="contact setting"
    )
    parser.add_argument("--hops", type=int, default=20, help="number of flights (default 20)")
    parser.add_argument(
        "--foot-mass", type=float, default=FOOT_MASS_FRACTION,
        help=f"foot mass over the robot's (default {FOOT_MASS_FRACTION})",
    )
    parser.add_argument(
        "--add-foot-mass", action="store_true",
        help="add the foot to the robot instead of taking its mass out of the lower leg",
    )
    parser.add_argument(
        "--profile", choices=("default", "combined"), default="default",
        help="controller settings: ControllerSettings() or pinhop.control.robust."
        "combined_settings() (issue 13's one robust profile)",
    )
    parser.add_argument("--json", action="store_true", help="also print one JSON line")
    args = parser.parse_args(argv)
    if args.hops < 1:
        parser.error("--hops must be >= 1")
    if not 0.0 < args.foot_mass < 0.2:
        parser.error("--foot-mass must be in (0, 0.2)")
    names = list(CONTACTS) if args.contact == "both" else [args.contact]
    summary = {}
    status = 0
    for name in names:
        try:
            result = run_mujoco(
                name, args.hops, foot_mass_fraction=args.foot_mass,
                foot_from_lower_leg=not args.add_foot_mass,
                settings=combined_settings() if args.profile == "combined" else None,
            )
        except PinhopError as exc:
            parser.error(str(exc))
        print(f"== MuJoCo {mujoco.__version__}, {name} contact")
        for k, (step, th3) in enumerate(
            zip(result.step_lengths, result.theta3_touchdown, strict=False)
        ):
            print(
                f"hop {k}: step length {1e3 * step:8.3f} mm, "
                f"theta3 at touch-down {math.degrees(th3):7.3f} deg"
            )
        slides = 1e3 * np.array(result.slides or [0.0])
        print(
            f"foot tilt in stance <= {math.degrees(result.max_foot_tilt):.3f} deg, "
            f"ankle below the ground <= {1e3 * result.max_sinkage:.3f} mm, "
            f"foot moved in stance {slides.min():+.3f} to {slides.max():+.3f} mm"
        )
        if result.failure is not None:
            print(f"FAILED: {result.failure}")
            status = 1
        summary[name] = {
            "step_lengths": result.step_lengths,
            "theta3_touchdown": result.theta3_touchdown,
            "foot_tilt_touchdown": result.foot_tilt_touchdown,
            "touchdown_times": result.touchdown_times,
            "max_foot_tilt": result.max_foot_tilt,
            "max_sinkage": result.max_sinkage,
            "slides": result.slides,
            "failure": result.failure,
        }
    if args.json:
        print(json.dumps(summary))
    return status


if __name__ == "__main__":
    sys.exit(main())
