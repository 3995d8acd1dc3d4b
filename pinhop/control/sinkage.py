"""Stance references shifted so the COG follows the plan while the foot sinks into the ground."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.validation import check_fields


@dataclass(frozen=True, slots=True)
class SinkageCompensation:
    """Stance references shifted so the COG follows the plan despite the foot's sinkage.

    With the foot's measured offset ``(dx, dy)`` from ``foothold`` (``q[0:2]``), the
    references move so that the COG moves by ``(-dx, -dy)`` at constant theta3: a 2 x 2
    solve with the COG Jacobian of eqs. (1)-(2), ``X_G = X_F + a cos theta1 + b cos theta2``
    (and Y alike) with the levers ``a, b`` of the COG. Only positions are shifted (feeding
    the foot's velocity back through the servo damping couples it to the stiff ground).

    Attributes:
        foothold: Where the plan keeps the foot (X_F, Y_F) [m].
        lever_a: COG lever ``a`` of the lower-leg angle [m].
        lever_b: COG lever ``b`` of the upper-leg angle [m].
    """

    foothold: tuple[float, float]
    lever_a: float
    lever_b: float

    def __post_init__(self) -> None:
        check_fields(self)  # pinhop.validation: finite levers

    def apply(
        self, q: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The shifted ``(q_ref, v_ref)`` for the configuration ``q``."""
        dx = float(q[0]) - self.foothold[0]
        dy = float(q[1]) - self.foothold[1]
        a, b = self.lever_a, self.lever_b
        theta1 = float(q_ref[0])
        theta2 = theta1 + float(q_ref[1])
        s1, c1 = a * math.sin(theta1), a * math.cos(theta1)
        s2, c2 = b * math.sin(theta2), b * math.cos(theta2)
        # d(X_G, Y_G)/d(theta12, theta23) at constant theta3 (eqs. 1-2, theta1 absorbs both)
        j00, j01 = s1, s1 + s2
        j10, j11 = -c1, -c1 - c2
        det = j00 * j11 - j01 * j10
        if abs(det) < 1e-9:
            return q_ref, v_ref
        d0 = (j11 * -dx - j01 * -dy) / det
        d1 = (-j10 * -dx + j00 * -dy) / det
        r0, r1, r2 = q_ref.tolist()
        return np.array([r0 + (-d0 - d1), r1 + d0, r2 + d1]), v_ref
