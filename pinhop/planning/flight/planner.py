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
With the kernels library built, the passes and the check of a plan run in one compiled call
(:mod:`~pinhop.planning.flight.compiled_passes`, equal to these Python functions to
round-off).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.model import analytic
from pinhop.model.coordinates import Shape
from pinhop.model.robot import Robot, RobotParameters
from pinhop.planning.flight.compiled_passes import load_compiled_passes
from pinhop.planning.flight.flight_plan import FlightPlan
from pinhop.planning.flight.grids import (
    CHECK_POINTS,
    HALF_PROFILE,
    ClearanceProfile,
    clearance_profile,
    fraction_profile,
    refine_extremum,
)
from pinhop.planning.flight.inputs import (
    Clearance,
    ClearanceTime,
    FlightSettings,
    FootMotion,
    HopObjective,
    KickFactors,
)
from pinhop.planning.flight.joint_limits import JointLimits
from pinhop.planning.flight.outputs import FlightPass
from pinhop.planning.flight.passes import (
    FlightEnd,
    FlightProblem,
    PassResult,
    iterate,
    quadrature_constants,
)
from pinhop.planning.polynomials import QuinticPolynomial

_DEFAULT_CLEARANCE = Clearance()
_DEFAULT_SETTINGS = FlightSettings()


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


class _Extremes(NamedTuple):
    foot_apex_time: float
    foot_apex: float
    foot_min_time: float
    foot_min: float


def check_numbers(
    flight: FlightProblem,
    result: PassResult,
    levers: np.ndarray,
    cog_takeoff: tuple[float, float, float],
) -> tuple[float, ...]:
    """The final plan on the check grid: the foot's lowest and highest points, the joints' spans.

    Returns (foot-minimum time, its height, foot-apex time, its height, min and max of
    zeta12, min and max of zeta23) [s, m, rad]; ``pk_flight_check`` computes the same.
    """
    T = flight.T
    m = CHECK_POINTS
    yg_o, yd_o, g = cog_takeoff
    numbers_in = [*result.coefficients[0], *result.coefficients[1], *result.gains,
                  *result.integrand, flight.shapes[2], yg_o, yd_o * T, 0.5 * g * T * T]
    rows = flight.profile.check @ np.array(numbers_in)
    sines = np.sin(rows[: 3 * m])  # of theta1, theta2, theta3
    sines.shape = (3, m)
    grid = rows[3 * m:]  # Y_G, zeta12, zeta23
    grid.shape = (3, m)
    grid[0] -= levers @ sines  # the foot height Y_G - (eq. 2 offset)
    lows = grid.argmin(1).tolist()
    highs = grid.argmax(1).tolist()
    y_foot = grid[0].tolist()
    return (
        *refine_extremum(T, y_foot, lows[0]), *refine_extremum(T, y_foot, highs[0]),
        grid.item(1, lows[1]), grid.item(1, highs[1]), grid.item(2, lows[2]),
        grid.item(2, highs[2]),
    )


def _judge_plan(
    numbers: tuple[float, ...],
    knee_sign: float,
    ground: float,
    settings: FlightSettings,
    limits: JointLimits | None,
) -> _Extremes:
    """Refuse a plan whose foot dips below the ground, knee straightens or joints leave limits.

    ``numbers``: :func:`check_numbers`.
    """
    foot_min_time, foot_min, foot_apex_time, foot_apex, z12min, z12max, z23min, z23max = numbers
    if foot_min < ground - settings.ground_tolerance:
        raise InfeasibleHopError(
            f"the planned foot goes {ground - foot_min:.4g} m below the ground "
            f"(foot height {foot_min:.4f} m at t = {foot_min_time:.4f} s, ground at "
            f"{ground:.4f} m, tolerance {settings.ground_tolerance:g} m)"
        )
    if (z12min if knee_sign > 0.0 else -z12max) <= 0.0:
        raise InfeasibleHopError(
            "the corrected knee trajectory passes through the straight leg during flight "
            f"(zeta12 spans [{math.degrees(z12min):.2f}, {math.degrees(z12max):.2f}] deg)"
        )
    if limits is not None:
        limits.check_trajectory((z12min, z12max), (z23min, z23max))
    return _Extremes(foot_apex_time, foot_apex, foot_min_time, foot_min)


def _resolve_foot_motion(
    foot_motion: FootMotion | KickFactors | None,
    default: FootMotion,
    cog_velocity: tuple[float, float],
    g: float,
) -> FootMotion:
    """The touch-down foot motion: given, from kick factors, or the default (section 4.1)."""
    if foot_motion is None:
        return default
    if isinstance(foot_motion, KickFactors):
        return FootMotion.from_kick_factors(
            foot_motion.k1, foot_motion.k2, foot_motion.k3, foot_motion.k4, cog_velocity,
            (0.0, -g),
        )
    if isinstance(foot_motion, FootMotion):
        return foot_motion.resolved(g)
    raise ConfigurationError(
        f"foot_motion must be FootMotion, KickFactors or None, got {foot_motion!r}"
    )


def _clearance_profile(clearance: Clearance, yd_o: float, g: float, T: float) -> ClearanceProfile:
    """The profile of the clearance time t* (midpoint, COG apex eq. (19), or a fraction)."""
    mode = clearance.time
    if mode is None or mode == ClearanceTime.MIDPOINT:
        return HALF_PROFILE
    if mode == ClearanceTime.APEX:
        s_apex = yd_o / (g * T)  # eq. (19)
        if not 0.0 < s_apex < 1.0:
            raise InfeasibleHopError(
                f"clearance at the COG apex (eq. 19): t* = {s_apex * T:.4f} s is outside "
                f"the flight (0, {T:.4f}) s; use t* = T_fl/2"
            )
        return clearance_profile(s_apex)
    return HALF_PROFILE if mode == 0.5 else fraction_profile(float(mode))


def _first_rate(takeoff: Shape, touchdown: Shape, T: float, guess: float | None) -> float:
    """The first theta3dot_td of the iteration: ``guess`` if given, else eq. (15)."""
    if guess is None:
        return (touchdown.theta3 - takeoff.theta3) / T  # eq. (15)
    if not math.isfinite(guess):
        raise ConfigurationError(f"theta3dot_td_guess must be finite, got {guess!r}")
    return float(guess)


def _end(
    params: RobotParameters, k: analytic.MomentumConstants, shape: Shape, which: str
) -> FlightEnd:
    """The boundary system of eqs. (7)-(9), (4)-(6) at one end (``which``: for messages)."""
    a, b, c = params.cog_lever_a, params.cog_lever_b, params.cog_lever_c
    p12, p23, p3 = shape.theta12, shape.theta23, shape.theta3
    t1, t2 = p3 - p23 - p12, p3 - p23
    s1, c1, s2, c2, s3, c3 = (
        math.sin(t1), math.cos(t1), math.sin(t2), math.cos(t2), math.sin(p3), math.cos(p3)
    )
    m1, m2, m3 = analytic.absolute_momentum_coefficients(k, p12, p23)
    inverse = _invert3(-a * s1, -b * s2, -c * s3, a * c1, b * c2, c * c3, m1, m2, m3)
    if inverse is None:
        raise InfeasibleHopError(
            f"unreachable configuration: at {which} the COG velocity and the angular "
            "momentum do not determine the joint rates (eqs. (7)-(9) are singular)"
        )
    det = a * b * math.sin(p12)  # zero for a straight knee
    safe = det if det != 0.0 else math.inf  # (_flight refuses a near-zero det)
    lc, ls = (a * c1, b * c2, c * c3), (a * s1, b * s2, c * s3)
    esin = (k.e12 * math.sin(p12), k.e23 * math.sin(p23), k.e13 * math.sin(p12 + p23))
    return FlightEnd(
        inverse, lc, ls, esin,
        (det, b * c * math.sin(p3 - t2) / safe, -a * c * math.sin(p3 - t1) / safe, m1, m2, m3),
        (*inverse, *lc, *ls, *esin),
    )


class FlightPlanner:
    """Plans flights for one robot; constants are computed once and reused across plans.

    Args:
        robot_or_params: A loaded :class:`Robot` (joint limits are then checked against the
            URDF) or bare :class:`RobotParameters` (no joint-limit check).
        compiled: Run the theta3dot_td iteration and the check in the compiled kernels when
            the kernels library is built (:mod:`~pinhop.planning.flight.compiled_passes`;
            equal to the Python passes to round-off); ``False``: always the Python passes
            (the reference). ``PINHOP_KERNELS=0`` is read when the planner is built.
    """

    def __init__(
        self, robot_or_params: Robot | RobotParameters, *, compiled: bool = True
    ) -> None:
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
        self._constants = analytic.momentum_constants(params)
        self._quadrature = quadrature_constants(self._constants)
        self._levers = np.array([params.cog_lever_a, params.cog_lever_b, params.cog_lever_c])
        self._default_motion = FootMotion.section_4_1(params.gravity)
        #: The boundary systems by shape (they depend on the shape and the robot only): a
        #: hop sequence plans with a few shapes over and over.
        self._ends: dict[Shape, FlightEnd] = {}
        #: The compiled passes and check, or None for the Python ones.
        self._compiled = load_compiled_passes() if compiled else None
        self.compiled = self._compiled is not None

    def _plan_python(
        self,
        flight: FlightProblem,
        settings: FlightSettings,
        w: float,
        cog_takeoff: tuple[float, float, float],
        _fallback: object = None,
    ) -> tuple[PassResult, list[FlightPass], tuple[float, ...]]:
        """The Python passes and check (the compiled ones' signature; they defer to this)."""
        result, history = iterate(flight, settings, w)
        return result, history, check_numbers(flight, result, self._levers, cog_takeoff)

    def _end(self, shape: Shape, which: str) -> FlightEnd:
        """:func:`_end` of this robot, kept per shape (a bounded cache)."""
        found = self._ends.get(shape)
        if found is None:
            if len(self._ends) >= 256:
                self._ends.clear()
            found = self._ends[shape] = _end(self.params, self._constants, shape, which)
        return found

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
        clearance, settings, (x0, y0) = self._checked_inputs(
            objective, takeoff, touchdown, clearance, settings, takeoff_foot
        )
        params, g = self.params, self.params.gravity
        nu = objective.velocity
        start = self._end(takeoff, "take-off")
        end = self._end(touchdown, "touch-down")
        # eqs. (1)-(2): G at take-off and touch-down, the foothold (x0 + lambda, y0 + delta)
        dx_o, dy_o = sum(start.lc), sum(start.ls)
        dx_d, dy_d = sum(end.lc), sum(end.ls)
        xg_o, yg_o = x0 + dx_o, y0 + dy_o
        yf_d = y0 + objective.step_height
        xg_d, yg_d = x0 + objective.step_length + dx_d, yf_d + dy_d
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
        motion = _resolve_foot_motion(foot_motion, self._default_motion, (nu, yd_d), g)
        prof = _clearance_profile(clearance, yd_o, g, T)
        t_star = prof.s_star * T
        y_target = y0 + clearance.foot_height
        flight = self._flight(
            T, (start, end), takeoff, touchdown, motion, prof,
            (nu, yd_o, yd_d),
            yg_o + yd_o * t_star - 0.5 * g * t_star * t_star - y_target,  # eq. (23): Y_G(t*)
        )
        w = _first_rate(takeoff, touchdown, T, theta3dot_td_guess)
        run = self._plan_python if self._compiled is None else self._compiled.plan
        result, history, numbers = run(flight, settings, w, (yg_o, yd_o, g), self._plan_python)
        extremes = _judge_plan(numbers, flight.pullup[4], min(y0, yf_d), settings, self.limits)
        return FlightPlan(
            objective=objective,
            takeoff_shape=takeoff,
            touchdown_shape=touchdown,
            takeoff_foot=(x0, y0),
            foot_motion=motion,
            T_fl=T,
            Ydot_G_to=yd_o,
            hop_height=hop_height,
            mu_G=result.mu,
            theta3dot_td=result.w,
            K12=result.gains[0],
            K23=result.gains[1],
            t_star=t_star,
            foot_target=y_target,
            theta3_touchdown_real=result.theta3_real,
            residual=result.residual,
            passes=len(history),
            converged=abs(result.residual) < settings.tolerance,
            history=tuple(history),
            foot_apex=extremes.foot_apex,
            foot_apex_time=extremes.foot_apex_time,
            foot_min=extremes.foot_min,
            foot_min_time=extremes.foot_min_time,
            theta12_polynomial=QuinticPolynomial(T, result.coefficients[0]),
            theta23_polynomial=QuinticPolynomial(T, result.coefficients[1]),
            params=params,
            cog_takeoff=(xg_o, yg_o),
        )

    def _checked_inputs(
        self,
        objective: HopObjective,
        takeoff: Shape,
        touchdown: Shape,
        clearance: Clearance | None,
        settings: FlightSettings | None,
        takeoff_foot: tuple[float, float],
    ) -> tuple[Clearance, FlightSettings, tuple[float, float]]:
        """Types, the take-off foot, the knee's bend and the shapes' joint limits."""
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
        if self.limits is not None:
            self.limits.check_shape("take-off", takeoff)
            self.limits.check_shape("touch-down", touchdown)
        if takeoff.theta12 * touchdown.theta12 <= 0.0:
            raise InfeasibleHopError(
                f"unreachable configuration: the knee must bend the same way at take-off "
                f"({math.degrees(takeoff.theta12):.2f} deg) and touch-down "
                f"({math.degrees(touchdown.theta12):.2f} deg), and not be straight"
            )
        return clearance, settings, (x0, y0)

    def _flight(
        self,
        T: float,
        ends: tuple[FlightEnd, FlightEnd],
        takeoff: Shape,
        touchdown: Shape,
        motion: FootMotion,
        profile: ClearanceProfile,
        cog_rates: tuple[float, float, float],
        height_at_star: float,
    ) -> FlightProblem:
        """The per-plan constants: both boundary systems and the touch-down rates' map."""
        params, k = self.params, self._constants
        a, b, c = params.cog_lever_a, params.cog_lever_b, params.cog_lever_c
        nu, yd_o, yd_d = cog_rates
        start, end = ends
        io = start.inverse
        # take-off rates, eqs. (7)-(9) at t = 0 with a zero foot velocity: u = base + mu * col
        takeoff_rates = (
            io[0] * nu + io[1] * yd_o, io[3] * nu + io[4] * yd_o, io[6] * nu + io[7] * yd_o,
            io[2], io[5], io[8],
        )
        # touch-down rates, eqs. (7)-(8) at T for u1, u2 given u3 = theta3dot_td: affine in it
        det_d, u1dw, u2dw, m1d, m2d, m3d = end.leg_rates
        if abs(det_d) < 1e-9 * a * b:
            raise InfeasibleHopError(
                "unreachable configuration: with the knee straight or folded flat at touch-down "
                f"(theta12 = {math.degrees(touchdown.theta12):.2f} deg) eqs. (7)-(8) do not fix "
                "the leg rates"
            )
        c1d, s1d, c2d, s2d = end.lc[0] / a, end.ls[0] / a, end.lc[1] / b, end.ls[1] / b
        rx, ry = nu - motion.xdot, yd_d - motion.ydot
        u1d0 = b * (c2d * rx + s2d * ry) / det_d
        u2d0 = -a * (c1d * rx + s1d * ry) / det_d
        touchdown_rates = (
            u1d0, u1dw, u2d0, u2dw,
            m1d * u1d0 + m2d * u2d0,  # eq. (9) at touch-down
            m1d * u1dw + m2d * u2dw + m3d,
        )
        knee_sign = 1.0 if takeoff.theta12 > 0.0 else -1.0
        g = params.gravity
        yddot = motion.yddot if motion.yddot is not None else -2.0 * g  # (resolved already)
        forcing = ((0.0, -g), (-motion.xddot, -g - yddot))  # the take-off foot rests
        return FlightProblem(
            T, start, end, forcing,
            (takeoff.theta12, takeoff.theta23, takeoff.theta3, touchdown.theta12,
             touchdown.theta23, touchdown.theta3),
            takeoff_rates, touchdown_rates, (a, b, c, height_at_star, knee_sign), k, profile,
            self._quadrature,
        )

