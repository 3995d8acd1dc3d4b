"""The flight planner (section 3.2.3) against the paper's numbers and an independent simulation.

The simulation integrates the true floating-base flight dynamics with Pinocchio: the two
joints are forced along the planned zeta12(t), zeta23(t) (computed torque: their
accelerations are prescribed) and the three base accelerations follow from the unactuated
rows of ``M a + h = tau`` with ``tau_base = 0``. Nothing of the planner's own equations
(COG kinematics, eq. (16), the quadrature) is used by it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import quad, solve_ivp

from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.model import analytic
from pinhop.model.coordinates import (
    Shape,
    a_to_paper,
    check_configuration,
    q_to_paper,
    v_to_paper,
)
from pinhop.planning.flight import (
    PAPER_OBJECTIVE,
    PAPER_TAKEOFF,
    PAPER_TOUCHDOWN,
    Clearance,
    FlightPlanner,
    FlightSettings,
    FootMotion,
    HopObjective,
    KickFactors,
    plan_flight,
)
from pinhop.planning.polynomials import QuinticPolynomial

PAPER_N2 = FlightSettings(update="paper", max_passes=2)
#: Paper's figures and one unit of their last printed digit.
PAPER_T_FL, PAPER_T_FL_DIGIT = 0.2, 0.1
PAPER_THETA3DOT, PAPER_THETA3DOT_DIGIT = -0.74, 0.01
PAPER_MU, PAPER_MU_DIGIT = -0.255, 0.001


@pytest.fixture(scope="module")
def paper_plan(robot):
    return plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN, settings=PAPER_N2)


@pytest.fixture(scope="module")
def converged_plan(robot):
    return plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)


def simulate_flight(robot, plan, times):
    """States (q, v) at ``times`` of the free flight with the joints forced along the plan."""
    model = robot.model
    data = model.createData()
    nv = model.nv
    q0, v0, _ = plan.takeoff_state_q_v_a()

    def rhs(t, y):
        dq, v = y[:nv], y[nv:]
        # q = q0 (+) dq on the configuration manifold; dq evolves by dq' = J^-1 v
        q = pin.integrate(model, q0, dq)
        jac = pin.dIntegrate(model, q0, dq, pin.ArgumentPosition.ARG1)
        zdd12, zdd23 = plan.knee_hip_angles(np.array([t]), 2)
        a = np.zeros(nv)
        a[3], a[4] = zdd12[0], zdd23[0]
        bias = pin.rnea(model, data, q, v, a)  # M a_joints + h, with a_base = 0
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        a[:3] = np.linalg.solve(mass[:3, :3], -bias[:3])  # tau_base = 0: free flight
        return np.concatenate((np.linalg.solve(jac, v), a))

    sol = solve_ivp(
        rhs, (0.0, plan.T_fl), np.concatenate((np.zeros(nv), v0)),
        method="DOP853", rtol=1e-11, atol=1e-13, t_eval=times,
    )
    assert sol.success, sol.message
    return [
        (pin.integrate(model, q0, sol.y[:nv, k]), sol.y[nv:, k]) for k in range(len(times))
    ]


# The simulation integrates to rtol 1e-11 and the plan's quadrature is good to ~1e-11 rad; 1e-6
# (the figure) leaves room for harder random cases while still catching any
# misprinted sign or wrong boundary value (those show up at 1e-3 and above).
SIM_TOL = 1e-6


def check_against_simulation(robot, plan, label=""):
    model = robot.model
    data = model.createData()
    times = np.linspace(0.0, plan.T_fl, 7)
    states = simulate_flight(robot, plan, times)
    for t, (q, v) in zip(times, states, strict=True):
        at = f"{label} t = {t:.4f} s"
        paper = q_to_paper(q)
        rates = v_to_paper(q, v)
        com = pin.centerOfMass(model, data, q, v)
        pin.computeCentroidalMomentum(model, data, q, v)
        gx, gy = plan.cog(t)
        np.testing.assert_allclose(com[:2], [gx, gy], atol=SIM_TOL, err_msg=f"COG parabola {at}")
        np.testing.assert_allclose(
            data.vcom[0][:2], np.ravel(plan.cog(t, 1)), atol=SIM_TOL, err_msg=f"COG velocity {at}"
        )
        np.testing.assert_allclose(
            data.hg.angular[2], plan.mu_G, atol=SIM_TOL, err_msg=f"mu_G constant {at}"
        )
        np.testing.assert_allclose(
            paper.theta3, plan.theta3(t), atol=SIM_TOL, err_msg=f"theta3 {at}"
        )
        np.testing.assert_allclose(
            rates.theta3, plan.theta3(t, 1), atol=SIM_TOL, err_msg=f"theta3dot {at}"
        )
        np.testing.assert_allclose(
            [paper.x_foot, paper.y_foot], np.ravel(plan.foot(t)), atol=SIM_TOL,
            err_msg=f"foot position {at}",
        )
        np.testing.assert_allclose(
            [rates.x_foot, rates.y_foot], np.ravel(plan.foot(t, 1)), atol=SIM_TOL,
            err_msg=f"foot velocity {at}",
        )
    # at touch-down, against the targets themselves (off by the theta3 residual times a lever)
    q, v = states[-1]
    paper, rates = q_to_paper(q), v_to_paper(q, v)
    x0, y0 = plan.takeoff_foot
    lever = 1.5  # m, more than the robot's length: bounds foot error per rad of theta3 error
    np.testing.assert_allclose(
        paper.theta3, plan.touchdown_shape.theta3, atol=abs(plan.residual) + SIM_TOL,
        err_msg=f"{label} theta3 at touch-down vs desired",
    )
    np.testing.assert_allclose(
        [paper.x_foot, paper.y_foot],
        [x0 + plan.objective.step_length, y0 + plan.objective.step_height],
        atol=lever * abs(plan.residual) + SIM_TOL,
        err_msg=f"{label} foot lands on the foothold",
    )
    np.testing.assert_allclose(
        [rates.x_foot, rates.y_foot], [plan.foot_motion.xdot, plan.foot_motion.ydot],
        atol=50 * abs(plan.residual) + SIM_TOL,  # rate error ~ (joint rates ~ 20 rad/s) * lever
        err_msg=f"{label} touch-down foot velocity",
    )


# ---------------------------------------------------------------------------------------------
# Section 4.1


def test_section_4_1_reproduces_the_paper_numbers(paper_plan):
    # each to the paper's printed digits: within half a unit of the last digit
    assert abs(paper_plan.T_fl - PAPER_T_FL) < 0.5 * PAPER_T_FL_DIGIT, paper_plan.T_fl
    assert abs(paper_plan.theta3dot_td - PAPER_THETA3DOT) < 0.5 * PAPER_THETA3DOT_DIGIT, (
        paper_plan.theta3dot_td
    )
    assert abs(paper_plan.mu_G - PAPER_MU) < 0.5 * PAPER_MU_DIGIT, paper_plan.mu_G
    assert paper_plan.passes == 2
    assert [h.theta3dot_td for h in paper_plan.history][1] == paper_plan.theta3dot_td


def test_section_4_1_pullup_keeps_the_knee_bent(paper_plan):
    # ERRATA: K12 ~ +64 deg, K23 ~ -39 deg (given to the degree)
    assert abs(math.degrees(paper_plan.K12) - 64.0) < 1.0, math.degrees(paper_plan.K12)
    assert abs(math.degrees(paper_plan.K23) + 39.0) < 1.0, math.degrees(paper_plan.K23)
    z12, _ = paper_plan.knee_hip_angles(np.linspace(0.0, paper_plan.T_fl, 201))
    assert z12.min() > 0.0


def test_section_4_1_foot_apex_overshoots_by_about_5_mm(paper_plan, converged_plan):
    # the paper: "differs slightly from the chosen value (about 5 mm)"; we get 4.4 mm
    for plan in (paper_plan, converged_plan):
        over = plan.foot_apex - 0.05
        assert 0.0 < over < 0.005, over
        assert abs(plan.foot_apex_time - plan.T_fl / 2) < 0.1 * plan.T_fl


def test_previous_pass_zeta3_brings_the_apex_closer(robot, converged_plan):
    plan = plan_flight(
        robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
        settings=FlightSettings(zeta3_star="previous"),
    )
    assert plan.converged
    # ERRATA: using the previous pass's corrected plan for zeta3* removes most of the error
    assert abs(plan.foot_apex - 0.05) < 0.5 * abs(converged_plan.foot_apex - 0.05), (
        plan.foot_apex, converged_plan.foot_apex
    )


def test_apex_and_midpoint_clearance_times_barely_differ(robot, paper_plan):
    plan = plan_flight(
        robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
        clearance=Clearance(0.05, "apex"), settings=PAPER_N2,
    )
    assert plan.t_star == pytest.approx(plan.Ydot_G_to / robot.params.gravity, rel=1e-12)
    # ERRATA: the choice moves the reported numbers by less than 1e-4
    assert abs(plan.theta3dot_td - paper_plan.theta3dot_td) < 1e-4
    assert abs(plan.mu_G - paper_plan.mu_G) < 1e-4


def test_paper_update_converges_linearly_and_secant_faster(robot):
    paper = plan_flight(
        robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
        settings=FlightSettings(update="paper", max_passes=30),
    )
    secant = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)
    assert paper.converged and secant.converged
    assert abs(paper.residual) < 1e-6 and abs(secant.residual) < 1e-6
    steps = zip(paper.history, paper.history[1:], strict=False)
    ratios = [b.residual / a.residual for a, b in steps]
    # ERRATA: "about x0.24 per pass"
    np.testing.assert_allclose(ratios, 0.24, atol=0.03, err_msg="paper update ratio per pass")
    assert secant.passes <= 4 < paper.passes, (secant.passes, paper.passes)
    # the same fixed point
    assert secant.theta3dot_td == pytest.approx(paper.theta3dot_td, abs=1e-5)


def test_history_follows_the_update_rules(paper_plan):
    first, second = paper_plan.history
    estimate = (PAPER_TOUCHDOWN.theta3 - PAPER_TAKEOFF.theta3) / paper_plan.T_fl  # eq. (15)
    assert first.theta3dot_td == pytest.approx(estimate, rel=1e-14)
    assert second.theta3dot_td == pytest.approx(
        first.theta3dot_td - first.residual / paper_plan.T_fl, rel=1e-13
    )
    assert second.residual == paper_plan.residual
    assert paper_plan.theta3_touchdown_real == pytest.approx(
        PAPER_TOUCHDOWN.theta3 + paper_plan.residual, abs=1e-15
    )


def test_cog_and_height_formulas(robot, converged_plan):
    p = robot.params
    plan = converged_plan
    xg0, yg0 = analytic.cog_position(p, 0.0, 0.0, *dataclasses.astuple(PAPER_TAKEOFF))
    xg1, yg1 = analytic.cog_position(p, 0.4, 0.0, *dataclasses.astuple(PAPER_TOUCHDOWN))
    assert plan.T_fl == pytest.approx((xg1 - xg0) / 1.0, rel=1e-14)  # eq. (12)
    g = p.gravity
    assert plan.Ydot_G_to == pytest.approx((yg1 - yg0) / plan.T_fl + g * plan.T_fl / 2, rel=1e-14)
    assert plan.hop_height == pytest.approx(plan.Ydot_G_to**2 / (2 * g), rel=1e-14)  # eq. (14)
    np.testing.assert_allclose(np.ravel(plan.cog(plan.T_fl)), [xg1, yg1], atol=1e-14)


# ---------------------------------------------------------------------------------------------
# Independent simulation


def test_section_4_1_matches_simulation(robot, converged_plan, paper_plan):
    check_against_simulation(robot, converged_plan, "converged")
    check_against_simulation(robot, paper_plan, "n = 2")


def _random_cases(n):
    rng = np.random.default_rng(42)
    for _ in range(n):
        objective = HopObjective(
            velocity=rng.uniform(0.8, 1.25),
            step_length=rng.uniform(0.35, 0.48),
            step_height=rng.uniform(-0.04, 0.04),
        )
        takeoff = Shape.from_degrees(*(np.array([42.0, -9.5, 90.0]) + rng.uniform(-3, 3, 3)))
        touchdown = Shape.from_degrees(*(np.array([44.0, -42.5, 80.0]) + rng.uniform(-3, 3, 3)))
        foot = (float(rng.uniform(-2.0, 2.0)), float(rng.uniform(-0.3, 0.3)))
        yield objective, takeoff, touchdown, foot


def test_random_cases_match_simulation(robot):
    for k, (objective, takeoff, touchdown, foot) in enumerate(_random_cases(5)):
        plan = plan_flight(robot, objective, takeoff, touchdown, takeoff_foot=foot)
        assert plan.converged
        check_against_simulation(robot, plan, f"case {k}")


# ---------------------------------------------------------------------------------------------
# Boundary values, derivatives, quadrature


def test_boundary_states_satisfy_eqs_4_to_9(robot, converged_plan):
    p = robot.params
    plan = converged_plan
    g, nu = p.gravity, plan.objective.velocity
    for b, shape, foot_v, foot_a, ydot_g in (
        (plan.takeoff, PAPER_TAKEOFF, (0.0, 0.0), (0.0, 0.0), plan.Ydot_G_to),
        (
            plan.touchdown, PAPER_TOUCHDOWN,
            (plan.foot_motion.xdot, plan.foot_motion.ydot),
            (plan.foot_motion.xddot, plan.foot_motion.yddot),
            plan.Ydot_G_to - g * plan.T_fl,
        ),
    ):
        # the planner solves (7)-(9), (4)-(6) at the desired shape (theta3_td, not the real one)
        th = (b.theta12.position, b.theta23.position, shape.theta3)
        rates = (b.theta12.velocity, b.theta23.velocity, b.theta3.velocity)
        accs = (b.theta12.acceleration, b.theta23.acceleration, b.theta3.acceleration)
        where = f"t = {b.time:.4f} s"
        np.testing.assert_allclose(th[:2], [shape.theta12, shape.theta23], atol=1e-12,
                                   err_msg=f"shape {where}")
        np.testing.assert_allclose(
            analytic.cog_velocity(p, *th, *foot_v, *rates), [nu, ydot_g], atol=1e-12,
            err_msg=f"eqs. (7)-(8) {where}",
        )
        np.testing.assert_allclose(
            analytic.angular_momentum(p, th[0], th[1], *rates), plan.mu_G, atol=1e-12,
            err_msg=f"eq. (9) {where}",
        )
        np.testing.assert_allclose(
            analytic.cog_acceleration(p, *th, *rates, *foot_a, *accs), [0.0, -g], atol=1e-9,
            err_msg=f"eqs. (4)-(5) {where}",
        )
        np.testing.assert_allclose(
            analytic.angular_momentum_rate(p, th[0], th[1], *rates, *accs), 0.0, atol=1e-9,
            err_msg=f"eq. (6) {where}",
        )
    np.testing.assert_allclose(plan.takeoff.foot_position, (0.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(plan.takeoff.foot_velocity, (0.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(plan.takeoff.foot_acceleration, (0.0, 0.0), atol=1e-9)


def test_quintics_are_the_boundary_polynomials(converged_plan):
    plan = converged_plan
    for poly, name in ((plan.theta12_polynomial, "theta12"), (plan.theta23_polynomial, "theta23")):
        start = getattr(plan.takeoff, name)
        end = getattr(plan.touchdown, name)
        ref = QuinticPolynomial.from_boundary(start, end, plan.T_fl)
        np.testing.assert_allclose(poly.coefficients, ref.coefficients, rtol=1e-12, atol=1e-12,
                                   err_msg=f"{name} quintic")
        # the correction vanishes with its derivatives at both ends: zeta = theta^fl there
        for at_end, state in ((False, start), (True, end)):
            got = poly.boundary(at_end)
            np.testing.assert_allclose(
                dataclasses.astuple(got), dataclasses.astuple(state), rtol=1e-10, atol=1e-9,
                err_msg=f"{name} boundary at_end={at_end}",
            )
    # and at t*, zeta = theta^fl + K with the same rate
    ts = np.array([plan.t_star])
    z12, z23 = plan.knee_hip_angles(ts)
    np.testing.assert_allclose(
        [z12[0] - plan.theta12_polynomial.evaluate(ts)[0],
         z23[0] - plan.theta23_polynomial.evaluate(ts)[0]],
        [plan.K12, plan.K23], atol=1e-13,
    )


def test_derivatives_are_consistent(converged_plan):
    plan = converged_plan
    t = np.linspace(0.01, plan.T_fl - 0.01, 9)
    h = 1e-6
    # central differences: truncation ~ h^2 * third derivative (~1e4 rad/s^3) ~ 1e-8, roundoff
    # ~ 1e-16 / h ~ 1e-10 on angles, times the acceleration scale for the second derivatives
    for fn, scale in ((plan.knee_hip_angles, 1.0), (plan.foot, 1.0)):
        for d in (0, 1):
            plus, minus, mid = fn(t + h, d), fn(t - h, d), fn(t, d + 1)
            for k in range(2):
                np.testing.assert_allclose(
                    (plus[k] - minus[k]) / (2 * h), mid[k], rtol=1e-6, atol=1e-5 * scale,
                    err_msg=f"{fn.__name__} derivative {d + 1} component {k}",
                )
    for d in (0, 1):
        fd = (plan.theta3(t + h, d) - plan.theta3(t - h, d)) / (2 * h)
        np.testing.assert_allclose(fd, plan.theta3(t, d + 1), rtol=1e-6, atol=1e-5,
                                   err_msg=f"theta3 derivative {d + 1}")
    # vectorised over any shape
    grid = np.linspace(0, plan.T_fl, 12).reshape(3, 4)
    assert plan.theta3(grid).shape == (3, 4)
    assert plan.knee_hip_angles(grid)[0].shape == (3, 4)
    assert plan.foot(grid)[1].shape == (3, 4)


def test_quadrature_matches_adaptive_integration(converged_plan):
    plan = converged_plan

    def rate(t):
        return float(plan.theta3(np.array([t]), 1)[0])

    for t_end in (plan.t_star / 3, plan.T_fl):
        ref = plan.takeoff_shape.theta3 + quad(rate, 0.0, t_end, epsabs=1e-14, epsrel=1e-14,
                                               limit=200)[0]
        # the issue asks ~1e-9 rad so the 1e-6 simulation check has margin
        np.testing.assert_allclose(plan.theta3(t_end), ref, atol=1e-9, err_msg=f"t = {t_end}")
    ref = plan.takeoff_shape.theta3 + quad(rate, 0.0, plan.T_fl, epsabs=1e-14, epsrel=1e-14,
                                           limit=200)[0]
    np.testing.assert_allclose(plan.theta3_touchdown_real, ref, atol=1e-9,
                               err_msg="hot-path quadrature of eq. (17)")


def test_foot_extremes_match_a_dense_evaluation(paper_plan):
    t = np.linspace(0.0, paper_plan.T_fl, 20001)
    _, y = paper_plan.foot(t)
    # 64-point grid refined by a parabola, theta3 from the node interpolant: ~1 um
    assert paper_plan.foot_min == pytest.approx(y.min(), abs=2e-6)
    assert paper_plan.foot_apex == pytest.approx(y.max(), abs=2e-6)
    # ERRATA: touch-down is a local maximum of the foot height, so the foot dips just before it
    assert paper_plan.foot_min < 0.0 and paper_plan.foot_min_time > 0.9 * paper_plan.T_fl


def test_pinocchio_states_at_both_ends(robot, converged_plan):
    plan = converged_plan
    for (q, v, a), b in (
        (plan.takeoff_state_q_v_a(), plan.takeoff),
        (plan.touchdown_state_q_v_a(), plan.touchdown),
    ):
        check_configuration(robot, q, v)
        paper, rates, accs = q_to_paper(q), v_to_paper(q, v), a_to_paper(q, v, a)
        np.testing.assert_allclose(
            [paper.x_foot, paper.y_foot, paper.theta12, paper.theta23, paper.theta3],
            [*b.foot_position, b.theta12.position, b.theta23.position, b.theta3.position],
            atol=1e-13,
        )
        np.testing.assert_allclose(
            [rates.x_foot, rates.y_foot, rates.theta12, rates.theta23, rates.theta3],
            [*b.foot_velocity, b.theta12.velocity, b.theta23.velocity, b.theta3.velocity],
            atol=1e-12,
        )
        np.testing.assert_allclose(
            [accs.x_foot, accs.y_foot, accs.theta12, accs.theta23, accs.theta3],
            [*b.foot_acceleration, b.theta12.acceleration, b.theta23.acceleration,
             b.theta3.acceleration],
            atol=1e-8,
        )
    # Pinocchio agrees that the take-off COG moves at (nu, Ydot_G_to)
    data = robot.model.createData()
    q, v, _ = plan.takeoff_state_q_v_a()
    pin.centerOfMass(robot.model, data, q, v)
    np.testing.assert_allclose(data.vcom[0][:2], [1.0, plan.Ydot_G_to], atol=1e-12)


def test_kick_factors_give_the_same_plan(robot, converged_plan):
    # k1 = -1 with nu = 1: Xdot_F = -1; k4 = 2: Yddot_F = -2 g
    plan = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                       foot_motion=KickFactors(k1=-1.0, k2=0.0, k3=0.0, k4=2.0))
    assert plan.foot_motion == FootMotion(-1.0, 0.0, 0.0, -2.0 * robot.params.gravity)
    assert plan.mu_G == pytest.approx(converged_plan.mu_G, abs=1e-15)


def test_parameters_alone_plan_the_same(robot, converged_plan):
    plan = FlightPlanner(robot.params).plan(PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)
    assert plan.mu_G == converged_plan.mu_G and plan.K12 == converged_plan.K12


def test_takeoff_foot_only_translates_the_plan(robot, converged_plan):
    plan = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                       takeoff_foot=(3.0, 0.7))
    assert plan.mu_G == pytest.approx(converged_plan.mu_G, abs=1e-12)
    assert plan.foot_apex == pytest.approx(converged_plan.foot_apex + 0.7, abs=1e-12)
    np.testing.assert_allclose(plan.touchdown.foot_position,
                               np.add(converged_plan.touchdown.foot_position, (3.0, 0.7)),
                               atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Infeasible and invalid inputs


@pytest.mark.parametrize("velocity", [0.0, -1.0])
def test_no_hopping_in_place(velocity):
    with pytest.raises(InfeasibleHopError, match="cannot hop in place"):
        HopObjective(velocity, 0.4, 0.0)


def _raises(robot, match, objective=PAPER_OBJECTIVE, takeoff=PAPER_TAKEOFF,
            touchdown=PAPER_TOUCHDOWN, **kwargs):
    with pytest.raises(InfeasibleHopError, match=match):
        plan_flight(robot, objective, takeoff, touchdown, **kwargs)


def test_touchdown_cog_behind_takeoff(robot):
    _raises(robot, "not ahead of the take-off COG", objective=HopObjective(1.0, -0.2, 0.0))


def test_configuration_outside_joint_limits(robot):
    _raises(robot, "take-off knee angle .* outside its URDF limits",
            takeoff=Shape.from_degrees(170.0, -9.5, 90.0))
    _raises(robot, "touch-down hip angle .* outside its URDF limits",
            touchdown=Shape.from_degrees(44.0, -160.0, 80.0))
    _raises(robot, "knee must bend the same way", touchdown=Shape.from_degrees(-5.0, -42.5, 80.0))


def test_trajectory_outside_joint_limits(robot):
    # a pull-up that needs more knee than the URDF allows (the knee stops at 160 deg)
    _raises(robot, "knee angle spans .* outside its URDF limits",
            clearance=Clearance(0.45))


def test_no_real_pullup_solution(robot):
    # below the leg's reach from the COG at t*, and above it
    _raises(robot, "no real solution", clearance=Clearance(-0.05))
    _raises(robot, "no real solution", clearance=Clearance(0.5))


def test_secant_that_does_not_converge(robot):
    _raises(robot, "did not converge in 2 passes", settings=FlightSettings(max_passes=2))


def test_foot_below_the_ground(robot):
    # section 4.1 dips 0.12 mm before touch-down: no tolerance rejects it, 1 mm accepts it
    _raises(robot, "below the ground", settings=FlightSettings(ground_tolerance=0.0))
    # no pull-up at all: the foot scrapes 0.5 mm below the ground before touch-down
    _raises(robot, "below the ground", clearance=Clearance(0.0),
            settings=FlightSettings(ground_tolerance=1e-4))


def test_apex_outside_the_flight(robot):
    # a hop far down: the COG falls from take-off, eq. (19) gives t* < 0
    _raises(robot, "outside the flight", objective=HopObjective(1.0, 0.4, -0.5),
            clearance=Clearance(0.05, "apex"))


@pytest.mark.parametrize(
    "build",
    [
        lambda: HopObjective(float("nan"), 0.4, 0.0),
        lambda: FootMotion(xdot=float("inf")),
        lambda: KickFactors(k1=float("nan")),
        lambda: Clearance(0.05, "sometime"),
        lambda: Clearance(0.05, 1.5),
        lambda: FlightSettings(update="newton"),
        lambda: FlightSettings(max_passes=0),
        lambda: FlightSettings(tolerance=-1.0),
        lambda: FlightSettings(ground_tolerance=float("nan")),
        lambda: FlightSettings(zeta3_star="exact"),
    ],
)
def test_invalid_inputs(build):
    with pytest.raises(ConfigurationError):
        build()


def test_times_outside_the_flight(converged_plan):
    with pytest.raises(ConfigurationError, match=r"\[0, T_fl"):
        converged_plan.theta3(converged_plan.T_fl + 0.01)
    with pytest.raises(ConfigurationError):
        converged_plan.foot(np.array([-0.1, 0.0]))
    for bad in (math.nan, math.inf, -math.inf):
        for method in (converged_plan.knee_hip_angles, converged_plan.theta3, converged_plan.foot,
                       converged_plan.cog):
            with pytest.raises(ConfigurationError, match=r"\[0, T_fl"):
                method(np.array([0.0, bad]))


def _evaluations(plan, t):
    """Every trajectory method at every order on ``t``, in a fixed order."""
    out = []
    for d in (0, 1, 2):
        out.extend(plan.knee_hip_angles(t, d))
        out.append(plan.theta3(t, d))
        out.extend(plan.foot(t, d))
        out.extend(plan.cog(t, d))
    return out


def test_repeated_evaluations_equal_fresh_ones(robot):
    """Results memoised on one grid equal those of a plan that never saw the grid.

    Each reference value comes from a new plan object (no memo) asked for that one value;
    the memoised plan is asked in another order, across grid changes, after its previous
    answers were overwritten in place, and with non-contiguous input.
    """
    def fresh():
        return plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)

    t = np.linspace(0.0, fresh().T_fl, 37)
    calls = [(name, d) for d in (0, 1, 2) for name in ("knee_hip_angles", "theta3", "foot", "cog")]
    reference = []
    for name, d in calls:
        value = getattr(fresh(), name)(t, d)
        reference.extend(value if isinstance(value, tuple) else [value])

    plan = fresh()
    for name, d in reversed(calls):  # the foot first: it fills the memo with its inputs
        getattr(plan, name)(t, d)
    for value in _evaluations(plan, t):
        value[...] = np.nan  # a caller writing into a result must not reach the memo

    def check(times, label):
        for k, (got, want) in enumerate(zip(_evaluations(plan, times), reference, strict=True)):
            np.testing.assert_array_equal(got, want, err_msg=f"{label}: evaluation {k}")

    check(t, "memoised")
    plan.theta3(t[::2], 1)  # another grid replaces the memo
    plan.takeoff  # noqa: B018  boundary states use their own
    check(np.stack([t, t]).T[:, 0], "after a grid change, non-contiguous times")


def test_boundary_states_equal_the_trajectories_at_the_ends(converged_plan):
    plan = converged_plan
    for boundary, time in ((plan.takeoff, 0.0), (plan.touchdown, plan.T_fl)):
        t = np.array([time])
        assert boundary.time == time
        for d, field in enumerate(("position", "velocity", "acceleration")):
            z12, z23 = plan.knee_hip_angles(t, d)
            assert getattr(boundary.theta12, field) == z12[0], field
            assert getattr(boundary.theta23, field) == z23[0], field
            assert getattr(boundary.theta3, field) == plan.theta3(t, d)[0], field
        for d, name in enumerate(("foot_position", "foot_velocity", "foot_acceleration")):
            x, y = plan.foot(t, d)
            assert getattr(boundary, name) == (x[0], y[0]), name
        for d, name in enumerate(("cog_position", "cog_velocity")):
            x, y = plan.cog(t, d)
            assert getattr(boundary, name) == (x[0], y[0]), name


def test_wrong_types():
    with pytest.raises(ConfigurationError, match="Robot or RobotParameters"):
        plan_flight("robot", PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)  # type: ignore[arg-type]


def test_guess_plans_for_exactly_that_rate(robot, converged_plan):
    plan = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                       settings=FlightSettings(update="paper", max_passes=1),
                       theta3dot_td_guess=converged_plan.theta3dot_td)
    assert plan.passes == 1 and plan.theta3dot_td == converged_plan.theta3dot_td
    assert plan.residual == pytest.approx(converged_plan.residual, abs=1e-15)


def test_fractional_clearance_time(robot):
    plan = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                       clearance=Clearance(0.05, 0.45))
    assert plan.t_star == pytest.approx(0.45 * plan.T_fl, rel=1e-14)
    z12, _ = plan.knee_hip_angles(plan.t_star, 1)
    # f'(t*) = 0: the corrected rate at t* is the uncorrected one
    assert z12 == pytest.approx(plan.theta12_polynomial.evaluate(plan.t_star, 1), abs=1e-12)
    check_against_simulation(robot, plan, "t* = 0.45 T_fl")


def test_early_clearance_time_drives_the_foot_into_the_ground(robot):
    # with t* far from T_fl/2 the linear factor of f(t) swings the correction negative late in
    # the flight: the planner reports it instead of returning a colliding plan
    _raises(robot, "below the ground", clearance=Clearance(0.05, 0.3))


def test_grid_samples_equal_the_trajectories(converged_plan):
    """FlightPlan.sample (the controller's one pass) agrees with the single evaluations to
    round-off: the angles through a power basis, theta3 integrated piecewise."""
    plan = converged_plan
    t = np.linspace(0.0, plan.T_fl, 101)
    sampled = plan.sample(t)
    for d in (0, 1, 2):
        z12, z23 = plan.knee_hip_angles(t, d)
        rows = sampled.angles[d]
        # the same polynomials through their power basis: round-off of the largest value
        for got, want, name in ((rows[0], z12, "zeta12"), (rows[1], z23, "zeta23")):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-14 * max(1.0, np.abs(want).max()),
                                       err_msg=f"{name} ({d})")
        # theta3 from 24-node rules on [0, t] vs 3-node pieces summed: both ~1e-13 rad
        np.testing.assert_allclose(rows[2], plan.theta3(t, d), rtol=0, atol=1e-12,
                                   err_msg=f"theta3 ({d})")
    ax, ay = plan.foot(t, 2)
    np.testing.assert_allclose(sampled.foot[0][0], ax, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sampled.foot[0][1], ay, rtol=0, atol=1e-9)
    # a grid that starts late: theta3 there by the 24-node rule, then piecewise
    late = np.linspace(0.75 * plan.T_fl, plan.T_fl, 64)
    x, y = plan.sample(late, orders=(), foot=(0,)).foot[0]
    np.testing.assert_allclose(y, plan.foot(late)[1], rtol=0, atol=1e-13)
    np.testing.assert_allclose(x, plan.foot(late)[0], rtol=0, atol=1e-13)
    with pytest.raises(ConfigurationError, match="ascending"):
        plan.sample(t[::-1])
