"""The foot pull-up correction, eqs. (18)-(27), with the corrected quadratic (ERRATA item 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from pinhop.errors import InfeasibleHopError
from pinhop.model import analytic
from pinhop.planning.flight import (
    PAPER_OBJECTIVE,
    PAPER_TAKEOFF,
    PAPER_TOUCHDOWN,
    FlightSettings,
    plan_flight,
)
from pinhop.planning.pullup import (
    correction_profile,
    correction_profiles,
    pullup_candidates,
    pullup_gains,
)


@pytest.mark.parametrize("duration, fraction", [(0.2, 0.5), (0.2, 0.3), (0.35, 0.62), (1.0, 0.8)])
def test_profile_meets_its_eight_conditions(duration, fraction):
    ts = fraction * duration
    at = f"T = {duration}, t* = {ts}"
    for d in (0, 1, 2):
        # f, f', f'' vanish at both ends: the boundary values of the polynomials are kept
        for t in (0.0, duration):
            assert abs(correction_profile(t, duration, ts, d)) < 1e-12 / duration**d, (at, t, d)
    assert correction_profile(ts, duration, ts) == pytest.approx(1.0, abs=1e-13), at
    assert abs(correction_profile(ts, duration, ts, 1)) < 1e-11 / duration, at


def test_profile_derivatives_match_finite_differences():
    T, ts = 0.2, 0.07
    t = np.linspace(0.01, 0.19, 17)
    h = 1e-6
    for d in (0, 1):
        fd = (correction_profile(t + h, T, ts, d) - correction_profile(t - h, T, ts, d)) / (2 * h)
        scale = np.abs(correction_profile(t, T, ts, d + 1)).max()
        # central difference: h^2 f''' / 6 relative to the derivative's size, ~1e-8
        np.testing.assert_allclose(fd, correction_profile(t, T, ts, d + 1), atol=1e-6 * scale,
                                   err_msg=f"derivative {d + 1}")


def test_profile_rejects_a_third_derivative():
    with pytest.raises(ValueError):
        correction_profile(0.1, 0.2, 0.1, 3)


def _residuals_26_27(a, b, C1, B1, B2, zeta3, cand):
    alpha1 = zeta3 - cand.zeta12 - cand.zeta23
    alpha2 = zeta3 - cand.zeta23
    return (
        a * math.sin(alpha1) + b * math.sin(alpha2) - C1,  # eq. (26)
        B1 * math.cos(alpha1) + B2 * math.cos(alpha2),  # eq. (27)
    )


def test_candidates_solve_eqs_26_27():
    rng = np.random.default_rng(42)
    a, b = 0.3336, 0.2389
    solved = 0
    for _ in range(200):
        C1 = rng.uniform(-0.5, 0.5)
        B1, B2 = rng.uniform(-2, 2, 2)
        zeta3, th12, th23 = rng.uniform(1.2, 1.9), rng.uniform(-0.3, 1.2), rng.uniform(-1, 0.3)
        cands = pullup_candidates(a, b, C1, B1, B2, zeta3, th12, th23)
        for cand in cands:
            # exact solutions up to rounding of the quadratic's roots (~1e-15 relative)
            np.testing.assert_allclose(
                _residuals_26_27(a, b, C1, B1, B2, zeta3, cand), 0.0, atol=1e-10,
                err_msg=f"C1={C1}, B1={B1}, B2={B2}",
            )
            assert abs(cand.zeta12 - th12) <= math.pi and abs(cand.zeta23 - th23) <= math.pi
        # the two arcsin branches of a root bend the knee in opposite directions
        for first, second in zip(cands[::2], cands[1::2], strict=True):
            assert math.sin(first.zeta12) == pytest.approx(-math.sin(second.zeta12), abs=1e-12)
        solved += bool(cands)
    assert solved > 50  # the draw exercises real roots, not only the empty case


@pytest.fixture(scope="module")
def section_4_1_inputs(robot):
    """Inputs of eqs. (26)-(27) for section 4.1 (n = 2), recomputed outside the planner."""
    p = robot.params
    plan = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                       settings=FlightSettings(update="paper", max_passes=2))
    P12, P23 = plan.theta12_polynomial, plan.theta23_polynomial
    ts = plan.t_star

    def rate(t):  # eq. (16) along the uncorrected polynomials
        return analytic.theta3_rate(p, plan.mu_G, P12.evaluate(t), P23.evaluate(t),
                                    P12.evaluate(t, 1), P23.evaluate(t, 1))

    theta3 = PAPER_TAKEOFF.theta3 + quad(rate, 0.0, ts, epsabs=1e-14, epsrel=1e-14)[0]
    theta3dot = rate(ts)
    x12, x23 = P12.evaluate(ts), P23.evaluate(ts)
    v12, v23 = P12.evaluate(ts, 1), P23.evaluate(ts, 1)
    g = p.gravity
    a, b, c = p.cog_lever_a, p.cog_lever_b, p.cog_lever_c
    C1 = (-0.5 * g * ts**2 + plan.Ydot_G_to * ts + plan.cog_takeoff[1] - c * math.sin(theta3)
          - 0.05)
    B1 = a * (theta3dot - v12 - v23)
    B2 = b * (theta3dot - v23)
    return plan, (a, b, C1, B1, B2, theta3, x12, x23)


def test_section_4_1_gains_from_independent_inputs(section_4_1_inputs):
    plan, args = section_4_1_inputs
    K12, K23 = pullup_gains(*args, knee_sign=1.0)
    # theta3* here by adaptive quadrature, in the planner by a 7-node rule (~1e-11 rad apart)
    assert K12 == pytest.approx(plan.K12, abs=1e-8)
    assert K23 == pytest.approx(plan.K23, abs=1e-8)


def test_section_4_1_smallest_correction_flips_the_knee(section_4_1_inputs):
    plan, args = section_4_1_inputs
    cands = pullup_candidates(*args)
    smallest = min(cands, key=lambda c: abs(c.K12) + abs(c.K23))
    # ERRATA: the smallest-|K| choice bends the knee backwards (through the straight leg)
    assert smallest.zeta12 < 0.0 < PAPER_TAKEOFF.theta12
    assert (smallest.K12, smallest.K23) != (plan.K12, plan.K23)


def test_section_4_1_printed_quadratic_has_no_root(section_4_1_inputs):
    _, (A1, A2, C1, B1, B2, *_rest) = section_4_1_inputs
    qa = A1**2 * B2**2 - B1**2 * A2**2
    qc = B1**2 * A1**2 - B1**2 * C1**2 - A1**2 * B2**2
    printed = np.roots([qa, 2 * A2 * B1 * C1, qc])  # linear term as printed
    corrected = np.roots([qa, 2 * A2 * B1**2 * C1, qc])  # ERRATA item 3
    in_range = [r for r in printed if abs(r.imag) < 1e-12 and abs(r.real) <= 1.0]
    assert in_range == [], printed
    assert any(abs(r.imag) < 1e-12 and abs(r.real) <= 1.0 for r in corrected), corrected


def test_no_real_solution_raises():
    # the foot target lies farther from the COG than the two levers reach
    with pytest.raises(InfeasibleHopError, match="no real solution"):
        pullup_gains(0.3336, 0.2389, 0.7, 1.8, 1.3, 1.6, -0.26, 0.2, 1.0)


def test_no_knee_preserving_solution_raises():
    # both roots need the knee past +-160 deg: after wrapping near theta12* both bend it back
    args = (0.3336, 0.2389, -0.10444, 1.64102, 0.24560, 1.57834, -0.61174, -0.21097)
    assert all(not 0.0 < c.zeta12 < math.pi for c in pullup_candidates(*args))
    with pytest.raises(InfeasibleHopError, match="bends the knee the other way"):
        pullup_gains(*args, knee_sign=1.0)


def test_static_lower_leg_raises():
    with pytest.raises(InfeasibleHopError, match="B1 = 0"):
        pullup_gains(0.3336, 0.2389, 0.5, 0.0, 1.3, 1.6, 0.5, 0.2, 1.0)


def test_orders_evaluated_together_equal_each_alone():
    """The shared-power evaluation gives each order exactly, in any order and repetition."""
    T, ts = 0.2, 0.07
    t = np.linspace(0.0, T, 23)
    for orders in ((0, 1), (1, 0), (2, 0, 1), (1, 1)):
        together = correction_profiles(t, T, ts, orders)
        for d, got in zip(orders, together, strict=True):
            np.testing.assert_array_equal(got, correction_profile(t, T, ts, d), err_msg=str(orders))
        assert correction_profiles(0.05, T, ts, orders)[0] == correction_profile(0.05, T, ts,
                                                                                orders[0])
    with pytest.raises(ValueError):
        correction_profiles(t, T, ts, (0, 3))
