import math

import numpy as np
import pinocchio as pin
import pytest
from oracle.ground import ContactLinearization
from oracle.integrator import ActuatorLaw, LinearlyImplicitIntegrator, locate_root
from simhelpers import ConstantController, unlimited_drives

from pinhop.control.interface import JointCommand, joint_positions
from pinhop.model.coordinates import paper_to_q, paper_to_v
from pinhop.model.robot import load_robot
from pinhop.sim.simulator import Simulator


@pytest.fixture(scope="module")
def robot():
    # the integrator's properties with gains far beyond what the drives deliver
    return unlimited_drives(load_robot())


def _flying_state():
    """High above the ground, moving forward and up, joints swinging (no contact for 0.4 s)."""
    q0 = paper_to_q(math.radians(42), math.radians(-9.5), math.radians(90), 0.0, 2.0)
    v0 = paper_to_v(q0, 1.0, 1.0, 2.0, -3.0, -0.7)
    return q0, v0


class Swing:
    """Internal torques only: PD tracking of a 3 Hz knee/hip swing (ankle irrelevant in flight)."""

    def __init__(self, kp: float, kd: float) -> None:
        self.kp, self.kd = kp, kd

    def reset(self, observation):
        self.q0 = joint_positions(observation.q)

    def command(self, observation):
        w = 2.0 * math.pi * 3.0
        s, c = math.sin(w * observation.time), math.cos(w * observation.time)
        return JointCommand(
            q_ref=self.q0 + np.array([0.0, 0.3 * s, -0.3 * s]),
            v_ref=[0.0, 0.3 * w * c, -0.3 * w * c],
            kp=self.kp,
            kd=self.kd,
        )


def _energy(robot, log):
    model, data = robot.model, robot.model.createData()
    return np.array(
        [
            pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q)
            for q, v in zip(log.q, log.v, strict=True)
        ]
    )


def _reference_step(robot, q, v, law, contact, step, floor):
    """Equation (1) of the integrator's docstring solved densely, from crba and rnea."""
    model, data = robot.model, robot.model.createData()
    mass = pin.crba(model, data, q).copy()
    h = pin.rnea(model, data, q, v, np.zeros(model.nv)).copy()
    damping, stiffness = np.diag(law.kd), np.diag(law.kp)
    f0 = law.torque - h
    g1 = law.kp * law.rate
    theta = np.ones(model.nv)
    if contact is None:  # trapezoidal PD in flight, towards backward Euler when stiff
        ratio = floor / np.maximum(step * law.kd, 1e-300)  # no gain: no stiff term
        theta = 1.0 - np.minimum(0.5, ratio)
    if contact is not None:
        rot = np.array([[q[2], -q[3]], [q[3], q[2]]])
        jac = np.zeros((2, model.nv))
        jac[:, :2] = rot
        damping += jac.T @ contact.damping @ jac
        stiffness += jac.T @ contact.stiffness @ jac
        f0 += jac.T @ contact.force
        g1 -= jac.T @ contact.stiffness @ jac @ v
    matrix = mass + step * np.diag(theta) @ (damping + 0.5 * step * stiffness)
    dv = np.linalg.solve(matrix, step * (f0 + step * theta * g1))
    return pin.integrate(model, q, step * (v + 0.5 * dv)), v + dv


@pytest.mark.parametrize(
    "contact",
    [
        None,
        # isotropic ground (the default): solved through ABA with armature
        ContactLinearization(np.array([3.0, 120.0]), 1e6 * np.eye(2), 6.8e3 * np.eye(2)),
        # anisotropic and sliding-like (non-symmetric): dense solve
        ContactLinearization(
            np.array([-40.0, 100.0]),
            np.array([[0.0, -8e5], [0.0, 1e6]]),
            np.array([[0.0, -5e3], [0.0, 6.8e3]]),
        ),
    ],
    ids=["flight", "isotropic-contact", "sliding-contact"],
)
def test_step_solves_the_linearly_implicit_equation(robot, contact):
    rng = np.random.default_rng(42)
    q = pin.randomConfiguration(robot.model, -np.ones(6), np.ones(6))
    v = rng.normal(size=5)
    law = ActuatorLaw(
        torque=np.r_[0.0, 0.0, rng.normal(size=3) * 10.0],
        kp=np.r_[0.0, 0.0, 3e3, 1e4, 2e3],
        kd=np.r_[0.0, 0.0, 100.0, 300.0, 50.0],
        rate=np.r_[0.0, 0.0, rng.normal(size=3)],
    )
    integrator = LinearlyImplicitIntegrator(robot.model)
    integrator.prepare(q, v, law, contact)
    for step in (1e-3, 3.7e-4):
        q1, v1 = integrator.advance(step)
        q_ref, v_ref = _reference_step(robot, q, v, law, contact, step, integrator.inertia_floor)
        # two independent solves of the same 5 x 5 system: round-off only
        np.testing.assert_allclose(v1, v_ref, rtol=1e-10, atol=1e-10, err_msg=f"step {step}")
        np.testing.assert_allclose(q1, q_ref, rtol=1e-12, atol=1e-12, err_msg=f"step {step}")
    # the integrator works on a copy: the robot's own model never gets an armature
    assert not robot.model.armature.any()


def test_inertia_floor_and_flight_weights(robot):
    integrator = LinearlyImplicitIntegrator(robot.model)
    floor = integrator.inertia_floor
    model, data = robot.model, robot.model.createData()
    m_inv = pin.computeMinverse(model, data, pin.neutral(model))
    m_inv = np.triu(m_inv) + np.triu(m_inv, 1).T
    # a floor: no larger than the effective inertia 1 / (M^-1)_jj at the neutral pose, and
    # of the size the issue quotes for the knee in flight (about 0.017 kg m^2)
    assert (floor[2:] <= 1.0 / np.diag(m_inv)[2:] + 1e-15).all()
    assert 0.005 < floor[3] < 0.02 and floor[0] == floor[1] == 0.0
    kd = np.array([0.0, 0.0, 0.0, 8.0, 300.0])
    theta = integrator.weights(1e-3, kd)
    # soft knee damping (8 N m s/rad, s kd / I = 0.7): trapezoidal; stiff hip (300, 2.4):
    # theta = 1 - I / (s kd); unactuated DOF: 1/2, irrelevant (no stiff term)
    np.testing.assert_allclose(theta[3], 0.5)
    np.testing.assert_allclose(theta[4], 1.0 - floor[4] / (1e-3 * 300.0), rtol=1e-14)
    assert theta[4] > 0.5


def test_stiff_flight_damping_does_not_ring(robot):
    q0, v0 = _flying_state()
    # kd dt / I ~ 2000 * 1e-3 / 0.011 = 180: the trapezoidal rule alone would alternate the
    # sign of the knee's velocity error at every step (amplification -0.98)
    log = Simulator(robot, dt=1e-3).run(Swing(1e4, 2000.0), q0, v0, 0.1).log
    reference_rate = 0.3 * 2.0 * math.pi * 3.0 * np.cos(2.0 * math.pi * 3.0 * log.t)
    error = log.v[5:, 3] - reference_rate[5:]
    flips = np.count_nonzero(np.diff(np.sign(error)) != 0)
    assert flips < 5, flips  # a smooth lag, not a step-to-step alternation
    assert np.abs(error).max() < 0.5


def test_locate_root_finds_a_smooth_root_to_the_tolerance():
    calls = []

    def f(s):
        calls.append(s)
        return s * s - 2e-6

    root = locate_root(f, 1e-2, f(0.0), f(1e-2), tolerance=1e-13)
    assert f(root) > 0.0  # the returned end is past the event
    np.testing.assert_allclose(root, math.sqrt(2e-6), atol=1e-13)
    assert len(calls) < 40  # Illinois converges superlinearly; bisection would need ~37


def test_torque_free_flight_conserves_energy_to_first_order(robot):
    q0, v0 = _flying_state()
    drift = {}
    for projection in (True, False):
        for dt in (1e-3, 5e-4):
            sim = Simulator(robot, dt=dt, flight_projection=projection)
            log = sim.run(ConstantController(JointCommand()), q0, v0, 0.3).log
            energy = _energy(robot, log)
            drift[projection, dt] = float(np.abs(energy - energy[0]).max())
    for projection in (True, False):
        ratio = drift[projection, 1e-3] / drift[projection, 5e-4]
        # first-order scheme: halving the step halves the drift (measured 2.00 and 2.00)
        assert 1.8 < ratio < 2.2, (projection, ratio)
    # with the momentum projection the drift over 0.3 s at dt = 1e-3 is 5.8e-5 J (5e-6 of
    # the 12 J of kinetic energy); without it, 1.7e-2 J: both below 2x their measured values
    assert drift[True, 1e-3] < 1.2e-4, drift
    assert drift[False, 1e-3] < 3.4e-2, drift


def test_internal_torques_keep_mu_G_and_the_cog_parabola(robot):
    q0, v0 = _flying_state()
    g = robot.params.gravity
    results = {}
    for projection in (True, False):
        for dt in (1e-3, 5e-4):
            sim = Simulator(robot, dt=dt, flight_projection=projection)
            log = sim.run(Swing(1e4, 300.0), q0, v0, 0.3).log
            t = log.t - log.t[0]
            parabola = log.com[0] + np.outer(t, log.vcom[0]) + np.outer(0.5 * t * t, [0.0, -g])
            results[projection, dt] = (
                float(np.abs(log.mu_G - log.mu_G[0]).max()),
                float(np.abs(log.com - parabola).max()),
                log,
            )
    # projection on: the flight invariants hold to round-off (momentum from the analytic
    # eq. (3), COG from eqs. (1)-(2), both exact to 1e-15 against Pinocchio)
    for dt in (1e-3, 5e-4):
        mu_err, com_err, _ = results[True, dt]
        assert mu_err < 1e-12 and com_err < 1e-12, (dt, mu_err, com_err)
    # projection off: the raw scheme keeps them to first order in dt. The PD damping is an
    # internal torque pair on the joint DOF, so it does not break momentum conservation by
    # itself; the drift is the explicit part's O(dt) error (measured 1.6e-4 kg m^2/s and
    # 0.22 mm at dt = 1e-3, shrinking by 1.7 when the step is halved: first order, not
    # yet asymptotic). Bounds: 2x the measured values, ratio in [1.4, 2.4].
    mu_1, com_1, _ = results[False, 1e-3]
    mu_2, com_2, _ = results[False, 5e-4]
    assert mu_1 < 3.2e-4 and com_1 < 4.5e-4, (mu_1, com_1)
    assert 1.4 < mu_1 / mu_2 < 2.4 and 1.4 < com_1 / com_2 < 2.4
    # the projection only removes that drift: the shape differs by O(dt) from the raw run
    shape_on = results[True, 1e-3][2].q[:, 4:]
    shape_off = results[False, 1e-3][2].q[:, 4:]
    assert np.abs(shape_on - shape_off).max() < 1e-3


def test_stiff_pd_is_stable_implicitly_where_explicit_euler_diverges(robot):
    q0, v0 = _flying_state()
    # kd dt / I ~ 1000 * 1e-4 / 0.017 = 5.9 > 2: explicit damping is unstable at 1e-4 s
    stiff = Swing(1e5, 1000.0)
    implicit = Simulator(robot, dt=2e-3).run(stiff, q0, v0, 0.3)
    assert implicit.ok, implicit.failure
    error = np.abs(implicit.log.v[-1, 3:]).max()
    assert error < 10.0  # bounded rates (the reference's are 5.7 rad/s)
    explicit = Simulator(robot, dt=1e-4, integrator="euler").run(stiff, q0, v0, 0.3)
    assert explicit.failure is not None and explicit.failure.kind == "diverged"
