import math

import numpy as np
import pytest
from oracle.ground import GroundModel

from pinhop.errors import ConfigurationError
from pinhop.sim.ground import GroundParameters
from pinhop.sim.simulator import Simulator


def test_default_damping_is_critical_for_the_robot_mass(robot):
    params = Simulator(robot).ground
    mass = robot.params.total_mass
    # documented default: c = 2 sqrt(k M) for the robot the simulator carries
    np.testing.assert_allclose(params.damping, 2.0 * math.sqrt(params.stiffness * mass), rtol=1e-12)
    np.testing.assert_allclose(params.tangential_damping, params.damping, rtol=1e-12)
    assert params.stiffness == 1e6 and GroundParameters().damping is None
    same = GroundParameters.critically_damped(params.stiffness, mass)
    np.testing.assert_allclose(same.damping, params.damping, rtol=1e-12)


def test_default_damping_follows_the_robot_it_carries(robot):
    # a heavier robot (a 5 kg payload on the body) gets its own critical damping
    import dataclasses

    import pinocchio as pin

    heavy_model = pin.Model(robot.model)
    heavy_model.inertias[3] = pin.Inertia(
        heavy_model.inertias[3].mass + 5.0, heavy_model.inertias[3].lever,
        heavy_model.inertias[3].inertia,
    )
    heavy = dataclasses.replace(robot, model=heavy_model)
    mass = float(pin.computeTotalMass(heavy_model))
    assert mass == pytest.approx(robot.params.total_mass + 5.0, rel=1e-3)
    ground = Simulator(heavy).ground
    np.testing.assert_allclose(ground.damping, 2.0 * math.sqrt(1e6 * mass), rtol=1e-12)
    # an explicit damping is kept
    assert Simulator(heavy, ground=GroundParameters(damping=123.0)).ground.damping == 123.0


@pytest.mark.parametrize("field", ["stiffness", "tangential_stiffness"])
def test_non_positive_stiffness_is_rejected(field):
    with pytest.raises(ConfigurationError, match=field):
        GroundParameters(**{field: 0.0})


@pytest.mark.parametrize("field", ["damping", "friction", "tangential_damping"])
def test_negative_damping_or_friction_is_rejected(field):
    with pytest.raises(ConfigurationError, match=field):
        GroundParameters(**{field: -1.0})


def test_normal_force_is_a_unilateral_spring_damper():
    ground = GroundModel()
    k, c = ground.parameters.stiffness, ground.parameters.damping
    anchor = np.zeros(2)
    above = ground.force(np.array([0.0, 1e-3]), np.array([0.0, -1.0]), anchor)
    assert above.normal == 0.0 and not above.force.any()
    pressing = ground.force(np.array([0.0, -1e-4]), np.array([0.0, -0.01]), anchor)
    np.testing.assert_allclose(pressing.normal, k * 1e-4 + c * 0.01, rtol=1e-14)
    np.testing.assert_allclose(pressing.force, [0.0, k * 1e-4 + c * 0.01], rtol=1e-14)
    # separating fast: k d + c d_dot < 0, the ground does not pull
    leaving = ground.force(np.array([0.0, -1e-4]), np.array([0.0, 0.5]), anchor)
    assert leaving.normal_trial < 0.0
    assert leaving.normal == 0.0 and not leaving.force.any()


def test_friction_sticks_below_the_cap_and_is_capped_above():
    ground = GroundModel(GroundParameters(friction=0.5))
    foot = np.array([1e-6, -1e-4])  # 1 um from the anchor, 0.1 mm deep
    stick = ground.force(foot, np.zeros(2), np.zeros(2))
    kt = ground.parameters.tangential_stiffness
    assert not stick.sliding
    np.testing.assert_allclose(stick.tangential, -kt * 1e-6, rtol=1e-12)
    far = ground.force(np.array([1e-3, -1e-4]), np.zeros(2), np.zeros(2))
    assert far.sliding
    np.testing.assert_allclose(far.tangential, -0.5 * far.normal, rtol=1e-14)
    # the anchor is dragged so the spring sits exactly at the cap
    anchor = ground.dragged_anchor(np.array([1e-3, -1e-4]), np.zeros(2), far.normal)
    capped = ground.force(np.array([1e-3, -1e-4]), np.zeros(2), anchor)
    np.testing.assert_allclose(capped.tangential, -0.5 * capped.normal, rtol=1e-12)


def test_linearization_matches_finite_differences():
    rng = np.random.default_rng(42)
    ground = GroundModel(GroundParameters(tangential_stiffness=4e5, tangential_damping=3e3))
    foot, velocity = np.array([0.01, -2e-4]), np.array([1e-3, -0.03])
    anchor = foot - np.array([1e-5, 0.0])  # within the friction cap: sticking
    assert not ground.force(foot, velocity, anchor).sliding
    for slide in (0.0, 1.0):
        lin = ground.linearize(ground.force(foot, velocity, anchor), slide)
        for _ in range(3):
            dp, du = rng.normal(scale=1e-7, size=2), rng.normal(scale=1e-5, size=2)
            if slide:
                f0 = (lin.force, ground.force(foot + dp, velocity + du, anchor))
                predicted = lin.force - lin.stiffness @ dp - lin.damping @ du
                # slip: F = (n + mu t) (k d + c d_dot), exactly linear on flat ground
                n_trial = f0[1].normal_trial
                actual = n_trial * np.array([ground.parameters.friction, 1.0])
            else:
                actual = ground.force(foot + dp, velocity + du, anchor).force
                predicted = lin.force - lin.stiffness @ dp - lin.damping @ du
            # the stick and slip laws are linear in (p, u) on flat ground: round-off only
            np.testing.assert_allclose(predicted, actual, rtol=1e-10, atol=1e-9)


def test_a_ground_for_a_mass_rejects_a_bad_mass():
    with pytest.raises(ConfigurationError, match="mass"):
        GroundParameters().for_mass(0.0)
    assert GroundParameters(damping=10.0).for_mass(5.0).damping == 10.0
    assert GroundParameters.critically_damped(4e5).damping is None  # resolved by the robot
