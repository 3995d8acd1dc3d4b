"""The evaluation's time grid: Chebyshev-Lobatto points, spectral integration, quintic bases."""

from __future__ import annotations

import numpy as np
from numpy.polynomial import chebyshev as _cheb

#: Grid points per phase (Chebyshev-Lobatto in normalised time, clustered at both ends
#: where impact, lift-off and touch-down happen). Peaks between points are missed by at
#: most ~0.2 % of their value (tests/feasibility compare with 201-sample checks).
SAMPLES = 41


def lobatto(n: int) -> np.ndarray:
    """Chebyshev-Lobatto points on [0, 1], ascending."""
    return 0.5 * (1.0 - np.cos(np.pi * np.arange(n) / (n - 1)))


def cumulative_integration(n: int) -> np.ndarray:
    """Matrix C with (C @ g)_j = integral from 0 to s_j of the interpolant of g (spectral)."""
    x = 2.0 * lobatto(n) - 1.0
    vander = _cheb.chebvander(x, n - 1)
    integral = np.empty((n, n))
    for k in range(n):
        unit = np.zeros(n)
        unit[k] = 1.0
        integral[:, k] = _cheb.chebval(x, _cheb.chebint(unit, lbnd=-1.0))
    return 0.5 * integral @ np.linalg.inv(vander)


def quintic_bases(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(6, N) matrices: sum_k c_k B[k] = x(s), dx/ds, d2x/ds2 of x = sum c_k s^k."""
    k = np.arange(6)[:, None]
    p0 = s[None, :] ** k
    p1 = np.zeros_like(p0)
    p1[1:] = k[1:] * s[None, :] ** (k[1:] - 1)
    p2 = np.zeros_like(p0)
    p2[2:] = k[2:] * (k[2:] - 1) * s[None, :] ** (k[2:] - 2)
    return p0, p1, p2


def quintic_coefficients(x0, v0, a0, x1, v1, a1, duration):  # noqa: ANN001, ANN202
    """Quintic coefficients in s = t/T, arrays (..., 6).

    The closed form of :meth:`~pinhop.planning.polynomials.QuinticPolynomial.from_boundary`,
    vectorised.
    """
    T = duration
    c0, c1, c2 = x0, v0 * T, 0.5 * a0 * T * T
    r0 = x1 - (c0 + c1 + c2)
    r1 = v1 * T - (c1 + 2 * c2)
    r2 = a1 * T * T - 2 * c2
    return np.stack(
        (
            c0, c1, c2,
            10 * r0 - 4 * r1 + 0.5 * r2, -15 * r0 + 7 * r1 - r2, 6 * r0 - 3 * r1 + 0.5 * r2,
        ),
        axis=-1,
    )


__all__ = [
    "SAMPLES",
    "cumulative_integration",
    "lobatto",
    "quintic_bases",
    "quintic_coefficients",
]
