"""The flight planner of section 3.2.3: from objective locomotion parameters to joint trajectories.

Given the take-off and touch-down shapes and the next hop's objectives (forward velocity nu,
step length lambda, stepping height delta), :func:`plan_flight` computes everything the robot
does in flight: the flight time (12), the COG parabola (10)-(13), the angular momentum about
the COG, the boundary rates and accelerations of the joints (7)-(9) and (4)-(6), the two
quintic steer functions theta12(t), theta23(t), the foot pull-up correction (18)-(27), and the
body angle theta3(t) obtained by integrating the Chaplygin form (16)-(17). The touch-down body
rate theta3dot_td is iterated until the integrated body angle lands on the desired one.

Reading of the paper (and of docs/ERRATA.md) that this module implements:

* Signs of eqs. (3) and (16) as corrected in ERRATA items 1-2 (via ``A3, A23, A12``).
* The take-off foot is at ``takeoff_foot = (x0, y0)`` (the paper: the origin) with zero
  velocity and zero acceleration; the foothold is ``(x0 + lambda, y0 + delta)``.
* The clearance target is ``Y_F* = y0 + Clearance.foot_height`` at ``t*`` (the paper's
  absolute Y_F* with y0 = 0); ``t* = T_fl / 2`` by default (section 4.1), or eq. (19).
* Eq. (25) is used as printed, i.e. with ``Ydot_G(t*) = 0`` (eq. 18) even when t* = T_fl/2,
  with ``Ydot_F* = 0`` and ``c cos(zeta3*) zeta3dot* ~ 0``; ``zeta3*, zeta3dot*`` are
  approximated by the uncorrected plan's ``theta3*, theta3dot*`` (the paper) or, from the
  second pass on, by the previous pass's corrected plan (``zeta3_star="previous"``).
* "n = 2" (section 4.1) means: pass 1 uses estimate (15), pass 2 uses one update
  ``theta3dot_td += (theta3_td - theta3_real) / T_fl``; the plan returned is pass 2's.

Numerics (the planner's hot path, section 4.1 in about 80 us, see bench/plan_flight.py): plain
Python floats with ``math`` (small numpy arrays cost more in call overhead than they save),
the 3 x 3 solves of (7)-(9) and (4)-(6) by inverses computed once per plan, and per pass one
small matrix product evaluating both quintics at all quadrature nodes. Eq. (17) uses a fixed
14-node Gauss-Legendre rule on [0, T_fl] (~1e-10 rad), theta3* a 7-node rule on [0, t*]. The
final plan is checked (foot height, knee, joint limits) on a 64-point grid clustered at the
ends, with theta3 there from the Legendre interpolant of the integrand at the nodes (~1e-6
rad). :meth:`FlightPlan.theta3` integrates eq. (16) afresh for each t (24 nodes, ~1e-13 rad).
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Any, NamedTuple

import numpy as np
from numpy.polynomial import legendre as _leg

from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.model import analytic
from pinhop.model.coordinates import Shape, paper_to_a, paper_to_q, paper_to_v
from pinhop.model.robot import Robot, RobotParameters
from pinhop.planning.polynomials import BoundaryState, QuinticPolynomial
from pinhop.planning.pullup import _correction_profiles, correction_profile, pullup_gains

# ---------------------------------------------------------------------------------------------
# Quadrature and evaluation grids (normalised time s = t / T_fl in [0, 1]), built once.

#: Gauss-Legendre nodes for eq. (17). 14 nodes integrate the section 4.1 flight to ~3e-11 rad,
#: 12 to ~5e-9 (tests/planning/test_flight.py compares with adaptive quadrature).
QUADRATURE_NODES = 14
#: Points of the grid on which the foot height and joint limits are checked (clustered at the
#: ends, where the foot is near the ground).
CHECK_POINTS = 64


def _unit_gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = _leg.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def _legendre_antiderivatives(s: np.ndarray, n: int) -> np.ndarray:
    """Matrix (len(s), n): integral from 0 to s of the shifted Legendre polynomial P_k(2s-1)."""
    out = np.empty((s.size, n))
    for k in range(n):
        coef = np.zeros(n)
        coef[k] = 1.0
        out[:, k] = 0.5 * _leg.legval(2.0 * s - 1.0, _leg.legint(coef, lbnd=-1.0))
    return out


_NODES, _WEIGHTS = _unit_gauss_legendre(QUADRATURE_NODES)
#: Maps integrand values at the nodes to the Legendre coefficients of their interpolant.
_INTERPOLATION = np.linalg.inv(_leg.legvander(2.0 * _NODES - 1.0, QUADRATURE_NODES - 1))
_WEIGHTS_T = tuple(float(w) for w in _WEIGHTS)
_CHECK_S = 0.5 * (1.0 - np.cos(np.linspace(0.0, math.pi, CHECK_POINTS)))
_CHECK_INTEGRATION = _legendre_antiderivatives(_CHECK_S, QUADRATURE_NODES) @ _INTERPOLATION
_CHECK_POWERS = np.vander(_CHECK_S, 6, increasing=True)
#: Nodes of the accurate quadrature behind FlightPlan.theta3(t), mapped to [0, t].
_DENSE_NODES, _DENSE_WEIGHTS = _unit_gauss_legendre(24)
#: Nodes per grid interval of the cumulative quadrature behind FlightPlan.sample: on the
#: controller's 2 ms intervals 4 nodes integrate eq. (16) to round-off.
PIECE_NODES = 4
_PIECE_NODES, _PIECE_WEIGHTS = _unit_gauss_legendre(PIECE_NODES)


def _partial_weights(s_star: float) -> tuple[float, ...]:
    """Weights W_i with sum_i W_i g(s_i) = integral_0^{s*} of the interpolant of g."""
    row = _legendre_antiderivatives(np.array([s_star]), QUADRATURE_NODES) @ _INTERPOLATION
    return tuple(float(x) for x in row[0])


def _check_matrix(f_check: np.ndarray) -> np.ndarray:
    """Linear map from the plan's numbers to six rows of values on the check grid.

    Input vector: [quintic12 (6), quintic23 (6), K12, K23, dtheta3/ds at the nodes (N),
    theta3^to, Y_G^to, T_fl Ydot_G^to, g T_fl^2 / 2]. Output rows (each CHECK_POINTS long):
    theta1, theta2, theta3 (the absolute angles), Y_G, zeta12, zeta23.
    """
    m, n = CHECK_POINTS, QUADRATURE_NODES
    cols = 14 + n + 4
    z12 = np.zeros((m, cols))
    z12[:, 0:6] = _CHECK_POWERS
    z12[:, 12] = f_check
    z23 = np.zeros((m, cols))
    z23[:, 6:12] = _CHECK_POWERS
    z23[:, 13] = f_check
    th3 = np.zeros((m, cols))
    th3[:, 14:14 + n] = _CHECK_INTEGRATION
    th3[:, 14 + n] = 1.0
    yg = np.zeros((m, cols))
    yg[:, 15 + n] = 1.0
    yg[:, 16 + n] = _CHECK_S
    yg[:, 17 + n] = -_CHECK_S**2
    th2 = th3 - z23
    return np.vstack((th2 - z12, th2, th3, yg, z12, z23))


#: Gauss-Legendre nodes on [0, t*] for theta3* along the uncorrected plan (smoother than the
#: corrected one: 7 nodes give ~1e-11 rad in section 4.1).
STAR_NODES = 7
_STAR_UNIT_NODES, _STAR_UNIT_WEIGHTS = _unit_gauss_legendre(STAR_NODES)


class _Profile(NamedTuple):
    """Everything that depends on s* = t*/T_fl only (built once per s*)."""

    s_star: float
    #: (12, 2 (2N + 2M + 2)): the two joints' quintic coefficients (in s) -> for each joint:
    #: values at the N nodes, s-derivatives there, values at the M nodes on [0, s*],
    #: s-derivatives there, value and s-derivative at s*.
    evaluation: np.ndarray
    star_weights: tuple[float, ...]  # weights of the M nodes on [0, s*] (sum = s*)
    w_star: tuple[float, ...]  # partial weights W*_i to s* of the N-node interpolant
    corrected: tuple[tuple[float, float, float], ...]  # (W_i, f(s_i), df/ds(s_i))
    check: np.ndarray  # _check_matrix for this s*


def _profile(s_star: float) -> _Profile:
    f = correction_profile(_NODES, 1.0, s_star)
    fd = correction_profile(_NODES, 1.0, s_star, 1)
    s = np.concatenate((_NODES, s_star * _STAR_UNIT_NODES, [s_star]))
    powers = np.vander(s, 6, increasing=True)
    slopes = np.zeros_like(powers)
    slopes[:, 1:] = powers[:, :5] * np.arange(1, 6)
    n, m = QUADRATURE_NODES, STAR_NODES
    single = np.vstack((
        powers[:n], slopes[:n], powers[n:n + m], slopes[n:n + m], powers[-1:], slopes[-1:]
    )).T
    # block-diagonal: both joints' coefficients (12,) in, both joints' values out
    evaluation = np.zeros((12, 2 * single.shape[1]))
    evaluation[:6, : single.shape[1]] = single
    evaluation[6:, single.shape[1]:] = single
    return _Profile(
        s_star,
        evaluation,
        tuple((s_star * _STAR_UNIT_WEIGHTS).tolist()),
        _partial_weights(s_star),
        tuple(zip(_WEIGHTS_T, np.asarray(f).tolist(), np.asarray(fd).tolist(), strict=True)),
        _check_matrix(np.asarray(correction_profile(_CHECK_S, 1.0, s_star))),
    )


_HALF_PROFILE = _profile(0.5)
#: Profiles for fixed fractions t*/T_fl (Clearance.time given as a number) are reused.
_fraction_profile = lru_cache(maxsize=16)(_profile)


# ---------------------------------------------------------------------------------------------
# Inputs


def _require_finite(owner: object, *names: str) -> None:
    """Raise ConfigurationError unless each named attribute is a finite real number."""
    for name in names:
        value = getattr(owner, name)
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(
            value
        ):
            raise ConfigurationError(
                f"{type(owner).__name__}.{name} must be a finite number, got {value!r}"
            )


@dataclass(frozen=True)
class HopObjective:
    """The objective locomotion parameters of one hop (section 3.2.3).

    Attributes:
        velocity: Forward velocity nu of the COG in flight [m/s]; must be positive.
        step_length: Step length lambda, foothold X minus take-off foot X [m].
        step_height: Stepping height delta, foothold Y minus take-off foot Y [m].
    """

    velocity: float
    step_length: float
    step_height: float

    def __post_init__(self) -> None:
        """Reject non-finite values and a velocity the strategy cannot realise."""
        _require_finite(self, "velocity", "step_length", "step_height")
        if self.velocity <= 0.0:
            raise InfeasibleHopError(
                f"forward velocity must be positive, got {self.velocity} m/s: the paper's "
                "strategy cannot hop in place or backwards (eq. (12) divides by nu)"
            )


@dataclass(frozen=True)
class FootMotion:
    """Velocity and acceleration of the foot F at touch-down, world frame.

    The defaults are section 4.1's: Xdot_F = -1 m/s (a backward kick), Ydot_F = 0,
    Xddot_F = 0, Yddot_F = -2 g with g = 9.81 m/s^2.

    Attributes:
        xdot: Xdot_F^td [m/s].
        ydot: Ydot_F^td [m/s].
        xddot: Xddot_F^td [m/s^2].
        yddot: Yddot_F^td [m/s^2].
    """

    xdot: float = -1.0
    ydot: float = 0.0
    xddot: float = 0.0
    yddot: float = -2.0 * 9.81

    def __post_init__(self) -> None:
        """Reject non-finite values."""
        _require_finite(self, "xdot", "ydot", "xddot", "yddot")

    @classmethod
    def from_kick_factors(
        cls,
        k1: float,
        k2: float,
        k3: float,
        k4: float,
        cog_velocity: tuple[float, float],
        cog_acceleration: tuple[float, float],
    ) -> FootMotion:
        """The foot motion of the paper's kick factors (section 3.2.3), all at touch-down.

        Args:
            k1: Xdot_F / Xdot_G [-].
            k2: Ydot_F / Ydot_G [-].
            k3: Xddot_F / Xddot_G [-].
            k4: Yddot_F / Yddot_G [-].
            cog_velocity: (Xdot_G, Ydot_G) at touch-down [m/s].
            cog_acceleration: (Xddot_G, Yddot_G) at touch-down [m/s^2], (0, -g) in flight.
        """
        return cls(
            k1 * cog_velocity[0],
            k2 * cog_velocity[1],
            k3 * cog_acceleration[0],
            k4 * cog_acceleration[1],
        )


@dataclass(frozen=True)
class KickFactors:
    """Touch-down foot motion relative to the COG's (section 3.2.3), resolved by the planner.

    The defaults (k1 = -1, k2 = 0, k3 = 0, k4 = 2) give section 4.1's foot motion when
    nu = 1 m/s: Xdot_F = -nu, Ydot_F = 0, Xddot_F = 0, Yddot_F = -2 g.

    Attributes:
        k1: Xdot_F^td / Xdot_G^td [-].
        k2: Ydot_F^td / Ydot_G^td [-].
        k3: Xddot_F^td / Xddot_G^td [-] (no effect: Xddot_G = 0 in flight).
        k4: Yddot_F^td / Yddot_G^td [-].
    """

    k1: float = -1.0
    k2: float = 0.0
    k3: float = 0.0
    k4: float = 2.0

    def __post_init__(self) -> None:
        """Reject non-finite values."""
        _require_finite(self, "k1", "k2", "k3", "k4")


_T_STAR_MODES = ("midpoint", "apex")


@dataclass(frozen=True)
class Clearance:
    """The foot pull-up target: height Y_F* at time t* (eqs. 18-27).

    Attributes:
        foot_height: Height of the foot at t* above the take-off foot height y0 [m]; the
            absolute target is ``y0 + foot_height`` (the paper's Y_F^des* with y0 = 0).
        time: ``None`` or ``"midpoint"`` for t* = T_fl / 2 (section 4.1), ``"apex"`` for the
            COG apex t* = Ydot_G^to / g (eq. 19), or a float in (0, 1): t* as a fraction of
            T_fl.
    """

    foot_height: float = 0.05
    time: str | float | None = None

    def __post_init__(self) -> None:
        """Validate the target."""
        _require_finite(self, "foot_height")
        t = self.time
        if t is None or (isinstance(t, str) and t in _T_STAR_MODES):
            return
        if isinstance(t, numbers.Real) and not isinstance(t, bool) and 0.0 < t < 1.0:
            return
        raise ConfigurationError(
            f"Clearance.time must be None, 'midpoint', 'apex' or a fraction of T_fl in (0, 1), "
            f"got {t!r}"
        )


_UPDATES = ("secant", "paper")
_ZETA3_MODES = ("approx", "previous")


@dataclass(frozen=True)
class FlightSettings:
    """How the touch-down body rate theta3dot_td is iterated.

    Attributes:
        update: ``"paper"``: theta3dot_td += (theta3_td - theta3_real) / T_fl (section 3.2.3,
            converges linearly, about x0.24 per pass in section 4.1); ``"secant"``: a secant
            step on the same residual after one paper step (superlinear).
        max_passes: Most passes (plans evaluated). ``None``: 2 for ``"paper"`` (the paper's
            n = 2; the plan after the last pass is returned whatever its residual), 12 for
            ``"secant"`` (which raises :class:`InfeasibleHopError` if not converged by then).
        tolerance: Stop when |theta3_real - theta3_td| < tolerance [rad].
        ground_tolerance: How far the planned foot may dip below min(take-off, touch-down foot
            height) [m]. Ydot_F^td = 0 with Yddot_F^td < 0 makes touch-down a local maximum of
            the foot height, so the foot rises into the foothold from slightly below it
            (about 0.1 mm in section 4.1); 1 mm accepts that and rejects real collisions.
        zeta3_star: ``"approx"``: zeta3*, zeta3dot* in eqs. (23), (25) from the uncorrected
            plan (the paper); ``"previous"``: from the previous pass's corrected plan (closer
            apex; pass 1 uses the paper's approximation).
    """

    update: str = "secant"
    max_passes: int | None = None
    tolerance: float = 1e-6
    ground_tolerance: float = 1e-3
    zeta3_star: str = "approx"

    def __post_init__(self) -> None:
        """Validate the settings."""
        if self.update not in _UPDATES:
            raise ConfigurationError(
                f"FlightSettings.update must be one of {_UPDATES}, got {self.update!r}"
            )
        if self.zeta3_star not in _ZETA3_MODES:
            raise ConfigurationError(
                f"FlightSettings.zeta3_star must be one of {_ZETA3_MODES}, got {self.zeta3_star!r}"
            )
        if self.max_passes is not None and (
            not isinstance(self.max_passes, int) or isinstance(self.max_passes, bool)
            or self.max_passes < 1
        ):
            raise ConfigurationError(
                "FlightSettings.max_passes must be a positive integer or None, "
                f"got {self.max_passes!r}"
            )
        _require_finite(self, "tolerance", "ground_tolerance")
        if not self.tolerance > 0.0:
            raise ConfigurationError(
                f"FlightSettings.tolerance must be positive, got {self.tolerance!r} rad"
            )
        if not self.ground_tolerance >= 0.0:
            raise ConfigurationError(
                f"FlightSettings.ground_tolerance must be >= 0 m, got {self.ground_tolerance!r}"
            )

    @property
    def pass_limit(self) -> int:
        """The effective maximum number of passes."""
        if self.max_passes is not None:
            return self.max_passes
        return 2 if self.update == "paper" else 12


# ---------------------------------------------------------------------------------------------
# Outputs


class FlightPass(NamedTuple):
    """One pass of the theta3dot_td iteration.

    Attributes:
        theta3dot_td: Touch-down body rate the pass planned with [rad/s].
        residual: theta3_real(T_fl) - theta3_td of that pass's plan [rad].
        mu_G: Angular momentum about the COG of that pass [kg m^2/s].
    """

    theta3dot_td: float
    residual: float
    mu_G: float


@dataclass(frozen=True)
class FlightBoundary:
    """The planned state at take-off (t = 0) or touch-down (t = T_fl), paper coordinates.

    Attributes:
        time: 0 or T_fl [s].
        theta12: Knee angle, rate, acceleration [rad, rad/s, rad/s^2].
        theta23: Hip angle, rate, acceleration.
        theta3: Body angle, rate, acceleration (at touch-down: the integrated, real value).
        foot_position: (X_F, Y_F) [m].
        foot_velocity: (Xdot_F, Ydot_F) [m/s].
        foot_acceleration: (Xddot_F, Yddot_F) [m/s^2].
        cog_position: (X_G, Y_G) [m].
        cog_velocity: (Xdot_G, Ydot_G) [m/s].
    """

    time: float
    theta12: BoundaryState
    theta23: BoundaryState
    theta3: BoundaryState
    foot_position: tuple[float, float]
    foot_velocity: tuple[float, float]
    foot_acceleration: tuple[float, float]
    cog_position: tuple[float, float]
    cog_velocity: tuple[float, float]


def _as_time_array(t: float | np.ndarray, duration: float) -> np.ndarray:
    arr = np.asarray(t, dtype=float)
    # min and max propagate NaN and reach +-inf, so two reductions check all three conditions
    if arr.size and not (
        arr.min() >= -1e-12 * duration and arr.max() <= duration * (1.0 + 1e-12)
    ):
        raise ConfigurationError(f"flight times must lie in [0, T_fl = {duration:.6g} s]")
    return arr


class FlightSamples(NamedTuple):
    """A flight plan sampled on a grid (:meth:`FlightPlan.sample`).

    Attributes:
        times: The grid [s], shape (n,).
        angles: For derivative orders 0, 1, 2: rows (zeta12, zeta23, theta3), shape (3, n)
            [rad, rad/s, rad/s^2].
        foot_acceleration: (Xddot_F, Yddot_F) [m/s^2], each shape (n,).
    """

    times: np.ndarray
    angles: tuple[np.ndarray, np.ndarray, np.ndarray]
    foot_acceleration: tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True, eq=False)
class FlightPlan:
    """The result of :func:`plan_flight`: everything the robot does in one flight phase.

    All methods taking ``t`` are vectorised over arrays of times in [0, T_fl].

    Attributes:
        objective: The objectives planned for.
        takeoff_shape: Take-off shape (theta3 is reached exactly).
        touchdown_shape: Desired touch-down shape (theta3 reached within ``residual``).
        takeoff_foot: (x0, y0), foot position at take-off [m].
        foot_motion: Touch-down foot velocity and acceleration used (resolved kick factors).
        T_fl: Flight time, eq. (12) [s].
        Ydot_G_to: Vertical COG velocity at take-off, eq. (13) [m/s].
        hop_height: COG rise above its take-off height, eq. (14) [m] (0 if the COG leaves
            downwards: its highest point is then the take-off).
        mu_G: Angular momentum about the COG, eq. (9) [kg m^2/s].
        theta3dot_td: Touch-down body rate of the final pass [rad/s].
        K12: Knee pull-up gain [rad].
        K23: Hip pull-up gain [rad].
        t_star: Time of the clearance point [s].
        foot_target: Absolute foot height targeted at t* [m].
        theta3_touchdown_real: theta3 at T_fl integrated along the plan, eq. (17) [rad].
        residual: theta3_touchdown_real - touchdown_shape.theta3 [rad].
        passes: Number of passes (plans evaluated).
        converged: |residual| < the settings' tolerance.
        history: One :class:`FlightPass` per pass.
        foot_apex: Highest foot height over the flight [m].
        foot_apex_time: When it is reached [s].
        foot_min: Lowest foot height over the flight [m].
        foot_min_time: When it is reached [s].
        theta12_polynomial: Uncorrected knee quintic theta12^fl(t).
        theta23_polynomial: Uncorrected hip quintic theta23^fl(t).
        params: Robot parameters planned with.
    """

    objective: HopObjective
    takeoff_shape: Shape
    touchdown_shape: Shape
    takeoff_foot: tuple[float, float]
    foot_motion: FootMotion
    T_fl: float
    Ydot_G_to: float
    hop_height: float
    mu_G: float
    theta3dot_td: float
    K12: float
    K23: float
    t_star: float
    foot_target: float
    theta3_touchdown_real: float
    residual: float
    passes: int
    converged: bool
    history: tuple[FlightPass, ...]
    foot_apex: float
    foot_apex_time: float
    foot_min: float
    foot_min_time: float
    theta12_polynomial: QuinticPolynomial
    theta23_polynomial: QuinticPolynomial
    params: RobotParameters
    cog_takeoff: tuple[float, float]

    @classmethod
    def _assemble(cls, **fields: object) -> FlightPlan:
        """Build a plan from the planner's already validated numbers.

        Equivalent to ``FlightPlan(**fields)``; skips the dataclass ``__init__``, whose
        frozen per-field assignments cost more than the rest of a planning pass.
        """
        plan = object.__new__(cls)
        plan.__dict__.update(fields)
        return plan

    # -- trajectories --------------------------------------------------------------------
    #
    # The public methods check ``t`` once and call the unchecked evaluators below. Results on
    # the last time array seen are memoised per plan: the controller asks for the angles,
    # their derivatives, theta3 and the foot on one grid, and the foot needs the angles and
    # theta3 (a 24-node quadrature per time) again. Callers get copies of memoised arrays.
    # The evaluators also take one Python float (boundary states): the same arithmetic as on
    # an array of one time, without numpy's per-operation cost on 0-d arrays.

    def _memo(self, t: np.ndarray) -> dict[tuple[str, int], object]:
        """The memo of results on ``t`` (a checked float array), emptied when ``t`` changes."""
        key = (t.shape, t.tobytes())
        entry = self.__dict__.get("_evaluation_memo")
        if entry is None or entry[0] != key:
            entry = (key, {})
            self.__dict__["_evaluation_memo"] = entry
        return entry[1]

    def _corrected_angles(
        self, t: np.ndarray | float, derivatives: tuple[int, ...]
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Eqs. (20)-(21) at checked times ``t`` for each order in ``derivatives``, not memoised."""
        profiles = _correction_profiles(t, self.T_fl, self.t_star, derivatives)
        knee = self.theta12_polynomial._evaluate_orders(t, derivatives)
        hip = self.theta23_polynomial._evaluate_orders(t, derivatives)
        K12, K23 = self.K12, self.K23
        return [
            (x12 + K12 * f, x23 + K23 * f)  # type: ignore[misc]
            for x12, x23, f in zip(knee, hip, profiles, strict=True)
        ]

    def _angles_on(
        self, t: np.ndarray | float, memo: dict, derivative: int
    ) -> tuple[np.ndarray, np.ndarray]:
        key = ("angles", derivative)
        out = memo.get(key)
        if out is None:
            out = memo[key] = self._corrected_angles(t, (derivative,))[0]
        return out  # type: ignore[return-value]

    def _theta3_on(self, t: np.ndarray | float, memo: dict, derivative: int) -> Any:
        key = ("theta3", derivative)
        out: Any = memo.get(key)
        if out is not None:
            return out
        if derivative == 0 and not isinstance(t, np.ndarray) and t == 0.0:
            out = self.takeoff_shape.theta3  # the integral from 0 to 0 (take-off state)
        elif derivative == 0:
            one = not isinstance(t, np.ndarray)
            # one time (a boundary state): the nodes laid out as for an array of one time
            tq = (np.array([[t]]) if one else np.asarray(t)[..., None]) * _DENSE_NODES
            (z12, z23), (zd12, zd23) = self._corrected_angles(tq, (0, 1))
            rate = analytic.theta3_rate(self.params, self.mu_G, z12, z23, zd12, zd23)  # eq. (16)
            integral: Any = rate @ _DENSE_WEIGHTS
            out = self.takeoff_shape.theta3 + t * (integral[0] if one else integral)
        elif derivative == 1:
            z12, z23 = self._angles_on(t, memo, 0)
            zd12, zd23 = self._angles_on(t, memo, 1)
            out = analytic.theta3_rate(self.params, self.mu_G, z12, z23, zd12, zd23)  # eq. (16)
        elif derivative == 2:
            z12, z23 = self._angles_on(t, memo, 0)
            zd12, zd23 = self._angles_on(t, memo, 1)
            rate = self._theta3_on(t, memo, 1)
            zdd12, zdd23 = self._angles_on(t, memo, 2)
            a3, a23, a12 = analytic.momentum_coefficients(self.params, z12, z23)
            (g3a, g3b), (g23a, g23b), (g12a, g12b) = analytic.momentum_coefficient_gradients(
                self.params, z12, z23
            )
            a3dot = g3a * zd12 + g3b * zd23
            a23dot = g23a * zd12 + g23b * zd23
            a12dot = g12a * zd12 + g12b * zd23
            # d/dt of eq. (16) with mu_G constant (eq. 6)
            out = (a23 * zdd23 + a12 * zdd12 + a23dot * zd23 + a12dot * zd12 - a3dot * rate) / a3
        else:
            raise ValueError(f"derivative must be 0, 1 or 2, got {derivative}")
        memo[key] = out
        return out

    def _cog_on(self, t: np.ndarray | float, derivative: int) -> tuple[Any, Any]:
        g = self.params.gravity
        nu = self.objective.velocity
        if derivative == 0:
            return (
                self.cog_takeoff[0] + nu * t,
                self.cog_takeoff[1] + self.Ydot_G_to * t - 0.5 * g * t * t,
            )
        if not isinstance(t, np.ndarray) and derivative in (1, 2):
            return (nu, self.Ydot_G_to - g * t) if derivative == 1 else (0.0, -g)
        if derivative == 1:
            return np.full_like(t, nu), self.Ydot_G_to - g * t
        if derivative == 2:
            return np.zeros_like(t), np.full_like(t, -g)
        raise ValueError(f"derivative must be 0, 1 or 2, got {derivative}")

    def _foot_on(
        self, t: np.ndarray | float, memo: dict, derivative: int
    ) -> tuple[np.ndarray, np.ndarray]:
        key = ("foot", derivative)
        out = memo.get(key)
        if out is not None:
            return out  # type: ignore[return-value]
        z12, z23 = self._angles_on(t, memo, 0)
        th3 = self._theta3_on(t, memo, 0)
        gx, gy = self._cog_on(t, derivative)
        if derivative == 0:
            dx, dy = analytic.cog_offset(self.params, z12, z23, th3)
        else:
            zd12, zd23 = self._angles_on(t, memo, 1)
            th3d = self._theta3_on(t, memo, 1)
            if derivative == 1:
                dx, dy = analytic.cog_velocity(
                    self.params, z12, z23, th3, 0.0, 0.0, zd12, zd23, th3d
                )
            else:
                zdd12, zdd23 = self._angles_on(t, memo, 2)
                dx, dy = analytic.cog_acceleration(
                    self.params, z12, z23, th3, zd12, zd23, th3d, 0.0, 0.0, zdd12, zdd23,
                    self._theta3_on(t, memo, 2),
                )
        out = memo[key] = (gx - dx, gy - dy)
        return out

    def knee_hip_angles(
        self, t: float | np.ndarray, derivative: int = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Knee and hip: the corrected steer functions (zeta12, zeta23) of eqs. (20)-(21).

        Two joints, not the three (ankle, knee, hip) of a command: in flight the ankle
        angle theta1 follows from theta3 (:meth:`theta3`).

        Args:
            t: Time(s) in [0, T_fl] [s].
            derivative: 0, 1 or 2 [rad, rad/s, rad/s^2].
        """
        t = _as_time_array(t, self.T_fl)
        z12, z23 = self._angles_on(t, self._memo(t), derivative)
        return np.array(z12), np.array(z23)

    def joint_angles(
        self, t: float | np.ndarray, derivative: int = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Deprecated alias of :meth:`knee_hip_angles` (one release): (knee, hip) only."""
        warnings.warn(
            "FlightPlan.joint_angles is deprecated: use knee_hip_angles (it returns "
            "(knee, hip), not the (ankle, knee, hip) of a command)",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.knee_hip_angles(t, derivative)

    def theta3(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Body angle theta3 along the plan, eqs. (16)-(17), or its first two derivatives.

        The angle integrates eq. (16) from 0 to each t with a 24-node Gauss-Legendre rule
        (about 1e-13 rad on section 4.1-like flights); the rate is eq. (16) itself and the
        acceleration its exact time derivative.

        Args:
            t: Time(s) in [0, T_fl] [s].
            derivative: 0, 1 or 2 [rad, rad/s, rad/s^2].
        """
        t = _as_time_array(t, self.T_fl)
        out = self._theta3_on(t, self._memo(t), derivative)
        if derivative == 0 and not isinstance(out, np.ndarray):
            return out  # a numpy scalar for one time given as a number
        return np.array(out)

    def sample(self, times: np.ndarray) -> FlightSamples:
        """Everything a tracking controller needs on an ascending grid, in one pass.

        The angles and their first two derivatives (eqs. 20-21), theta3 and its two
        derivatives (eqs. 16-17) and the foot acceleration. theta3 is integrated piece by
        piece between consecutive grid times (a 4-node Gauss-Legendre rule per piece,
        summed), which on a grid of millisecond steps agrees with :meth:`theta3` to
        round-off (~1e-13 rad) at a sixth of its cost.

        Args:
            times: Ascending times in [0, T_fl] [s], shape (n,).
        """
        t = _as_time_array(times, self.T_fl)
        if t.ndim != 1 or (t.size > 1 and not np.all(np.diff(t) >= 0.0)):
            raise ConfigurationError("FlightPlan.sample needs a 1-D ascending array of times")
        starts = np.concatenate(([0.0], t[:-1]))
        widths = t - starts
        nodes = starts[:, None] + widths[:, None] * _PIECE_NODES
        (z12, z23), (zd12, zd23) = self._corrected_angles(nodes, (0, 1))
        rate = analytic.theta3_rate(self.params, self.mu_G, z12, z23, zd12, zd23)  # eq. (16)
        theta3 = self.takeoff_shape.theta3 + np.cumsum(widths * (rate @ _PIECE_WEIGHTS))
        memo: dict = {("theta3", 0): theta3}
        angles = [self._angles_on(t, memo, d) for d in (0, 1, 2)]
        rates3 = [theta3, self._theta3_on(t, memo, 1), self._theta3_on(t, memo, 2)]
        foot_acc = self._foot_on(t, memo, 2)
        return FlightSamples(
            t,
            tuple(np.stack((a[0], a[1], th)) for a, th in zip(angles, rates3, strict=True)),
            (np.asarray(foot_acc[0]), np.asarray(foot_acc[1])),
        )

    def cog(self, t: float | np.ndarray, derivative: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Global COG (X_G, Y_G) on its parabola, eqs. (10)-(11), or its derivatives (7)-(8)."""
        return self._cog_on(_as_time_array(t, self.T_fl), derivative)

    def foot(self, t: float | np.ndarray, derivative: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Foot point F (X_F, Y_F) along the plan (G minus eqs. (1)-(2)), or its derivatives."""
        t = _as_time_array(t, self.T_fl)
        x, y = self._foot_on(t, self._memo(t), derivative)
        return np.array(x), np.array(y)

    # -- boundary states -----------------------------------------------------------------

    def _boundary(self, time: float) -> FlightBoundary:
        # The evaluators on a Python float: the same arithmetic as on an array of one time,
        # without numpy's per-operation overhead (except for the 24 quadrature nodes).
        t = float(time)
        memo: dict = {}  # private: leaves the memo of the caller's grid in place

        def pair(xy: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
            return float(xy[0]), float(xy[1])

        (p12, p23), (v12, v23), (a12, a23) = (
            pair(self._angles_on(t, memo, d)) for d in (0, 1, 2)
        )
        th3 = [float(self._theta3_on(t, memo, d)) for d in (0, 1, 2)]
        return FlightBoundary(
            time=time,
            theta12=BoundaryState(p12, v12, a12),
            theta23=BoundaryState(p23, v23, a23),
            theta3=BoundaryState(th3[0], th3[1], th3[2]),
            foot_position=pair(self._foot_on(t, memo, 0)),
            foot_velocity=pair(self._foot_on(t, memo, 1)),
            foot_acceleration=pair(self._foot_on(t, memo, 2)),
            cog_position=pair(self._cog_on(t, 0)),
            cog_velocity=pair(self._cog_on(t, 1)),
        )

    @cached_property
    def takeoff(self) -> FlightBoundary:
        """The planned state at take-off (t = 0)."""
        return self._boundary(0.0)

    @cached_property
    def touchdown(self) -> FlightBoundary:
        """The planned state at touch-down (t = T_fl), with the real (integrated) theta3."""
        return self._boundary(self.T_fl)

    @staticmethod
    def _q_v_a(b: FlightBoundary) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q = paper_to_q(
            b.theta12.position, b.theta23.position, b.theta3.position, *b.foot_position
        )
        v = paper_to_v(
            q, *b.foot_velocity, b.theta12.velocity, b.theta23.velocity, b.theta3.velocity
        )
        a = paper_to_a(
            q, v, *b.foot_acceleration,
            b.theta12.acceleration, b.theta23.acceleration, b.theta3.acceleration,
        )
        return q, v, a

    def takeoff_state_q_v_a(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio (q, v, a) at take-off: foot fixed (zero velocity and acceleration)."""
        return self._q_v_a(self.takeoff)

    def touchdown_state_q_v_a(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio (q, v, a) just before touch-down, as the plan reaches it."""
        return self._q_v_a(self.touchdown)

    def summary(self) -> str:
        """A readable table of the plan's main numbers."""
        d = math.degrees
        rows = [
            ("T_fl", f"{self.T_fl:.6f}", "s", "eq. (12)"),
            ("Ydot_G_to", f"{self.Ydot_G_to:.6f}", "m/s", "eq. (13)"),
            ("hop_height", f"{self.hop_height:.6f}", "m", "eq. (14)"),
            ("mu_G", f"{self.mu_G:.6f}", "kg m^2/s", "eq. (9)"),
            ("theta3dot_td", f"{self.theta3dot_td:.6f}", "rad/s", "eq. (15) + updates"),
            ("K12", f"{d(self.K12):.3f}", "deg", "eqs. (26)-(27)"),
            ("K23", f"{d(self.K23):.3f}", "deg", "eqs. (26)-(27)"),
            ("t_star", f"{self.t_star:.6f}", "s", "clearance time"),
            ("theta3_td real", f"{d(self.theta3_touchdown_real):.6f}", "deg", "eq. (17)"),
            ("residual", f"{self.residual:.3e}", "rad", f"{self.passes} passes"),
            ("foot_apex", f"{self.foot_apex:.6f}", "m", f"at t = {self.foot_apex_time:.4f} s"),
            ("foot_min", f"{self.foot_min:.6f}", "m", f"at t = {self.foot_min_time:.4f} s"),
        ]
        width = max(len(r[0]) for r in rows)
        return "\n".join(f"{n:<{width}}  {v:>14} {u:<9} {c}" for n, v, u, c in rows)


# ---------------------------------------------------------------------------------------------
# The planner


@dataclass(frozen=True)
class JointLimits:
    """Position limits of the two flight joints [rad] (from the URDF)."""

    knee: tuple[float, float]
    hip: tuple[float, float]

    @classmethod
    def from_robot(cls, robot: Robot) -> JointLimits:
        """Read the limits of joints ``knee`` and ``hip`` from the Pinocchio model."""
        model = robot.model
        out = []
        for joint in ("knee", "hip"):
            iq = model.joints[model.getJointId(joint)].idx_q
            out.append((float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])))
        return cls(knee=out[0], hip=out[1])


def _invert3(
    m11: float, m12: float, m13: float,
    m21: float, m22: float, m23: float,
    m31: float, m32: float, m33: float,
) -> tuple[float, ...] | None:
    """Inverse of a 3 x 3 matrix (row-major tuple) by cofactors; None if near singular."""
    c11 = m22 * m33 - m23 * m32
    c12 = m23 * m31 - m21 * m33
    c13 = m21 * m32 - m22 * m31
    det = m11 * c11 + m12 * c12 + m13 * c13
    scale = (abs(m11) + abs(m12) + abs(m13)) * (abs(m21) + abs(m22) + abs(m23)) * (
        abs(m31) + abs(m32) + abs(m33)
    )
    if not abs(det) > 1e-10 * scale:
        return None
    inv = 1.0 / det
    return (
        c11 * inv, (m13 * m32 - m12 * m33) * inv, (m12 * m23 - m13 * m22) * inv,
        c12 * inv, (m11 * m33 - m13 * m31) * inv, (m13 * m21 - m11 * m23) * inv,
        c13 * inv, (m12 * m31 - m11 * m32) * inv, (m11 * m22 - m12 * m21) * inv,
    )


class FlightPlanner:
    """Plans flights for one robot; constants are computed once and reused across plans.

    Args:
        robot_or_params: A loaded :class:`Robot` (joint limits are then checked against the
            URDF) or bare :class:`RobotParameters` (no joint-limit check).
    """

    def __init__(self, robot_or_params: Robot | RobotParameters) -> None:
        if isinstance(robot_or_params, Robot):
            params = robot_or_params.params
            self.limits: JointLimits | None = JointLimits.from_robot(robot_or_params)
        elif isinstance(robot_or_params, RobotParameters):
            params = robot_or_params
            self.limits = None
        else:
            raise ConfigurationError(
                "plan_flight needs a Robot or RobotParameters, "
                f"got {type(robot_or_params).__name__}"
            )
        self.params = params
        k = analytic.momentum_constants(params)
        self._levers = np.array([params.cog_lever_a, params.cog_lever_b, params.cog_lever_c])
        self._default_motion = FootMotion(-1.0, 0.0, 0.0, -2.0 * params.gravity)
        self._constants = (
            params.gravity, params.cog_lever_a, params.cog_lever_b, params.cog_lever_c,
            k.d1, k.d2, k.d3, k.e12, k.e13, k.e23,
        )

    def plan(
        self,
        objective: HopObjective,
        takeoff: Shape,
        touchdown: Shape,
        foot_motion: FootMotion | KickFactors | None = None,
        clearance: Clearance | None = None,
        settings: FlightSettings | None = None,
        takeoff_foot: tuple[float, float] = (0.0, 0.0),
        theta3dot_td_guess: float | None = None,
    ) -> FlightPlan:
        """Plan one flight; see :func:`plan_flight`."""
        if not isinstance(objective, HopObjective):
            raise ConfigurationError(f"objective must be a HopObjective, got {objective!r}")
        if not isinstance(takeoff, Shape) or not isinstance(touchdown, Shape):
            raise ConfigurationError("takeoff and touchdown must be Shape instances")
        clearance = _DEFAULT_CLEARANCE if clearance is None else clearance
        settings = _DEFAULT_SETTINGS if settings is None else settings
        if not isinstance(clearance, Clearance) or not isinstance(settings, FlightSettings):
            raise ConfigurationError(
                "clearance must be a Clearance and settings a FlightSettings (or None)"
            )
        try:
            x0, y0 = (float(v) for v in takeoff_foot)
        except (TypeError, ValueError):
            raise ConfigurationError(
                f"takeoff_foot must be two numbers (x0, y0) [m], got {takeoff_foot!r}"
            ) from None
        if not (math.isfinite(x0) and math.isfinite(y0)):
            raise ConfigurationError(f"takeoff_foot must be finite, got {takeoff_foot!r}")
        self._check_shape("take-off", takeoff)
        self._check_shape("touch-down", touchdown)

        g, a, b, c, d1, d2, d3, e12, e13, e23 = self._constants
        cos, sin = math.cos, math.sin
        nu = objective.velocity
        lam, delta = objective.step_length, objective.step_height

        # Shapes: absolute angles theta1 = theta3 - theta23 - theta12, theta2 = theta3 - theta23
        p12o, p23o, p3o = takeoff.theta12, takeoff.theta23, takeoff.theta3
        p12d, p23d, p3d = touchdown.theta12, touchdown.theta23, touchdown.theta3
        if p12o * p12d <= 0.0:
            raise InfeasibleHopError(
                f"unreachable configuration: the knee must bend the same way at take-off "
                f"({math.degrees(p12o):.2f} deg) and touch-down ({math.degrees(p12d):.2f} deg), "
                "and not be straight"
            )
        knee_sign = 1.0 if p12o > 0.0 else -1.0
        t1o, t2o = p3o - p23o - p12o, p3o - p23o
        t1d, t2d = p3d - p23d - p12d, p3d - p23d
        s1o, c1o, s2o, c2o, s3o, c3o = sin(t1o), cos(t1o), sin(t2o), cos(t2o), sin(p3o), cos(p3o)
        s1d, c1d, s2d, c2d, s3d, c3d = sin(t1d), cos(t1d), sin(t2d), cos(t2d), sin(p3d), cos(p3d)

        # eqs. (1)-(2): G at take-off and touch-down
        xg_o = x0 + a * c1o + b * c2o + c * c3o
        yg_o = y0 + a * s1o + b * s2o + c * s3o
        xf_d, yf_d = x0 + lam, y0 + delta
        xg_d = xf_d + a * c1d + b * c2d + c * c3d
        yg_d = yf_d + a * s1d + b * s2d + c * s3d
        if xg_d <= xg_o:
            raise InfeasibleHopError(
                f"the touch-down COG (X_G = {xg_d:.4f} m) is not ahead of the take-off COG "
                f"(X_G = {xg_o:.4f} m): with nu > 0 the flight time (12) would be "
                f"non-positive; lengthen the step or change the shapes"
            )
        T = (xg_d - xg_o) / nu  # eq. (12)
        yd_o = (yg_d - yg_o) / T + 0.5 * g * T  # eq. (13)
        yd_d = yd_o - g * T  # eq. (8) at touch-down
        hop_height = yd_o * yd_o / (2.0 * g) if yd_o > 0.0 else 0.0  # eq. (14)

        # touch-down foot motion (section 3.2.3 kick)
        if foot_motion is None:
            motion = self._default_motion
            xdf, ydf, xddf, yddf = motion.xdot, motion.ydot, motion.xddot, motion.yddot
        elif isinstance(foot_motion, KickFactors):
            motion = FootMotion.from_kick_factors(
                foot_motion.k1, foot_motion.k2, foot_motion.k3, foot_motion.k4,
                (nu, yd_d), (0.0, -g),
            )
            xdf, ydf, xddf, yddf = motion.xdot, motion.ydot, motion.xddot, motion.yddot
        elif isinstance(foot_motion, FootMotion):
            motion = foot_motion
            xdf, ydf, xddf, yddf = motion.xdot, motion.ydot, motion.xddot, motion.yddot
        else:
            raise ConfigurationError(
                f"foot_motion must be FootMotion, KickFactors or None, got {foot_motion!r}"
            )

        # clearance time t*
        mode = clearance.time
        if mode is None or mode == "midpoint":
            prof = _HALF_PROFILE
        elif mode == "apex":
            s_apex = yd_o / (g * T)  # eq. (19)
            if not 0.0 < s_apex < 1.0:
                raise InfeasibleHopError(
                    f"clearance at the COG apex (eq. 19): t* = {s_apex * T:.4f} s is outside "
                    f"the flight (0, {T:.4f}) s; use t* = T_fl/2"
                )
            prof = _profile(s_apex)
        else:
            prof = _HALF_PROFILE if mode == 0.5 else _fraction_profile(float(mode))
        s_star = prof.s_star
        t_star = s_star * T
        y_target = y0 + clearance.foot_height
        # right-hand side of eq. (23): the COG height at t* (eq. 11)
        yg_star = yg_o + yd_o * t_star - 0.5 * g * t_star * t_star

        # Momentum coefficients in absolute rates: mu = m1 u1 + m2 u2 + m3 u3 (u = thetadot_i)
        # with m1 = A12, m2 = A23 - A12, m3 = A3 - A23 (eq. 3 corrected).
        c12o, c23o, c123o = cos(p12o), cos(p23o), cos(p12o + p23o)
        s12o, s23o, s123o = sin(p12o), sin(p23o), sin(p12o + p23o)
        m1o = d1 + e12 * c12o + e13 * c123o
        m2o = d2 + e12 * c12o + e23 * c23o
        m3o = d3 + e23 * c23o + e13 * c123o
        c12d, c23d, c123d = cos(p12d), cos(p23d), cos(p12d + p23d)
        s12d, s23d, s123d = sin(p12d), sin(p23d), sin(p12d + p23d)
        m1d = d1 + e12 * c12d + e13 * c123d
        m2d = d2 + e12 * c12d + e23 * c23d
        m3d = d3 + e23 * c23d + e13 * c123d

        # Rows of eqs. (7)-(9) (and (4)-(6)) in absolute rates: (-l s), (l c), (m)
        inv_o = _invert3(
            -a * s1o, -b * s2o, -c * s3o, a * c1o, b * c2o, c * c3o, m1o, m2o, m3o
        )
        inv_d = _invert3(
            -a * s1d, -b * s2d, -c * s3d, a * c1d, b * c2d, c * c3d, m1d, m2d, m3d
        )
        if inv_o is None or inv_d is None:
            which = "take-off" if inv_o is None else "touch-down"
            raise InfeasibleHopError(
                f"unreachable configuration: at {which} the COG velocity and the angular "
                "momentum do not determine the joint rates (eqs. (7)-(9) are singular)"
            )
        io11, io12, io13, io21, io22, io23, io31, io32, io33 = inv_o
        id11, id12, id13, id21, id22, id23, id31, id32, id33 = inv_d
        # take-off rates, eqs. (7)-(9) at t = 0 with a zero foot velocity: u = base + mu * col
        bo1 = io11 * nu + io12 * yd_o
        bo2 = io21 * nu + io22 * yd_o
        bo3 = io31 * nu + io32 * yd_o
        # touch-down rates, eqs. (7)-(8) at T for u1, u2 given u3 = theta3dot_td: affine in it
        det_d = a * b * sin(p12d)  # = a b sin(theta12^td), zero for a straight knee
        if abs(det_d) < 1e-9 * a * b:
            raise InfeasibleHopError(
                "unreachable configuration: with the knee straight or folded flat at touch-down "
                f"(theta12 = {math.degrees(p12d):.2f} deg) eqs. (7)-(8) do not fix the leg rates"
            )
        rx, ry = nu - xdf, yd_d - ydf
        u1d0 = b * (c2d * rx + s2d * ry) / det_d
        u1dw = b * c * sin(p3d - t2d) / det_d
        u2d0 = -a * (c1d * rx + s1d * ry) / det_d
        u2dw = -a * c * sin(p3d - t1d) / det_d
        mud0 = m1d * u1d0 + m2d * u2d0  # eq. (9) at touch-down
        mudw = m1d * u1dw + m2d * u2dw + m3d
        # velocity-independent parts of the acceleration right-hand sides
        k2o0 = -g
        k1d0, k2d0 = -xddf, -g - yddf
        ac1o, bc2o, cc3o, as1o, bs2o, cs3o = a * c1o, b * c2o, c * c3o, a * s1o, b * s2o, c * s3o
        ac1d, bc2d, cc3d, as1d, bs2d, cs3d = a * c1d, b * c2d, c * c3d, a * s1d, b * s2d, c * s3d
        e12s12o, e23s23o, e13s123o = e12 * s12o, e23 * s23o, e13 * s123o
        e12s12d, e23s23d, e13s123d = e12 * s12d, e23 * s23d, e13 * s123d

        D3 = d1 + d2 + d3
        D23 = d1 + d2
        evaluation = prof.evaluation
        n_eval = evaluation.shape[1] // 2
        corrected = prof.corrected
        w_star = prof.w_star
        n_nodes = QUADRATURE_NODES
        n2 = 2 * n_nodes
        n3 = n2 + STAR_NODES
        n4 = n3 + STAR_NODES
        star_weights = prof.star_weights
        previous = settings.zeta3_star == "previous"
        limit = settings.pass_limit
        tol = settings.tolerance
        use_secant = settings.update == "secant"
        T2 = T * T

        w = (p3d - p3o) / T  # eq. (15)
        if theta3dot_td_guess is not None:
            if not math.isfinite(theta3dot_td_guess):
                raise ConfigurationError(
                    f"theta3dot_td_guess must be finite, got {theta3dot_td_guess!r}"
                )
            w = float(theta3dot_td_guess)
        history: list[FlightPass] = []
        w_prev = r_prev = 0.0
        zeta3_prev = zeta3d_prev = 0.0
        n_pass = 0
        while True:
            n_pass += 1
            # eqs. (7)-(9) at touch-down: theta12dot, theta23dot, mu_G from theta3dot_td = w
            u1d = u1d0 + u1dw * w
            u2d = u2d0 + u2dw * w
            mu = mud0 + mudw * w
            # eqs. (7)-(9) at take-off: theta12dot, theta23dot, theta3dot
            u1o = bo1 + io13 * mu
            u2o = bo2 + io23 * mu
            u3o = bo3 + io33 * mu
            r12o, r23o = u2o - u1o, u3o - u2o
            r12d, r23d = u2d - u1d, w - u2d
            # eqs. (4)-(6) at take-off (foot acceleration zero): the accelerations
            sq1, sq2, sq3 = u1o * u1o, u2o * u2o, u3o * u3o
            k1 = ac1o * sq1 + bc2o * sq2 + cc3o * sq3
            k2 = k2o0 + as1o * sq1 + bs2o * sq2 + cs3o * sq3
            h12, h23, h13 = e12s12o * r12o, e23s23o * r23o, e13s123o * (r12o + r23o)
            k3 = (h12 + h13) * u1o + (h12 + h23) * u2o + (h23 + h13) * u3o  # -sum mdot_i u_i
            eo1 = io11 * k1 + io12 * k2 + io13 * k3
            eo2 = io21 * k1 + io22 * k2 + io23 * k3
            eo3 = io31 * k1 + io32 * k2 + io33 * k3
            # eqs. (4)-(6) at touch-down with the chosen foot acceleration
            sq1, sq2, sq3 = u1d * u1d, u2d * u2d, w * w
            k1 = k1d0 + ac1d * sq1 + bc2d * sq2 + cc3d * sq3
            k2 = k2d0 + as1d * sq1 + bs2d * sq2 + cs3d * sq3
            h12, h23, h13 = e12s12d * r12d, e23s23d * r23d, e13s123d * (r12d + r23d)
            k3 = (h12 + h13) * u1d + (h12 + h23) * u2d + (h23 + h13) * w
            ed1 = id11 * k1 + id12 * k2 + id13 * k3
            ed2 = id21 * k1 + id22 * k2 + id23 * k3
            ed3 = id31 * k1 + id32 * k2 + id33 * k3
            # quintic steer functions theta12^fl(t), theta23^fl(t), in s = t / T
            # (closed form as in QuinticPolynomial.from_boundary)
            a1, a2 = r12o * T, 0.5 * (eo2 - eo1) * T2
            q0 = p12d - (p12o + a1 + a2)
            q1 = r12d * T - (a1 + 2.0 * a2)
            q2 = (ed2 - ed1) * T2 - 2.0 * a2
            a3 = 10.0 * q0 - 4.0 * q1 + 0.5 * q2
            a4 = -15.0 * q0 + 7.0 * q1 - q2
            a5 = 6.0 * q0 - 3.0 * q1 + 0.5 * q2
            b1, b2 = r23o * T, 0.5 * (eo3 - eo2) * T2
            q0 = p23d - (p23o + b1 + b2)
            q1 = r23d * T - (b1 + 2.0 * b2)
            q2 = (ed3 - ed2) * T2 - 2.0 * b2
            b3 = 10.0 * q0 - 4.0 * q1 + 0.5 * q2
            b4 = -15.0 * q0 + 7.0 * q1 - q2
            b5 = 6.0 * q0 - 3.0 * q1 + 0.5 * q2
            # the uncorrected plan at the nodes and at t*; rates per unit s = t / T
            both = (np.array((p12o, a1, a2, a3, a4, a5, p23o, b1, b2, b3, b4, b5)) @ evaluation
                    ).tolist()
            row12, row23 = both[:n_eval], both[n_eval:]
            x12s, x23s, v12s, v23s = row12[-2], row23[-2], row12[-1], row23[-1]
            x12n, v12n = row12[:n_nodes], row12[n_nodes:n2]
            x23n, v23n = row23[:n_nodes], row23[n_nodes:n2]
            muT = mu * T
            if not previous or n_pass == 1:
                # eq. (16) along the uncorrected plan up to t*: theta3* (the paper's zeta3*),
                # in normalised time: dtheta3/ds = (mu T + A23 dtheta23/ds + A12 dtheta12/ds) / A3
                acc = 0.0
                for x12, x23, v12, v23, ws in zip(
                    row12[n2:n3], row23[n2:n3], row12[n3:n4], row23[n3:n4], star_weights,
                    strict=True,
                ):
                    # A12 = d1 + pp + rr, A23 = D23 + ss + pp, A3 = D3 + 2 ss (eq. 3)
                    pp = e12 * cos(x12)
                    rr = e13 * cos(x12 + x23)
                    ss = pp + e23 * cos(x23) + rr
                    acc += ws * (muT + (D23 + ss + pp) * v23 + (d1 + pp + rr) * v12) / (
                        D3 + ss + ss
                    )
                zeta3 = p3o + acc
                pp, rr = e12 * cos(x12s), e13 * cos(x12s + x23s)
                ss = pp + e23 * cos(x23s) + rr
                zeta3d = (muT + (D23 + ss + pp) * v23s + (d1 + pp + rr) * v12s) / (
                    (D3 + ss + ss) * T
                )  # eq. (16) at t*
            else:
                zeta3, zeta3d = zeta3_prev, zeta3d_prev
            # foot pull-up, eqs. (22)-(27) with Ydot_F* = 0 and c cos(zeta3*) zeta3dot* ~ 0
            K12, K23 = pullup_gains(
                a, b,
                yg_star - c * sin(zeta3) - y_target,  # C1
                a * (zeta3d - (v12s + v23s) / T),  # B1
                b * (zeta3d - v23s / T),  # B2
                zeta3, x12s, x23s, knee_sign,
            )

            # eq. (17) along the corrected trajectories zeta12, zeta23 (eqs. 20-21)
            integrand: list[float] = []
            keep = integrand.append
            acc = 0.0
            for x12, x23, v12, v23, (wi, fi, fdi) in zip(
                x12n, x23n, v12n, v23n, corrected, strict=True
            ):
                z12 = x12 + K12 * fi
                z23 = x23 + K23 * fi
                pp = e12 * cos(z12)
                rr = e13 * cos(z12 + z23)
                ss = pp + e23 * cos(z23) + rr
                gi = (
                    muT + (D23 + ss + pp) * (v23 + K23 * fdi) + (d1 + pp + rr) * (v12 + K12 * fdi)
                ) / (D3 + ss + ss)
                keep(gi)
                acc += wi * gi
            theta3_real = p3o + acc  # eq. (17)
            residual = theta3_real - p3d
            if not math.isfinite(residual):
                raise InfeasibleHopError(
                    f"pass {n_pass}: the integrated body angle is not finite "
                    f"(theta3dot_td = {w!r} rad/s)"
                )
            history.append(FlightPass(w, residual, mu))
            if abs(residual) < tol or n_pass >= limit:
                break
            if previous:
                # the corrected plan at t* (f = 1, df/dt = 0 there) for the next pass
                zeta3_prev = p3o + math.fsum(
                    x * y for x, y in zip(w_star, integrand, strict=True)
                )
                z12, z23 = x12s + K12, x23s + K23
                pp, rr = e12 * cos(z12), e13 * cos(z12 + z23)
                ss = pp + e23 * cos(z23) + rr
                zeta3d_prev = (muT + (D23 + ss + pp) * v23s + (d1 + pp + rr) * v12s) / (
                    (D3 + ss + ss) * T
                )
            # next theta3dot_td
            if use_secant and n_pass > 1 and residual != r_prev:
                w_next = w - residual * (w - w_prev) / (residual - r_prev)
            else:
                w_next = w - residual / T  # the paper's update
            w_prev, r_prev = w, residual
            w = w_next
        converged = abs(residual) < tol
        if use_secant and not converged:
            raise InfeasibleHopError(
                f"the theta3dot_td iteration did not converge in {limit} passes "
                f"(|theta3_real - theta3_td| = {abs(residual):.3g} rad > {tol:g} rad)"
            )
        cq12 = (p12o, a1, a2, a3, a4, a5)
        cq23 = (p23o, b1, b2, b3, b4, b5)

        # The final plan on the check grid: foot height, knee sign, joint limits.
        m = CHECK_POINTS
        numbers_in = [*cq12, *cq23, K12, K23, *integrand, p3o, yg_o, yd_o * T, 0.5 * g * T2]
        rows = prof.check @ np.array(numbers_in)
        sines = np.sin(rows[: 3 * m])  # of theta1, theta2, theta3
        sines.shape = (3, m)
        grid = rows[3 * m:]  # Y_G, zeta12, zeta23
        grid.shape = (3, m)
        grid[0] -= self._levers @ sines  # the foot height Y_G - (eq. 2 offset)
        lows = grid.argmin(1).tolist()
        highs = grid.argmax(1).tolist()
        y_foot = grid[0].tolist()
        foot_min_time, foot_min = _refine_extremum(T, y_foot, lows[0])
        foot_apex_time, foot_apex = _refine_extremum(T, y_foot, highs[0])
        ground = y0 if y0 < yf_d else yf_d
        if foot_min < ground - settings.ground_tolerance:
            raise InfeasibleHopError(
                f"the planned foot goes {ground - foot_min:.4g} m below the ground "
                f"(foot height {foot_min:.4f} m at t = {foot_min_time:.4f} s, ground at "
                f"{ground:.4f} m, tolerance {settings.ground_tolerance:g} m)"
            )
        z12min, z23min = grid.item(1, lows[1]), grid.item(2, lows[2])
        z12max, z23max = grid.item(1, highs[1]), grid.item(2, highs[2])
        if (z12min if knee_sign > 0.0 else -z12max) <= 0.0:
            raise InfeasibleHopError(
                "the corrected knee trajectory passes through the straight leg during flight "
                f"(zeta12 spans [{math.degrees(z12min):.2f}, {math.degrees(z12max):.2f}] deg)"
            )
        limits = self.limits
        if limits is not None and (
            z12min < limits.knee[0] or z12max > limits.knee[1]
            or z23min < limits.hip[0] or z23max > limits.hip[1]
        ):
            for name, zmin, zmax, (lo, hi) in (
                ("knee", z12min, z12max, limits.knee),
                ("hip", z23min, z23max, limits.hip),
            ):
                if zmin < lo or zmax > hi:
                    raise InfeasibleHopError(
                        f"unreachable trajectory: the {name} angle spans "
                        f"[{math.degrees(zmin):.2f}, {math.degrees(zmax):.2f}] deg in flight, "
                        f"outside its URDF limits [{math.degrees(lo):.2f}, "
                        f"{math.degrees(hi):.2f}] deg"
                    )

        return FlightPlan._assemble(
            objective=objective,
            takeoff_shape=takeoff,
            touchdown_shape=touchdown,
            takeoff_foot=(x0, y0),
            foot_motion=motion,
            T_fl=T,
            Ydot_G_to=yd_o,
            hop_height=hop_height,
            mu_G=mu,
            theta3dot_td=w,
            K12=K12,
            K23=K23,
            t_star=t_star,
            foot_target=y_target,
            theta3_touchdown_real=theta3_real,
            residual=residual,
            passes=n_pass,
            converged=converged,
            history=tuple(history),
            foot_apex=foot_apex,
            foot_apex_time=foot_apex_time,
            foot_min=foot_min,
            foot_min_time=foot_min_time,
            theta12_polynomial=QuinticPolynomial(T, cq12),
            theta23_polynomial=QuinticPolynomial(T, cq23),
            params=self.params,
            cog_takeoff=(xg_o, yg_o),
        )

    def _check_shape(self, which: str, shape: Shape) -> None:
        limits = self.limits
        if limits is None or (
            limits.knee[0] <= shape.theta12 <= limits.knee[1]
            and limits.hip[0] <= shape.theta23 <= limits.hip[1]
        ):
            return
        for name, value, (lo, hi) in (
            ("knee angle theta12", shape.theta12, limits.knee),
            ("hip angle theta23", shape.theta23, limits.hip),
        ):
            if not lo <= value <= hi:
                raise InfeasibleHopError(
                    f"unreachable configuration: the {which} {name} = {math.degrees(value):.2f} "
                    f"deg is outside its URDF limits [{math.degrees(lo):.2f}, "
                    f"{math.degrees(hi):.2f}] deg"
                )


_CHECK_S_LIST = _CHECK_S.tolist()


def _refine_extremum(duration: float, y: list[float], i: int) -> tuple[float, float]:
    """(time, value) of the extremum of y (on the check grid) near index i.

    A parabola through the three grid points around i; an extremum at either end of the
    flight is the end value.
    """
    if i == 0 or i == len(y) - 1:
        return _CHECK_S_LIST[i] * duration, y[i]
    s = _CHECK_S_LIST
    h1, h2 = (s[i] - s[i - 1]) * duration, (s[i + 1] - s[i]) * duration
    d1 = (y[i] - y[i - 1]) / h1
    d2 = (y[i + 1] - y[i]) / h2
    curv = (d2 - d1) / (h1 + h2)
    if curv == 0.0:
        return s[i] * duration, y[i]
    slope = d1 + curv * h1
    tau = max(-h1, min(h2, -slope / (2.0 * curv)))
    return s[i] * duration + tau, y[i] + slope * tau + curv * tau * tau


_DEFAULT_CLEARANCE = Clearance()
_DEFAULT_SETTINGS = FlightSettings()
_PLANNERS: dict[int, tuple[object, FlightPlanner]] = {}


def planner_for(robot_or_params: Robot | RobotParameters) -> FlightPlanner:
    """A cached :class:`FlightPlanner` for this robot (or parameter set) object."""
    entry = _PLANNERS.get(id(robot_or_params))
    if entry is not None and entry[0] is robot_or_params:
        return entry[1]
    planner = FlightPlanner(robot_or_params)
    if len(_PLANNERS) > 64:
        _PLANNERS.clear()
    _PLANNERS[id(robot_or_params)] = (robot_or_params, planner)
    return planner


def plan_flight(
    robot_or_params: Robot | RobotParameters,
    objective: HopObjective,
    takeoff: Shape,
    touchdown: Shape,
    foot_motion: FootMotion | KickFactors | None = None,
    clearance: Clearance | None = None,
    settings: FlightSettings | None = None,
    takeoff_foot: tuple[float, float] = (0.0, 0.0),
    theta3dot_td_guess: float | None = None,
) -> FlightPlan:
    """Plan one flight phase (section 3.2.3).

    Args:
        robot_or_params: The robot (joint limits checked against its URDF) or its parameters.
        objective: Velocity, step length and stepping height of the hop.
        takeoff: Shape at take-off (theta12, theta23, theta3) [rad].
        touchdown: Desired shape at touch-down [rad].
        foot_motion: Foot velocity and acceleration at touch-down (world frame), or kick
            factors relative to the COG's; ``None``: section 4.1's (-1 m/s, 0, 0, -2 g).
        clearance: Foot pull-up target; ``None``: 0.05 m above the take-off foot at T_fl / 2.
        settings: Iteration settings; ``None``: secant update to 1e-6 rad.
        takeoff_foot: Foot position (x0, y0) at take-off [m].
        theta3dot_td_guess: Touch-down body rate of the first pass [rad/s]; ``None``: the
            paper's estimate (15). With ``max_passes=1`` it plans for exactly this rate.

    Returns:
        The flight plan.

    Raises:
        InfeasibleHopError: The touch-down COG is not ahead of the take-off COG, a shape or
            the planned trajectory leaves the joint limits or straightens the knee, the
            pull-up has no (knee-preserving) real solution, the secant iteration does not
            converge, or the planned foot goes below the ground by more than the tolerance.
        ConfigurationError: An input has the wrong type or a non-finite value.
    """
    return planner_for(robot_or_params).plan(
        objective, takeoff, touchdown, foot_motion, clearance, settings, takeoff_foot,
        theta3dot_td_guess,
    )


#: Section 4.1's objectives and shapes.
PAPER_OBJECTIVE = HopObjective(velocity=1.0, step_length=0.4, step_height=0.0)
PAPER_TAKEOFF = Shape.from_degrees(42.0, -9.5, 90.0)
PAPER_TOUCHDOWN = Shape.from_degrees(44.0, -42.5, 80.0)
