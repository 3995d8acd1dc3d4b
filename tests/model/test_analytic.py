"""The paper's hand-derived equations (pinhop.model.analytic) against Pinocchio's algorithms.

Every check runs on the same seeded random states (tests/model/conftest.py): shapes inside
the joint limits, any body angle and foot position, rates and accelerations larger than a
hop produces. Pinocchio is the independent reference: it knows only the URDF.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
from modelhelpers import assert_batch_close

from pinhop.model import analytic
from pinhop.model.coordinates import paper_to_v
from pinhop.model.robot import Robot

# Both sides evaluate the same physics in double precision through a few dozen operations,
# so they agree to ~1e-15 relative; 1e-10 (the bound) leaves 1e5 of margin for
# rounding and is still 1e5 below the effect of a wrong COM ratio in its 5th digit or of a
# wrong sign. "Relative" is to the largest magnitude of the quantity over the batch,
# because every quantity here passes through zero on some state (a pure rtol would then
# demand exact zeros).
RTOL = 1e-10


@dataclass(frozen=True)
class Batch:
    """The paper's state arrays (one row per state) and Pinocchio's results for them."""

    p: np.ndarray
    pdot: np.ndarray
    pddot: np.ndarray
    com: np.ndarray
    vcom: np.ndarray
    acom: np.ndarray
    mu_G: np.ndarray
    mu_G_dot: np.ndarray
    angular_row_in_paper_rates: np.ndarray
    linear_rows_in_paper_rates: np.ndarray


def _rates_to_v(q: np.ndarray) -> np.ndarray:
    """dv / d(Xdot_F, Ydot_F, theta12dot, theta23dot, theta3dot), built column by column.

    paper_to_v is linear in the rates, so its image of the unit vectors is the matrix.
    """
    return np.column_stack([paper_to_v(q, *unit) for unit in np.eye(5)])


@pytest.fixture(scope="module")
def batch(robot: Robot, paper_states: list) -> Batch:
    """Pinocchio's COM, centroidal momentum, its rate and A_G on every random state."""
    model, data = robot.model, robot.create_data()
    rows: dict[str, list[np.ndarray]] = {k: [] for k in Batch.__dataclass_fields__}
    for s in paper_states:
        pin.centerOfMass(model, data, s.q, s.v, s.a)
        rows["com"].append(data.com[0].copy())
        rows["vcom"].append(data.vcom[0].copy())
        rows["acom"].append(data.acom[0].copy())
        rows["mu_G"].append(pin.computeCentroidalMomentum(model, data, s.q, s.v).angular[2])
        pin.computeCentroidalMomentumTimeVariation(model, data, s.q, s.v, s.a)
        rows["mu_G_dot"].append(data.dhg.angular[2])
        ag = pin.ccrba(model, data, s.q, s.v) @ _rates_to_v(s.q)
        rows["angular_row_in_paper_rates"].append(ag[5].copy())
        rows["linear_rows_in_paper_rates"].append(ag[0:2].copy())
        rows["p"].append(s.p)
        rows["pdot"].append(s.pdot)
        rows["pddot"].append(s.pddot)
    return Batch(**{k: np.array(v) for k, v in rows.items()})


def test_pinocchio_motion_stays_in_the_plane(batch: Batch) -> None:
    """Sanity of the reference: COM z and its derivatives are zero (the model is planar)."""
    for name in ("com", "vcom", "acom"):
        np.testing.assert_allclose(
            getattr(batch, name)[:, 2], 0.0, atol=1e-12, err_msg=f"{name} z component"
        )


def test_cog_position_eqs_1_2(robot: Robot, batch: Batch) -> None:
    """(X_G, Y_G) of eqs. (1)-(2) equal pin.centerOfMass."""
    x, y, t12, t23, t3 = batch.p.T
    xg, yg = analytic.cog_position(robot.params, x, y, t12, t23, t3)
    assert_batch_close(
        np.column_stack([xg, yg]), batch.com[:, :2], RTOL, "COG position eqs. (1)-(2)"
    )


def test_cog_velocity(robot: Robot, batch: Batch) -> None:
    """cog_velocity and cog_jacobian @ pdot equal Pinocchio's COM velocity."""
    _, _, t12, t23, t3 = batch.p.T
    xd, yd = analytic.cog_velocity(robot.params, t12, t23, t3, *batch.pdot.T)
    assert_batch_close(np.column_stack([xd, yd]), batch.vcom[:, :2], RTOL, "cog_velocity")
    jac_pdot = np.array(
        [
            analytic.cog_jacobian(robot.params, *p[2:]) @ pdot
            for p, pdot in zip(batch.p, batch.pdot, strict=True)
        ]
    )
    assert_batch_close(jac_pdot, batch.vcom[:, :2], RTOL, "cog_jacobian @ pdot")


def test_cog_acceleration(robot: Robot, batch: Batch) -> None:
    """cog_acceleration and J pddot + bias equal Pinocchio's COM acceleration."""
    _, _, t12, t23, t3 = batch.p.T
    _, _, t12d, t23d, t3d = batch.pdot.T
    xdd, ydd = analytic.cog_acceleration(
        robot.params, t12, t23, t3, t12d, t23d, t3d, *batch.pddot.T
    )
    assert_batch_close(np.column_stack([xdd, ydd]), batch.acom[:, :2], RTOL, "cog_acceleration")
    split = np.array(
        [
            analytic.cog_jacobian(robot.params, *p[2:]) @ pddot
            + analytic.cog_bias_acceleration(robot.params, *p[2:], *pdot[2:])
            for p, pdot, pddot in zip(batch.p, batch.pdot, batch.pddot, strict=True)
        ]
    )
    assert_batch_close(
        split, batch.acom[:, :2], RTOL, "cog_jacobian @ pddot + cog_bias_acceleration"
    )


def test_cog_jacobian_is_the_linear_momentum_map(robot: Robot, batch: Batch) -> None:
    """M * cog_jacobian equals the linear rows of ccrba's A_G in the paper's rates."""
    jac = np.array([analytic.cog_jacobian(robot.params, *p[2:]) for p in batch.p])
    assert_batch_close(
        robot.params.total_mass * jac, batch.linear_rows_in_paper_rates, RTOL, "M J vs A_G[0:2]"
    )


def test_angular_momentum_eq_3_corrected(robot: Robot, batch: Batch) -> None:
    """mu_G = A3 th3d - A23 th23d - A12 th12d equals computeCentroidalMomentum (ERRATA 1)."""
    _, _, t12, t23, _ = batch.p.T
    _, _, t12d, t23d, t3d = batch.pdot.T
    mu = analytic.angular_momentum(robot.params, t12, t23, t12d, t23d, t3d)
    assert_batch_close(mu, batch.mu_G, RTOL, "mu_G eq. (3) corrected")


def test_angular_momentum_rate_eq_6(robot: Robot, batch: Batch) -> None:
    """d mu_G / dt (eq. 6) equals computeCentroidalMomentumTimeVariation."""
    _, _, t12, t23, _ = batch.p.T
    _, _, t12d, t23d, t3d = batch.pdot.T
    _, _, t12dd, t23dd, t3dd = batch.pddot.T
    mudot = analytic.angular_momentum_rate(
        robot.params, t12, t23, t12d, t23d, t3d, t12dd, t23dd, t3dd
    )
    assert_batch_close(mudot, batch.mu_G_dot, RTOL, "mu_G_dot eq. (6)")


def test_momentum_coefficients_match_ccrba(robot: Robot, batch: Batch) -> None:
    """A3, A23, A12 are the angular row of A_G: coefficients (0, 0, -A12, -A23, A3)."""
    _, _, t12, t23, _ = batch.p.T
    a3, a23, a12 = analytic.momentum_coefficients(robot.params, t12, t23)
    row = batch.angular_row_in_paper_rates
    zeros = np.zeros_like(a3)
    # foot translation moves the whole robot: no angular momentum about G
    scale = np.abs(row).max()
    np.testing.assert_allclose(
        row[:, :2],
        np.column_stack([zeros, zeros]),
        atol=RTOL * scale,
        err_msg="foot-rate coefficients of the angular row",
    )
    assert_batch_close(-a12, row[:, 2], RTOL, "A12 vs -A_G[5] . dv/dth12d")
    assert_batch_close(-a23, row[:, 3], RTOL, "A23 vs -A_G[5] . dv/dth23d")
    assert_batch_close(a3, row[:, 4], RTOL, "A3 vs A_G[5] . dv/dth3d")


def test_momentum_coefficient_gradients(robot: Robot, batch: Batch) -> None:
    """momentum_coefficient_gradients equal central differences of momentum_coefficients."""
    _, _, t12, t23, _ = batch.p.T
    h = 1e-6
    grads = analytic.momentum_coefficient_gradients(robot.params, t12, t23)
    plus12 = analytic.momentum_coefficients(robot.params, t12 + h, t23)
    minus12 = analytic.momentum_coefficients(robot.params, t12 - h, t23)
    plus23 = analytic.momentum_coefficients(robot.params, t12, t23 + h)
    minus23 = analytic.momentum_coefficients(robot.params, t12, t23 - h)
    for k, name in enumerate(("A3", "A23", "A12")):
        fd12 = (plus12[k] - minus12[k]) / (2 * h)
        fd23 = (plus23[k] - minus23[k]) / (2 * h)
        # truncation h^2/6 * |A'''| ~ 1e-13, rounding 1e-16 * 1 / 1e-6 ~ 1e-10 kg m^2: 1e-8
        np.testing.assert_allclose(grads[k][0], fd12, rtol=0, atol=1e-8, err_msg=f"d{name}/dth12")
        np.testing.assert_allclose(grads[k][1], fd23, rtol=0, atol=1e-8, err_msg=f"d{name}/dth23")


def test_momentum_as_printed_disagrees_with_pinocchio(robot: Robot, batch: Batch) -> None:
    """Eq. (3) with the printed '+' signs is wrong: the erratum proven, not asserted."""
    _, _, t12, t23, _ = batch.p.T
    _, _, t12d, t23d, t3d = batch.pdot.T
    printed = analytic.angular_momentum_as_printed(robot.params, t12, t23, t12d, t23d, t3d)
    error = np.abs(printed - batch.mu_G).max()
    # the body alone carries ~0.8 kg m^2 x a few rad/s: a real misprint shows as O(1)
    assert error > 0.1, f"printed eq. (3) is off by only {error:.3g} kg m^2/s"


def test_theta3_rate_eq_16(robot: Robot, batch: Batch) -> None:
    """Corrected eq. (16) recovers th3d from Pinocchio's mu_G; the printed one does not."""
    _, _, t12, t23, _ = batch.p.T
    _, _, t12d, t23d, t3d = batch.pdot.T
    rate = analytic.theta3_rate(robot.params, batch.mu_G, t12, t23, t12d, t23d)
    assert_batch_close(rate, t3d, RTOL, "theta3dot from eq. (16) corrected")
    printed = analytic.theta3_rate_as_printed(robot.params, batch.mu_G, t12, t23, t12d, t23d)
    error = np.abs(printed - t3d).max()
    assert error > 0.1, f"printed eq. (16) is off by only {error:.3g} rad/s"


def test_chain_inverse_dynamics_is_rnea(robot: Robot, paper_states: list) -> None:
    """Newton-Euler of the planar chain, vectorised, equals Pinocchio's RNEA (ankle, knee,
    hip rows) on every random state, the foot accelerating; and on all states at once."""
    model, data = robot.model, robot.create_data()
    reference = np.array([pin.rnea(model, data, s.q, s.v, s.a)[2:5] for s in paper_states])
    p = np.array([s.p for s in paper_states])
    pd = np.array([s.pdot for s in paper_states])
    pdd = np.array([s.pddot for s in paper_states])
    got = np.array(analytic.chain_inverse_dynamics(
        robot.params, (p[:, 2], p[:, 3], p[:, 4]), (pd[:, 2], pd[:, 3], pd[:, 4]),
        (pdd[:, 2], pdd[:, 3], pdd[:, 4]), (pdd[:, 0], pdd[:, 1]),
    )).T
    assert_batch_close(got, reference, RTOL, "chain_inverse_dynamics vs rnea")
    one = analytic.chain_inverse_dynamics(
        robot.params, tuple(p[0, 2:]), tuple(pd[0, 2:]), tuple(pdd[0, 2:]), tuple(pdd[0, :2])
    )
    np.testing.assert_allclose(one, reference[0], rtol=0, atol=1e-10 * np.abs(reference).max())


def test_theta3_rates_on_lists_equal_the_vectorised_form(robot: Robot, paper_states: list) -> None:
    k = analytic.momentum_constants(robot.params)
    p = np.array([s.p for s in paper_states])
    pd = np.array([s.pdot for s in paper_states])
    mu = 0.3
    vectorised = analytic.theta3_rate(robot.params, mu, p[:, 2], p[:, 3], pd[:, 2], pd[:, 3])
    lists = analytic.theta3_rates(k, mu, *(a.tolist() for a in (p[:, 2], p[:, 3], pd[:, 2],
                                                                 pd[:, 3])))
    np.testing.assert_allclose(lists, vectorised, rtol=1e-14, atol=1e-14)
    # the corrected form is the plain form on the corrected angles (eqs. 20-21)
    f = np.linspace(0.0, 1.0, len(p))
    fd = np.linspace(-2.0, 2.0, len(p))
    corrected = analytic.theta3_rates(
        k, mu, p[:, 2].tolist(), p[:, 3].tolist(), pd[:, 2].tolist(), pd[:, 3].tolist(),
        (0.2, -0.3, f.tolist(), fd.tolist()),
    )
    plain = analytic.theta3_rate(
        robot.params, mu, p[:, 2] + 0.2 * f, p[:, 3] - 0.3 * f, pd[:, 2] + 0.2 * fd,
        pd[:, 3] - 0.3 * fd,
    )
    np.testing.assert_allclose(corrected, plain, rtol=1e-13, atol=1e-13)


def test_absolute_momentum_coefficients_give_eq_3(robot: Robot, batch: Batch) -> None:
    """mu_G = m1 theta1dot + m2 theta2dot + m3 theta3dot equals Pinocchio's momentum."""
    k = analytic.momentum_constants(robot.params)
    got = []
    for p, pd in zip(batch.p, batch.pdot, strict=True):
        m1, m2, m3 = analytic.absolute_momentum_coefficients(k, p[2], p[3])
        w3 = pd[4]
        w2 = w3 - pd[3]
        w1 = w2 - pd[2]
        got.append(m1 * w1 + m2 * w2 + m3 * w3)
    assert_batch_close(np.array(got), batch.mu_G, RTOL, "eq. (3) in absolute rates")
