"""Quintic boundary polynomials (the flight and stance steer functions)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pinhop.errors import InfeasibleHopError
from pinhop.planning.polynomials import BoundaryState, QuinticPolynomial, evaluate_together


def _random_states(rng, n):
    for _ in range(n):
        yield (
            BoundaryState(*rng.uniform(-2, 2, 3) * (1.0, 10.0, 100.0)),
            BoundaryState(*rng.uniform(-2, 2, 3) * (1.0, 10.0, 100.0)),
            float(rng.uniform(0.05, 1.0)),
        )


def test_meets_the_six_boundary_values():
    rng = np.random.default_rng(42)
    for start, end, T in _random_states(rng, 50):
        poly = QuinticPolynomial.from_boundary(start, end, T)
        for at_end, want in ((False, start), (True, end)):
            # the values scale as x ~ 1, x' ~ 10 / T, x'' ~ 100 / T^2: relative 1e-12
            np.testing.assert_allclose(
                dataclasses.astuple(poly.boundary(at_end)), dataclasses.astuple(want),
                rtol=1e-10, atol=1e-9 / T**2, err_msg=f"T = {T}, at_end = {at_end}",
            )


def test_derivatives_are_consistent_and_vectorised():
    rng = np.random.default_rng(7)
    start, end, T = next(_random_states(rng, 1))
    poly = QuinticPolynomial.from_boundary(start, end, T)
    t = np.linspace(0.05, 0.95, 11) * T
    h = 1e-6 * T
    for d in (0, 1):
        fd = (poly.evaluate(t + h, d) - poly.evaluate(t - h, d)) / (2 * h)
        scale = np.abs(poly.evaluate(t, d + 1)).max()
        np.testing.assert_allclose(fd, poly.evaluate(t, d + 1), atol=1e-6 * scale,
                                   err_msg=f"derivative {d + 1}")
    grid = t.reshape(11, 1)
    assert poly.evaluate(grid).shape == (11, 1)
    assert poly.evaluate(float(t[3])) == pytest.approx(poly.evaluate(t)[3], rel=1e-15)


def test_is_the_unique_quintic():
    # any quintic is reproduced from its own boundary values
    rng = np.random.default_rng(3)
    T = 0.4
    coeffs = tuple(float(c) for c in rng.normal(size=6))
    poly = QuinticPolynomial(T, coeffs)  # type: ignore[arg-type]
    rebuilt = QuinticPolynomial.from_boundary(poly.boundary(False), poly.boundary(True), T)
    np.testing.assert_allclose(rebuilt.coefficients, coeffs, atol=1e-12)


@pytest.mark.parametrize("duration", [0.0, -0.1, float("nan"), float("inf")])
def test_rejects_bad_durations(duration):
    state = BoundaryState(0.0, 0.0, 0.0)
    with pytest.raises(InfeasibleHopError, match="duration"):
        QuinticPolynomial.from_boundary(state, state, duration)


def test_rejects_a_third_derivative():
    poly = QuinticPolynomial(1.0, (0.0, 1.0, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        poly.evaluate(0.5, 3)


def test_orders_evaluated_together_equal_each_alone():
    rng = np.random.default_rng(7)
    for start, end, T in _random_states(rng, 5):
        poly = QuinticPolynomial.from_boundary(start, end, T)
        t = np.linspace(0.0, T, 11)
        for got, d in zip(poly.evaluate_orders(t, (2, 0, 1)), (2, 0, 1), strict=True):
            np.testing.assert_array_equal(got, poly.evaluate(t, d), err_msg=f"derivative {d}")
        assert poly.evaluate_orders(0.5 * T, (1,))[0] == poly.evaluate(0.5 * T, 1)


def test_quintics_evaluated_together_equal_each_alone():
    rng = np.random.default_rng(3)
    T = 0.37
    polys = [QuinticPolynomial(T, tuple(rng.normal(size=6))) for _ in range(3)]
    t = np.linspace(0.0, T, 41)
    for d, rows in zip((0, 1, 2), evaluate_together(polys, t, (0, 1, 2)), strict=True):
        for poly, row in zip(polys, rows, strict=True):
            want = poly.evaluate(t, d)
            np.testing.assert_allclose(row, want, rtol=0, atol=1e-13 * np.abs(want).max(),
                                       err_msg=f"derivative {d}")
    with pytest.raises(ValueError, match="one duration"):
        evaluate_together([polys[0], QuinticPolynomial(1.0, (0.0,) * 6)], t, (0,))
