"""Stance planning (section 3.4): eq. (28) and the quintic steer functions."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.model.analytic import cog_position
from pinhop.model.coordinates import Shape, q_to_paper
from pinhop.planning.stance import plan_stance, stance_state_from_paper, stance_time

# section 4.1 objectives and shapes
VELOCITY = 1.0
STEP_LENGTH = 0.4
TAKEOFF = Shape.from_degrees(42.0, -9.5, 90.0)
TOUCHDOWN = Shape.from_degrees(44.0, -42.5, 80.0)


def _random_pair(rng: np.random.Generator, foothold=(0.3, -0.1)):
    """Start and end stance states at the same foothold, rates and accelerations random."""

    def one():
        angles = (rng.uniform(0.3, 1.2), rng.uniform(-1.0, 0.0), rng.uniform(1.3, 1.8))
        return stance_state_from_paper(
            *foothold, angles, tuple(rng.uniform(-3, 3, 3)), tuple(rng.uniform(-40, 40, 3))
        )

    return one(), one(), float(rng.uniform(0.1, 0.4))


def test_polynomials_meet_their_six_boundary_values(robot):
    rng = np.random.default_rng(42)
    for k in range(20):
        start, end, duration = _random_pair(rng)
        plan = plan_stance(robot, start, end, duration)
        for label, t, (q, v, a) in (("start", 0.0, start), ("end", duration, end)):
            qp, vp, ap = plan.state(t)
            # 1e-12: quintic closed form evaluated at the ends, inputs of order 1-40
            np.testing.assert_allclose(
                pin.difference(robot.model, q, qp),
                0.0,
                atol=1e-12,
                err_msg=f"pair {k} {label}: q",
            )
            np.testing.assert_allclose(vp, v, atol=1e-11, err_msg=f"pair {k} {label}: v")
            np.testing.assert_allclose(ap, a, atol=1e-9, err_msg=f"pair {k} {label}: a")
            paper = q_to_paper(q)
            expected_theta1 = paper.theta3 - paper.theta23 - paper.theta12
            np.testing.assert_allclose(
                [float(x) for x in plan.angles(t)],
                [paper.theta12, paper.theta23, expected_theta1],
                atol=1e-12,
                err_msg=f"pair {k} {label}: (theta12, theta23, theta1 = th3 - th23 - th12)",
            )
            np.testing.assert_allclose(plan.theta3(t), paper.theta3, atol=1e-12)
        assert plan.foothold == (0.3, -0.1)


def test_state_is_vectorised_and_keeps_the_foot_fixed(robot):
    rng = np.random.default_rng(42)
    start, end, duration = _random_pair(rng)
    plan = plan_stance(robot, start, end, duration)
    times = np.linspace(0.0, duration, 17)
    q, v, a = plan.state(times)
    assert q.shape == (17, 6) and v.shape == (17, 5) and a.shape == (17, 5)
    for k, t in enumerate(times):
        qs, vs, as_ = plan.state(float(t))
        np.testing.assert_allclose(q[k], qs, atol=1e-15, err_msg=f"t = {t}")
        np.testing.assert_allclose(v[k], vs, atol=1e-15)
        np.testing.assert_allclose(a[k], as_, atol=1e-15)
    np.testing.assert_allclose(q[:, 0:2], np.tile([0.3, -0.1], (17, 1)), atol=0)
    np.testing.assert_allclose(v[:, 0:2], 0.0, atol=0)
    np.testing.assert_allclose(np.hypot(q[:, 2], q[:, 3]), 1.0, atol=1e-15)
    # jerk is the derivative of the acceleration: central differences, error O(h^2)
    h = 1e-5
    t = 0.4 * duration
    finite = (plan.state(t + h)[2] - plan.state(t - h)[2]) / (2 * h)
    np.testing.assert_allclose(plan.acceleration_rate(t), finite, rtol=1e-6, atol=1e-4)


def test_steady_state_stance_time_section_4_1(robot):
    params = robot.params
    # touch-down at foothold lambda, next take-off from the same foothold (steady state)
    x_td, _ = cog_position(
        params, STEP_LENGTH, 0.0, TOUCHDOWN.theta12, TOUCHDOWN.theta23, TOUCHDOWN.theta3
    )
    x_to, _ = cog_position(
        params, STEP_LENGTH, 0.0, TAKEOFF.theta12, TAKEOFF.theta23, TAKEOFF.theta3
    )
    duration = stance_time(x_td, x_to, VELOCITY, VELOCITY)
    # the paper prints T_st = 0.2 s: one significant digit, so +-0.05 s
    assert round(duration, 1) == 0.2, f"T_st = {duration:.6f} s, the paper prints 0.2 s"
    # flight and stance together cover one step at the flight speed in steady state
    x_to_prev, _ = cog_position(params, 0.0, 0.0, TAKEOFF.theta12, TAKEOFF.theta23, TAKEOFF.theta3)
    flight_time = (x_td - x_to_prev) / VELOCITY  # eq. (12)
    np.testing.assert_allclose(duration + flight_time, STEP_LENGTH / VELOCITY, rtol=1e-12)


def test_stance_time_formula_and_errors():
    # eq. (28): 0.3 m at the mean of 1.0 and 2.0 m/s
    np.testing.assert_allclose(stance_time(0.1, 0.4, 1.0, 2.0), 0.2, rtol=1e-15)
    with pytest.raises(InfeasibleHopError, match=r"X_G\^to = 0.1 m .* X_G\^td = 0.4 m"):
        stance_time(0.4, 0.1, 1.0, 1.0)
    with pytest.raises(InfeasibleHopError, match="mean forward COG speed"):
        stance_time(0.1, 0.4, 1.0, -1.0)
    with pytest.raises(ConfigurationError, match="xdot_cog_after"):
        stance_time(0.1, 0.4, 1.0, math.nan)


def test_plan_stance_errors(robot):
    rng = np.random.default_rng(42)
    start, end, duration = _random_pair(rng)
    with pytest.raises(InfeasibleHopError, match="T_st"):
        plan_stance(robot, start, end, -0.1)
    with pytest.raises(InfeasibleHopError, match="T_st"):
        plan_stance(robot, start, end, math.nan)
    q, v, a = end
    moved = q.copy()
    moved[0] += 0.01
    with pytest.raises(InfeasibleHopError, match="stay put"):
        plan_stance(robot, start, (moved, v, a), duration)
    sliding = v.copy()
    sliding[0] = 0.1
    with pytest.raises(InfeasibleHopError, match="foot must be at rest"):
        plan_stance(robot, start, (q, sliding, a), duration)
    nan_a = a.copy()
    nan_a[3] = math.nan
    with pytest.raises(ConfigurationError, match="NaN"):
        plan_stance(robot, start, (q, v, nan_a), duration)
    with pytest.raises(ConfigurationError, match="shape"):
        plan_stance(robot, start, (q[:5], v, a), duration)


def test_unreachable_take_off(robot):
    # huge opposite knee rates drive the quintic through the knee limit
    start = stance_state_from_paper(0.0, 0.0, (0.3, -0.5, 1.5), (-30.0, 0.0, 0.0), (0, 0, 0))
    end = stance_state_from_paper(0.0, 0.0, (0.4, -0.5, 1.5), (-30.0, 0.0, 0.0), (0, 0, 0))
    with pytest.raises(InfeasibleHopError, match="unreachable: the stance knee angle"):
        plan_stance(robot, start, end, 0.2)
    # the lower leg swings through the ground (theta1 from ~60 deg to ~-30 deg)
    start = stance_state_from_paper(0.0, 0.0, (0.5, -0.5, 1.0), (0, 0, 0), (0, 0, 0))
    end = stance_state_from_paper(0.0, 0.0, (0.5, -0.5, -0.5), (0, 0, 0), (0, 0, 0))
    with pytest.raises(InfeasibleHopError, match="unreachable: the knee goes"):
        plan_stance(robot, start, end, 0.2)


def test_cog_along_the_stance_matches_pinocchio(robot):
    rng = np.random.default_rng(42)
    start, end, duration = _random_pair(rng)
    plan = plan_stance(robot, start, end, duration)
    times = np.linspace(0.0, duration, 7)
    x_g, y_g = plan.cog(times)
    q, _, _ = plan.state(times)
    data = robot.create_data()
    for k in range(times.size):
        com = pin.centerOfMass(robot.model, data, q[k])
        # eqs. (1)-(2) vs Pinocchio, both exact to rounding (lengths ~0.5 m)
        np.testing.assert_allclose([x_g[k], y_g[k]], com[:2], atol=1e-12, err_msg=f"t = {times[k]}")
