"""Fixtures of the model-layer tests: the hopper, seeded random states, a second robot."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pinhop.model.coordinates import paper_to_a, paper_to_q, paper_to_v
from pinhop.model.robot import Robot, load_robot

#: Number of random states per cross-check (issue 2 asks for at least 200).
N_STATES = 250


@dataclass(frozen=True)
class PaperState:
    """One random state in the paper's coordinates and in Pinocchio's.

    Attributes:
        p: (X_F, Y_F, theta12, theta23, theta3) [m, rad].
        pdot: Their first time derivatives [m/s, rad/s].
        pddot: Their second time derivatives [m/s^2, rad/s^2].
        q: Pinocchio configuration (nq = 6).
        v: Pinocchio velocity (nv = 5).
        a: Pinocchio acceleration dv/dt (nv = 5).
    """

    p: np.ndarray
    pdot: np.ndarray
    pddot: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


def _random_paper_states(robot: Robot, count: int, seed: int) -> list[PaperState]:
    rng = np.random.default_rng(seed)
    model = robot.model
    knee = model.joints[model.getJointId("knee")].idx_q
    hip = model.joints[model.getJointId("hip")].idx_q
    states = []
    for _ in range(count):
        theta12 = rng.uniform(model.lowerPositionLimit[knee], model.upperPositionLimit[knee])
        theta23 = rng.uniform(model.lowerPositionLimit[hip], model.upperPositionLimit[hip])
        # theta1 in (-pi, pi) so that q_to_paper's atan2 returns the same branch
        theta1 = rng.uniform(-0.99 * np.pi, 0.99 * np.pi)
        p = np.array(
            [*rng.uniform(-2.0, 2.0, size=2), theta12, theta23, theta1 + theta12 + theta23]
        )
        # rates and accelerations of the size a hopping robot sees (and larger)
        pdot = np.concatenate([rng.normal(scale=2.0, size=2), rng.normal(scale=5.0, size=3)])
        pddot = np.concatenate([rng.normal(scale=20.0, size=2), rng.normal(scale=50.0, size=3)])
        q = paper_to_q(p[2], p[3], p[4], p[0], p[1])
        v = paper_to_v(q, *pdot)
        a = paper_to_a(q, v, *pddot)
        states.append(PaperState(p=p, pdot=pdot, pddot=pddot, q=q, v=v, a=a))
    return states


@pytest.fixture(scope="session")
def robot() -> Robot:
    """The planar hopper shipped with pinhop."""
    return load_robot()


@pytest.fixture(scope="session")
def paper_states(robot: Robot) -> list[PaperState]:
    """N_STATES seeded random states within the joint limits."""
    return _random_paper_states(robot, N_STATES, seed=42)


def _double_pendulum_urdf() -> Path:
    """The double pendulum of example-robot-data.

    example-robot-data >= 4.4 ships only the robot files; its Python loader moved to the
    separate ``example-robot-data-loaders``. Use the loader when installed, otherwise find
    the same URDF (the one ``load("double_pendulum")`` opens) among the distribution's files.
    """
    try:
        from example_robot_data.robots_loader import DoublePendulumLoader
    except ImportError:
        pass
    else:
        return Path(DoublePendulumLoader().df_path)
    suffix = "double_pendulum_description/urdf/double_pendulum.urdf"
    dist = metadata.distribution("example-robot-data")
    matches = [f for f in dist.files or () if str(f).endswith(suffix)]
    assert matches, f"example-robot-data {dist.version} does not ship {suffix}"
    return Path(str(dist.locate_file(matches[0])))


@pytest.fixture(
    scope="session", params=["double_pendulum", "double_pendulum_free_flyer", "planar_hopper"]
)
def generic_model(request: pytest.FixtureRequest) -> pin.Model:
    """A model for the generic helpers of pinhop.model.dynamics.

    example-robot-data's double pendulum (bolted down, and on a free-flyer root, which makes
    every helper face a non-Euclidean configuration space and a non-zero linear momentum),
    and the hopper itself, so the helpers are not tuned to one model.
    """
    if request.param == "planar_hopper":
        return load_robot().model
    path = str(_double_pendulum_urdf())
    if request.param == "double_pendulum_free_flyer":
        return pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    return pin.buildModelFromUrdf(path)
