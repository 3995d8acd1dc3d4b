"""Quadrature and evaluation grids of the flight planner (normalised time s = t / T_fl).

Built once at import: the Gauss-Legendre rule of eq. (17), the check grid of the final
plan, and per clearance fraction s* = t*/T_fl the matrices that evaluate both quintics at
all nodes in one product (:class:`ClearanceProfile`).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.polynomial import legendre

from pinhop.planning.pullup import correction_profile

#: Gauss-Legendre nodes for eq. (17). 14 nodes integrate the section 4.1 flight to ~3e-11 rad,
#: 12 to ~5e-9 (tests/planning/test_flight.py compares with adaptive quadrature).
QUADRATURE_NODES = 14
#: Points of the grid on which the foot height and joint limits are checked (clustered at the
#: ends, where the foot is near the ground).
CHECK_POINTS = 64


def unit_gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the n-point Gauss-Legendre rule on [0, 1]."""
    x, w = legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def legendre_antiderivatives(s: np.ndarray, n: int) -> np.ndarray:
    """Matrix (len(s), n): integral from 0 to s of the shifted Legendre polynomial P_k(2s-1)."""
    out = np.empty((s.size, n))
    for k in range(n):
        coef = np.zeros(n)
        coef[k] = 1.0
        out[:, k] = 0.5 * legendre.legval(2.0 * s - 1.0, legendre.legint(coef, lbnd=-1.0))
    return out


NODES, WEIGHTS = unit_gauss_legendre(QUADRATURE_NODES)
#: Maps integrand values at the nodes to the Legendre coefficients of their interpolant.
INTERPOLATION = np.linalg.inv(legendre.legvander(2.0 * NODES - 1.0, QUADRATURE_NODES - 1))
CHECK_S = 0.5 * (1.0 - np.cos(np.linspace(0.0, math.pi, CHECK_POINTS)))
CHECK_INTEGRATION = legendre_antiderivatives(CHECK_S, QUADRATURE_NODES) @ INTERPOLATION
CHECK_POWERS = np.vander(CHECK_S, 6, increasing=True)
#: Nodes of the accurate quadrature behind FlightPlan.theta3(t), mapped to [0, t].
DENSE_NODES, DENSE_WEIGHTS = unit_gauss_legendre(24)
#: Nodes per grid interval of the cumulative quadrature behind FlightPlan.sample: on the
#: controller's 2 ms intervals 3 nodes integrate eq. (16) to round-off (error ~h^7 f^(6)).
PIECE_NODES = 3
PIECE_UNIT_NODES, PIECE_UNIT_WEIGHTS = unit_gauss_legendre(PIECE_NODES)


def partial_weights(s_star: float) -> np.ndarray:
    """Weights W_i with sum_i W_i g(s_i) = integral_0^{s*} of the interpolant of g."""
    return (legendre_antiderivatives(np.array([s_star]), QUADRATURE_NODES) @ INTERPOLATION)[0]


def check_matrix(f_check: np.ndarray) -> np.ndarray:
    """Linear map from the plan's numbers to six rows of values on the check grid.

    Input vector: [quintic12 (6), quintic23 (6), K12, K23, dtheta3/ds at the nodes (N),
    theta3^to, Y_G^to, T_fl Ydot_G^to, g T_fl^2 / 2]. Output rows (each CHECK_POINTS long):
    theta1, theta2, theta3 (the absolute angles), Y_G, zeta12, zeta23.
    """
    m, n = CHECK_POINTS, QUADRATURE_NODES
    cols = 14 + n + 4
    z12 = np.zeros((m, cols))
    z12[:, 0:6] = CHECK_POWERS
    z12[:, 12] = f_check
    z23 = np.zeros((m, cols))
    z23[:, 6:12] = CHECK_POWERS
    z23[:, 13] = f_check
    th3 = np.zeros((m, cols))
    th3[:, 14:14 + n] = CHECK_INTEGRATION
    th3[:, 14 + n] = 1.0
    yg = np.zeros((m, cols))
    yg[:, 15 + n] = 1.0
    yg[:, 16 + n] = CHECK_S
    yg[:, 17 + n] = -CHECK_S**2
    th2 = th3 - z23
    return np.vstack((th2 - z12, th2, th3, yg, z12, z23))


#: Gauss-Legendre nodes on [0, t*] for theta3* along the uncorrected plan (smoother than the
#: corrected one: 7 nodes give ~1e-11 rad in section 4.1).
STAR_NODES = 7
STAR_UNIT_NODES, STAR_UNIT_WEIGHTS = unit_gauss_legendre(STAR_NODES)


class ClearanceProfile(NamedTuple):
    """Everything that depends on s* = t*/T_fl only (built once per s*).

    Attributes:
        s_star: t* / T_fl [-].
        evaluation: (6, 2N + 2(M + 1)): a quintic's coefficients (in s) -> its values at the
            N nodes, its s-derivatives there, its values at the M nodes on [0, s*] and at s*,
            and its s-derivatives there (the two joints as the two rows of one product).
        nodes: N.
        star_nodes: M.
        star_weights: Weights of the M nodes on [0, s*] (sum = s*).
        w_star: Partial weights W*_i to s* of the N-node interpolant (N values).
        weights: The N-node rule's weights W_i.
        f: The pull-up profile f(s_i) at the nodes.
        df: df/ds(s_i).
        correction: (f, df/ds) at the nodes side by side, shape (2N,): the pull-up
            corrections of a joint's values and rates are its gain times this.
        check: :func:`check_matrix` for this s*.

    The short vectors are tuples of floats: the planner's passes loop over them in Python.
    """

    s_star: float
    evaluation: np.ndarray
    nodes: int
    star_nodes: int
    star_weights: tuple[float, ...]
    w_star: tuple[float, ...]
    weights: tuple[float, ...]
    f: tuple[float, ...]
    df: tuple[float, ...]
    correction: np.ndarray
    check: np.ndarray
    #: Where the rates on [0, s*] start in a row of ``evaluation``: 2N + M + 1.
    star_start: int
    #: (f, df, w) at each of the N nodes: what the corrected quadrature loops over.
    corrected_nodes: tuple[tuple[float, float, float], ...]


def clearance_profile(s_star: float) -> ClearanceProfile:
    """The :class:`ClearanceProfile` of ``s_star`` in (0, 1)."""
    s_nodes = np.asarray(NODES)
    s_star_nodes = np.concatenate((s_star * STAR_UNIT_NODES, [s_star]))
    columns = []
    for s in (s_nodes, s_star_nodes):
        powers = np.vander(s, 6, increasing=True)
        slopes = np.zeros_like(powers)
        slopes[:, 1:] = powers[:, :5] * np.arange(1, 6)
        columns.append((powers, slopes))
    (pn, sn), (ps, ss) = columns
    evaluation = np.ascontiguousarray(np.vstack((pn, sn, ps, ss)).T)
    f = tuple(np.asarray(correction_profile(s_nodes, 1.0, s_star)).tolist())
    df = tuple(np.asarray(correction_profile(s_nodes, 1.0, s_star, 1)).tolist())
    weights = tuple(WEIGHTS.tolist())
    return ClearanceProfile(
        s_star,
        evaluation,
        QUADRATURE_NODES,
        STAR_NODES,
        tuple((s_star * STAR_UNIT_WEIGHTS).tolist()),
        tuple(partial_weights(s_star).tolist()),
        weights,
        f,
        df,
        np.concatenate((
            correction_profile(s_nodes, 1.0, s_star), correction_profile(s_nodes, 1.0, s_star, 1)
        )),
        check_matrix(np.asarray(correction_profile(CHECK_S, 1.0, s_star))),
        2 * QUADRATURE_NODES + STAR_NODES + 1,
        tuple(zip(f, df, weights, strict=True)),
    )


HALF_PROFILE = clearance_profile(0.5)
#: Profiles for fixed fractions t*/T_fl (Clearance.time given as a number) are reused.
fraction_profile = lru_cache(maxsize=16)(clearance_profile)


CHECK_S_LIST = CHECK_S.tolist()


def refine_extremum(duration: float, y: list[float], i: int) -> tuple[float, float]:
    """(time, value) of the extremum of y (on the check grid) near index i.

    A parabola through the three grid points around i; an extremum at either end of the
    flight is the end value.
    """
    if i == 0 or i == len(y) - 1:
        return CHECK_S_LIST[i] * duration, y[i]
    s = CHECK_S_LIST
    h1, h2 = (s[i] - s[i - 1]) * duration, (s[i + 1] - s[i]) * duration
    d1 = (y[i] - y[i - 1]) / h1
    d2 = (y[i + 1] - y[i]) / h2
    curv = (d2 - d1) / (h1 + h2)
    if curv == 0.0:
        return s[i] * duration, y[i]
    slope = d1 + curv * h1
    tau = max(-h1, min(h2, -slope / (2.0 * curv)))
    return s[i] * duration + tau, y[i] + slope * tau + curv * tau * tau
