"""Robot description (URDF via Pinocchio), coordinate mapping and the paper's equations."""

from pinhop.model.robot import LinkParameters, Robot, RobotParameters, load_robot

__all__ = ["LinkParameters", "Robot", "RobotParameters", "load_robot"]
