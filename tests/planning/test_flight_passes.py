"""The planner's fused quadratures (planning/flight/passes.py) against eq. (16) on lists."""

from __future__ import annotations

import math
from operator import mul

import numpy as np

from pinhop.model import analytic
from pinhop.model.robot import Robot
from pinhop.planning.flight.grids import HALF_PROFILE
from pinhop.planning.flight.passes import (
    _corrected_quadrature,
    _star_quadrature,
    quadrature_constants,
)


def _states(n: int, seed: int) -> list[list[float]]:
    rng = np.random.default_rng(seed)
    return [
        rng.uniform(0.3, 1.2, n).tolist(),  # theta12
        rng.uniform(-1.0, 0.2, n).tolist(),  # theta23
        rng.uniform(-3.0, 3.0, n).tolist(),  # their s-rates
        rng.uniform(-3.0, 3.0, n).tolist(),
    ]


def test_star_quadrature_is_eq16_summed_with_the_star_weights(robot: Robot) -> None:
    k = analytic.momentum_constants(robot.params)
    prof = HALF_PROFILE
    x12, x23, v12, v23 = _states(prof.star_nodes + 1, 3)  # the M nodes and s* last
    mu_t = -0.04
    rates = analytic.theta3_rates(k, mu_t, x12, x23, v12, v23)
    acc, last = _star_quadrature(
        quadrature_constants(k), mu_t, x12, x23, v12, v23, prof.star_weights
    )
    # the same operations in the same order: equal to the last bit
    assert acc == sum(map(mul, prof.star_weights, rates))
    assert last == rates[-1]


def test_corrected_quadrature_is_eq16_along_eqs20_21(robot: Robot) -> None:
    k = analytic.momentum_constants(robot.params)
    prof = HALF_PROFILE
    x12, x23, v12, v23 = _states(prof.nodes, 4)
    mu_t, gains = 0.03, (0.12, -0.08)
    rates = analytic.theta3_rates(k, mu_t, x12, x23, v12, v23, (*gains, prof.f, prof.df))
    integrand, acc = _corrected_quadrature(
        quadrature_constants(k), mu_t, x12, x23, v12, v23, gains, prof
    )
    assert integrand == rates
    assert acc == sum(map(mul, prof.weights, rates))
    assert math.isfinite(acc)
