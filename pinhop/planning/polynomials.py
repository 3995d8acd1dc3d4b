"""Fifth-order polynomials between two (position, velocity, acceleration) boundary states.

Used for the flight (section 3.2.3) and stance (section 3.4) steer functions. Coefficients are
in powers of the normalised time s = t / T, which keeps the 6 x 6 solve well conditioned.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pinhop.errors import InfeasibleHopError


@dataclass(frozen=True)
class BoundaryState:
    """Value and first two time derivatives of a scalar at one end of an interval."""

    position: float
    velocity: float
    acceleration: float


def quintic_coefficients(
    x0: float, v0: float, a0: float, x1: float, v1: float, a1: float
) -> tuple[float, float, float, float, float, float]:
    """Coefficients c_0..c_5 in s = t / T of the quintic meeting the boundary values.

    The values are in normalised units: ``v = xdot T`` and ``a = xddot T^2`` at s = 0 (``x0,
    v0, a0``) and s = 1 (``x1, v1, a1``). The closed form of the 3 x 3 solve for c3, c4, c5.
    """
    c2 = 0.5 * a0
    r0 = x1 - (x0 + v0 + c2)
    r1 = v1 - (v0 + 2.0 * c2)
    r2 = a1 - 2.0 * c2
    return (
        x0, v0, c2,
        10.0 * r0 - 4.0 * r1 + 0.5 * r2,
        -15.0 * r0 + 7.0 * r1 - r2,
        6.0 * r0 - 3.0 * r1 + 0.5 * r2,
    )


@dataclass(frozen=True)
class QuinticPolynomial:
    """x(t) = sum_k c_k (t / T)^k on [0, T], meeting six boundary values.

    Attributes:
        duration: T [s].
        coefficients: c_0 ... c_5 in powers of s = t / T (units of x).
    """

    duration: float
    coefficients: tuple[float, float, float, float, float, float]

    @classmethod
    def from_boundary(
        cls, start: BoundaryState, end: BoundaryState, duration: float
    ) -> QuinticPolynomial:
        """The unique quintic with x, xdot, xddot equal to ``start`` at 0 and ``end`` at T.

        Raises:
            InfeasibleHopError: ``duration`` is not positive and finite.
        """
        if not (math.isfinite(duration) and duration > 0.0):
            raise InfeasibleHopError(f"polynomial duration must be positive, got {duration} s")
        T = duration
        return cls(duration=T, coefficients=quintic_coefficients(
            start.position, start.velocity * T, start.acceleration * T * T,
            end.position, end.velocity * T, end.acceleration * T * T,
        ))

    def evaluate(self, t: float | np.ndarray, derivative: int = 0) -> float | np.ndarray:
        """Value (``derivative = 0``), rate (1) or second derivative (2) at time(s) ``t``."""
        T = self.duration
        s = np.asarray(t, dtype=float) / T if not isinstance(t, float) else t / T
        return self._at_normalised(s, derivative)

    def evaluate_orders(
        self, t: float | np.ndarray, derivatives: tuple[int, ...]
    ) -> list[float | np.ndarray]:
        """``[evaluate(t, d) for d in derivatives]``, normalising the time once."""
        T = self.duration
        s = np.asarray(t, dtype=float) / T if not isinstance(t, float) else t / T
        return [self._at_normalised(s, d) for d in derivatives]

    def _at_normalised(self, s: float | np.ndarray, derivative: int) -> float | np.ndarray:
        c0, c1, c2, c3, c4, c5 = self.coefficients
        T = self.duration
        if derivative == 0:
            out = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
        elif derivative == 1:
            out = (c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))) / T
        elif derivative == 2:
            out = (2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))) / (T * T)
        else:
            raise ValueError(f"derivative must be 0, 1 or 2, got {derivative}")
        return out

    def boundary(self, at_end: bool) -> BoundaryState:
        """The boundary state the polynomial actually has at t = 0 or t = T."""
        t = self.duration if at_end else 0.0
        return BoundaryState(
            float(self.evaluate(t)), float(self.evaluate(t, 1)), float(self.evaluate(t, 2))
        )


#: d^k/ds^k of s^j = factor * s^(j-k): the factors for j = k..5, per order k.
_DERIVATIVE_FACTORS = (np.ones(6), np.arange(1.0, 6.0), np.array([2.0, 6.0, 12.0, 20.0]))


def evaluate_together(
    polynomials: Sequence[QuinticPolynomial], t: np.ndarray, orders: Sequence[int]
) -> list[np.ndarray]:
    """Several quintics of one duration at times ``t``, one small matrix product per order.

    Args:
        polynomials: Quintics sharing their duration T.
        t: Times [s], shape (n,).
        orders: Derivative orders (0, 1, 2).

    Returns:
        One array per order, shape (len(polynomials), n): row i is polynomial i's values.
    """
    T = polynomials[0].duration
    if any(p.duration != T for p in polynomials):
        raise ValueError("evaluate_together needs polynomials of one duration")
    coefficients = np.array([p.coefficients for p in polynomials])
    powers = np.vander(np.asarray(t, dtype=float) / T, 6, increasing=True)
    out = []
    for d in orders:
        if d not in (0, 1, 2):
            raise ValueError(f"derivative must be 0, 1 or 2, got {d}")
        values = (coefficients[:, d:] * _DERIVATIVE_FACTORS[d]) @ powers[:, : 6 - d].T
        if d:
            values /= T**d
        out.append(values)
    return out
