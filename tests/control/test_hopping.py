"""The hopping controller: settings validation, tabulated references, phase machine, ZMP bound.

Everything here drives :class:`HoppingController` with synthetic observations (no
simulator): planned states in, commands out, checked against the plans and against
Pinocchio's own dynamics.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pinhop.control.hopping import (
    FLIGHT,
    STANCE,
    ControllerSettings,
    HoppingController,
    TrackingGains,
)
from pinhop.control.interface import ContactInfo, JointCommand, Observation, joint_positions
from pinhop.errors import ConfigurationError
from pinhop.model.coordinates import paper_to_q, paper_to_v
from pinhop.model.robot import load_robot
from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN
from pinhop.planning.sequence import HopSpec

HOP = HopSpec(objective=PAPER_OBJECTIVE, takeoff=PAPER_TAKEOFF, touchdown=PAPER_TOUCHDOWN)
# Feed-forward identity: the torques are one linear solve from the planned state, so the
# accelerations they give back differ by rounding only (|a| ~ 1e2 rad/s^2, cond(M) ~ 1e3).
ID_TOL = 1e-9


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _observation(t, q, v, contact=False, force=(0.0, 0.0), foot=None):
    q = np.array(q, dtype=float)
    foot = np.array(q[:2] if foot is None else foot, dtype=float)
    return Observation(float(t), q, np.array(v, dtype=float),
                       ContactInfo(contact, foot, np.array(force, dtype=float)))


def _started(robot, hops=2, **settings):
    controller = HoppingController(robot, [HOP] * hops, ControllerSettings(**settings))
    q0, v0 = controller.initial_state()
    controller.reset(_observation(0.0, q0, v0))
    return controller


def _touch_down(controller, t, force=(0.0, 100.0), shift=0.0):
    """Feed the flight plan's own touch-down state at time ``t`` with the foot in contact."""
    q, v, _ = controller.records[-1].flight.touchdown_state_q_v_a()
    q = q.copy()
    q[0] += shift
    return controller.command(_observation(t, q, v, contact=True, force=force))


def _grid(refs):
    return np.arange(refs.q_ref.shape[0]) * refs.step


def _kkt_foot_pinned(robot, data, q, v, tau):
    """Accelerations with the ankle point pinned, straight from Pinocchio (not the planner)."""
    model, frame = robot.model, robot.ankle_frame
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    bias = pin.nonLinearEffects(model, data, q, v)
    jac = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)[:2]
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    world = pin.LOCAL_WORLD_ALIGNED
    gamma = pin.getFrameClassicalAcceleration(model, data, frame, world).linear[:2]
    nv = model.nv
    kkt = np.zeros((nv + 2, nv + 2))
    kkt[:nv, :nv], kkt[:nv, nv:], kkt[nv:, :nv] = mass, -jac.T, jac
    return np.linalg.solve(kkt, np.concatenate([tau - bias, -gamma]))[:nv]


# -- settings validation -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("flight_kp", (0.0, -1.0, 400.0)),
        ("flight_kd", (0.0, math.nan, 8.0)),
        ("stance_kp", (1500.0, 1500.0)),
        ("stance_kd", (40.0, 40.0, math.inf)),
    ],
)
def test_tracking_gains_reject_bad_gains(field, value):
    with pytest.raises(ConfigurationError, match=field):
        TrackingGains(**{field: value})


def test_pure_pd_scales_every_gain_and_drops_feedforward():
    base, scaled = TrackingGains(), TrackingGains.pure_pd(0.5)
    assert base.feedforward and not scaled.feedforward
    for name in ("flight_kp", "flight_kd", "stance_kp", "stance_kd"):
        np.testing.assert_allclose(getattr(scaled, name), 0.5 * np.array(getattr(base, name)),
                                   rtol=1e-15, err_msg=name)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("reference_step", 0.0),
        ("reference_step", -1e-3),
        ("reference_step", 0.03),
        ("reference_step", math.nan),
        ("zmp_margin", 0.0),
        ("zmp_margin", 1.5),
        ("min_flight_fraction", -0.1),
        ("min_flight_fraction", 1.0),
    ],
)
def test_controller_settings_reject_bad_values(field, value):
    with pytest.raises(ConfigurationError, match=field):
        ControllerSettings(**{field: value})


def test_controller_needs_a_first_hop(robot):
    with pytest.raises(ConfigurationError, match="at least one HopSpec"):
        HoppingController(robot, [])
    with pytest.raises(ConfigurationError, match="first hop"):
        HoppingController(robot, lambda k: None)


# -- tabulated references ----------------------------------------------------------------


def test_flight_references_are_the_plan_at_grid_points(robot):
    controller = _started(robot)
    plan, refs = controller.records[0].flight, controller._refs
    times = _grid(refs)
    assert refs.duration == plan.T_fl
    assert times[-1] == pytest.approx(plan.T_fl, rel=1e-12)  # the grid spans the flight
    z12, z23 = plan.knee_hip_angles(times)
    d12, d23 = plan.knee_hip_angles(times, 1)
    th3, d3 = plan.theta3(times), plan.theta3(times, 1)
    want_q = np.stack([th3 - z23 - z12, z12, z23], axis=1)
    want_v = np.stack([d3 - d23 - d12, d12, d23], axis=1)
    # the table stores the plan's own values: equal up to rounding
    np.testing.assert_allclose(refs.q_ref, want_q, rtol=0, atol=1e-12, err_msg="q_ref")
    np.testing.assert_allclose(refs.v_ref, want_v, rtol=0, atol=1e-11, err_msg="v_ref")
    assert np.all(refs.tau_ff[:, 0] == 0.0)  # no ankle torque through a massless foot in the air
    # the command interpolates through the nodes (t / step rounds, so allow 1e-9)
    q0, v0 = controller.initial_state()
    for i in range(0, times.size, 7):
        cmd = controller.command(_observation(times[i], q0, v0))
        assert controller.phase == FLIGHT
        np.testing.assert_allclose(cmd.q_ref, want_q[i], atol=1e-9, err_msg=f"node {i}")
        np.testing.assert_allclose(cmd.v_ref, want_v[i], atol=1e-7, err_msg=f"node {i}")
        np.testing.assert_allclose(cmd.tau_ff, refs.tau_ff[i], atol=1e-7, err_msg=f"node {i}")
        np.testing.assert_allclose(cmd.kp, TrackingGains().flight_kp, rtol=0, err_msg="gains")


def test_flight_feedforward_reproduces_planned_accelerations(robot):
    controller = _started(robot)
    plan, refs = controller.records[0].flight, controller._refs
    times = _grid(refs)
    z12, z23 = plan.knee_hip_angles(times)
    d12, d23 = plan.knee_hip_angles(times, 1)
    a12, a23 = plan.knee_hip_angles(times, 2)
    th3, d3, dd3 = plan.theta3(times), plan.theta3(times, 1), plan.theta3(times, 2)
    xf, yf = plan.foot(times)
    vxf, vyf = plan.foot(times, 1)
    data = robot.create_data()
    assert np.abs(refs.tau_ff[:, 1:]).max() > 1.0  # the identity is not trivially 0 = 0
    for i, t in enumerate(times):
        q = paper_to_q(z12[i], z23[i], th3[i], xf[i], yf[i])
        v = paper_to_v(q, vxf[i], vyf[i], d12[i], d23[i], d3[i])
        tau = np.zeros(robot.model.nv)
        tau[3:5] = refs.tau_ff[i, 1:]
        a = pin.aba(robot.model, data, q, v, tau)
        np.testing.assert_allclose(a[3:5], [a12[i], a23[i]], rtol=0, atol=ID_TOL,
                                   err_msg=f"joint accelerations at t = {t:.4f} s")
        # the body follows too: theta3ddot of eq. (16) is what free flight gives back
        assert abs(a[2] + a[3] + a[4] - dd3[i]) < ID_TOL, f"theta3ddot at t = {t:.4f} s"


def test_pure_pd_has_no_feedforward(robot):
    controller = _started(robot, gains=TrackingGains.pure_pd())
    assert np.all(controller._refs.tau_ff == 0.0)


def test_stance_references_and_feedforward_match_the_stance_plan(robot):
    controller = _started(robot)
    t_td = controller.records[0].flight.T_fl
    _touch_down(controller, t_td)
    assert controller.phase == STANCE
    stance, refs = controller.records[0].stance, controller._refs
    times = _grid(refs)
    assert refs.duration == stance.duration
    t12, t23, t1 = stance.angles(times)
    np.testing.assert_allclose(refs.q_ref, np.stack([t1, t12, t23], axis=1), atol=1e-12,
                               err_msg="stance q_ref is (theta1, theta12, theta23) of the plan")
    qs, vs, accs = stance.state(times)
    data = robot.create_data()
    for i, t in enumerate(times):
        tau = np.zeros(robot.model.nv)
        tau[2:5] = refs.tau_ff[i]
        a = _kkt_foot_pinned(robot, data, qs[i], vs[i], tau)
        np.testing.assert_allclose(a[2:5], accs[i, 2:5], rtol=0, atol=ID_TOL,
                                   err_msg=f"stance accelerations at t = {t:.4f} s")


# -- phase machine -----------------------------------------------------------------------


def test_phase_machine_runs_flight_stance_flight_then_done(robot):
    controller = _started(robot, hops=2)
    plan = controller.records[0].flight
    T_fl = plan.T_fl
    q_td, v_td, _ = plan.touchdown_state_q_v_a()
    # contacts before min_flight_fraction * T_fl (0.5) are the take-off ground, not a landing
    for fraction in (0.05, 0.3, 0.49):
        controller.command(_observation(fraction * T_fl, q_td, v_td, contact=True))
        assert controller.phase == FLIGHT, fraction
        assert controller.records[0].touchdown_time is None
    # past T_fl without contact: still flying (a late touch-down holds the final shape)
    cmd = controller.command(_observation(1.05 * T_fl, q_td, v_td))
    assert controller.phase == FLIGHT
    np.testing.assert_allclose(cmd.v_ref, 0.0, atol=0, err_msg="held final shape")
    # touch-down 3 mm past the plan's foothold: the next flight starts from where it is
    t_td = 1.05 * T_fl
    cmd = _touch_down(controller, t_td, shift=0.003)
    assert controller.phase == STANCE
    record = controller.records[0]
    assert record.touchdown_time == t_td
    assert record.foothold[0] == pytest.approx(q_td[0] + 0.003, abs=1e-15)
    np.testing.assert_array_equal(record.touchdown_v, v_td)  # measured, pre-impact
    assert record.stance is not None and record.predicted_v_plus is not None
    np.testing.assert_allclose(cmd.kp, TrackingGains().stance_kp, rtol=0, err_msg="gains")
    T_st = record.stance.duration
    assert 0.1 < T_st < 0.3  # eq. (28) at 1 m/s over about 0.2 m of COG travel
    for fraction in (0.0, 0.5, 0.999):
        q, v, _ = record.stance.state(fraction * T_st)
        controller.command(_observation(t_td + fraction * T_st, q, v, contact=True))
        assert controller.phase == STANCE, fraction
        assert len(controller.records) == 1
    q, v, _ = record.stance.state(T_st)
    controller.command(_observation(t_td + T_st, q, v))
    assert controller.phase == FLIGHT
    assert len(controller.records) == 2
    second = controller.records[1]
    assert second.takeoff_time == t_td + T_st
    assert second.flight.takeoff_foot == pytest.approx(record.foothold, abs=1e-15)
    assert not controller.done
    # the last flight lands: no stance is planned, the controller holds the landing shape
    q2, v2, _ = second.flight.touchdown_state_q_v_a()
    t2 = t_td + T_st + second.flight.T_fl
    cmd = controller.command(_observation(t2, q2, v2, contact=True, force=(0.0, 50.0)))
    assert controller.done
    assert second.touchdown_time == t2 and second.stance is None
    np.testing.assert_allclose(cmd.q_ref, joint_positions(q2), atol=1e-15, err_msg="hold")
    np.testing.assert_allclose(cmd.v_ref, 0.0, atol=0, err_msg="hold")
    # the foothold loop corrects the next commanded step by -K * (measured - asked step)
    gain = controller.settings.foothold_feedback
    step_error = record.foothold[0] - 0.0 - 0.4
    expected = record.foothold[0] + 0.4 - gain * step_error
    assert controller.planned_footholds[1][0] == pytest.approx(expected, abs=1e-6)
    assert second.objective.step_length == 0.4  # the asked objective is kept as asked


@pytest.mark.parametrize("fraction", [0.2, 0.8])
def test_min_flight_fraction_sets_the_earliest_touchdown(robot, fraction):
    controller = _started(robot, min_flight_fraction=fraction)
    T_fl = controller.records[0].flight.T_fl
    _touch_down(controller, (fraction - 0.05) * T_fl)
    assert controller.phase == FLIGHT
    _touch_down(controller, (fraction + 0.05) * T_fl)
    assert controller.phase == STANCE
    assert controller.records[0].touchdown_time == pytest.approx((fraction + 0.05) * T_fl)


# -- ankle torque bound (ZMP in the foot, section 3.4) -----------------------------------


def test_ankle_bound_keeps_the_zmp_in_the_foot(robot):
    params = robot.params
    controller = _started(robot)
    assert controller.settings.zmp_margin == 0.95
    q0, v0 = controller.initial_state()
    flying = controller.command(_observation(0.01, q0, v0, force=(0.0, 80.0)))
    assert flying.ankle_torque_bounds is None
    t_td = controller.records[0].flight.T_fl
    _touch_down(controller, t_td)
    stance = controller.records[0].stance
    q, v, _ = stance.state(0.05)
    for r_y in (10.0, 120.0, 300.0):
        cmd = controller.command(_observation(t_td + 0.05, q, v, True, force=(-7.0, r_y)))
        lo, hi = cmd.ankle_torque_bounds
        np.testing.assert_allclose(
            [lo, hi], [-0.95 * params.heel_length * r_y, 0.95 * params.toe_length * r_y],
            rtol=1e-14, err_msg=f"R_y = {r_y}",
        )
        torque = cmd.torque(joint_positions(q) + 0.3, np.zeros(3))  # large error: clipped
        assert lo <= torque[0] <= hi
    # the ground cannot pull: a negative R_y allows no ankle torque at all
    cmd = controller.command(_observation(t_td + 0.05, q, v, True, force=(0.0, -20.0)))
    assert cmd.ankle_torque_bounds == (0.0, 0.0)


def test_no_ankle_bound_without_truncation(robot):
    controller = _started(robot, truncate_ankle=False)
    _touch_down(controller, controller.records[0].flight.T_fl)
    assert controller.phase == STANCE
    q, v, _ = controller.records[0].stance.state(0.05)
    t = controller.records[0].touchdown_time + 0.05
    cmd = controller.command(_observation(t, q, v, True, force=(0.0, 100.0)))
    assert isinstance(cmd, JointCommand) and cmd.ankle_torque_bounds is None
