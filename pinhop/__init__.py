"""pinhop: a one-legged hopping robot controller planned from objective locomotion parameters.

Quick start::

    import pinhop
    robot = pinhop.load_robot()
    print(robot)
"""

from pinhop.errors import (
    ConfigurationError,
    ContactError,
    InfeasibleHopError,
    ModelError,
    PinhopError,
    SimulationError,
)
from pinhop.model.coordinates import Shape
from pinhop.model.robot import Robot, RobotParameters, load_robot

__version__ = "0.1.0"

__all__ = [
    "ConfigurationError",
    "ContactError",
    "InfeasibleHopError",
    "ModelError",
    "PinhopError",
    "Robot",
    "RobotParameters",
    "Shape",
    "SimulationError",
    "load_robot",
]
