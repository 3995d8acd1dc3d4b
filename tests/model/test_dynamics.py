"""The generic Pinocchio helpers of pinhop.model.dynamics against independent computations.

They run on example-robot-data's double pendulum (fixed and free-flyer root) and on the
hopper (fixture ``generic_model``), so they are not tuned to one model. The references are
finite differences along curves built with pin.integrate, Pinocchio's forward kinematics
summed body by body, and pin.jacobianCenterOfMass, never the helper's own algorithm.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pinocchio as pin
import pytest
from modelhelpers import assert_batch_close

from pinhop.model.dynamics import (
    centroidal_momentum,
    centroidal_momentum_matrix,
    centroidal_momentum_rate,
    com_state,
    point_bias_acceleration,
    point_jacobian,
    point_position,
)
from pinhop.model.robot import Robot

N_STATES = 200
# Helper vs another exact algorithm in double precision: agreement to ~1e-15 relative;
# 1e-10 (the bound) leaves 1e5 of margin.
EXACT_RTOL = 1e-10
# Five-point central differences with h = 1e-3 on motions with rates ~1 rad/s and links
# <= 0.7 m: truncation h^4/30 x fifth derivative ~ 1e-12 .. 1e-10 of the scale, rounding
# 1e-16 / h (first) or 1e-16 / h^2 (second derivatives) ~ 1e-10. 1e-7 keeps margin and
# is far below any real mistake (a wrong frame or a missing term is O(1) relative).
FD_RTOL = 1e-7
H = 1e-3
FD_STEPS = (2.0, 1.0, -1.0, -2.0)
FIRST_DERIVATIVE = np.array([-1.0, 8.0, -8.0, 1.0]) / (12 * H)
SECOND_DERIVATIVE = np.array([-1.0, 16.0, 16.0, -1.0, -30.0]) / (12 * H**2)  # last: f(0)


def _random_states(
    model: pin.Model, seed: int = 42
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Seeded (q, v, a) on the model's configuration manifold (built with pin.integrate)."""
    rng = np.random.default_rng(seed)
    q0 = pin.neutral(model)
    for _ in range(N_STATES):
        yield (
            pin.integrate(model, q0, rng.normal(size=model.nv)),
            rng.normal(size=model.nv),
            rng.normal(size=model.nv),
        )


def _curve(
    model: pin.Model, q: np.ndarray, v: np.ndarray, a: np.ndarray, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """A curve through (q, v, a) at t = 0: q(t) = integrate(q, u(t)), u = v t + a t^2 / 2.

    Its velocity is dIntegrate/du(q, u) u'(t) (Pinocchio's tangent convention); at t = 0 the
    Jacobian is the identity and its time derivative along u' is zero, so the curve has
    exactly the velocity v and acceleration a there.
    """
    u = v * t + a * t**2 / 2
    jac = pin.dIntegrate(model, q, u, pin.ArgumentPosition.ARG1)
    return pin.integrate(model, q, u), jac @ (v + a * t)


def _body_frames(model: pin.Model) -> list[int]:
    """Every frame attached to a moving joint."""
    return [i for i, f in enumerate(model.frames) if f.parentJoint > 0]


def _total_mass(model: pin.Model) -> float:
    return sum(model.inertias[i].mass for i in range(1, model.njoints))


def test_com_position_and_velocity(generic_model: pin.Model) -> None:
    """com_state equals the mass-weighted sum of body COMs, and Jcom v."""
    model, data, ref = generic_model, generic_model.createData(), generic_model.createData()
    total = _total_mass(model)
    got: dict[str, list] = {"com": [], "by_body": [], "vcom": [], "jcom_v": []}
    for q, v, a in _random_states(model):
        com, vcom, _ = com_state(model, data, q, v, a)
        pin.forwardKinematics(model, ref, q)
        got["com"].append(com)
        got["by_body"].append(
            sum(
                model.inertias[i].mass * ref.oMi[i].act(model.inertias[i].lever)
                for i in range(1, model.njoints)
            )
            / total
        )
        got["vcom"].append(vcom)
        got["jcom_v"].append(pin.jacobianCenterOfMass(model, ref, q) @ v)
    assert_batch_close(got["com"], got["by_body"], EXACT_RTOL, "COM position vs sum of body COMs")
    assert_batch_close(got["vcom"], got["jcom_v"], EXACT_RTOL, "COM velocity vs Jcom v")


def test_com_state_defaults_to_rest(generic_model: pin.Model) -> None:
    """Without v and a, the COM velocity and acceleration are those of a robot at rest."""
    model, data = generic_model, generic_model.createData()
    q = next(_random_states(model))[0]
    _, vcom, acom = com_state(model, data, q)
    np.testing.assert_array_equal(vcom, 0.0, err_msg="COM velocity at rest")
    np.testing.assert_array_equal(acom, 0.0, err_msg="COM acceleration at rest")


def test_com_derivatives_by_finite_differences(generic_model: pin.Model) -> None:
    """The COM velocity and acceleration of com_state are time derivatives along a curve."""
    model, data = generic_model, generic_model.createData()
    got: dict[str, list] = {"vcom": [], "vcom_fd": [], "acom": [], "acom_fd": []}
    for q, v, a in _random_states(model, seed=1):
        _, vcom, acom = com_state(model, data, q, v, a)
        states = [com_state(model, data, *_curve(model, q, v, a, k * H)) for k in FD_STEPS]
        got["vcom"].append(vcom)
        got["acom"].append(acom)
        got["vcom_fd"].append(
            sum(w * st[0] for w, st in zip(FIRST_DERIVATIVE, states, strict=True))
        )
        got["acom_fd"].append(
            sum(w * st[1] for w, st in zip(FIRST_DERIVATIVE, states, strict=True))
        )
    assert_batch_close(got["vcom"], got["vcom_fd"], FD_RTOL, "COM velocity vs d com/dt")
    assert_batch_close(got["acom"], got["acom_fd"], FD_RTOL, "COM acceleration vs d vcom/dt")


def test_centroidal_momentum_body_by_body(generic_model: pin.Model) -> None:
    """h_G equals the sum of body momenta moved to the COM, M vcom, and A_G v (ccrba)."""
    model, data, ref = generic_model, generic_model.createData(), generic_model.createData()
    total = _total_mass(model)
    got: dict[str, list] = {k: [] for k in ("lin", "ang", "lin_ref", "ang_ref", "m_vcom")}
    got.update(h=[], ag_v=[])
    for q, v, _ in _random_states(model, seed=2):
        linear, angular = centroidal_momentum(model, data, q, v)
        pin.forwardKinematics(model, ref, q, v)
        about_origin = pin.Force.Zero()
        for i in range(1, model.njoints):
            about_origin += ref.oMi[i].act(model.inertias[i] * ref.v[i])
        com = pin.centerOfMass(model, ref, q)
        got["lin"].append(linear)
        got["ang"].append(angular)
        got["lin_ref"].append(about_origin.linear)
        got["ang_ref"].append(about_origin.angular - np.cross(com, about_origin.linear))
        got["m_vcom"].append(total * com_state(model, ref, q, v)[1])
        a_g = centroidal_momentum_matrix(model, data, q)
        assert a_g.shape == (6, model.nv), f"A_G shape {a_g.shape}"
        got["h"].append(np.concatenate([linear, angular]))
        got["ag_v"].append(a_g @ v)
    assert_batch_close(got["lin"], got["lin_ref"], EXACT_RTOL, "linear momentum vs sum over bodies")
    assert_batch_close(
        got["ang"], got["ang_ref"], EXACT_RTOL, "angular momentum about G vs sum over bodies"
    )
    assert_batch_close(got["lin"], got["m_vcom"], EXACT_RTOL, "linear momentum vs M vcom")
    assert_batch_close(got["ag_v"], got["h"], EXACT_RTOL, "A_G v vs centroidal momentum")


def test_centroidal_momentum_rate_by_finite_differences(generic_model: pin.Model) -> None:
    """centroidal_momentum_rate is the time derivative of centroidal_momentum along a curve."""
    model, data = generic_model, generic_model.createData()
    total = _total_mass(model)
    got: dict[str, list] = {k: [] for k in ("f", "f_fd", "t", "t_fd", "m_acom")}
    for q, v, a in _random_states(model, seed=3):
        force, torque = centroidal_momentum_rate(model, data, q, v, a)
        around = [
            centroidal_momentum(model, data, *_curve(model, q, v, a, k * H)) for k in FD_STEPS
        ]
        got["f"].append(force)
        got["t"].append(torque)
        got["f_fd"].append(sum(w * h[0] for w, h in zip(FIRST_DERIVATIVE, around, strict=True)))
        got["t_fd"].append(sum(w * h[1] for w, h in zip(FIRST_DERIVATIVE, around, strict=True)))
        got["m_acom"].append(total * com_state(model, data, q, v, a)[2])
    assert_batch_close(got["f"], got["f_fd"], FD_RTOL, "d p / dt vs finite differences")
    assert_batch_close(got["t"], got["t_fd"], FD_RTOL, "d h_G / dt vs finite differences")
    assert_batch_close(got["f"], got["m_acom"], EXACT_RTOL, "d p / dt vs M acom")


@pytest.mark.parametrize("plane", [(0, 1), (1, 2)])
def test_point_jacobian_by_finite_differences(
    generic_model: pin.Model, plane: tuple[int, int]
) -> None:
    """Column k of point_jacobian is d point_position / d eps along integrate(q, eps e_k)."""
    model, data = generic_model, generic_model.createData()
    frames = _body_frames(model)
    got: dict[str, list] = {"jac": [], "fd": []}
    for count, (q, _, _) in enumerate(_random_states(model, seed=4)):
        frame = frames[count % len(frames)]
        jac = point_jacobian(model, data, q, frame, plane)
        assert jac.shape == (2, model.nv), f"Jacobian shape {jac.shape}"
        fd = np.zeros((3, model.nv))
        for k, unit in enumerate(np.eye(model.nv)):
            positions = [
                point_position(model, data, pin.integrate(model, q, e * H * unit), frame)
                for e in FD_STEPS
            ]
            fd[:, k] = sum(w * p for w, p in zip(FIRST_DERIVATIVE, positions, strict=True))
        got["jac"].append(jac)
        got["fd"].append(fd[list(plane)])
    assert_batch_close(got["jac"], got["fd"], FD_RTOL, f"frame Jacobians, plane {plane}")


def test_point_bias_acceleration_by_finite_differences(generic_model: pin.Model) -> None:
    """point_bias_acceleration is the point's acceleration along q(t) = integrate(q, v t).

    That curve has constant v and zero a, so the point's acceleration there is J-dot v alone.
    """
    model, data = generic_model, generic_model.createData()
    frames = _body_frames(model)
    got: dict[str, list] = {"bias": [], "fd": []}
    for count, (q, v, _) in enumerate(_random_states(model, seed=5)):
        frame = frames[count % len(frames)]
        positions = [
            point_position(model, data, pin.integrate(model, q, v * k * H), frame)
            for k in (*FD_STEPS, 0.0)
        ]
        fd = sum(w * p for w, p in zip(SECOND_DERIVATIVE, positions, strict=True))
        got["bias"].append(
            np.concatenate(
                [point_bias_acceleration(model, data, q, v, frame, pl) for pl in ((0, 1), (1, 2))]
            )
        )
        got["fd"].append(np.concatenate([fd[[0, 1]], fd[[1, 2]]]))
    assert_batch_close(got["bias"], got["fd"], FD_RTOL, "J-dot v vs second differences")


def test_point_acceleration_splits_into_jacobian_and_bias(generic_model: pin.Model) -> None:
    """J a + J-dot v equals Pinocchio's classical acceleration of the frame at (q, v, a)."""
    model, data, ref = generic_model, generic_model.createData(), generic_model.createData()
    frames = _body_frames(model)
    got: dict[str, list] = {"split": [], "classical": []}
    for count, (q, v, a) in enumerate(_random_states(model, seed=6)):
        frame = frames[count % len(frames)]
        pin.forwardKinematics(model, ref, q, v, a)
        pin.updateFramePlacements(model, ref)
        got["classical"].append(
            pin.getFrameClassicalAcceleration(
                model, ref, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            ).linear[:2]
        )
        got["split"].append(
            point_jacobian(model, data, q, frame) @ a
            + point_bias_acceleration(model, data, q, v, frame)
        )
    assert_batch_close(
        got["split"], got["classical"], EXACT_RTOL, "J a + J-dot v vs classical acceleration"
    )


def test_point_position_matches_the_hopper_geometry(robot: Robot) -> None:
    """Ankle, toe, heel and body top are where the paper's geometry puts them."""
    rng = np.random.default_rng(42)
    model, data = robot.model, robot.create_data()
    p = robot.params
    l1, l2, l3 = (link.length for link in p.links)
    for _ in range(N_STATES):
        x, y = rng.uniform(-2.0, 2.0, size=2)
        t12, t23, t1 = rng.uniform(-math.pi, math.pi, size=3)
        t2, t3 = t1 + t12, t1 + t12 + t23
        q = np.array([x, y, math.cos(t1), math.sin(t1), t12, t23])
        ankle = np.array([x, y, 0.0])
        # the foot is drawn normal to the shank, toe forward
        foot_forward = np.array([math.sin(t1), -math.cos(t1), 0.0])
        expected = {
            "foot": ankle,
            "toe": ankle + p.toe_length * foot_forward,
            "heel": ankle - p.heel_length * foot_forward,
            "body_top": ankle
            + l1 * np.array([math.cos(t1), math.sin(t1), 0.0])
            + l2 * np.array([math.cos(t2), math.sin(t2), 0.0])
            + l3 * np.array([math.cos(t3), math.sin(t3), 0.0]),
        }
        for name, position in expected.items():
            # metres of order 1 through a few trig terms: 1e-12 m is rounding level
            np.testing.assert_allclose(
                point_position(model, data, q, robot.frame_ids[name]),
                position,
                rtol=0,
                atol=1e-12,
                err_msg=f"{name} at q = {q}",
            )
