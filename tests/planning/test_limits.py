"""Inverse dynamics of the stance with the foot fixed, ZMP, and the limit checks."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pinhop.errors import ConfigurationError
from pinhop.model import analytic
from pinhop.model.coordinates import Shape, paper_to_q
from pinhop.planning.limits import (
    ActuatorLimits,
    check_stance_limits,
    stance_inverse_dynamics,
    stance_wrenches,
    truncate_ankle_torque,
)
from pinhop.planning.stance import (
    ankle_contact_3d,
    plan_stance,
    stance_forward_dynamics,
    stance_state_from_paper,
)


def _random_stance_state(rng, foothold=(0.2, 0.05)):
    angles = (rng.uniform(0.3, 1.2), rng.uniform(-1.0, 0.0), rng.uniform(1.3, 1.8))
    return stance_state_from_paper(
        *foothold, angles, tuple(rng.uniform(-3, 3, 3)), tuple(rng.uniform(-40, 40, 3))
    )


def _ballistic_takeoff(robot, shape, foothold, cog_velocity, mu_G):
    """Take-off state from the flight's eqs. (4)-(6) with the analytic model (no Pinocchio).

    Foot at rest; rates from the COG velocity and eq. (3); accelerations from Xddot_G = 0,
    Yddot_G = -g, mu_G dot = 0 (all three linear in the second derivatives).
    """
    p = robot.params
    angles = (shape.theta12, shape.theta23, shape.theta3)
    a3, a23, a12 = analytic.momentum_coefficients(p, shape.theta12, shape.theta23)
    lhs = np.vstack([analytic.cog_jacobian(p, *angles)[:, 2:], [-a12, -a23, a3]])
    rates = np.linalg.solve(lhs, [*cog_velocity, mu_G])

    def constraints(acc):
        xdd, ydd = analytic.cog_acceleration(p, *angles, *rates, 0.0, 0.0, *acc)
        mudot = analytic.angular_momentum_rate(p, shape.theta12, shape.theta23, *rates, *acc)
        return np.array([xdd, ydd, mudot])

    bias = constraints(np.zeros(3))
    matrix = np.column_stack([constraints(e) - bias for e in np.eye(3)])
    acc = np.linalg.solve(matrix, np.array([0.0, -p.gravity, 0.0]) - bias)
    return stance_state_from_paper(*foothold, angles, tuple(rates), tuple(acc))


@pytest.fixture(scope="module")
def ballistic_plan(robot):
    """A stance from a standing-like start to a section-4.1-like ballistic take-off."""
    start = stance_state_from_paper(
        0.4, 0.0, (0.77, -0.74, 1.40), (3.0, -4.0, -0.7), (0.0, 0.0, 0.0)
    )
    end = _ballistic_takeoff(
        robot, Shape.from_degrees(42, -9.5, 90), (0.4, 0.0), (1.0, 1.0), -0.255
    )
    return plan_stance(robot, start, end, 0.2)


def test_static_zmp_is_the_cog_abscissa(robot):
    """Standing still, tau_A / R_y = X_G - X_F and R = (0, M g): the ZMP sign convention."""
    rng = np.random.default_rng(42)
    data = robot.create_data()
    weight = robot.params.total_mass * robot.params.gravity
    for k in range(20):
        q = paper_to_q(
            rng.uniform(0.2, 1.4),
            rng.uniform(-1.2, 0.2),
            rng.uniform(1.2, 1.9),
            rng.uniform(-1, 1),
            rng.uniform(-0.2, 0.2),
        )
        tau, reaction = stance_inverse_dynamics(robot, q, np.zeros(5), np.zeros(5), data)
        com = pin.centerOfMass(robot.model, data, q)
        # 1e-12: static equilibrium, quantities of order 100 N and 0.1 m
        np.testing.assert_allclose(reaction, [0.0, weight], atol=1e-10, err_msg=f"state {k}")
        np.testing.assert_allclose(
            tau[2] / reaction[1],
            com[0] - q[0],
            atol=1e-12,
            err_msg=f"state {k}: x_ZMP = tau_A / R_y vs X_G - X_F",
        )
        np.testing.assert_allclose(tau[0:2], 0.0, atol=0)


def test_forward_dynamics_reproduces_planned_accelerations(robot):
    rng = np.random.default_rng(42)
    model = robot.model
    data = robot.create_data()
    models, datas = ankle_contact_3d(robot, data)
    settings = pin.ProximalSettings(1e-14, 1e-14, 1e-12, 1)
    for k in range(25):
        q, v, a = _random_stance_state(rng)
        tau, reaction = stance_inverse_dynamics(robot, q, v, a, data)
        assert tau[0] == 0.0 and tau[1] == 0.0
        a_kkt, r_kkt = stance_forward_dynamics(robot, q, v, tau)
        # 1e-9: two exact linear solves of the same dynamics (M ~ 1e-2..1 kg m^2)
        np.testing.assert_allclose(a_kkt, a, atol=1e-9, err_msg=f"state {k}: KKT accelerations")
        np.testing.assert_allclose(r_kkt, reaction, atol=1e-9, err_msg=f"state {k}: reaction")
        a_pin = pin.constraintDynamics(model, data, q, v, tau, models, datas, settings)
        # regularised 3-D contact (mu = 1e-12): error ~1e-10 on accelerations of order 40
        np.testing.assert_allclose(a_pin, a, atol=1e-8, err_msg=f"state {k}: constraintDynamics")
        np.testing.assert_allclose(
            np.asarray(data.lambda_c)[:2],
            reaction,
            atol=1e-8,
            err_msg=f"state {k}: constraintDynamics contact force",
        )


def test_reaction_vanishes_at_a_ballistic_take_off(robot, ballistic_plan):
    plan = ballistic_plan
    report = check_stance_limits(robot, plan, samples=101)
    weight = robot.params.total_mass * robot.params.gravity
    assert report.lift_off
    # eqs. (4)-(6) at take-off <=> R = 0 and tau_A = 0 (analytic model vs Pinocchio, 1e-9 N)
    np.testing.assert_allclose(report.reaction[-1], 0.0, atol=1e-9 * weight)
    np.testing.assert_allclose(report.torques[-1, 0], 0.0, atol=1e-9 * weight)
    # smoothly: R_y decreases to zero, linearly in T - t
    assert report.reaction_rate_takeoff[1] < 0.0
    # dR/dt(T) vs the second-order one-sided difference (3 R(T) - 4 R(T-h) + R(T-2h)) / 2h,
    # whose error O(h^2 d3R/dt3) is ~1e-8 of |dR/dt| here
    h = 1e-4
    _, r = stance_wrenches(robot, plan, [plan.duration, plan.duration - h, plan.duration - 2 * h])
    np.testing.assert_allclose(
        report.reaction_rate_takeoff,
        (3 * r[0] - 4 * r[1] + r[2]) / (2 * h),
        rtol=1e-5,
        err_msg="dR/dt at take-off vs finite differences",
    )
    # the L'Hopital ZMP is the limit of tau_A / R_y as t -> T: quadratic Richardson
    # extrapolation of one-sided ratios at T - h, T - 2h, T - 4h (error O(h^3) ~ 1e-11 m)
    h = 1e-4
    torques, reaction = stance_wrenches(robot, plan, plan.duration - h * np.array([1, 2, 4]))
    ratio = torques[:, 0] / reaction[:, 1]
    extrapolated = (8 * ratio[0] - 6 * ratio[1] + ratio[2]) / 3
    np.testing.assert_allclose(
        report.zmp[-1],
        extrapolated,
        atol=1e-8,
        err_msg="ZMP at take-off vs extrapolated tau_A / R_y",
    )
    assert np.all(np.isfinite(report.zmp)), "ZMP must be finite everywhere (no 0/0)"
    assert np.isfinite(report.friction_ratio[-1])


def test_limit_report_margins(robot, ballistic_plan):
    params = robot.params
    report = check_stance_limits(robot, ballistic_plan, samples=101)
    toe = report.check("zmp_toe")
    heel = report.check("zmp_heel")
    np.testing.assert_allclose(toe.margin, params.toe_length - np.nanmax(report.zmp), atol=0)
    np.testing.assert_allclose(heel.margin, np.nanmin(report.zmp) + params.heel_length, atol=0)
    knee = report.check("knee_torque")
    np.testing.assert_allclose(knee.worst, np.max(np.abs(report.torques[:, 1])), atol=0)
    _, v, _ = ballistic_plan.state(report.times)
    np.testing.assert_allclose(report.power[:, 2], report.torques[:, 2] * v[:, 4], atol=0)
    # a tight knee limit binds, and only where it is exceeded
    tight = ActuatorLimits(knee_torque=0.5 * knee.worst)
    strict = check_stance_limits(robot, ballistic_plan, limits=tight, samples=101)
    assert "knee_torque" in strict.violated
    np.testing.assert_allclose(strict.check("knee_torque").margin, -0.5 * knee.worst, rtol=1e-12)
    slippery = check_stance_limits(robot, ballistic_plan, friction=1e-3, samples=101)
    assert "friction" in slippery.violated


def test_truncate_ankle_torque():
    toe, heel = 0.15, 0.05
    # inside the foot: unchanged
    assert truncate_ankle_torque(3.0, 100.0, toe, heel) == 3.0
    # ZMP past the toe / heel: clamped to l_F1 R_y / -l_F2 R_y
    assert truncate_ankle_torque(30.0, 100.0, toe, heel) == pytest.approx(15.0, rel=1e-15)
    assert truncate_ankle_torque(-30.0, 100.0, toe, heel) == pytest.approx(-5.0, rel=1e-15)
    # no normal force: no ankle torque
    assert truncate_ankle_torque(3.0, -1.0, toe, heel) == 0.0
    out = truncate_ankle_torque(
        np.array([30.0, -30.0, 1.0]), np.array([100.0, 100.0, 0.0]), toe, heel
    )
    np.testing.assert_allclose(out, [15.0, -5.0, 0.0], atol=1e-15)
    with pytest.raises(ConfigurationError, match="heel_length"):
        truncate_ankle_torque(1.0, 1.0, toe, -0.05)
    with pytest.raises(ConfigurationError, match="finite"):
        truncate_ankle_torque(math.nan, 1.0, toe, heel)


def test_bad_limits(robot, ballistic_plan):
    with pytest.raises(ConfigurationError, match="hip_power"):
        ActuatorLimits(hip_power=0.0)
    with pytest.raises(ConfigurationError, match="friction"):
        check_stance_limits(robot, ballistic_plan, friction=-0.1)
