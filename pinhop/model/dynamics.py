"""Generic Pinocchio helpers for planar robots: COM, centroidal momentum, contact Jacobians.

Nothing here is specific to the hopper; the tests also run these on a robot shipped by
example-robot-data.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def com_state(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray | None = None,
    a: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """COM position, velocity and acceleration in the world frame [m, m/s, m/s^2]."""
    nv = model.nv
    v = np.zeros(nv) if v is None else v
    a = np.zeros(nv) if a is None else a
    pin.centerOfMass(model, data, q, v, a)
    return data.com[0].copy(), data.vcom[0].copy(), data.acom[0].copy()


def centroidal_momentum(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Linear [kg m/s] and angular [kg m^2/s] momentum about the COM, world-aligned axes."""
    h = pin.computeCentroidalMomentum(model, data, q, v)
    return h.linear.copy(), h.angular.copy()


def centroidal_momentum_rate(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, a: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Time derivative of the centroidal momentum (linear [N], angular [N m])."""
    pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a)
    return data.dhg.linear.copy(), data.dhg.angular.copy()


def centroidal_momentum_matrix(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """The 6 x nv centroidal momentum matrix A_G(q) (``h_G = A_G v``), via ``ccrba``."""
    return pin.ccrba(model, data, q, np.zeros(model.nv)).copy()


def point_jacobian(
    model: pin.Model, data: pin.Data, q: np.ndarray, frame_id: int, plane: tuple[int, int] = (0, 1)
) -> np.ndarray:
    """Jacobian of a frame's origin velocity in world axes, rows restricted to ``plane``.

    Returns a ``len(plane) x nv`` matrix; ``plane = (0, 1)`` gives the X-Y plane rows.
    """
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jac = pin.getFrameJacobian(model, data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return jac[list(plane), :].copy()


def point_bias_acceleration(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray,
    frame_id: int,
    plane: tuple[int, int] = (0, 1),
) -> np.ndarray:
    """Acceleration of a frame's origin at zero joint acceleration (Jdot v), world axes."""
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    acc = pin.getFrameClassicalAcceleration(
        model, data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )
    return np.asarray(acc.linear)[list(plane)].copy()


def point_position(
    model: pin.Model, data: pin.Data, q: np.ndarray, frame_id: int
) -> np.ndarray:
    """World position of a frame's origin [m]."""
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[frame_id].translation.copy()


def floating_base_inverse_dynamics(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray,
    joint_acceleration: np.ndarray,
    base_dofs: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint torques that give ``joint_acceleration`` to a robot whose base is unactuated.

    Splits ``M a + h = (0, tau)`` into base rows (which fix the base acceleration) and joint
    rows (which give the torques): the computed torque of a flying robot.

    Args:
        model: Pinocchio model whose first ``base_dofs`` velocity entries are unactuated.
        data: Its data buffer.
        q: Configuration.
        v: Velocity.
        joint_acceleration: Accelerations of the actuated entries ``v[base_dofs:]``.
        base_dofs: Number of unactuated velocity entries at the front of ``v``.

    Returns:
        ``(tau_joints, a)``: the actuated torques and the full acceleration ``a``.
    """
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    bias = pin.nonLinearEffects(model, data, q, v)
    n = base_dofs
    a_joint = np.asarray(joint_acceleration, dtype=float)
    a_base = -np.linalg.solve(mass[:n, :n], mass[:n, n:] @ a_joint + bias[:n])
    tau = mass[n:, :n] @ a_base + mass[n:, n:] @ a_joint + bias[n:]
    return tau, np.concatenate([a_base, a_joint])
