"""Touch-down impact (section 3.3): inelastic, impulsive, at the ankle point F.

Assumptions of the paper: the foot is a point at the ankle F; it neither bounces nor slips
(its velocity is zero right after impact); the configuration does not change during the
impact; impulsive forces other than the percussions (gravity, actuator torques) are
negligible.

Two independent solutions are provided and tested against each other:

* :func:`impact_newton_euler` -- the paper's Newton-Euler percussion equations per link, read
  as docs/ERRATA.md item 4 says: link 1 (lower leg) receives ``P_F`` at F from the ground and
  ``-P_K`` at K, link 2 receives ``P_K`` at K and ``-P_H`` at H, link 3 receives ``P_H`` at H;
  moments are ``r x P`` with ``r`` from the link's own COG ``G_i`` to the joint. Nine scalar
  equations, nine unknowns (three post-impact rates, three planar percussions), solved as one
  linear system. Nothing of Pinocchio is used apart from reading ``q`` and ``v``.
* :func:`impact_pinocchio` -- Pinocchio's ``impulseDynamics``. Two contact models:
  ``"kkt-2d"`` (default) passes the ankle's 2 x nv world-XY Jacobian ``J`` to the KKT
  overload, ``v+ = v- - M^-1 J^T (J M^-1 J^T)^-1 J v-``, exact; ``"proximal-3d"`` uses a
  3-D ``RigidConstraintModel`` at the ankle frame. In the planar model its out-of-plane row
  is empty, so its Delassus matrix is singular; the proximal settings' ``mu`` regularises it
  (``mu = 0`` returns NaN) at the price of an error proportional to ``mu`` (about
  ``1e-11`` rad/s for the default ``mu = 1e-12``).

After the impact, :func:`post_impact_acceleration` gives the accelerations from the stance
equations of motion (foot fixed) with the torques held at their touch-down values, as the
paper does; :func:`touchdown_torques` computes those values from the flight's last state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from pinhop.errors import ConfigurationError, ContactError
from pinhop.model.coordinates import (
    PaperCoordinates,
    check_configuration,
    q_to_paper,
    v_to_paper,
)
from pinhop.model.dynamics import point_jacobian
from pinhop.model.robot import Robot, RobotParameters
from pinhop.options import Option
from pinhop.planning import touchdown_kernels
from pinhop.planning.stance import ankle_contact_3d, checked_state, stance_forward_dynamics


class ImpactMethod(Option):
    """The impact models (see the module docstring); the plain strings are accepted too."""

    NEWTON_EULER = "newton-euler"
    KKT_2D = "kkt-2d"
    PROXIMAL_3D = "proximal-3d"

#: Regularisation of the 3-D proximal contact; the error it causes scales with it.
DEFAULT_PROXIMAL_MU = 1e-12


@dataclass(frozen=True)
class ImpactResult:
    """State jump of an inelastic impact at the ankle F.

    Percussions are impulses [N s] in world axes (X forward, Y up).

    Attributes:
        q: Configuration, unchanged by the impact (Pinocchio ``q``).
        v_minus: Pinocchio velocity just before impact.
        v_plus: Pinocchio velocity just after impact (foot velocity zero).
        P_F: Percussion of the ground on the lower leg at F, shape (2,) [N s].
        P_K: Percussion of the lower leg on the upper leg at the knee K, shape (2,) [N s].
        P_H: Percussion of the upper leg on the body at the hip H, shape (2,) [N s].
        kinetic_energy_before: Kinetic energy before impact [J].
        kinetic_energy_after: Kinetic energy after impact [J].
        energy_lost: ``kinetic_energy_before - kinetic_energy_after`` (>= 0) [J].
        method: Which solution produced the result ("newton-euler", "kkt-2d", "proximal-3d").
    """

    q: np.ndarray
    v_minus: np.ndarray
    v_plus: np.ndarray
    P_F: np.ndarray
    P_K: np.ndarray
    P_H: np.ndarray
    kinetic_energy_before: float
    kinetic_energy_after: float
    energy_lost: float
    method: str

    @property
    def ground_pushes(self) -> bool:
        """True if the vertical ground percussion points upwards (P_F^y > 0), section 3.3."""
        return bool(self.P_F[1] > 0.0)

    def paper_rates_plus(self) -> tuple[float, float, float]:
        """Post-impact (theta12dot, theta23dot, theta3dot) [rad/s]."""
        rates = v_to_paper(self.q, self.v_plus)
        return rates.theta12, rates.theta23, rates.theta3


def _check_inputs(robot: Robot, q: np.ndarray, v_minus: np.ndarray) -> tuple[np.ndarray, ...]:
    q = np.asarray(q, dtype=float)
    v_minus = np.asarray(v_minus, dtype=float)
    check_configuration(robot, q, v_minus)
    return q, v_minus


def _kinetic_energy(robot: Robot, data: pin.Data, q: np.ndarray, v: np.ndarray) -> float:
    return float(pin.computeKineticEnergy(robot.model, data, q, v))


def _finish(
    robot: Robot,
    q: np.ndarray,
    v_minus: np.ndarray,
    v_plus: np.ndarray,
    percussions: tuple[np.ndarray, np.ndarray, np.ndarray],
    method: str,
    require_compression: bool,
    energies: tuple[float | None, float | None] = (None, None),
) -> ImpactResult:
    before, after = energies
    if before is None or after is None:
        data = robot.scratch_data()
        before = _kinetic_energy(robot, data, q, v_minus)
        after = _kinetic_energy(robot, data, q, v_plus)
    result = ImpactResult(
        q=q.copy(),
        v_minus=v_minus.copy(),
        v_plus=v_plus,
        P_F=percussions[0],
        P_K=percussions[1],
        P_H=percussions[2],
        kinetic_energy_before=before,
        kinetic_energy_after=after,
        energy_lost=before - after,
        method=method,
    )
    if require_compression and not result.ground_pushes:
        foot = v_to_paper(q, v_minus)
        raise ContactError(
            f"impact ({method}): the ground would have to pull the foot, P_F^y = "
            f"{result.P_F[1]:.6g} N s <= 0 (pre-impact foot velocity "
            f"({foot.x_foot:.4g}, {foot.y_foot:.4g}) m/s); choose a touch-down foot velocity "
            "with a downward component or pass require_compression=False"
        )
    return result


def _newton_euler_system(
    p: RobotParameters, pose: PaperCoordinates, before: PaperCoordinates
) -> tuple[list[list[float]], list[float]]:
    """The 9 x 9 linear system of section 3.3 (docs/ERRATA.md item 4) and its right side.

    Unknowns: the paper's rates after the impact (theta12dot, theta23dot, theta3dot), then
    P_F, P_K, P_H; rows: each link's linear momentum (2 rows) and angular momentum about its
    COG. ``before``: the rates just before the impact.
    """
    (l1, l2, l3) = (link.length for link in p.links)
    masses = [link.mass for link in p.links]
    inertias = [link.inertia for link in p.links]
    th3 = pose.theta3
    th2 = th3 - pose.theta23
    th1 = th2 - pose.theta12
    (c1, s1), (c2, s2), (c3, s3) = ((math.cos(t), math.sin(t)) for t in (th1, th2, th3))
    # points relative to F, eqs. (1)-(2) link by link
    kx, ky = l1 * c1, l1 * s1
    hx, hy = kx + l2 * c2, ky + l2 * s2
    g1x, g1y = p.alpha * l1 * c1, p.alpha * l1 * s1
    g2x, g2y = kx + p.beta * l2 * c2, ky + p.beta * l2 * s2
    g3x, g3y = hx + p.gamma * l3 * c3, hy + p.gamma * l3 * s3
    # COG velocities relative to the foot: V_Gi = sum_k w_k perp(segment_ik) with the
    # absolute rates w = T u of the paper's u = (theta12dot, theta23dot, theta3dot),
    # T = [[-1, -1, 1], [0, -1, 1], [0, 0, 1]]; so V_Gi = L_i u with the columns of L_i
    # (-P0, -P0 - P1, P0 + P1 + P2) of the perp'd segments P
    segments = (
        ((g1x, g1y), (0.0, 0.0), (0.0, 0.0)),
        ((kx, ky), (g2x - kx, g2y - ky), (0.0, 0.0)),
        ((kx, ky), (hx - kx, hy - ky), (g3x - hx, g3y - hy)),
    )
    maps = []
    for (a0x, a0y), (a1x, a1y), (a2x, a2y) in segments:
        p0, p1, p2 = (-a0y, a0x), (-a1y, a1x), (-a2y, a2x)  # perp(r) = (-r_y, r_x)
        maps.append(tuple(
            (-p0[r], -p0[r] - p1[r], p0[r] + p1[r] + p2[r]) for r in (0, 1)
        ))
    u = (before.theta12, before.theta23, before.theta3)
    w_minus = (-u[0] - u[1] + u[2], -u[1] + u[2], u[2])
    foot_velocity = (before.x_foot, before.y_foot)
    rate_rows = ((-1.0, -1.0, 1.0), (0.0, -1.0, 1.0), (0.0, 0.0, 1.0))
    # unknowns: 0-2 rates after, 3-4 P_F, 5-6 P_K, 7-8 P_H
    a_mat = [[0.0] * 9 for _ in range(9)]
    rhs = [0.0] * 9
    # linear momentum of each link: m_i V_Gi+ - (percussions) = m_i V_Gi-
    for i, (mass, lmap) in enumerate(zip(masses, maps, strict=True)):
        for r in (0, 1):
            row = a_mat[2 * i + r]
            row[0:3] = [mass * x for x in lmap[r]]
            rhs[2 * i + r] = mass * (
                foot_velocity[r] + lmap[r][0] * u[0] + lmap[r][1] * u[1] + lmap[r][2] * u[2]
            )
            row[3 + 2 * i + r] = -1.0  # link i receives + P_F, + P_K, + P_H
            if i < 2:
                row[5 + 2 * i + r] = 1.0  # and gives - P_K, - P_H to the next link
    # angular momentum of each link about its own COG: I_i w_i+ - (moments) = I_i w_i-,
    # the moment of P at r being r x P, d/dP (r x P) = (-r_y, r_x)
    for i, inertia in enumerate(inertias):
        a_mat[6 + i][0:3] = [inertia * x for x in rate_rows[i]]
        rhs[6 + i] = inertia * w_minus[i]
    a_mat[6][3:5] = [-g1y, g1x]  # -(F - G1) x
    a_mat[6][5:7] = [-(ky - g1y), kx - g1x]  # (K - G1) x
    a_mat[7][5:7] = [ky - g2y, -(kx - g2x)]  # -(K - G2) x
    a_mat[7][7:9] = [-(hy - g2y), hx - g2x]  # (H - G2) x
    a_mat[8][7:9] = [hy - g3y, -(hx - g3x)]  # -(H - G3) x
    return a_mat, rhs


def impact_newton_euler(
    robot: Robot, q: np.ndarray, v_minus: np.ndarray, require_compression: bool = True
) -> ImpactResult:
    """Impact from the paper's per-link Newton-Euler percussion equations (section 3.3).

    Unknowns ``x = (theta12dot+, theta23dot+, theta3dot+, P_F, P_K, P_H)`` (9 scalars); the
    post-impact link velocities follow from the rates with the foot at rest. Equations::

        m1 (V_G1+ - V_G1-) = P_F - P_K
        m2 (V_G2+ - V_G2-) = P_K - P_H
        m3 (V_G3+ - V_G3-) = P_H
        I1 (w1+ - w1-) = (F - G1) x P_F - (K - G1) x P_K
        I2 (w2+ - w2-) = (K - G2) x P_K - (H - G2) x P_H
        I3 (w3+ - w3-) = (H - G3) x P_H

    with ``w1 = theta1dot``, ``w2 = theta2dot``, ``w3 = theta3dot`` (docs/ERRATA.md item 4).

    Args:
        robot: The robot (its parameters give lengths, masses, inertias, COM ratios).
        q: Configuration at touch-down (Pinocchio ``q``).
        v_minus: Velocity just before impact (Pinocchio ``v``).
        require_compression: Raise :class:`ContactError` unless ``P_F^y > 0``.

    Returns:
        The impact result, ``method = "newton-euler"``.

    Raises:
        ConfigurationError: ``q`` or ``v_minus`` is malformed or not finite.
        ContactError: ``P_F^y <= 0`` and ``require_compression`` is set.
    """
    q, v_minus = _check_inputs(robot, q, v_minus)
    return _newton_euler(robot, q, v_minus, require_compression)


def _newton_euler(
    robot: Robot, q: np.ndarray, v_minus: np.ndarray, require_compression: bool
) -> ImpactResult:
    """:func:`impact_newton_euler` of a checked state.

    The system is built and solved by the compiled kernel when it is there
    (:mod:`pinhop.planning.touchdown_kernels`, with the kinetic energies), otherwise here.
    """
    compiled = touchdown_kernels.impact(robot, q, v_minus)
    if compiled is None:
        a_mat, rhs = _newton_euler_system(robot.params, q_to_paper(q), v_to_paper(q, v_minus))
        x = np.linalg.solve(a_mat, rhs).tolist()
        return newton_euler_result(robot, q, v_minus, x, (None, None), require_compression)
    x, before, after = compiled
    return newton_euler_result(robot, q, v_minus, x, (before, after), require_compression)


def newton_euler_result(
    robot: Robot,
    q: np.ndarray,
    v_minus: np.ndarray,
    x: list[float],
    energies: tuple[float | None, float | None],
    require_compression: bool,
) -> ImpactResult:
    """The :class:`ImpactResult` of the Newton-Euler system's solution ``x``.

    ``x``: (theta12dot+, theta23dot+, theta3dot+, P_F, P_K, P_H); ``energies``: the kinetic
    energies before and after if known (``None``: from Pinocchio).
    """
    # paper_to_v(q, 0, 0, *x[0:3]): the foot at rest
    v_plus = np.array([0.0, 0.0, x[2] - x[1] - x[0], x[0], x[1]])
    return _finish(
        robot,
        q,
        v_minus,
        v_plus,
        (np.array(x[3:5]), np.array(x[5:7]), np.array(x[7:9])),
        "newton-euler",
        require_compression,
        energies,
    )


def _link_com_velocities(robot: Robot, data: pin.Data, q: np.ndarray, v: np.ndarray) -> list:
    """World XY velocity of each link's COM (lower leg, upper leg, body), from Pinocchio."""
    model = robot.model
    pin.forwardKinematics(model, data, q, v)
    out = []
    for joint_id in range(1, model.njoints):
        local = data.v[joint_id]
        lever = model.inertias[joint_id].lever
        vel_local = local.linear + np.cross(local.angular, lever)
        out.append((data.oMi[joint_id].rotation @ vel_local)[:2])
    return out


def _joint_percussions(
    robot: Robot, q: np.ndarray, v_minus: np.ndarray, v_plus: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """P_K and P_H from the momentum jumps of the links above each joint."""
    data = robot.create_data()
    before = _link_com_velocities(robot, data, q, v_minus)
    after = _link_com_velocities(robot, data, q, v_plus)
    m2, m3 = robot.params.upper_leg.mass, robot.params.body.mass
    p_h = m3 * (after[2] - before[2])
    p_k = p_h + m2 * (after[1] - before[1])
    return p_k, p_h


def impact_pinocchio(
    robot: Robot,
    q: np.ndarray,
    v_minus: np.ndarray,
    contact: Literal["kkt-2d", "proximal-3d"] = "kkt-2d",
    require_compression: bool = True,
    mu: float = DEFAULT_PROXIMAL_MU,
) -> ImpactResult:
    """Impact from Pinocchio's ``impulseDynamics`` with a point contact at the ankle frame.

    ``contact = "kkt-2d"``: the KKT overload of ``impulseDynamics`` with the ankle's
    2 x nv world-XY Jacobian (restitution 0, damping 0), exact. ``contact = "proximal-3d"``:
    a 3-D ``RigidConstraintModel`` at the ankle frame (``LOCAL_WORLD_ALIGNED``); its
    out-of-plane row is empty in the planar model, so the Delassus matrix is singular and the
    proximal regularisation ``mu`` is required (error proportional to ``mu``).
    P_K and P_H are recovered from the momentum jumps of the links above each joint.

    Args:
        robot: The robot.
        q: Configuration at touch-down.
        v_minus: Velocity just before impact.
        contact: "kkt-2d" or "proximal-3d".
        require_compression: Raise :class:`ContactError` unless ``P_F^y > 0``.
        mu: Proximal regularisation for "proximal-3d" [-], must be positive.

    Returns:
        The impact result, ``method = contact``.

    Raises:
        ConfigurationError: Malformed or non-finite input, unknown ``contact``, bad ``mu``.
        ContactError: ``P_F^y <= 0`` and ``require_compression`` is set.
    """
    q, v_minus = _check_inputs(robot, q, v_minus)
    model = robot.model
    data = robot.create_data()
    if contact == "kkt-2d":
        jac = point_jacobian(model, data, q, robot.ankle_frame)
        v_plus = np.array(pin.impulseDynamics(model, data, q, v_minus, jac, 0.0, 0.0))
        p_f = np.array(data.impulse_c).copy()
    elif contact == "proximal-3d":
        if not (math.isfinite(mu) and mu > 0.0):
            raise ConfigurationError(
                f"mu must be positive for the proximal 3-D contact (its Delassus matrix is "
                f"singular in the plane), got {mu}"
            )
        models, datas = ankle_contact_3d(robot, data)
        settings = pin.ProximalSettings(1e-14, 1e-14, mu, 1)
        v_plus = np.array(
            pin.impulseDynamics(model, data, q, v_minus, models, datas, 0.0, settings)
        )
        p_f = np.array(data.impulse_c)[:2].copy()
    else:
        raise ConfigurationError(f"contact must be 'kkt-2d' or 'proximal-3d', got {contact!r}")
    if not np.all(np.isfinite(v_plus)):
        raise ContactError(f"impulseDynamics ({contact}) returned a non-finite velocity {v_plus}")
    p_k, p_h = _joint_percussions(robot, q, v_minus, v_plus)
    return _finish(robot, q, v_minus, v_plus, (p_f, p_k, p_h), contact, require_compression)


def compute_impact(
    robot: Robot,
    q: np.ndarray,
    v_minus: np.ndarray,
    method: ImpactMethod | str = ImpactMethod.NEWTON_EULER,
    require_compression: bool = True,
) -> ImpactResult:
    """The touch-down impact by the chosen method (see the module docstring).

    Args:
        robot: The robot.
        q: Configuration at touch-down.
        v_minus: Velocity just before impact.
        method: "newton-euler" (the paper's equations), "kkt-2d" or "proximal-3d" (Pinocchio).
        require_compression: Raise :class:`ContactError` unless ``P_F^y > 0``.

    Returns:
        The impact result.
    """
    method = ImpactMethod.parse(method, "impact method")
    if method == ImpactMethod.NEWTON_EULER:
        return impact_newton_euler(robot, q, v_minus, require_compression)
    return impact_pinocchio(robot, q, v_minus, method.value, require_compression)  # type: ignore[arg-type]


def impact_of_checked(
    robot: Robot,
    q: np.ndarray,
    v_minus: np.ndarray,
    method: ImpactMethod,
    require_compression: bool = True,
) -> ImpactResult:
    """:func:`compute_impact` of a checked state and a parsed ``method``.

    ``q``, ``v_minus``: float arrays forming a valid state (the touch-down pipeline validates
    its inputs once).
    """
    if method == ImpactMethod.NEWTON_EULER:
        return _newton_euler(robot, q, v_minus, require_compression)
    return impact_pinocchio(robot, q, v_minus, method.value, require_compression)  # type: ignore[arg-type]


def touchdown_torques(
    robot: Robot,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    ankle_torque: float = 0.0,
) -> np.ndarray:
    """The flight's last commanded torques, by inverse dynamics of the free-flying robot.

    In flight the foot is free and massless: knee and hip torques are ``rnea(q, v, a)[3:5]``
    (rows 0-2 vanish when ``a`` satisfies eqs. (4)-(6)). The ankle actuator does nothing in
    flight; its value held after impact is ``ankle_torque``.

    Args:
        robot: The robot.
        q: Configuration at touch-down (just before impact).
        v: Velocity just before impact.
        a: Acceleration just before impact (the flight plan's, eqs. (4)-(6)).
        ankle_torque: Ankle torque tau_A held after impact [N m].

    Returns:
        Generalized forces ``(0, 0, tau_A, tau_knee, tau_hip)`` [N m].

    Raises:
        ConfigurationError: Malformed or non-finite input.
    """
    q, v, a = checked_state(robot, (q, v, a), "touch-down state")
    if not math.isfinite(ankle_torque):
        raise ConfigurationError(f"ankle_torque must be finite, got {ankle_torque}")
    tau = np.array(pin.rnea(robot.model, robot.create_data(), q, v, a))
    tau[0:3] = (0.0, 0.0, ankle_torque)
    return tau


def post_impact_acceleration(
    robot: Robot, q: np.ndarray, v_plus: np.ndarray, tau: np.ndarray
) -> np.ndarray:
    """Accelerations right after impact from the stance equations of motion (section 3.3).

    The foot is fixed (``M a + h = tau + J^T R``, ``J a + Jdot v = 0``) and the torques are
    held at their touch-down values ``tau`` (see :func:`touchdown_torques`).

    Args:
        robot: The robot.
        q: Configuration at impact.
        v_plus: Post-impact velocity (foot at rest).
        tau: Generalized forces ``(0, 0, tau_A, tau_knee, tau_hip)`` [N m].

    Returns:
        The post-impact acceleration ``a`` (Pinocchio, foot acceleration zero).

    Raises:
        ConfigurationError: Malformed or non-finite input.
    """
    acceleration, _ = stance_forward_dynamics(robot, q, v_plus, tau)
    return acceleration
