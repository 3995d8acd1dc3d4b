"""The compiled physics against its pure-Python oracle over whole runs, state for state.

The oracle (tests/sim/oracle) does the compiled step's arithmetic operation for operation,
so the two differ by round-off only: numpy/LAPACK against Eigen in the dense solves, and
the libpinocchio build of the Python bindings against the header-only one compiled here.
The tolerances below are a few orders of magnitude above the differences measured on these
runs, and many below any physical effect. test_oracle_primitives.py compares the pieces.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from oracle.simulator import OracleBackend
from simhelpers import (
    posture_controller,
    riser_approach,
    standing_configuration,
    tilted_robot,
)

from pinhop.control.hopping import HoppingController
from pinhop.control.interface import (
    CommandSchedule,
    JointCommand,
    Observation,
    ReferenceTable,
    joint_positions,
)
from pinhop.errors import ConfigurationError
from pinhop.experiments.paper import steady_state_config
from pinhop.sim import native
from pinhop.sim.ground import GroundParameters
from pinhop.sim.simulator import FailureCriteria, Simulator, event_driven
from pinhop.sim.terrain import PiecewiseLinearTerrain, StepTerrain


class ScheduledConstant:
    """A constant command (no ankle bounds) as a schedule, for both backends."""

    def __init__(self, command: JointCommand) -> None:
        self._command = command

    def reset(self, observation: Observation) -> None:
        pass

    def schedule(self, observation: Observation) -> CommandSchedule:
        c = self._command
        n = 2
        table = ReferenceTable(
            0.0, 1.0, np.tile(c.q_ref, (n, 1)), np.zeros((n, 3)), np.tile(c.tau_ff, (n, 1))
        )
        return CommandSchedule(0.0, table, c.kp, c.kd)

    def command(self, observation: Observation) -> JointCommand:
        return self.schedule(observation).command(observation)


def _both(robot, make_controller, q0, v0, duration, stop=None, **options):
    results = {}
    for name, backend in (("oracle", OracleBackend()), ("compiled", "compiled")):
        sim = Simulator(robot, backend=backend, progress=False, **options)
        results[name] = sim.run(make_controller(), q0, v0, duration, stop=stop)
        assert results[name].log.meta["backend"] == name
    return results["oracle"], results["compiled"]


def _assert_same_run(a, b, q_tol=1e-9, v_tol=1e-7, force_tol=1e-5):
    # the same steps, events and outcome
    assert len(a.log) == len(b.log), (len(a.log), len(b.log))
    assert a.steps == b.steps
    assert [e.kind for e in a.events] == [e.kind for e in b.events]
    np.testing.assert_allclose(
        [e.time for e in a.events], [e.time for e in b.events], rtol=0, atol=1e-9
    )
    assert (a.failure is None) == (b.failure is None)
    if a.failure is not None:
        assert a.failure.kind == b.failure.kind
        assert a.failure.time == pytest.approx(b.failure.time, abs=1e-9)
    np.testing.assert_allclose(a.log.t, b.log.t, rtol=0, atol=1e-12, err_msg="t")
    np.testing.assert_array_equal(a.log.phase, b.log.phase, err_msg="phase")
    np.testing.assert_allclose(a.log.q, b.log.q, rtol=0, atol=q_tol, err_msg="q")
    np.testing.assert_allclose(a.log.v, b.log.v, rtol=0, atol=v_tol, err_msg="v")
    # forces and torques: round-off of the ~1e6 N/m ground times the state's
    np.testing.assert_allclose(a.log.grf, b.log.grf, rtol=0, atol=force_tol, err_msg="grf")
    np.testing.assert_allclose(a.log.tau, b.log.tau, rtol=0, atol=force_tol, err_msg="tau")
    np.testing.assert_array_equal(a.log.zmp_valid, b.log.zmp_valid, err_msg="zmp_valid")
    np.testing.assert_array_equal(a.log.saturated, b.log.saturated, err_msg="saturated")


pytestmark = pytest.mark.usefixtures("native_or_skip")


def test_native_aba_is_pinocchios(robot):
    from pinhop.sim.backends.compiled import CompiledBackend

    sim = Simulator(robot)
    compiled, floor = CompiledBackend().model(sim.settings())
    model = native.NativeRun(compiled, CompiledBackend.config(sim.settings(), floor))
    data = robot.model.createData()
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = pin.randomConfiguration(robot.model, -np.ones(6), np.ones(6))
        v, tau, armature = rng.normal(size=5), 10.0 * rng.normal(size=5), rng.uniform(0, 1, 5)
        m = pin.Model(robot.model)
        m.armature = armature
        want = pin.aba(m, m.createData(), q, v, tau)
        # 1e-10: the same algorithm, two compilations (accelerations of order 1e2)
        np.testing.assert_allclose(model.aba(q, v, tau, armature), want, rtol=0, atol=1e-10)
    assert data is not None


def test_section_4_1_hops_are_the_same_on_the_oracle(robot):
    config = steady_state_config(20)

    def make():
        return HoppingController(robot, list(config.hops), config.controller)

    q0, v0 = make().initial_state()

    @event_driven
    def stop(observation, events):
        return 8.0 if len(events) >= 40 else False  # 20 flights, then stop at 8 s

    python, compiled = _both(robot, make, q0, v0, 9.0, stop=stop)
    assert python.ok and compiled.ok
    assert len(python.events) >= 40
    assert not compiled.log.saturated.any()  # the paper's run stays within the drives
    # Measured over the 20 hops: q 2e-13 m, footholds 1.4e-13 m. The closed loop does not
    # amplify round-off (the steps end on the controller's phase switch, so the hop-to-hop
    # map is smooth and contracting), so a whole run agrees, not only its first hops.
    _assert_same_run(python, compiled)


def test_standing_drop_and_settling_agree(robot):
    q0 = standing_configuration(robot, height=0.02)
    a, b = _both(robot, lambda: posture_controller(robot, q0), q0, np.zeros(5), 0.6)
    assert a.ok
    _assert_same_run(a, b)


def test_sliding_with_the_dense_solve_agrees():
    robot = tilted_robot(0.1)
    q0 = standing_configuration(robot, cog_ahead=0.0)
    ground = GroundParameters(friction=0.05)
    a, b = _both(
        robot, lambda: posture_controller(robot, q0), q0, np.zeros(5), 0.3, ground=ground,
        failure=FailureCriteria(max_slip=None),
    )
    assert a.log.foot[-1, 0] - a.log.foot[0, 0] > 0.01  # it did slide
    _assert_same_run(a, b)
    strict = Simulator(robot, ground=ground).run(
        posture_controller(robot, q0), q0, np.zeros(5), 0.5
    )
    assert strict.failure is not None and strict.failure.kind == "slipped"
    assert "mm in this stance" in strict.failure.reason


def test_failures_are_reported_alike(robot):
    q0 = standing_configuration(robot)
    posture = joint_positions(q0)
    tipping = JointCommand(tau_ff=[40.0, 0.0, 0.0], q_ref=posture, kp=[0.0, 3e3, 3e3], kd=100.0)
    a, b = _both(robot, lambda: ScheduledConstant(tipping), q0, np.zeros(5), 1.0)
    assert b.failure is not None and b.failure.kind == "tipped"
    assert b.failure.reason == a.failure.reason
    _assert_same_run(a, b)
    limp = JointCommand()
    a, b = _both(robot, lambda: ScheduledConstant(limp), q0, np.zeros(5), 5.0)
    assert b.failure is not None and b.failure.kind == "fell"
    assert b.failure.reason == a.failure.reason
    assert b.log.t[-1] == b.failure.time
    _assert_same_run(a, b)


def test_a_riser_strike_is_reported_alike(robot):
    q0, v0, terrain = riser_approach(robot)
    a, b = _both(robot, lambda: posture_controller(robot, q0), q0, v0, 0.5, terrain=terrain)
    assert b.failure is not None and b.failure.kind == "riser"
    assert b.failure.reason == a.failure.reason
    _assert_same_run(a, b)


def test_the_compiled_backend_runs_every_setup_and_says_why_not(robot):
    q0 = standing_configuration(robot)
    sim = Simulator(robot)
    assert sim.backend_for(posture_controller(robot, q0)) == "compiled"

    class Plain:
        def reset(self, observation):
            pass

        def command(self, observation):
            return JointCommand()

    # a controller without schedules, a control period, the baseline: all compiled now
    assert sim.backend_for(Plain()) == "compiled"
    assert Simulator(robot, control_period=1e-3, integrator="euler").backend_for(Plain()) == (
        "compiled"
    )
    for alias in ("auto", "native", "python"):
        assert Simulator(robot, backend=alias).backend_for(Plain()) == "compiled"

    assert Simulator(robot, terrain=Bumps()).supports(Plain()) is None  # any terrain

    class Nothing:
        pass

    nowhere = Simulator(robot, terrain=Nothing())
    reason = nowhere.supports(Plain())
    assert reason is not None and "height(x)" in reason
    with pytest.raises(ConfigurationError, match="height"):
        nowhere.run(Plain(), q0, np.zeros(5), 0.1)
    with pytest.raises(ConfigurationError, match="backend"):
        Simulator(robot, backend="fortran")


class Bumps:
    """A terrain that only answers height and slope (no profile: evaluated by callbacks)."""

    def height(self, x):
        return 0.01 * np.sin(5.0 * x)

    def slope(self, x):
        return 0.05 * np.cos(5.0 * x)


def test_any_terrain_runs_through_callbacks_and_agrees(robot):
    q0 = standing_configuration(robot, height=0.03)
    q0[0] = 0.1
    a, b = _both(robot, lambda: posture_controller(robot, q0), q0, np.zeros(5), 0.3,
                 terrain=Bumps(), failure=FailureCriteria(max_slip=None))
    touchdown = next(e for e in b.events if e.kind == 0)
    assert abs(touchdown.foot[1] - Bumps().height(touchdown.foot[0])) < 1e-9
    _assert_same_run(a, b)


def test_a_terrain_that_raises_stops_the_run_with_its_error(robot):
    class Broken(Bumps):
        def height(self, x):
            raise ValueError("no map here")

    q0 = standing_configuration(robot, height=0.03)
    from pinhop.errors import SimulationError

    with pytest.raises(SimulationError, match="no map here"):
        Simulator(robot, terrain=Broken()).run(posture_controller(robot, q0), q0,
                                               np.zeros(5), 0.1)


def test_a_stale_library_is_refused(monkeypatch):
    monkeypatch.setattr(native, "source_hash", lambda: "0123456789abcdef")
    native._load.cache_clear()
    try:
        reason = native.unavailable_reason()
        assert reason is not None and "stale" in reason
        with pytest.raises(native.NativeUnavailable, match="stale"):
            native.load()
    finally:
        monkeypatch.undo()
        native._load.cache_clear()
    assert native.available()


def test_an_expired_schedule_is_an_error_not_a_hang(robot):
    q0 = standing_configuration(robot)

    class Expired(ScheduledConstant):
        def schedule(self, observation):
            s = super().schedule(observation)
            now = observation.time
            return CommandSchedule(now, s.table, s.kp, s.kd, expires_at=now)

    from pinhop.errors import SimulationError

    with pytest.raises(SimulationError, match="already expired"):
        Simulator(robot, backend="native").run(
            Expired(JointCommand(q_ref=joint_positions(q0), kp=100.0)), q0, np.zeros(5), 0.1
        )


class PeriodicSchedules(ScheduledConstant):
    """A constant posture whose every schedule expires 1.3 ms after it was asked for."""

    def schedule(self, observation):
        s = super().schedule(observation)
        return CommandSchedule(
            observation.time, s.table, s.kp, s.kd, expires_at=observation.time + 1.3e-3
        )


def test_schedules_are_held_until_they_expire_on_both_backends(robot):
    # the python backend asks again only at expiries and events, as the native one does,
    # so both step on the same grid (ends on every expiry)
    q0 = standing_configuration(robot, height=0.005)
    command = JointCommand(q_ref=joint_positions(q0), kp=3000.0, kd=100.0)
    a, b = _both(robot, lambda: PeriodicSchedules(command), q0, np.zeros(5), 0.1)
    _assert_same_run(a, b)
    t = b.log.t
    assert np.min(np.abs(t - 0.0013)) < 1e-12 and np.min(np.abs(t - 0.0026)) < 1e-12


def test_an_expired_schedule_mid_run_is_a_controller_failure_on_both_backends(robot):
    q0 = standing_configuration(robot)

    class ExpiresLater(ScheduledConstant):
        calls = 0

        def schedule(self, observation):
            s = super().schedule(observation)
            self.calls += 1
            at = observation.time + 0.01 if self.calls == 1 else observation.time
            return CommandSchedule(observation.time, s.table, s.kp, s.kd, expires_at=at)

    command = JointCommand(q_ref=joint_positions(q0), kp=3000.0, kd=100.0)
    a, b = _both(robot, lambda: ExpiresLater(command), q0, np.zeros(5), 0.1)
    for result in (a, b):
        assert result.failure is not None and result.failure.kind == "controller"
        assert "already expired" in result.failure.reason
        assert result.failure.time == pytest.approx(0.01, abs=1e-12)
    _assert_same_run(a, b)


def test_a_schedule_is_immutable(robot):
    q0 = standing_configuration(robot)
    schedule = posture_controller(robot, q0).schedule(
        Observation(0.0, q0, np.zeros(5), None)  # type: ignore[arg-type]
    )
    with pytest.raises(AttributeError, match="immutable"):
        schedule.expires_at = 1.0


def test_a_stop_condition_polled_at_every_step_stops_at_the_first_step_past_it(robot):
    q0 = standing_configuration(robot, height=0.02)
    controller = posture_controller(robot, q0)

    def every_step(observation, events):
        return observation.time > 0.05

    a, b = _both(robot, lambda: controller, q0, np.zeros(5), 1.0, stop=every_step)
    assert b.log.t[-1] > 0.05 and b.log.t[-2] <= 0.05
    _assert_same_run(a, b)
    at_events = event_driven(lambda o, e: o.time > 0.05)
    late = Simulator(robot).run(controller, q0, np.zeros(5), 1.0, stop=at_events)
    assert late.log.t[-1] > 0.06  # polled at the touch-down only: later


def test_the_compiled_model_follows_a_terrain_change(robot):
    q0 = standing_configuration(robot, height=0.1)
    results = {}
    for name, backend in (("oracle", OracleBackend()), ("compiled", "compiled")):
        sim = Simulator(robot, backend=backend)
        sim.run(posture_controller(robot, q0), q0, np.zeros(5), 0.05)  # on flat ground
        sim.terrain = StepTerrain(edges=[-0.5], heights=[0.0, 0.1])
        results[name] = sim.run(posture_controller(robot, q0), q0, np.zeros(5), 0.3)
    weight = robot.params.total_mass * robot.params.gravity
    np.testing.assert_allclose(results["compiled"].log.grf[-1, 1], weight, rtol=1e-3)
    _assert_same_run(results["oracle"], results["compiled"])


def test_standing_on_a_slope_agrees(robot):
    # a 5 % slope under the foot, a 10 % one further: the foot lands and the body sinks
    # along the tilted normal
    terrain = PiecewiseLinearTerrain([-0.2, 0.2], [-0.01, 0.01], slope_after=0.1)
    q0 = standing_configuration(robot, height=0.02)
    a, b = _both(robot, lambda: posture_controller(robot, q0), q0, np.zeros(5), 0.4,
                 terrain=terrain, failure=FailureCriteria(max_slip=None))
    touchdown = next(e for e in b.events if e.kind == 0)
    # the touch-down is located on the sloped surface, and the robot comes to rest on it
    assert abs(touchdown.foot[1] - terrain.height(touchdown.foot[0])) < 1e-9
    assert terrain.slope(touchdown.foot[0]) == pytest.approx(0.05)
    weight = robot.params.total_mass * robot.params.gravity
    np.testing.assert_allclose(b.log.grf[-1], [0.0, weight], atol=0.02 * weight)
    _assert_same_run(a, b)


def test_a_plain_controller_at_a_control_period_agrees(robot):
    q0 = standing_configuration(robot, height=0.01)
    posture = joint_positions(q0)

    class Plain:
        def reset(self, observation):
            pass

        def command(self, observation):
            return JointCommand(q_ref=posture, kp=3000.0, kd=100.0,
                                ankle_torque_bounds=(-5.0, 5.0))

    for period in (None, 1e-3):
        a, b = _both(robot, Plain, q0, np.zeros(5), 0.3, control_period=period)
        _assert_same_run(a, b)


def test_the_explicit_baseline_agrees(robot):
    q0 = standing_configuration(robot, height=0.01)
    a, b = _both(robot, lambda: posture_controller(robot, q0), q0, np.zeros(5), 0.2,
                 dt=1e-4, integrator="euler")
    assert a.log.meta["integrator"] == b.log.meta["integrator"] == "semi-implicit-euler"
    _assert_same_run(a, b)


def test_saturated_drives_agree(robot):
    # a knee ramp at 2 rad/s with stiff gains saturates the knee drive
    q0 = standing_configuration(robot, height=1.0)

    class Ramp:
        def reset(self, observation):
            self.q0 = joint_positions(observation.q)

        def command(self, observation):
            rate = np.array([0.0, 20.0, 0.0])
            return JointCommand(q_ref=self.q0 + rate * observation.time, v_ref=rate,
                                kp=2e4, kd=50.0)

    a, b = _both(robot, Ramp, q0, np.zeros(5), 0.1)
    assert b.log.saturated[:, 1].any() and not b.log.saturated[:, 0].any()
    _assert_same_run(a, b)
