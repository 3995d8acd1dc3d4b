"""The controller interface: an observation in, joint commands out, for any physics engine.

A controller sees an :class:`Observation` (time, Pinocchio ``q, v`` in the URDF's
coordinates, and what the foot senses of the ground) and answers with a
:class:`JointCommand` for the three actuated joints, ordered (ankle, knee, hip):

* ankle: the lower leg's absolute angle ``theta1 = atan2(q[3], q[2])``, rate ``v[2]``.
  The foot is massless, so the ankle torque only acts through a foot standing on the
  ground: a backend applies it (to ``tau[2]``) in stance and drops it in flight.
* knee: ``theta12 = q[4]``, rate ``v[3]``; hip: ``theta23 = q[5]``, rate ``v[4]``.

The command is a feed-forward torque plus a PD law around references,
``tau = tau_ff + kp (q_ref - q) + kd (v_ref - v)``, evaluated by the backend as if it ran in
the actuator (as the servo drives of real robots do). Handing the gains to the backend
instead of a bare torque lets a simulator treat the stiff PD terms implicitly, and lets it
interpolate the references within a control period (``q_ref + v_ref (t - time)``). A backend
that only takes torques calls :meth:`JointCommand.torque` at every step.

A controller may also hand over its commands for a whole stretch of time as a
:class:`CommandSchedule` (a :class:`ReferenceTable` of the phase, the gains, the ZMP window
and an optional :class:`SinkageCompensation`): a :class:`ScheduledController`. A backend
then evaluates the commands itself at every step and calls back only at contact events and
when the schedule expires; pinhop's compiled backend (:mod:`pinhop.sim.native`) needs this.

Nothing here depends on pinhop's simulator: :class:`Controller` is a Protocol, and the two
helpers :func:`joint_positions` and :func:`joint_velocities` are all a foreign loop needs.

This module holds the two protocols and re-exports the rest, one concept per module:
:mod:`~pinhop.control.observation` (what a controller sees), :mod:`~pinhop.control.command`
(its answer), :mod:`~pinhop.control.schedule` (reference tables and schedules),
:mod:`~pinhop.control.sinkage` and :mod:`~pinhop.control.posture` (a minimal controller).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from pinhop.control.command import JointCommand, validated_zmp_window
from pinhop.control.observation import (
    ANKLE,
    HIP,
    JOINT_NAMES,
    KNEE,
    VELOCITY_INDICES,
    ContactInfo,
    Observation,
    joint_positions,
    joint_velocities,
    wrap_angle,
)
from pinhop.control.posture import HoldPostureController
from pinhop.control.schedule import CommandSchedule, ReferenceTable
from pinhop.control.sinkage import SinkageCompensation

__all__ = [
    "ANKLE",
    "HIP",
    "JOINT_NAMES",
    "KNEE",
    "VELOCITY_INDICES",
    "CommandSchedule",
    "ContactInfo",
    "Controller",
    "HoldPostureController",
    "JointCommand",
    "Observation",
    "ReferenceTable",
    "ScheduledController",
    "SinkageCompensation",
    "joint_positions",
    "joint_velocities",
    "validated_zmp_window",
    "wrap_angle",
]


@runtime_checkable
class Controller(Protocol):
    """What a backend drives: observations in, joint commands out."""

    def reset(self, observation: Observation) -> None:
        """Start a run from ``observation`` (clears any state of a previous run)."""
        ...

    def command(self, observation: Observation) -> JointCommand:
        """The joint command to apply from ``observation.time`` until the next call."""
        ...



@runtime_checkable
class ScheduledController(Controller, Protocol):
    """A controller that can also hand over its commands as a :class:`CommandSchedule`.

    The promise: for every observation after ``schedule(observation)`` up to the next
    touch-down or take-off and before the schedule expires, :meth:`command` returns what
    the schedule's :meth:`CommandSchedule.command` returns.
    """

    def schedule(self, observation: Observation) -> CommandSchedule:
        """The schedule that applies from ``observation`` on."""
        ...

