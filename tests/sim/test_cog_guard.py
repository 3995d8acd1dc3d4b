"""The compiled low-COG check's first look: a cheap COG that must agree with Pinocchio's."""

import numpy as np
import pinocchio as pin
import pytest

from pinhop.sim import native
from pinhop.sim.simulator import COMPILED, Simulator


@pytest.fixture(scope="module")
def compiled_model(robot):
    return COMPILED.model(Simulator(robot).settings())[0]


def test_cheap_cog_is_pinocchios_to_round_off(robot, compiled_model):
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(200):
        theta1 = rng.uniform(-np.pi, np.pi)
        q = np.array([rng.uniform(-5, 5), rng.uniform(-1, 2), np.cos(theta1), np.sin(theta1),
                      rng.uniform(-3, 3), rng.uniform(-3, 3)])
        x, y, error = compiled_model.cog_estimate(q)
        exact = pin.centerOfMass(model, data, q)
        worst = max(worst, abs(x - exact[0]), abs(y - exact[1]))
    # the check trusts it only 1 mm away from its threshold and only when the error measured
    # at the build is below 1e-12 m: both far beyond round-off
    assert error < 1e-12
    assert worst < 1e-12


def test_a_chain_that_is_not_planar_never_uses_it(robot):
    model = robot.model.copy()
    tilted = model.jointPlacements[2]
    model.jointPlacements[2] = pin.SE3(pin.utils.rotate("x", 0.3), tilted.translation)
    shape = Simulator(robot).terrain.profile()
    pieces = [np.asarray(getattr(shape, name), dtype=float)
              for name in ("edges", "ref", "base", "slope")]
    compiled = native.NativeModel(model, *pieces)
    assert compiled.cog_estimate(pin.neutral(model))[2] == np.inf
