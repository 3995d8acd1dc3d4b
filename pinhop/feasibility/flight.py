"""The flights of a batch: planned one by one, then evaluated together on the time grid.

Each flight is planned by :func:`~pinhop.planning.flight.plan_flight`; the planned flights
are then evaluated as arrays over (flights x samples): the corrected steer functions
(eqs. 20-21), theta3 by spectral integration of eq. (16), its rate and acceleration, the
foot from the COG parabola, and the knee and hip torques by planar Newton-Euler (the foot
is massless and free, so the COG falls with g).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinhop.errors import PinhopError
from pinhop.feasibility.mechanics import link_motion, newton_euler
from pinhop.feasibility.result import Outcome
from pinhop.model import analytic
from pinhop.model.coordinates import Shape
from pinhop.planning.flight import Clearance, FootMotion, HopObjective, plan_flight
from pinhop.planning.pullup import correction_profile


@dataclass
class _Flights:
    """Planned flights, as arrays over (flights,) and (flights, samples)."""

    T: np.ndarray
    nu: np.ndarray
    ang: np.ndarray  # (3, F, N) absolute angles theta1, theta2, theta3
    rate: np.ndarray  # (3, F, N)
    acc: np.ndarray  # (3, F, N)
    z: np.ndarray  # (2, F, N) theta12, theta23
    zd: np.ndarray  # (2, F, N)
    zdd: np.ndarray  # (2, F, N)
    tau: np.ndarray  # (3, F, N) ankle (residual, ~0), knee, hip torques
    foot: np.ndarray  # (2, F, N) foot position relative to the take-off foot
    foot_velocity_td: np.ndarray  # (2, F)
    cog_offset: np.ndarray  # (2, F, N) G - F
    extras: dict[str, np.ndarray] = field(default_factory=dict)


Flights = _Flights


def plan_row(ev: Any, x: dict[str, np.ndarray], i: int, nu: float, lam: float,
             delta: float) -> Any:
    """Plan the flight of row ``i`` of the input columns ``x`` with objectives nu, lambda, delta.

    ``ev`` is the :class:`~pinhop.feasibility.evaluator.Evaluator` (parameters, settings); the
    functions here take it untyped, as the evaluator imports them.
    """
    frac = float(x["clearance_time"][i])
    return plan_flight(
        ev.params,
        HopObjective(float(nu), float(lam), float(delta)),
        Shape(float(x["takeoff_theta12"][i]), float(x["takeoff_theta23"][i]),
              float(x["takeoff_theta3"][i])),
        Shape(float(x["touchdown_theta12"][i]), float(x["touchdown_theta23"][i]),
              float(x["touchdown_theta3"][i])),
        FootMotion(float(x["foot_xdot"][i]), float(x["foot_ydot"][i]),
                   float(x["foot_xddot"][i]), float(x["foot_yddot"][i])),
        Clearance(float(x["clearance_height"][i]), None if frac == 0.5 else frac),
        ev._settings,
    )


def plan_rows(
    ev: Any,
    x: dict[str, np.ndarray],
    steady: np.ndarray,
    prev: dict[str, np.ndarray],
    out: Outcome,
    flight_time: np.ndarray,
    gap: np.ndarray,
) -> tuple[list[Any], np.ndarray, np.ndarray]:
    """Plan each row's flight, and the previous hop's where its objectives differ.

    Rows whose flight time margin (eq. 12) is not positive and rows the planner refuses are
    recorded in ``out`` as planning failures.

    Args:
        ev: The evaluator.
        x: The input columns.
        steady: Rows whose previous hop is this hop (steady state).
        prev: The previous hop's velocity, step_length, step_height.
        out: The result columns being filled.
        flight_time: The flight time margins.
        gap: X_G^td - X_G^to [m].

    Returns:
        The plans, and per row the index of its own and of the previous plan (-1: none).
    """
    n = steady.size
    plans: list[Any] = []
    own = np.full(n, -1)
    before = np.full(n, -1)
    for i in range(n):
        if flight_time[i] <= 0.0:
            out.binding[i] = "flight_time"
            out.bmargin[i] = flight_time[i]
            out.btime[i] = 0.0
            out.cause[i] = (
                f"the touch-down COG is not ahead of the take-off COG "
                f"(X_G^td - X_G^to = {gap[i]:.4g} m), eq. (12)"
            )
            continue
        try:
            own[i] = len(plans)
            plans.append(plan_row(ev, x, i, x["velocity"][i], x["step_length"][i],
                                  x["step_height"][i]))
            if steady[i]:
                before[i] = own[i]
            else:
                before[i] = len(plans)
                plans.append(plan_row(ev, x, i, prev["velocity"][i], prev["step_length"][i],
                                      prev["step_height"][i]))
        except PinhopError as exc:
            which = "previous hop" if own[i] >= 0 and len(plans) > own[i] else ""
            del plans[own[i]:]
            own[i] = before[i] = -1
            out.cause[i] = f"{which}: {exc}" if which else str(exc)
            out.phase[i] = "stance" if which else "flight"
    return plans, own, before


def _steer_angles(ev: Any, plans: list[Any], T: np.ndarray) -> tuple:
    """theta12, theta23 and their rates and accelerations, eqs. (20)-(21): (2, F, N) each."""
    coef = np.array(
        [(*pl.theta12_polynomial.coefficients, *pl.theta23_polynomial.coefficients)
         for pl in plans]
    ).reshape(len(plans), 2, 6)
    gains = np.array([(pl.K12, pl.K23) for pl in plans])  # (F, 2)
    s_star = np.array([pl.t_star / pl.T_fl for pl in plans])[:, None]
    s = ev._s
    b0, b1, b2 = ev._bases
    # eqs. (20)-(21)'s profile in normalised time, one t* per flight (broadcast)
    star: Any = s_star
    f: list[Any] = [correction_profile(s[None, :], 1.0, star, d) for d in (0, 1, 2)]
    Tc = T[:, None]
    z = np.einsum("fjk,kn->jfn", coef, b0) + gains.T[:, :, None] * f[0][None]
    zd = (np.einsum("fjk,kn->jfn", coef, b1) + gains.T[:, :, None] * f[1][None]) / Tc
    zdd = (np.einsum("fjk,kn->jfn", coef, b2) + gains.T[:, :, None] * f[2][None]) / (Tc * Tc)
    return z, zd, zdd


def _body_angle(ev: Any, plans: list[Any], T: np.ndarray, z, zd, zdd) -> tuple:  # noqa: ANN001
    """theta3, its rate (eq. 16) and acceleration (its time derivative), (F, N) each."""
    p = ev.params
    mu = np.array([pl.mu_G for pl in plans])[:, None]
    th3_0 = np.array([pl.takeoff_shape.theta3 for pl in plans])[:, None]
    Tc = T[:, None]
    z12, z23 = z
    th3d = analytic.theta3_rate(p, mu, z12, z23, zd[0], zd[1])  # eq. (16)
    th3 = th3_0 + Tc * (th3d @ ev._integrate.T)  # eq. (17), spectral
    a3, a23, a12 = analytic.momentum_coefficients(p, z12, z23)
    (g3a, g3b), (g23a, g23b), (g12a, g12b) = analytic.momentum_coefficient_gradients(
        p, z12, z23
    )
    th3dd = (  # d/dt of eq. (16), mu_G constant
        a23 * zdd[1] + a12 * zdd[0] + (g23a * zd[0] + g23b * zd[1]) * zd[1]
        + (g12a * zd[0] + g12b * zd[1]) * zd[0] - (g3a * zd[0] + g3b * zd[1]) * th3d
    ) / a3
    return th3, th3d, th3dd


def batched_flights(ev: Any, plans: list[Any]) -> _Flights:
    """Evaluate the planned flights on the grid (see the module docstring)."""
    T = np.array([pl.T_fl for pl in plans])
    nu = np.array([pl.objective.velocity for pl in plans])
    ydot0 = np.array([pl.Ydot_G_to for pl in plans])[:, None]
    s = ev._s
    Tc = T[:, None]
    z, zd, zdd = _steer_angles(ev, plans, T)
    th3, th3d, th3dd = _body_angle(ev, plans, T, z, zd, zdd)
    z12, z23 = z
    ang = np.stack((th3 - z23 - z12, th3 - z23, th3))
    rate = np.stack((th3d - zd[1] - zd[0], th3d - zd[1], th3d))
    acc = np.stack((th3dd - zdd[1] - zdd[0], th3dd - zdd[1], th3dd))
    body = ev.body
    rel, rel_v, rel_a = link_motion(body, ang, rate, acc)
    m, M, g = body.m, body.M, body.g
    cog = np.einsum("i,ijfn->jfn", m, rel) / M  # (2, F, N): G - F
    cog_v = np.einsum("i,ijfn->jfn", m, rel_v) / M
    cog_a = np.einsum("i,ijfn->jfn", m, rel_a) / M
    # the COG on its parabola (eqs. 10-11), the foot below it; the foot falls as G does
    t = Tc * s[None, :]
    g_x = cog[0][:, :1] + nu[:, None] * t
    g_y = cog[1][:, :1] + ydot0 * t - 0.5 * g * t * t
    foot = np.stack((g_x - cog[0], g_y - cog[1]))
    foot_v_td = np.stack((nu - cog_v[0][:, -1], (ydot0[:, 0] - g * T) - cog_v[1][:, -1]))
    a_foot = np.stack((-cog_a[0], -g - cog_a[1]))
    tau, _ = newton_euler(body, ang, acc, rel, rel_a, a_foot)
    return _Flights(T, nu, ang, rate, acc, z, zd, zdd, tau, foot, foot_v_td, cog)


__all__ = ["Flights", "batched_flights", "plan_row", "plan_rows"]
