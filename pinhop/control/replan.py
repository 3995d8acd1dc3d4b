"""The rest of a flight replanned from the measured state (issue 13: push recovery).

In flight the robot is a free body: whatever the joints do, its COG follows a parabola and
its angular momentum about the COG is constant (eqs. 4-6). A push changes both, and the
flight planned at take-off (section 3.2.3) no longer lands where it should: the COG moves
faster or slower, the body turns, and the stance planned at the touch-down from eq. (28)
may not exist. :func:`plan_remainder` plans the rest of the flight from a measured state
the way the paper plans a whole one:

* the COG's parabola and mu_G are the measured ones (eqs. 7-11 from the measured state);
* the knee and hip follow quintics from the measured angles and rates (and the current
  references' accelerations) to a touch-down shape, and theta3 follows from eq. (16); a
  remainder that starts near the ground bends the knee by a pull-up that vanishes with
  its first two derivatives at both ends (as the paper's corrections of eqs. 20-21) until
  the foot clears the ground;
* at the touch-down the foot has the plan's velocity and acceleration (section 3.2.3's
  choices), which with the COG's velocity and mu_G gives the touch-down rates (eqs. 7-9)
  and accelerations (eqs. 4-6) as 3 x 3 solves;
* the touch-down time is where the foot reaches the landing height (eq. 11 minus eq. 2),
  iterated with theta3 at the touch-down as the paper iterates eq. (17);
* the touch-down hip angle is chosen (a secant search) so that the foot lands on the
  requested foothold, within a swing the hip can make: the robot steps where it was asked
  to, the leg placed further ahead of a COG that was pushed forward (which also brakes it
  in the stance, as a Raibert hopper does) and further back of one pushed back.

The result is tabulated like the controller's own flight references
(:meth:`FlightRemainder.table`), on the same grid of the phase, so the tracking is unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.control.schedule import ReferenceTable
from pinhop.errors import InfeasibleHopError
from pinhop.model import analytic
from pinhop.model.coordinates import paper_to_q, paper_to_v, q_to_paper, v_to_paper
from pinhop.model.robot import RobotParameters
from pinhop.planning.polynomials import BoundaryState, QuinticPolynomial

#: Integration step of eq. (16) along a remainder [s] (trapezoid; ~1e-8 rad at 0.5 ms).
THETA3_STEP = 5e-4
#: Secant passes of the foothold search and fixed-point passes of the touch-down time.
FOOTHOLD_PASSES = 8
TIME_PASSES = 6
DIP_PASSES = 4
#: How far below the ground (or below the foot's height at the replan) a remainder's foot
#: may pass before its last quarter [m] (the compliant ground sinks by ~0.1 mm).
GROUND_TOLERANCE = 5e-4
#: Knee pull-ups tried, in order, until the foot clears the ground [rad] (the paper's
#: pull-up, eqs. 20-27, for a remainder that starts near the ground).
PULLUP_GAINS = (0.0, 0.3, 0.6, 0.9, 1.2)
#: Foot height above the ground a remainder must reach at the COG's apex when that is
#: still ahead [m] (section 4.1 pulls the foot up to 0.05 m there).
APEX_CLEARANCE = 0.03
#: A remainder's foot must stay above the ground by APPROACH * s^2 at a time s before its
#: touch-down (half the nominal flight's approach, ~5.8 s^2), at most MID_CLEARANCE [m],
#: and reach that at CLEARANCE_RISE [m/s] from its height at the replan; checked until
#: LATE_WINDOW [s] before the touch-down. A foot planned to skim the ground for tens of
#: milliseconds (a low pull-up) meets it early under the tracking error, and the stance
#: planned for the touch-down never starts (issue 13: the misses at 5-15 % of the flight
#: and after early and late stance pushes landed 35-58 ms early).
APPROACH = 3.0
MID_CLEARANCE = 0.01
CLEARANCE_RISE = 0.5
LATE_WINDOW = 0.015


@dataclass(frozen=True)
class FlightState:
    """A measured flight state in the paper's coordinates and its ballistic invariants.

    Attributes:
        time: Phase time (since the take-off) [s].
        angles: (theta12, theta23, theta3) [rad].
        rates: Their rates [rad/s].
        cog: COG position (X_G, Y_G) [m].
        cog_velocity: COG velocity (Xdot_G, Ydot_G) [m/s].
        mu_G: Angular momentum about the COG, eq. (3) [kg m^2/s].
    """

    time: float
    angles: tuple[float, float, float]
    rates: tuple[float, float, float]
    cog: tuple[float, float]
    cog_velocity: tuple[float, float]
    mu_G: float


def measure_flight(params: RobotParameters, q: np.ndarray, v: np.ndarray,
                   time: float) -> FlightState:
    """The :class:`FlightState` of Pinocchio ``(q, v)`` at phase time ``time``."""
    pose, rate = q_to_paper(q), v_to_paper(q, v)
    angles = (pose.theta12, pose.theta23, pose.theta3)
    rates = (rate.theta12, rate.theta23, rate.theta3)
    x, y = analytic.cog_position(params, pose.x_foot, pose.y_foot, *angles)
    xd, yd = analytic.cog_velocity(params, *angles, rate.x_foot, rate.y_foot, *rates)
    mu = analytic.angular_momentum(params, *angles[:2], *rates)
    return FlightState(float(time), angles, rates, (float(x), float(y)), (float(xd), float(yd)),
                       float(mu))


def _momentum_row(params: RobotParameters, theta12: float, theta23: float) -> np.ndarray:
    a3, a23, a12 = analytic.momentum_coefficients(params, theta12, theta23)
    return np.array([-a12, -a23, a3])  # mu_G = A3 th3dot - A23 th23dot - A12 th12dot (eq. 3)


def touchdown_rates(params: RobotParameters, angles: tuple[float, float, float],
                    cog_velocity: tuple[float, float], foot_velocity: tuple[float, float],
                    mu_G: float) -> np.ndarray:
    """The rates (theta12, theta23, theta3) at a touch-down, eqs. (7)-(9) [rad/s]."""
    jac = analytic.cog_jacobian(params, *angles)[:, 2:]
    matrix = np.vstack([jac, _momentum_row(params, angles[0], angles[1])])
    rhs = np.array([cog_velocity[0] - foot_velocity[0], cog_velocity[1] - foot_velocity[1],
                    mu_G])
    return np.linalg.solve(matrix, rhs)


def touchdown_accelerations(params: RobotParameters, angles: tuple[float, float, float],
                            rates: np.ndarray, foot_acceleration: tuple[float, float]
                            ) -> np.ndarray:
    """The accelerations at a touch-down, eqs. (4)-(6) [rad/s^2]."""
    jac = analytic.cog_jacobian(params, *angles)[:, 2:]
    bias = analytic.cog_bias_acceleration(params, *angles, *rates)
    mu_bias = analytic.angular_momentum_rate(params, *angles[:2], *rates, 0.0, 0.0, 0.0)
    matrix = np.vstack([jac, _momentum_row(params, angles[0], angles[1])])
    rhs = np.array([-foot_acceleration[0] - bias[0],
                    -params.gravity - foot_acceleration[1] - bias[1], -float(mu_bias)])
    return np.linalg.solve(matrix, rhs)


def _flight_torques(params: RobotParameters, angles: tuple, rates: tuple,
                    accelerations: tuple) -> tuple:
    """The joint torques of a free flight along the given motion (as the planner's)."""
    # a ballistic COG: the foot's acceleration is g minus that of the COG's offset
    ox, oy = analytic.cog_acceleration(params, *angles, *rates, 0.0, 0.0, *accelerations)
    foot = (-np.asarray(ox), -params.gravity - np.asarray(oy))
    return analytic.chain_inverse_dynamics(params, angles, rates, accelerations, foot)


@dataclass(frozen=True)
class FlightRemainder:
    """The rest of a flight from a measured state to a touch-down.

    Attributes:
        state: The measured state it starts from.
        duration: Time from ``state.time`` to the touch-down [s].
        knee: theta12 over the remainder (time 0 at ``state.time``).
        hip: theta23 over the remainder.
        theta3_step: Grid step of :attr:`theta3` [s].
        theta3: theta3 on the grid ``theta3_step * i`` of the remainder, eq. (16) [rad].
        foothold: Planned touch-down foot position (X_F, Y_F) [m].
        aim: Height above the foothold the plan ends at (clearance and dip) [m].
        gravity: g planned with [m/s^2].
        pullup: Knee pull-up K of :func:`pullup` added to the knee quintic [rad].
    """

    state: FlightState
    duration: float
    knee: QuinticPolynomial
    hip: QuinticPolynomial
    theta3_step: float
    theta3: np.ndarray
    foothold: tuple[float, float]
    aim: float
    gravity: float
    pullup: float = 0.0

    @property
    def touchdown_time(self) -> float:
        """Phase time of the planned touch-down [s]."""
        return self.state.time + self.duration

    @property
    def touchdown_angles(self) -> tuple[float, float, float]:
        """(theta12, theta23, theta3) at the planned touch-down [rad]."""
        return (float(self.knee.evaluate(self.duration)), float(self.hip.evaluate(self.duration)),
                float(self.theta3[-1]))

    def expected(self, time: float) -> tuple[float, float, float]:
        """(Xdot_G, Ydot_G, mu_G) this remainder assumes at phase time ``time``."""
        xd, yd = self.state.cog_velocity
        return xd, yd - self.gravity * (time - self.state.time), self.state.mu_G

    def touchdown_state(self, params: RobotParameters, foot_velocity: tuple[float, float]
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio ``(q, v)`` at the planned touch-down and the held generalized forces.

        The foot is on its foothold; the held forces are the flight's last inverse dynamics
        (knee and hip), as the controller holds them through the impact.
        """
        u = np.array([self.duration])
        angles, rates, accelerations = self.angles_at(params, u)
        a = tuple(float(x[0]) for x in angles)
        r = tuple(float(x[0]) for x in rates)
        q = paper_to_q(*a, *self.foothold)
        v = paper_to_v(q, *foot_velocity, *r)
        held = np.zeros(5)
        _, knee, hip = _flight_torques(params, angles, rates, accelerations)
        held[3], held[4] = float(knee[0]), float(hip[0])
        return q, v, held

    def angles_at(self, params: RobotParameters, u: np.ndarray) -> tuple[tuple, tuple, tuple]:
        """Angles, rates and accelerations at remainder times ``u`` (u < 0: extrapolated)."""
        z12, d12, a12 = _knee(self.knee, self.pullup, u, (0, 1, 2))
        z23, d23, a23 = self.hip.evaluate_orders(u, (0, 1, 2))
        k = analytic.momentum_constants(params)
        d3 = analytic.theta3_rate_of(k, self.state.mu_G, z12, z23, d12, d23)
        grid = self.theta3_step * np.arange(self.theta3.size)
        th3 = np.where(u >= 0.0, np.interp(u, grid, self.theta3),
                       self.state.angles[2] + self.state.rates[2] * u)
        a3 = analytic.theta3_acceleration(k, d3, z12, z23, d12, d23, a12, a23)
        return (z12, z23, th3), (d12, d23, d3), (a12, a23, a3)

    def foot_height(self, params: RobotParameters, u: np.ndarray) -> np.ndarray:
        """Foot height Y_F at remainder times ``u`` (eq. 11 minus eq. 2) [m]."""
        (z12, z23, th3), _, _ = self.angles_at(params, u)
        _, dy = analytic.cog_offset(params, z12, z23, th3)
        x0, y0 = self.state.cog
        return y0 + self.state.cog_velocity[1] * u - 0.5 * params.gravity * u * u - dy

    def table(self, params: RobotParameters, times: np.ndarray, step: float,
              feedforward: bool) -> ReferenceTable:
        """The controller's flight references on the phase grid ``times`` (ending at T)."""
        u = np.asarray(times, dtype=float) - self.state.time
        (z12, z23, th3), (d12, d23, d3), (a12, a23, a3) = self.angles_at(params, u)
        q_ref = np.stack([th3 - z23 - z12, z12, z23], axis=1)
        v_ref = np.stack([d3 - d23 - d12, d12, d23], axis=1)
        tau = np.zeros_like(q_ref)
        if feedforward:
            _, tau[:, 1], tau[:, 2] = _flight_torques(
                params, (z12, z23, th3), (d12, d23, d3), (a12, a23, a3))
        return ReferenceTable(self.state.time + self.duration, step, q_ref, v_ref, tau)



@dataclass(frozen=True)
class LandingRequest:
    """Where and how a remainder should land.

    Attributes:
        foothold_x: Requested foot abscissa at the touch-down [m].
        height: Ground height at the foothold [m].
        clearance: Height above the ground the plan ends at (the foot then meets the ground
            a fraction of a millisecond later), plus the plan's dip before it [m].
        knee: Touch-down knee angle theta12 [rad].
        hip: Nominal touch-down hip angle theta23 [rad], the start of the search.
        max_swing: Largest change of the touch-down hip angle the search may make [rad].
        foot_velocity: (Xdot_F, Ydot_F) at the touch-down [m/s].
        foot_acceleration: (Xddot_F, Yddot_F) at the touch-down [m/s^2].
    """

    foothold_x: float
    height: float
    clearance: float
    knee: float
    hip: float
    max_swing: float
    foot_velocity: tuple[float, float]
    foot_acceleration: tuple[float, float]


def pullup(u: np.ndarray, duration: float, order: int) -> np.ndarray:
    """The knee's pull-up profile 64 s^3 (1 - s)^3, s = u / duration, or a derivative.

    One at mid-remainder; it and its first two derivatives vanish at both ends (as the
    paper's correction functions C_ij of eqs. 20-21 do), and it is zero outside.
    """
    s = np.clip(np.asarray(u, dtype=float) / duration, 0.0, 1.0)
    if order == 0:
        out = 64.0 * s**3 * (1 - s) ** 3
    elif order == 1:
        out = 192.0 * s**2 * (1 - s) ** 2 * (1 - 2 * s) / duration
    else:
        out = 384.0 * s * (1 - s) * (1 - 5 * s + 5 * s * s) / duration**2
    return out


def _knee(poly: QuinticPolynomial, gain: float, u: np.ndarray, orders: tuple) -> list:
    values = poly.evaluate_orders(u, orders)
    if gain == 0.0:
        return values
    return [v + gain * pullup(u, poly.duration, d) for v, d in zip(values, orders, strict=True)]


def _remainder(params: RobotParameters, state: FlightState, start_acceleration: tuple,
               hip: float, aim: float, request: LandingRequest,
               gain: float = 0.0) -> FlightRemainder:
    """The remainder to the touch-down shape (request.knee, hip) ending ``aim`` high [m]."""
    g = params.gravity
    (x0, y0), (xd, yd) = state.cog, state.cog_velocity
    k = analytic.momentum_constants(params)
    theta3 = state.angles[2]
    for _ in range(TIME_PASSES):
        angles = (request.knee, hip, theta3)
        _, oy = analytic.cog_offset(params, *angles)
        c = aim + float(oy) - y0  # eq. (11) at the touch-down, less eq. (2)
        disc = yd * yd - 2.0 * g * c
        if disc < 0.0:
            raise InfeasibleHopError("flight remainder: the COG is already below its landing "
                                     f"height by {-c:.4g} m")
        duration = (yd + math.sqrt(disc)) / g
        if not duration > 1e-3:
            raise InfeasibleHopError(f"flight remainder: touch-down in {duration:.4g} s")
        rates = touchdown_rates(params, angles, (xd, yd - g * duration), request.foot_velocity,
                                state.mu_G)
        accelerations = touchdown_accelerations(params, angles, rates, request.foot_acceleration)
        knee, hip_poly = (
            QuinticPolynomial.from_boundary(
                BoundaryState(state.angles[i], state.rates[i], start_acceleration[i]),
                BoundaryState(angles[i], float(rates[i]), float(accelerations[i])), duration)
            for i in (0, 1)
        )
        n = max(int(math.ceil(duration / THETA3_STEP)), 8)
        u = np.linspace(0.0, duration, n + 1)
        z12, d12 = _knee(knee, gain, u, (0, 1))
        z23, d23 = hip_poly.evaluate_orders(u, (0, 1))
        d3 = np.asarray(analytic.theta3_rate_of(k, state.mu_G, z12, z23, d12, d23))  # eq. (16)
        path = np.empty(n + 1)
        path[0] = state.angles[2]
        np.cumsum(0.5 * (duration / n) * (d3[1:] + d3[:-1]), out=path[1:])
        path[1:] += state.angles[2]
        converged = abs(path[-1] - theta3) < 1e-10
        theta3 = float(path[-1])
        if converged:
            break
    ox, _ = analytic.cog_offset(params, request.knee, hip, theta3)
    foothold = (x0 + xd * duration - float(ox), request.height)
    return FlightRemainder(state, duration, knee, hip_poly, duration / n, path, foothold,
                           aim - request.height, g, gain)


def _search_hip(params: RobotParameters, state: FlightState, start_acceleration: tuple,
                aim: float, request: LandingRequest, hip: float,
                gain: float) -> FlightRemainder:
    """Secant search of the touch-down hip angle that lands on the requested foothold."""
    lo, hi = request.hip - request.max_swing, request.hip + request.max_swing

    def miss(h: float) -> tuple[float, FlightRemainder]:
        plan = _remainder(params, state, start_acceleration, h, aim, request, gain)
        return plan.foothold[0] - request.foothold_x, plan

    h0 = min(max(hip, lo), hi)
    f0, best = miss(h0)
    h1 = h0 + (0.02 if h0 + 0.02 <= hi else -0.02)
    for _ in range(FOOTHOLD_PASSES):
        if abs(f0) < 1e-6:
            break
        f1, plan1 = miss(h1)
        if abs(f1) < abs(f0):
            best = plan1
        if f1 == f0:
            break
        h2 = min(max(h1 - f1 * (h1 - h0) / (f1 - f0), lo), hi)
        h0, f0, h1 = h1, f1, h2
        if h1 == h0:  # at a bound: the closest reachable foothold
            break
    return best


def plan_remainder(params: RobotParameters, state: FlightState,
                   start_acceleration: tuple[float, float], request: LandingRequest,
                   guess_hip: float | None = None) -> FlightRemainder:
    """Plan the rest of a flight from ``state`` to land on ``request``'s foothold.

    Args:
        params: Robot parameters.
        state: The measured state (:func:`measure_flight`).
        start_acceleration: Knee and hip accelerations to start with (the current
            references', so that the references stay smooth) [rad/s^2].
        request: The landing.
        guess_hip: A touch-down hip angle to start the search from (the last remainder's).

    Returns:
        The remainder; its foothold is the requested one when the hip can reach it within
        ``request.max_swing``, else the closest one.

    Raises:
        InfeasibleHopError: The COG cannot come down to the landing, the touch-down would be
            within a millisecond, or the foot would meet the ground before the touch-down.
    """
    hip = request.hip if guess_hip is None else guess_hip
    error: InfeasibleHopError | None = None
    for gain in PULLUP_GAINS:  # the first pull-up of the knee that clears the ground
        try:
            return _plan_with_pullup(params, state, start_acceleration, request, hip, gain)
        except InfeasibleHopError as exc:
            if "meet the ground" not in str(exc):
                raise
            error = exc
    assert error is not None
    raise error


def _plan_with_pullup(params: RobotParameters, state: FlightState, start_acceleration: tuple,
                      request: LandingRequest, hip: float, gain: float) -> FlightRemainder:
    """:func:`plan_remainder` with the knee pull-up ``gain`` [rad]."""
    aim = request.height + request.clearance
    plan = _search_hip(params, state, start_acceleration, aim, request, hip, gain)
    # the landing dip of the plan (the touch-down is a local maximum of the foot height
    # with the paper's Ydot_F = 0, Yddot_F = -2 g): end the plan that much higher
    # (the nominal flight's dip, once; a remainder's may move with the aim: a few passes)
    target = request.height + request.clearance
    for _ in range(DIP_PASSES):
        u = np.linspace(0.75 * plan.duration, plan.duration, 33)
        dip = target - float(np.min(plan.foot_height(params, u)))
        if dip <= 0.1 * request.clearance:
            break
        aim += dip
        plan = _search_hip(params, state, start_acceleration, aim, request,
                           plan.touchdown_angles[1], gain)
    early = np.linspace(0.0, 0.75 * plan.duration, 49)
    heights = plan.foot_height(params, early)
    # below the ground, or below where the foot is now when it is lower (just lifted off)
    floor = min(request.height, float(heights[0])) - GROUND_TOLERANCE
    low = float(np.min(heights))
    if low < floor:
        raise InfeasibleHopError(f"flight remainder: the foot would meet the ground "
                                 f"{floor - low:.4g} m deep before the touch-down")
    _check_clearance(params, plan, request.height, float(heights[0]))
    apex = state.cog_velocity[1] / params.gravity  # eq. (19) from the measured state
    if 0.0 < apex < 0.75 * plan.duration:  # the foot is pulled up by the COG's apex
        height = float(plan.foot_height(params, np.array([apex]))[0]) - request.height
        if height < APEX_CLEARANCE:
            raise InfeasibleHopError(f"flight remainder: the foot would meet the ground "
                                     f"(only {height:.4g} m above it at the COG's apex)")
    return plan


def _check_clearance(params: RobotParameters, plan: FlightRemainder, ground: float,
                     start: float) -> None:
    """Raise when the foot stays near the ground before the remainder's last part."""
    end = plan.duration - LATE_WINDOW
    if end <= 0.0:
        return
    u = np.linspace(0.0, end, 41)
    low = min(ground, start) - GROUND_TOLERANCE
    approach = np.minimum(APPROACH * (plan.duration - u) ** 2, MID_CLEARANCE)
    required = np.minimum(low + CLEARANCE_RISE * u, ground + approach)
    short = float(np.max(required - plan.foot_height(params, u)))
    if short > 0.0:
        raise InfeasibleHopError(f"flight remainder: the foot would meet the ground (it "
                                 f"passes {short:.4g} m too low before the touch-down)")
