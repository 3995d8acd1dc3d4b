"""The effective inertia floor of each joint DOF, which sets the implicit step's weights."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

# numpy.random is not imported by numpy itself: importing it inside the first run cost
# ~15 ms there
from numpy.random import default_rng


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
    draws = lower + (upper - lower) * default_rng(42).random((samples, model.nq))
    configurations = [pin.neutral(model)] + [pin.normalize(model, d) for d in draws]
    # (M^-1)_jj: computeMinverse fills the upper triangle, the diagonal included
    diagonals = np.array([np.diag(pin.computeMinverse(model, data, q)) for q in configurations])
    floor = np.min(1.0 / diagonals, axis=0)
    floor[:2] = 0.0  # the root's translation: only the ground acts on it
    return floor
