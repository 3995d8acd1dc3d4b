"""The foot pull-up correction of section 3.2.3, eqs. (18)-(27).

Two correction functions ``C_ij(t) = K_ij f(t)`` are added to the flight polynomials so that
the foot reaches a chosen height at ``t*`` while every boundary value at take-off and
touch-down is kept (the eight conditions listed below eq. (21)). The gains K12, K23 come from
eqs. (26)-(27), reduced to a quadratic in ``X2 = sin(alpha2)`` whose linear term is the
corrected ``2 X2 A2 B1^2 C1`` (docs/ERRATA.md item 3).

The quadratic has two roots and each root two arcsin branches. Only a branch that keeps the
knee bent the same way as at take-off and touch-down is physically acceptable: the
smallest-|K| branch flips the knee through the straight leg and drives the foot into the
ground (docs/ERRATA.md, "Root choice in the foot pull-up"). :func:`pullup_gains` takes the
knee-preserving branch with the smallest correction and fails clearly when there is none.

Note on notation: ``alpha1, alpha2`` here are the paper's angles of eqs. (26)-(27), not the
COG ratio alpha of the lower leg.
"""

from __future__ import annotations

import math
from math import asin, atan2, copysign, cos, pi, remainder, sqrt
from typing import Any, NamedTuple

import numpy as np

from pinhop.errors import InfeasibleHopError

_TWO_PI = 2.0 * math.pi
#: A root of the quadratic this far outside [-1, 1] is still taken as +-1 (rounding) [-].
_UNIT_SLACK = 1e-12


def correction_profile(
    t: float | np.ndarray, duration: float, t_star: float, derivative: int = 0
) -> float | np.ndarray:
    """The pull-up profile f(t) of eqs. (20)-(21), or its first or second time derivative.

    ``f(t) = [1 - 3 (t - t*) (1/t* - 1/(T - t*))] t^3 (T - t)^3 / (t*^3 (T - t*)^3)``, which
    meets f = f' = f'' = 0 at t = 0 and t = T, f(t*) = 1 and f'(t*) = 0.

    Args:
        t: Time(s) in [0, T] [s]; floats or arrays (vectorised).
        duration: Flight time T_fl [s].
        t_star: Time of the clearance point, 0 < t* < T [s].
        derivative: 0 for f [-], 1 for df/dt [1/s], 2 for d2f/dt2 [1/s^2].

    Returns:
        f, f' or f'' at ``t``, same shape as ``t``.
    """
    return correction_profiles(t, duration, t_star, (derivative,))[0]


def correction_profiles(
    t: float | np.ndarray, duration: float, t_star: float, derivatives: tuple[int, ...]
) -> list[float | np.ndarray]:
    """``[correction_profile(t, duration, t_star, d) for d in derivatives]``, sharing powers."""
    T = duration
    ts = t_star
    kappa = 1.0 / ts - 1.0 / (T - ts)
    scale = 1.0 / (ts * (T - ts)) ** 3
    t = np.asarray(t, dtype=float) if not isinstance(t, float) else t
    p = t * (T - t)  # u = p^3 * scale
    lin = 1.0 - 3.0 * (t - ts) * kappa
    out: list[float | np.ndarray] = []
    p3: Any = None
    dp: Any = None
    du: Any = None
    for derivative in derivatives:
        if derivative not in (0, 1, 2):
            raise ValueError(f"derivative must be 0, 1 or 2, got {derivative}")
        if derivative < 2 and p3 is None:
            p3 = p**3
        if derivative == 0:
            out.append(lin * p3 * scale)
            continue
        if du is None:
            dp = T - 2.0 * t
            du = 3.0 * p**2 * dp * scale
        if derivative == 1:
            out.append(-3.0 * kappa * p3 * scale + lin * du)
        else:
            ddu = (6.0 * p * dp**2 - 6.0 * p**2) * scale
            out.append(-6.0 * kappa * du + lin * ddu)
    return out


class PullUpCandidate(NamedTuple):
    """One solution branch of eqs. (26)-(27).

    Attributes:
        K12: Knee correction gain [rad].
        K23: Hip correction gain [rad].
        zeta12: Corrected knee angle at t*, theta12* + K12 [rad].
        zeta23: Corrected hip angle at t*, theta23* + K23 [rad].
        x2: The root X2 = sin(alpha2) of the quadratic [-].
        branch: 0 for alpha2 = asin(X2), 1 for alpha2 = pi - asin(X2).
    """

    K12: float
    K23: float
    zeta12: float
    zeta23: float
    x2: float
    branch: int


def _solutions(
    a: float,
    b: float,
    C1: float,
    B1: float,
    B2: float,
    zeta3: float,
    theta12: float,
    theta23: float,
) -> list[tuple[float, float, float, float, float, int]]:
    """Solutions (K12, K23, zeta12*, zeta23*, X2, branch) as plain tuples (hot path)."""
    A1, A2 = a, b
    if abs(B1) < 1e-12 * (abs(B2) + abs(a) + 1.0):
        raise b1_zero_error()
    A1B2 = A1 * A1 * B2 * B2
    B1s = B1 * B1
    qa = A1B2 - A2 * A2 * B1s
    qb = 2.0 * A2 * B1s * C1  # corrected linear term (ERRATA item 3)
    qc = B1s * A1 * A1 - B1s * C1 * C1 - A1B2
    roots: tuple[float, ...]
    if abs(qa) < 1e-14 * (abs(qb) + abs(qc)):
        roots = (-qc / qb,) if qb != 0.0 else ()
    else:
        disc = qb * qb - 4.0 * qa * qc
        if disc < 0.0:
            return []
        q = -0.5 * (qb + copysign(sqrt(disc), qb))  # stable pair of roots
        roots = (q / qa, qc / q) if q != 0.0 else (q / qa,)
    out = []
    for x2 in roots:
        if not -1.0 - _UNIT_SLACK <= x2 <= 1.0 + _UNIT_SLACK:
            continue
        x2 = -1.0 if x2 < -1.0 else (1.0 if x2 > 1.0 else x2)
        base = asin(x2)
        x1 = (C1 - A2 * x2) / A1  # eq. (26)
        y1 = -B2 * cos(base) / B1  # eq. (27); cos(pi - base) = -cos(base)
        # alpha2 = zeta3* - zeta23*, alpha1 = alpha2 - zeta12*; keep each joint angle within
        # half a turn of the uncorrected one
        for branch, alpha2, alpha1 in ((0, base, atan2(x1, y1)), (1, pi - base, atan2(x1, -y1))):
            zeta23 = theta23 - remainder(theta23 - zeta3 + alpha2, _TWO_PI)
            zeta12 = theta12 - remainder(theta12 - alpha2 + alpha1, _TWO_PI)
            out.append((zeta12 - theta12, zeta23 - theta23, zeta12, zeta23, x2, branch))
    return out


def pullup_candidates(
    a: float,
    b: float,
    C1: float,
    B1: float,
    B2: float,
    zeta3: float,
    theta12: float,
    theta23: float,
) -> list[PullUpCandidate]:
    """Every real solution (K12, K23) of eqs. (26)-(27) (up to four).

    Solves ``A1 sin(alpha1) + A2 sin(alpha2) = C1`` and ``B1 cos(alpha1) + B2 cos(alpha2) =
    0`` with ``A1 = a``, ``A2 = b``, ``alpha1 = zeta3* - zeta12* - zeta23*`` and ``alpha2 =
    zeta3* - zeta23*``, through the corrected quadratic in ``X2 = sin(alpha2)`` (ERRATA item
    3): ``X2^2 (A1^2 B2^2 - A2^2 B1^2) + 2 X2 A2 B1^2 C1 + B1^2 A1^2 - B1^2 C1^2 - A1^2 B2^2
    = 0``.

    Args:
        a: COG lever A1 = a [m].
        b: COG lever A2 = b [m].
        C1: Right-hand side of eq. (26) [m].
        B1: a (zeta3dot* - theta12dot* - theta23dot*) [m/s].
        B2: b (zeta3dot* - theta23dot*) [m/s].
        zeta3: Body angle used at t* (the paper approximates it by theta3*) [rad].
        theta12: Uncorrected knee angle theta12* at t* [rad].
        theta23: Uncorrected hip angle theta23* at t* [rad].

    Returns:
        The candidates; empty when the quadratic has no real root in [-1, 1].

    Raises:
        InfeasibleHopError: B1 is zero (the lower leg does not rotate relative to the body
            at t*, so eq. (27) does not fix alpha1).
    """
    return [
        PullUpCandidate(*sol) for sol in _solutions(a, b, C1, B1, B2, zeta3, theta12, theta23)
    ]


def pullup_gains(
    a: float,
    b: float,
    C1: float,
    B1: float,
    B2: float,
    zeta3: float,
    theta12: float,
    theta23: float,
    knee_sign: float,
) -> tuple[float, float]:
    """The knee-preserving solution (K12, K23) of eqs. (26)-(27) with the smallest correction.

    A branch is knee-preserving when the corrected knee angle at t* bends the same way as at
    take-off and touch-down: ``0 < knee_sign * zeta12* < pi``.

    Args:
        a: COG lever A1 = a [m].
        b: COG lever A2 = b [m].
        C1: Right-hand side of eq. (26) [m].
        B1: a (zeta3dot* - theta12dot* - theta23dot*) [m/s].
        B2: b (zeta3dot* - theta23dot*) [m/s].
        zeta3: Body angle used at t* [rad].
        theta12: Uncorrected knee angle theta12* at t* [rad].
        theta23: Uncorrected hip angle theta23* at t* [rad].
        knee_sign: +1 if the knee is bent positively (theta12 > 0) at both ends, -1 if
            negatively.

    Returns:
        (K12, K23) [rad].

    Raises:
        InfeasibleHopError: No real solution, or none that keeps the knee bent.
    """
    candidates = _solutions(a, b, C1, B1, B2, zeta3, theta12, theta23)
    if not candidates:
        raise no_root_error(a, b, C1)
    best = None
    size = math.inf
    for cand in candidates:
        if 0.0 < knee_sign * cand[2] < pi and abs(cand[0]) + abs(cand[1]) < size:
            best, size = cand, abs(cand[0]) + abs(cand[1])
    if best is None:
        raise knee_flip_error([c[2] for c in candidates], knee_sign)
    return best[0], best[1]


# The errors of pullup_gains, shared with the compiled planner
# (planning/flight/compiled_passes.py).
def b1_zero_error() -> InfeasibleHopError:
    """B1 = 0: eq. (27) does not fix the knee correction."""
    return InfeasibleHopError(
        "foot pull-up: the lower leg's absolute rate at t* is zero (B1 = 0), "
        "eq. (27) cannot fix the knee correction"
    )


def no_root_error(a: float, b: float, C1: float) -> InfeasibleHopError:
    """Eqs. (26)-(27) have no real solution."""
    return InfeasibleHopError(
        "foot pull-up: eqs. (26)-(27) have no real solution (the quadratic in "
        f"X2 = sin(alpha2) has no root in [-1, 1]; C1 = {C1:.4g} m against levers "
        f"a = {a:.4g} m, b = {b:.4g} m): the clearance target cannot be reached at t*"
    )


def knee_flip_error(zeta12: list[float], knee_sign: float) -> InfeasibleHopError:
    """Every real solution bends the knee the other way (``zeta12``: their corrected knees)."""
    found = ", ".join(f"{math.degrees(z):.1f}" for z in zeta12)
    return InfeasibleHopError(
        "foot pull-up: every real solution of eqs. (26)-(27) bends the knee the other "
        f"way at t* (corrected knee angles {found} deg, the take-off and touch-down knees "
        f"are {'positive' if knee_sign > 0 else 'negative'}); lower the clearance target"
    )
