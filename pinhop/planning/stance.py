"""Stance phase (section 3.4): foot-fixed dynamics, stance time eq. (28), stance polynomials.

During stance the foot point F stays at its foothold and the robot is fully actuated (ankle,
knee, hip). The planner steers theta12, theta23 and the absolute lower-leg angle theta1 with
fifth-order polynomials from the post-impact state to the take-off state the *next* flight
requires; theta3 = theta1 + theta12 + theta23 follows.

States are Pinocchio ``(q, v, a)`` triples; with the foot fixed ``v[0:2] = a[0:2] = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.model.analytic import cog_position
from pinhop.model.coordinates import check_configuration, paper_to_q
from pinhop.model.dynamics import point_bias_acceleration, point_jacobian
from pinhop.model.robot import Robot, RobotParameters
from pinhop.planning import touchdown_kernels
from pinhop.planning.polynomials import (
    QuinticPolynomial,
    evaluate_together,
    quintic_coefficients,
)

State = tuple[np.ndarray, np.ndarray, np.ndarray]

#: The foot must stay put: foothold mismatch and foot speed tolerated [m, m/s, m/s^2].
FOOT_TOLERANCE = 1e-9
#: Samples used to check joint limits and ground clearance along a planned stance.
CHECK_SAMPLES = 201


def foot_constraint(
    robot: Robot, data: pin.Data, q: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The foot-fixed constraint ``J a + Jdot v = 0`` at the ankle F.

    Returns:
        ``(J, Jdot v)``: the ankle's 2 x nv world-XY Jacobian and bias acceleration [m/s^2].
    """
    jac = point_jacobian(robot.model, data, q, robot.ankle_frame)
    bias = point_bias_acceleration(robot.model, data, q, v, robot.ankle_frame)
    return jac, bias


def checked_generalized_force(robot: Robot, tau: np.ndarray) -> np.ndarray:
    """``tau`` as a float array, checked: shape (nv,), finite, no force on the root's shift."""
    tau = np.asarray(tau, dtype=float)
    nv = robot.model.nv
    if tau.shape != (nv,) or not all(map(math.isfinite, tau.tolist())):
        raise ConfigurationError(f"tau must be a finite vector of shape ({nv},), got {tau}")
    if tau[0] != 0.0 or tau[1] != 0.0:
        raise ConfigurationError(
            f"tau[0:2] must be zero (no actuator drives the planar root's translation), got "
            f"{tau[0:2]}"
        )
    return tau


def stance_forward_dynamics(
    robot: Robot,
    q: np.ndarray,
    v: np.ndarray,
    tau: np.ndarray,
    data: pin.Data | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations and ground reaction with the foot fixed (KKT form).

    Solves ``M a + h = tau + J^T R`` together with ``J a + Jdot v = 0`` for ``a`` and the
    ground reaction ``R`` on the lower leg at F (world axes).

    Args:
        robot: The robot.
        q: Configuration.
        v: Velocity (foot at rest for a consistent stance state).
        tau: Generalized forces ``(0, 0, tau_A, tau_knee, tau_hip)`` [N m].
        data: Optional Pinocchio data buffer to reuse.

    Returns:
        ``(a, R)``: Pinocchio acceleration and ``(R_x, R_y)`` [N].

    Raises:
        ConfigurationError: Malformed or non-finite input, or ``tau[0:2] != 0``.
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    check_configuration(robot, q, v)
    tau = checked_generalized_force(robot, tau)
    return foot_fixed_dynamics(robot, q, v, tau, data)


def foot_fixed_dynamics(
    robot: Robot, q: np.ndarray, v: np.ndarray, tau: np.ndarray, data: pin.Data | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`stance_forward_dynamics` of inputs checked already (the planners' hot path).

    ``q``, ``v``, ``tau``: float arrays of the model's sizes, finite, ``tau[0:2] = 0``.
    Compiled (:func:`pinhop.planning.touchdown_kernels.foot_fixed`, the fixed-base chain)
    when the library is there and the model is the paper's chain, otherwise
    :func:`foot_fixed_dynamics_pinocchio`; they agree to round-off.
    """
    compiled = touchdown_kernels.foot_fixed(robot, q, v, tau)
    if compiled is not None:
        return compiled
    return foot_fixed_dynamics_pinocchio(robot, q, v, tau, data)


def foot_fixed_dynamics_pinocchio(
    robot: Robot, q: np.ndarray, v: np.ndarray, tau: np.ndarray, data: pin.Data | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`foot_fixed_dynamics` by Pinocchio, the reference of the compiled kernel.

    The KKT system of ``crba``, the nonlinear effects and the ankle's Jacobian.
    """
    model = robot.model
    data = robot.scratch_data() if data is None else data
    nv = model.nv
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    nle = pin.nonLinearEffects(model, data, q, v)
    jac, bias = foot_constraint(robot, data, q, v)
    kkt = np.zeros((nv + 2, nv + 2))
    kkt[:nv, :nv] = mass
    kkt[:nv, nv:] = -jac.T
    kkt[nv:, :nv] = jac
    rhs = np.concatenate([tau - nle, -bias])
    sol = np.linalg.solve(kkt, rhs)
    return sol[:nv], sol[nv:]


def stance_time(
    x_cog_touchdown: float,
    x_cog_takeoff: float,
    xdot_cog_before: float,
    xdot_cog_after: float,
) -> float:
    """Stance time from eq. (28): the COG covers the stance at the mean of two speeds.

    Args:
        x_cog_touchdown: X_G^td, COG abscissa at touch-down (end of the previous flight) [m].
        x_cog_takeoff: X_G^to, COG abscissa at the next take-off [m].
        xdot_cog_before: Xdot_G^to,old, forward COG speed of the previous flight [m/s].
        xdot_cog_after: Xdot_G^to,new, forward COG speed of the next flight [m/s].

    Returns:
        T_st [s], positive.

    Raises:
        ConfigurationError: An input is not finite.
        InfeasibleHopError: The mean speed is zero or T_st <= 0 (the next take-off COG is not
            ahead of the touch-down COG in the direction of motion).
    """
    values = {
        "x_cog_touchdown": x_cog_touchdown,
        "x_cog_takeoff": x_cog_takeoff,
        "xdot_cog_before": xdot_cog_before,
        "xdot_cog_after": xdot_cog_after,
    }
    for name, value in values.items():
        if not math.isfinite(value):
            raise ConfigurationError(f"stance_time: {name} must be finite, got {value}")
    mean_speed = 0.5 * (xdot_cog_before + xdot_cog_after)
    if mean_speed == 0.0:
        raise InfeasibleHopError(
            "stance_time: the mean forward COG speed (Xdot_G^old + Xdot_G^new)/2 is zero; "
            "eq. (28) needs a non-zero speed"
        )
    duration = (x_cog_takeoff - x_cog_touchdown) / mean_speed  # eq. (28)
    if not duration > 0.0:
        raise InfeasibleHopError(
            f"stance time T_st = {duration:.6g} s <= 0 (eq. 28): the next take-off COG "
            f"X_G^to = {x_cog_takeoff:.6g} m is not ahead of the touch-down COG "
            f"X_G^td = {x_cog_touchdown:.6g} m at mean speed {mean_speed:.6g} m/s"
        )
    return duration


def _third_derivative(poly: QuinticPolynomial, t: float | np.ndarray) -> np.ndarray:
    _, _, _, c3, c4, c5 = poly.coefficients
    T = poly.duration
    s = np.asarray(t, dtype=float) / T
    return (6 * c3 + s * (24 * c4 + s * 60 * c5)) / T**3


@dataclass(frozen=True)
class StancePlan:
    """Planned stance: quintics for theta12, theta23 and theta1 with the foot at a foothold.

    Times run from 0 (just after impact) to ``duration`` (take-off).

    Attributes:
        duration: T_st [s].
        foothold: (X_F, Y_F) of the foot during the stance [m].
        theta12: Knee polynomial [rad].
        theta23: Hip polynomial [rad].
        theta1: Polynomial of the absolute lower-leg angle [rad] (the ankle steer function).
        start: Boundary state ``(q, v, a)`` at t = 0 (post-impact).
        end: Boundary state ``(q, v, a)`` at t = duration (the next take-off).
        params: The robot's parameters (for the COG).
    """

    duration: float
    foothold: tuple[float, float]
    theta12: QuinticPolynomial
    theta23: QuinticPolynomial
    theta1: QuinticPolynomial
    start: State
    end: State
    params: RobotParameters = field(repr=False, compare=False)

    def angles(
        self, t: float | np.ndarray, derivative: int = 0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(theta12, theta23, theta1) or their derivatives at time(s) ``t`` (0..3)."""
        polys = (self.theta12, self.theta23, self.theta1)
        if derivative == 3:
            return tuple(_third_derivative(p, t) for p in polys)  # type: ignore[return-value]
        return tuple(np.asarray(p.evaluate(t, derivative)) for p in polys)  # type: ignore[return-value]

    def sample(self, times: np.ndarray) -> list[np.ndarray]:
        """Rows (theta12, theta23, theta1) at ``times`` for orders 0, 1, 2, shape (3, n) each.

        :meth:`angles` for a whole grid at once (the quintics through their power basis).
        """
        return evaluate_together((self.theta12, self.theta23, self.theta1), times, (0, 1, 2))

    def theta3(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Absolute body angle theta3 = theta1 + theta12 + theta23, or a derivative."""
        th12, th23, th1 = self.angles(t, derivative)
        return th1 + th12 + th23

    def state(self, t: float | np.ndarray) -> State:
        """Pinocchio ``(q, v, a)`` at time(s) ``t``; arrays of shape (N, nq/nv) for N times."""
        th12, th23, th1 = self.angles(t, 0)
        d12, d23, d1 = self.angles(t, 1)
        a12, a23, a1 = self.angles(t, 2)
        zeros = np.zeros_like(th1)
        x_f, y_f = self.foothold
        q = np.stack([zeros + x_f, zeros + y_f, np.cos(th1), np.sin(th1), th12, th23], axis=-1)
        v = np.stack([zeros, zeros, d1, d12, d23], axis=-1)
        a = np.stack([zeros, zeros, a1, a12, a23], axis=-1)
        return q, v, a

    def acceleration_rate(self, t: float | np.ndarray) -> np.ndarray:
        """Time derivative of the Pinocchio acceleration (jerk), shape (nv,) or (N, nv)."""
        j12, j23, j1 = self.angles(t, 3)
        zeros = np.zeros_like(j1)
        return np.stack([zeros, zeros, j1, j12, j23], axis=-1)

    def cog(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Global COG (X_G, Y_G) at time(s) ``t`` from eqs. (1)-(2) [m]."""
        th12, th23, th1 = self.angles(t, 0)
        x_f, y_f = self.foothold
        x_g, y_g = cog_position(self.params, x_f, y_f, th12, th23, th1 + th12 + th23)
        return np.asarray(x_g), np.asarray(y_g)

    def sample_times(self, samples: int = CHECK_SAMPLES) -> np.ndarray:
        """``samples`` equally spaced times from 0 to ``duration`` inclusive [s]."""
        return np.linspace(0.0, self.duration, samples)


def checked_state(robot: Robot, state: State, name: str = "state") -> State:
    """``(q, v, a)`` as float arrays, checked: shapes, finite values, a valid configuration.

    Raises:
        ConfigurationError: Naming ``name`` and the faulty component.
    """
    try:
        q, v, a = (np.asarray(x, dtype=float) for x in state)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be a (q, v, a) triple of arrays: {exc}") from exc
    for label, x, n in (
        ("q", q, robot.model.nq),
        ("v", v, robot.model.nv),
        ("a", a, robot.model.nv),
    ):
        if x.shape != (n,):
            raise ConfigurationError(f"{name}: {label} must have shape ({n},), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ConfigurationError(f"{name}: {label} contains NaN or infinity: {x}")
    check_configuration(robot, q, v)
    return q, v, a


def ankle_contact_3d(
    robot: Robot, data: pin.Data
) -> tuple[pin.StdVec_RigidConstraintModel, pin.StdVec_RigidConstraintData]:
    """A 3-D rigid point contact at the ankle frame (world-aligned), initialised on ``data``.

    In the planar model its out-of-plane row is empty: its Delassus matrix is singular and
    ``constraintDynamics`` / ``impulseDynamics`` need a positive proximal ``mu``.
    """
    model = robot.model
    frame = model.frames[robot.ankle_frame]
    constraint = pin.RigidConstraintModel(
        pin.ContactType.CONTACT_3D,
        model,
        frame.parentJoint,
        frame.placement,
        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    )
    models = pin.StdVec_RigidConstraintModel()
    models.append(constraint)
    datas = pin.StdVec_RigidConstraintData()
    datas.append(constraint.createData())
    pin.initConstraintDynamics(model, data, models, datas)
    return models, datas


def _at_rest(state: State, name: str) -> State:
    """``state`` (checked arrays), refused unless the foot is at rest in it."""
    q, v, a = state
    foot_speed = math.hypot(v[0], v[1])
    foot_accel = math.hypot(a[0], a[1])
    if foot_speed > FOOT_TOLERANCE or foot_accel > FOOT_TOLERANCE:
        raise InfeasibleHopError(
            f"{name}: the foot must be at rest in stance, its velocity is {foot_speed:.3g} m/s "
            f"and its acceleration {foot_accel:.3g} m/s^2 (tolerance {FOOT_TOLERANCE:g})"
        )
    return q, v, a


def _check_path(robot: Robot, plan: StancePlan) -> None:
    """Joint limits and ground clearance of the knee and hip along the planned stance.

    The compiled check (:func:`pinhop.planning.touchdown_kernels.stance_path_fault`) when
    it is there; a fault it finds (or no kernel) runs :func:`_check_path_reference`, which
    raises with the message.
    """
    polys = (plan.theta12, plan.theta23, plan.theta1)
    fault = touchdown_kernels.stance_path_fault(
        robot, tuple(p.coefficients for p in polys), plan.duration, CHECK_SAMPLES
    )
    if fault != 0:  # None (no kernel) or a fault
        _check_path_reference(robot, plan)


def _check_path_reference(robot: Robot, plan: StancePlan) -> None:
    """:func:`_check_path` in numpy (the reference of the compiled check)."""
    model = robot.model
    times = plan.sample_times()
    th12, th23, th1 = plan.angles(times)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    for (joint, iq), values in zip(robot.limited_joints, (th12, th23), strict=True):
        lo, hi = lower[iq], upper[iq]
        bad = np.flatnonzero((values < lo) | (values > hi))
        if bad.size:
            k = int(bad[0])
            raise InfeasibleHopError(
                f"the next take-off is unreachable: the stance {joint} angle reaches "
                f"{math.degrees(values[k]):.3f} deg at t = {times[k]:.4f} s, outside its limits "
                f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg"
            )
    p = robot.params
    l1, l2 = p.lower_leg.length, p.upper_leg.length
    knee_height = l1 * np.sin(th1)
    hip_height = knee_height + l2 * np.sin(th1 + th12)
    for point, height in (("knee", knee_height), ("hip", hip_height)):
        k = int(np.argmin(height))
        if height[k] <= 0.0:
            raise InfeasibleHopError(
                f"the next take-off is unreachable: the {point} goes {-height[k]:.4f} m below "
                f"the foothold at t = {times[k]:.4f} s of the planned stance"
            )


def plan_stance(robot: Robot, start: State, end: State, duration: float) -> StancePlan:
    """Stance polynomials from the post-impact state to the next take-off state (section 3.4).

    Fifth-order polynomials for theta12, theta23 and theta1 meet position, rate and
    acceleration at both ends; theta1's boundary values follow from
    theta1 = theta3 - theta23 - theta12 (here read directly off the planar root joint).

    Args:
        robot: The robot.
        start: ``(q, v, a)`` just after impact (foot at rest).
        end: ``(q, v, a)`` at the next take-off, at the same foothold (foot at rest).
        duration: T_st [s], e.g. from :func:`stance_time`.

    Returns:
        The stance plan.

    Raises:
        ConfigurationError: NaN/inf or malformed states, joints outside their limits.
        InfeasibleHopError: ``duration <= 0``; foot moving at either end; start and end
            footholds differ; the planned path leaves the joint limits or puts the knee or
            hip below the foothold.
    """
    return planned_stance(
        robot,
        checked_state(robot, start, "stance start"),
        checked_state(robot, end, "stance end (next take-off)"),
        duration,
    )


def planned_stance(robot: Robot, start: State, end: State, duration: float) -> StancePlan:
    """:func:`plan_stance` of states checked already (the planners' hot path).

    ``start``, ``end``: float arrays of the model's sizes, finite, valid configurations; the
    rest is checked (and raised) as by :func:`plan_stance`.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise InfeasibleHopError(
            f"stance duration T_st must be positive and finite, got {duration} s"
        )
    q0, v0, a0 = _at_rest(start, "stance start")
    q1, v1, a1 = _at_rest(end, "stance end (next take-off)")
    # on Python floats (numpy's per-operation cost on scalars exceeds the arithmetic)
    (x0, y0, cos0, sin0, knee0, hip0), (x1, y1, cos1, sin1, knee1, hip1) = q0.tolist(), q1.tolist()
    offset = math.hypot(x1 - x0, y1 - y0)
    if offset > FOOT_TOLERANCE:
        raise InfeasibleHopError(
            f"the foot must stay put during stance: start foothold ({x0:.6g}, {y0:.6g}) m "
            f"and next take-off foothold ({x1:.6g}, {y1:.6g}) m differ by {offset:.3g} m"
        )
    theta1_start = math.atan2(sin0, cos0)
    theta1_end = math.atan2(sin1, cos1)
    # the same physical angle, the representative nearest to the start (no full turn)
    theta1_end += 2 * math.pi * round((theta1_start - theta1_end) / (2 * math.pi))
    (_, _, w0, d12_0, d23_0), (_, _, w1, d12_1, d23_1) = v0.tolist(), v1.tolist()
    (_, _, e0, e12_0, e23_0), (_, _, e1, e12_1, e23_1) = a0.tolist(), a1.tolist()
    T = duration

    def quintic(start: tuple[float, ...], end: tuple[float, ...]) -> QuinticPolynomial:
        # QuinticPolynomial.from_boundary (duration checked above), the same arithmetic
        return QuinticPolynomial(T, quintic_coefficients(
            start[0], start[1] * T, start[2] * T * T, end[0], end[1] * T, end[2] * T * T
        ))

    plan = StancePlan(
        duration=float(duration),
        foothold=(x0, y0),
        theta12=quintic((knee0, d12_0, e12_0), (knee1, d12_1, e12_1)),
        theta23=quintic((hip0, d23_0, e23_0), (hip1, d23_1, e23_1)),
        theta1=quintic((theta1_start, w0, e0), (theta1_end, w1, e1)),
        start=(q0.copy(), v0.copy(), a0.copy()),
        end=(q1.copy(), v1.copy(), a1.copy()),
        params=robot.params,
    )
    _check_path(robot, plan)
    return plan


def stance_state_from_paper(
    x_foot: float,
    y_foot: float,
    angles: tuple[float, float, float],
    rates: tuple[float, float, float],
    accelerations: tuple[float, float, float],
) -> State:
    """A foot-fixed Pinocchio state from the paper's (theta12, theta23, theta3) and derivatives.

    theta1 and its derivatives follow from theta1 = theta3 - theta23 - theta12.
    """
    th12, th23, th3 = angles
    q = paper_to_q(th12, th23, th3, x_foot, y_foot)
    d12, d23, d3 = rates
    a12, a23, a3 = accelerations
    v = np.array([0.0, 0.0, d3 - d23 - d12, d12, d23])
    a = np.array([0.0, 0.0, a3 - a23 - a12, a12, a23])
    return q, v, a
