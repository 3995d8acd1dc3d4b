"""One pass of the flight planner, and the theta3dot_td iteration over passes (section 3.2.3).

A pass takes a touch-down body rate theta3dot_td and returns the plan it implies: the
boundary rates and accelerations (eqs. 7-9, 4-6), the two quintic steer functions, the foot
pull-up gains (eqs. 22-27) and the integrated touch-down body angle (eq. 17).
:func:`iterate` updates theta3dot_td until that angle lands on the desired one.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from pinhop.errors import InfeasibleHopError
from pinhop.model import analytic
from pinhop.planning.flight.grids import ClearanceProfile
from pinhop.planning.flight.inputs import FlightSettings, Update, Zeta3Star
from pinhop.planning.flight.outputs import FlightPass
from pinhop.planning.polynomials import quintic_coefficients
from pinhop.planning.pullup import pullup_gains

Sextuple = tuple[float, float, float, float, float, float]


class FlightEnd(NamedTuple):
    """One end of the flight: the rows of eqs. (7)-(9) and (4)-(6) there (absolute rates).

    Attributes:
        inverse: Inverse of the 3 x 3 system (rows (-l s), (l c), (m)), row-major.
        lc: (a cos theta1, b cos theta2, c cos theta3) [m].
        ls: (a sin theta1, b sin theta2, c sin theta3) [m].
        esin: (e12 sin theta12, e23 sin theta23, e13 sin(theta12 + theta23)) [kg m^2].

    The lever terms are eqs. (1)-(2) too: sum(lc), sum(ls) is the vector from F to G.
    """

    inverse: tuple[float, ...]
    lc: tuple[float, float, float]
    ls: tuple[float, float, float]
    esin: tuple[float, float, float]
    #: When this end is the touch-down: (a b sin theta12, b c sin(theta3 - theta2) / det,
    #: -a c sin(theta3 - theta1) / det, m1, m2, m3) of eqs. (7)-(9) solved for the leg rates
    #: given theta3dot_td (``det`` is the first entry; zero for a straight knee).
    leg_rates: tuple[float, float, float, float, float, float]
    #: inverse, lc, ls and esin in one tuple: what the compiled passes read of this end.
    numbers: tuple[float, ...]


class FlightProblem(NamedTuple):
    """Everything a pass needs that does not depend on theta3dot_td (built once per plan)."""

    T: float
    takeoff: FlightEnd
    touchdown: FlightEnd
    forcing: tuple[tuple[float, float], tuple[float, float]]  # of (4)-(5) at both ends
    shapes: tuple[float, float, float, float, float, float]  # theta12, 23, 3 at both ends
    takeoff_rates: tuple[float, ...]  # u^to = base + mu * column, eqs. (7)-(9)
    touchdown_rates: tuple[float, ...]  # u1, u2, mu affine in theta3dot_td, eqs. (7)-(9)
    pullup: tuple[float, float, float, float, float]  # a, b, c, Y_G(t*) - y_target, knee sign
    constants: analytic.MomentumConstants
    profile: ClearanceProfile
    #: (d1, e12, e13, e23, d1 + d2, d1 + d2 + d3) of eq. (3), for the quadratures' loops
    quadrature: tuple[float, float, float, float, float, float]


def quadrature_constants(
    k: analytic.MomentumConstants,
) -> tuple[float, float, float, float, float, float]:
    """The constants of eq. (16) the quadrature loops use, summed once per robot."""
    d23 = k.d1 + k.d2
    return (k.d1, k.e12, k.e13, k.e23, d23, d23 + k.d3)


class PassResult(NamedTuple):
    """One evaluated pass: the plan for one theta3dot_td."""

    w: float  # theta3dot_td [rad/s]
    mu: float  # mu_G [kg m^2/s]
    residual: float  # theta3_real - theta3_td [rad]
    theta3_real: float
    coefficients: tuple[Sextuple, Sextuple]  # the two quintics, in s
    gains: tuple[float, float]  # K12, K23
    integrand: list[float]  # dtheta3/ds at the N nodes (corrected plan)
    at_star: tuple[float, float, float, float]  # theta12*, theta23*, their s-rates


def boundary_accelerations(
    end: FlightEnd, forcing: tuple[float, float], u1: float, u2: float, u3: float
) -> tuple[float, float, float]:
    """Eqs. (4)-(6) at one end: the absolute angular accelerations from the rates u_i.

    ``forcing``: the velocity-independent right-hand sides of (4)-(5), (-Xddot_F, -g -
    Yddot_F) [m/s^2].
    """
    lc1, lc2, lc3 = end.lc
    ls1, ls2, ls3 = end.ls
    es12, es23, es13 = end.esin
    sq1, sq2, sq3 = u1 * u1, u2 * u2, u3 * u3
    k1 = forcing[0] + lc1 * sq1 + lc2 * sq2 + lc3 * sq3
    k2 = forcing[1] + ls1 * sq1 + ls2 * sq2 + ls3 * sq3
    r12, r23 = u2 - u1, u3 - u2
    h12, h23, h13 = es12 * r12, es23 * r23, es13 * (r12 + r23)
    k3 = (h12 + h13) * u1 + (h12 + h23) * u2 + (h23 + h13) * u3  # -sum mdot_i u_i
    i11, i12, i13, i21, i22, i23, i31, i32, i33 = end.inverse
    return (
        i11 * k1 + i12 * k2 + i13 * k3,
        i21 * k1 + i22 * k2 + i23 * k3,
        i31 * k1 + i32 * k2 + i33 * k3,
    )


def steer_quintics(
    flight: FlightProblem, w: float
) -> tuple[float, Sextuple, Sextuple]:
    """mu_G and the quintics theta12^fl(s), theta23^fl(s) for theta3dot_td = w."""
    T = flight.T
    T2 = T * T
    u1d0, u1dw, u2d0, u2dw, mud0, mudw = flight.touchdown_rates
    bo1, bo2, bo3, io13, io23, io33 = flight.takeoff_rates
    u1d, u2d = u1d0 + u1dw * w, u2d0 + u2dw * w  # eqs. (7)-(9) at touch-down
    mu = mud0 + mudw * w
    u1o, u2o, u3o = bo1 + io13 * mu, bo2 + io23 * mu, bo3 + io33 * mu  # and at take-off
    forcing_o, forcing_d = flight.forcing
    eo1, eo2, eo3 = boundary_accelerations(flight.takeoff, forcing_o, u1o, u2o, u3o)
    ed1, ed2, ed3 = boundary_accelerations(flight.touchdown, forcing_d, u1d, u2d, w)
    p12o, p23o, _, p12d, p23d, _ = flight.shapes
    knee = quintic_coefficients(
        p12o, (u2o - u1o) * T, (eo2 - eo1) * T2, p12d, (u2d - u1d) * T, (ed2 - ed1) * T2
    )
    hip = quintic_coefficients(
        p23o, (u3o - u2o) * T, (eo3 - eo2) * T2, p23d, (w - u2d) * T, (ed3 - ed2) * T2
    )
    return mu, knee, hip


def _star_quadrature(
    k: tuple[float, float, float, float, float, float],
    muT: float,
    x12: list[float],
    x23: list[float],
    v12: list[float],
    v23: list[float],
    weights: tuple[float, ...],
) -> tuple[float, float]:
    """Eq. (16) along the uncorrected plan: (sum w_i rate_i, the rate at s*).

    At the M nodes on [0, s*] (``weights``) and at s* (the lists' last entry).
    ``k``: :func:`quadrature_constants`.

    The arithmetic of :func:`~pinhop.model.analytic.theta3_rates` (a test holds them equal),
    fused with the weighted sum in one loop of plain floats (the planner's hot path).
    """
    cos = math.cos
    d1, e12, e13, e23, d23, d3 = k
    acc = 0.0
    for z12, z23, r12, r23, wi in zip(x12, x23, v12, v23, weights):  # noqa: B905
        pp = e12 * cos(z12)
        rr = e13 * cos(z12 + z23)
        ss = pp + e23 * cos(z23) + rr
        acc += wi * ((muT + (d23 + ss + pp) * r23 + (d1 + pp + rr) * r12) / (d3 + ss + ss))
    z12, z23, r12, r23 = x12[-1], x23[-1], v12[-1], v23[-1]
    pp = e12 * cos(z12)
    rr = e13 * cos(z12 + z23)
    ss = pp + e23 * cos(z23) + rr
    return acc, (muT + (d23 + ss + pp) * r23 + (d1 + pp + rr) * r12) / (d3 + ss + ss)


def _corrected_quadrature(
    k: tuple[float, float, float, float, float, float],
    muT: float,
    x12: list[float],
    x23: list[float],
    v12: list[float],
    v23: list[float],
    gains: tuple[float, float],
    prof: ClearanceProfile,
) -> tuple[list[float], float]:
    """Eq. (16) along the corrected plan (eqs. 20-21) at the N nodes: (rates, eq. (17) sum).

    As :func:`_star_quadrature`, along ``zeta_ij = theta_ij + K_ij f`` with rates
    ``theta_ijdot + K_ij fdot``.
    """
    cos = math.cos
    d1, e12, e13, e23, d23, d3 = k
    K12, K23 = gains
    integrand: list[float] = []
    keep = integrand.append
    acc = 0.0
    for y12, y23, r12, r23, (fi, fd, wi) in zip(  # noqa: B905
        x12, x23, v12, v23, prof.corrected_nodes
    ):
        z12 = y12 + K12 * fi
        z23 = y23 + K23 * fi
        pp = e12 * cos(z12)
        rr = e13 * cos(z12 + z23)
        ss = pp + e23 * cos(z23) + rr
        rate = (muT + (d23 + ss + pp) * (r23 + K23 * fd) + (d1 + pp + rr) * (r12 + K12 * fd)) / (
            d3 + ss + ss
        )
        keep(rate)
        acc += wi * rate
    return integrand, acc


def evaluate_pass(
    flight: FlightProblem, w: float, zeta3_star: tuple[float, float] | None
) -> PassResult:
    """Plan for theta3dot_td = w: quintics, pull-up (eqs. 22-27) and eq. (17).

    ``zeta3_star``: (zeta3*, zeta3dot*) to use in eqs. (23), (25); ``None`` for the paper's
    approximation by the uncorrected plan's theta3*, theta3dot*.
    """
    T = flight.T
    prof = flight.profile
    k = flight.quadrature
    mu, knee, hip = steer_quintics(flight, w)
    # both joints at every node, per unit s: values and rates at the N nodes, then at the
    # M nodes on [0, s*] and at s*, and their rates
    row12, row23 = (np.array((knee, hip)) @ prof.evaluation).tolist()
    n, m = prof.nodes, prof.star_start
    n2 = 2 * n
    muT = mu * T
    p3o = flight.shapes[2]
    x12s, x23s, v12s, v23s = row12[m - 1], row23[m - 1], row12[-1], row23[-1]
    if zeta3_star is None:
        # eq. (16) along the uncorrected plan up to t*: theta3* (the paper's zeta3*)
        acc, last = _star_quadrature(
            k, muT, row12[n2:m], row23[n2:m], row12[m:], row23[m:], prof.star_weights
        )
        zeta3 = p3o + acc
        zeta3d = last / T
    else:
        zeta3, zeta3d = zeta3_star
    # foot pull-up, eqs. (22)-(27) with Ydot_F* = 0 and c cos(zeta3*) zeta3dot* ~ 0
    a, b, c, height, knee_sign = flight.pullup
    K12, K23 = pullup_gains(
        a, b,
        height - c * math.sin(zeta3),  # C1
        a * (zeta3d - (v12s + v23s) / T),  # B1
        b * (zeta3d - v23s / T),  # B2
        zeta3, x12s, x23s, knee_sign,
    )
    # eq. (17) along the corrected trajectories zeta12, zeta23 (eqs. 20-21)
    integrand, acc = _corrected_quadrature(
        k, muT, row12[:n], row23[:n], row12[n:n2], row23[n:n2], (K12, K23), prof
    )
    theta3_real = p3o + acc
    return PassResult(
        w, mu, theta3_real - flight.shapes[5], theta3_real, (knee, hip), (K12, K23), integrand,
        (x12s, x23s, v12s, v23s),
    )


def corrected_star(flight: FlightProblem, result: PassResult) -> tuple[float, float]:
    """(zeta3*, zeta3dot*) of a pass's corrected plan (f = 1, df/dt = 0 at t*)."""
    x12s, x23s, v12s, v23s = result.at_star
    K12, K23 = result.gains
    zeta3 = flight.shapes[2] + math.fsum(
        x * y for x, y in zip(flight.profile.w_star, result.integrand, strict=True)
    )
    (rate,) = analytic.theta3_rates(
        flight.constants, result.mu * flight.T, (x12s + K12,), (x23s + K23,), (v12s,), (v23s,)
    )
    zeta3d = rate / flight.T
    return zeta3, zeta3d


def iterate(
    flight: FlightProblem, settings: FlightSettings, w: float
) -> tuple[PassResult, list[FlightPass]]:
    """The theta3dot_td iteration (section 3.2.3): passes until converged or the limit."""
    previous = settings.zeta3_star == Zeta3Star.PREVIOUS
    secant = settings.update == Update.SECANT
    limit, tol, T = settings.pass_limit, settings.tolerance, flight.T
    history: list[FlightPass] = []
    star: tuple[float, float] | None = None
    w_prev = r_prev = 0.0
    while True:
        result = evaluate_pass(flight, w, star)
        residual = result.residual
        if not math.isfinite(residual):
            raise not_finite_error(len(history) + 1, w)
        history.append(FlightPass(w, residual, result.mu))
        if abs(residual) < tol or len(history) >= limit:
            break
        if previous:
            star = corrected_star(flight, result)
        if secant and len(history) > 1 and residual != r_prev:
            w_next = w - residual * (w - w_prev) / (residual - r_prev)
        else:
            w_next = w - residual / T  # the paper's update
        w_prev, r_prev, w = w, residual, w_next
    if secant and not abs(residual) < tol:
        raise not_converged_error(limit, abs(residual), tol)
    return result, history


# The errors of iterate, shared with the compiled passes (flight/compiled_passes.py).
def not_finite_error(pass_number: int, w: float) -> InfeasibleHopError:
    """Pass ``pass_number`` (from 1) integrated a non-finite body angle."""
    return InfeasibleHopError(
        f"pass {pass_number}: the integrated body angle is not finite "
        f"(theta3dot_td = {w!r} rad/s)"
    )


def not_converged_error(limit: int, residual: float, tol: float) -> InfeasibleHopError:
    """The secant update did not reach ``tol`` in ``limit`` passes (``residual``: |last|)."""
    return InfeasibleHopError(
        f"the theta3dot_td iteration did not converge in {limit} passes "
        f"(|theta3_real - theta3_td| = {residual:.3g} rad > {tol:g} rad)"
    )
