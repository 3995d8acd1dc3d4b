"""Physical limits of a planned stance, checked by inverse dynamics (section 3.4).

With the foot fixed at F the equations of motion are ``M a + h = tau + J^T R`` with
``tau = (0, 0, tau_A, tau_knee, tau_hip)``: no actuator drives the planar root's translation,
``tau_A`` is the ankle actuator's torque on the lower leg (counter-clockwise positive) and
``R = (R_x, R_y)`` the ground reaction (world axes). For a planned ``(q, v, a)`` these are five
linear equations in the five unknowns (tau_A, tau_knee, tau_hip, R_x, R_y).

ZMP sign convention (derived in docs/ERRATA.md, tested statically): the massless foot is acted on by
the ground (R at the ZMP, on the ground at ``x_ZMP`` ahead of the ankle) and by the ankle
actuator (``-tau_A``); its moment balance about F is ``x_ZMP R_y - tau_A = 0``, so
``x_ZMP = tau_A / R_y`` and the foot stays flat while ``-l_F2 <= x_ZMP <= l_F1``, i.e.
``-l_F2 R_y <= tau_A <= l_F1 R_y`` (eqs. (29)-(30) with ``T_F = -tau_A`` and (30)'s sign
corrected). Standing still, ``tau_A / R_y = X_G - X_F``.

At take-off both R and tau_A vanish when the take-off accelerations obey the flight's
eqs. (4)-(6); the ZMP and the friction ratio are then evaluated as limits (L'Hopital: ratio of
the time derivatives, from ``computeRNEADerivatives`` and the polynomials' jerk).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pinhop.errors import ConfigurationError
from pinhop.model.robot import Robot, RobotParameters
from pinhop.planning.stance import StancePlan, checked_state

#: Coulomb friction coefficient between foot and ground used by default [-].
DEFAULT_FRICTION = 0.8
#: |R_y| below this fraction of M g at the last sample counts as lift-off (0/0 there) [-].
LIFT_OFF_TOLERANCE = 1e-8
#: Actuated generalized coordinates in the stance: ankle (root rotation), knee, hip.
ACTUATED = (2, 3, 4)
JOINTS = ("ankle", "knee", "hip")


@dataclass(frozen=True)
class ActuatorLimits:
    """Torque and power limits of the three actuators (the paper gives no numbers).

    Attributes:
        ankle_torque: Maximum |tau_A| [N m] (default 100, a smaller drive than knee/hip).
        knee_torque: Maximum |tau_knee| [N m] (default 150; :meth:`from_robot` reads the
            URDF effort limit, the one source the checks use by default).
        hip_torque: Maximum |tau_hip| [N m] (default 150; :meth:`from_robot`: the URDF's).
        ankle_power: Maximum |tau_A theta1dot| [W] (default 1 kW).
        knee_power: Maximum |tau_knee theta12dot| [W] (default 1 kW).
        hip_power: Maximum |tau_hip theta23dot| [W] (default 1 kW).
    """

    ankle_torque: float = 100.0
    knee_torque: float = 150.0
    hip_torque: float = 150.0
    ankle_power: float = 1000.0
    knee_power: float = 1000.0
    hip_power: float = 1000.0

    def __post_init__(self) -> None:
        """Reject non-positive or non-finite limits."""
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"ActuatorLimits.{name} must be positive, got {value}")

    @classmethod
    def from_robot(cls, robot: Robot, **overrides: float) -> ActuatorLimits:
        """The knee and hip torque limits of the URDF (``model.effortLimit``), the rest default.

        The same efforts the simulator saturates at (:func:`pinhop.sim.setup.drive_limits`);
        a joint without a finite effort (inf, or Pinocchio's unset) keeps the default.

        Args:
            robot: The robot.
            **overrides: Other fields to set (e.g. ``ankle_torque``).
        """
        model = robot.model
        efforts = {}
        for joint in ("knee", "hip"):
            effort = float(model.effortLimit[model.joints[model.getJointId(joint)].idx_v])
            if math.isfinite(effort) and effort < 1e300:
                efforts[f"{joint}_torque"] = effort
        return cls(**{**efforts, **overrides})

    @property
    def torques(self) -> tuple[float, float, float]:
        """(ankle, knee, hip) torque limits [N m]."""
        return (self.ankle_torque, self.knee_torque, self.hip_torque)

    @property
    def powers(self) -> tuple[float, float, float]:
        """(ankle, knee, hip) power limits [W]."""
        return (self.ankle_power, self.knee_power, self.hip_power)


def _solve_matrix(jac: np.ndarray, nv: int) -> np.ndarray:
    """Columns of ``[J^T | E]`` so that ``[J^T | E] (R, tau_act) = M a + h``."""
    mat = np.zeros((nv, 2 + len(ACTUATED)))
    mat[:, 0:2] = jac.T
    for k, idx in enumerate(ACTUATED):
        mat[idx, 2 + k] = 1.0
    return mat


def _ankle_jacobian(model: pin.Model, data: pin.Data, frame_id: int) -> np.ndarray:
    jac = pin.getFrameJacobian(model, data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return jac[0:2, :].copy()


def stance_inverse_dynamics(
    robot: Robot,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    data: pin.Data | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Actuator torques and ground reaction that realise ``a`` with the foot fixed.

    Solves ``M a + h = tau + J^T R`` with ``tau[0:2] = 0`` for (R_x, R_y, tau_A, tau_knee,
    tau_hip): five equations, five unknowns.

    Args:
        robot: The robot.
        q: Configuration (foot at its foothold).
        v: Velocity (foot at rest).
        a: Acceleration (foot acceleration zero).
        data: Optional Pinocchio data buffer to reuse.

    Returns:
        ``(tau, R)``: generalized forces ``(0, 0, tau_A, tau_knee, tau_hip)`` [N m] and the
        ground reaction on the lower leg at F, world axes [N].

    Raises:
        ConfigurationError: Malformed or non-finite input.
    """
    q, v, a = checked_state(robot, (q, v, a), "stance state")
    model = robot.model
    data = robot.create_data() if data is None else data
    rhs = pin.rnea(model, data, q, v, a)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    sol = np.linalg.solve(
        _solve_matrix(_ankle_jacobian(model, data, robot.ankle_frame), model.nv), rhs
    )
    tau = np.zeros(model.nv)
    tau[list(ACTUATED)] = sol[2:]
    return tau, sol[0:2].copy()


def _wrench_rate(
    robot: Robot,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    jerk: np.ndarray,
    reaction: np.ndarray,
) -> np.ndarray:
    """d/dt of (R_x, R_y, tau_A, tau_knee, tau_hip) along a trajectory with jerk ``jerk``."""
    model = robot.model
    dtau_dq, dtau_dv, mass = pin.computeRNEADerivatives(model, data, q, v, a)
    mass = np.triu(mass) + np.triu(mass, 1).T
    rhs_rate = dtau_dq @ v + dtau_dv @ a + mass @ jerk
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    pin.updateFramePlacements(model, data)
    jac = _ankle_jacobian(model, data, robot.ankle_frame)
    jac_rate = pin.getFrameJacobianTimeVariation(
        model, data, robot.ankle_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )[0:2, :]
    # d/dt ([J^T | E] x) = rhs'  ->  [J^T | E] x' = rhs' - Jdot^T R
    return np.linalg.solve(_solve_matrix(jac, model.nv), rhs_rate - jac_rate.T @ reaction)


def truncate_ankle_torque(
    tau_A: float | np.ndarray,
    R_y: float | np.ndarray,
    toe_length: float,
    heel_length: float,
) -> float | np.ndarray:
    """The paper's ankle-torque truncation (eqs. (29)-(30), corrected): keep the ZMP in the foot.

    Clamps ``tau_A`` (actuator torque on the lower leg, counter-clockwise positive) to
    ``[-heel_length R_y, toe_length R_y]``; with ``R_y <= 0`` (no contact force) the ankle can
    exert nothing and the result is 0. Works element-wise on arrays.

    Args:
        tau_A: Requested ankle torque [N m].
        R_y: Vertical ground reaction [N].
        toe_length: l_F1, foot length ahead of the ankle [m], positive.
        heel_length: l_F2, foot length behind the ankle [m], positive.

    Returns:
        The truncated torque [N m] (a float for scalar inputs).

    Raises:
        ConfigurationError: Non-finite inputs or non-positive foot lengths.
    """
    for name, value in (("toe_length", toe_length), ("heel_length", heel_length)):
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigurationError(f"truncate_ankle_torque: {name} must be positive, got {value}")
    tau = np.asarray(tau_A, dtype=float)
    normal = np.asarray(R_y, dtype=float)
    if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(normal))):
        raise ConfigurationError(
            f"truncate_ankle_torque: tau_A and R_y must be finite, got {tau_A}, {R_y}"
        )
    support = np.maximum(normal, 0.0)
    out = np.clip(tau, -heel_length * support, toe_length * support)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class LimitCheck:
    """One limit over a stance: its worst sample and the margin left.

    Attributes:
        name: "zmp_toe", "zmp_heel", "friction", "normal_force", "<joint>_torque",
            "<joint>_power". When the stance ends in lift-off, "normal_force" checks
            ``R_y / (1 - t / T_st)`` (``T_st * (-dR_y/dt)`` at T_st), which is positive exactly
            when R_y is and does not vanish at the lift-off the plan intends.
        worst: The worst value of the checked quantity over the samples (units of ``unit``).
        limit: The bound it is compared with.
        margin: Distance from the worst value to the bound, positive when satisfied.
        time: Time of the worst sample [s].
        unit: Unit of ``worst``, ``limit`` and ``margin``.
    """

    name: str
    worst: float
    limit: float
    margin: float
    time: float
    unit: str

    @property
    def satisfied(self) -> bool:
        """True if the limit holds at every sample."""
        return bool(self.margin >= 0.0)

    @property
    def relative_margin(self) -> float:
        """``margin / |limit|`` (NaN for a zero limit)."""
        return self.margin / abs(self.limit) if self.limit != 0.0 else math.nan

    def line(self) -> str:
        """One readable line: name, worst, limit, margin, time, status."""
        status = "ok" if self.satisfied else "VIOLATED"
        return (
            f"{self.name:<14} worst {self.worst:10.4g} {self.unit:<4} limit {self.limit:10.4g} "
            f"margin {self.margin:10.4g} at t = {self.time:.4f} s  {status}"
        )


@dataclass(frozen=True)
class LimitReport:
    """Inverse dynamics of a planned stance, sample by sample, and the limit checks.

    Attributes:
        times: Sample times from 0 to T_st [s], shape (N,).
        torques: (tau_A, tau_knee, tau_hip) per sample [N m], shape (N, 3).
        reaction: Ground reaction (R_x, R_y) per sample [N], shape (N, 2).
        zmp: x_ZMP = tau_A / R_y from the ankle, forward positive [m], shape (N,); at a lift-off
            last sample the limit (L'Hopital); NaN where R_y <= 0 before take-off.
        friction_ratio: |R_x| / R_y per sample [-] (limit at lift-off, NaN where R_y <= 0).
        power: Actuator powers tau_j * joint rate [W], shape (N, 3).
        reaction_rate_takeoff: d(R_x, R_y)/dt at take-off [N/s].
        lift_off: True if R vanishes at take-off (take-off accelerations from eqs. (4)-(6)).
        checks: The limit checks.
    """

    times: np.ndarray
    torques: np.ndarray
    reaction: np.ndarray
    zmp: np.ndarray
    friction_ratio: np.ndarray
    power: np.ndarray
    reaction_rate_takeoff: np.ndarray
    lift_off: bool
    checks: tuple[LimitCheck, ...]

    def check(self, name: str) -> LimitCheck:
        """The check called ``name``."""
        for item in self.checks:
            if item.name == name:
                return item
        raise KeyError(f"no limit check named {name!r}; have {[c.name for c in self.checks]}")

    @property
    def violated(self) -> tuple[str, ...]:
        """Names of the limits that bind (are exceeded at some sample), worst first."""
        bad = sorted((c for c in self.checks if not c.satisfied), key=lambda c: c.relative_margin)
        return tuple(c.name for c in bad)

    @property
    def satisfied(self) -> bool:
        """True if every limit holds at every sample."""
        return not self.violated

    @property
    def tightest(self) -> LimitCheck:
        """The check with the smallest relative margin."""
        return min(self.checks, key=lambda c: c.relative_margin)

    def summary(self) -> str:
        """Readable table of the checks."""
        lines = [c.line() for c in self.checks]
        if self.lift_off:
            rate = self.reaction_rate_takeoff
            lines.append(
                f"lift-off: R -> 0 at take-off, dR/dt = ({rate[0]:.4g}, {rate[1]:.4g}) N/s"
            )
        else:
            end = self.reaction[-1]
            lines.append(f"no lift-off: R(T_st) = ({end[0]:.4g}, {end[1]:.4g}) N")
        return "\n".join(lines)


def _worst(values: np.ndarray, times: np.ndarray, largest: bool) -> tuple[float, float]:
    if values.size == 0 or np.all(np.isnan(values)):
        return math.nan, math.nan
    k = int(np.nanargmax(values) if largest else np.nanargmin(values))
    return float(values[k]), float(times[k])


def stance_wrenches(
    robot: Robot, plan: StancePlan, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse dynamics along a stance plan: (tau_A, tau_knee, tau_hip) and (R_x, R_y).

    Args:
        robot: The robot.
        plan: The planned stance.
        times: Sample times in [0, T_st] [s], shape (N,).

    Returns:
        ``(torques, reaction)`` of shapes (N, 3) [N m] and (N, 2) [N].
    """
    times = np.atleast_1d(np.asarray(times, dtype=float))
    q, v, a = plan.state(times)
    data = robot.create_data()
    torques = np.zeros((times.size, 3))
    reaction = np.zeros((times.size, 2))
    for k in range(times.size):
        tau, force = stance_inverse_dynamics(robot, q[k], v[k], a[k], data)
        torques[k] = tau[list(ACTUATED)]
        reaction[k] = force
    return torques, reaction


def _normal_force_margin(
    r_y: np.ndarray,
    times: np.ndarray,
    duration: float,
    reaction_rate: np.ndarray,
    lift_off: bool,
) -> np.ndarray:
    """R_y compared with a linear release to zero at lift-off (or R_y itself) [N]."""
    if lift_off:
        # R_y -> 0 at take-off by design: compare it with a linear release so that the
        # samples just before lift-off do not fake a vanishing margin; the value at T_st is
        # the limit T_st * (-dR_y/dt)
        release = 1.0 - times / duration
        normal = np.empty_like(r_y)
        normal[:-1] = r_y[:-1] / release[:-1]
        normal[-1] = -reaction_rate[1] * duration
    else:
        normal = r_y
    return normal


def _limit_checks(
    times: np.ndarray,
    zmp: np.ndarray,
    ratio: np.ndarray,
    normal: np.ndarray,
    torques: np.ndarray,
    power: np.ndarray,
    params: RobotParameters,
    limits: ActuatorLimits,
    friction: float,
) -> tuple[LimitCheck, ...]:
    """The worst value of each limited quantity over the samples, with its margin."""
    checks = []
    worst, at = _worst(zmp, times, largest=True)
    checks.append(
        LimitCheck("zmp_toe", worst, params.toe_length, params.toe_length - worst, at, "m")
    )
    worst, at = _worst(zmp, times, largest=False)
    checks.append(
        LimitCheck("zmp_heel", worst, -params.heel_length, worst + params.heel_length, at, "m")
    )
    worst, at = _worst(ratio, times, largest=True)
    checks.append(LimitCheck("friction", worst, friction, friction - worst, at, "-"))
    worst, at = _worst(normal, times, largest=False)
    checks.append(LimitCheck("normal_force", worst, 0.0, worst, at, "N"))
    for k, joint in enumerate(JOINTS):
        worst, at = _worst(np.abs(torques[:, k]), times, largest=True)
        cap = limits.torques[k]
        checks.append(LimitCheck(f"{joint}_torque", worst, cap, cap - worst, at, "N m"))
    for k, joint in enumerate(JOINTS):
        worst, at = _worst(np.abs(power[:, k]), times, largest=True)
        cap = limits.powers[k]
        checks.append(LimitCheck(f"{joint}_power", worst, cap, cap - worst, at, "W"))
    return tuple(checks)


def check_stance_limits(
    robot: Robot,
    plan: StancePlan,
    limits: ActuatorLimits | None = None,
    friction: float = DEFAULT_FRICTION,
    samples: int = 201,
) -> LimitReport:
    """Check a planned stance sample by sample against the physical limits (section 3.4).

    Limits: ZMP inside the foot (``-l_F2 <= x_ZMP <= l_F1``), unilateral contact (R_y > 0
    before take-off), Coulomb friction (``|R_x| <= f R_y``), actuator torques and powers.

    Args:
        robot: The robot (foot lengths from its parameters).
        plan: The planned stance.
        limits: Actuator limits; omitted: the URDF efforts (:meth:`ActuatorLimits.from_robot`).
        friction: Coulomb friction coefficient f [-], positive.
        samples: Number of equally spaced samples over [0, T_st], at least 3.

    Returns:
        The report with the per-sample values and the margins.

    Raises:
        ConfigurationError: Bad ``friction`` or ``samples``.
    """
    limits = ActuatorLimits.from_robot(robot) if limits is None else limits
    if not (math.isfinite(friction) and friction > 0.0):
        raise ConfigurationError(f"friction coefficient must be positive, got {friction}")
    if samples < 3:
        raise ConfigurationError(f"samples must be at least 3, got {samples}")
    params = robot.params
    times = plan.sample_times(samples)
    torques, reaction = stance_wrenches(robot, plan, times)
    _, v, _ = plan.state(times)
    power = torques * v[:, list(ACTUATED)]

    # lift-off: the ratios are 0/0 at the last sample, take the ratio of time derivatives
    q_end, v_end, a_end = (x[-1] for x in plan.state(times))
    rates = _wrench_rate(
        robot,
        robot.create_data(),
        q_end,
        v_end,
        a_end,
        plan.acceleration_rate(times[-1]),
        reaction[-1],
    )
    reaction_rate = rates[0:2].copy()
    ankle_rate = float(rates[2])
    weight = params.total_mass * params.gravity
    lift_off = bool(np.all(np.abs(reaction[-1]) <= LIFT_OFF_TOLERANCE * weight))

    r_y = reaction[:, 1]
    positive = r_y > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        zmp = np.where(positive, torques[:, 0] / r_y, np.nan)
        ratio = np.where(positive, np.abs(reaction[:, 0]) / r_y, np.nan)
    if lift_off:
        if reaction_rate[1] < 0.0:
            zmp[-1] = ankle_rate / reaction_rate[1]
            ratio[-1] = abs(reaction_rate[0] / reaction_rate[1])
        else:
            zmp[-1] = ratio[-1] = math.nan

    normal = _normal_force_margin(r_y, times, plan.duration, reaction_rate, lift_off)
    checks = _limit_checks(times, zmp, ratio, normal, torques, power, params, limits, friction)
    return LimitReport(
        times=times,
        torques=torques,
        reaction=reaction,
        zmp=zmp,
        friction_ratio=ratio,
        power=power,
        reaction_rate_takeoff=reaction_rate,
        lift_off=lift_off,
        checks=tuple(checks),
    )
