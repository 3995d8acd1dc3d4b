"""The flight remainder planned from a measured state (pinhop.control.replan).

Checked against the planner (an unpushed state replans the planned flight) and against the
paper's equations (the touch-down rates and accelerations satisfy eqs. 4-9).
"""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.control.replan import (
    LandingRequest,
    measure_flight,
    plan_remainder,
    touchdown_accelerations,
    touchdown_rates,
)
from pinhop.experiments.config import steady_state_config
from pinhop.model import analytic
from pinhop.model.robot import load_robot
from pinhop.planning.flight import plan_flight


@pytest.fixture(scope="module")
def setup():
    robot = load_robot()
    spec = steady_state_config(2).hops[0]
    plan = plan_flight(robot, spec.objective, spec.takeoff, spec.touchdown,
                       foot_motion=spec.foot_motion, clearance=spec.clearance)
    return robot, spec, plan


def _request(spec, plan, foothold_x=None, max_swing=0.3):
    motion = plan.foot_motion
    return LandingRequest(
        foothold_x=spec.objective.step_length if foothold_x is None else foothold_x,
        height=spec.objective.step_height, clearance=0.0, knee=spec.touchdown.theta12,
        hip=spec.touchdown.theta23, max_swing=max_swing, foot_velocity=(motion.xdot, motion.ydot),
        foot_acceleration=(motion.xddot, motion.yddot),
    )


def _state(robot, plan, tau):
    boundary = plan._boundary(tau)
    q, v, _ = plan._q_v_a(boundary)
    acc = (boundary.theta12.acceleration, boundary.theta23.acceleration)
    return measure_flight(robot.params, q, v, tau), acc


@pytest.mark.parametrize("fraction", [0.2, 0.5, 0.8])
def test_unpushed_state_replans_the_planned_flight(setup, fraction):
    robot, spec, plan = setup
    state, acc = _state(robot, plan, fraction * plan.T_fl)
    # the measured invariants are the plan's (eqs. 7-9)
    np.testing.assert_allclose(state.cog_velocity[0], plan.objective.velocity, atol=1e-12)
    np.testing.assert_allclose(state.mu_G, plan.mu_G, atol=1e-12)
    rest = plan_remainder(robot.params, state, acc, _request(spec, plan))
    # the plan ends a landing dip (< 0.4 mm) higher than the foothold: a fraction of a ms
    assert abs(rest.touchdown_time - plan.T_fl) < 1e-3, (rest.touchdown_time, plan.T_fl)
    assert abs(rest.foothold[0] - spec.objective.step_length) < 1e-5, rest.foothold
    knee, hip, theta3 = rest.touchdown_angles
    assert knee == pytest.approx(spec.touchdown.theta12, abs=1e-12)
    assert hip == pytest.approx(spec.touchdown.theta23, abs=np.radians(0.5))
    assert theta3 == pytest.approx(plan.theta3_touchdown_real, abs=np.radians(0.5))


def test_touchdown_rates_and_accelerations_satisfy_the_flight_constraints(setup):
    robot, _, _ = setup
    p = robot.params
    angles = (0.8, -0.7, 1.35)
    cog_velocity, foot_velocity, mu = (1.3, -0.9), (-1.0, 0.0), -0.4
    rates = touchdown_rates(p, angles, cog_velocity, foot_velocity, mu)
    xd, yd = analytic.cog_velocity(p, *angles, *foot_velocity, *rates)
    np.testing.assert_allclose((xd, yd), cog_velocity, atol=1e-12)
    np.testing.assert_allclose(analytic.angular_momentum(p, *angles[:2], *rates), mu, atol=1e-12)
    foot_acceleration = (0.0, -2.0 * p.gravity)
    acc = touchdown_accelerations(p, angles, rates, foot_acceleration)
    xdd, ydd = analytic.cog_acceleration(p, *angles, *rates, *foot_acceleration, *acc)
    np.testing.assert_allclose((xdd, ydd), (0.0, -p.gravity), atol=1e-10)  # eqs. (4)-(5)
    mu_rate = analytic.angular_momentum_rate(p, *angles[:2], *rates, *acc)
    np.testing.assert_allclose(mu_rate, 0.0, atol=1e-10)  # eq. (6)


def test_pushed_state_lands_on_the_requested_foothold(setup):
    robot, spec, plan = setup
    tau = 0.5 * plan.T_fl
    boundary = plan._boundary(tau)
    q, v, _ = plan._q_v_a(boundary)
    state = measure_flight(robot.params, q, v, tau)
    # +6 N s on the whole robot: the COG 0.51 m/s faster, the same mu_G about it
    pushed = state.__class__(state.time, state.angles, state.rates, state.cog,
                             (state.cog_velocity[0] + 6.0 / robot.params.total_mass,
                              state.cog_velocity[1]), state.mu_G)
    acc = (boundary.theta12.acceleration, boundary.theta23.acceleration)
    for target in (0.40, 0.45, 0.50):
        rest = plan_remainder(robot.params, pushed, acc, _request(spec, plan, target))
        assert abs(rest.foothold[0] - target) < 1e-5, (target, rest.foothold)
        # the references start where the robot is (angles and rates of the state)
        times = np.linspace(0.0, rest.touchdown_time, 101)
        table = rest.table(robot.params, times, times[1], True)
        q_ref, v_ref, _ = table.at(tau)
        np.testing.assert_allclose(q_ref[1:], state.angles[:2], atol=1e-6)
        # the table's rates are linear between grid points 2 ms apart: theta_ddot h / 4
        np.testing.assert_allclose(v_ref[1:], state.rates[:2], atol=2e-2)
    # beyond the hip's swing: the closest reachable foothold, short of the request
    rest = plan_remainder(robot.params, pushed, acc, _request(spec, plan, 0.9, max_swing=0.05))
    assert rest.foothold[0] < 0.9
    assert abs(rest.touchdown_angles[1] - spec.touchdown.theta23) <= 0.05 + 1e-12
