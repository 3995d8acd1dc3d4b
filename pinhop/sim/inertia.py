"""The effective inertia floor of each joint DOF, which sets the implicit step's weights."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def effective_inertia_floor(model: pin.Model, samples: int = 64) -> np.ndarray:
    """Smallest effective inertia of each joint DOF over sampled configurations [kg m^2].

    The effective inertia of DOF j with every other DOF free (the robot in flight) is
    ``1 / (M^-1)_jj``; its minimum over configurations within the joint limits (a seeded
    sample plus the neutral one) bounds how fast an actuator damping ``kd`` acts on the DOF
    (rate ``kd / I``). The root's translation (v[0:2], where the ground acts) gets 0: its
    stiff terms are always treated fully implicitly. For the Table I robot: ankle (the
    root's rotation) 0.015, knee 0.011, hip 0.127 kg m^2.
    """
    data = model.createData()
    lower = model.lowerPositionLimit.copy()
    upper = model.upperPositionLimit.copy()
    root = model.joints[1]
    lower[: root.nq] = -1.0
    upper[: root.nq] = 1.0
    rng = np.random.default_rng(42)
    floor = np.full(model.nv, np.inf)
    configurations = [pin.neutral(model)]
    for _ in range(samples):
        sample = lower + (upper - lower) * rng.random(model.nq)
        configurations.append(pin.normalize(model, sample))
    for q in configurations:
        m_inv = pin.computeMinverse(model, data, q)
        m_inv = np.triu(m_inv) + np.triu(m_inv, 1).T
        floor = np.minimum(floor, 1.0 / np.diag(m_inv))
    floor[:2] = 0.0  # the root's translation: only the ground acts on it
    return floor
