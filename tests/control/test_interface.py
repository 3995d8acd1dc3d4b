import dataclasses
import math

import numpy as np
import pytest

from pinhop.control.interface import (
    ContactInfo,
    Controller,
    HoldPostureController,
    JointCommand,
    Observation,
    joint_positions,
    joint_velocities,
    wrap_angle,
)
from pinhop.errors import ConfigurationError
from pinhop.model.coordinates import paper_to_q, paper_to_v


def test_torque_is_feed_forward_plus_pd():
    rng = np.random.default_rng(42)
    ff, q_ref, v_ref, q, v = (rng.normal(size=3) for _ in range(5))
    kp, kd = rng.uniform(1, 100, 3), rng.uniform(0, 10, 3)
    command = JointCommand(ff, q_ref, v_ref, kp, kd)
    expected = ff + kp * (q_ref - q) + kd * (v_ref - v)
    np.testing.assert_allclose(command.torque(q, v), expected, rtol=1e-14)


def test_ankle_error_is_wrapped_and_the_ankle_torque_clipped():
    command = JointCommand(
        q_ref=[math.pi - 0.1, 0.0, 0.0], kp=10.0, ankle_torque_bounds=(-1.0, 0.5)
    )
    # the ankle sits at -pi + 0.1: the short way round is -0.2 rad, not 2 pi - 0.2
    raw = command.unclipped_torque([-math.pi + 0.1, 0.0, 0.0], np.zeros(3))
    np.testing.assert_allclose(raw[0], -2.0, rtol=1e-12)
    np.testing.assert_allclose(command.torque([-math.pi + 0.1, 0.0, 0.0], np.zeros(3))[0], -1.0)
    assert command.clip_ankle(3.0) == 0.5
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)


def test_scalars_broadcast_and_the_command_is_immutable():
    command = JointCommand(q_ref=[0.1, 0.2, 0.3], kp=50.0, kd=2)
    np.testing.assert_array_equal(command.kp, [50.0, 50.0, 50.0])
    np.testing.assert_array_equal(command.tau_ff, np.zeros(3))
    with pytest.raises(dataclasses.FrozenInstanceError):
        command.kp = np.zeros(3)  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        command.q_ref[0] = 1.0


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"kp": -1.0}, "gains must be >= 0"),
        ({"kd": [1.0, -2.0, 0.0]}, "gains must be >= 0"),
        ({"q_ref": [0.0, 1.0]}, "q_ref must hold 3 values"),
        ({"v_ref": [0.0, math.nan, 0.0]}, "v_ref must be finite"),
        ({"tau_ff": "abc"}, "tau_ff"),
        ({"ankle_torque_bounds": (1.0, -1.0)}, "lo <= hi"),
    ],
)
def test_bad_commands_are_rejected_with_the_field_named(kwargs, fragment):
    with pytest.raises(ConfigurationError, match=fragment):
        JointCommand(**kwargs)


def test_joint_coordinates_from_q_and_v():
    q = paper_to_q(0.7, -0.4, 1.5, 0.2, 0.3)
    v = paper_to_v(q, 0.5, -0.2, 1.0, 2.0, 3.0)
    # ankle = absolute lower-leg angle theta1 = theta3 - theta23 - theta12
    np.testing.assert_allclose(joint_positions(q), [1.5 + 0.4 - 0.7, 0.7, -0.4], rtol=1e-14)
    np.testing.assert_allclose(joint_velocities(v), [3.0 - 2.0 - 1.0, 1.0, 2.0], atol=1e-14)


def _observation(force_y: float) -> Observation:
    q = paper_to_q(0.7, -0.4, 1.5)
    contact = ContactInfo(force_y > 0, np.zeros(2), np.array([0.0, force_y]), None)
    return Observation(0.0, q, np.zeros(5), contact)


def test_hold_posture_bounds_the_ankle_by_the_zmp_condition():
    controller = HoldPostureController((1.0, 0.5, -0.3), kp=100.0, kd=5.0, foot_length=(0.15, 0.05))
    assert isinstance(controller, Controller)
    command = controller.command(_observation(200.0))
    assert command.ankle_torque_bounds == pytest.approx((-0.05 * 200.0, 0.15 * 200.0))
    # in flight (no normal force) the bound is zero: no ankle torque through a lifted foot
    assert controller.command(_observation(0.0)).ankle_torque_bounds == (0.0, 0.0)
    no_foot = HoldPostureController((1.0, 0.5, -0.3))
    assert no_foot.command(_observation(200.0)).ankle_torque_bounds is None
