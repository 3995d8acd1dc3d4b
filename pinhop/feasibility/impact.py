"""The touch-down impact of each flight and the post-impact accelerations (section 3.3).

The foot stops; with Pinocchio's joint-space mass matrix the joint-space momentum of the
other coordinates is conserved (the same algebra as ``impulseDynamics``). The post-impact
accelerations hold the touch-down knee and hip torques, with no ankle torque (as
:func:`~pinhop.planning.impact.post_impact_acceleration`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from pinhop.feasibility.flight import Flights


def _mass_matrices(model: Any, data: Any, q: np.ndarray) -> np.ndarray:
    """(F, 5, 5) joint-space mass matrices at the configurations ``q`` (F, 6)."""
    nf = q.shape[0]
    mass = np.empty((nf, 5, 5))
    for k in range(nf):
        mass[k] = pin.crba(model, data, q[k])
    upper = np.triu(np.ones((5, 5), dtype=bool))
    return np.where(upper, mass, np.swapaxes(mass, 1, 2))


def predict_impacts(model: Any, data: Any, fl: Flights) -> dict[str, np.ndarray]:
    """Touch-down impact of each flight and the post-impact accelerations (torques held).

    Args:
        model: The Pinocchio model.
        data: Its data (scratch).
        fl: The flights.

    Returns:
        ``v_plus``, ``a_plus``, ``p_x``, ``p_y`` (ground percussion), ``q``, ``v_minus``.
    """
    th1, th12, th23 = fl.ang[0][:, -1], fl.z[0][:, -1], fl.z[1][:, -1]
    c1, s1 = np.cos(th1), np.sin(th1)
    vx, vy = fl.foot_velocity_td
    nf = th1.size
    v_minus = np.stack((c1 * vx + s1 * vy, -s1 * vx + c1 * vy, fl.rate[0][:, -1],
                        fl.zd[0][:, -1], fl.zd[1][:, -1]), 1)
    q = np.stack((np.zeros(nf), np.zeros(nf), c1, s1, th12, th23), 1)
    mass = _mass_matrices(model, data, q)
    # the foot stops: v+[0:2] = 0, the joint-space momentum of rows 2:5 is conserved
    m22, m21, m11, m12 = mass[:, 2:, 2:], mass[:, 2:, :2], mass[:, :2, :2], mass[:, :2, 2:]
    vl = v_minus[:, :2, None]
    dv = np.linalg.solve(m22, m21 @ vl)
    v_plus = np.zeros_like(v_minus)
    v_plus[:, 2:] = v_minus[:, 2:] + dv[:, :, 0]
    local = (m12 @ dv - m11 @ vl)[:, :, 0]  # R(theta1)^T P_F
    p_x = c1 * local[:, 0] - s1 * local[:, 1]
    p_y = s1 * local[:, 0] + c1 * local[:, 1]
    # post-impact accelerations with the touch-down knee and hip torques held, ankle 0
    bias = np.empty((nf, 5))
    for k in range(nf):
        bias[k] = pin.nonLinearEffects(model, data, q[k], v_plus[k])
    tau = np.zeros((nf, 3))
    tau[:, 1:] = fl.tau[1:, :, -1].T
    a_plus = np.linalg.solve(m22, (tau - bias[:, 2:])[:, :, None])[:, :, 0]
    return {"v_plus": v_plus, "a_plus": a_plus, "p_x": p_x, "p_y": p_y, "q": q,
            "v_minus": v_minus}


__all__ = ["predict_impacts"]
