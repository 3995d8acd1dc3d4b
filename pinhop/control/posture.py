"""A minimal controller: PD about a fixed posture, with the ZMP truncation."""

from __future__ import annotations

import functools
from dataclasses import dataclass

from pinhop.control.command import JointCommand
from pinhop.control.observation import Observation
from pinhop.control.schedule import CommandSchedule, ReferenceTable


@dataclass(frozen=True)
class HoldPostureController:
    """PD about a fixed posture (ankle, knee, hip angles), with the ZMP truncation.

    A minimal controller: it holds ``posture`` with gains ``kp, kd`` and, when
    ``foot_length = (l_F1, l_F2)`` is given, bounds the ankle torque to
    ``(-l_F2 R_y, l_F1 R_y)`` from the measured normal force. Useful to stand the robot, to
    drop it, and to test a backend.

    Attributes:
        posture: Target (theta1, theta12, theta23) [rad].
        kp: Proportional gains [N m/rad] (scalar or 3 values).
        kd: Derivative gains [N m s/rad] (scalar or 3 values).
        foot_length: (l_F1, l_F2) [m] for the ZMP truncation; None to skip it.
    """

    posture: tuple[float, float, float]
    kp: float | tuple[float, float, float] = 400.0
    kd: float | tuple[float, float, float] = 40.0
    foot_length: tuple[float, float] | None = None

    def reset(self, observation: Observation) -> None:
        """Nothing to reset: the controller has no state."""

    def schedule(self, observation: Observation) -> CommandSchedule:
        """The posture held for as long as the run lasts (one schedule, built once)."""
        return self._schedule

    @functools.cached_property
    def _schedule(self) -> CommandSchedule:
        command = JointCommand(q_ref=self.posture, kp=self.kp, kd=self.kd)  # validates
        window = None
        if self.foot_length is not None:
            window = (-self.foot_length[1], self.foot_length[0])
        # a constant table: its start time does not matter
        return CommandSchedule(
            0.0, ReferenceTable.constant(command.q_ref), command.kp, command.kd, window
        )

    def command(self, observation: Observation) -> JointCommand:
        """PD about :attr:`posture`, ankle torque bounded by the ZMP condition."""
        return self.schedule(observation).command(observation)
