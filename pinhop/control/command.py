"""The controller's answer: a joint command (feed-forward torque plus a PD law)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pinhop.control.observation import ANKLE, wrap_angle
from pinhop.errors import ConfigurationError

_FIELDS = ("tau_ff", "q_ref", "v_ref", "kp", "kd")


def _pair(name: str, value: object) -> tuple[float, float]:
    try:
        lo, hi = (float(b) for b in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(
            f"JointCommand.{name} must be two numbers (lo, hi), got {value!r}"
        ) from exc
    return lo, hi


def validated_zmp_window(owner: str, value: object) -> tuple[float, float] | None:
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
        object.__setattr__(self, "zmp_window", validated_zmp_window("JointCommand", zmp_window))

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
