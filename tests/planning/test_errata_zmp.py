"""ERRATA (gap "Ankle torque limits (29)-(30)"): the printed (30) has a sign misprint.

With T_F = -tau_A the torque of the ankle actuator on the foot, the paper's (29) reads
T_F > -R_y l_F1 and (30) as printed reads T_F < -R_y l_F2. For a robot standing still with
its COG a little behind the ankle the ZMP (= X_G - X_F) lies on the heel, inside the foot,
so the pose is physically fine; the printed (30) nevertheless rejects it, while the
corrected (30), T_F < +R_y l_F2, accepts it (and rejects it once the COG leaves the heel).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq

from pinhop.model import analytic
from pinhop.model.coordinates import paper_to_q
from pinhop.planning.limits import stance_inverse_dynamics, truncate_ankle_torque


def _static(robot, cog_offset_x):
    """Standing still with the COG ``cog_offset_x`` ahead of the ankle; returns (T_F, R_y)."""
    # lean the whole robot about the ankle until the COG is where we want it
    def offset(theta3):
        return analytic.cog_offset(robot.params, 0.7, -0.5, theta3)[0] - cog_offset_x

    theta3 = brentq(offset, 0.8, 2.4)
    q = paper_to_q(0.7, -0.5, theta3, 0.0, 0.0)
    v = np.zeros(robot.model.nv)
    tau, reaction = stance_inverse_dynamics(robot, q, v, np.zeros(robot.model.nv))
    data = robot.create_data()
    pin.centerOfMass(robot.model, data, q)
    # the COG really is where we asked, relative to the foot
    np.testing.assert_allclose(data.com[0][0] - q[0], cog_offset_x, atol=1e-12)
    return -tau[2], reaction[1]


def printed_29_30(t_f, r_y, l_f1, l_f2):
    return (t_f > -r_y * l_f1) and (t_f < -r_y * l_f2)


def corrected_29_30(t_f, r_y, l_f1, l_f2):
    return (t_f > -r_y * l_f1) and (t_f < r_y * l_f2)


def test_printed_eq_30_rejects_a_pose_whose_zmp_is_on_the_heel(robot):
    l_f1, l_f2 = robot.params.toe_length, robot.params.heel_length
    t_f, r_y = _static(robot, -0.03)  # COG 3 cm behind the ankle: ZMP on the heel
    weight = robot.params.total_mass * robot.params.gravity
    np.testing.assert_allclose(r_y, weight, rtol=1e-12, err_msg="static: R_y = M g")
    # ZMP = tau_A / R_y = X_G - X_F (ERRATA): 3 cm behind the ankle
    np.testing.assert_allclose(-t_f / r_y, -0.03, atol=1e-12)
    assert t_f > 0.0, "COG behind the ankle: the torque on the foot is positive"
    assert corrected_29_30(t_f, r_y, l_f1, l_f2)
    assert not printed_29_30(t_f, r_y, l_f1, l_f2), "the printed (30) forbids every T_F > 0"


@pytest.mark.parametrize("offset", [-0.06, -0.045, 0.0, 0.1, 0.16])
def test_corrected_limits_are_the_zmp_in_the_foot(robot, offset):
    l_f1, l_f2 = robot.params.toe_length, robot.params.heel_length
    t_f, r_y = _static(robot, offset)
    inside = -l_f2 < offset < l_f1
    assert corrected_29_30(t_f, r_y, l_f1, l_f2) == inside
    # the truncation the controller applies leaves an admissible torque unchanged
    tau_a = -t_f
    clipped = truncate_ankle_torque(tau_a, r_y, l_f1, l_f2)
    if inside:
        assert clipped == pytest.approx(tau_a, abs=1e-12)
    else:
        edge = l_f1 if offset > 0 else -l_f2
        assert clipped == pytest.approx(edge * r_y, rel=1e-12)
    assert math.isfinite(clipped)
