"""Helpers shared by the simulator tests (states and small controllers)."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from pinhop.control.interface import (
    HoldPostureController,
    JointCommand,
    Observation,
    joint_positions,
)
from pinhop.model.analytic import cog_offset
from pinhop.model.coordinates import paper_to_q
from pinhop.model.robot import Robot


def standing_configuration(
    robot: Robot, cog_ahead: float = 0.03, height: float = 0.0
) -> np.ndarray:
    """Knee 42 deg, body upright, hip chosen so the COG is ``cog_ahead`` ahead of the ankle."""
    params = robot.params
    knee, body = math.radians(42.0), math.radians(90.0)
    hip = brentq(lambda h: cog_offset(params, knee, h, body)[0] - cog_ahead, -1.5, 0.5)
    return paper_to_q(knee, hip, body, 0.0, height)


def posture_controller(
    robot: Robot, q: np.ndarray, kp: float = 3000.0, kd: float = 100.0
) -> HoldPostureController:
    """Holds the joint angles of ``q`` with the ZMP truncation."""
    params = robot.params
    return HoldPostureController(
        tuple(joint_positions(q)), kp=kp, kd=kd, foot_length=(params.toe_length, params.heel_length)
    )


class ConstantController:
    """Always the same command (for tests that need no feedback)."""

    def __init__(self, command: JointCommand) -> None:
        self._command = command
        self.resets = 0

    def reset(self, observation: Observation) -> None:
        self.resets += 1

    def command(self, observation: Observation) -> JointCommand:
        return self._command
