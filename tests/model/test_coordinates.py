"""The paper's coordinates <-> Pinocchio's q, v, a (pinhop.model.coordinates)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pinhop.errors import ConfigurationError
from pinhop.model.coordinates import (
    Shape,
    a_to_paper,
    cog_pose_to_q,
    paper_to_a,
    paper_to_q,
    paper_to_v,
    q_to_paper,
    v_to_paper,
)
from pinhop.model.robot import Robot

# Round trips are a rotation and its transpose plus a few additions: the error is a few ulp
# of the largest magnitude involved (accelerations ~ 150 m/s^2 -> ~1e-13), so 1e-12 is
# "exact" while still far below any real mistake (a wrong sign or term is O(1)).
ROUND_TRIP_TOL = 1e-12


def _as_array(coords: tuple[float, ...]) -> np.ndarray:
    return np.array(coords, dtype=float)


def test_states_are_many_and_valid(paper_states: list) -> None:
    """The random states used everywhere are at least 200 and unit (cos, sin) pairs."""
    assert len(paper_states) >= 200
    norms = [math.hypot(s.q[2], s.q[3]) for s in paper_states]
    np.testing.assert_allclose(norms, 1.0, rtol=0, atol=1e-15, err_msg="cos/sin pair not unit")


def test_position_round_trip(paper_states: list) -> None:
    """paper -> q -> paper gives back the foot point and the shape."""
    back = np.array([_as_array(q_to_paper(s.q)) for s in paper_states])
    expected = np.array([s.p for s in paper_states])
    np.testing.assert_allclose(
        back, expected, rtol=ROUND_TRIP_TOL, atol=ROUND_TRIP_TOL, err_msg="q_to_paper(paper_to_q)"
    )


def test_position_round_trip_wraps_theta3_by_full_turns() -> None:
    """Outside (-pi, pi] for theta1, theta3 comes back shifted by whole turns, nothing else."""
    q = paper_to_q(0.4, -0.3, 3 * math.pi + 0.2, 0.1, 0.2)
    back = q_to_paper(q)
    turns = (3 * math.pi + 0.2 - back.theta3) / (2 * math.pi)
    assert abs(turns - round(turns)) < 1e-12 and round(turns) != 0, f"theta3 back: {back}"
    np.testing.assert_allclose(
        paper_to_q(back.theta12, back.theta23, back.theta3, back.x_foot, back.y_foot),
        q,
        atol=ROUND_TRIP_TOL,
        err_msg="q rebuilt from the wrapped angles",
    )


def test_q_round_trip(robot: Robot) -> None:
    """q -> paper -> q for configurations drawn on Pinocchio's side (pin.integrate)."""
    rng = np.random.default_rng(42)
    model = robot.model
    q0 = pin.neutral(model)
    q0[4], q0[5] = 0.8, -0.6  # inside the joint limits
    for _ in range(250):
        q = pin.integrate(model, q0, rng.normal(scale=[1.0, 1.0, 3.0, 0.5, 0.5]))
        p = q_to_paper(q)
        back = paper_to_q(p.theta12, p.theta23, p.theta3, p.x_foot, p.y_foot)
        np.testing.assert_allclose(back, q, rtol=0, atol=ROUND_TRIP_TOL, err_msg=f"q = {q}")


def test_velocity_round_trip(paper_states: list) -> None:
    """paper rates -> v -> paper rates, and v -> paper -> v."""
    for s in paper_states:
        np.testing.assert_allclose(
            _as_array(v_to_paper(s.q, s.v)),
            s.pdot,
            rtol=ROUND_TRIP_TOL,
            atol=ROUND_TRIP_TOL,
            err_msg=f"v_to_paper(paper_to_v) at p = {s.p}",
        )
        np.testing.assert_allclose(
            paper_to_v(s.q, *v_to_paper(s.q, s.v)),
            s.v,
            rtol=ROUND_TRIP_TOL,
            atol=ROUND_TRIP_TOL,
            err_msg=f"paper_to_v(v_to_paper) at p = {s.p}",
        )


def test_acceleration_round_trip(paper_states: list) -> None:
    """paper second derivatives -> a -> paper, and a -> paper -> a."""
    for s in paper_states:
        np.testing.assert_allclose(
            _as_array(a_to_paper(s.q, s.v, s.a)),
            s.pddot,
            rtol=ROUND_TRIP_TOL,
            atol=ROUND_TRIP_TOL,
            err_msg=f"a_to_paper(paper_to_a) at p = {s.p}",
        )
        np.testing.assert_allclose(
            paper_to_a(s.q, s.v, *a_to_paper(s.q, s.v, s.a)),
            s.a,
            rtol=ROUND_TRIP_TOL,
            atol=ROUND_TRIP_TOL,
            err_msg=f"paper_to_a(a_to_paper) at p = {s.p}",
        )


def _cubic(s, jerk: np.ndarray, t: float) -> tuple[np.ndarray, ...]:
    """A paper-coordinate trajectory through state s at t = 0 with constant jerk."""
    p = s.p + s.pdot * t + s.pddot * t**2 / 2 + jerk * t**3 / 6
    pdot = s.pdot + s.pddot * t + jerk * t**2 / 2
    pddot = s.pddot + jerk * t
    return p, pdot, pddot


def _pinocchio_state(p: np.ndarray, pdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q = paper_to_q(p[2], p[3], p[4], p[0], p[1])
    return q, paper_to_v(q, *pdot)


def test_v_and_a_are_time_derivatives(robot: Robot, paper_states: list) -> None:
    """Along a paper trajectory, v = d q / dt (tangent space, pin.difference) and a = dv/dt."""
    rng = np.random.default_rng(7)
    model = robot.model
    h = 1e-3
    # Five-point central differences: truncation h^4/30 x fifth derivative (theta1dot^5 |v|
    # ~ 1e6) ~ 3e-8, rounding 1e-16 x 10 / h ~ 1e-12; relative 1e-6 of the state's scale keeps
    # margin and is 1e5 below any missing term (the theta1dot * S v term of paper_to_a is
    # O(1) relative).
    tol = 1e-6
    steps = (2, 1, -1, -2)
    weights = np.array([-1.0, 8.0, -8.0, 1.0]) / (12 * h)
    for s in paper_states:
        jerk = rng.normal(scale=100.0, size=5)
        q, v = _pinocchio_state(*_cubic(s, jerk, 0.0)[:2])
        around = [_pinocchio_state(*_cubic(s, jerk, k * h)[:2]) for k in steps]
        v_fd = sum(
            w * pin.difference(model, q, qk) for w, (qk, _) in zip(weights, around, strict=True)
        )
        np.testing.assert_allclose(
            v_fd, v, rtol=tol, atol=tol * np.abs(v).max(), err_msg=f"v vs dq/dt at p = {s.p}"
        )
        a_fd = sum(w * vk for w, (_, vk) in zip(weights, around, strict=True))
        np.testing.assert_allclose(
            a_fd, s.a, rtol=tol, atol=tol * np.abs(s.a).max(), err_msg=f"a vs dv/dt at p = {s.p}"
        )


def _rk4_pinocchio(
    model: pin.Model, q: np.ndarray, v: np.ndarray, pddot_of_t, duration: float, steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate qdot = v (on the Lie group), vdot = paper_to_a(q, v, pddot(t)) with RK4.

    Each step runs classical RK4 on the Euclidean ODE of the increment u with
    q(t) = integrate(q_n, u(t)): du/dt = dIntegrate/du(q_n, u)^-1 v (Runge-Kutta-Munthe-Kaas),
    so the scheme is fourth order on the planar joint's SE(2), not just on R^n.
    """
    dt = duration / steps
    nv = model.nv

    def rhs(t: float, q_n: np.ndarray, x: np.ndarray) -> np.ndarray:
        u, vel = x[:nv], x[nv:]
        q_t = pin.integrate(model, q_n, u)
        jac = pin.dIntegrate(model, q_n, u, pin.ArgumentPosition.ARG1)
        return np.concatenate([np.linalg.solve(jac, vel), paper_to_a(q_t, vel, *pddot_of_t(t))])

    t = 0.0
    for _ in range(steps):
        x = np.concatenate([np.zeros(nv), v])
        k1 = rhs(t, q, x)
        k2 = rhs(t + dt / 2, q, x + dt / 2 * k1)
        k3 = rhs(t + dt / 2, q, x + dt / 2 * k2)
        k4 = rhs(t + dt, q, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        q, v, t = pin.integrate(model, q, x[:nv]), x[nv:], t + dt
    return q, v


def test_rk4_integration_of_a_reproduces_the_paper_trajectory(
    robot: Robot, paper_states: list
) -> None:
    """Integrating Pinocchio's (q, v) with a = paper_to_a(...) follows the paper trajectory."""
    rng = np.random.default_rng(11)
    duration, steps = 0.05, 40
    # The scheme is fourth order (halving dt divides the error by 16, checked); at
    # dt = 1.25 ms the error measured is <= 3e-9 of the state's scale. 1e-7 keeps margin
    # and is 1e6 below what a missing velocity-product term in paper_to_a gives over
    # 0.05 s (~1e-1 relative).
    tol = 1e-7
    for s in paper_states:
        jerk = rng.normal(scale=100.0, size=5)
        q_end, v_end = _rk4_pinocchio(
            robot.model, s.q, s.v, lambda t, s=s, jerk=jerk: _cubic(s, jerk, t)[2], duration, steps
        )
        p_exact, pdot_exact, _ = _cubic(s, jerk, duration)
        p_end = _as_array(q_to_paper(q_end))
        # theta3 may come back shifted by a full turn through atan2
        p_end[4] += 2 * math.pi * round((p_exact[4] - p_end[4]) / (2 * math.pi))
        np.testing.assert_allclose(
            p_end,
            p_exact,
            rtol=0,
            atol=tol * np.abs(p_exact).max(),
            err_msg=f"integrated position vs exact from p = {s.p}",
        )
        np.testing.assert_allclose(
            _as_array(v_to_paper(q_end, v_end)),
            pdot_exact,
            rtol=0,
            atol=tol * np.abs(pdot_exact).max(),
            err_msg=f"integrated rates from p = {s.p}",
        )


def test_cog_pose_to_q_puts_the_com_where_asked(robot: Robot, paper_states: list) -> None:
    """pin.centerOfMass of cog_pose_to_q(xG, yG, shape) is (xG, yG, 0), shape unchanged."""
    rng = np.random.default_rng(3)
    data = robot.create_data()
    for s in paper_states:
        x_cog, y_cog = rng.uniform(-3.0, 3.0, size=2)
        shape = Shape(s.p[2], s.p[3], s.p[4])
        q = cog_pose_to_q(robot.params, x_cog, y_cog, shape)
        com = pin.centerOfMass(robot.model, data, q)
        # positions of order 1 m built from a few trig terms: 1e-12 m is rounding level
        np.testing.assert_allclose(
            com, [x_cog, y_cog, 0.0], rtol=0, atol=1e-12, err_msg=f"COM for shape {shape}"
        )
        back = q_to_paper(q)
        np.testing.assert_allclose(
            [back.theta12, back.theta23, back.theta3],
            [s.p[2], s.p[3], s.p[4]],
            atol=ROUND_TRIP_TOL,
            err_msg="cog_pose_to_q changed the shape",
        )


def test_shape_angles_and_degrees() -> None:
    """theta1 = theta3 - theta23 - theta12, theta2 = theta3 - theta23; degrees round-trip."""
    shape = Shape.from_degrees(64.0, -39.0, 80.0)
    np.testing.assert_allclose(
        [shape.theta1, shape.theta2],
        [math.radians(80.0 + 39.0 - 64.0), math.radians(80.0 + 39.0)],
        rtol=1e-15,
        err_msg="absolute angles",
    )
    np.testing.assert_allclose(shape.degrees(), (64.0, -39.0, 80.0), rtol=1e-14)


@pytest.mark.parametrize("field", ["theta12", "theta23", "theta3"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_shape_rejects_non_finite_angles(field: str, bad: float) -> None:
    """A NaN or infinite angle raises ConfigurationError naming the angle."""
    values = {"theta12": 0.5, "theta23": -0.5, "theta3": 1.5, field: bad}
    with pytest.raises(ConfigurationError, match=field):
        Shape(**values)
