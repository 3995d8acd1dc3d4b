"""Touch-down impact (section 3.3): the paper's percussion equations against Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pinhop.errors import ConfigurationError, ContactError
from pinhop.model.coordinates import paper_to_q, paper_to_v
from pinhop.model.dynamics import point_bias_acceleration, point_jacobian
from pinhop.planning.impact import (
    compute_impact,
    impact_newton_euler,
    impact_pinocchio,
    post_impact_acceleration,
    touchdown_torques,
)
from pinhop.planning.stance import ankle_contact_3d

N_STATES = 25


def _random_touchdown(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A pre-impact state: bent knee, upright-ish body, foot moving down (and any way in x)."""
    q = paper_to_q(
        rng.uniform(0.2, 1.4),
        rng.uniform(-1.3, 0.3),
        rng.uniform(1.2, 1.9),
        rng.uniform(-2.0, 2.0),
        rng.uniform(-0.3, 0.3),
    )
    v = paper_to_v(q, rng.uniform(-2.0, 1.0), rng.uniform(-2.5, -0.2), *rng.uniform(-5, 5, 3))
    return q, v


@pytest.fixture(scope="module")
def states():
    rng = np.random.default_rng(42)
    return [_random_touchdown(rng) for _ in range(N_STATES)]


def _momentum_about_point(robot, q, v, point):
    """Angular momentum about a fixed world point [kg m^2/s], from Pinocchio."""
    data = robot.create_data()
    h = pin.computeCentroidalMomentum(robot.model, data, q, v)
    com = data.com[0][:2]
    linear = np.asarray(h.linear)[:2]
    lever = com - point
    return float(h.angular[2] + lever[0] * linear[1] - lever[1] * linear[0])


def test_paper_equations_agree_with_impulse_dynamics(robot, states):
    for k, (q, v) in enumerate(states):
        paper = impact_newton_euler(robot, q, v, require_compression=False)
        for contact, tol in (("kkt-2d", 1e-9), ("proximal-3d", 1e-9)):
            # kkt-2d is an exact solve (agreement ~1e-14); proximal-3d carries an error
            # proportional to its regularisation mu = 1e-12 (measured <= 5e-11)
            pinocchio = impact_pinocchio(robot, q, v, contact, require_compression=False)
            for name in ("v_plus", "P_F", "P_K", "P_H"):
                np.testing.assert_allclose(
                    getattr(paper, name),
                    getattr(pinocchio, name),
                    rtol=0,
                    atol=tol,
                    err_msg=f"state {k}: {name}, newton-euler vs {contact}",
                )
            np.testing.assert_allclose(
                paper.energy_lost,
                pinocchio.energy_lost,
                rtol=0,
                atol=tol,
                err_msg=f"state {k}: energy lost, newton-euler vs {contact}",
            )


@pytest.mark.parametrize("method", ["newton-euler", "kkt-2d", "proximal-3d"])
def test_impact_physics_identities(robot, states, method):
    # 1e-9: proximal-3d is off by O(mu = 1e-12) times velocities of order 10; the exact
    # methods meet these to ~1e-13
    tol = 1e-9
    model = robot.model
    data = robot.create_data()
    for k, (q, v) in enumerate(states):
        result = compute_impact(robot, q, v, method, require_compression=False)
        np.testing.assert_array_equal(result.q, q, err_msg=f"state {k}: configuration changed")
        foot = point_jacobian(model, data, q, robot.ankle_frame) @ result.v_plus
        np.testing.assert_allclose(foot, 0.0, atol=tol, err_msg=f"state {k}: foot moves after")
        F = q[0:2]
        np.testing.assert_allclose(
            _momentum_about_point(robot, q, result.v_plus, F),
            _momentum_about_point(robot, q, v, F),
            rtol=0,
            atol=tol,
            err_msg=f"state {k}: angular momentum about the contact point changed",
        )
        assert result.energy_lost >= -1e-12, f"state {k}: energy grew by {-result.energy_lost} J"
        # Carnot: an inelastic impact loses exactly the energy of the velocity jump
        dv = v - result.v_plus
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        np.testing.assert_allclose(
            result.energy_lost,
            0.5 * dv @ mass @ dv,
            rtol=1e-9,
            atol=1e-12,
            err_msg=f"state {k}: energy lost vs kinetic energy of the jump",
        )
        # the ground percussion is the jump of the total linear momentum
        pin.centerOfMass(model, data, q, v)
        vcom_minus = data.vcom[0][:2].copy()
        pin.centerOfMass(model, data, q, result.v_plus)
        jump = robot.params.total_mass * (data.vcom[0][:2] - vcom_minus)
        np.testing.assert_allclose(
            jump, result.P_F, rtol=0, atol=tol, err_msg=f"state {k}: M dV_G vs P_F"
        )


def test_pulling_ground_is_an_error(robot):
    q = paper_to_q(0.7, -0.6, 1.5, 0.0, 0.0)
    # the foot moves up at "touch-down": stopping it needs a downward percussion
    v = paper_to_v(q, 0.0, 1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ContactError, match="P_F"):
        impact_newton_euler(robot, q, v)
    with pytest.raises(ContactError, match="P_F"):
        impact_pinocchio(robot, q, v)
    flagged = impact_newton_euler(robot, q, v, require_compression=False)
    assert not flagged.ground_pushes, f"P_F = {flagged.P_F} should point down"
    assert flagged.P_F[1] < 0.0


def test_bad_inputs(robot):
    q = paper_to_q(0.7, -0.6, 1.5)
    v = paper_to_v(q, 0.0, -1.0, 0.0, 0.0, 0.0)
    bad_v = v.copy()
    bad_v[3] = np.nan
    with pytest.raises(ConfigurationError, match="NaN"):
        impact_newton_euler(robot, q, bad_v)
    with pytest.raises(ConfigurationError, match="NaN"):
        impact_pinocchio(robot, q, bad_v)
    with pytest.raises(ConfigurationError, match="mu"):
        impact_pinocchio(robot, q, v, "proximal-3d", mu=0.0)
    with pytest.raises(ConfigurationError, match="method"):
        compute_impact(robot, q, v, method="bounce")


def test_touchdown_torques_recover_flight_torques(robot):
    # free flight: tau = (0, 0, 0, knee, hip) -> ABA gives a; inverse dynamics must give tau back
    rng = np.random.default_rng(42)
    model, data = robot.model, robot.create_data()
    for k in range(10):
        q, v = _random_touchdown(rng)
        tau = np.concatenate([np.zeros(3), rng.uniform(-50, 50, 2)])
        a = pin.aba(model, data, q, v, tau)
        ankle = float(rng.uniform(-5, 5))
        got = touchdown_torques(robot, q, v, a, ankle_torque=ankle)
        expected = tau.copy()
        expected[2] = ankle
        # 1e-9 N m: rnea(aba(tau)) round trip, conditioning of M ~ 1e3
        np.testing.assert_allclose(got, expected, atol=1e-9, err_msg=f"state {k}")


def test_post_impact_acceleration_keeps_the_foot_still(robot, states):
    model = robot.model
    data = robot.create_data()
    models, datas = ankle_contact_3d(robot, data)
    rng = np.random.default_rng(42)
    for k, (q, v) in enumerate(states[:10]):
        result = impact_newton_euler(robot, q, v, require_compression=False)
        tau = np.array([0.0, 0.0, *rng.uniform(-30, 30, 3)])
        a = post_impact_acceleration(robot, q, result.v_plus, tau)
        foot_acc = point_jacobian(model, data, q, robot.ankle_frame) @ a + (
            point_bias_acceleration(model, data, q, result.v_plus, robot.ankle_frame)
        )
        np.testing.assert_allclose(foot_acc, 0.0, atol=1e-9, err_msg=f"state {k}: foot accel")
        settings = pin.ProximalSettings(1e-14, 1e-14, 1e-12, 1)
        reference = pin.constraintDynamics(
            model, data, q, result.v_plus, tau, models, datas, settings
        )
        # regularisation mu = 1e-12 -> error ~1e-10 on accelerations of order 100
        np.testing.assert_allclose(
            a, reference, atol=1e-8, err_msg=f"state {k}: vs constraintDynamics"
        )
