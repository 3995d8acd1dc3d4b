"""External forces (pinhop.sim.disturbance): the compiled step against the oracle and physics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from oracle.simulator import OracleBackend

from pinhop.control.hopping import HoppingController
from pinhop.errors import ConfigurationError
from pinhop.experiments.paper import steady_state_config
from pinhop.sim import native
from pinhop.sim.disturbance import BODIES, ActivePush, Push, generalized_force
from pinhop.sim.simulator import Simulator, event_driven

PUSHES = (
    Push(impulse=(2.0, 0.0), phase="flight", hop=1, fraction=0.5),
    Push(impulse=(-1.0, 0.5), phase="stance", hop=2, fraction=0.3, body="upper_leg"),
    Push(force=(30.0, 0.0), time=0.05, duration=0.02, point=(0.1, 0.02)),
)


def _run(robot, backend, pushes, hops=4):
    config = steady_state_config(hops)
    controller = HoppingController(robot, list(config.hops), config.controller)
    q0, v0 = controller.initial_state()

    @event_driven
    def stop(observation, events):
        return 0.4 * hops + 0.1 if len(events) >= 2 * hops else False

    sim = Simulator(robot, backend=backend, progress=False, pushes=pushes)
    return sim.run(controller, q0, v0, 0.5 * hops + 1.0, stop=stop)


def test_the_generalized_force_is_the_points_jacobian_transposed(robot):
    # the power of the force equals J^T F . v for any velocity: F . (velocity of the point)
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(3)
    run = native.NativeRun(native.NativeModel(model, np.zeros(0), np.zeros(1), np.zeros(1),
                                              np.zeros(1)), native.PhConfig())
    for _ in range(5):
        q = pin.randomConfiguration(model, -np.ones(6), np.ones(6))
        v = rng.standard_normal(5)
        for joint in BODIES.values():
            push = ActivePush(joint, (0.3, -0.05), (40.0, -25.0))
            gen, _ = generalized_force(model, data, q, push)
            compiled = run.push_generalized(q, joint, np.array(push.point), np.array(push.force))
            np.testing.assert_allclose(compiled, gen, rtol=1e-12, atol=1e-12)
            pin.forwardKinematics(model, data, q, v)
            placement = data.oMi[joint]
            point = placement.act(np.array([0.3, -0.05, 0.0]))
            twist = pin.getVelocity(model, data, joint, pin.LOCAL_WORLD_ALIGNED)
            velocity = twist.linear + np.cross(twist.angular, point - placement.translation)
            assert gen @ v == pytest.approx(40.0 * velocity[0] - 25.0 * velocity[1], rel=1e-12)


def test_pushed_runs_agree_with_the_oracle(robot):
    a = _run(robot, OracleBackend(), PUSHES)
    b = _run(robot, "compiled", PUSHES)
    assert a.ok and b.ok
    assert len(a.log) == len(b.log) and a.steps == b.steps
    np.testing.assert_allclose(a.log.q, b.log.q, rtol=0, atol=1e-9)  # measured 1.3e-12
    np.testing.assert_allclose([e.time for e in a.events], [e.time for e in b.events], atol=1e-9)
    # every window was placed, the phase ones from the events (flight 1 from its take-off)
    windows = b.log.meta["pushes"]
    assert len(windows) == 3
    takeoffs = [e.time for e in b.events if e.kind == 1]
    touchdowns = [e.time for e in b.events if e.kind == 0]
    previous_flight = touchdowns[0] - takeoffs[0]
    assert windows[1][0] == pytest.approx(takeoffs[1] + 0.5 * previous_flight, abs=1e-12)
    previous_stance = takeoffs[2] - touchdowns[1]
    assert windows[2][0] == pytest.approx(touchdowns[2] + 0.3 * previous_stance, abs=1e-12)
    # and it changed the run: the footholds differ from the unpushed run by millimetres
    plain = _run(robot, "compiled", ())
    moved = abs(b.events[-1].foot[0] - plain.events[-1].foot[0])
    assert moved > 1e-3


def test_an_impulse_in_flight_changes_the_cog_momentum_by_the_impulse(robot):
    impulse = np.array([-3.0, 1.0])
    push = Push(impulse=tuple(impulse), phase="flight", hop=1, fraction=0.4)
    result = _run(robot, "compiled", (push,), hops=2)
    assert result.ok
    start, end, *_ = result.log.meta["pushes"][0]
    log, mass = result.log, pin.computeTotalMass(robot.model)
    before = log.vcom[np.searchsorted(log.t, start)]
    after = log.vcom[np.searchsorted(log.t, end)]
    gravity = np.array([0.0, -robot.params.gravity]) * (end - start)
    # flight: only gravity and the push act (the projection restarts after each pushed step)
    np.testing.assert_allclose(mass * (after - before - gravity), impulse, atol=1e-9)


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"impulse": (1.0, 0.0), "force": (1.0, 0.0), "time": 0.1},
        {"impulse": (1.0, 0.0)},
        {"impulse": (1.0, 0.0), "time": 0.1, "phase": "flight"},
        {"impulse": (1.0, 0.0), "phase": "flight", "hop": 0, "fraction": 0.5},
        {"impulse": (1.0, 0.0), "phase": "air", "hop": 1, "fraction": 0.5},
        {"impulse": (1.0, 0.0), "phase": "stance", "hop": 1, "fraction": 1.0},
        {"impulse": (float("nan"), 0.0), "time": 0.1},
        {"impulse": (1.0, 0.0), "time": 0.1, "duration": 0.0},
        {"impulse": (1.0, 0.0), "time": 0.1, "body": "head"},
    ],
)
def test_bad_pushes_are_refused(kwargs):
    with pytest.raises(ConfigurationError):
        Push(**kwargs)
