"""The compiled step's primitives against the pure-Python oracle, one by one.

Each primitive of src/ (ground force and its linearisation, one implicit step on
both solution paths, one explicit step, the flight projection, the event location, the
actuator law) is called through its test entry point on random states and compared with
the oracle's (tests/sim/oracle). Both do the same arithmetic in the same order, so they
agree to round-off; the tolerances (relative 1e-12 on forces, 1e-11 on a step's state)
are three orders above the measured differences and far below anything physical: a
perturbation of one primitive by a relative 1e-9 on either side fails them.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from oracle.ground import GroundModel
from oracle.integrator import (
    ActuatorLaw,
    FlightInvariants,
    LinearlyImplicitIntegrator,
    SemiImplicitEulerIntegrator,
    locate_root,
)
from oracle.simulator import OracleBackend, _Run, foot_state
from simhelpers import standing_configuration

from pinhop.control.interface import (
    CommandSchedule,
    JointCommand,
    ReferenceTable,
    SinkageCompensation,
)
from pinhop.sim import native
from pinhop.sim.backends.compiled import CompiledBackend
from pinhop.sim.ground import GroundParameters
from pinhop.sim.log import LogRecorder
from pinhop.sim.native.layout import ENUMS
from pinhop.sim.simulator import Simulator
from pinhop.sim.terrain import PiecewiseLinearTerrain

pytestmark = pytest.mark.usefixtures("native_or_skip")

#: A terrain with level, rising and falling pieces.
TERRAIN = PiecewiseLinearTerrain([-0.5, 0.0, 0.4], [0.0, 0.05, -0.02], slope_after=0.0)
#: An anisotropic ground (k != k_t): the dense solve path.
ANISOTROPIC = GroundParameters(tangential_stiffness=4e5, tangential_damping=3e3, friction=0.6)


def _compiled(robot, **options):
    sim = Simulator(robot, terrain=TERRAIN, **options)
    settings = sim.settings()
    model, floor = CompiledBackend().model(settings)
    return sim, native.NativeRun(model, CompiledBackend.config(settings, floor))


def _random_foot(rng):
    x = rng.uniform(-0.8, 0.8)
    y = TERRAIN.height(x) + rng.uniform(-2e-3, 1e-3)
    return np.array([x, y]), rng.normal(scale=0.5, size=2), np.array([x, y]) + rng.normal(
        scale=2e-4, size=2)


def _contact_vector(c):
    return np.array([*c.force, c.normal, c.tangential, c.penetration, c.normal_trial,
                     c.tangential_trial, float(c.sliding), *c.frame])


@pytest.mark.parametrize("ground", [GroundParameters(), ANISOTROPIC], ids=["iso", "aniso"])
def test_ground_force_and_linearization(robot, ground):
    sim, run = _compiled(robot, ground=ground)
    oracle = GroundModel(sim.ground, TERRAIN)
    rng = np.random.default_rng(1)
    for _ in range(300):
        foot, velocity, anchor = _random_foot(rng)
        want = oracle.force(foot, velocity, anchor)
        np.testing.assert_allclose(run.ground_force(foot, velocity, anchor), _contact_vector(want),
                                   rtol=1e-12, atol=1e-9)
        for sign in (0.0, 1.0, -1.0):
            lin = oracle.linearize(want, sign)
            expected = np.concatenate([lin.force, lin.stiffness.ravel(), lin.damping.ravel()])
            np.testing.assert_allclose(run.ground_linearize(foot, velocity, anchor, sign),
                                       expected, rtol=1e-12, atol=1e-9)


def _random_law(rng, flight):
    kp = np.array([0, 0, 0 if flight else 300.0, 3000.0, 2000.0]) * rng.uniform(0.5, 1.5)
    kd = np.array([0, 0, 0 if flight else 30.0, 100.0, 80.0]) * rng.uniform(0.5, 1.5)
    torque = np.array([0, 0, 0 if flight else 5.0, 40.0, -20.0]) * rng.normal()
    rate = np.array([0, 0, 0.3, -1.0, 0.5]) * rng.normal()
    return ActuatorLaw(torque, kp, kd, rate)


def _law_vector(law):
    return np.concatenate([law.torque, law.kp, law.kd, law.rate])


@pytest.mark.parametrize("integrator", ["implicit", "euler"])
@pytest.mark.parametrize("ground", [GroundParameters(), ANISOTROPIC], ids=["iso", "aniso"])
def test_one_step(robot, integrator, ground):
    # flight and stance (the ABA path for the isotropic ground, the dense solve else)
    sim, run = _compiled(robot, ground=ground, integrator=integrator)
    oracle_ground = GroundModel(sim.ground, TERRAIN)
    kind = LinearlyImplicitIntegrator if integrator == "implicit" else SemiImplicitEulerIntegrator
    oracle = kind(robot.model)
    rng = np.random.default_rng(2)
    q_base = standing_configuration(robot)
    for i in range(60):
        q = pin.integrate(robot.model, q_base, rng.normal(scale=0.1, size=5))
        v = rng.normal(scale=0.5, size=5)
        flight = i % 2 == 0
        law = _random_law(rng, flight)
        lin = None
        if not flight:
            foot, velocity = foot_state(q, v)
            contact = oracle_ground.force(foot, velocity, foot + 1e-5)
            lin = oracle_ground.linearize(contact, 0.0 if i % 4 else 1.0)
        step = rng.choice([2.5e-4, 5e-4, 1e-3]) if integrator == "implicit" else 1e-4
        oracle.prepare(q, v, law, lin)
        q_want, v_want = oracle.advance(step)
        lin_vector = None if lin is None else np.concatenate(
            [lin.force, lin.stiffness.ravel(), lin.damping.ravel()])
        q_got, v_got = run.step(q, v, _law_vector(law), lin_vector, step)
        np.testing.assert_allclose(q_got, q_want, rtol=0, atol=1e-11)
        np.testing.assert_allclose(v_got, v_want, rtol=1e-11, atol=1e-10)


def test_flight_projection(robot):
    _, run = _compiled(robot)
    oracle = FlightInvariants(robot.model)
    rng = np.random.default_rng(3)
    q_base = standing_configuration(robot, height=0.5)
    for _ in range(50):
        q0 = pin.integrate(robot.model, q_base, rng.normal(scale=0.2, size=5))
        v0 = rng.normal(scale=1.0, size=5)
        q = pin.integrate(robot.model, q0, rng.normal(scale=0.01, size=5))
        v = v0 + rng.normal(scale=0.01, size=5)
        t0, t = rng.uniform(0, 1), rng.uniform(0.01, 0.3)
        oracle.start(t0, q0, v0)
        q_want, v_want = oracle.project(t0 + t, q, v)
        q_got, v_got = run.project(t0, q0, v0, t0 + t, q, v)
        np.testing.assert_allclose(q_got, q_want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(v_got, v_want, rtol=0, atol=1e-11)


def _state(q, v, t=0.0, mode=ENUMS["FLIGHT"], anchor=None):
    st = native.PhState()
    st.t = t
    st.q[:] = q.tolist()
    st.v[:] = v.tolist()
    st.mode = mode
    st.anchor[:] = (q[:2] if anchor is None else anchor).tolist()
    st.step_start_x = float(q[0])
    st.last_zmp = math.nan
    return st


def test_event_location(robot):
    # a touch-down over a flight step, and a take-off over a stance step, located alike
    sim, run = _compiled(robot, flight_projection=False)
    oracle_ground = GroundModel(sim.ground, TERRAIN)
    rng = np.random.default_rng(4)
    q_base = standing_configuration(robot)
    located = 0
    for i in range(40):
        touchdown = i % 2 == 0
        q = pin.integrate(robot.model, q_base, rng.normal(scale=0.05, size=5))
        x = float(q[0])
        q[1] = TERRAIN.height(x) + (2e-4 if touchdown else -1e-4 * rng.uniform(0.2, 0.9))
        v = rng.normal(scale=0.1, size=5)
        v[:2] = 0.0
        foot, velocity = foot_state(q, v)
        # the foot's velocity along the world normal: down for a touch-down, up for a take-off
        c, s = float(q[2]), float(q[3])
        world = np.array([0.0, -0.8 if touchdown else 0.4])
        v[0], v[1] = c * world[0] + s * world[1], -s * world[0] + c * world[1]
        foot, velocity = foot_state(q, v)
        law = _random_law(rng, touchdown)
        step = 1e-3
        oracle = LinearlyImplicitIntegrator(robot.model)
        if touchdown:
            kind, mode, lin = "touch-down", ENUMS["FLIGHT"], None
        else:
            kind, mode = "take-off", ENUMS["UNLOADED"]
            lin = None  # unloaded: no ground force in the step
        oracle.prepare(q, v, law, lin)

        def value(sv, kind=kind):
            f, u = foot_state(*sv)
            d = oracle_ground.penetration(f)
            return d if kind == "touch-down" else -d - sim.lift_off_clearance

        start = min(value((q, v)), 0.0)
        end = value(oracle.advance(step))
        if end <= 0.0:
            continue
        want = locate_root(lambda s, o=oracle: value(o.advance(s)), step, start, end)
        code = ENUMS["EVENT_TOUCHDOWN" if touchdown else "EVENT_TAKEOFF"]
        got = run.locate(_state(q, v, mode=mode), _law_vector(law), step, code)
        assert got is not None
        assert got == pytest.approx(want, abs=1e-13)
        located += 1
    assert located >= 20


def _run_for(robot, sim, q, v, mode, contact_force=None):
    """An oracle _Run positioned at (q, v) in ``mode`` (for its actuator law)."""
    run = _Run(sim.settings(), None, q.copy(), v.copy(), 0.0, LogRecorder())
    run.mode = mode
    return run


@pytest.mark.parametrize("source", ["schedule", "command"])
def test_actuator_law(robot, source):
    sim, compiled = _compiled(robot)
    rng = np.random.default_rng(5)
    q_base = standing_configuration(robot)
    table = ReferenceTable(0.2, 0.05, rng.normal(scale=0.3, size=(5, 3)) + [1.2, 0.7, -0.3],
                           rng.normal(size=(5, 3)), rng.normal(scale=30.0, size=(5, 3)))
    saturated_seen = 0
    for i in range(80):
        q = pin.integrate(robot.model, q_base, rng.normal(scale=0.1, size=5))
        v = rng.normal(scale=8.0, size=5)
        stance = i % 2 == 1
        mode = ENUMS["LOADED"] if stance else ENUMS["FLIGHT"]
        gains = rng.uniform(0.2, 3.0) * np.array([300.0, 3000.0, 2000.0])
        kd = rng.uniform(0.2, 3.0) * np.array([20.0, 100.0, 80.0])
        t = rng.uniform(-0.05, 0.3)
        st = _state(q, v, t=t, mode=mode, anchor=q[:2] + rng.normal(scale=1e-4, size=2))
        src = native.PhSource()
        oracle_run = _run_for(robot, sim, q, v, mode)
        oracle_run.t = t
        oracle_run.anchor = np.array(st.anchor[:])
        if stance:
            oracle_run.contact = oracle_run.ground.force(*foot_state(q, v), oracle_run.anchor)
        else:
            oracle_run.contact = None
        observation = oracle_run.observe()
        if source == "schedule":
            sinkage = SinkageCompensation((float(q[0]) + 1e-3, float(q[1])), 0.2, 0.3) \
                if i % 3 else None
            schedule = CommandSchedule(0.01, table, gains, kd, (-0.05, 0.15), sinkage)
            command = schedule.command(observation)
            src.kind = ENUMS["SOURCE_SCHEDULE"]
            src.start, src.step, src.duration = schedule.start, table.step, table.duration
            src.n = table.rows.shape[0]
            src.rows = native.address(table.rows)
            src.has_window, src.window[:] = 1, schedule.zmp_window
            src.has_sink = int(sinkage is not None)
            if sinkage is not None:
                src.foothold[:] = sinkage.foothold
                src.levers[:] = (sinkage.lever_a, sinkage.lever_b)
        else:
            command = JointCommand(rng.normal(scale=40.0, size=3), rng.normal(size=3) + 1.0,
                                   rng.normal(size=3), gains, kd, ankle_torque_bounds=(-4.0, 6.0))
            src.kind = ENUMS["SOURCE_COMMAND"]
            src.q_ref[:] = command.q_ref.tolist()
            src.v_ref[:] = command.v_ref.tolist()
            src.tau_ff[:] = command.tau_ff.tolist()
            src.has_bounds, src.bounds[:] = 1, command.ankle_torque_bounds
        src.kp[:] = gains.tolist()
        src.kd[:] = kd.tolist()
        elapsed = 0.0 if i % 4 == 0 else rng.uniform(0, 2e-3)
        law = oracle_run.actuator_law(command, elapsed)
        got = compiled.actuator_law(st, src, elapsed)
        np.testing.assert_allclose(got[:20], _law_vector(law), rtol=1e-12, atol=1e-9)
        np.testing.assert_array_equal(got[20:].astype(bool), oracle_run.saturated)
        saturated_seen += int(oracle_run.saturated.any())
    assert saturated_seen > 5  # the drive limits were exercised


def test_the_oracle_is_a_backend(robot):
    from pinhop.sim.backends import Backend

    assert isinstance(OracleBackend(), Backend) and isinstance(CompiledBackend(), Backend)
