"""The controller's reference tables: fast paths checked against their plain definitions."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pinhop.control.hopping import HoppingController
from pinhop.control.interface import ReferenceTable
from pinhop.model.coordinates import paper_to_q, paper_to_v
from pinhop.model.dynamics import floating_base_inverse_dynamics
from pinhop.model.robot import load_robot
from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN
from pinhop.planning.limits import stance_inverse_dynamics
from pinhop.planning.sequence import HopSpec

HOP = HopSpec(objective=PAPER_OBJECTIVE, takeoff=PAPER_TAKEOFF, touchdown=PAPER_TOUCHDOWN)


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _hermite(table: ReferenceTable, t: float):
    """Plain numpy cubic Hermite angles and linear rates / torques (the definition)."""
    s = t / table.step
    i = min(int(s), table.q_ref.shape[0] - 2)
    w, h = s - i, table.step
    q = (
        (2 * w**3 - 3 * w**2 + 1) * table.q_ref[i]
        + (w**3 - 2 * w**2 + w) * h * table.v_ref[i]
        + (-2 * w**3 + 3 * w**2) * table.q_ref[i + 1]
        + (w**3 - w**2) * h * table.v_ref[i + 1]
    )
    v = (1 - w) * table.v_ref[i] + w * table.v_ref[i + 1]
    tau = (1 - w) * table.tau_ff[i] + w * table.tau_ff[i + 1]
    return q, v, tau


def test_references_at_matches_the_hermite_definition():
    rng = np.random.default_rng(42)
    n, step = 11, 0.02
    table = ReferenceTable(
        (n - 1) * step, step, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
        rng.normal(size=(n, 3)),
    )
    for t in np.concatenate([rng.uniform(0.0, table.duration, 50), [0.0, 0.1, 0.199999]]):
        got = table.at(float(t))
        for name, a, b in zip(("q", "v", "tau"), got, _hermite(table, float(t)), strict=True):
            # 1e-12: the same formula evaluated in another order (round-off only)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=f"{name} at t={t}")
    # beyond the end: the last angles held at zero rate, the last torque
    q, v, tau = table.at(table.duration + 0.01)
    np.testing.assert_array_equal(q, table.q_ref[-1], err_msg="held angles")
    np.testing.assert_array_equal(v, np.zeros(3), err_msg="held rates")
    np.testing.assert_array_equal(tau, table.tau_ff[-1], err_msg="held torque")


def test_rnea_rows_are_the_stance_inverse_dynamics_torques(robot):
    # The stance tables use RNEA's last three rows as the actuator torques: valid because
    # the contact point F is the root joint's origin (contact Jacobian (R(theta1), 0)).
    rng = np.random.default_rng(42)
    data = robot.create_data()
    for _ in range(20):
        q = paper_to_q(*rng.uniform([0.3, 0.5, 1.2], [1.0, 1.5, 1.8]), 0.0, 0.0)
        v = np.concatenate([[0.0, 0.0], rng.normal(size=3)])
        a = np.concatenate([[0.0, 0.0], rng.normal(size=3)])
        tau, _ = stance_inverse_dynamics(robot, q, v, a, data)
        fast = pin.rnea(robot.model, data, q, v, a)[2:5]
        # 1e-9 N m: a 5 x 5 solve against a direct read-out, round-off of ~100 N m terms
        np.testing.assert_allclose(fast, tau[2:5], rtol=0, atol=1e-9, err_msg=f"q={q}")


def test_flight_feedforward_is_the_floating_base_inverse_dynamics(robot):
    # The flight tables batch the computed torque; each grid point must equal the plain
    # per-point floating_base_inverse_dynamics of the plan's state.
    controller = HoppingController(robot, [HOP])
    plan = controller._first_flight
    table = controller._flight_references(plan)
    times = np.linspace(0.0, plan.T_fl, table.q_ref.shape[0])
    z12, z23 = plan.knee_hip_angles(times, 0)
    d12, d23 = plan.knee_hip_angles(times, 1)
    a12, a23 = plan.knee_hip_angles(times, 2)
    th3, d3 = plan.theta3(times, 0), plan.theta3(times, 1)
    (xf, yf), (vxf, vyf) = plan.foot(times, 0), plan.foot(times, 1)
    data = robot.create_data()
    for i in range(times.size):
        q = paper_to_q(z12[i], z23[i], th3[i], xf[i], yf[i])
        v = paper_to_v(q, vxf[i], vyf[i], d12[i], d23[i], d3[i])
        tau, _ = floating_base_inverse_dynamics(
            robot.model, data, q, v, np.array([a12[i], a23[i]]), 3
        )
        # 1e-9 N m: the same algebra in another order (round-off of ~10 N m terms)
        np.testing.assert_allclose(
            table.tau_ff[i, 1:], tau, rtol=0, atol=1e-9, err_msg=f"grid point {i}"
        )
    np.testing.assert_array_equal(table.tau_ff[:, 0], 0.0, err_msg="no ankle torque in flight")
