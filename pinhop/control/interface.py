"""The controller interface: an observation in, joint commands out, for any physics engine.

A controller sees an :class:`Observation` (time, Pinocchio ``q, v`` in the URDF's
coordinates, and what the foot senses of the ground) and answers with a
:class:`JointCommand` for the three actuated joints, ordered (ankle, knee, hip):

* ankle: the lower leg's absolute angle ``theta1 = atan2(q[3], q[2])``, rate ``v[2]``.
  The foot is massless, so the ankle torque only acts through a foot standing on the
  ground: a backend applies it (to ``tau[2]``) in stance and drops it in flight.
* knee: ``theta12 = q[4]``, rate ``v[3]``; hip: ``theta23 = q[5]``, rate ``v[4]``.

The command is a feed-forward torque plus a PD law around references,
``tau = tau_ff + kp (q_ref - q) + kd (v_ref - v)``, evaluated by the backend as if it ran in
the actuator (as the servo drives of real robots do). Handing the gains to the backend
instead of a bare torque lets a simulator treat the stiff PD terms implicitly, and lets it
interpolate the references within a control period (``q_ref + v_ref (t - time)``). A backend
that only takes torques calls :meth:`JointCommand.torque` at every step.

A controller may also hand over its commands for a whole stretch of time as a
:class:`CommandSchedule` (a :class:`ReferenceTable` of the phase, the gains, the ZMP window
and an optional :class:`SinkageCompensation`): a :class:`ScheduledController`. A backend
then evaluates the commands itself at every step and calls back only at contact events and
when the schedule expires; pinhop's compiled backend (:mod:`pinhop.sim.native`) needs this.

Nothing here depends on pinhop's simulator: :class:`Controller` is a Protocol, and the two
helpers :func:`joint_positions` and :func:`joint_velocities` are all a foreign loop needs.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from pinhop.errors import ConfigurationError
from pinhop.validation import check_fields

#: Names of the actuated joints, in the order of every array of a :class:`JointCommand`.
JOINT_NAMES = ("ankle", "knee", "hip")
ANKLE, KNEE, HIP = 0, 1, 2
#: Index in Pinocchio's ``v`` (and ``tau``) of each actuated joint (ankle, knee, hip).
VELOCITY_INDICES = (2, 3, 4)


def joint_positions(q: np.ndarray) -> np.ndarray:
    """Actuated joint angles (theta1, theta12, theta23) [rad] from a Pinocchio ``q``."""
    return np.array([math.atan2(q[3], q[2]), q[4], q[5]])


def joint_velocities(v: np.ndarray) -> np.ndarray:
    """Actuated joint rates (theta1dot, theta12dot, theta23dot) [rad/s] from a Pinocchio ``v``."""
    return np.array([v[2], v[3], v[4]])


def wrap_angle(angle: float) -> float:
    """An angle difference brought into [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class ContactInfo:
    """What the foot senses of the ground at one instant.

    Attributes:
        in_contact: True while the ground carries the foot (stance), False in flight.
        foot: World position (X_F, Y_F) of the ankle point F [m], shape (2,).
        force: Ground reaction force R = (R_x, R_y) on the foot, world axes [N], shape (2,);
            zero in flight. A simulator reports the force of the current state.
        zmp: Zero-moment point ahead of the ankle along the ground, ``tau_A / R_y`` [m] for
            the last ankle torque applied; None in flight or while R_y vanishes.
    """

    in_contact: bool
    foot: np.ndarray
    force: np.ndarray
    zmp: float | None = None


@dataclass(frozen=True, slots=True)
class Observation:
    """The controller's input.

    Attributes:
        time: Time [s].
        q: Pinocchio configuration ``(X_F, Y_F, cos theta1, sin theta1, theta12, theta23)``
            (nq = 6). Read-only: a backend may hand over its own buffer.
        v: Pinocchio velocity ``(vx, vy, theta1dot, theta12dot, theta23dot)`` (nv = 5),
            ``(vx, vy)`` the ankle velocity in the lower-leg frame. Read-only.
        contact: Contact information of the foot.
    """

    time: float
    q: np.ndarray
    v: np.ndarray
    contact: ContactInfo


_FIELDS = ("tau_ff", "q_ref", "v_ref", "kp", "kd")


def _pair(name: str, value: object) -> tuple[float, float]:
    try:
        lo, hi = (float(b) for b in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(
            f"JointCommand.{name} must be two numbers (lo, hi), got {value!r}"
        ) from exc
    return lo, hi


def _zmp_window(owner: str, value: object) -> tuple[float, float] | None:
    """A validated (lo, hi) ZMP window [m], lo <= 0 <= hi, or None."""
    if value is None:
        return None
    lo, hi = _pair("zmp_window", value)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= 0.0 <= hi):
        raise ConfigurationError(
            f"{owner}.zmp_window must be finite with lo <= 0 <= hi [m], got ({lo}, {hi})"
        )
    return (lo, hi)


def _vector3(name: str, value: Sequence[float] | np.ndarray | float) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(
            f"JointCommand.{name} must be numbers (ankle, knee, hip), got {value!r}"
        ) from exc
    if array.shape == ():
        array = np.full(3, float(array))
    if array.shape != (3,):
        raise ConfigurationError(
            f"JointCommand.{name} must hold 3 values (ankle, knee, hip), got shape {array.shape}"
        )
    if not np.isfinite(array).all():
        raise ConfigurationError(f"JointCommand.{name} must be finite, got {array}")
    return array


@dataclass(frozen=True, slots=True, init=False)
class JointCommand:
    """Feed-forward torques, references and PD gains of the ankle, knee and hip.

    Every array holds 3 values ordered (ankle, knee, hip) (:data:`JOINT_NAMES`); a scalar is
    broadcast to all three. The torque of joint i is
    ``tau_ff[i] + kp[i] (q_ref[i] - q[i]) + kd[i] (v_ref[i] - v[i])``, the ankle's position
    error wrapped into [-pi, pi). The ankle's final torque is then clipped to
    ``ankle_torque_bounds`` when given (the ZMP truncation of section 3.4: with R_y the
    measured normal force, ``(-l_F2 R_y, l_F1 R_y)`` keeps the ZMP inside the foot).

    Attributes:
        tau_ff: Feed-forward torques [N m].
        q_ref: Reference angles (theta1, theta12, theta23) [rad].
        v_ref: Reference rates [rad/s].
        kp: Proportional gains [N m/rad], >= 0.
        kd: Derivative gains [N m s/rad], >= 0.
        ankle_torque_bounds: Optional (lo, hi) bound of the ankle torque [N m], lo <= hi.
        zmp_window: Optional (lo, hi) ZMP window ahead of the ankle [m], lo <= 0 <= hi; a
            backend clips the ankle torque to ``(lo R_y, hi R_y)`` with its current normal
            force (see :meth:`clip_ankle`), e.g. ``(-l_F2, l_F1)``.
    """

    tau_ff: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    ankle_torque_bounds: tuple[float, float] | None
    zmp_window: tuple[float, float] | None

    def __init__(
        self,
        tau_ff: Sequence[float] | np.ndarray | float = 0.0,
        q_ref: Sequence[float] | np.ndarray | float = 0.0,
        v_ref: Sequence[float] | np.ndarray | float = 0.0,
        kp: Sequence[float] | np.ndarray | float = 0.0,
        kd: Sequence[float] | np.ndarray | float = 0.0,
        ankle_torque_bounds: tuple[float, float] | None = None,
        zmp_window: tuple[float, float] | None = None,
    ) -> None:
        """Validate and store the command (raises :class:`ConfigurationError`)."""
        values = [
            (value, value, value) if isinstance(value, float | int) else value
            for value in (tau_ff, q_ref, v_ref, kp, kd)
        ]
        try:
            # Fast path (the common case in a control loop): five 3-vectors at once.
            stack = np.array(values, dtype=float)
        except (ValueError, TypeError):
            stack = None
        if stack is None or stack.shape != (5, 3):
            stack = np.stack(
                [
                    _vector3(name, value)
                    for name, value in zip(_FIELDS, values, strict=True)
                ]
            )
        if not np.isfinite(stack).all():
            for name, row in zip(_FIELDS, stack, strict=True):
                _vector3(name, row)
        if stack[3:].min() < 0.0:
            raise ConfigurationError(
                f"JointCommand gains must be >= 0, got kp = {stack[3]}, kd = {stack[4]}"
            )
        if ankle_torque_bounds is not None:
            lo, hi = _pair("ankle_torque_bounds", ankle_torque_bounds)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ConfigurationError(
                    "JointCommand.ankle_torque_bounds must be finite with lo <= hi, "
                    f"got ({lo}, {hi})"
                )
            ankle_torque_bounds = (lo, hi)
        stack.flags.writeable = False
        object.__setattr__(self, "tau_ff", stack[0])
        object.__setattr__(self, "q_ref", stack[1])
        object.__setattr__(self, "v_ref", stack[2])
        object.__setattr__(self, "kp", stack[3])
        object.__setattr__(self, "kd", stack[4])
        object.__setattr__(self, "ankle_torque_bounds", ankle_torque_bounds)
        object.__setattr__(self, "zmp_window", _zmp_window("JointCommand", zmp_window))

    @classmethod
    def from_trusted(
        cls,
        tau_ff: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        kp: np.ndarray,
        kd: np.ndarray,
        ankle_torque_bounds: tuple[float, float] | None = None,
        zmp_window: tuple[float, float] | None = None,
    ) -> JointCommand:
        """Build a command from float arrays of shape (3,) without validating them.

        For controllers in a hot loop whose arrays are finite by construction (each call of
        the validating constructor costs several microseconds). The arrays are made
        read-only, not copied: do not reuse them.
        """
        command = object.__new__(cls)
        for name, value in (
            ("tau_ff", tau_ff), ("q_ref", q_ref), ("v_ref", v_ref), ("kp", kp), ("kd", kd)
        ):
            value.flags.writeable = False
            object.__setattr__(command, name, value)
        object.__setattr__(command, "ankle_torque_bounds", ankle_torque_bounds)
        object.__setattr__(command, "zmp_window", zmp_window)
        return command

    @classmethod
    def zero(cls) -> JointCommand:
        """No torque at all (limp joints)."""
        return cls()

    def position_error(self, q_joint: np.ndarray) -> np.ndarray:
        """``q_ref - q`` [rad], the ankle's entry wrapped into [-pi, pi)."""
        error = self.q_ref - np.asarray(q_joint, dtype=float)
        error[ANKLE] = wrap_angle(error[ANKLE])
        return error

    def unclipped_torque(self, q_joint: np.ndarray, v_joint: np.ndarray) -> np.ndarray:
        """The PD + feed-forward torques before the ankle bound [N m]."""
        return (
            self.tau_ff
            + self.kp * self.position_error(q_joint)
            + self.kd * (self.v_ref - np.asarray(v_joint, dtype=float))
        )

    def clip_ankle(self, ankle_torque: float, normal_force: float | None = None) -> float:
        """The ankle torque clipped to the command's bounds [N m].

        A backend that knows its current normal force ``R_y`` [N] passes it: with a
        :attr:`zmp_window`, the torque is then clipped to ``zmp_window * max(R_y, 0)``, the
        ZMP truncation of section 3.4 evaluated with the force of this very step (right
        however long the command is held, e.g. at a fixed control period), and
        :attr:`ankle_torque_bounds` (computed by the controller from the force it observed)
        is not used. Otherwise the torque is clipped to :attr:`ankle_torque_bounds`.
        """
        if self.zmp_window is not None and normal_force is not None:
            r_y = max(float(normal_force), 0.0)
            lo, hi = self.zmp_window[0] * r_y, self.zmp_window[1] * r_y
        elif self.ankle_torque_bounds is not None:
            lo, hi = self.ankle_torque_bounds
        else:
            return ankle_torque
        return min(max(ankle_torque, lo), hi)

    def torque(self, q_joint: np.ndarray, v_joint: np.ndarray) -> np.ndarray:
        """Joint torques (ankle, knee, hip) [N m] at joint angles and rates.

        Args:
            q_joint: (theta1, theta12, theta23) [rad] (see :func:`joint_positions`).
            v_joint: Their rates [rad/s] (see :func:`joint_velocities`).

        Returns:
            ``tau_ff + kp (q_ref - q) + kd (v_ref - v)``, the ankle's entry clipped to
            :attr:`ankle_torque_bounds`.
        """
        tau = self.unclipped_torque(q_joint, v_joint)
        tau[ANKLE] = self.clip_ankle(float(tau[ANKLE]))
        return tau


@runtime_checkable
class Controller(Protocol):
    """What a backend drives: observations in, joint commands out."""

    def reset(self, observation: Observation) -> None:
        """Start a run from ``observation`` (clears any state of a previous run)."""
        ...

    def command(self, observation: Observation) -> JointCommand:
        """The joint command to apply from ``observation.time`` until the next call."""
        ...


class ReferenceTable:
    """Joint references of one phase, tabulated on a uniform grid from 0 to ``duration``.

    Between grid points the angles are cubic Hermite (from the angles and rates at both
    ends), the rates and feed-forward torques linear. Beyond ``duration`` the final angles
    and torques are held at zero rate; before 0 the first point applies.

    Args:
        duration: Length of the phase [s], >= 0.
        step: Grid step [s], > 0 (``duration / (n - 1)`` for n points).
        q_ref: Angles (theta1, theta12, theta23) [rad], shape (n, 3), n >= 2.
        v_ref: Their rates [rad/s], shape (n, 3).
        tau_ff: Feed-forward torques (ankle, knee, hip) [N m], shape (n, 3).
    """

    __slots__ = ("duration", "step", "rows", "_rows")

    def __init__(
        self,
        duration: float,
        step: float,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        tau_ff: np.ndarray,
    ) -> None:
        arrays = [np.asarray(a, dtype=float) for a in (q_ref, v_ref, tau_ff)]
        n = arrays[0].shape[0] if arrays[0].ndim == 2 else 0
        for name, array in zip(("q_ref", "v_ref", "tau_ff"), arrays, strict=True):
            if array.shape != (n, 3) or n < 2:
                raise ConfigurationError(
                    f"ReferenceTable.{name} must have shape (n, 3) with n >= 2, got {array.shape}"
                )
            if not np.isfinite(array).all():
                raise ConfigurationError(f"ReferenceTable.{name} must be finite")
        if not (math.isfinite(duration) and duration >= 0.0):
            raise ConfigurationError(f"ReferenceTable.duration must be >= 0 s, got {duration}")
        if not (math.isfinite(step) and step > 0.0):
            raise ConfigurationError(f"ReferenceTable.step must be > 0 s, got {step}")
        self.duration = float(duration)
        self.step = float(step)
        # one row per grid point: q_ref, step * v_ref (the Hermite tangents), v_ref, tau_ff
        rows = np.concatenate([arrays[0], self.step * arrays[1], arrays[1], arrays[2]], axis=1)
        rows.flags.writeable = False
        #: The table as an (n, 12) array, what a compiled backend reads.
        self.rows = rows
        # Python-float rows for :meth:`at`, called at every control step: plain float
        # arithmetic on 9 numbers beats a dozen numpy operations on (3,) arrays.
        self._rows: list[list[float]] = rows.tolist()

    @property
    def q_ref(self) -> np.ndarray:
        """Angles at the grid points [rad], shape (n, 3) (read-only)."""
        return self.rows[:, 0:3]

    @property
    def v_ref(self) -> np.ndarray:
        """Rates at the grid points [rad/s], shape (n, 3) (read-only)."""
        return self.rows[:, 6:9]

    @property
    def tau_ff(self) -> np.ndarray:
        """Feed-forward torques at the grid points [N m], shape (n, 3) (read-only)."""
        return self.rows[:, 9:12]

    @classmethod
    def constant(cls, q_ref: np.ndarray) -> ReferenceTable:
        """A table that holds ``q_ref`` at zero rate and zero feed-forward torque."""
        q = np.asarray(q_ref, dtype=float).reshape(1, 3)
        zeros = np.zeros((2, 3))
        return cls(0.0, 1.0, np.repeat(q, 2, axis=0), zeros, zeros)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """References ``(q_ref, v_ref, tau_ff)`` at phase time ``t`` [s]."""
        rows = self._rows
        n = len(rows)
        if t >= self.duration:
            last = rows[-1]
            out = np.array(last[0:3] + [0.0, 0.0, 0.0] + last[9:12])
            return out[0:3], out[3:6], out[6:9]
        s = max(t, 0.0) / self.step
        i = min(int(s), n - 2)
        w = s - i
        w2 = w * w
        w3 = w2 * w
        h00 = 2 * w3 - 3 * w2 + 1
        h10 = w3 - 2 * w2 + w
        h01 = -2 * w3 + 3 * w2
        h11 = w3 - w2
        u = 1 - w
        a, b = rows[i], rows[i + 1]
        out = np.array([
            h00 * a[0] + h10 * a[3] + h01 * b[0] + h11 * b[3],
            h00 * a[1] + h10 * a[4] + h01 * b[1] + h11 * b[4],
            h00 * a[2] + h10 * a[5] + h01 * b[2] + h11 * b[5],
            u * a[6] + w * b[6],
            u * a[7] + w * b[7],
            u * a[8] + w * b[8],
            u * a[9] + w * b[9],
            u * a[10] + w * b[10],
            u * a[11] + w * b[11],
        ])
        return out[0:3], out[3:6], out[6:9]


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


class CommandSchedule:
    """A controller's commands over a stretch of time, as a table a backend can run alone.

    For an observation at time ``t`` the command is: the references of :attr:`table` at
    phase time ``t - start``, shifted by :attr:`sinkage` when given, with the gains ``kp,
    kd`` and the ZMP window (the ankle torque bounds then follow from the observed normal
    force, see :meth:`command`). A :class:`ScheduledController` promises that its
    :meth:`~JointCommand` answers equal the schedule's up to the next touch-down or take-off
    and before the time :attr:`expires_at`. A backend that knows this
    (pinhop's compiled one) runs the schedule at every integrator step without calling back
    into Python, and asks for a new schedule at each contact event or expiry.

    Args:
        start: Time of phase time 0 [s].
        table: Tabulated references.
        kp: Proportional gains (ankle, knee, hip) [N m/rad], shape (3,).
        kd: Derivative gains [N m s/rad], shape (3,).
        zmp_window: Optional (lo, hi) ZMP window ahead of the ankle [m] (lo <= 0 <= hi).
        sinkage: Optional sinkage compensation.
        expires_at: Time [s] from which the schedule no longer applies (inf: until the next
            contact event). A backend ends an integrator step exactly there, so that the
            controller's switch (e.g. from the stance references to the next flight's) is not
            quantised to the step grid; the controller compares ``time >= expires_at`` with
            this very number.
    """

    __slots__ = ("start", "table", "kp", "kd", "zmp_window", "sinkage", "expires_at",
                 "_native")
    start: float
    table: ReferenceTable
    kp: np.ndarray
    kd: np.ndarray
    zmp_window: tuple[float, float] | None
    sinkage: SinkageCompensation | None
    expires_at: float
    _native: np.ndarray | None

    def __init__(
        self,
        start: float,
        table: ReferenceTable,
        kp: np.ndarray,
        kd: np.ndarray,
        zmp_window: tuple[float, float] | None = None,
        sinkage: SinkageCompensation | None = None,
        expires_at: float = math.inf,
    ) -> None:
        if not math.isfinite(start):
            raise ConfigurationError(f"CommandSchedule.start must be finite, got {start}")
        if math.isnan(expires_at):
            raise ConfigurationError("CommandSchedule.expires_at must not be NaN")
        gains = [np.asarray(g, dtype=float) for g in (kp, kd)]
        for name, gain in zip(("kp", "kd"), gains, strict=True):
            if gain.shape != (3,) or not np.isfinite(gain).all() or gain.min() < 0.0:
                raise ConfigurationError(
                    f"CommandSchedule.{name} must be 3 finite gains >= 0, got {gain}"
                )
            gain.flags.writeable = False
        zmp_window = _zmp_window("CommandSchedule", zmp_window)
        # immutable once built (a backend may cache what it derives from a schedule)
        for name, value in (
            ("start", float(start)), ("table", table), ("kp", gains[0]), ("kd", gains[1]),
            ("zmp_window", zmp_window), ("sinkage", sinkage),
            ("expires_at", float(expires_at)), ("_native", None),
        ):
            object.__setattr__(self, name, value)

    def __setattr__(self, name: str, value: object) -> None:
        """Refuse: a schedule is immutable (build a new one instead)."""
        raise AttributeError(f"CommandSchedule is immutable: cannot set {name!r}")

    def expired(self, time: float) -> bool:
        """True when the schedule no longer applies at ``time`` [s]."""
        return time >= self.expires_at

    def command(self, observation: Observation) -> JointCommand:
        """The command for ``observation`` (see the class doc)."""
        q_ref, v_ref, tau_ff = self.table.at(observation.time - self.start)
        if self.sinkage is not None:
            q_ref, v_ref = self.sinkage.apply(observation.q, q_ref, v_ref)
        window = self.zmp_window
        bounds = None
        if window is not None:
            r_y = max(float(observation.contact.force[1]), 0.0)
            bounds = (window[0] * r_y, window[1] * r_y)
        return JointCommand.from_trusted(tau_ff, q_ref, v_ref, self.kp, self.kd, bounds, window)


@runtime_checkable
class ScheduledController(Controller, Protocol):
    """A controller that can also hand over its commands as a :class:`CommandSchedule`.

    The promise: for every observation after ``schedule(observation)`` up to the next
    touch-down or take-off and before the schedule expires, :meth:`command` returns what
    the schedule's :meth:`CommandSchedule.command` returns.
    """

    def schedule(self, observation: Observation) -> CommandSchedule:
        """The schedule that applies from ``observation`` on."""
        ...


@dataclass(frozen=True)
class HoldPostureController:
    """PD about a fixed posture (ankle, knee, hip angles), with the ZMP truncation.

    A minimal controller: it holds ``posture`` with gains ``kp, kd`` and, when
    ``foot_length = (l_F1, l_F2)`` is given, bounds the ankle torque to
    ``(-l_F2 R_y, l_F1 R_y)`` from the measured normal force. Useful to stand the robot, to
    drop it, and to test a backend.

    Attributes:
        posture: Target (theta1, theta12, theta23) [rad].
        kp: Proportional gains [N m/rad] (scalar or 3 values).
        kd: Derivative gains [N m s/rad] (scalar or 3 values).
        foot_length: (l_F1, l_F2) [m] for the ZMP truncation; None to skip it.
    """

    posture: tuple[float, float, float]
    kp: float | tuple[float, float, float] = 400.0
    kd: float | tuple[float, float, float] = 40.0
    foot_length: tuple[float, float] | None = None

    def reset(self, observation: Observation) -> None:
        """Nothing to reset: the controller has no state."""

    def schedule(self, observation: Observation) -> CommandSchedule:
        """The posture held for as long as the run lasts (one schedule, built once)."""
        return self._schedule

    @functools.cached_property
    def _schedule(self) -> CommandSchedule:
        command = JointCommand(q_ref=self.posture, kp=self.kp, kd=self.kd)  # validates
        window = None
        if self.foot_length is not None:
            window = (-self.foot_length[1], self.foot_length[0])
        # a constant table: its start time does not matter
        return CommandSchedule(
            0.0, ReferenceTable.constant(command.q_ref), command.kp, command.kd, window
        )

    def command(self, observation: Observation) -> JointCommand:
        """PD about :attr:`posture`, ankle torque bounded by the ZMP condition."""
        return self.schedule(observation).command(observation)
