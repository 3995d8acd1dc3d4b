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
from pinhop.model.robot import Robot, load_robot
from pinhop.sim.terrain import StepTerrain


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


def tilted_robot(tilt_g: float) -> Robot:
    """The robot with gravity tilted forward: standing on flat ground loads the foot
    tangentially by M g sin(tilt), like standing on a slope."""
    robot = load_robot()
    g = robot.params.gravity
    robot.model.gravity.linear = np.array([g * math.sin(tilt_g), -g * math.cos(tilt_g), 0.0])
    return robot


def riser_approach(robot: Robot) -> tuple[np.ndarray, np.ndarray, StepTerrain]:
    """``(q0, v0, terrain)``: standing 5 cm up, moving forward at 0.6 m/s, so that the foot
    meets the riser of a 1.8 cm step at x = 0.21 m below its top: the toe (0.15 m ahead of
    the ankle) passes the edge 1 mm above the lower level and the foot lands with it 6 mm
    into the step."""
    q0 = standing_configuration(robot, height=0.05)
    v0 = np.zeros(5)
    c, s = q0[2], q0[3]
    v0[:2] = np.array([[c, s], [-s, c]]) @ np.array([0.6, 0.0])
    return q0, v0, StepTerrain(edges=[0.21], heights=[0.0, 0.018])


def unlimited_drives(robot: Robot) -> Robot:
    """The robot with the knee and hip drives unlimited (infinite efforts), for tests
    of the integrator with gains far beyond what the drives deliver."""
    import dataclasses

    import pinocchio as pin

    model = pin.Model(robot.model)
    model.effortLimit = np.full(model.nv, np.inf)
    return dataclasses.replace(robot, model=model)
