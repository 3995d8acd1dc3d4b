"""The paper's hand-derived kinematic and momentum equations (section 3.2.1-3.2.3).

Every function takes the parameters read from the URDF (:class:`RobotParameters`), so the
equations and Pinocchio share one source of truth. Functions accept floats or numpy arrays
(they broadcast). Equation numbers refer to the paper; where the paper is misprinted
(docs/ERRATA.md item 1) the corrected form is the default and the printed form is kept under a
name saying so, so that a test can show it is wrong.

Angles: theta1 = theta3 - theta23 - theta12 and theta2 = theta3 - theta23.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from pinhop.model.robot import RobotParameters

ArrayLike = float | np.ndarray


def _absolute_angles(
    theta12: ArrayLike, theta23: ArrayLike, theta3: ArrayLike
) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    theta2 = theta3 - theta23
    return theta2 - theta12, theta2, theta3


def cog_offset(
    params: RobotParameters, theta12: ArrayLike, theta23: ArrayLike, theta3: ArrayLike
) -> tuple[ArrayLike, ArrayLike]:
    """Vector from the foot F to the global COG G, eqs. (1)-(2) without X_F, Y_F [m]."""
    a, b, c = params.cog_lever_a, params.cog_lever_b, params.cog_lever_c
    t1, t2, t3 = _absolute_angles(theta12, theta23, theta3)
    return (
        a * np.cos(t1) + b * np.cos(t2) + c * np.cos(t3),
        a * np.sin(t1) + b * np.sin(t2) + c * np.sin(t3),
    )


def cog_position(
    params: RobotParameters,
    x_foot: ArrayLike,
    y_foot: ArrayLike,
    theta12: ArrayLike,
    theta23: ArrayLike,
    theta3: ArrayLike,
) -> tuple[ArrayLike, ArrayLike]:
    """Global COG (X_G, Y_G) [m], eqs. (1)-(2)."""
    dx, dy = cog_offset(params, theta12, theta23, theta3)
    return x_foot + dx, y_foot + dy


def cog_jacobian(
    params: RobotParameters, theta12: float, theta23: float, theta3: float
) -> np.ndarray:
    """d(X_G, Y_G) / d(X_F, Y_F, theta12, theta23, theta3), a 2 x 5 matrix (from eqs. 1-2)."""
    a, b, c = params.cog_lever_a, params.cog_lever_b, params.cog_lever_c
    t1, t2, t3 = _absolute_angles(theta12, theta23, theta3)
    # d/dtheta of the lever sum in x (sines) and y (cosines) per absolute angle
    sx = np.array([-a * np.sin(t1), -b * np.sin(t2), -c * np.sin(t3)])
    cy = np.array([a * np.cos(t1), b * np.cos(t2), c * np.cos(t3)])
    # d(theta1, theta2, theta3)/d(theta12, theta23, theta3)
    chain = np.array([[-1.0, -1.0, 1.0], [0.0, -1.0, 1.0], [0.0, 0.0, 1.0]])
    jac = np.zeros((2, 5))
    jac[0, 0] = 1.0
    jac[1, 1] = 1.0
    jac[0, 2:] = sx @ chain
    jac[1, 2:] = cy @ chain
    return jac


def cog_velocity(
    params: RobotParameters,
    theta12: ArrayLike,
    theta23: ArrayLike,
    theta3: ArrayLike,
    xdot_foot: ArrayLike,
    ydot_foot: ArrayLike,
    theta12dot: ArrayLike,
    theta23dot: ArrayLike,
    theta3dot: ArrayLike,
) -> tuple[ArrayLike, ArrayLike]:
    """COG velocity (Xdot_G, Ydot_G) [m/s], time derivative of eqs. (1)-(2)."""
    a, b, c = params.cog_lever_a, params.cog_lever_b, params.cog_lever_c
    t1, t2, t3 = _absolute_angles(theta12, theta23, theta3)
    w2 = theta3dot - theta23dot
    w1 = w2 - theta12dot
    xdot = xdot_foot - a * np.sin(t1) * w1 - b * np.sin(t2) * w2 - c * np.sin(t3) * theta3dot
    ydot = ydot_foot + a * np.cos(t1) * w1 + b * np.cos(t2) * w2 + c * np.cos(t3) * theta3dot
    return xdot, ydot


def cog_acceleration(
    params: RobotParameters,
    theta12: ArrayLike,
    theta23: ArrayLike,
    theta3: ArrayLike,
    theta12dot: ArrayLike,
    theta23dot: ArrayLike,
    theta3dot: ArrayLike,
    xddot_foot: ArrayLike,
    yddot_foot: ArrayLike,
    theta12ddot: ArrayLike,
    theta23ddot: ArrayLike,
    theta3ddot: ArrayLike,
) -> tuple[ArrayLike, ArrayLike]:
    """COG acceleration (Xddot_G, Yddot_G) [m/s^2], the left-hand sides of eqs. (4)-(5).

    Equals ``J(theta) pddot + bias(theta, thetadot)``; see :func:`cog_bias_acceleration`.
    """
    a, b, c = params.cog_lever_a, params.cog_lever_b, params.cog_lever_c
    t1, t2, t3 = _absolute_angles(theta12, theta23, theta3)
    w2 = theta3dot - theta23dot
    w1 = w2 - theta12dot
    e2 = theta3ddot - theta23ddot
    e1 = e2 - theta12ddot
    s1, s2, s3 = np.sin(t1), np.sin(t2), np.sin(t3)
    c1, c2, c3 = np.cos(t1), np.cos(t2), np.cos(t3)
    xddot = (
        xddot_foot
        - a * s1 * e1 - b * s2 * e2 - c * s3 * theta3ddot
        - a * c1 * w1**2 - b * c2 * w2**2 - c * c3 * theta3dot**2
    )
    yddot = (
        yddot_foot
        + a * c1 * e1 + b * c2 * e2 + c * c3 * theta3ddot
        - a * s1 * w1**2 - b * s2 * w2**2 - c * s3 * theta3dot**2
    )
    return xddot, yddot


def cog_bias_acceleration(
    params: RobotParameters,
    theta12: float,
    theta23: float,
    theta3: float,
    theta12dot: float,
    theta23dot: float,
    theta3dot: float,
) -> np.ndarray:
    """Velocity-product part of the COG acceleration (zero second derivatives) [m/s^2]."""
    return np.array(
        cog_acceleration(
            params, theta12, theta23, theta3, theta12dot, theta23dot, theta3dot,
            0.0, 0.0, 0.0, 0.0, 0.0,
        )
    )


@dataclass(frozen=True)
class MomentumConstants:
    """The constants d_i and e_ij below eq. (3) [kg m^2], exactly as printed in the paper."""

    d1: float
    d2: float
    d3: float
    e12: float
    e13: float
    e23: float


@lru_cache(maxsize=32)
def momentum_constants(params: RobotParameters) -> MomentumConstants:
    """d1, d2, d3, e12, e13, e23 of eq. (3) from the robot's parameters."""
    l1, l2, l3 = (link.length for link in params.links)
    m1, m2, m3 = (link.mass for link in params.links)
    i1, i2, i3 = (link.inertia for link in params.links)
    al, be, ga = params.alpha, params.beta, params.gamma
    total = m1 + m2 + m3
    return MomentumConstants(
        d1=i1 + l1**2 / total * m1 * (m2 + m3) * (1 - al) ** 2,
        d2=i2 + l2**2 / total * (be**2 * m1 * m2 + (m1 + (1 - be) ** 2 * m2) * m3),
        d3=i3 + l3**2 / total * ga**2 * m3 * (m1 + m2),
        e12=l1 * l2 / total * m1 * (1 - al) * (be * m2 + m3),
        e13=l1 * l3 / total * ga * m1 * m3 * (1 - al),
        e23=l2 * l3 / total * ga * m3 * (m1 + (1 - be) * m2),
    )


def momentum_coefficients(
    params: RobotParameters, theta12: ArrayLike, theta23: ArrayLike
) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """The coefficients (A3, A23, A12) of eq. (3) [kg m^2]; they do not depend on theta3."""
    return momentum_coefficients_of(momentum_constants(params), theta12, theta23)


def momentum_coefficients_of(
    k: MomentumConstants, theta12: ArrayLike, theta23: ArrayLike
) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """(A3, A23, A12) of eq. (3) from the constants ``k`` (hot paths keep ``k`` at hand)."""
    pp = k.e12 * np.cos(theta12)
    rr = k.e13 * np.cos(theta12 + theta23)
    ss = pp + k.e23 * np.cos(theta23) + rr
    return k.d1 + k.d2 + k.d3 + ss + ss, k.d1 + k.d2 + ss + pp, k.d1 + pp + rr


def theta3_rates(
    k: MomentumConstants,
    mu_G: float,
    theta12: Sequence[float],
    theta23: Sequence[float],
    theta12dot: Sequence[float],
    theta23dot: Sequence[float],
    correction: tuple[float, float, Sequence[float], Sequence[float]] | None = None,
) -> list[float]:
    """Eq. (16) at a few states given as lists of floats (``math``, no numpy) [rad/s].

    :func:`theta3_rate_of` for the flight planner's hot path, where the arrays are a dozen
    long and numpy's per-call cost exceeds the arithmetic; a test holds the two equal. In
    normalised time pass ``mu_G T`` and s-derivatives (the result is then dtheta3/ds).

    Args:
        k: The constants of eq. (3).
        mu_G: Angular momentum about the COG [kg m^2/s].
        theta12: Knee angles [rad].
        theta23: Hip angles [rad].
        theta12dot: Knee rates [rad/s].
        theta23dot: Hip rates [rad/s].
        correction: ``(K12, K23, f, fdot)``: evaluate along the corrected angles of eqs.
            (20)-(21), ``zeta_ij = theta_ij + K_ij f`` with rates ``theta_ijdot + K_ij fdot``
            (``f``, ``fdot`` at the same states).
    """
    cos = math.cos
    d1, e12, e13, e23 = k.d1, k.e12, k.e13, k.e23
    d23 = d1 + k.d2
    d3 = d23 + k.d3
    # A12 = d1 + pp + rr, A23 = d1 + d2 + ss + pp, A3 = d1 + d2 + d3 + 2 ss (eq. 3)
    if correction is None:
        return [
            (mu_G + (d23 + ss + pp) * v23 + (d1 + pp + rr) * v12) / (d3 + ss + ss)
            for z12, z23, v12, v23 in zip(theta12, theta23, theta12dot, theta23dot)  # noqa: B905
            for pp in (e12 * cos(z12),)
            for rr in (e13 * cos(z12 + z23),)
            for ss in (pp + e23 * cos(z23) + rr,)
        ]
    K12, K23, f, fdot = correction
    return [
        (mu_G + (d23 + ss + pp) * (v23 + K23 * fd) + (d1 + pp + rr) * (v12 + K12 * fd))
        / (d3 + ss + ss)
        for x12, x23, v12, v23, fi, fd in zip(  # noqa: B905
            theta12, theta23, theta12dot, theta23dot, f, fdot
        )
        for z12 in (x12 + K12 * fi,)
        for z23 in (x23 + K23 * fi,)
        for pp in (e12 * cos(z12),)
        for rr in (e13 * cos(z12 + z23),)
        for ss in (pp + e23 * cos(z23) + rr,)
    ]


def absolute_momentum_coefficients(
    k: MomentumConstants, theta12: float, theta23: float
) -> tuple[float, float, float]:
    """(m1, m2, m3) with mu_G = m1 theta1dot + m2 theta2dot + m3 theta3dot [kg m^2].

    Eq. (3) (corrected) in the absolute rates: m1 = A12, m2 = A23 - A12, m3 = A3 - A23.
    Plain floats (``math``): the flight planner's boundary systems (7)-(9).
    """
    c12, c23, c123 = math.cos(theta12), math.cos(theta23), math.cos(theta12 + theta23)
    return (
        k.d1 + k.e12 * c12 + k.e13 * c123,
        k.d2 + k.e12 * c12 + k.e23 * c23,
        k.d3 + k.e23 * c23 + k.e13 * c123,
    )


def momentum_coefficient_gradients(
    params: RobotParameters, theta12: ArrayLike, theta23: ArrayLike
) -> tuple[tuple[ArrayLike, ArrayLike], tuple[ArrayLike, ArrayLike], tuple[ArrayLike, ArrayLike]]:
    """Partial derivatives ((dA3/dth12, dA3/dth23), (dA23/...), (dA12/...)) [kg m^2/rad]."""
    k = momentum_constants(params)
    s12, s23, s123 = np.sin(theta12), np.sin(theta23), np.sin(theta12 + theta23)
    return (
        (-2 * k.e12 * s12 - 2 * k.e13 * s123, -2 * k.e23 * s23 - 2 * k.e13 * s123),
        (-2 * k.e12 * s12 - k.e13 * s123, -k.e23 * s23 - k.e13 * s123),
        (-k.e12 * s12 - k.e13 * s123, -k.e13 * s123),
    )


def angular_momentum(
    params: RobotParameters,
    theta12: ArrayLike,
    theta23: ArrayLike,
    theta12dot: ArrayLike,
    theta23dot: ArrayLike,
    theta3dot: ArrayLike,
) -> ArrayLike:
    """Angular momentum about the COG, eq. (3) with the corrected signs [kg m^2/s].

    ``mu_G = A3 theta3dot - A23 theta23dot - A12 theta12dot`` (docs/ERRATA.md item 1).
    """
    a3, a23, a12 = momentum_coefficients(params, theta12, theta23)
    return a3 * theta3dot - a23 * theta23dot - a12 * theta12dot


def angular_momentum_as_printed(
    params: RobotParameters,
    theta12: ArrayLike,
    theta23: ArrayLike,
    theta12dot: ArrayLike,
    theta23dot: ArrayLike,
    theta3dot: ArrayLike,
) -> ArrayLike:
    """Eq. (3) exactly as printed (``+`` signs). Wrong; kept so tests can show it."""
    a3, a23, a12 = momentum_coefficients(params, theta12, theta23)
    return a3 * theta3dot + a23 * theta23dot + a12 * theta12dot


def angular_momentum_rate(
    params: RobotParameters,
    theta12: ArrayLike,
    theta23: ArrayLike,
    theta12dot: ArrayLike,
    theta23dot: ArrayLike,
    theta3dot: ArrayLike,
    theta12ddot: ArrayLike,
    theta23ddot: ArrayLike,
    theta3ddot: ArrayLike,
) -> ArrayLike:
    """Time derivative of the angular momentum about the COG, left side of eq. (6) [N m]."""
    a3, a23, a12 = momentum_coefficients(params, theta12, theta23)
    (g3a, g3b), (g23a, g23b), (g12a, g12b) = momentum_coefficient_gradients(
        params, theta12, theta23
    )
    a3dot = g3a * theta12dot + g3b * theta23dot
    a23dot = g23a * theta12dot + g23b * theta23dot
    a12dot = g12a * theta12dot + g12b * theta23dot
    return (
        a3 * theta3ddot - a23 * theta23ddot - a12 * theta12ddot
        + a3dot * theta3dot - a23dot * theta23dot - a12dot * theta12dot
    )


def theta3_rate(
    params: RobotParameters,
    mu_G: ArrayLike,
    theta12: ArrayLike,
    theta23: ArrayLike,
    theta12dot: ArrayLike,
    theta23dot: ArrayLike,
) -> ArrayLike:
    """Body rate from the Chaplygin form, eq. (16) corrected (docs/ERRATA.md item 2) [rad/s].

    ``theta3dot = (mu_G + A23 theta23dot + A12 theta12dot) / A3``; the right-hand side does not
    depend on theta3, which is what lets eq. (17) integrate it.
    """
    return theta3_rate_of(momentum_constants(params), mu_G, theta12, theta23, theta12dot,
                          theta23dot)


def theta3_rate_of(
    k: MomentumConstants,
    mu_G: ArrayLike,
    theta12: ArrayLike,
    theta23: ArrayLike,
    theta12dot: ArrayLike,
    theta23dot: ArrayLike,
    coefficients: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
) -> ArrayLike:
    """Eq. (16) from the constants ``k`` [rad/s].

    In normalised time s = t / T, pass ``mu_G T`` and the s-derivatives: the result is then
    dtheta3/ds. ``coefficients``: :func:`momentum_coefficients_of` at these angles if the
    caller has them already.
    """
    a3, a23, a12 = (
        momentum_coefficients_of(k, theta12, theta23) if coefficients is None else coefficients
    )
    return (mu_G + a23 * theta23dot + a12 * theta12dot) / a3


def theta3_acceleration(
    k: MomentumConstants,
    theta3dot: ArrayLike,
    theta12: ArrayLike,
    theta23: ArrayLike,
    theta12dot: ArrayLike,
    theta23dot: ArrayLike,
    theta12ddot: ArrayLike,
    theta23ddot: ArrayLike,
    coefficients: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
) -> ArrayLike:
    """Time derivative of eq. (16) with mu_G constant (eq. 6): theta3ddot [rad/s^2].

    ``theta3dot`` is eq. (16)'s value at the same state (:func:`theta3_rate_of`);
    ``coefficients`` as there.
    """
    a3, a23, a12 = (
        momentum_coefficients_of(k, theta12, theta23) if coefficients is None else coefficients
    )
    s12, s23, s123 = np.sin(theta12), np.sin(theta23), np.sin(theta12 + theta23)
    # d/dt of A3, A23, A12 (their gradients, momentum_coefficient_gradients, times the rates)
    e12d, e13d, e23d = k.e12 * s12 * theta12dot, k.e13 * s123 * (theta12dot + theta23dot), (
        k.e23 * s23 * theta23dot
    )
    a3dot = -2.0 * (e12d + e13d + e23d)
    a23dot = -2.0 * e12d - e13d - e23d
    a12dot = -e12d - e13d
    return (
        a23 * theta23ddot + a12 * theta12ddot + a23dot * theta23dot + a12dot * theta12dot
        - a3dot * theta3dot
    ) / a3


def theta3_rate_as_printed(
    params: RobotParameters,
    mu_G: ArrayLike,
    theta12: ArrayLike,
    theta23: ArrayLike,
    theta12dot: ArrayLike,
    theta23dot: ArrayLike,
) -> ArrayLike:
    """Eq. (16) exactly as printed (``-`` signs). Wrong; kept so tests can show it."""
    a3, a23, a12 = momentum_coefficients(params, theta12, theta23)
    return (mu_G - a23 * theta23dot - a12 * theta12dot) / a3


def chain_inverse_dynamics(
    params: RobotParameters,
    angles: tuple[ArrayLike, ArrayLike, ArrayLike],
    rates: tuple[ArrayLike, ArrayLike, ArrayLike],
    accelerations: tuple[ArrayLike, ArrayLike, ArrayLike],
    foot_acceleration: tuple[ArrayLike, ArrayLike] = (0.0, 0.0),
) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """Joint torques (ankle, knee, hip) that move the chain as given, Newton-Euler [N m].

    The torque at a joint equals the sum, over the links beyond it, of ``I_i theta_i'' +
    (G_i - joint) x m_i (a_Gi - g)``, with every link's COM acceleration ``a_Gi`` from the
    foot's acceleration and the absolute angles' rates and accelerations (eqs. 1-2 per link).
    That is Pinocchio's RNEA torque on the ankle (the planar root's rotation), knee and hip
    when the foot moves as given; for a free flight whose plan keeps the COG ballistic and
    the angular momentum constant (eqs. 10-11, 16), the base rows of RNEA vanish and these
    are the flight torques. Vectorised over arrays of states (one numpy pass instead of one
    Pinocchio call per state); tests compare it with ``pin.rnea``.

    Args:
        params: Robot parameters (lengths, masses, inertias, COM ratios, gravity).
        angles: (theta12, theta23, theta3) [rad].
        rates: Their first derivatives [rad/s].
        accelerations: Their second derivatives [rad/s^2].
        foot_acceleration: (Xddot_F, Yddot_F) of the ankle point F [m/s^2].

    Returns:
        (tau_ankle, tau_knee, tau_hip) [N m], broadcast like the inputs.
    """
    t1, t2, t3 = _absolute_angles(*angles)
    w2 = rates[2] - rates[1]
    e2 = accelerations[2] - accelerations[1]
    absolute = (
        (t1, w2 - rates[0], e2 - accelerations[0]),
        (t2, w2, e2),
        (t3, rates[2], accelerations[2]),
    )
    g = params.gravity
    jx: ArrayLike = 0.0  # the link's proximal joint, relative to F [m]
    jy: ArrayLike = 0.0
    jax, jay = foot_acceleration
    joints: list[tuple[ArrayLike, ArrayLike]] = []
    terms: list[tuple[ArrayLike, ArrayLike, ArrayLike, ArrayLike, ArrayLike]] = []
    for link, (theta, rate, acc) in zip(params.links, absolute, strict=True):
        c, s = np.cos(theta), np.sin(theta)
        # d2/dt2 of (cos, sin)(theta): (-s acc - c rate^2, c acc - s rate^2)
        ux, uy = -s * acc - c * rate * rate, c * acc - s * rate * rate
        r = link.com_ratio * link.length
        m = link.mass
        joints.append((jx, jy))
        # position of G_i and m_i (a_Gi - g), g = (0, -g)
        terms.append((jx + r * c, jy + r * s, m * (jax + r * ux), m * (jay + r * uy + g),
                      link.inertia * acc))
        jx, jy = jx + link.length * c, jy + link.length * s
        jax, jay = jax + link.length * ux, jay + link.length * uy
    torques: list[ArrayLike] = []
    for j, (px, py) in enumerate(joints):
        total: ArrayLike = 0.0
        for gx, gy, fx, fy, spin in terms[j:]:
            total = total + spin + (gx - px) * fy - (gy - py) * fx
        torques.append(total)
    return torques[0], torques[1], torques[2]
