"""The stance before each flight, planned and checked by inverse dynamics on the grid.

It runs from the previous hop's touch-down (after its impact) to this hop's take-off:
T_st from eq. (28), quintics in theta12, theta23, theta1 as
:func:`~pinhop.planning.stance.plan_stance`, and the joint torques and ground reaction as
:func:`~pinhop.planning.limits.stance_wrenches`, with the ZMP and friction ratio they give.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pinhop.feasibility.flight import Flights
from pinhop.feasibility.grids import quintic_coefficients
from pinhop.feasibility.mechanics import LegBody, link_motion, newton_euler


@dataclass
class Stance:
    """The stances of a batch, arrays over (B,) and (..., B, samples).

    Attributes:
        T_st: Stance time, eq. (28) [s] (<= 0: the stance cannot be planned).
        period: Hop period |lambda| / nu [s].
        good: T_st > 0.
        coef: (3, B, 6) quintic coefficients in s of theta12, theta23, theta1.
        q: (3, B, N) theta12, theta23, theta1.
        ang: (3, B, N) absolute link angles.
        torques: (3, B, N) ankle, knee, hip torques.
        reaction: (2, B, N) ground reaction R_x, R_y.
        joint_rates: (3, B, N) ankle, knee, hip joint rates.
        zmp: (B, N - 1) ZMP ahead of the ankle (NaN when unloaded; lift-off left out) [m].
        ratio: (B, N - 1) |R_x| / R_y.
        normal: (B, N - 1) R_y / (1 - s) / (M g).
    """

    T_st: np.ndarray
    period: np.ndarray
    good: np.ndarray
    coef: np.ndarray
    q: np.ndarray
    ang: np.ndarray
    torques: np.ndarray
    reaction: np.ndarray
    joint_rates: np.ndarray
    zmp: np.ndarray
    ratio: np.ndarray
    normal: np.ndarray


def _boundaries(fl: Flights, imp: dict, own: np.ndarray, before: np.ndarray) -> tuple:
    """(3 joints: theta12, theta23, theta1) x (x, v, a) at the stance's start and end."""
    vp, ap = imp["v_plus"][before], imp["a_plus"][before]
    th1_start = fl.ang[0][before, -1]
    th1_end = fl.ang[0][own, 0]
    th1_end = th1_end + 2 * np.pi * np.round((th1_start - th1_end) / (2 * np.pi))
    start = np.stack((
        np.stack((fl.z[0][before, -1], vp[:, 3], ap[:, 1])),
        np.stack((fl.z[1][before, -1], vp[:, 4], ap[:, 2])),
        np.stack((th1_start, vp[:, 2], ap[:, 0])),
    ))
    end = np.stack((
        np.stack((fl.z[0][own, 0], fl.zd[0][own, 0], fl.zdd[0][own, 0])),
        np.stack((fl.z[1][own, 0], fl.zd[1][own, 0], fl.zdd[1][own, 0])),
        np.stack((th1_end, fl.rate[0][own, 0], fl.acc[0][own, 0])),
    ))
    return start, end


def _ground(body: LegBody, s: np.ndarray, ankle: np.ndarray, r_x: np.ndarray,
            r_y: np.ndarray) -> tuple:
    """ZMP, friction ratio and normalised normal force, the lift-off sample left out."""
    weight = body.M * body.g
    loaded = r_y[:, :-1] > 1e-9 * weight  # the last sample is the lift-off (0/0)
    with np.errstate(divide="ignore", invalid="ignore"):
        zmp = np.where(loaded, ankle[:, :-1] / r_y[:, :-1], np.nan)
        ratio = np.where(loaded, np.abs(r_x[:, :-1]) / r_y[:, :-1], np.nan)
        normal = r_y[:, :-1] / (1.0 - s[None, :-1]) / weight
    return zmp, ratio, normal


def plan_stances(
    body: LegBody,
    s: np.ndarray,
    bases: tuple[np.ndarray, np.ndarray, np.ndarray],
    fl: Flights,
    imp: dict,
    own: np.ndarray,
    before: np.ndarray,
    objectives: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> Stance:
    """Plan the stances between the previous touch-downs and the take-offs; their dynamics.

    Args:
        body: The leg.
        s: The normalised time grid.
        bases: Quintic bases on ``s`` (value, first, second derivative).
        fl: The flights.
        imp: Their impacts.
        own: Each row's flight.
        before: Each row's previous flight.
        objectives: nu and lambda of this hop, nu of the previous hop.

    Returns:
        The stances.
    """
    nu, lam, nu_prev = objectives
    B, n_s = own.size, s.size
    xg_td = fl.cog_offset[0][before, -1]  # foothold at the origin
    xg_to = fl.cog_offset[0][own, 0]
    T_st = (xg_to - xg_td) / (0.5 * (nu_prev + nu))  # eq. (28)
    period = np.maximum(np.abs(lam), 1e-3) / nu
    good = T_st > 0.0
    Ts = np.where(good, T_st, 1.0)[:, None]
    start, end = _boundaries(fl, imp, own, before)
    coef = quintic_coefficients(  # (3, B, 6)
        start[:, 0], start[:, 1], start[:, 2], end[:, 0], end[:, 1], end[:, 2],
        Ts[:, 0][None],
    )
    b0, b1, b2 = bases
    q_st = coef @ b0
    qd_st = (coef @ b1) / Ts[None]
    qdd_st = (coef @ b2) / (Ts * Ts)[None]
    t12, t23, t1 = q_st
    ang = np.stack((t1, t1 + t12, t1 + t12 + t23))
    rate = np.stack((qd_st[2], qd_st[2] + qd_st[0], qd_st[2] + qd_st[0] + qd_st[1]))
    acc = np.stack((qdd_st[2], qdd_st[2] + qdd_st[0], qdd_st[2] + qdd_st[0] + qdd_st[1]))
    rel, _, rel_a = link_motion(body, ang, rate, acc)
    tau_st, reaction = newton_euler(body, ang, acc, rel, rel_a, np.zeros((2, B, n_s)))
    r_x, r_y = reaction
    joint_rates_st = np.stack((qd_st[2], qd_st[0], qd_st[1]))  # ankle, knee, hip
    zmp, ratio, normal = _ground(body, s, tau_st[0], r_x, r_y)
    return Stance(T_st, period, good, coef, q_st, ang, tau_st, np.stack((r_x, r_y)),
                  joint_rates_st, zmp, ratio, normal)


__all__ = ["Stance", "plan_stances"]
